"""Rotors: the motor table, thrust and torque, the allocation matrix and the mixer.

The geometry is data. ``HEXA_PLUS`` lists the paper's motors 1..6 by azimuth (clockwise from
the nose, seen from above) and spin. A CCW rotor (spin +1) pushes the body clockwise seen from
above, which is +yaw in FRD. Everything else (positions, the 4x6 allocation matrix, its
pseudo-inverses with any rotor failed) is computed from the table.

Wrench convention: ``(thrust_n, roll_nm, pitch_nm, yaw_nm)`` with thrust along -z_b (up at
hover) and moments about the FRD axes. Mixer variables are ``omega^2`` in (rad/s)^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mavhexa.params import Airframe, Rotor

CCW, CW = +1, -1


@dataclass(frozen=True, slots=True)
class Motor:
    """One rotor: paper number, azimuth from the nose clockwise seen from above (rad), spin."""

    number: int
    azimuth_rad: float
    spin: int

    def position_frd_m(self, arm_m: float) -> tuple[float, float]:
        """(x, y) of the rotor hub in the body frame, m."""
        return (arm_m * math.cos(self.azimuth_rad), arm_m * math.sin(self.azimuth_rad))


#: The paper's "plus" hexacopter (moment equations read in FRD, motor 1 at the nose).
HEXA_PLUS: tuple[Motor, ...] = tuple(
    Motor(n, math.radians(az), spin) for n, az, spin in (
        (1, 0.0, CCW), (2, 180.0, CW), (3, 300.0, CW),
        (4, 120.0, CCW), (5, 60.0, CW), (6, 240.0, CCW)))


def allocation_matrix(airframe: Airframe, motors: tuple[Motor, ...] = HEXA_PLUS) -> np.ndarray:
    """B (4 x n): wrench = B @ omega^2, rows thrust, roll, pitch, yaw.

    Thrust kT w^2 along -z_b at (x, y) gives roll -y kT w^2 and pitch +x kT w^2; the drag
    torque gives yaw spin kQ w^2.
    """
    kt, kq = airframe.kt_n_per_rad2_s2, airframe.kq_nm_per_rad2_s2
    cols = []
    for m in motors:
        x, y = m.position_frd_m(airframe.arm_m)
        cols.append((kt, -y * kt, x * kt, m.spin * kq))
    return np.array(cols).T


def paper_allocation_matrix(airframe: Airframe) -> np.ndarray:
    """The paper's 4x6 matrix [U_p, U_q, U_r, U_z] = M omega^2 (Section 4).

    With the corrections of correction 5 in docs/model.md: a_psi = kQ / J_z (no l, no 1/2), and the
    hover value a_z = kT / m (cos(roll) cos(pitch) = 1).
    """
    a = airframe
    kt, kq, l = a.kt_n_per_rad2_s2, a.kq_nm_per_rad2_s2, a.arm_m
    a_phi = math.sqrt(3.0) * l * kt / (2.0 * a.ixx_kg_m2)
    a_theta = l * kt / (2.0 * a.iyy_kg_m2)
    a_psi = kq / a.izz_kg_m2
    a_z = kt / a.mass_kg
    return np.array([
        [0, 0, a_phi, -a_phi, -a_phi, a_phi],
        [2 * a_theta, -2 * a_theta, a_theta, -a_theta, a_theta, -a_theta],
        [a_psi, -a_psi, -a_psi, a_psi, -a_psi, a_psi],
        [a_z] * 6,
    ])


def thrust_n(airframe: Airframe, omega_rad_s: float, n_rotors: int = len(HEXA_PLUS)) -> float:
    """Total thrust of n rotors all turning at ``omega_rad_s``, N."""
    return n_rotors * airframe.kt_n_per_rad2_s2 * omega_rad_s ** 2


def hover_speed_rad_s(airframe: Airframe, n_rotors: int = 6) -> float:
    """Rotor speed at which n equal rotors carry the weight, rad/s."""
    return math.sqrt(airframe.mass_kg * airframe.gravity_m_s2 / (n_rotors * airframe.kt_n_per_rad2_s2))


@dataclass(frozen=True, slots=True)
class MixResult:
    """What the mixer commanded and how much of the demand it could honour."""

    omega_cmd_rad_s: tuple[float, ...]
    wrench: tuple[float, float, float, float]  # achieved (thrust N, roll, pitch, yaw N m)
    thrust_scale: float  # 1 = thrust as asked
    attitude_scale: float  # 1 = roll/pitch moments as asked
    yaw_scale: float  # 1 = yaw moment as asked

    @property
    def saturated(self) -> bool:
        return self.thrust_scale != 1.0 or self.attitude_scale != 1.0 or self.yaw_scale != 1.0


class Mixer:
    """Allocation with saturation: minimum-norm, then redistributed, then by priority.

    1. The minimum-norm solution omega^2 = B^+ w; if inside its bounds, done.
    2. Redistributed pseudo-inverse: rotors that leave their bounds are pinned there and the
       rest re-solved, which uses the null space of B (needed with a rotor out).
    3. If the full wrench is out of reach, yaw goes first: solve thrust, roll and pitch with
       yaw free, then move yaw as far towards the demand as still fits.
    4. If thrust and roll/pitch alone are out of reach: keep roll/pitch, shift thrust, and
       only then scale roll/pitch down.

    A failed rotor is pinned at zero in every step.
    """

    def __init__(self, airframe: Airframe, rotor: Rotor, motors: tuple[Motor, ...] = HEXA_PLUS):
        self.motors = motors
        self.matrix = allocation_matrix(airframe, motors)
        self._rows = tuple(tuple(r) for r in self.matrix.tolist())
        self._scale = tuple(float(abs(r).max()) * rotor.omega_max_rad_s ** 2 for r in self.matrix)
        self._lo = rotor.omega_min_rad_s ** 2
        self._hi = rotor.omega_max_rad_s ** 2
        self._pinv: dict[tuple, tuple[tuple[float, ...], ...]] = {}
        self.set_failed(())

    def set_failed(self, motor_indices) -> None:
        """Re-solve the allocation without the given rotors (0-based indices)."""
        self.failed = frozenset(int(i) for i in motor_indices)
        self._bounds = tuple((0.0, 0.0) if i in self.failed else (self._lo, self._hi)
                             for i in range(len(self.motors)))
        self._fast = self._pinv_for((0, 1, 2, 3), self.failed)

    def _pinv_for(self, rows: tuple[int, ...], pinned) -> tuple[tuple[float, ...], ...]:
        """Pseudo-inverse of the given rows of B with the pinned columns removed (cached)."""
        key = (rows, frozenset(pinned))
        if key not in self._pinv:
            b = self.matrix[list(rows)].copy()
            b[:, sorted(key[1])] = 0.0
            self._pinv[key] = tuple(tuple(row) for row in np.linalg.pinv(b).tolist())
        return self._pinv[key]

    def mix(self, thrust_n: float, roll_nm: float, pitch_nm: float, yaw_nm: float) -> MixResult:
        """Rotor speed commands (rad/s) for a body wrench, saturating by priority."""
        u = [r0 * thrust_n + r1 * roll_nm + r2 * pitch_nm + r3 * yaw_nm for r0, r1, r2, r3 in self._fast]
        if all(lo <= v <= hi for v, (lo, hi) in zip(u, self._bounds)):  # the common case
            return MixResult(tuple(math.sqrt(v) for v in u), (thrust_n, roll_nm, pitch_nm, yaw_nm),
                             1.0, 1.0, 1.0)
        u, scales = self._saturated((thrust_n, roll_nm, pitch_nm, yaw_nm))
        u = [min(max(v, lo), hi) for v, (lo, hi) in zip(u, self._bounds)]
        wrench = tuple(sum(c * v for c, v in zip(row, u)) for row in self._rows)
        return MixResult(tuple(math.sqrt(v) for v in u), wrench, *scales)  # type: ignore[arg-type]

    def _solve(self, wrench, rows=(0, 1, 2, 3)) -> list[float] | None:
        """Redistributed pseudo-inverse: omega^2 in bounds meeting ``wrench`` on ``rows``, or None."""
        n = len(self.motors)
        pinned = {i: 0.0 for i in self.failed}
        b = [self._rows[r] for r in rows]
        for _ in range(n + 1):
            pinv = self._pinv_for(rows, pinned)
            rest = [w - sum(row[i] * v for i, v in pinned.items()) for w, row in zip(wrench, b)]
            u = [pinned[i] if i in pinned else sum(c * r for c, r in zip(pinv[i], rest))
                 for i in range(n)]
            out = {i: min(max(v, self._lo), self._hi) for i, v in enumerate(u)
                   if i not in pinned and not self._lo <= v <= self._hi}
            if not out:
                achieved = [sum(c * v for c, v in zip(row, u)) for row in b]
                ok = all(abs(a - w) <= 1e-6 * self._scale[r] for a, w, r in zip(achieved, wrench, rows))
                return u if ok else None
            pinned.update(out)
        return None

    def _saturated(self, demand):
        full = self._solve(demand)
        if full is not None:
            return full, (1.0, 1.0, 1.0)
        thrust_n, roll_nm, pitch_nm, yaw_nm = demand
        free_yaw = self._solve(demand[:3], rows=(0, 1, 2))
        if free_yaw is not None:  # yaw free fits: move yaw from there towards the demand
            yaw0 = sum(c * v for c, v in zip(self._rows[3], free_yaw))
            best, lo_s, hi_s = free_yaw, 0.0, 1.0
            for _ in range(12):
                mid = 0.5 * (lo_s + hi_s)
                u = self._solve((thrust_n, roll_nm, pitch_nm, yaw0 + mid * (yaw_nm - yaw0)))
                if u is None:
                    hi_s = mid
                else:
                    best, lo_s = u, mid
            achieved = yaw0 + lo_s * (yaw_nm - yaw0)
            return best, (1.0, 1.0, achieved / yaw_nm if yaw_nm else 1.0)
        # roll/pitch first: the thrust that best fits them, then shrink them if none does
        u_t = [row[0] * thrust_n for row in self._fast]
        u_rp = [row[1] * roll_nm + row[2] * pitch_nm for row in self._fast]
        attitude_scale = 1.0
        window = _thrust_window(u_t, u_rp, self._bounds)
        if window is None:
            lo_s, hi_s = 0.0, 1.0
            for _ in range(20):
                mid = 0.5 * (lo_s + hi_s)
                if _thrust_window(u_t, [mid * v for v in u_rp], self._bounds) is None:
                    hi_s = mid
                else:
                    lo_s = mid
            attitude_scale = lo_s
            u_rp = [lo_s * v for v in u_rp]
            window = _thrust_window(u_t, u_rp, self._bounds) or (0.0, 0.0)
        thrust_scale = min(max(1.0, window[0]), window[1])
        return [thrust_scale * a + b for a, b in zip(u_t, u_rp)], (thrust_scale, attitude_scale, 0.0)


def _thrust_window(a, b, bounds):
    """Interval of thrust scales beta >= 0 with lo <= beta a + b <= hi for all rotors, or None."""
    eps = 1e-9 * max(abs(v) for v in a)
    tol = 1e-9 * max(hi for _, hi in bounds)
    blo, bhi = 0.0, math.inf
    for ai, bi, (lo, hi) in zip(a, b, bounds):
        if ai > eps:
            blo, bhi = max(blo, (lo - bi) / ai), min(bhi, (hi - bi) / ai)
        elif ai < -eps:
            blo, bhi = max(blo, (hi - bi) / ai), min(bhi, (lo - bi) / ai)
        elif not (lo - tol <= bi <= hi + tol):
            return None
    return (blo, bhi) if blo <= bhi * (1.0 + 1e-12) else None

