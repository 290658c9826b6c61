"""The simulated sensors, sampled from the plant's truth after each step (the sensors block,
``SE_*`` offsets from ``S_SENS``; their constants ``CS_*`` from ``C_SENS``).

- IMU, every tick: the body rates (FRD, rad/s) and the specific force (FRD, m/s^2: the
  acceleration less gravity, so -g up at rest), each with a constant bias, a bias random walk
  and noise.
- Barometer, every tick: the altitude (m, up), with noise, a drift growing at a rate and a
  constant glitch.
- Magnetometer, every tick: the earth's field in the body frame (mGauss), with offsets (the
  interference a motor or a cable makes) and noise.
- GPS, at its rate with its lag: the position and velocity (NED) captured ``lag`` before each
  sample time and published at it, with noise and a glitch (a position offset); fix 3 (3D), or
  0 while it is off (the last sample is kept).

Noise is uniform in +-amplitude, white, as ArduPilot SITL's ``rand_float()``: every tick draws
the same numbers whatever the amplitudes, from the vehicle's own generator in its environment
state (:func:`draw`), so a vehicle's sensors are the same whatever the batch it flies in.
"""

from __future__ import annotations

import math

from mavhexa.core.flight.environment import ES_SENSOR_RNG
from mavhexa.core.flight.jit import kernel
from mavhexa.core.flight.layout import (
    C_GRAV,
    C_SENS,
    CS_ACC_BIAS,
    CS_ACC_RND,
    CS_ACC_WALK,
    CS_BARO_DRIFT,
    CS_BARO_GLITCH,
    CS_BARO_ON,
    CS_BARO_RND,
    CS_FIELD,
    CS_GPS_GLITCH,
    CS_GPS_LAG,
    CS_GPS_ON,
    CS_GPS_PERIOD,
    CS_GPS_RND,
    CS_GPS_VRND,
    CS_GYRO_BIAS,
    CS_GYRO_RND,
    CS_GYRO_WALK,
    CS_MAG_OFS,
    CS_MAG_ON,
    CS_MAG_RND,
    F_TIME,
    K_POS,
    K_QUAT,
    K_RATE,
    K_VEL,
    S_SENS,
    SE_ACCEL,
    SE_BARO,
    SE_CAPTURED,
    SE_DRIFT,
    SE_GPS_FIX,
    SE_GPS_NEW,
    SE_GPS_NEXT,
    SE_GPS_POS,
    SE_GPS_T,
    SE_GPS_VEL,
    SE_GYRO,
    SE_MAG,
    SE_PEND,
    SE_PEND_POS,
    SE_PEND_VEL,
    SE_PRIMED,
    SE_VEL_PREV,
    SE_WALK,
)
from mavhexa.core.flight.plant import body_moment_from_ned

# L'Ecuyer's combined generator (1988): both recurrences are exact in float64 (a s < 2^53),
# so compiled and plain Python draw the same bits
M1, A1 = 2147483563.0, 40014.0
M2, A2 = 2147483399.0, 40692.0
TIME_EPS_S = 1e-9


def seed_words(seed: int) -> tuple[float, float]:
    """The generator's two words for an integer ``seed`` (each in its range [1, m - 1])."""
    seed = abs(int(seed))
    return float(seed % int(M1 - 1.0) + 1), float((seed // int(M1)) % int(M2 - 1.0) + 1)


@kernel
def draw(es):
    """The next number of the sensors' generator, uniform in (-1, 1)."""
    s1 = (A1 * es[ES_SENSOR_RNG]) % M1
    s2 = (A2 * es[ES_SENSOR_RNG + 1]) % M2
    es[ES_SENSOR_RNG], es[ES_SENSOR_RNG + 1] = s1, s2
    z = s1 - s2
    if z < 1.0:
        z += M1 - 1.0
    return 2.0 * z / M1 - 1.0


@kernel
def start(st, c):
    """Sensors from the truth as it is now, without noise, as at rest (the specific force is
    -g up): the next GPS sample due now."""
    s, k = S_SENS, C_SENS
    qw, qx, qy, qz = st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2], st[K_QUAT + 3]
    fx, fy, fz = body_moment_from_ned(qw, qx, qy, qz, 0.0, 0.0, -c[C_GRAV])
    f = k + CS_FIELD
    mx, my, mz = body_moment_from_ned(qw, qx, qy, qz, c[f], c[f + 1], c[f + 2])
    st[s + SE_ACCEL], st[s + SE_ACCEL + 1], st[s + SE_ACCEL + 2] = fx, fy, fz
    st[s + SE_MAG], st[s + SE_MAG + 1], st[s + SE_MAG + 2] = mx, my, mz
    for i in range(3):
        st[s + SE_GYRO + i] = st[K_RATE + i]
        st[s + SE_VEL_PREV + i] = st[K_VEL + i]
        st[s + SE_GPS_POS + i], st[s + SE_GPS_VEL + i] = st[K_POS + i], st[K_VEL + i]
    st[s + SE_GPS_FIX] = 3.0 if c[k + CS_GPS_ON] != 0.0 else 0.0
    st[s + SE_GPS_T] = st[F_TIME]
    st[s + SE_GPS_NEXT] = st[F_TIME]
    st[s + SE_PEND], st[s + SE_DRIFT] = 0.0, 0.0
    for i in range(6):
        st[s + SE_WALK + i] = 0.0
    st[s + SE_BARO] = -st[K_POS + 2]
    st[s + SE_PRIMED] = 1.0


@kernel
def sample(st, c, es, dt):
    """This tick's samples (after the plant's step by dt s), into the sensors block."""
    s, k = S_SENS, C_SENS
    if st[s + SE_PRIMED] == 0.0:
        start(st, c)
    qw, qx, qy, qz = st[K_QUAT], st[K_QUAT + 1], st[K_QUAT + 2], st[K_QUAT + 3]
    for i in range(3):
        st[s + SE_GYRO + i] = (st[K_RATE + i] + c[k + CS_GYRO_BIAS + i] + st[s + SE_WALK + i]
                               + c[k + CS_GYRO_RND] * draw(es))
    an = (st[K_VEL] - st[s + SE_VEL_PREV]) / dt
    ae = (st[K_VEL + 1] - st[s + SE_VEL_PREV + 1]) / dt
    ad = (st[K_VEL + 2] - st[s + SE_VEL_PREV + 2]) / dt - c[C_GRAV]
    fx, fy, fz = body_moment_from_ned(qw, qx, qy, qz, an, ae, ad)
    w = s + SE_WALK + 3
    st[s + SE_ACCEL] = fx + c[k + CS_ACC_BIAS] + st[w] + c[k + CS_ACC_RND] * draw(es)
    st[s + SE_ACCEL + 1] = fy + c[k + CS_ACC_BIAS + 1] + st[w + 1] + c[k + CS_ACC_RND] * draw(es)
    st[s + SE_ACCEL + 2] = fz + c[k + CS_ACC_BIAS + 2] + st[w + 2] + c[k + CS_ACC_RND] * draw(es)
    for i in range(3):
        st[s + SE_VEL_PREV + i] = st[K_VEL + i]
    st[s + SE_DRIFT] += c[k + CS_BARO_DRIFT] * dt
    noise = c[k + CS_BARO_RND] * draw(es)
    if c[k + CS_BARO_ON] != 0.0:
        st[s + SE_BARO] = -st[K_POS + 2] + st[s + SE_DRIFT] + c[k + CS_BARO_GLITCH] + noise
    f = k + CS_FIELD
    mx, my, mz = body_moment_from_ned(qw, qx, qy, qz, c[f], c[f + 1], c[f + 2])
    m = (mx, my, mz)
    for i in range(3):
        noise = c[k + CS_MAG_RND] * draw(es)
        if c[k + CS_MAG_ON] != 0.0:
            st[s + SE_MAG + i] = m[i] + c[k + CS_MAG_OFS + i] + noise
    gps(st, c, es)
    walk(st, c, es, dt)  # the next tick's biases


@kernel
def walk(st, c, es, dt):
    """The biases' random walk by dt (s): each axis moves by amplitude x sqrt(dt) x a unit
    variance step (drawn only while a walk is set, after the other draws of the tick)."""
    s, k = S_SENS, C_SENS
    for j in range(2):
        sigma = c[k + (CS_GYRO_WALK if j == 0 else CS_ACC_WALK)]
        if sigma != 0.0:
            step = sigma * math.sqrt(3.0 * dt)  # uniform in +-1 has variance 1/3
            for i in range(3):
                st[s + SE_WALK + 3 * j + i] += step * draw(es)


@kernel
def gps(st, c, es):
    """The GPS's schedule: capture the truth ``lag`` before a sample is due, publish it then."""
    s, k = S_SENS, C_SENS
    t, due = st[F_TIME], st[s + SE_GPS_NEXT]
    st[s + SE_GPS_NEW], st[s + SE_CAPTURED] = 0.0, 0.0
    if st[s + SE_PEND] == 0.0 and t >= due - c[k + CS_GPS_LAG] - TIME_EPS_S:
        for i in range(3):
            st[s + SE_PEND_POS + i], st[s + SE_PEND_VEL + i] = st[K_POS + i], st[K_VEL + i]
        st[s + SE_PEND], st[s + SE_CAPTURED] = 1.0, 1.0
    if t >= due - TIME_EPS_S:
        on = c[k + CS_GPS_ON] != 0.0
        for i in range(3):
            pos_noise = c[k + CS_GPS_RND] * draw(es)
            vel_noise = c[k + CS_GPS_VRND + i] * draw(es)
            if on:
                st[s + SE_GPS_POS + i] = st[s + SE_PEND_POS + i] + c[k + CS_GPS_GLITCH + i] + pos_noise
                st[s + SE_GPS_VEL + i] = st[s + SE_PEND_VEL + i] + vel_noise
        st[s + SE_GPS_FIX] = 3.0 if on else 0.0
        if on:
            st[s + SE_GPS_NEW], st[s + SE_GPS_T] = 1.0, t
        st[s + SE_PEND] = 0.0
        st[s + SE_GPS_NEXT] = due + c[k + CS_GPS_PERIOD]
