"""The vehicle: one multirotor flown by the core, and the records it reports.

``Vehicle.step(dt_s, setpoint, env)`` is the whole flight core for one tick
(:func:`mavhexa.core.flight.tick.tick`). It is pure and deterministic: simulation time is kept in
the state, randomness comes from the environment's generator, and nothing reads a clock or
a socket. ``Vehicle.signals()`` returns what the rest of mavhexa shows (telemetry, web frames,
reports, tests); none of them reach inside. The records are NamedTuples: immutable, and built
several times faster than frozen dataclasses (they are built on every telemetry tick).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mavhexa.core.flight import jit, nav
from mavhexa.core.flight import sensors as sensing
from mavhexa.core.flight import layout as L
from mavhexa.core.flight.mixer import MIX_SCALES, MIX_WRENCH
from mavhexa.core.flight.pack import constants, initial_state, state_size
from mavhexa.core.flight.plant import kinematics
from mavhexa.core.flight.tick import tick
from mavhexa.core.frames import euler_from_quat
from mavhexa.core.model.environment import Environment, EnvSample
from mavhexa.core.model.rotors import hover_speed_rad_s
from mavhexa.core.params import Config

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Setpoint:
    """Where to be: position (NED, m) and heading (rad), with optional rate feed-forward.

    With ``attitude_rad`` = (roll, pitch) the vehicle flies that attitude instead of holding the
    horizontal position (within the tilt limit), and with ``thrust`` (0..1 of the rotors'
    maximum, tilt-compensated) that thrust instead of holding the altitude.
    """

    pos_ned_m: Vec3
    yaw_rad: float = 0.0
    vel_ff_ned_m_s: Vec3 = ZERO3
    yaw_rate_ff_rad_s: float = 0.0
    attitude_rad: tuple[float, float] | None = None
    thrust: float | None = None

    def block(self) -> tuple[float, ...]:
        """The core's set point block (layout SP_* in :mod:`mavhexa.core.flight.layout`)."""
        roll, pitch = (0.0, 0.0) if self.attitude_rad is None else self.attitude_rad
        return (*self.pos_ned_m, self.yaw_rad, *self.vel_ff_ned_m_s, self.yaw_rate_ff_rad_s,
                float(self.attitude_rad is not None), roll, pitch,
                -1.0 if self.thrust is None else self.thrust)


class Kinematics(NamedTuple):
    """The plant state in named, model-independent form."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    quat_frd_to_ned: tuple[float, float, float, float]  # (w, x, y, z): v_ned = q v_frd q*
    euler_rad: Vec3
    rate_frd_rad_s: Vec3
    euler_rate_rad_s: Vec3
    omega_rad_s: tuple[float, ...]


class Reference(NamedTuple):
    """What the controllers track: shaped position and yaw with derivatives (NED, rad)."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    acc_ned_m_s2: Vec3
    yaw_rad: float
    yaw_rate_rad_s: float
    yaw_acc_rad_s2: float


class ControlOutput(NamedTuple):
    """One control update: commands and the internal signals worth showing."""

    thrust_n: float
    moment_frd_nm: Vec3
    u_thrust_ned_m_s2: Vec3  # U_x, U_y, U_z: commanded thrust acceleration, NED
    u_ang_rad_s2: Vec3  # U_p, U_q, U_r = M / J (the paper's definition)
    attitude_sp_rad: Vec3  # filtered roll, pitch set points and the yaw reference
    attitude_sp_rate_rad_s: Vec3
    surfaces: tuple[float, float, float, float, float, float]  # S_x, S_y, S_z, S_roll, S_pitch, S_yaw
    dist_acc_est_ned_m_s2: Vec3
    dist_ang_est_rad_s2: Vec3


class MixResult(NamedTuple):
    """What the mixer commanded and how much of the demand it could honour."""

    omega_cmd_rad_s: tuple[float, ...]
    wrench: tuple[float, float, float, float]  # achieved (thrust N, roll, pitch, yaw N m)
    thrust_scale: float  # 1 = thrust as asked
    attitude_scale: float  # 1 = roll/pitch moments as asked
    yaw_scale: float  # 1 = yaw moment as asked

    @property
    def saturated(self) -> bool:
        return self.thrust_scale != 1.0 or self.attitude_scale != 1.0 or self.yaw_scale != 1.0


class DisturbanceTruth(NamedTuple):
    """The true lumped disturbances in the observer's coordinates (for 'oracle' and plots)."""

    acc_ned_m_s2: Vec3  # F_d / m + (k_t / m) v_wind
    ang_rad_s2: Vec3  # J^-1 C_n^b M_d (full model) or M_d / J about the Euler axes (paper)


class SensorSample(NamedTuple):
    """The sensors' latest samples: IMU (FRD), barometer, magnetometer, GPS (NED)."""

    gyro_frd_rad_s: Vec3
    accel_frd_m_s2: Vec3         # specific force: (0, 0, -g) at rest
    baro_alt_m: float            # above the origin
    mag_frd_mgauss: Vec3
    gps_pos_ned_m: Vec3          # the latest sample
    gps_vel_ned_m_s: Vec3
    gps_fix: int                 # 3: a 3D fix, 0: none
    gps_time_s: float            # when the latest sample was taken


class Estimate(NamedTuple):
    """The estimator's state: NED position and velocity, attitude, biases, variances, test
    ratios (innovation / gate: 1 at the gate) and the time since each aiding sensor was fused."""

    started: bool
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    quat: tuple[float, float, float, float]  # body to NED
    euler_rad: Vec3
    gyro_bias_frd_rad_s: Vec3
    accel_bias_ned_m_s2: Vec3
    pos_var_m2: Vec3
    vel_var_m2_s2: Vec3
    ratios: tuple[float, float, float, float]  # velocity, horizontal position, height, heading
    gps_age_s: float
    baro_age_s: float


class Signals(NamedTuple):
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
    nav: Kinematics  # what the controller flew on: the estimate, or ``kin`` itself on the truth


_RUN0, _RUN1 = L.SIGNALS_RUN
_RUN = struct.Struct(f"{_RUN1 - _RUN0}d")  # the signals run, unpacked to floats in one go
_KIN_RUN = struct.Struct(f"{L.K_OMEGA + L.MOTORS_MAX - _RUN0}d")  # its start: the named state
_NAV = struct.Struct("19d")  # the navigation block's named state


def _part(s: tuple[float, ...], start: int, n: int, step: int = 1) -> tuple[float, ...]:
    return s[start - _RUN0:start - _RUN0 + n * step:step]


def _kin_record(s: tuple[float, ...], n: int) -> Kinematics:
    """Kinematics of the unpacked signals run."""
    return Kinematics(_part(s, L.K_POS, 3), _part(s, L.K_VEL, 3), _part(s, L.K_QUAT, 4),
                      _part(s, L.K_EUL, 3), _part(s, L.K_RATE, 3), _part(s, L.K_EUL_RATE, 3),
                      _part(s, L.K_OMEGA, n))  # type: ignore[arg-type]


class Vehicle:
    """A multirotor flying under its autopilot core, from a state, set points and an environment.

    ``st`` and ``c`` are its state and constants buffers (float64 arrays, layouts in
    :mod:`mavhexa.core.flight.layout`); ``x`` is a view of the plant state in them: after editing it,
    call :meth:`update_kinematics`. ``truth`` (default ``config``) is the airframe and rotors
    it really has, where the controller assumes ``config``'s: a model error (same frame).
    ``sensors``: run the sensors and the estimator (:meth:`sensors`, :meth:`estimate`) even
    while the controller flies on the truth (they run whenever it flies on the estimate).
    """

    def __init__(self, config: Config, pos_ned_m: Vec3 = ZERO3, yaw_rad: float = 0.0,
                 hovering: bool = False, truth: Config | None = None, sensors: bool = False) -> None:
        self.config = config
        self.truth = truth
        self.motors = config.airframe.motors
        self.failed: frozenset[int] = frozenset()
        self._reallocate = True
        self._sensors = sensors
        self.c = self._constants()
        airframe = (config if truth is None else truth).airframe
        omega0 = hover_speed_rad_s(airframe, len(self.motors)) if hovering else 0.0
        self.st = initial_state(self.c, pos_ned_m, yaw_rad, omega0,
                                on_ground=not hovering and pos_ned_m[2] >= 0.0)
        self._start_estimate()
        self._nx = state_size(L.Model(int(self.c[L.C_MODEL])), len(self.motors))
        self._setpoint: Setpoint | None = None
        self._sp_loaded: Setpoint | None = None
        self._kin: Kinematics | None = None
        self._kin_at = math.nan  # the simulation time the cached record is of

    # ------------------------------------------------------------------ state

    @property
    def x(self) -> np.ndarray:
        """The plant state (layouts in :mod:`mavhexa.core.flight.plant`), a view into ``st``."""
        return self.st[L.S_X:L.S_X + self._nx]

    @property
    def kin(self) -> Kinematics:
        """The plant state in named form, after the latest step (cached until the buffers step
        on, by this vehicle or by a batch)."""
        at = self.st[L.F_TIME]
        if self._kin is None or at != self._kin_at:
            self._kin = _kin_record(_KIN_RUN.unpack_from(self.st, 8 * _RUN0), len(self.motors))
            self._kin_at = at
        return self._kin

    @property
    def nav(self) -> Kinematics:
        """What the controller flies on after the latest step (the estimate, or the truth:
        :attr:`flies_on_estimate`), in named form; the rotor speeds are the truth's."""
        s = _NAV.unpack_from(self.st, 8 * L.S_NAV)
        return Kinematics(s[0:3], s[3:6], s[6:10], s[10:13], s[13:16], s[16:19],
                          self.kin.omega_rad_s)  # type: ignore[arg-type]

    def update_kinematics(self) -> None:
        """Recompute the named state after ``x`` was edited in place (the sensors and the
        estimator start again from it at the next step)."""
        kinematics(self.st, self.c)
        nav.view_truth(self.st)
        self._start_estimate()
        self._kin = None

    def _start_estimate(self) -> None:
        """The sensors and the estimator from the truth as it is now (when they run)."""
        if self.c[L.C_SENSE] != 0.0:
            sensing.start(self.st, self.c)
            nav.start(self.st, self.c)
            if self.flies_on_estimate:
                nav.view_estimate(self.st)

    def sensors(self) -> SensorSample:
        """The sensors' latest samples (zeros until the first step that ran them)."""
        st, s = self.st, L.S_SENS
        part = lambda at, n: tuple(float(v) for v in st[s + at:s + at + n])  # noqa: E731
        return SensorSample(part(L.SE_GYRO, 3), part(L.SE_ACCEL, 3), float(st[s + L.SE_BARO]),
                            part(L.SE_MAG, 3), part(L.SE_GPS_POS, 3), part(L.SE_GPS_VEL, 3),
                            int(st[s + L.SE_GPS_FIX]), float(st[s + L.SE_GPS_T]))

    def estimate(self) -> Estimate:
        """The estimator's state (its flags say nothing until it has started)."""
        st, e = self.st, L.S_EST
        x = [float(v) for v in st[e + L.EK_X:e + L.EK_X + 9]]
        p = [float(v) for v in st[e + L.EK_P:e + L.EK_P + 18]]
        q = tuple(float(v) for v in st[e + L.EK_Q:e + L.EK_Q + 4])
        return Estimate(bool(st[e + L.EK_ON]), (x[0], x[3], x[6]), (x[1], x[4], x[7]), q,
                        euler_from_quat(q), tuple(float(v) for v in st[e + L.EK_GBIAS:e + L.EK_GBIAS + 3]),
                        (x[2], x[5], x[8]), (p[0], p[6], p[12]), (p[3], p[9], p[15]),
                        tuple(float(v) for v in st[e + L.EK_RATIOS:e + L.EK_RATIOS + 4]),
                        float(st[e + L.EK_GPS_S]), float(st[e + L.EK_BARO_S]))

    @property
    def flies_on_estimate(self) -> bool:
        """Whether the controller flies on the estimate (else on the truth)."""
        return bool(self.c[L.C_NAV] != 0.0)

    @property
    def time_s(self) -> float:
        """Simulation time, s."""
        return float(self.st[L.F_TIME])

    @property
    def on_ground(self) -> bool:
        """Resting on the ground (z = 0) after the latest step."""
        return bool(self.st[L.F_GROUND] != 0.0)

    @property
    def nan_rejects(self) -> int:
        """Steps whose new state was not finite, and so was dropped."""
        return int(self.st[L.F_NAN])

    # ------------------------------------------------------------------ commands

    def set_config(self, config: Config) -> None:
        """Apply changed parameters live, keeping the flight state.

        Gains, limits, airframe and rotor values take effect at the next step. The plant
        model, the controller type and the frame cannot change in flight (``ValueError``).
        """
        old = self.config
        if ((config.sim.model, config.sim.controller, config.airframe.motors)
                != (old.sim.model, old.sim.controller, old.airframe.motors)):
            raise ValueError("sim.model, sim.controller and the frame are fixed at start-up")
        self.config = config
        self._pack()

    def fail_rotors(self, motor_indices, reallocate: bool = True) -> None:
        """Rotors (0-based) that produce nothing from now on; ``reallocate`` tells the mixer."""
        self.failed = frozenset(int(i) for i in motor_indices)
        self._reallocate = reallocate
        self._pack()

    def _pack(self) -> None:
        self.c[:] = self._constants()

    def _constants(self) -> np.ndarray:
        c = constants(self.config, sorted(self.failed), self._reallocate, self.truth)
        if self._sensors:
            c[L.C_SENSE] = 1.0
        return c

    # ------------------------------------------------------------------ stepping

    def step(self, dt_s: float, setpoint: Setpoint | None, env: Environment) -> None:
        """Advance the vehicle by ``dt_s``; ``setpoint=None`` means disarmed (motors off)."""
        self.advance(dt_s, self.load(setpoint), env)

    def load(self, setpoint: Setpoint | None) -> bool:
        """Put ``setpoint`` in the set point block for the next step (a batch steps it); whether
        the vehicle flies (None: disarmed, motors off)."""
        if setpoint is not None and setpoint is not self._sp_loaded:
            self.st[L.S_SP:L.S_SP + L.SP_SIZE] = setpoint.block()
            self._sp_loaded = setpoint
        self._setpoint = setpoint
        return setpoint is not None

    def advance(self, dt_s: float, armed: bool, env: Environment) -> None:
        """One tick towards the set point block already in ``st`` (armed), or motors off."""
        st = self.st
        if jit.HAVE_NUMBA:
            result = tick(st, self.c, env.es, env.ec, float(dt_s), armed)
        else:  # plain Python runs faster on lists than on numpy scalars
            s = st.tolist()
            result = tick(s, self.c.tolist(), env.es, env.ec, float(dt_s), armed)
            st[:] = s
        if result & L.NEED_NOISE:
            env.refill()
        self._kin = None

    def signals(self) -> Signals:
        """What happened in the latest step, for telemetry, plots and tests."""
        s = _RUN.unpack_from(self.st, 8 * _RUN0)
        n = len(self.motors)
        armed = bool(self.st[L.F_ARMED] != 0.0)
        control = mix = None
        if armed:
            o = L.S_OUT
            control = ControlOutput(
                s[o + L.O_THRUST - _RUN0], _part(s, o + L.O_MOMENT, 3), _part(s, o + L.O_U_THRUST, 3),
                _part(s, o + L.O_U_ANG, 3), _part(s, o + L.O_ATT_SP, 3), _part(s, o + L.O_ATT_RATE, 3),
                _part(s, o + L.O_SURF, 6), _part(s, o + L.O_D_ACC, 3),
                _part(s, o + L.O_D_ANG, 3))  # type: ignore[arg-type]
            mix = MixResult(_part(s, L.S_MIX, n), _part(s, L.S_MIX + MIX_WRENCH, 4),
                            *_part(s, L.S_MIX + MIX_SCALES, 3))  # type: ignore[arg-type]
        sh = L.S_SHAPER - _RUN0
        ref = Reference(_part(s, L.S_SHAPER, 3, 3), _part(s, L.S_SHAPER + 1, 3, 3),
                        _part(s, L.S_SHAPER + 2, 3, 3), s[sh + 9], s[sh + 10],
                        s[sh + 11])  # type: ignore[arg-type]
        at = self.st[L.F_TIME]
        if self._kin is None or at != self._kin_at:
            self._kin, self._kin_at = _kin_record(s, n), at
        e = L.S_ENV
        env = EnvSample(_part(s, e, 3), _part(s, e + 3, 3), _part(s, e + 6, 3))  # type: ignore[arg-type]
        truth = DisturbanceTruth(_part(s, L.S_TRUTH, 3), _part(s, L.S_TRUTH + 3, 3))  # type: ignore[arg-type]
        return Signals(self.time_s, self._kin, self.on_ground, armed, self._setpoint, ref,
                       control, mix, _part(s, L.S_CMD, n), env, truth, self.failed,
                       self.nan_rejects, self.nav if self.flies_on_estimate else self._kin)
