"""Set-point shaping shared by every controller, on (value, rate, acc) triples in a buffer.

- :func:`shape` turns a raw position or yaw set point into a smooth reference with its first
  two derivatives, within speed and acceleration limits (the command filter of correction 12
  in docs/model.md), so no controller differentiates a raw step. The rate demand is
  ArduPilot's square-root controller (:func:`approach_speed`); the rate follows it as fast as
  the acceleration limit allows, so the value stops on the target without overshoot.
- :func:`shape_xy` runs north and east as one horizontal shaper: the same law on the distance,
  along the straight line to the target, its speed and acceleration limited as vectors, as
  ArduPilot's position controller does (a diagonal is flown straight, at the speed limit).
- :func:`carrot` and :func:`yaw_carrot` move a set point by its feed-forward rate, on a leash
  to the vehicle: the autopilot's velocity carrots at its slow loop, and the set point block
  at every tick between two of them (as ArduCopter advances a position target by its velocity
  target each loop), so that a moving target reaches the shaper as a ramp, not as steps.
- :func:`attitude_filter` is the critically damped second-order command filter of the roll and
  pitch set points; it gives the inner loop their rates and accelerations. It is discretised
  exactly, so it is stable at any step (0.05 s too).
- :func:`thrust_and_tilt` is the two-level link: a demanded thrust acceleration (NED) and the
  heading fix the thrust and the roll and pitch set points, within a tilt limit.
"""

from __future__ import annotations

import math

from mavhexa.core.flight.jit import kernel

PI = math.pi
TWO_PI = 2.0 * math.pi
LEASH_M = 2.0          # a moving set point stays within this of the vehicle, per axis (m)
YAW_LEASH_RAD = 1.0    # and a turning heading within this of the vehicle's (rad)


@kernel
def wrap_pi(angle_rad):
    """An angle wrapped to [-pi, pi) (numba's float % follows Python's). An angle already in
    range skips the % (a call to fmod), with the same bits: the remainder of a value in
    [0, 2 pi) is that value."""
    a = angle_rad + PI
    if 0.0 <= a < TWO_PI:
        return a - PI
    return a % TWO_PI - PI


@kernel
def clamp(v, lo, hi):
    """v within [lo, hi] (NaN stays NaN, as min(max(v, lo), hi) keeps it)."""
    m = lo if lo > v else v
    return hi if hi < m else m


@kernel
def approach_speed(dist, k, accel_max, linear):
    """The square-root law: the speed (>= 0) towards a target ``dist`` away: ``k * dist``
    within ``linear`` (= accel_max / k^2, where the two laws meet) and the braking curve
    sqrt(2 a (dist - linear / 2)) beyond."""
    if dist <= linear:
        return k * dist
    return math.sqrt(2.0 * accel_max * (dist - 0.5 * linear))


@kernel
def carrot(value, rate, dt, here, leash):
    """``value`` moved by ``rate`` for dt (s), kept within ``leash`` of ``here``."""
    return clamp(value + rate * dt, here - leash, here + leash)


@kernel
def yaw_carrot(yaw, rate, dt, here, leash):
    """Heading ``yaw`` turned by ``rate`` for dt (s), kept within ``leash`` of ``here`` (rad)."""
    return wrap_pi(here + clamp(wrap_pi(yaw + rate * dt - here), -leash, leash))


@kernel
def limit_2d(x, y, limit):
    """(x, y) scaled down to length ``limit`` if it is longer."""
    n = math.sqrt(x * x + y * y)
    if n > limit:
        s = limit / n
        return x * s, y * s
    return x, y


@kernel
def shape(sh, at, target, dt, k, rate_lo, rate_hi, accel_max, linear, rate_ff, angular):
    """Advance the shaper sh[at:at+3] = (value, rate, acc) by dt (s) towards ``target``.

    ``k`` (1/s) is the gain near the target, ``rate_lo``/``rate_hi`` the rate limits,
    ``accel_max`` the acceleration limit, ``linear`` = accel_max / k^2, ``rate_ff`` a rate
    feed-forward; ``angular`` wraps errors and the value to [-pi, pi).
    """
    value, rate = sh[at], sh[at + 1]
    err = target - value
    if angular:
        err = wrap_pi(err)
    rate_d = math.copysign(approach_speed(abs(err), k, accel_max, linear), err)
    rate_d = clamp(rate_d + rate_ff, rate_lo, rate_hi)
    step = accel_max * dt
    acc = clamp(rate_d - rate, -step, step) / dt
    value += (rate + 0.5 * acc * dt) * dt
    if angular:
        value = wrap_pi(value)
    sh[at], sh[at + 1], sh[at + 2] = value, rate + acc * dt, acc


@kernel
def shape_xy(sh, at, target_n, target_e, dt, k, speed_max, accel_max, linear, ff_n, ff_e):
    """Advance the north and east shapers sh[at:at+6] together towards (target_n, target_e)
    (m) by dt (s): the square-root law on the distance along the line to the target, plus the
    rate feed-forward (m/s), within ``speed_max`` (m/s) and ``accel_max`` (m/s^2) as vectors."""
    en, ee = target_n - sh[at], target_e - sh[at + 3]
    dist = math.sqrt(en * en + ee * ee)
    speed = approach_speed(dist, k, accel_max, linear)
    rn, re = 0.0, 0.0
    if dist > 0.0:
        rn, re = speed * (en / dist), speed * (ee / dist)
    rn, re = limit_2d(rn + ff_n, re + ff_e, speed_max)
    dn, de = limit_2d(rn - sh[at + 1], re - sh[at + 4], accel_max * dt)
    for j in range(2):
        i = at + 3 * j
        acc = (dn if j == 0 else de) / dt
        sh[i] += (sh[i + 1] + 0.5 * acc * dt) * dt
        sh[i + 1] += acc * dt
        sh[i + 2] = acc


@kernel
def attitude_filter(f, at, w, target, dt, e):
    """Advance the filter f[at:at+3] = (value, rate, acc), y'' = w^2 (u - y) - 2 w y', towards
    ``target`` by dt (s); ``w`` (rad/s) is its natural frequency and ``e`` = exp(-w dt)."""
    a, b, c, d = e * (1 + w * dt), e * dt, -e * w * w * dt, e * (1 - w * dt)
    err = f[at] - target
    value = target + a * err + b * f[at + 1]
    rate = c * err + d * f[at + 1]
    f[at], f[at + 1], f[at + 2] = value, rate, w * w * (target - value) - 2.0 * w * rate


@kernel
def thrust_and_tilt(ax, ay, az, cy, sy, cr, cp, mass, tan_tilt_max, cos_tilt_max, min_up):
    """(thrust N, roll set point, pitch set point rad) for a demanded thrust acceleration
    (ax, ay, az) NED m/s^2, given cos and sin of the heading and cos of the current roll, pitch.

    The vertical component has priority: at least ``min_up`` (m/s^2) upward, then the horizontal
    part is cut to the tilt limit. The thrust is divided by cos(roll) cos(pitch) of the *current*
    attitude, so that its vertical part is what the altitude law asked for.
    """
    az = -min_up if -min_up < az else az
    horiz = math.sqrt(ax * ax + ay * ay)
    horiz_max = -az * tan_tilt_max
    if horiz > horiz_max:
        ax, ay = ax * horiz_max / horiz, ay * horiz_max / horiz
    a_fwd, a_right = cy * ax + sy * ay, -sy * ax + cy * ay
    pitch_d = math.atan2(-a_fwd, -az)
    roll_d = math.atan2(a_right, math.sqrt(a_fwd * a_fwd + az * az))
    tilt = cr * cp
    tilt = cos_tilt_max if cos_tilt_max > tilt else tilt
    return mass * -az / tilt, roll_d, pitch_d
