"""Rotors: thrust and torque of a frame's motors, and its allocation matrix.

The geometry is the frame table (:mod:`mavhexa.core.model.motors`); the allocation matrix B maps
``omega^2`` ((rad/s)^2) of each rotor to the body wrench ``(thrust_n, roll_nm, pitch_nm,
yaw_nm)``, thrust along -z_b (up at hover) and moments about the FRD axes. The core's mixer
(:mod:`mavhexa.core.flight.mixer`) inverts it.
"""

from __future__ import annotations

import math

import numpy as np

from mavhexa.core.model.motors import CCW, CW, HEXA_PLUS, Motor  # noqa: F401  (re-exported)
from mavhexa.core.params import Airframe, Config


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


def max_thrust_n(config: Config) -> float:
    """Total thrust (N) of the configured frame's rotors all at SIM_MOT_WMAX."""
    a = config.airframe
    return thrust_n(a, config.rotor.omega_max_rad_s, len(a.motors))


def hover_speed_rad_s(airframe: Airframe, n_rotors: int = 6) -> float:
    """Rotor speed at which n equal rotors carry the weight, rad/s."""
    return math.sqrt(airframe.mass_kg * airframe.gravity_m_s2 / (n_rotors * airframe.kt_n_per_rad2_s2))
