import math
import random

import numpy as np
import pytest

from mavhexa.core import frames as fr


def random_euler(rng):
    return (rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4), rng.uniform(-3.1, 3.1))


def test_quaternion_and_euler_agree():
    rng = random.Random(1)
    for _ in range(200):
        e = random_euler(rng)
        q = fr.quat_from_euler(*e)
        assert np.allclose(fr.dcm_from_quat(q), fr.dcm_from_euler(*e), atol=1e-12)
        assert np.allclose(fr.euler_from_quat(q), e, atol=1e-9)
        c = np.array(fr.dcm_from_euler(*e))
        assert np.allclose(c @ c.T, np.eye(3), atol=1e-12)


def test_dcm_axes_ned_frd():
    # nose up (positive pitch): the body x axis points up (negative z in NED)
    c = fr.dcm_from_euler(0.0, 0.3, 0.0)
    assert c[2][0] == pytest.approx(-math.sin(0.3))
    # right wing down (positive roll): the body y axis points down
    c = fr.dcm_from_euler(0.3, 0.0, 0.0)
    assert c[2][1] == pytest.approx(math.sin(0.3))
    # yaw 90 deg: the nose points east
    c = fr.dcm_from_euler(0.0, 0.0, math.pi / 2)
    assert np.allclose([c[0][0], c[1][0]], [0.0, 1.0], atol=1e-12)


def test_euler_rate_matrix_is_the_kinematics():
    """d(euler(q))/dt computed numerically equals S(roll, pitch) @ body rates."""
    rng = random.Random(2)
    for _ in range(50):
        e = random_euler(rng)
        w = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2))
        q = fr.quat_from_euler(*e)
        h = 1e-6
        dq = fr.quat_multiply(q, (0.0, *w))
        q2 = tuple(a + 0.5 * h * b for a, b in zip(q, dq))
        n = math.sqrt(sum(v * v for v in q2))
        e2 = fr.euler_from_quat(tuple(v / n for v in q2))
        numeric = [fr.wrap_pi(b - a) / h for a, b in zip(e, e2)]
        s = np.array(fr.euler_rate_matrix(e[0], e[1]))
        assert np.allclose(numeric, s @ w, rtol=1e-4, atol=1e-4)
        assert np.allclose(fr.euler_rates_from_body(e[0], e[1], w), s @ w)
        assert np.allclose(fr.body_rates_from_euler(e[0], e[1], tuple(s @ w)), w)


def test_geodetic_round_trip():
    home = (47.397742, 8.545594, 488.0)
    p = (123.4, -56.7, -20.0)
    lat, lon, alt = fr.geodetic_from_ned(p, home)
    assert alt == pytest.approx(508.0)
    assert np.allclose(fr.ned_from_geodetic(lat, lon, alt, home), p, atol=1e-6)


def test_wrap_pi():
    assert fr.wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert fr.wrap_pi(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
