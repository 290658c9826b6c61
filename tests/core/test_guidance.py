"""The core's angle wrap: the same bits as Python's float % formula, with or without numba."""

import math

import numpy as np

from mavhexa.core.flight.guidance import PI, TWO_PI, wrap_pi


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
