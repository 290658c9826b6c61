"""Cascaded PID baseline in the style of ArduPilot's copter controllers.

position P -> velocity PID -> thrust acceleration -> (same two-level link as the SMC) ->
angle P -> body-rate PID -> moment = J * angular acceleration. No disturbance feed-forward:
the integrators take it out. It shares the reference, the tilt limit and the attitude
command filter with the sliding-mode controller, so the two compare like for like. The
sliding surfaces are reported for it too, with the SMC's lambdas, as tracking-error metrics.
"""

from __future__ import annotations

from mavhexa.control.base import Controller, ControlOutput, DisturbanceTruth
from mavhexa.control.guidance import Reference
from mavhexa.frames import body_rates_from_euler
from mavhexa.model.plant import Kinematics
from mavhexa.params import Config, PidAxis


class Pid:
    """PID on an error signal; derivative on the error, integrator clamped to +-imax."""

    def __init__(self, gains: PidAxis) -> None:
        self.gains = gains
        self.integral = 0.0
        self._prev: float | None = None

    def reset(self) -> None:
        self.integral, self._prev = 0.0, None

    def update(self, err: float, dt_s: float, freeze: bool = False) -> float:
        g = self.gains
        if not freeze:
            self.integral = min(max(self.integral + g.i * err * dt_s, -g.imax), g.imax)
        deriv = 0.0 if self._prev is None else (err - self._prev) / dt_s
        self._prev = err
        return g.p * err + self.integral + g.d * deriv


class PidController(Controller):
    """The cascaded PID baseline behind the controller interface."""

    def __init__(self, config: Config, euler_axes: bool = False) -> None:
        g = config.pid
        self.vel = [Pid(g.vel_xy), Pid(g.vel_xy), Pid(g.vel_z)]
        self.rate = [Pid(g.rate_rp), Pid(g.rate_rp), Pid(g.rate_yaw)]
        super().__init__(config, euler_axes)

    def configure(self, config: Config) -> None:
        super().configure(config)
        g = config.pid
        for pid, gains in zip((*self.vel, *self.rate),
                              (g.vel_xy, g.vel_xy, g.vel_z, g.rate_rp, g.rate_rp, g.rate_yaw)):
            pid.gains = gains

    def reset(self, kin: Kinematics) -> None:
        super().reset(kin)
        for pid in (*self.vel, *self.rate):
            pid.reset()

    def update(self, dt_s: float, kin: Kinematics, ref: Reference, wrench_meas, landed: bool,
               truth: DisturbanceTruth) -> ControlOutput:
        cfg = self.config
        est = self.observe(dt_s, kin, wrench_meas, landed)  # shown, not used
        if landed:
            for pid in (*self.vel, *self.rate):
                pid.reset()
        lim = cfg.guidance
        acc = []
        surfaces = []
        for i, lam in enumerate((cfg.smc.x.lam, cfg.smc.y.lam, cfg.smc.z.lam)):
            e = ref.pos_ned_m[i] - kin.pos_ned_m[i]
            kp = cfg.pid.pos_z.p if i == 2 else cfg.pid.pos_xy.p
            vmax = lim.speed_xy_max_m_s if i < 2 else max(lim.speed_up_max_m_s, lim.speed_down_max_m_s)
            vel_d = min(max(ref.vel_ned_m_s[i] + kp * e, -vmax), vmax)
            acc.append(ref.acc_ned_m_s2[i] + self.vel[i].update(vel_d - kin.vel_ned_m_s[i], dt_s)
                       + self.drag_per_mass * kin.vel_ned_m_s[i])
            surfaces.append(ref.vel_ned_m_s[i] - kin.vel_ned_m_s[i] + lam * e)
        acc[2] -= self.gravity
        tt = self.tilt((acc[0], acc[1], acc[2]), kin, dt_s)
        _, sp_rate, _, e, de = self.attitude_errors(kin, ref)
        kp_ang = (cfg.pid.angle_rp.p, cfg.pid.angle_rp.p, cfg.pid.angle_yaw.p)
        euler_rate_d = tuple(r + k * err for r, k, err in zip(sp_rate, kp_ang, e))
        roll, pitch, _ = kin.euler_rad
        rate_d = euler_rate_d if self.euler_axes else body_rates_from_euler(roll, pitch, euler_rate_d)
        w = self.rates(kin)
        ang_acc = [pid.update(rd - wi, dt_s) for pid, rd, wi in zip(self.rate, rate_d, w)]
        jx, jy, jz = self.inertia
        moment = (jx * ang_acc[0], jy * ang_acc[1], jz * ang_acc[2])
        for i, lam in enumerate((cfg.smc.roll.lam, cfg.smc.pitch.lam, cfg.smc.yaw.lam)):
            surfaces.append(de[i] + lam * e[i])
        return self.output(tt, moment, kin, ref, tuple(surfaces), est)

