"""The vehicle: plant, mixer, controller and reference shaping, stepped together.

``Vehicle.step(dt_s, setpoint, env)`` is the whole flight core for one tick. It is pure and
deterministic: simulation time is kept here, randomness lives in the environment's
generator, and nothing reads a clock or a socket. ``Vehicle.signals()`` returns what the
rest of mavhexa shows (telemetry, web frames, reports, tests); none of them reach inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavhexa.control.base import ZERO3, Controller, ControlOutput, DisturbanceTruth
from mavhexa.control.guidance import Reference, Shaper, shape_xy
from mavhexa.control.pid import PidController
from mavhexa.control.smc import SlidingModeController
from mavhexa.frames import dcm_from_quat, mat_t_vec
from mavhexa.model.environment import EnvSample, Environment
from mavhexa.model.plant import PLANTS, Kinematics
from mavhexa.model.rotors import Mixer, MixResult, hover_speed_rad_s
from mavhexa.params import Config

Vec3 = tuple[float, float, float]
CONTROLLERS: dict[str, type[Controller]] = {"smc": SlidingModeController, "pid": PidController}


@dataclass(frozen=True, slots=True)
class Setpoint:
    """Where to be: position (NED, m) and heading (rad), with optional rate feed-forward."""

    pos_ned_m: Vec3
    yaw_rad: float = 0.0
    vel_ff_ned_m_s: Vec3 = ZERO3
    yaw_rate_ff_rad_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Signals:
    """A snapshot of everything worth showing, after the latest step."""

    time_s: float
    kin: Kinematics
    on_ground: bool
    armed: bool
    setpoint: Setpoint | None
    ref: Reference
    control: ControlOutput | None
    mix: MixResult | None
    omega_cmd_rad_s: tuple[float, ...]
    env: EnvSample
    truth: DisturbanceTruth
    failed_rotors: frozenset[int]
    nan_rejects: int


class Vehicle:
    """A hexacopter flying under its autopilot core, from a state, set points and an environment."""

    def __init__(self, config: Config, pos_ned_m: Vec3 = ZERO3, yaw_rad: float = 0.0,
                 hovering: bool = False) -> None:
        self.config = config
        sim = config.sim
        self.plant = PLANTS[sim.model](config.airframe, config.rotor)
        self.controller = CONTROLLERS[sim.controller](config, euler_axes=sim.model == "paper")
        self.mixer = Mixer(config.airframe, config.rotor)
        self.integrator = sim.integrator
        omega0 = hover_speed_rad_s(config.airframe) if hovering else 0.0
        self.x = self.plant.initial_state(pos_ned_m, yaw_rad, omega0)
        self.time_s = 0.0
        self.on_ground = not hovering and pos_ned_m[2] >= 0.0
        self.failed: frozenset[int] = frozenset()
        self._reallocate = True
        self.nan_rejects = 0
        g = config.guidance
        self._shapers = [Shaper(p, g.pos_gain_1_s) for p in pos_ned_m]
        self._yaw_shaper = Shaper(yaw_rad, g.yaw_gain_1_s, angular=True)
        self.kin = self.plant.kinematics(self.x)
        self.controller.reset(self.kin)
        self._setpoint: Setpoint | None = None
        self._ref = self._reference()
        self._out: ControlOutput | None = None
        self._mix: MixResult | None = None
        self._cmd: tuple[float, ...] = (0.0,) * len(self.mixer.motors)
        self._env = EnvSample(ZERO3, ZERO3, ZERO3)
        self._truth = DisturbanceTruth(ZERO3, ZERO3)

    # ------------------------------------------------------------------ commands

    def set_config(self, config: Config) -> None:
        """Apply changed parameters live, keeping the flight state.

        Gains, limits, airframe and rotor values take effect at the next step. The plant
        model and the controller type cannot change in flight (``ValueError``).
        """
        old = self.config
        if (config.sim.model, config.sim.controller) != (old.sim.model, old.sim.controller):
            raise ValueError("sim.model and sim.controller are fixed at start-up")
        self.config = config
        self.integrator = config.sim.integrator
        if (config.airframe, config.rotor) != (old.airframe, old.rotor):
            self.plant = PLANTS[config.sim.model](config.airframe, config.rotor)
            self.mixer = Mixer(config.airframe, config.rotor)
            self.mixer.set_failed(self.failed if self._reallocate else ())
        self.controller.configure(config)
        g = config.guidance
        for shaper in self._shapers:
            shaper.k = g.pos_gain_1_s
        self._yaw_shaper.k = g.yaw_gain_1_s

    def fail_rotors(self, motor_indices, reallocate: bool = True) -> None:
        """Rotors (0-based) that produce nothing from now on; ``reallocate`` tells the mixer."""
        self.failed = frozenset(int(i) for i in motor_indices)
        self._reallocate = reallocate
        self.mixer.set_failed(self.failed if reallocate else ())

    # ------------------------------------------------------------------ stepping

    def step(self, dt_s: float, setpoint: Setpoint | None, env: Environment) -> None:
        """Advance the vehicle by ``dt_s``; ``setpoint=None`` means disarmed (motors off)."""
        kin = self.kin
        sample = env.sample(self.time_s, dt_s, kin.pos_ned_m, kin.vel_ned_m_s)
        self._env = sample
        self._truth = truth = self._disturbance_truth(sample, kin)
        if setpoint is None:
            if self._setpoint is not None or self._out is not None:
                self._hold_reference_here()
            cmd = [0.0] * len(self.mixer.motors)
            self._out, self._mix = None, None
        else:
            if self._setpoint is None:
                self._hold_reference_here()
            self._shape(setpoint, dt_s)
            out = self.controller.update(dt_s, kin, self._ref, self.plant.rotor_wrench(kin.omega_rad_s),
                                         self.on_ground, truth)
            mix = self.mixer.mix(out.thrust_n, *out.moment_frd_nm)
            cmd = list(mix.omega_cmd_rad_s)
            self._out, self._mix = out, mix
        for i in self.failed:
            cmd[i] = 0.0
        self._setpoint = setpoint
        self._cmd = tuple(cmd)
        x, on_ground = self.plant.step(self.x, cmd, sample, dt_s, self.integrator)
        if all(map(math.isfinite, x)):
            self.x, self.on_ground = x, on_ground
        else:  # NaN guard: a non-finite state is never kept
            self.nan_rejects += 1
        self.time_s += dt_s
        self.kin = self.plant.kinematics(self.x)

    def signals(self) -> Signals:
        """What happened in the latest step, for telemetry, plots and tests."""
        return Signals(self.time_s, self.kin, self.on_ground, self._setpoint is not None,
                       self._setpoint, self._ref, self._out, self._mix, self._cmd, self._env,
                       self._truth, self.failed, self.nan_rejects)

    # ------------------------------------------------------------------ internals

    def _hold_reference_here(self) -> None:
        kin = self.kin
        for shaper, p in zip(self._shapers, kin.pos_ned_m):
            shaper.reset(p)
        self._yaw_shaper.reset(kin.euler_rad[2])
        self.controller.reset(kin)
        self._ref = self._reference()

    def _shape(self, sp: Setpoint, dt_s: float) -> None:
        g = self.config.guidance
        sx, sy, sz = self._shapers
        shape_xy(sx, sy, sp.pos_ned_m[0], sp.pos_ned_m[1], dt_s, g.speed_xy_max_m_s,
                 g.accel_xy_max_m_s2, sp.vel_ff_ned_m_s[0], sp.vel_ff_ned_m_s[1])
        sz.update(sp.pos_ned_m[2], dt_s, -g.speed_up_max_m_s, g.speed_down_max_m_s,
                  g.accel_z_max_m_s2, sp.vel_ff_ned_m_s[2])
        self._yaw_shaper.update(sp.yaw_rad, dt_s, -g.yaw_rate_max_rad_s, g.yaw_rate_max_rad_s,
                                g.yaw_accel_max_rad_s2, sp.yaw_rate_ff_rad_s)
        self._ref = self._reference()

    def _reference(self) -> Reference:
        s, y = self._shapers, self._yaw_shaper
        return Reference((s[0].value, s[1].value, s[2].value), (s[0].rate, s[1].rate, s[2].rate),
                         (s[0].acc, s[1].acc, s[2].acc), y.value, y.rate, y.acc)

    def _disturbance_truth(self, env: EnvSample, kin: Kinematics) -> DisturbanceTruth:
        a = self.config.airframe
        k = a.drag_n_s_m / a.mass_kg
        acc = tuple(f / a.mass_kg + k * w for f, w in zip(env.force_ned_n, env.wind_ned_m_s))
        if self.plant.model == "paper":
            m = env.moment_ned_nm
        else:
            m = mat_t_vec(dcm_from_quat(kin.quat), env.moment_ned_nm)
        ang = (m[0] / a.ixx_kg_m2, m[1] / a.iyy_kg_m2, m[2] / a.izz_kg_m2)
        return DisturbanceTruth(acc, ang)  # type: ignore[arg-type]
