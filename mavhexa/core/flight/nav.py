"""What the controller flies on: the navigation block (``N_*`` in
:mod:`mavhexa.core.flight.layout`), in the kin block's order (position and velocity NED, the
attitude quaternion body to NED, Euler angles, body rates FRD, Euler rates, and the trig of the
attitude); and the state estimator that fills it from the sensors (:mod:`.sensors`).

The plant's truth (the kin block) is what the environment, the statistics and ``signals()``
read; the guidance and the control laws read the navigation block alone, which is the truth
(:func:`view_truth`) or the estimate (:func:`view_estimate`).

The estimator (the estimator block, ``EK_*`` offsets from ``S_EST``) is two filters, each the
textbook form for its half, run at the IMU's rate:

- attitude: Mahony's explicit complementary filter on the quaternion, with a gyro bias. The
  gyro is integrated; the accelerometer's direction corrects roll and pitch, against the
  specific force expected from the GPS-derived acceleration (so a manoeuvre is not read as a
  tilt), and the magnetometer's heading corrects yaw. Its gains are fixed (below).
- position and velocity: a Kalman filter per NED axis on (position, velocity, accelerometer
  bias), predicted with the accelerometer rotated by the attitude, corrected by the barometer
  (down, every tick) and by the GPS's position (north, east; down with a larger variance) and
  velocity, each sample fused against the state captured at the GPS's own capture time (its
  lag), the correction carried forward to now. A sample whose normalised innovation is beyond
  the gate is refused (a glitch); after GPS_RESET_S of refusals the horizontal state is reset to
  the GPS (the height too, without a barometer), and after BARO_RESET_S of refused barometer
  samples the height to the barometer.

Its test ratios (innovation / (gate x its standard deviation), 1 at the gate) and the time
since each sensor was fused are what EKF_STATUS_REPORT and the failsafes read.
"""

from __future__ import annotations

import math

from mavhexa.core.flight.jit import kernel
from mavhexa.core.flight.layout import (
    C_GRAV,
    C_SENS,
    CS_ACC_WALK,
    CS_BARO_ON,
    CS_FIELD,
    CS_GPS_LAG,
    CS_GPS_PERIOD,
    CS_MAG_ON,
    CS_Q_ACC,
    CS_R_BARO,
    CS_R_GPS_POS,
    CS_R_GPS_VEL,
    EK_BARO_S,
    EK_GBIAS,
    EK_GPS_ACC,
    EK_GPS_S,
    EK_GPS_VEL_PREV,
    EK_ON,
    EK_P,
    EK_Q,
    EK_RATIOS,
    EK_SNAP,
    EK_X,
    K_TRIG,
    N_QUAT,
    N_TRIG,
    S_EST,
    S_KIN,
    S_NAV,
    S_SENS,
    SE_ACCEL,
    SE_BARO,
    SE_CAPTURED,
    SE_GPS_NEW,
    SE_GPS_POS,
    SE_GPS_VEL,
    SE_GYRO,
    SE_MAG,
)
from mavhexa.core.flight.plant import body_moment_from_ned, named_attitude, quat_from_euler

KP_ACC = 0.3          # rad/s per unit of the accelerometer's direction error
KI_ACC = 0.02         # 1/s^2: the gyro bias's integral gain
KP_MAG = 0.3          # 1/s on the heading error
KI_MAG = 0.002        # 1/s^2: the heading's share of the gyro bias's integral (slow: a large
#                       heading error at the start winds it up little)
ACC_SIGMA = 0.3       # m/s^2 (x the tick's sqrt): the acceleration's process noise, above the
#                       sensor's own (tilt error, vibration)
BIAS_SIGMA = 0.002    # m/s^2 / sqrt(s): the accelerometer bias's random walk (at least; the
#                       sensor's own is added)
GPS_Z_SCALE = 4.0     # the GPS's vertical variance, in units of its horizontal one
GATE = 5.0            # innovations beyond 5 sigma are refused
GPS_RESET_S = 5.0     # refused this long: the state is reset to the GPS
BARO_RESET_S = 5.0    # refused this long: the height is reset to the barometer
GPS_ACC_TAU_S = 0.5   # the GPS-derived acceleration's low-pass time constant
P0_BIAS = 0.1        # the accelerometer bias's variance at the start, m^2/s^4
MAG_SIGMA_RAD = 0.05  # the heading test ratio's standard deviation


@kernel
def view_truth(st):
    """The navigation block from the truth (the kin block): the controller flies on the true
    state."""
    for i in range(19):
        st[S_NAV + i] = st[S_KIN + i]
    for i in range(7):
        st[N_TRIG + i] = st[K_TRIG + i]


@kernel
def view_estimate(st):
    """The navigation block from the estimator: the controller flies on the estimate."""
    e = S_EST
    for a in range(3):
        st[S_NAV + a] = st[e + EK_X + 3 * a]
        st[S_NAV + 3 + a] = st[e + EK_X + 3 * a + 1]
    g = S_SENS + SE_GYRO
    named_attitude(st, N_QUAT, N_TRIG, st[e + EK_Q], st[e + EK_Q + 1], st[e + EK_Q + 2],
                   st[e + EK_Q + 3], st[g] - st[e + EK_GBIAS], st[g + 1] - st[e + EK_GBIAS + 1],
                   st[g + 2] - st[e + EK_GBIAS + 2])


@kernel
def ned_from_body(qw, qx, qy, qz, x, y, z):
    """C_b^n v: a body vector in NED (the inverse rotation: the conjugate quaternion's C_n^b)."""
    return body_moment_from_ned(qw, -qx, -qy, -qz, x, y, z)


@kernel
def start(st, c):
    """The estimate from the sensors alone: roll and pitch from the accelerometer, yaw from
    the magnetometer, position and velocity from the GPS and the barometer (their variances
    those of one sample), no bias."""
    e, s, k = S_EST, S_SENS, C_SENS
    fx, fy, fz = st[s + SE_ACCEL], st[s + SE_ACCEL + 1], st[s + SE_ACCEL + 2]
    roll = math.atan2(-fy, -fz)
    pitch = math.atan2(fx, math.sqrt(fy * fy + fz * fz))
    # the magnetometer's heading, tilt-compensated, against the earth field's
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    mx, my, mz = st[s + SE_MAG], st[s + SE_MAG + 1], st[s + SE_MAG + 2]
    hx = mx * cp + (my * sr + mz * cr) * sp
    hy = my * cr - mz * sr
    yaw = math.atan2(c[k + CS_FIELD + 1], c[k + CS_FIELD]) - math.atan2(hy, hx)
    q = e + EK_Q
    st[q], st[q + 1], st[q + 2], st[q + 3] = quat_from_euler(roll, pitch, yaw)
    for i in range(3):
        st[e + EK_GBIAS + i] = 0.0
        x = e + EK_X + 3 * i
        st[x], st[x + 1], st[x + 2] = st[s + SE_GPS_POS + i], st[s + SE_GPS_VEL + i], 0.0
        p = e + EK_P + 6 * i
        r_pos = c[k + CS_R_GPS_POS] * (1.0 if i < 2 else GPS_Z_SCALE)
        st[p], st[p + 1], st[p + 2], st[p + 3], st[p + 4], st[p + 5] = r_pos, 0.0, 0.0, c[k + CS_R_GPS_VEL], 0.0, P0_BIAS
        st[e + EK_GPS_ACC + i], st[e + EK_GPS_VEL_PREV + i] = 0.0, st[s + SE_GPS_VEL + i]
        st[e + EK_RATIOS + i] = 0.0
    if c[k + CS_BARO_ON] != 0.0:
        st[e + EK_X + 6] = -st[s + SE_BARO]
        st[e + EK_P + 12] = c[k + CS_R_BARO]
    st[e + EK_RATIOS + 3] = 0.0
    st[e + EK_GPS_S], st[e + EK_BARO_S] = 0.0, 0.0
    st[e + EK_ON] = 1.0


@kernel
def estimate(st, c, dt):
    """Advance the estimate by dt (s) with this tick's samples."""
    e = S_EST
    if st[e + EK_ON] == 0.0:
        start(st, c)
    attitude(st, c, dt)
    translation(st, c, dt)


@kernel
def attitude(st, c, dt):
    """The complementary filter's step."""
    e, s, k = S_EST, S_SENS, C_SENS
    q = e + EK_Q
    qw, qx, qy, qz = st[q], st[q + 1], st[q + 2], st[q + 3]
    ex, ey, ez = 0.0, 0.0, 0.0
    fx, fy, fz = st[s + SE_ACCEL], st[s + SE_ACCEL + 1], st[s + SE_ACCEL + 2]
    g = c[C_GRAV]
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    if 0.5 * g < fn < 1.5 * g:  # a specific force near 1 g: its direction says the tilt
        a = e + EK_GPS_ACC
        px, py, pz = body_moment_from_ned(qw, qx, qy, qz, st[a], st[a + 1], st[a + 2] - g)
        pn = math.sqrt(px * px + py * py + pz * pz)
        if pn > 0.5 * g:
            ax, ay, az = fx / fn, fy / fn, fz / fn
            bx, by, bz = px / pn, py / pn, pz / pn
            ex, ey, ez = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    dx, dy, dz, ratio = 0.0, 0.0, 0.0, 0.0  # the heading's error, about the body axes
    if c[k + CS_MAG_ON] != 0.0:
        mx, my, mz = ned_from_body(qw, qx, qy, qz, st[s + SE_MAG], st[s + SE_MAG + 1], st[s + SE_MAG + 2])
        if mx * mx + my * my > 1.0:
            err = math.atan2(my, mx) - math.atan2(c[k + CS_FIELD + 1], c[k + CS_FIELD])
            err = math.atan2(math.sin(err), math.cos(err))  # the estimate's yaw less the truth's
            dx, dy, dz = body_moment_from_ned(qw, qx, qy, qz, 0.0, 0.0, -err)
            ratio = abs(err) / (GATE * MAG_SIGMA_RAD)
    st[e + EK_RATIOS + 3] = ratio
    # the bias integrates both errors (a yaw gyro bias is learnt from the heading's)
    st[e + EK_GBIAS] -= (KI_ACC * ex + KI_MAG * dx) * dt
    st[e + EK_GBIAS + 1] -= (KI_ACC * ey + KI_MAG * dy) * dt
    st[e + EK_GBIAS + 2] -= (KI_ACC * ez + KI_MAG * dz) * dt
    ex, ey, ez = ex * KP_ACC + dx * KP_MAG, ey * KP_ACC + dy * KP_MAG, ez * KP_ACC + dz * KP_MAG
    gy = s + SE_GYRO
    wx = st[gy] - st[e + EK_GBIAS] + ex
    wy = st[gy + 1] - st[e + EK_GBIAS + 1] + ey
    wz = st[gy + 2] - st[e + EK_GBIAS + 2] + ez
    h = 0.5 * dt  # q' = q (0, w) / 2
    nw = qw + h * (-qx * wx - qy * wy - qz * wz)
    nx = qx + h * (qw * wx + qy * wz - qz * wy)
    ny = qy + h * (qw * wy - qx * wz + qz * wx)
    nz = qz + h * (qw * wz + qx * wy - qy * wx)
    norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    st[q], st[q + 1], st[q + 2], st[q + 3] = nw / norm, nx / norm, ny / norm, nz / norm


@kernel
def predict(st, a, acc, dt, q_v, q_b):
    """Axis a's (p, v, b) and covariance carried by dt under the measured acceleration."""
    x, p = S_EST + EK_X + 3 * a, S_EST + EK_P + 6 * a
    b = st[x + 2]
    st[x] += st[x + 1] * dt + 0.5 * (acc - b) * dt * dt
    st[x + 1] += (acc - b) * dt
    # F = [[1, dt, -dt^2/2], [0, 1, -dt], [0, 0, 1]]; P = F P F' + diag(0, q_v, q_b)
    p00, p01, p02, p11, p12, p22 = st[p], st[p + 1], st[p + 2], st[p + 3], st[p + 4], st[p + 5]
    h = -0.5 * dt * dt
    r0 = (p00 + dt * p01 + h * p02, p01 + dt * p11 + h * p12, p02 + dt * p12 + h * p22)
    r1 = (p01 - dt * p02, p11 - dt * p12, p12 - dt * p22)
    st[p] = r0[0] + dt * r0[1] + h * r0[2]
    st[p + 1] = r0[1] - dt * r0[2]
    st[p + 2] = r0[2]
    st[p + 3] = r1[1] - dt * r1[2] + q_v
    st[p + 4] = r1[2]
    st[p + 5] = p22 + q_b


@kernel
def fuse(st, a, j, innovation, variance, lag, apply, snap):
    """A scalar measurement of axis a's state j (0 position, 1 velocity) with ``innovation``
    (against the state when it was measured, ``lag`` s ago, kept at ``snap``: -1 for now) and
    ``variance``; its test ratio. Applied when ``apply`` and within the gate: the correction
    carried forward by ``lag`` (and made to the kept state too, for the next measurement)."""
    x, p = S_EST + EK_X + 3 * a, S_EST + EK_P + 6 * a
    p00, p01, p02, p11, p12, p22 = st[p], st[p + 1], st[p + 2], st[p + 3], st[p + 4], st[p + 5]
    if j == 0:
        h0, h1, h2 = p00, p01, p02  # P H'
    else:
        h0, h1, h2 = p01, p11, p12
    s = (h0 if j == 0 else h1) + variance
    ratio = abs(innovation) / (GATE * math.sqrt(s))
    if not apply or ratio > 1.0:
        return ratio
    k0, k1, k2 = h0 / s, h1 / s, h2 / s
    d0, d1, d2 = k0 * innovation, k1 * innovation, k2 * innovation
    st[x] += d0 + d1 * lag - 0.5 * d2 * lag * lag
    st[x + 1] += d1 - d2 * lag
    st[x + 2] += d2
    if snap >= 0:
        st[snap] += d0
        st[snap + 1] += d1
        st[snap + 2] += d2
    # P = (I - K H) P
    st[p] = p00 - k0 * h0
    st[p + 1] = p01 - k0 * h1
    st[p + 2] = p02 - k0 * h2
    st[p + 3] = p11 - k1 * h1
    st[p + 4] = p12 - k1 * h2
    st[p + 5] = p22 - k2 * h2
    return ratio


@kernel
def translation(st, c, dt):
    """The Kalman filters' step: predict, then fuse the barometer and a new GPS sample."""
    e, s, k = S_EST, S_SENS, C_SENS
    q = e + EK_Q
    an, ae, ad = ned_from_body(st[q], st[q + 1], st[q + 2], st[q + 3], st[s + SE_ACCEL],
                               st[s + SE_ACCEL + 1], st[s + SE_ACCEL + 2])
    ad += c[C_GRAV]
    q_v = (c[k + CS_Q_ACC] + ACC_SIGMA * ACC_SIGMA) * dt
    q_b = (BIAS_SIGMA * BIAS_SIGMA + c[k + CS_ACC_WALK] * c[k + CS_ACC_WALK]) * dt
    predict(st, 0, an, dt, q_v, q_b)
    predict(st, 1, ae, dt, q_v, q_b)
    predict(st, 2, ad, dt, q_v, q_b)
    if st[s + SE_CAPTURED] != 0.0:  # the GPS captured its sample now: keep the state to fuse it against
        for i in range(9):
            st[e + EK_SNAP + i] = st[e + EK_X + i]
    st[e + EK_GPS_S] += dt
    st[e + EK_BARO_S] += dt
    if c[k + CS_BARO_ON] != 0.0:
        st[e + EK_RATIOS + 2] = fuse(st, 2, 0, -st[s + SE_BARO] - st[e + EK_X + 6], c[k + CS_R_BARO],
                                     0.0, True, -1)
        if st[e + EK_RATIOS + 2] <= 1.0:
            st[e + EK_BARO_S] = 0.0
        elif st[e + EK_BARO_S] > BARO_RESET_S:  # refused too long: the height is the barometer's
            p = e + EK_P + 12
            st[e + EK_X + 6] = -st[s + SE_BARO]
            st[p], st[p + 1], st[p + 2] = c[k + CS_R_BARO], 0.0, 0.0
            st[e + EK_BARO_S] = 0.0
    if st[s + SE_GPS_NEW] == 0.0:
        return
    lag = c[k + CS_GPS_LAG]
    reset = st[e + EK_GPS_S] > GPS_RESET_S
    r_pos, r_vel = c[k + CS_R_GPS_POS], c[k + CS_R_GPS_VEL]
    vel_ratio, pos_ratio = 0.0, 0.0
    for a in range(3):
        snap = e + EK_SNAP + 3 * a
        v = fuse(st, a, 1, st[s + SE_GPS_VEL + a] - st[snap + 1], r_vel, lag, not reset, snap)
        vel_ratio = v if v > vel_ratio else vel_ratio
        if a < 2:
            r = fuse(st, a, 0, st[s + SE_GPS_POS + a] - st[snap], r_pos, lag, not reset, snap)
            pos_ratio = r if r > pos_ratio else pos_ratio
        else:
            fuse(st, a, 0, st[s + SE_GPS_POS + a] - st[snap], GPS_Z_SCALE * r_pos, lag, not reset,
                 snap)
    st[e + EK_RATIOS], st[e + EK_RATIOS + 1] = vel_ratio, pos_ratio
    if reset:  # refused too long: start again from the GPS (the height stays the barometer's)
        axes = 2 if c[k + CS_BARO_ON] != 0.0 else 3
        for a in range(axes):
            x, p = e + EK_X + 3 * a, e + EK_P + 6 * a
            st[x], st[x + 1] = st[s + SE_GPS_POS + a], st[s + SE_GPS_VEL + a]
            st[p], st[p + 1], st[p + 2], st[p + 3], st[p + 4] = r_pos, 0.0, 0.0, r_vel, 0.0
    if reset or (vel_ratio <= 1.0 and pos_ratio <= 1.0):
        st[e + EK_GPS_S] = 0.0
        w = 1.0 - math.exp(-c[k + CS_GPS_PERIOD] / GPS_ACC_TAU_S)
        for a in range(3):
            acc = (st[s + SE_GPS_VEL + a] - st[e + EK_GPS_VEL_PREV + a]) / c[k + CS_GPS_PERIOD]
            st[e + EK_GPS_ACC + a] += w * (acc - st[e + EK_GPS_ACC + a])
            st[e + EK_GPS_VEL_PREV + a] = st[s + SE_GPS_VEL + a]
