"""The core's angle wrap (the same bits as Python's float % formula, with or without numba), and
its carrots: a set point moved by its feed-forward rate, on a leash to the vehicle."""

import math

import numpy as np
import pytest

from mavhexa.core.flight import layout as L
from mavhexa.core.flight.guidance import LEASH_M, PI, TWO_PI, YAW_LEASH_RAD, carrot, wrap_pi, yaw_carrot
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle


def test_wrap_pi_has_the_bits_of_the_remainder_formula():
    rng = np.random.default_rng(0)
    angles = [0.0, -0.0, PI, -PI, TWO_PI, -TWO_PI, math.nextafter(PI, 0.0),
              math.nextafter(-PI, 0.0), 3 * PI, -3 * PI, 1e6, -1e-300, math.inf, -math.inf,
              *rng.uniform(-10.0, 10.0, 2000), *rng.uniform(-PI, PI, 2000)]
    for a in angles:
        want = (float(a) + PI) % TWO_PI - PI
        got = wrap_pi(float(a))
        assert (math.isnan(want) and math.isnan(got)) or (
            np.float64(got).tobytes() == np.float64(want).tobytes()), a


def test_a_carrot_moves_by_its_rate_and_stays_on_the_leash():
    assert carrot(-5.0, 0.5, 0.01, -5.0, LEASH_M) == pytest.approx(-4.995)
    assert carrot(-5.0, 0.5, 10.0, -5.0, LEASH_M) == -5.0 + LEASH_M  # the vehicle is stuck
    assert carrot(3.0, -1.0, 0.01, 0.0, LEASH_M) == LEASH_M  # pulled back to the leash
    assert yaw_carrot(3.1, 1.0, 0.1, 3.1, YAW_LEASH_RAD) == pytest.approx(3.2 - TWO_PI)
    assert yaw_carrot(0.0, 1.0, 2.0, 0.0, YAW_LEASH_RAD) == YAW_LEASH_RAD


def test_the_set_point_block_moves_by_its_feed_forward_between_loads():
    """As ArduCopter advances a position target by its velocity target each loop: a set point
    loaded once with a climb rate keeps climbing, tick by tick, on the leash."""
    dt = 1.0 / 400.0
    v = Vehicle(Config(), pos_ned_m=(0.0, 0.0, -10.0), hovering=True)
    env = Environment(Config().environment, np.random.default_rng(0))
    sp = Setpoint((0.0, 0.0, -10.0), 0.0, (0.0, 0.0, -0.5), 0.2)
    zs, yaws = [], []
    for _ in range(400):
        v.step(dt, sp, env)
        zs.append(v.st[L.S_SP + 2])
        yaws.append(v.st[L.S_SP + L.SP_YAW])
    assert zs[0] == pytest.approx(-10.0 - 0.5 * dt) and zs[99] == pytest.approx(-10.0 - 0.5 * 100 * dt)
    assert np.all(np.diff(zs) < 0.0) and np.all(np.diff(yaws) > 0.0)
    assert abs(zs[-1] - v.kin.pos_ned_m[2]) <= LEASH_M
    assert yaws[-1] == pytest.approx(0.2 * 400 * dt, abs=1e-9)
    assert -v.kin.pos_ned_m[2] > 10.3  # and the vehicle climbs with it
