"""The rigid-body plant: the full 6-DOF model and the paper's reduced model, on the state buffer.

Both integrate the plant state (``st[S_X:]``, layouts below) under the rotor-speed commands
``st[S_CMD:]`` held over the step and the environment sample ``st[S_ENV:]`` (wind m/s, force
N, moment N m, all NED). Both rest on the ground at z = 0 instead of sinking through it.

Full model, state ``[pos_ned_m(3), vel_ned_m_s(3), quat_frd_to_ned(4), rate_frd_rad_s(3),
omega_rad_s(n)]``, with ``rate`` = (p, q, r) the body rate (FRD, rad/s) and ``w_i`` the rotor
speeds (rad/s, ``omega_rad_s``)::

    m a_ned   = m g e_z - C_b^n (0, 0, T) - k_t (v - v_wind) + F_d
    J drate   = M_T - rate x J rate - k_r rate + J_r w_r (q, -p, 0) + (0, 0, J_r dw_r) + C_n^b M_d
    dquat     = 1/2 quat * (0, rate)                (exact attitude kinematics, no S ~ I)
    dw_i      = (w_cmd_i - w_i) / tau               (first-order motor lag, w_cmd in limits)

with T = kT sum w_i^2, M_T from the frame table, w_r = sum s_i w_i, and ``quat_frd_to_ned``
(w, x, y, z) the rotation from the body to NED (v_ned = quat v_frd quat*).

Paper model, state ``[pos(3), vel(3), euler_rad(3), euler_rate_rad_s(3), omega(n)]``: the
paper's Section 4 state space with its typos corrected (corrections 3, 5, 6 in docs/model.md):
Euler accelerations = M_T / J + b_i (cross terms) - (k_r/J) rates + M_d / J, S = I, no motor lag
(omega follows the command at once), no gyroscopic or counter moment. The translational part
uses the exact thrust direction, as the paper's U_x, U_y, U_z do.

Both bound the rotation rates (body rates, or the paper model's Euler rates) at
:data:`RATE_MAX_RAD_S` after each step: the models' linear rotational damping is far too weak
for a tumbling airframe, and beyond this the integrators leave their stable range (a 10 N m
disturbance moment spun the full model past 2000 rad/s and blew its position up to 1e74 m);
normal flight stays two orders of magnitude below it (docs/model.md).
"""

from __future__ import annotations

import math

from mavhexa.core.flight.jit import kernel, standalone_kernel
from mavhexa.core.flight.layout import (
    C_B,
    C_DAMP_J,
    C_GRAV,
    C_INV_M,
    C_INV_TAU,
    C_JR,
    C_MODEL,
    C_N,
    C_NX,
    C_P_J,
    C_P_KDM,
    C_P_KR,
    C_RK2,
    C_ROTORS,
    C_SPIN,
    C_W_HI,
    C_W_LO,
    F_GROUND,
    K_EUL,
    K_EUL_RATE,
    K_OMEGA,
    K_POS,
    K_QUAT,
    K_RATE,
    K_TRIG,
    R_KT,
    R_PITCH,
    R_ROLL,
    R_YAW,
    S_CLIP,
    S_CMD,
    S_ENV,
    S_K1,
    S_K2,
    S_K3,
    S_K4,
    S_X,
    S_XN,
    S_XT,
    T_CP,
    T_CR,
    T_CY,
    T_SP,
    T_SR,
    T_SY,
    T_TP,
    Model,
)

RATE_MAX_RAD_S = 100.0  # rotation rates are bounded here (about 16 rev/s)
PAPER = float(Model.PAPER)


@kernel
def bound_rates(x, i):
    """Scale the rate vector x[i:i+3] down to RATE_MAX_RAD_S if it is longer (in place)."""
    r2 = x[i] * x[i] + x[i + 1] * x[i + 1] + x[i + 2] * x[i + 2]
    if r2 > RATE_MAX_RAD_S * RATE_MAX_RAD_S:
        s = RATE_MAX_RAD_S / math.sqrt(r2)
        x[i], x[i + 1], x[i + 2] = x[i] * s, x[i + 1] * s, x[i + 2] * s


@kernel
def rotor_wrench(w, at, c, k=C_ROTORS):
    """(thrust N, roll, pitch, yaw N m) of the rotor speeds w[at:at+n] (rad/s), body frame, by
    the rotor block at c[k] (the plant's; C_M_ROTORS: the controller's model of it)."""
    t, r, p, y = 0.0, 0.0, 0.0, 0.0
    for i in range(int(c[C_N])):
        w2 = w[at + i] * w[at + i]
        t += w2
        r += c[k + R_ROLL + i] * w2
        p += c[k + R_PITCH + i] * w2
        y += c[k + R_YAW + i] * w2
    return c[k + R_KT] * t, r, p, y


@kernel
def quat_from_euler(roll, pitch, yaw):
    """Quaternion (w, x, y, z) equal to C_b^n of the ZYX Euler angles (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@kernel
def yaw_from_quat(w, x, y, z):
    """The ZYX yaw (rad) of a unit quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@kernel
def body_moment_from_ned(qw, qx, qy, qz, mn, me, md):
    """C_n^b M: a NED vector in the body frame of the attitude quaternion."""
    c11, c21, c31 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz), 2 * (qx * qz - qw * qy)
    c12, c22, c32 = 2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz + qw * qx)
    c13, c23, c33 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)
    return (c11 * mn + c21 * me + c31 * md, c12 * mn + c22 * me + c32 * md,
            c13 * mn + c23 * me + c33 * md)


@kernel
def accel_ned(st, x, c, thrust, c13, c23, c33):
    """NED acceleration (m/s^2) of the state at x with thrust (N) along -z_b."""
    inv_m, kdm = c[C_INV_M], c[C_P_KDM]
    tm = thrust * inv_m
    e = S_ENV
    return (-tm * c13 - kdm * (st[x + 3] - st[e]) + st[e + 3] * inv_m,
            -tm * c23 - kdm * (st[x + 4] - st[e + 1]) + st[e + 4] * inv_m,
            c[C_GRAV] - tm * c33 - kdm * (st[x + 5] - st[e + 2]) + st[e + 5] * inv_m)


@kernel
def deriv_full(st, x, dx, c):
    """st[dx:] = d/dt of the full model's state at st[x:], under the held command st[S_CLIP:]."""
    qw, qx, qy, qz = st[x + 6], st[x + 7], st[x + 8], st[x + 9]
    p, q, r = st[x + 10], st[x + 11], st[x + 12]
    jx, jy, jz = c[C_P_J], c[C_P_J + 1], c[C_P_J + 2]
    kr, jr, inv_tau = c[C_P_KR], c[C_JR], c[C_INV_TAU]
    w_r, dw_r = 0.0, 0.0
    for i in range(int(c[C_N])):
        w = st[x + 13 + i]
        dw = (st[S_CLIP + i] - w) * inv_tau
        st[dx + 13 + i] = dw
        w_r += c[C_SPIN + i] * w
        dw_r += c[C_SPIN + i] * dw
    thrust, m_p, m_q, m_r = rotor_wrench(st, x + 13, c, C_ROTORS)
    c13, c23 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx)
    c33 = 1 - 2 * (qx * qx + qy * qy)
    e = S_ENV + 6
    mbx, mby, mbz = body_moment_from_ned(qw, qx, qy, qz, st[e], st[e + 1], st[e + 2])
    ax, ay, az = accel_ned(st, x, c, thrust, c13, c23, c33)
    st[dx], st[dx + 1], st[dx + 2] = st[x + 3], st[x + 4], st[x + 5]
    st[dx + 3], st[dx + 4], st[dx + 5] = ax, ay, az
    st[dx + 6] = 0.5 * (-qx * p - qy * q - qz * r)
    st[dx + 7] = 0.5 * (qw * p + qy * r - qz * q)
    st[dx + 8] = 0.5 * (qw * q - qx * r + qz * p)
    st[dx + 9] = 0.5 * (qw * r + qx * q - qy * p)
    st[dx + 10] = (m_p + (jy - jz) * q * r - kr * p + jr * w_r * q + mbx) / jx
    st[dx + 11] = (m_q + (jz - jx) * p * r - kr * q - jr * w_r * p + mby) / jy
    st[dx + 12] = (m_r + (jx - jy) * p * q - kr * r + jr * dw_r + mbz) / jz


@standalone_kernel
def deriv_paper(st, x, dx, c, thrust, m_p, m_q, m_r):
    """st[dx:] = d/dt of the paper model's state at st[x:]; (thrust, m_*) is the held
    command's rotor wrench (no motor lag)."""
    roll, pitch, yaw = st[x + 6], st[x + 7], st[x + 8]
    dr, dp, dy = st[x + 9], st[x + 10], st[x + 11]
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    ax, ay, az = accel_ned(st, x, c, thrust, cr * sp * cy + sr * sy, cr * sp * sy - sr * cy,
                           cr * cp)
    e = S_ENV + 6
    st[dx], st[dx + 1], st[dx + 2] = st[x + 3], st[x + 4], st[x + 5]
    st[dx + 3], st[dx + 4], st[dx + 5] = ax, ay, az
    st[dx + 6], st[dx + 7], st[dx + 8] = dr, dp, dy
    st[dx + 9] = (m_p + st[e]) / c[C_P_J] + c[C_B] * dp * dy + c[C_DAMP_J] * dr
    st[dx + 10] = (m_q + st[e + 1]) / c[C_P_J + 1] + c[C_B + 1] * dr * dy + c[C_DAMP_J + 1] * dp
    st[dx + 11] = (m_r + st[e + 2]) / c[C_P_J + 2] + c[C_B + 2] * dr * dp + c[C_DAMP_J + 2] * dy
    for i in range(int(c[C_N])):
        st[dx + 12 + i] = 0.0


@kernel
def deriv(st, x, dx, c, thrust, m_p, m_q, m_r):
    """The configured model's derivative."""
    if c[C_MODEL] == PAPER:
        deriv_paper(st, x, dx, c, thrust, m_p, m_q, m_r)
    else:
        deriv_full(st, x, dx, c)


@kernel
def stage(st, out, x, h, k, n):
    """st[out:] = st[x:] + h st[k:] over n entries (a Runge-Kutta stage point)."""
    for i in range(n):
        st[out + i] = st[x + i] + h * st[k + i]


@kernel
def integrate(st, c, dt):
    """One RK4 or RK2 (Heun, the paper's) step of the plant state into the x_new block."""
    n = int(c[C_NX])
    thrust, m_p, m_q, m_r = rotor_wrench(st, S_CLIP, c, C_ROTORS)  # the paper model's held wrench
    deriv(st, S_X, S_K1, c, thrust, m_p, m_q, m_r)
    if c[C_RK2] != 0.0:
        stage(st, S_XT, S_X, dt, S_K1, n)
        deriv(st, S_XT, S_K2, c, thrust, m_p, m_q, m_r)
        h2 = 0.5 * dt
        for i in range(n):
            st[S_XN + i] = st[S_X + i] + h2 * (st[S_K1 + i] + st[S_K2 + i])
        return
    h2 = 0.5 * dt
    stage(st, S_XT, S_X, h2, S_K1, n)
    deriv(st, S_XT, S_K2, c, thrust, m_p, m_q, m_r)
    stage(st, S_XT, S_X, h2, S_K2, n)
    deriv(st, S_XT, S_K3, c, thrust, m_p, m_q, m_r)
    stage(st, S_XT, S_X, dt, S_K3, n)
    deriv(st, S_XT, S_K4, c, thrust, m_p, m_q, m_r)
    h6 = dt / 6.0
    for i in range(n):
        st[S_XN + i] = st[S_X + i] + h6 * (st[S_K1 + i] + 2.0 * (st[S_K2 + i] + st[S_K3 + i])
                                           + st[S_K4 + i])


@standalone_kernel
def rest_attitude(st, x, c, yaw):
    """Attitude and rate entries at st[x:] for sitting level with heading yaw (rad)."""
    if c[C_MODEL] == PAPER:
        st[x + 6], st[x + 7], st[x + 8] = 0.0, 0.0, yaw
        st[x + 9], st[x + 10], st[x + 11] = 0.0, 0.0, 0.0
    else:
        st[x + 6], st[x + 7], st[x + 8], st[x + 9] = quat_from_euler(0.0, 0.0, yaw)
        st[x + 10], st[x + 11], st[x + 12] = 0.0, 0.0, 0.0


@kernel
def step(st, c, dt):
    """Advance the plant by dt (s) under the commands st[S_CMD:] and the sample st[S_ENV:].

    Returns False, keeping the state, if the new one is not finite (the NaN guard); else
    True, with the ground flag set.
    """
    paper = c[C_MODEL] == PAPER
    nx, n = int(c[C_NX]), int(c[C_N])
    lo, hi = c[C_W_LO], c[C_W_HI]
    for i in range(n):  # what the motors can turn at; a stopped motor (0) stays stopped
        w = st[S_CMD + i]
        st[S_CLIP + i] = 0.0 if w <= 0.0 else lo if w < lo else hi if w > hi else w
    integrate(st, c, dt)
    x = S_XN
    if paper:
        for i in range(n):
            st[x + 12 + i] = st[S_CLIP + i]
    else:
        norm = math.sqrt(st[x + 6] * st[x + 6] + st[x + 7] * st[x + 7] + st[x + 8] * st[x + 8]
                         + st[x + 9] * st[x + 9])
        for i in range(6, 10):
            st[x + i] = st[x + i] / norm
    bound_rates(st, x + (9 if paper else 10))
    ground = not st[x + 2] < 0.0
    if ground:  # the legs carry it: level, still, on z = 0
        yaw = st[x + 8] if paper else yaw_from_quat(st[x + 6], st[x + 7], st[x + 8], st[x + 9])
        st[x + 2], st[x + 3], st[x + 4], st[x + 5] = 0.0, 0.0, 0.0, 0.0
        rest_attitude(st, x, c, yaw)
    for i in range(nx):
        if not math.isfinite(st[x + i]):
            return False
    for i in range(nx):
        st[S_X + i] = st[x + i]
    st[F_GROUND] = 1.0 if ground else 0.0
    return True


@kernel
def kinematics(st, c):
    """The plant state in named form, into the kin block (both models alike), with the trig of
    the attitude that the controller uses (each computed once per tick)."""
    x = S_X
    for i in range(6):
        st[K_POS + i] = st[x + i]
    if c[C_MODEL] == PAPER:
        roll, pitch, yaw = st[x + 6], st[x + 7], st[x + 8]
        dr, dp, dy = st[x + 9], st[x + 10], st[x + 11]
        st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2], st[K_QUAT + 3] = quat_from_euler(roll, pitch, yaw)
        st[K_EUL], st[K_EUL + 1], st[K_EUL + 2] = roll, pitch, yaw
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        st[K_RATE], st[K_RATE + 1], st[K_RATE + 2] = body_rates_from_euler(cr, sr, cp, sp, dr, dp, dy)
        st[K_EUL_RATE], st[K_EUL_RATE + 1], st[K_EUL_RATE + 2] = dr, dp, dy
        tp = math.tan(pitch)
        st[T_CR], st[T_SR], st[T_CP], st[T_SP], st[T_TP] = cr, sr, cp, sp, tp
        st[T_CY], st[T_SY] = math.cos(yaw), math.sin(yaw)
        omega = x + 12
    else:
        named_attitude(st, K_QUAT, K_TRIG, st[x + 6], st[x + 7], st[x + 8], st[x + 9], st[x + 10],
                       st[x + 11], st[x + 12])
        omega = x + 13
    for i in range(int(c[C_N])):
        st[K_OMEGA + i] = st[omega + i]


@kernel
def named_attitude(st, at, trig, w, qx, qy, qz, p, q, r):
    """A quaternion (body to NED) and body rates (FRD, rad/s) in named form at ``at`` (quat
    4, Euler angles 3, rates 3, Euler rates 3: the kin block's order) and their trig at
    ``trig`` (cos, sin of roll; cos, sin, tan of pitch; cos, sin of yaw)."""
    roll = math.atan2(2.0 * (w * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    sp = 2.0 * (w * qy - qz * qx)
    pitch = math.asin(-1.0 if sp < -1.0 else 1.0 if sp > 1.0 else sp)
    yaw = yaw_from_quat(w, qx, qy, qz)
    st[at], st[at + 1], st[at + 2], st[at + 3] = w, qx, qy, qz
    st[at + 4], st[at + 5], st[at + 6] = roll, pitch, yaw
    st[at + 7], st[at + 8], st[at + 9] = p, q, r
    cr, sr = math.cos(roll), math.sin(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    st[at + 10] = p + (sr * q + cr * r) * tp
    st[at + 11] = cr * q - sr * r
    st[at + 12] = (sr * q + cr * r) / cp
    st[trig], st[trig + 1], st[trig + 2], st[trig + 3], st[trig + 4] = cr, sr, cp, math.sin(pitch), tp
    st[trig + 5], st[trig + 6] = math.cos(yaw), math.sin(yaw)


@kernel
def body_rates_from_euler(cr, sr, cp, sp, dr, dp, dy):
    """S^-1 @ (dr, dp, dy): body rates (rad/s) from Euler rates, given cos/sin of roll, pitch."""
    return dr - sp * dy, cr * dp + sr * cp * dy, -sr * dp + cr * cp * dy
