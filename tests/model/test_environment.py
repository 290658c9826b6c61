"""Tests of the environment (mavhexa.core.model.environment and its kernels in mavhexa.core.flight.environment):
conventions, disturbances, profile, Dryden turbulence, buffers, compiled = plain-Python bits."""

from __future__ import annotations

import ast
import inspect
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mavhexa.core.flight import environment as core
from mavhexa.core.flight import jit
from mavhexa.core.flight.environment import (
    ES_CURSOR,
    ES_LAST,
    ES_NOISE,
    ES_SIZE,
    NOISE_BLOCK,
    SAMPLE_SIZE,
    disturbance_shape,
    dryden_scales,
    dryden_step,
    env_sample,
    exp_moment,
    first_order_coeffs,
    pack_constants,
    pack_disturbance,
    second_order_coeffs,
)
from mavhexa.core.model import environment as envmod
from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Disturbance, EnvironmentParams, ProfilePoint

SEED = 20240611
POS = (0.0, 0.0, -50.0)   # 50 m altitude
STILL = (0.0, 0.0, 0.0)


def make_env(seed: int = SEED, **kw) -> Environment:
    return Environment(EnvironmentParams(**kw), np.random.default_rng(seed))


# --------------------------------------------------------------------------- Dryden scales


def test_dryden_scales_hand_values() -> None:
    # h = 100 ft: k = 0.177 + 0.000823*100 = 0.2593; k^1.2 = 0.19795 -> L_u = 505.17 ft = 153.98 m;
    # k^0.4 = 0.58280 -> sigma_u = sigma_w / 0.58280 = 1.7158 sigma_w; L_w = 100 ft = 30.48 m.
    l_u, l_v, l_w, s_u, s_v, s_w = dryden_scales(30.48, 10.0)
    assert (l_u, l_v) == pytest.approx((153.976, 153.976), rel=1e-5)
    assert l_w == pytest.approx(30.48, rel=1e-12)
    assert s_w == pytest.approx(1.0, rel=1e-12)          # 0.1 W20
    assert (s_u, s_v) == pytest.approx((1.71585, 1.71585), rel=1e-5)
    # h = 1000 ft: k = 0.177 + 0.823 = 1 exactly, so L_u = L_v = L_w = 1000 ft, sigmas all 0.1 W20.
    expect = (304.8, 304.8, 304.8, 1.0, 1.0, 1.0)
    assert dryden_scales(304.8, 10.0) == pytest.approx(expect, rel=1e-12)


def test_dryden_scales_clamp_altitude() -> None:
    assert dryden_scales(-5.0, 10.0) == dryden_scales(10 * 0.3048, 10.0)   # below 10 ft
    assert dryden_scales(2000.0, 10.0) == dryden_scales(304.8, 10.0)       # above 1000 ft
    # h = 10 ft: k = 0.18523, L_u = 10 / k^1.2 = 75.639 ft = 23.055 m, L_w = 3.048 m.
    assert dryden_scales(0.0, 10.0)[:3] == pytest.approx((23.0548, 23.0548, 3.048), rel=1e-5)


# --------------------------------------------------------------------------- exact discretisation


def quad_moment(m: int, x: float) -> float:
    """int_0^x s^m exp(-2 s) ds by composite 20-point Gauss-Legendre (machine precision)."""
    nodes, weights = np.polynomial.legendre.leggauss(20)
    edges = np.linspace(0.0, x, int(math.ceil(x / 0.25)) + 1)
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        s = 0.5 * (b - a) * nodes + 0.5 * (a + b)
        total += 0.5 * (b - a) * float(np.sum(weights * s ** m * np.exp(-2.0 * s)))
    return total


@pytest.mark.parametrize("x", [1e-7, 1e-3, 0.3, 0.999, 1.001, 3.0, 20.0])
def test_noise_covariance_matches_quadrature(x: float) -> None:
    for m in (0, 1, 2):
        assert exp_moment(m, x) == pytest.approx(quad_moment(m, x), rel=1e-11)
    _, _, l11, l21, l22 = second_order_coeffs(x)
    q = np.array([[l11 * l11, l11 * l21], [l11 * l21, l21 * l21 + l22 * l22]])
    q01 = quad_moment(1, x)
    expect = np.array([[quad_moment(0, x), q01], [q01, quad_moment(2, x)]])
    np.testing.assert_allclose(q, expect, rtol=1e-10)
    a, b = first_order_coeffs(x)
    assert a * a + b * b == pytest.approx(1.0, rel=1e-15)


@pytest.mark.parametrize("x", [0.05, 1.0, 5.0])
def test_discrete_filter_has_continuous_autocorrelation(x: float) -> None:
    """Stationary covariance is preserved and c Phi^k P c' = exp(-k x)(1 - k x / 2) exactly."""
    a, ax, l11, l21, l22 = second_order_coeffs(x)
    phi = np.array([[a, 0.0], [ax, a]])
    chol = np.array([[l11, 0.0], [l21, l22]])
    p = np.array([[0.5, 0.25], [0.25, 0.25]])     # stationary covariance of (z1, z2)
    c = np.array([core.C1, core.C2])
    assert c @ p @ c == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(phi @ p @ phi.T + chol @ chol.T, p, atol=1e-15)
    phik = np.eye(2)
    for k in range(40):
        tau = k * x                                  # lag in units of L/V
        assert c @ phik @ p @ c == pytest.approx(math.exp(-tau) * (1 - tau / 2), abs=1e-14)
        phik = phi @ phik


# --------------------------------------------------------------------------- Dryden statistics

# At 1000 ft all three scales are 304.8 m and all sigmas 0.1 W20 = 1 m/s. The filters see V and L
# only through T = L/V, so an (unphysically) large V = L / 0.05 s makes T = 0.05 s and a short
# run spans many correlation times: M = n dt / T = 20000 for dt = 0.0025 s, 100000 for 0.05 s.
# Statistical standard errors at M = 20000: sample variance sqrt(2/M) = 1.0 % (u) and
# sqrt(1.25/M) = 0.8 % (v, w); mean <= sqrt(2/M) sigma = 0.01 sigma; lag-T autocorrelation
# ~0.01. Tolerances below are 5 % on the variance, 0.05 sigma on the mean and 0.035 on the
# autocorrelation: at least 3.5 standard errors, and the seed is fixed so the test is repeatable.
ALT_1000FT_M = 304.8
T_CORR_S = 0.05
W20 = 10.0


class Twin:
    """The turbulence filters of an environment stepped on their own (dryden_step), same seed."""

    def __init__(self, seed: int = SEED) -> None:
        self.env = make_env(seed)
        self.out = jit.floats([0.0] * 3)

    def step(self, dt_s: float, airspeed_m_s: float, alt_m: float,
             w20_m_s: float) -> tuple[float, float, float]:
        """Wind-axis turbulence (u, v, w), m/s, after advancing by dt_s."""
        out = self.out
        if dryden_step(self.env.es, dt_s, airspeed_m_s, alt_m, w20_m_s, out, 0):
            self.env.refill()
        return (float(out[0]), float(out[1]), float(out[2]))


def dryden_run(dt_s: float, n: int, seed: int = SEED, alt_m: float = ALT_1000FT_M,
               v_m_s: float = ALT_1000FT_M / T_CORR_S) -> np.ndarray:
    d = Twin(seed)
    return np.array([d.step(dt_s, v_m_s, alt_m, W20) for _ in range(n)])


def autocorr(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / ((len(x) - lag) * np.dot(x, x) / len(x)))


@pytest.mark.parametrize("dt_s, n", [(0.0025, 400_000), (0.05, 100_000)])
def test_dryden_statistics_exact_for_any_dt(dt_s: float, n: int) -> None:
    out = dryden_run(dt_s, n)
    lag = round(T_CORR_S / dt_s)                      # lag L/V in samples
    expect_rho = (math.exp(-1.0), 0.5 * math.exp(-1.0), 0.5 * math.exp(-1.0))
    for axis in range(3):                             # u, v, w; sigma = 1 m/s on each
        x = out[:, axis]
        assert abs(x.mean()) < 0.05
        assert x.var() == pytest.approx(1.0, rel=0.05)
        assert autocorr(x, lag) == pytest.approx(expect_rho[axis], abs=0.035)


def test_dryden_axis_sigmas_at_100ft() -> None:
    # 100 ft: sigma_u = sigma_v = 1.7158 m/s, sigma_w = 1 m/s for W20 = 10 m/s. V makes T_u = 0.05 s
    # (T_w = 0.0099 s), dt = 0.05 s, n = 100000: M_u = 1e5 -> std error of the variance < 0.5 %;
    # tolerance 3 %.
    l_u, _, _, s_u, s_v, s_w = dryden_scales(30.48, W20)
    out = dryden_run(0.05, 100_000, alt_m=30.48, v_m_s=l_u / T_CORR_S)
    np.testing.assert_allclose(out.var(axis=0), [s_u ** 2, s_v ** 2, s_w ** 2], rtol=0.03)


def test_rejects_bad_arguments() -> None:
    for w20 in (0.0, W20):
        with pytest.raises(ValueError):
            make_env(turbulence_w20_m_s=w20).sample(1.0, -0.01, POS, STILL)
    with pytest.raises(ValueError):
        Twin().step(-0.01, 5.0, 10.0, W20)
    with pytest.raises(ValueError):
        Twin().step(0.01, 0.0, 10.0, W20)        # airspeed must be > 0
    with pytest.raises(TypeError):
        Environment(EnvironmentParams(), np.random)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- determinism


def wind_series(env: Environment, n: int = 300, dt_s: float = 0.0025) -> list[tuple]:
    return [env.sample(k * dt_s, dt_s, POS, (3.0, -1.0, 0.5)).wind_ned_m_s for k in range(n)]


def test_same_seed_same_samples_different_seed_differs() -> None:
    kw = dict(wind_speed_m_s=5.0, wind_from_rad=0.7, turbulence_w20_m_s=8.0)
    a = wind_series(make_env(SEED, **kw))
    assert a == wind_series(make_env(SEED, **kw))
    assert a != wind_series(make_env(SEED + 1, **kw))


def test_dt_zero_does_not_advance() -> None:
    kw = dict(wind_speed_m_s=5.0, turbulence_w20_m_s=8.0)
    ref, env = make_env(**kw), make_env(**kw)
    expect = [ref.sample(0.01 * k, 0.01, POS, STILL) for k in range(20)]
    got = []
    for k in range(20):
        got.append(env.sample(0.01 * k, 0.01, POS, STILL))
        assert env.sample(0.01 * k, 0.0, POS, STILL) == got[-1]   # repeat, no advance
    assert got == expect


# --------------------------------------------------------------------------- mean wind


@pytest.mark.parametrize("from_rad, expect", [
    (0.0, (-4.0, 0.0, -1.5)),              # from north: air moves south
    (math.pi / 2, (0.0, -4.0, -1.5)),      # from east: air moves west
    (math.pi, (4.0, 0.0, -1.5)),           # from south: air moves north
    (-math.pi / 2, (0.0, 4.0, -1.5)),      # from west: air moves east
])
def test_wind_direction_convention(from_rad: float, expect: tuple) -> None:
    env = make_env(wind_speed_m_s=4.0, wind_from_rad=from_rad, wind_up_m_s=1.5)  # up 1.5 -> z -1.5
    assert env.mean_wind_ned_m_s(3.0) == pytest.approx(expect, abs=1e-12)
    assert env.sample(3.0, 0.0025, POS, STILL).wind_ned_m_s == pytest.approx(expect, abs=1e-12)


def test_turbulence_off_gives_exactly_mean_wind() -> None:
    env = make_env(wind_speed_m_s=6.0, wind_from_rad=1.1, wind_up_m_s=0.3,
                   profile=(ProfilePoint(t_s=1.0, wind_ned_m_s=(1.0, 0.0, 0.0)),
                            ProfilePoint(t_s=4.0, wind_ned_m_s=(0.0, 2.0, -1.0))),
                   disturbances=(Disturbance(kind="sine", vector_ned=(1.0, 2.0, 3.0)),))
    for k in range(400):
        t = 0.0125 * k
        assert env.sample(t, 0.0125, POS, (2.0, 1.0, 0.0)).wind_ned_m_s == env.mean_wind_ned_m_s(t)


# --------------------------------------------------------------------------- disturbances

VEC = (1.0, -2.0, 3.0)


@pytest.mark.parametrize("kind, extra, times_shapes", [
    ("constant", dict(t0_s=5.0), [(0.0, 1.0), (100.0, 1.0)]),
    ("step", dict(t0_s=2.0), [(1.999, 0.0), (2.0, 1.0), (50.0, 1.0)]),
    ("pulse", dict(t0_s=2.0, duration_s=0.5), [(1.99, 0.0), (2.0, 1.0), (2.49, 1.0), (2.5, 0.0)]),
    ("gust", dict(t0_s=2.0, duration_s=4.0),
     [(1.9, 0.0), (2.0, 0.0), (3.0, 0.5), (4.0, 1.0), (5.0, 0.5), (6.0, 0.0), (7.0, 0.0)]),
    ("sine", dict(t0_s=1.0, freq_hz=0.25, phase_rad=0.5),
     [(0.5, 0.0), (1.0, math.sin(0.5)), (2.0, math.cos(0.5)), (3.0, -math.sin(0.5))]),
])
def test_disturbance_shapes(kind: str, extra: dict, times_shapes: list) -> None:
    for target in ("force", "moment"):
        d = Disturbance(kind=kind, target=target, vector_ned=VEC, **extra)
        env = make_env(disturbances=(d,))
        row = jit.floats(pack_disturbance(d))
        for t, shape in times_shapes:
            assert disturbance_shape(row, 0, t) == pytest.approx(shape, abs=1e-12)
            s = env.sample(t, 0.0025, POS, STILL)
            hit, other = (s.force_ned_n, s.moment_ned_nm) if target == "force" else \
                (s.moment_ned_nm, s.force_ned_n)
            assert hit == pytest.approx(tuple(shape * v for v in VEC), abs=1e-12)
            assert other == (0.0, 0.0, 0.0)


def test_constant_terms_and_disturbances_add() -> None:
    env = make_env(force_ned_n=(0.5, 0.0, -1.0), moment_ned_nm=(0.0, 0.1, 0.0),
                   disturbances=(Disturbance(kind="step", vector_ned=(1.0, 1.0, 0.0), t0_s=1.0),
                                 Disturbance(kind="constant", vector_ned=(0.0, 2.0, 0.0)),
                                 Disturbance(kind="pulse", target="moment",
                                             vector_ned=(0.0, 0.0, 0.2), t0_s=0.0, duration_s=2.0)))
    s = env.sample(1.5, 0.0025, POS, STILL)
    assert s.force_ned_n == pytest.approx((1.5, 3.0, -1.0))
    assert s.moment_ned_nm == pytest.approx((0.0, 0.1, 0.2))
    s = env.sample(0.5, 0.0025, POS, STILL)
    assert s.force_ned_n == pytest.approx((0.5, 2.0, -1.0))


# --------------------------------------------------------------------------- profile


def test_profile_interpolation_and_hold() -> None:
    knots = (ProfilePoint(t_s=1.0, force_ned_n=(2.0, 0.0, 0.0), moment_ned_nm=(0.0, 0.0, 0.2),
                          wind_ned_m_s=(1.0, 0.0, 0.0)),
             ProfilePoint(t_s=3.0, force_ned_n=(4.0, -2.0, 0.0), moment_ned_nm=(0.0, 0.0, -0.2),
                          wind_ned_m_s=(3.0, 1.0, 0.0)))
    env = make_env(wind_speed_m_s=2.0, profile=knots)   # from north: mean (-2, 0, 0) + profile
    cases = [  # t, force, moment, wind
        (0.0, (2.0, 0.0, 0.0), (0.0, 0.0, 0.2), (-1.0, 0.0, 0.0)),     # held before the first knot
        (1.0, (2.0, 0.0, 0.0), (0.0, 0.0, 0.2), (-1.0, 0.0, 0.0)),
        (2.0, (3.0, -1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.5, 0.0)),     # halfway
        (2.5, (3.5, -1.5, 0.0), (0.0, 0.0, -0.1), (0.5, 0.75, 0.0)),
        (3.0, (4.0, -2.0, 0.0), (0.0, 0.0, -0.2), (1.0, 1.0, 0.0)),
        (99.0, (4.0, -2.0, 0.0), (0.0, 0.0, -0.2), (1.0, 1.0, 0.0)),   # held after the last knot
    ]
    for t, force, moment, wind in cases:
        s = env.sample(t, 0.0025, POS, STILL)
        assert s.force_ned_n == pytest.approx(force, abs=1e-12)
        assert s.moment_ned_nm == pytest.approx(moment, abs=1e-12)
        assert s.wind_ned_m_s == pytest.approx(wind, abs=1e-12)
        assert env.mean_wind_ned_m_s(t) == pytest.approx(wind, abs=1e-12)


def test_profile_repeated_knot_is_a_step_and_no_profile_is_zero() -> None:
    a, b = (1.0, 0.0, 0.0), (0.0, 5.0, 0.0)
    env = make_env(profile=tuple(ProfilePoint(t_s=t, force_ned_n=f)
                                 for t, f in ((0.0, a), (5.0, a), (5.0, b), (8.0, b))))
    assert env.sample(4.999, 0.0, POS, STILL).force_ned_n == pytest.approx(a)
    assert env.sample(5.0, 0.0, POS, STILL).force_ned_n == pytest.approx(b)
    s = make_env().sample(1.0, 0.0025, POS, STILL)
    assert s == envmod.EnvSample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- turbulence axes


@pytest.mark.parametrize("kw, vel, airspeed, rotate", [
    # from west: air moves east, so u -> east and v (a right angle to the right of u) -> south
    (dict(wind_speed_m_s=6.0, wind_from_rad=-math.pi / 2), (0.0, 0.0, 0.0), 6.0,
     lambda u, v, w: (-v, u, w)),
    # calm: u -> north, v -> east; airspeed from the vehicle velocity
    (dict(), (3.0, 4.0, 0.0), 5.0, lambda u, v, w: (u, v, w)),
    # calm and hovering: airspeed floored at turbulence_min_airspeed_m_s
    (dict(turbulence_min_airspeed_m_s=2.0), (0.0, 0.0, 0.0), 2.0, lambda u, v, w: (u, v, w)),
])
def test_turbulence_axes_and_airspeed(kw: dict, vel: tuple, airspeed: float, rotate) -> None:
    env = make_env(turbulence_w20_m_s=W20, **kw)
    twin = Twin(SEED)     # the environment's filters draw the same numbers
    for k in range(50):
        s = env.sample(0.0025 * k, 0.0025, POS, vel)
        mean = env.mean_wind_ned_m_s(0.0025 * k)
        turb = rotate(*twin.step(0.0025, airspeed, -POS[2], W20))
        assert tuple(w - m for w, m in zip(s.wind_ned_m_s, mean)) == pytest.approx(turb, abs=1e-12)


# --------------------------------------------------------------------------- live changes


def test_set_params_keeps_turbulence_state() -> None:
    kw = dict(wind_speed_m_s=5.0, turbulence_w20_m_s=5.0)
    ref, env = make_env(**kw), make_env(**kw)
    for k in range(100):
        assert env.sample(0.01 * k, 0.01, POS, STILL) == ref.sample(0.01 * k, 0.01, POS, STILL)
    new = EnvironmentParams(force_ned_n=(0.0, 1.0, 0.0), **kw)
    env.set_params(new)
    assert env.params is new
    for k in range(100, 200):
        s, r = env.sample(0.01 * k, 0.01, POS, STILL), ref.sample(0.01 * k, 0.01, POS, STILL)
        assert s.wind_ned_m_s == r.wind_ned_m_s     # filters carried on, not restarted
        assert s.force_ned_n == (0.0, 1.0, 0.0)
    # doubling W20 without advancing doubles the current turbulence exactly
    before = env.sample(2.0, 0.0, POS, STILL).wind_ned_m_s
    env.set_params(EnvironmentParams(wind_speed_m_s=5.0, turbulence_w20_m_s=10.0))
    after = env.sample(2.0, 0.0, POS, STILL).wind_ned_m_s
    assert after[0] + 5.0 == pytest.approx(2 * (before[0] + 5.0), abs=1e-12)
    assert after[1:] == pytest.approx(tuple(2 * b for b in before[1:]), abs=1e-12)
    # and a live change of the mean wind keeps running
    env.set_params(EnvironmentParams(wind_speed_m_s=12.0, wind_from_rad=2.0,
                                     turbulence_w20_m_s=10.0))
    for k in range(201, 260):
        assert all(math.isfinite(v) for v in env.sample(0.01 * k, 0.01, POS, STILL).wind_ned_m_s)


# --------------------------------------------------------------------------- purity


@pytest.mark.parametrize("module", [envmod, core])
def test_module_is_pure(module) -> None:
    tree = ast.parse(inspect.getsource(module))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add((node.module or "").split(".")[0])
    assert not imported & {"asyncio", "socket", "time", "random", "datetime", "threading"}
    # the only use of numpy.random is the Generator type: no global random state
    uses = {node.attr for node in ast.walk(tree)
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
            and node.value.attr == "random"}
    assert uses <= {"Generator"}
    if module is core:
        assert "numpy" not in imported     # the kernels get their noise from the caller


# --------------------------------------------------------------------------- buffers and noise


def test_noise_drawn_in_blocks_five_per_step() -> None:
    """A block of NOISE_BLOCK from the generator at the start (five used for the stationary
    state), five more per advancing step, the next block when fewer than five are left."""
    env = make_env(turbulence_w20_m_s=W20)
    ref = np.random.default_rng(SEED)
    block = slice(ES_NOISE, ES_NOISE + NOISE_BLOCK)
    assert list(env.es[block]) == ref.standard_normal(NOISE_BLOCK).tolist()
    assert env.es[ES_CURSOR] == 5.0
    steps = NOISE_BLOCK // 5 - 1                       # the steps that use up the first block
    for k in range(steps):
        env.sample(0.0025 * k, 0.0025, POS, STILL)
        env.sample(0.0025 * k, 0.0, POS, STILL)       # no advance, no numbers
    assert env.es[ES_CURSOR] == 0.0
    assert list(env.es[block]) == ref.standard_normal(NOISE_BLOCK).tolist()
    calm = make_env()                                  # turbulence off: no numbers after the start
    for k in range(steps + 10):
        calm.sample(0.0025 * k, 0.0025, POS, STILL)
    assert calm.es[ES_CURSOR] == 5.0


def test_last_sample_kept_in_state() -> None:
    env = make_env(wind_speed_m_s=3.0, turbulence_w20_m_s=W20, force_ned_n=(1.0, 2.0, 3.0),
                   disturbances=(Disturbance(kind="sine", target="moment", vector_ned=VEC),))
    assert len(env.es) == ES_SIZE
    for k in range(10):
        s = env.sample(0.1 * k, 0.01, POS, (1.0, 0.0, 0.0))
        assert tuple(env.es[ES_LAST:ES_LAST + SAMPLE_SIZE]) == (
            *s.wind_ned_m_s, *s.force_ned_n, *s.moment_ned_nm)


KITCHEN_SINK = EnvironmentParams(
    wind_speed_m_s=5.0, wind_from_rad=0.7, wind_up_m_s=0.4, turbulence_w20_m_s=8.0,
    force_ned_n=(0.5, 0.0, -1.0), moment_ned_nm=(0.0, 0.1, 0.0),
    disturbances=(Disturbance(kind="step", vector_ned=(1.0, 1.0, 0.0), t0_s=1.0),
                  Disturbance(kind="constant", vector_ned=(0.0, 2.0, 0.0)),
                  Disturbance(kind="pulse", target="moment", vector_ned=(0.0, 0.0, 0.2),
                              t0_s=0.5, duration_s=2.0),
                  Disturbance(kind="gust", vector_ned=(3.0, 0.0, 1.0), t0_s=2.0, duration_s=1.5),
                  Disturbance(kind="sine", target="moment", vector_ned=(0.05, 0.0, 0.01),
                              t0_s=0.3, freq_hz=0.7, phase_rad=0.4)),
    profile=(ProfilePoint(t_s=1.0, wind_ned_m_s=(1.0, 0.0, 0.0), force_ned_n=(0.0, 1.0, 0.0)),
             ProfilePoint(t_s=3.0, wind_ned_m_s=(-6.0, 2.0, -1.0), moment_ned_nm=(0.0, 0.0, 0.3)),
             ProfilePoint(t_s=3.0, wind_ned_m_s=(0.0, 0.0, 0.0)),
             ProfilePoint(t_s=4.5, wind_ned_m_s=(0.0, 3.0, 0.0))))


def test_zero_padded_constants_give_the_same_samples() -> None:
    """Constants rows of different lengths stacked and padded with zeros, as a batch holds them."""
    all_params = (KITCHEN_SINK, EnvironmentParams(wind_speed_m_s=2.0, turbulence_w20_m_s=3.0))
    packed = [pack_constants(p) for p in all_params]
    width = max(len(p) for p in packed) + 7
    padded = [p + [0.0] * (width - len(p)) for p in packed]
    batch = np.array(padded) if jit.HAVE_NUMBA else padded
    for row, params in enumerate(all_params):
        ref = Environment(params, np.random.default_rng(SEED))
        env = Environment(params, np.random.default_rng(SEED))
        env.ec = batch[row]
        for k in range(1000):
            t_s, pos, vel = 0.005 * k, (0.0, 1.0, -2.0 - 0.1 * k), (2.0, -1.0, 0.0)
            s = ref.sample(t_s, 0.005, pos, vel)
            assert env.sample(t_s, 0.005, pos, vel) == s
            assert env.mean_wind_ned_m_s(t_s) == ref.mean_wind_ned_m_s(t_s)
        # straight into an offset of a longer buffer, without advancing
        out = jit.floats([0.0] * (SAMPLE_SIZE + 4))
        assert env_sample(env.es, env.ec, 5.0, 0.0, 0.0, 1.0, -20.0, 2.0, -1.0, 0.0, out, 4) == 0
        s = ref.sample(5.0, 0.0, (0.0, 1.0, -20.0), (2.0, -1.0, 0.0))
        assert tuple(out[4:]) == (*s.wind_ned_m_s, *s.force_ned_n, *s.moment_ned_nm)


# The same run, in the compiled and in the plain-Python mode: every value as float.hex.
BITS_SCRIPT = """
import math
import numpy as np
from mavhexa.core.flight import environment as core
from mavhexa.core.model.environment import Environment

def run(params):
    env = Environment(params, np.random.default_rng(5))
    vals = []
    for k in range(2000):
        t_s = 0.0025 * k
        dt_s = 0.0 if k % 9 == 0 else 0.2 if 1000 <= k < 1100 else 0.0025   # 0.2: x > 1 too
        pos = (3.0 * math.sin(0.01 * k), 1.0, -0.5 - 0.2 * k)   # through both altitude clamps
        vel = (4.0 * math.cos(0.01 * k), 1.0, -0.5)
        s = env.sample(t_s, dt_s, pos, vel)
        vals += [*s.wind_ned_m_s, *s.force_ned_n, *s.moment_ned_nm, *env.mean_wind_ned_m_s(t_s)]
        vals += list(env.es[:core.ES_NOISE])
    for x in (1e-9, 1e-6, 0.01, 0.5, 0.999, 1.0, 1.001, 2.5, 30.0):
        vals += [*core.second_order_coeffs(x), *core.first_order_coeffs(x)]
        vals += [core.exp_moment(m, x) for m in range(4)]
    for alt_m in (-3.0, 0.0, 3.0, 10.0, 33.3, 100.0, 250.0, 304.8, 500.0):
        vals += core.dryden_scales(alt_m, 9.0)
    return [float(v).hex() for v in vals]
"""


def bits_in_subprocess(jit_on: bool) -> list[str]:
    """BITS_SCRIPT's run(KITCHEN_SINK) in a fresh interpreter, compiled or plain Python."""
    root = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items() if k not in ("MAVHEXA_JIT", "NUMBA_DISABLE_JIT")}
    env["MAVHEXA_JIT"] = "1" if jit_on else "0"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(root), env.get("PYTHONPATH"))))
    code = "\n".join((BITS_SCRIPT, "from mavhexa.core.flight import jit",
                      f"assert jit.HAVE_NUMBA is {jit_on}",
                      "from tests.model.test_environment import KITCHEN_SINK",
                      "print('\\n'.join(run(KITCHEN_SINK)))"))
    done = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True,
                          text=True, timeout=600, check=True)
    return done.stdout.split()


def test_compiled_and_plain_python_give_the_same_bits() -> None:
    pytest.importorskip("numba")
    if jit.HAVE_NUMBA:
        space: dict = {}
        exec(BITS_SCRIPT, space)
        compiled = space["run"](KITCHEN_SINK)
    else:
        compiled = bits_in_subprocess(jit_on=True)
    plain = bits_in_subprocess(jit_on=False)
    assert len(compiled) == len(plain) > 2000 * 9
    assert compiled == plain
