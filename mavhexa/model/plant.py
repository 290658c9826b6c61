"""The rigid-body plant: the full 6-DOF model and the paper's reduced model.

Both integrate a flat state list (layouts below) under rotor-speed commands held over the
step, and an environment sample (wind, disturbance force and moment, earth frame). Both
rest on the ground at z = 0 instead of sinking through it.

Full model, state ``[pos_ned_m(3), vel_ned_m_s(3), quat(4), rate_frd_rad_s(3), omega_rad_s(6)]``::

    m a_ned   = m g e_z - C_b^n (0, 0, T) - k_t (v - v_wind) + F_d
    J dOmega  = M_T - Omega x J Omega - k_r Omega + J_r w_r (q, -p, 0) + (0, 0, J_r dw_r) + C_n^b M_d
    dq        = 1/2 q * (0, Omega)                  (exact attitude kinematics, no S ~ I)
    dw_i      = (w_cmd_i - w_i) / tau               (first-order motor lag, w_cmd in limits)

with T = kT sum w_i^2, M_T from the motor table, and w_r = sum s_i w_i.

Paper model, state ``[pos(3), vel(3), euler_rad(3), euler_rate_rad_s(3), omega(6)]``: the
paper's Section 4 state space with its typos corrected (corrections 3, 5, 6 in docs/model.md): Euler
accelerations = M_T / J + b_i (cross terms) - (k_r/J) rates + M_d / J, S = I, no motor lag
(omega follows the command at once), no gyroscopic or counter moment. The translational part
uses the exact thrust direction, as the paper's U_x, U_y, U_z do.

Both bound the rotation rates (body rates, or the paper model's Euler rates) at
:data:`RATE_MAX_RAD_S` after each step: the models' linear rotational damping is far too weak
for a tumbling airframe, and beyond this the integrators leave their stable range (a 10 N m
disturbance moment spun the full model past 2000 rad/s and blew its position up to 1e74 m);
normal flight stays two orders of magnitude below it (docs/model.md, "Defaults for what the
paper leaves out").
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass

from mavhexa.frames import (body_rates_from_euler, euler_from_quat, euler_rates_from_body,
                            quat_from_euler)
from mavhexa.model.integrate import INTEGRATORS
from mavhexa.model.rotors import HEXA_PLUS, Motor
from mavhexa.params import Airframe, Rotor

RATE_MAX_RAD_S = 100.0  # rotation rates are bounded here (about 16 rev/s)


def bound_rates(x: list[float], i: int) -> None:
    """Scale the rate vector x[i:i+3] down to RATE_MAX_RAD_S if it is longer (in place)."""
    r2 = x[i] * x[i] + x[i + 1] * x[i + 1] + x[i + 2] * x[i + 2]
    if r2 > RATE_MAX_RAD_S * RATE_MAX_RAD_S:
        s = RATE_MAX_RAD_S / math.sqrt(r2)
        x[i], x[i + 1], x[i + 2] = x[i] * s, x[i + 1] * s, x[i + 2] * s

POS, VEL, ATT = slice(0, 3), slice(3, 6), 6


@dataclass(frozen=True, slots=True)
class Kinematics:
    """The plant state in named, model-independent form."""

    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    euler_rad: tuple[float, float, float]
    rate_frd_rad_s: tuple[float, float, float]
    euler_rate_rad_s: tuple[float, float, float]
    omega_rad_s: tuple[float, ...]


class _Plant(ABC):
    """What both models share: constants, the rotor wrench, stepping and ground contact."""

    model = ""
    n_att = 0  # attitude + rate entries after pos/vel

    def __init__(self, airframe: Airframe, rotor: Rotor, motors: tuple[Motor, ...] = HEXA_PLUS):
        self.airframe, self.rotor, self.motors = airframe, rotor, motors
        kt, kq = airframe.kt_n_per_rad2_s2, airframe.kq_nm_per_rad2_s2
        pos = [m.position_frd_m(airframe.arm_m) for m in motors]
        self._roll_k = tuple(-y * kt for _, y in pos)
        self._pitch_k = tuple(x * kt for x, _ in pos)
        self._yaw_k = tuple(m.spin * kq for m in motors)
        self._spin = tuple(float(m.spin) for m in motors)
        self._kt, self._w_lo, self._w_hi = kt, rotor.omega_min_rad_s, rotor.omega_max_rad_s
        self.omega_index = 6 + self.n_att

    def rotor_wrench(self, omega) -> tuple[float, float, float, float]:
        """(thrust N, roll, pitch, yaw N m) of rotor speeds ``omega`` (rad/s), body frame."""
        w2 = [w * w for w in omega]
        return (self._kt * sum(w2), sum(k * v for k, v in zip(self._roll_k, w2)),
                sum(k * v for k, v in zip(self._pitch_k, w2)),
                sum(k * v for k, v in zip(self._yaw_k, w2)))

    def _accel_ned(self, x, thrust_n: float, c13: float, c23: float, c33: float, wind, force):
        a = self.airframe
        inv_m, kdm = 1.0 / a.mass_kg, a.drag_n_s_m / a.mass_kg
        tm = thrust_n * inv_m
        return (-tm * c13 - kdm * (x[3] - wind[0]) + force[0] * inv_m,
                -tm * c23 - kdm * (x[4] - wind[1]) + force[1] * inv_m,
                a.gravity_m_s2 - tm * c33 - kdm * (x[5] - wind[2]) + force[2] * inv_m)

    def clip_command(self, omega_cmd) -> list[float]:
        """The speeds the motors can turn at: [omega_min, omega_max], or 0 for a motor that is
        stopped (commanded 0: disarmed, or failed)."""
        lo, hi = self._w_lo, self._w_hi
        return [0.0 if w <= 0.0 else lo if w < lo else hi if w > hi else w for w in omega_cmd]

    def step(self, x: list[float], omega_cmd, env, dt_s: float, integrator: str = "rk4"
             ) -> tuple[list[float], bool]:
        """Advance ``x`` by ``dt_s``; returns (new state, on_ground)."""
        cmd = self.clip_command(omega_cmd)
        f = self.derivative_fn(cmd, env.wind_ned_m_s, env.force_ned_n, env.moment_ned_nm)
        x = INTEGRATORS[integrator](f, x, dt_s)
        self._post_step(x, cmd)
        if x[2] < 0.0:
            return x, False
        # ground contact: the legs carry it; it rests level, still, on z = 0
        yaw = self.kinematics(x).euler_rad[2]
        x[2] = 0.0
        x[3:6] = [0.0, 0.0, 0.0]
        x[6:self.omega_index] = self._rest_attitude(yaw)
        return x, True

    def initial_state(self, pos_ned_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0,
                      omega_rad_s: float = 0.0) -> list[float]:
        """At rest at ``pos_ned_m`` with heading ``yaw_rad`` and all rotors at ``omega_rad_s``."""
        return [*map(float, pos_ned_m), 0.0, 0.0, 0.0, *self._rest_attitude(yaw_rad),
                *([float(omega_rad_s)] * len(self.motors))]

    @abstractmethod
    def derivative_fn(self, cmd, wind, force, moment) -> Callable[[list[float]], list[float]]:
        """dx/dt as a function of x, with the inputs held."""

    @abstractmethod
    def _post_step(self, x, cmd) -> None:
        """Repair the state after an integration step (in place)."""

    @abstractmethod
    def _rest_attitude(self, yaw: float) -> list[float]:
        """Attitude and rate entries for sitting level with heading ``yaw``."""

    @abstractmethod
    def kinematics(self, x) -> Kinematics:
        """The state in named form."""


class FullPlant(_Plant):
    """Newton-Euler rigid body with rotor dynamics, gyroscopics and quaternion attitude."""

    model = "full"
    n_att = 7

    def derivative_fn(self, cmd, wind, force, moment):
        a, rotor = self.airframe, self.rotor
        jx, jy, jz = a.inertia_kg_m2
        kr, jr, inv_tau = a.damping_nm_s_rad, rotor.inertia_kg_m2, 1.0 / rotor.time_constant_s
        spin, wrench, accel = self._spin, self.rotor_wrench, self._accel_ned
        mx, my, mz = moment

        def f(x):
            qw, qx, qy, qz, p, q, r = x[6:13]
            omega = x[13:]
            dw = [(c - w) * inv_tau for c, w in zip(cmd, omega)]
            w_r = sum(s * w for s, w in zip(spin, omega))
            dw_r = sum(s * d for s, d in zip(spin, dw))
            thrust, m_p, m_q, m_r = wrench(omega)
            # third column of C_b^n, and C_n^b M_d (rows of C^T = columns of C)
            c13, c23, c33 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
            c11, c21, c31 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy)
            c12, c22, c32 = 2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qw * qx)
            mbx = c11 * mx + c21 * my + c31 * mz
            mby = c12 * mx + c22 * my + c32 * mz
            mbz = c13 * mx + c23 * my + c33 * mz
            ax, ay, az = accel(x, thrust, c13, c23, c33, wind, force)
            return [x[3], x[4], x[5], ax, ay, az,
                    0.5 * (-qx * p - qy * q - qz * r), 0.5 * (qw * p + qy * r - qz * q),
                    0.5 * (qw * q - qx * r + qz * p), 0.5 * (qw * r + qx * q - qy * p),
                    (m_p + (jy - jz) * q * r - kr * p + jr * w_r * q + mbx) / jx,
                    (m_q + (jz - jx) * p * r - kr * q - jr * w_r * p + mby) / jy,
                    (m_r + (jx - jy) * p * q - kr * r + jr * dw_r + mbz) / jz,
                    *dw]
        return f

    def _post_step(self, x, cmd) -> None:
        n = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
        x[6:10] = [x[6] / n, x[7] / n, x[8] / n, x[9] / n]
        bound_rates(x, 10)

    def _rest_attitude(self, yaw: float) -> list[float]:
        return [*quat_from_euler(0.0, 0.0, yaw), 0.0, 0.0, 0.0]

    def kinematics(self, x) -> Kinematics:
        quat = (x[6], x[7], x[8], x[9])
        euler = euler_from_quat(quat)
        rate = (x[10], x[11], x[12])
        return Kinematics((x[0], x[1], x[2]), (x[3], x[4], x[5]), quat, euler, rate,
                          euler_rates_from_body(euler[0], euler[1], rate), tuple(x[13:]))


class PaperPlant(_Plant):
    """The paper's reduced state-space model (Section 4), corrected."""

    model = "paper"
    n_att = 6

    def derivative_fn(self, cmd, wind, force, moment):
        a = self.airframe
        jx, jy, jz = a.inertia_kg_m2
        b1, b2, b3 = (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz
        c1, c2, c3 = -a.damping_nm_s_rad / jx, -a.damping_nm_s_rad / jy, -a.damping_nm_s_rad / jz
        thrust, m_p, m_q, m_r = self.rotor_wrench(cmd)
        accel = self._accel_ned
        zeros = [0.0] * len(cmd)

        def f(x):
            roll, pitch, yaw, dr, dp, dy = x[6:12]
            cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
            cy, sy = math.cos(yaw), math.sin(yaw)
            ax, ay, az = accel(x, thrust, cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp,
                               wind, force)
            return [x[3], x[4], x[5], ax, ay, az, dr, dp, dy,
                    (m_p + moment[0]) / jx + b1 * dp * dy + c1 * dr,
                    (m_q + moment[1]) / jy + b2 * dr * dy + c2 * dp,
                    (m_r + moment[2]) / jz + b3 * dr * dp + c3 * dy,
                    *zeros]
        return f

    def _post_step(self, x, cmd) -> None:
        bound_rates(x, 9)
        x[12:] = cmd  # no motor lag in the paper's model

    def _rest_attitude(self, yaw: float) -> list[float]:
        return [0.0, 0.0, yaw, 0.0, 0.0, 0.0]

    def kinematics(self, x) -> Kinematics:
        euler = (x[6], x[7], x[8])
        euler_rate = (x[9], x[10], x[11])
        return Kinematics((x[0], x[1], x[2]), (x[3], x[4], x[5]), quat_from_euler(*euler), euler,
                          body_rates_from_euler(euler[0], euler[1], euler_rate), euler_rate,
                          tuple(x[12:]))


PLANTS = {"full": FullPlant, "paper": PaperPlant}
