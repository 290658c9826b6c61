"""What every flight controller shares: its interface, output record and the two-level link.

A controller maps (kinematics, shaped reference, measured rotor wrench) to a thrust and a
body moment. The outer loop asks for a thrust acceleration in NED; :func:`thrust_and_tilt`
turns it into thrust and roll/pitch set points, which pass through the attitude command
filter; the inner loop asks for Euler-angle accelerations, which :meth:`Controller.moment`
turns into body moments by inverting the rigid-body model.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

from mavhexa.control.guidance import AttitudeFilter, Reference, thrust_and_tilt
from mavhexa.control.observer import DisturbanceObserver
from mavhexa.frames import body_rates_from_euler, wrap_pi
from mavhexa.model.plant import Kinematics
from mavhexa.params import Config

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class ControlOutput:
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


@dataclass(frozen=True, slots=True)
class DisturbanceTruth:
    """The true lumped disturbances in the observer's coordinates (for 'oracle' and plots)."""

    acc_ned_m_s2: Vec3  # F_d / m + (k_t / m) v_wind
    ang_rad_s2: Vec3  # J^-1 C_n^b M_d (full model) or M_d / J about the Euler axes (paper)


class Controller(ABC):
    """Base of the SMC and PID controllers (same interface, same two-level structure).

    ``euler_axes`` selects the paper's simplification S = I for the inner loop's model
    inversion (used with the paper's plant); otherwise the exact Euler kinematics are used.
    """

    def __init__(self, config: Config, euler_axes: bool = False) -> None:
        self.euler_axes = euler_axes
        w = config.guidance.attitude_filter_rad_s
        self.roll_filter, self.pitch_filter = AttitudeFilter(w), AttitudeFilter(w)
        self.obs_lin = DisturbanceObserver(config.smc.observer_lin_rad_s)
        self.obs_ang = DisturbanceObserver(config.smc.observer_ang_rad_s)
        self.configure(config)

    def configure(self, config: Config) -> None:
        """Take new gains, limits and airframe values; internal state is kept."""
        a = config.airframe
        self.config = config
        self.mass, self.gravity = a.mass_kg, a.gravity_m_s2
        self.inertia = a.inertia_kg_m2
        self.damping, self.drag_per_mass = a.damping_nm_s_rad, a.drag_n_s_m / a.mass_kg
        self.roll_filter.set_omega(config.guidance.attitude_filter_rad_s)
        self.pitch_filter.set_omega(config.guidance.attitude_filter_rad_s)
        self.obs_lin.gain = config.smc.observer_lin_rad_s
        self.obs_ang.gain = config.smc.observer_ang_rad_s

    def reset(self, kin: Kinematics) -> None:
        """Forget all internal state (filters at the current attitude, integrators zero)."""
        self.roll_filter.reset(kin.euler_rad[0])
        self.pitch_filter.reset(kin.euler_rad[1])
        self.obs_lin.reset()
        self.obs_ang.reset()

    @abstractmethod
    def update(self, dt_s: float, kin: Kinematics, ref: Reference,
               wrench_meas: tuple[float, float, float, float], landed: bool,
               truth: DisturbanceTruth) -> ControlOutput:
        """One control step of ``dt_s`` seconds."""

    # ------------------------------------------------------------------ shared pieces

    def rates(self, kin: Kinematics) -> Vec3:
        """The rotational velocity the inner loop works with: Euler rates (paper) or body rates."""
        return kin.euler_rate_rad_s if self.euler_axes else kin.rate_frd_rad_s

    def observe(self, dt_s: float, kin: Kinematics, wrench_meas, landed: bool) -> tuple[Vec3, Vec3]:
        """Run both disturbance observers on the measured rotor wrench; reset while landed."""
        if landed:
            self.obs_lin.reset()
            self.obs_ang.reset()
            return ZERO3, ZERO3
        thrust, m_p, m_q, m_r = wrench_meas
        qw, qx, qy, qz = kin.quat
        tm = thrust / self.mass
        v = kin.vel_ned_m_s
        k = self.drag_per_mass
        f_lin = (-tm * 2 * (qx * qz + qw * qy) - k * v[0],
                 -tm * 2 * (qy * qz - qw * qx) - k * v[1],
                 self.gravity - tm * (1 - 2 * (qx * qx + qy * qy)) - k * v[2])
        w = self.rates(kin)
        drift = self._drift(w)
        jx, jy, jz = self.inertia
        f_ang = (m_p / jx - drift[0], m_q / jy - drift[1], m_r / jz - drift[2])
        return (self.obs_lin.update(v, f_lin, dt_s), self.obs_ang.update(w, f_ang, dt_s))

    def _drift(self, w: Vec3) -> Vec3:
        """J^-1 (w x J w + k_r w): the modelled rotational acceleration lost to drift, rad/s^2."""
        p, q, r = w
        jx, jy, jz = self.inertia
        kr = self.damping
        return (((jz - jy) * q * r + kr * p) / jx, ((jx - jz) * p * r + kr * q) / jy,
                ((jy - jx) * p * q + kr * r) / jz)

    def tilt(self, acc_ned: Vec3, kin: Kinematics, dt_s: float):
        """Thrust and filtered attitude set points for a thrust acceleration demand."""
        roll, pitch, yaw = kin.euler_rad
        g = self.config.guidance
        tt = thrust_and_tilt(acc_ned, yaw, roll, pitch, self.mass, g.tilt_max_rad,
                             0.1 * self.gravity)
        self.roll_filter.update(tt.roll_rad, dt_s)
        self.pitch_filter.update(tt.pitch_rad, dt_s)
        return tt

    def attitude_errors(self, kin: Kinematics, ref: Reference):
        """(set point, its rate, its acceleration, error, error rate) per Euler axis."""
        rf, pf = self.roll_filter, self.pitch_filter
        sp = (rf.value, pf.value, ref.yaw_rad)
        sp_rate = (rf.rate, pf.rate, ref.yaw_rate_rad_s)
        sp_acc = (rf.acc, pf.acc, ref.yaw_acc_rad_s2)
        e = (sp[0] - kin.euler_rad[0], sp[1] - kin.euler_rad[1], wrap_pi(sp[2] - kin.euler_rad[2]))
        de = tuple(a - b for a, b in zip(sp_rate, kin.euler_rate_rad_s))
        return sp, sp_rate, sp_acc, e, de

    def moment(self, euler_acc: Vec3, kin: Kinematics, d_ang: Vec3) -> Vec3:
        """Body moment (N m) that gives the Euler-angle acceleration ``euler_acc`` (rad/s^2).

        Exact: dOmega = S^-1 (euler_acc - dS Omega), M = J (dOmega - d_ang) + Omega x J Omega
        + k_r Omega. With ``euler_axes`` (paper), S = I and Omega is the Euler rate vector.
        """
        w = self.rates(kin)
        if self.euler_axes:
            dw = euler_acc
        else:
            roll, pitch, _ = kin.euler_rad
            dr, dp, _ = kin.euler_rate_rad_s
            p, q, r = w
            sr, cr, cp, tp = math.sin(roll), math.cos(roll), math.cos(pitch), math.tan(pitch)
            a_, b_ = sr * q + cr * r, cr * q - sr * r
            ds_w = (dr * b_ * tp + a_ * dp / cp ** 2, -dr * a_, dr * b_ / cp + a_ * dp * tp / cp)
            dw = body_rates_from_euler(roll, pitch, tuple(x - y for x, y in zip(euler_acc, ds_w)))
        drift = self._drift(w)
        jx, jy, jz = self.inertia
        return (jx * (dw[0] - d_ang[0] + drift[0]), jy * (dw[1] - d_ang[1] + drift[1]),
                jz * (dw[2] - d_ang[2] + drift[2]))

    def output(self, tt, moment: Vec3, kin: Kinematics, ref: Reference, surfaces,
               d_est: tuple[Vec3, Vec3]) -> ControlOutput:
        """Assemble the output record (U as the paper defines it)."""
        roll, pitch, yaw = kin.euler_rad
        cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                                  math.sin(pitch), math.cos(yaw), math.sin(yaw))
        tm = tt.thrust_n / self.mass
        u_thrust = (-tm * (cr * sp * cy + sr * sy), -tm * (cr * sp * sy - sr * cy), -tm * cr * cp)
        jx, jy, jz = self.inertia
        rf, pf = self.roll_filter, self.pitch_filter
        return ControlOutput(tt.thrust_n, moment, u_thrust,
                             (moment[0] / jx, moment[1] / jy, moment[2] / jz),
                             (rf.value, pf.value, ref.yaw_rad), (rf.rate, pf.rate, ref.yaw_rate_rad_s),
                             surfaces, d_est[0], d_est[1])
