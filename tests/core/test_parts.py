"""The core's building blocks, one by one, against what their docstrings promise: the reference
shaper, the attitude command filter, the disturbance observer and the PID step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavhexa.core.flight.control import observer
from mavhexa.core.flight.guidance import approach_speed, attitude_filter, shape, shape_xy
from mavhexa.core.flight.laws import pid

DT = 0.0025  # s, 400 Hz


def buffer(n: int):
    return np.zeros(n)


# --------------------------------------------------------------------------- the shaper


def run_shaper(target, seconds, k=1.5, rate_lim=(-2.0, 3.0), accel=4.0, angular=False, start=0.0):
    sh = buffer(3)
    sh[0] = start
    rates, accs, values = [], [], []
    for _ in range(int(seconds / DT)):
        shape(sh, 0, target, DT, k, rate_lim[0], rate_lim[1], accel, accel / k ** 2, 0.0, angular)
        values.append(sh[0])
        rates.append(sh[1])
        accs.append(sh[2])
    return np.array(values), np.array(rates), np.array(accs)


def test_the_shaper_reaches_its_target_within_its_rate_and_acceleration_limits():
    values, rates, accs = run_shaper(10.0, 12.0)
    assert values[-1] == pytest.approx(10.0, abs=1e-3) and abs(rates[-1]) < 1e-3
    assert rates.max() <= 3.0 + 1e-12 and rates.min() >= -2.0 - 1e-12
    assert np.abs(accs).max() <= 4.0 + 1e-9
    assert np.all(np.diff(values) >= -1e-12)  # no overshoot: it never comes back
    down, rates_down, _ = run_shaper(-10.0, 12.0)
    assert rates_down.min() == pytest.approx(-2.0)  # the downward limit is its own


def test_the_shaper_meets_the_square_root_law():
    k, a = 1.5, 4.0
    linear = a / k ** 2
    assert approach_speed(0.5 * linear, k, a, linear) == pytest.approx(0.5 * k * linear)
    far = 5.0 * linear  # beyond the linear zone: braking from there stops at the target
    v = approach_speed(far, k, a, linear)
    assert v == pytest.approx(math.sqrt(2.0 * a * (far - 0.5 * linear)))
    at_edge = approach_speed(linear, k, a, linear)
    assert at_edge == pytest.approx(k * linear) and at_edge == pytest.approx(math.sqrt(a * linear))


def test_an_angular_shaper_turns_the_short_way():
    values, rates, _ = run_shaper(math.radians(-170.0), 6.0, start=math.radians(170.0), angular=True,
                                  rate_lim=(-1.0, 1.0))
    assert rates[:20].max() > 0.0  # 170 to -170 deg: through 180, increasing
    assert values[-1] == pytest.approx(math.radians(-170.0), abs=1e-3)
    assert np.all((values >= -math.pi) & (values < math.pi))


def test_the_horizontal_shaper_flies_the_straight_line_within_the_speed_limit():
    sh = buffer(6)
    speeds = []
    for _ in range(int(20.0 / DT)):
        shape_xy(sh, 0, 30.0, 40.0, DT, 1.0, 5.0, 2.0, 2.0, 0.0, 0.0)
        speeds.append(math.hypot(sh[1], sh[4]))
        if sh[0] > 0.01:
            assert sh[3] / sh[0] == pytest.approx(40.0 / 30.0, rel=1e-6)  # on the line
    assert max(speeds) <= 5.0 + 1e-9
    assert (sh[0], sh[3]) == pytest.approx((30.0, 40.0), abs=1e-3)


# --------------------------------------------------------------------------- the attitude filter


def test_the_attitude_filter_is_the_critically_damped_second_order_system():
    w = 20.0
    f = buffer(3)
    out = []
    for _ in range(int(1.0 / DT)):
        attitude_filter(f, 0, w, 0.2, DT, math.exp(-w * DT))
        out.append(f[0])
    t = DT * np.arange(1, len(out) + 1)
    exact = 0.2 * (1.0 - (1.0 + w * t) * np.exp(-w * t))  # its step response, exactly sampled
    assert np.max(np.abs(np.array(out) - exact)) < 1e-12
    assert f[2] == pytest.approx(w * w * (0.2 - f[0]) - 2.0 * w * f[1])


# --------------------------------------------------------------------------- the observer


def test_the_observer_estimates_a_constant_disturbance_at_its_gain():
    """A mass-less plant v' = f + d with d constant: the estimate converges as 1 - exp(-L t)."""
    gain, d = 5.0, (0.3, -1.2, 2.0)
    st = buffer(7)
    v = [0.0, 0.0, 0.0]
    est = []
    for _ in range(int(2.0 / DT)):
        f = (-0.5 * v[0], -0.5 * v[1], -0.5 * v[2])  # the modelled part of v'
        observer(st, 0, gain, v[0], v[1], v[2], f[0], f[1], f[2], DT)
        est.append(st[3:6].copy())
        v = [v[i] + (f[i] + d[i]) * DT for i in range(3)]
    est = np.array(est)
    assert est[-1] == pytest.approx(d, abs=1e-3)
    tau = int(1.0 / gain / DT)  # one time constant in: about 63 % of the way
    assert est[tau] / np.array(d) == pytest.approx(1.0 - math.exp(-1.0), abs=0.03)
    assert st[6] == 1.0


# --------------------------------------------------------------------------- PID


def test_pid_terms_and_its_integral_limit():
    st = buffer(3)
    assert pid(2.0, 0.1, 1.0, 0.5, 0.2, 10.0, st, 0) == pytest.approx(2.0 + 0.1)  # no derivative yet
    assert pid(1.0, 0.1, 1.0, 0.5, 0.2, 10.0, st, 0) == pytest.approx(1.0 + 0.15 + 0.2 * (1.0 - 2.0) / 0.1)
    for _ in range(1000):
        pid(100.0, 0.1, 0.0, 1.0, 0.0, 3.0, st, 0)
    assert st[0] == pytest.approx(3.0)  # the integral stops at imax
    assert pid(-100.0, 0.1, 0.0, 1.0, 0.0, 3.0, st, 0) == pytest.approx(-3.0)  # 3 - 10, limited
