"""Set-point shaping shared by every controller.

- :class:`Shaper` turns a raw position or yaw set point into a smooth reference with its
  first two derivatives, within speed and acceleration limits (the command filter of
  correction 12 in docs/model.md), so no controller differentiates a raw step.
  :func:`shape_xy` runs the north and east shapers as one horizontal shaper: the same law on
  the distance, along the straight line to the target, its speed and acceleration limited as
  vectors, as ArduPilot's position controller does (a diagonal is flown straight, at the speed
  limit, not √2 faster on a dog-leg).
- :class:`AttitudeFilter` is the critically damped second-order command filter for the
  roll and pitch set points that the outer loop produces; it gives the inner loop their rates
  and accelerations. It is discretised exactly, so it is stable at any step (0.05 s too).
- :func:`thrust_and_tilt` is the two-level link: a demanded thrust acceleration (NED) and
  the heading fix the thrust and the roll and pitch set points, within a tilt limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavhexa.frames import wrap_pi


@dataclass(frozen=True, slots=True)
class Reference:
    """What the controllers track: shaped position and yaw with derivatives (NED, rad)."""

    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    acc_ned_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float
    yaw_acc_rad_s2: float


class Shaper:
    """One axis: value, rate and acceleration that approach a target without overshoot.

    The rate demand is ArduPilot's square-root controller (linear gain ``k_1_s`` near the
    target, the braking curve sqrt(2 a_max e) far from it, capped at the speed limit); the
    rate follows it as fast as ``accel_max`` allows, so the value stops on the target
    without overshoot. ``angular`` wraps errors to [-pi, pi).
    """

    def __init__(self, value: float, k_1_s: float, angular: bool = False) -> None:
        self.value, self.rate, self.acc = value, 0.0, 0.0
        self.k, self.angular = k_1_s, angular

    def reset(self, value: float, rate: float = 0.0) -> None:
        self.value, self.rate, self.acc = value, rate, 0.0

    def update(self, target: float, dt_s: float, rate_lo: float, rate_hi: float,
               accel_max: float, rate_ff: float = 0.0) -> None:
        """Advance by ``dt_s`` towards ``target``; ``rate_ff`` adds a rate feed-forward."""
        err = target - self.value
        if self.angular:
            err = wrap_pi(err)
        linear = accel_max / self.k ** 2  # error where the linear and sqrt laws meet
        rate_d = math.copysign(approach_speed(abs(err), self.k, accel_max, linear), err)
        rate_d = min(max(rate_d + rate_ff, rate_lo), rate_hi)
        step = accel_max * dt_s
        acc = min(max(rate_d - self.rate, -step), step) / dt_s
        self.value += (self.rate + 0.5 * acc * dt_s) * dt_s
        if self.angular:
            self.value = wrap_pi(self.value)
        self.rate += acc * dt_s
        self.acc = acc


def approach_speed(dist: float, k: float, accel_max: float, linear: float) -> float:
    """The square-root law: the speed (>= 0) towards a target ``dist`` away, ``k * dist`` within
    ``linear`` (= accel_max / k^2, where the two laws meet) and the braking curve
    sqrt(2 a (dist - linear / 2)) beyond. Plain floats: the compiled tick uses it as it is."""
    if dist <= linear:
        return k * dist
    return math.sqrt(2.0 * accel_max * (dist - 0.5 * linear))


def limit_2d(x: float, y: float, limit: float) -> tuple[float, float]:
    """(x, y) scaled down to length ``limit`` if it is longer (plain floats, as above)."""
    n = math.sqrt(x * x + y * y)
    if n > limit:
        s = limit / n
        return x * s, y * s
    return x, y


def shape_xy(sn: Shaper, se: Shaper, target_n: float, target_e: float, dt_s: float,
             speed_max: float, accel_max: float, ff_n: float = 0.0, ff_e: float = 0.0) -> None:
    """Advance the north and east shapers together towards (target_n, target_e) (m): the
    square-root law of :class:`Shaper` on the distance, along the line to the target, plus
    the rate feed-forward, within ``speed_max`` (m/s) and ``accel_max`` (m/s^2) as vectors.
    ``sn.k`` is the gain."""
    en, ee = target_n - sn.value, target_e - se.value
    dist = math.sqrt(en * en + ee * ee)
    speed = approach_speed(dist, sn.k, accel_max, accel_max / sn.k ** 2)
    rn, re = (speed * (en / dist), speed * (ee / dist)) if dist > 0.0 else (0.0, 0.0)
    rn, re = limit_2d(rn + ff_n, re + ff_e, speed_max)
    dn, de = limit_2d(rn - sn.rate, re - se.rate, accel_max * dt_s)
    for sh, acc in ((sn, dn / dt_s), (se, de / dt_s)):
        sh.value += (sh.rate + 0.5 * acc * dt_s) * dt_s
        sh.rate += acc * dt_s
        sh.acc = acc


class AttitudeFilter:
    """Critically damped 2nd-order filter y'' = w^2 (u - y) - 2 w y', exact discretisation."""

    def __init__(self, omega_rad_s: float, value: float = 0.0) -> None:
        self.omega = omega_rad_s
        self.value, self.rate, self.acc = value, 0.0, 0.0
        self._dt = -1.0

    def reset(self, value: float) -> None:
        self.value, self.rate, self.acc = value, 0.0, 0.0

    def set_omega(self, omega_rad_s: float) -> None:
        """Change the natural frequency (rad/s), keeping the filter state."""
        self.omega, self._dt = omega_rad_s, -1.0

    def update(self, target: float, dt_s: float) -> None:
        if dt_s != self._dt:
            w, e = self.omega, math.exp(-self.omega * dt_s)
            self._phi = (e * (1 + w * dt_s), e * dt_s, -e * w * w * dt_s, e * (1 - w * dt_s))
            self._dt = dt_s
        a, b, c, d = self._phi
        err = self.value - target
        self.value = target + a * err + b * self.rate
        self.rate = c * err + d * self.rate
        self.acc = self.omega ** 2 * (target - self.value) - 2.0 * self.omega * self.rate


@dataclass(frozen=True, slots=True)
class ThrustTilt:
    """Thrust and roll/pitch set points that realise a thrust acceleration."""

    thrust_n: float
    roll_rad: float
    pitch_rad: float
    acc_ned_m_s2: tuple[float, float, float]  # the (limited) thrust acceleration asked for


def thrust_and_tilt(acc_ned_m_s2, yaw_rad: float, roll_rad: float, pitch_rad: float,
                    mass_kg: float, tilt_max_rad: float, min_up_m_s2: float) -> ThrustTilt:
    """Thrust (N) and roll/pitch set points (rad) for a demanded thrust acceleration (NED).

    The vertical component has priority: at least ``min_up_m_s2`` upward, then the horizontal
    part is cut to the tilt limit. The thrust is divided by cos(roll) cos(pitch) of the
    *current* attitude so that its vertical part is what the altitude law asked for.
    """
    ax, ay, az = acc_ned_m_s2
    az = min(az, -min_up_m_s2)
    horiz = math.hypot(ax, ay)
    horiz_max = -az * math.tan(tilt_max_rad)
    if horiz > horiz_max:
        ax, ay = ax * horiz_max / horiz, ay * horiz_max / horiz
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    a_fwd, a_right = cy * ax + sy * ay, -sy * ax + cy * ay
    pitch_d = math.atan2(-a_fwd, -az)
    roll_d = math.atan2(a_right, math.hypot(a_fwd, az))
    tilt = max(math.cos(roll_rad) * math.cos(pitch_rad), math.cos(tilt_max_rad))
    return ThrustTilt(mass_kg * -az / tilt, roll_d, pitch_d, (ax, ay, az))
