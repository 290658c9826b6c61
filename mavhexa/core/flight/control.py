"""The two-level controller: outer (x, y, z) laws, the tilt link, inner (roll, pitch, yaw) laws.

The outer level asks for a thrust acceleration in NED; :func:`~mavhexa.core.flight.guidance.thrust_and_tilt`
turns it into the thrust and the roll/pitch set points, which pass through the attitude command
filters; the inner level asks for Euler-angle accelerations, which :func:`moment` turns into
body moments by inverting the rigid-body model. Two structures share all of it:

- ``Controller.SMC``: a sliding-mode law per axis (:mod:`mavhexa.core.flight.laws`: first-order or
  super-twisting, chosen per axis), with the disturbance fed forward (none, the true one, or
  the observers' estimate);
- ``Controller.PID``: the cascaded baseline in the style of ArduPilot's copter controllers:
  position P -> velocity PID -> thrust acceleration -> angle P -> body-rate PID ->
  moment = J * angular acceleration, no feed-forward (its integrators take the disturbance
  out). The sliding surfaces are reported for it too, with the SMC's lambdas, as tracking-error
  metrics.

The disturbance observers (Chen's first-order nonlinear observer per component,
d_hat = z + L v, dz/dt = -L (f + d_hat)) run under both: one on the NED velocity (m/s^2: F_d/m
plus the wind's drag), one on the rates (rad/s^2: J^-1 C_n^b M_d plus unmodelled gyroscopic
terms); they are reset while landed, where contact forces act.

With the paper's plant the inner loop uses its simplification S = I (Euler rates as the
rotational velocity); with the full model, the exact Euler kinematics.
"""

from __future__ import annotations

import math

from mavhexa.core.flight import laws
from mavhexa.core.flight.guidance import attitude_filter, clamp, thrust_and_tilt, wrap_pi
from mavhexa.core.flight.jit import kernel, standalone_kernel
from mavhexa.core.flight.layout import (
    C_CONTROLLER,
    C_COS_TILT,
    C_FF,
    C_FILT_W,
    C_GAINS,
    C_GRAV,
    C_J,
    C_KDM,
    C_KR,
    C_LAW,
    C_M_ROTORS,
    C_MASS,
    C_MIN_UP,
    C_MODEL,
    C_OBS_GAIN,
    C_PID,
    C_SWITCH,
    C_TAN_TILT,
    C_THRUST_MAX,
    F_GROUND,
    GAIN_STRIDE,
    K_OMEGA,
    K_QUAT,
    N_CP,
    N_CR,
    N_CY,
    N_EUL,
    N_EUL_RATE,
    N_POS,
    N_QUAT,
    N_RATE,
    N_SP,
    N_SR,
    N_SY,
    N_TP,
    N_VEL,
    O_ATT_RATE,
    O_ATT_SP,
    O_D_ACC,
    O_D_ANG,
    O_MOMENT,
    O_SURF,
    O_THRUST,
    O_U_ANG,
    O_U_THRUST,
    OBS_ANG,
    OBS_LIN,
    P_ANGLE_RP,
    P_ANGLE_YAW,
    P_POS_XY,
    P_POS_Z,
    P_RATE_RP,
    P_RATE_YAW,
    P_VEL_XY,
    P_VEL_Z,
    P_VMAX_XY,
    P_VMAX_Z,
    S_ACC,
    S_ENV,
    S_FILTER,
    S_LAW,
    S_OBS,
    S_OUT,
    S_PID,
    S_SHAPER,
    S_SP,
    S_TRUTH,
    SP_ATTITUDE,
    SP_PITCH,
    SP_ROLL,
    SP_THRUST,
    Controller,
    Feedforward,
    Law,
    Model,
    Switching,
)
from mavhexa.core.flight.plant import body_moment_from_ned, body_rates_from_euler, rotor_wrench

PAPER, PID = float(Model.PAPER), float(Controller.PID)
STA, SIGN = float(Law.STA), float(Switching.SIGN)
FF_ORACLE, FF_ESTIMATED = float(Feedforward.ORACLE), float(Feedforward.ESTIMATED)


@standalone_kernel
def reset(st):
    """Forget the internal state: filters at the current attitude, observers and integrals zero
    (the shapers are the caller's)."""
    for i in range(2):
        f = S_FILTER + 3 * i
        st[f], st[f + 1], st[f + 2] = st[N_EUL + i], 0.0, 0.0
    for i in range(14):
        st[S_OBS + i] = 0.0
    for i in range(6):
        st[S_LAW + i] = 0.0
    for i in range(18):
        st[S_PID + i] = 0.0


@kernel
def disturbance_truth(st, c):
    """The true lumped disturbances in the observers' coordinates, into the truth block:
    F_d / m + (k_t / m) v_wind (m/s^2), and J^-1 C_n^b M_d (full model) or M_d / J about the
    Euler axes (paper) (rad/s^2)."""
    e = S_ENV
    mass, k = c[C_MASS], c[C_KDM]
    for i in range(3):
        st[S_TRUTH + i] = st[e + 3 + i] / mass + k * st[e + i]
    mn, me, md = st[e + 6], st[e + 7], st[e + 8]
    if c[C_MODEL] != PAPER:
        mn, me, md = body_moment_from_ned(st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2],
                                          st[K_QUAT + 3], mn, me, md)  # the truth's attitude
    st[S_TRUTH + 3], st[S_TRUTH + 4], st[S_TRUTH + 5] = mn / c[C_J], me / c[C_J + 1], md / c[C_J + 2]


@kernel
def drift(c, p, q, r):
    """J^-1 (w x J w + k_r w): the modelled rotational acceleration lost to drift, rad/s^2."""
    jx, jy, jz, kr = c[C_J], c[C_J + 1], c[C_J + 2], c[C_KR]
    return (((jz - jy) * q * r + kr * p) / jx, ((jx - jz) * p * r + kr * q) / jy,
            ((jy - jx) * p * q + kr * r) / jz)


@kernel
def observer(st, at, gain, m0, m1, m2, f0, f1, f2, dt):
    """Advance the observer st[at:at+7] = (z 3, estimate 3, started) by dt (s), measured signal
    (m0, m1, m2), its modelled rate of change (f0, f1, f2)."""
    if st[at + 6] == 0.0:
        st[at], st[at + 1], st[at + 2], st[at + 6] = -gain * m0, -gain * m1, -gain * m2, 1.0
    h = dt * gain
    st[at] -= h * (f0 + st[at + 3])
    st[at + 1] -= h * (f1 + st[at + 4])
    st[at + 2] -= h * (f2 + st[at + 5])
    st[at + 3] = st[at] + gain * m0
    st[at + 4] = st[at + 1] + gain * m1
    st[at + 5] = st[at + 2] + gain * m2


@kernel
def observe(st, c, dt, ri):
    """Run both observers on the measured rotor wrench; ``ri``: where the rates are in st."""
    if st[F_GROUND] != 0.0:
        for i in range(14):
            st[S_OBS + i] = 0.0
        return
    thrust, m_p, m_q, m_r = rotor_wrench(st, K_OMEGA, c, C_M_ROTORS)  # by the model's rotors
    qw, qx, qy, qz = st[N_QUAT], st[N_QUAT + 1], st[N_QUAT + 2], st[N_QUAT + 3]
    tm = thrust / c[C_MASS]
    v0, v1, v2 = st[N_VEL], st[N_VEL + 1], st[N_VEL + 2]
    k = c[C_KDM]
    observer(st, OBS_LIN, c[C_OBS_GAIN], v0, v1, v2,
             -tm * 2 * (qx * qz + qw * qy) - k * v0,
             -tm * 2 * (qy * qz - qw * qx) - k * v1,
             c[C_GRAV] - tm * (1 - 2 * (qx * qx + qy * qy)) - k * v2, dt)
    p, q, r = st[ri], st[ri + 1], st[ri + 2]
    d0, d1, d2 = drift(c, p, q, r)
    observer(st, OBS_ANG, c[C_OBS_GAIN + 1], p, q, r, m_p / c[C_J] - d0, m_q / c[C_J + 1] - d1,
             m_r / c[C_J + 2] - d2, dt)


@kernel
def sliding(st, c, axis, e, de, acc_ref, dt):
    """Axis ``axis`` (0..5: x y z roll pitch yaw) of the sliding-mode controller: its surface S
    into the control block, and acc_ref + lam de + (its law's term) returned."""
    g = C_GAINS + GAIN_STRIDE * axis
    lam = c[g]
    s = de + lam * e
    st[S_OUT + O_SURF + axis] = s
    if c[C_LAW + axis] == STA:
        w = laws.sta(s, c[g + 3], c[g + 4], st, S_LAW + axis, dt)
        if axis >= 3:  # the command filter's acceleration is left to v (see laws)
            acc_ref = 0.0
    else:
        w = laws.smc(s, c[g + 1], c[g + 2], c[C_SWITCH] == SIGN)
    return acc_ref + lam * de + w


@kernel
def tilt(st, c, dt):
    """The thrust (N) for the acc block's thrust acceleration, and the attitude command filters
    advanced towards its roll and pitch set points; a given attitude (within the tilt limit)
    and a given thrust (a fraction of the maximum, tilt-compensated) take their places."""
    thrust, roll_d, pitch_d = thrust_and_tilt(
        st[S_ACC], st[S_ACC + 1], st[S_ACC + 2], st[N_CY], st[N_SY], st[N_CR], st[N_CP],
        c[C_MASS], c[C_TAN_TILT], c[C_COS_TILT], c[C_MIN_UP])
    if st[S_SP + SP_ATTITUDE] != 0.0:
        roll_d, pitch_d = limit_tilt(st[S_SP + SP_ROLL], st[S_SP + SP_PITCH], c[C_COS_TILT])
        if st[S_SP + SP_THRUST] >= 0.0:
            level = st[N_CR] * st[N_CP]
            level = c[C_COS_TILT] if c[C_COS_TILT] > level else level
            thrust = st[S_SP + SP_THRUST] * c[C_THRUST_MAX] / level
    w = c[C_FILT_W]
    e = math.exp(-w * dt)
    attitude_filter(st, S_FILTER, w, roll_d, dt, e)
    attitude_filter(st, S_FILTER + 3, w, pitch_d, dt, e)
    return thrust


@standalone_kernel
def limit_tilt(roll, pitch, cos_tilt_max):
    """(roll, pitch) rad scaled down together until cos(roll) cos(pitch) >= cos_tilt_max."""
    if math.cos(roll) * math.cos(pitch) >= cos_tilt_max:
        return roll, pitch
    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if math.cos(mid * roll) * math.cos(mid * pitch) >= cos_tilt_max:
            lo = mid
        else:
            hi = mid
    return lo * roll, lo * pitch


@kernel
def attitude_error(st, axis):
    """(set point, its rate, its acceleration, error, error rate) of Euler axis 0..2; yaw's
    set point is the yaw reference, and its error is wrapped."""
    at = S_FILTER + 3 * axis if axis < 2 else S_SHAPER + 9
    e = st[at] - st[N_EUL + axis]
    if axis == 2:
        e = wrap_pi(e)
    return st[at], st[at + 1], st[at + 2], e, st[at + 1] - st[N_EUL_RATE + axis]


@kernel
def moment(st, c, e0, e1, e2, paper, d_ang):
    """Body moment (N m) into the control block that gives the Euler-angle acceleration
    (e0, e1, e2) rad/s^2, less the disturbance st[d_ang:] (d_ang < 0: none).

    Exact: dOmega = S^-1 (euler_acc - dS Omega), M = J (dOmega - d_ang) + Omega x J Omega
    + k_r Omega. With the paper's model, S = I and Omega is the Euler rate vector.
    """
    ri = N_EUL_RATE if paper else N_RATE
    p, q, r = st[ri], st[ri + 1], st[ri + 2]
    if paper:
        dw0, dw1, dw2 = e0, e1, e2
    else:
        dr, dp = st[N_EUL_RATE], st[N_EUL_RATE + 1]
        sr, cr, cp, tp, sp = st[N_SR], st[N_CR], st[N_CP], st[N_TP], st[N_SP]
        a_, b_ = sr * q + cr * r, cr * q - sr * r
        dw0, dw1, dw2 = body_rates_from_euler(
            cr, sr, cp, sp, e0 - (dr * b_ * tp + a_ * dp / (cp * cp)), e1 - -dr * a_,
            e2 - (dr * b_ / cp + a_ * dp * tp / cp))
    d0, d1, d2 = drift(c, p, q, r)
    o = S_OUT + O_MOMENT
    for i in range(3):
        dw = dw0 if i == 0 else dw1 if i == 1 else dw2
        dr_i = d0 if i == 0 else d1 if i == 1 else d2
        st[o + i] = c[C_J + i] * (dw - (st[d_ang + i] if d_ang >= 0 else 0.0) + dr_i)


@kernel
def output(st, c, thrust):
    """The rest of the control block: thrust, U as the paper defines it (U_x, U_y, U_z the
    thrust acceleration NED, U_p, U_q, U_r = M / J), attitude set points, observer estimates."""
    o = S_OUT
    cr, sr, cp, sp, cy, sy = st[N_CR], st[N_SR], st[N_CP], st[N_SP], st[N_CY], st[N_SY]
    tm = thrust / c[C_MASS]
    st[o + O_THRUST] = thrust
    st[o + O_U_THRUST] = -tm * (cr * sp * cy + sr * sy)
    st[o + O_U_THRUST + 1] = -tm * (cr * sp * sy - sr * cy)
    st[o + O_U_THRUST + 2] = -tm * cr * cp
    for i in range(3):
        st[o + O_U_ANG + i] = st[o + O_MOMENT + i] / c[C_J + i]
        at = S_FILTER + 3 * i if i < 2 else S_SHAPER + 9
        st[o + O_ATT_SP + i], st[o + O_ATT_RATE + i] = st[at], st[at + 1]
        st[o + O_D_ACC + i], st[o + O_D_ANG + i] = st[OBS_LIN + 3 + i], st[OBS_ANG + 3 + i]


@kernel
def update_smc(st, c, dt, paper):
    """The sliding-mode controller: six laws in two levels, with feed-forward."""
    ff = c[C_FF]
    d_acc, d_ang = -1, -1
    if ff == FF_ESTIMATED:
        d_acc, d_ang = OBS_LIN + 3, OBS_ANG + 3
    elif ff == FF_ORACLE:
        d_acc, d_ang = S_TRUTH, S_TRUTH + 3
    for i in range(3):
        sh = S_SHAPER + 3 * i
        a = sliding(st, c, i, st[sh] - st[N_POS + i], st[sh + 1] - st[N_VEL + i], st[sh + 2], dt)
        st[S_ACC + i] = a + c[C_KDM] * st[N_VEL + i] - (st[d_acc + i] if d_acc >= 0 else 0.0)
    st[S_ACC + 2] -= c[C_GRAV]
    thrust = tilt(st, c, dt)
    for i in range(3):
        _, _, sp_acc, e, de = attitude_error(st, i)
        st[S_ACC + i] = sliding(st, c, 3 + i, e, de, sp_acc, dt)
    moment(st, c, st[S_ACC], st[S_ACC + 1], st[S_ACC + 2], paper, d_ang)
    output(st, c, thrust)


@standalone_kernel
def rate_demand(st, c, axis):
    """The angle P stage of Euler axis 0..2: the Euler-rate demand (rad/s); its surface (with the
    SMC's lambda) into the control block."""
    _, sp_rate, _, e, de = attitude_error(st, axis)
    st[S_OUT + O_SURF + 3 + axis] = de + c[C_GAINS + GAIN_STRIDE * (3 + axis)] * e
    return sp_rate + c[C_PID + (P_ANGLE_YAW if axis == 2 else P_ANGLE_RP)] * e


@standalone_kernel
def update_pid(st, c, dt, paper):
    """The cascaded PID baseline."""
    if st[F_GROUND] != 0.0:
        for i in range(18):
            st[S_PID + i] = 0.0
    g = C_PID
    for i in range(3):
        e = st[S_SHAPER + 3 * i] - st[N_POS + i]
        ref_vel, vel = st[S_SHAPER + 3 * i + 1], st[N_VEL + i]
        kp = c[g + P_POS_Z] if i == 2 else c[g + P_POS_XY]
        vmax = c[g + P_VMAX_Z] if i == 2 else c[g + P_VMAX_XY]
        v = g + (P_VEL_Z if i == 2 else P_VEL_XY)
        vel_d = clamp(ref_vel + kp * e, -vmax, vmax)
        u = laws.pid(vel_d - vel, dt, c[v], c[v + 1], c[v + 2], c[v + 3], st, S_PID + 3 * i)
        st[S_ACC + i] = st[S_SHAPER + 3 * i + 2] + u + c[C_KDM] * vel
        st[S_OUT + O_SURF + i] = ref_vel - vel + c[C_GAINS + GAIN_STRIDE * i] * e
    st[S_ACC + 2] -= c[C_GRAV]
    thrust = tilt(st, c, dt)
    rd0, rd1, rd2 = rate_demand(st, c, 0), rate_demand(st, c, 1), rate_demand(st, c, 2)
    ri = N_EUL_RATE
    if not paper:
        rd0, rd1, rd2 = body_rates_from_euler(st[N_CR], st[N_SR], st[N_CP], st[N_SP], rd0, rd1,
                                              rd2)
        ri = N_RATE
    for i in range(3):
        v = g + (P_RATE_YAW if i == 2 else P_RATE_RP)
        acc = laws.pid((rd0 if i == 0 else rd1 if i == 1 else rd2) - st[ri + i], dt, c[v],
                       c[v + 1], c[v + 2], c[v + 3], st, S_PID + 9 + 3 * i)
        st[S_OUT + O_MOMENT + i] = c[C_J + i] * acc
    output(st, c, thrust)


@kernel
def update(st, c, dt):
    """One control step of dt (s) from the kin, shaper and truth blocks into the control block."""
    paper = c[C_MODEL] == PAPER
    observe(st, c, dt, N_EUL_RATE if paper else N_RATE)
    if c[C_CONTROLLER] == PID:
        update_pid(st, c, dt, paper)
    else:
        update_smc(st, c, dt, paper)
