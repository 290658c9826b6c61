import itertools
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from mavhexa.core.flight import jit
from mavhexa.core.flight import mixer as mx
from mavhexa.core.model.rotors import allocation_matrix, hover_speed_rad_s
from mavhexa.core.params import Airframe, Rotor

A, R = Airframe(), Rotor()
W = A.mass_kg * A.gravity_m_s2
B = allocation_matrix(A)
N = B.shape[1]
SCALE = np.abs(B).max(axis=1) * R.omega_max_rad_s ** 2
ROOT = pathlib.Path(__file__).resolve().parents[2]


def block(failed=(), reallocate=True, rotor=R):
    return jit.floats(mx.pack_mixer(B, rotor.omega_min_rad_s, rotor.omega_max_rad_s, failed, reallocate))


def mix(c, thrust, roll, pitch, yaw):
    """(saturated flag, omega rad/s, achieved wrench, scales) with the block at an offset."""
    c = jit.floats([0.0] * 3 + [float(v) for v in c])
    out = jit.floats([0.0] * (mx.MIX_OUT + 2))
    scratch = jit.floats([0.0] * (mx.MIX_SCRATCH + 5))
    flag = mx.mix(c, 3, float(thrust), float(roll), float(pitch), float(yaw), out, 2, scratch, 5)
    out = [float(v) for v in out]
    return flag, out[2:2 + N], out[2 + 8:2 + 12], out[2 + 12:2 + 15]


def achieved(omega):
    return B @ np.square(omega)


def test_layout_sizes():
    assert mx.M_SIZE == len(mx.pack_mixer(B, 0.0, 700.0))
    assert mx.MIX_OUT == 15
    assert mx.MIX_SCRATCH > 0
    with pytest.raises(ValueError):
        mx.pack_mixer(np.zeros((3, 6)), 0.0, 700.0)
    with pytest.raises(ValueError):
        mx.pack_mixer(np.zeros((4, 9)), 0.0, 700.0)
    with pytest.raises(ValueError):
        mx.pack_mixer(B, 0.0, 700.0, failed=(6,))


def test_pack_stores_the_pinned_pinv_and_bounds():
    c = mx.pack_mixer(B, 100.0, 700.0, failed=(2,))
    assert c[mx.M_N] == N
    stored = np.array(c[mx.M_PINV:mx.M_PINV + 32]).reshape(8, 4)
    b = B.copy()
    b[:, 2] = 0.0
    assert np.allclose(stored[:N], np.linalg.pinv(b), rtol=0, atol=1e-10 * np.abs(np.linalg.pinv(b)).max())
    assert not stored[2].any() and not stored[N:].any()
    assert c[mx.M_LO + 2] == c[mx.M_HI + 2] == 0.0 and c[mx.M_PINNED + 2] == 1.0
    assert c[mx.M_LO] == 100.0 ** 2 and c[mx.M_HI] == 700.0 ** 2 and c[mx.M_PINNED] == 0.0
    assert c[mx.M_SCALE:mx.M_SCALE + 4] == pytest.approx(np.abs(B).max(axis=1) * 700.0 ** 2, rel=1e-15)
    assert c[mx.M_EXACT] == 1.0
    assert mx.pack_mixer(B, 0.0, 700.0, failed=(0, 1))[mx.M_EXACT] == 0.0  # rank 3
    # not reallocating: the mixer allocates as if every rotor worked
    assert mx.pack_mixer(B, 0.0, 700.0, (2,), reallocate=False) == mx.pack_mixer(B, 0.0, 700.0)


def test_hover_trim_and_round_trip():
    flag, omega, wrench, scales = mix(block(), W, 0.0, 0.0, 0.0)
    assert flag == 0 and scales == [1.0, 1.0, 1.0]
    assert np.allclose(omega, hover_speed_rad_s(A), rtol=1e-12)
    rng = np.random.default_rng(3)
    c = block()
    for _ in range(100):
        w = (W * rng.uniform(0.6, 1.4), *rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.05, 0.05))
        flag, omega, wrench, scales = mix(c, *w)
        assert flag == 0 and scales == [1.0, 1.0, 1.0] and wrench == pytest.approx(w, rel=0, abs=0)
        assert np.allclose(achieved(omega), w, rtol=1e-9, atol=1e-9)


def test_saturation_gives_up_yaw_first():
    flag, omega, wrench, scales = mix(block(), W, 1.0, 0.5, 5.0)  # far more yaw than there is
    assert flag == 1
    assert wrench[0] == pytest.approx(W) and wrench[1:3] == pytest.approx((1.0, 0.5))
    assert 0.0 < wrench[3] < 5.0 and scales[2] < 1.0 and scales[:2] == [1.0, 1.0]
    assert all(0.0 <= w <= R.omega_max_rad_s for w in omega)


def test_saturation_keeps_roll_pitch_over_thrust():
    flag, omega, wrench, scales = mix(block(), 2.5 * W, 2.0, 0.0, 0.0)  # more thrust than there is
    assert flag == 1
    assert wrench[1] == pytest.approx(2.0, rel=1e-6)
    assert wrench[0] < 2.5 * W and scales[0] < 1.0
    flag, omega, wrench, scales = mix(block(), W, 40.0, 0.0, 0.0)  # impossible roll: scaled, sign kept
    assert 0 < wrench[1] < 40.0 and scales[1] < 1.0
    flag, omega, wrench, scales = mix(block(), -5.0, 0.5, 0.0, 0.0)  # thrust below the minimum
    assert flag == 1 and wrench[0] >= 0.0 and all(w >= 0.0 for w in omega)


@pytest.mark.parametrize("failed", range(N))
def test_one_rotor_out_still_carries_the_weight_level(failed):
    c = block([failed])
    for roll, pitch in itertools.product((-0.3, 0.0, 0.3), repeat=2):
        flag, omega, wrench, scales = mix(c, W, roll, pitch, 0.0)
        assert omega[failed] == 0.0
        got = achieved(omega)
        assert got[0] == pytest.approx(W, rel=1e-6)
        assert got[1:3] == pytest.approx((roll, pitch), abs=1e-6)  # roll/pitch kept, yaw may give


@pytest.mark.parametrize("pair", [(0, 1), (2, 3), (4, 5)])
def test_two_opposite_rotors_out_can_still_hover(pair):
    flag, omega, wrench, scales = mix(block(pair), W, 0.0, 0.0, 0.0)
    assert scales == [1.0, 1.0, 1.0]
    assert omega[pair[0]] == omega[pair[1]] == 0.0
    assert np.allclose(achieved(omega), (W, 0.0, 0.0, 0.0), rtol=0, atol=1e-6 * SCALE.max())


def test_rank_deficient_allocation_reports_what_it_achieves():
    """With two opposite rotors out pitch and yaw share the remaining rotors: a yaw demand
    cannot be met at zero pitch, and the mixer says so instead of claiming it."""
    flag, omega, wrench, scales = mix(block((0, 1)), W, 0.0, 0.0, -3.0)
    assert flag == 1 and scales[2] < 1.0
    assert np.allclose(achieved(omega), wrench, rtol=0, atol=1e-9 * SCALE.max())
    assert wrench[2] == pytest.approx(0.0, abs=1e-6 * SCALE[2])


def demands(rng, count):
    """Demands around hover and beyond every limit."""
    out = []
    for k in range(count):
        kind = k % 5
        if kind == 0:
            w = (W * rng.uniform(0.6, 1.4), *rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.05, 0.05))
        elif kind == 1:
            w = (W, *rng.uniform(-1.0, 1.0, 2), rng.uniform(-6.0, 6.0))  # big yaw
        elif kind == 2:
            w = (W, *rng.uniform(-40.0, 40.0, 2), 0.0)  # big roll/pitch
        elif kind == 3:
            w = (W * rng.uniform(2.2, 4.0), *rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.3, 0.3))
        else:
            w = (W * rng.uniform(-1.0, 0.05), *rng.uniform(-2.0, 2.0, 2), rng.uniform(-0.3, 0.3))
        out.append(tuple(float(v) for v in w))
    return out


FAILURES = [()] + [(i,) for i in range(N)] + list(itertools.combinations(range(N), 2))


@pytest.mark.parametrize("failed", FAILURES, ids=str)
def test_failed_rotors_stay_at_zero_and_round_trip(failed):
    c = block(failed)
    for w in demands(np.random.default_rng(len(failed) * 10 + sum(failed)), 40):
        flag, omega, wrench, scales = mix(c, *w)
        assert all(omega[i] == 0.0 for i in failed)
        assert all(R.omega_min_rad_s <= v <= R.omega_max_rad_s for v in omega)
        assert np.all(np.abs(achieved(omega) - wrench) <= 1e-9 * SCALE)  # achieved = B @ u
        if flag == 0:
            assert wrench == list(w) and scales == [1.0, 1.0, 1.0]


# ------------------------------------------------------------------ the pseudo-inverse


def kernel_pinv(a, lda_pad=0, offset=0):
    """mx.pinv on ``a`` stored with extra row padding and offsets; returns (pinv, rank)."""
    m, n = a.shape
    lda, ldo = n + lda_pad, m + lda_pad
    buf = [0.0] * offset + [float(a[r, j]) if j < n else 0.0 for r in range(m) for j in range(lda)]
    out = jit.floats([0.0] * (offset + n * ldo))
    work = jit.floats([0.0] * (offset + 3 * m * m))
    rank = mx.pinv(jit.floats(buf), offset, lda, m, n, out, offset, ldo, work, offset)
    out = np.array([float(v) for v in out][offset:]).reshape(n, ldo)[:, :m]
    return out, rank


def check_pinv(a, p):
    tol = 1e-10 * max(1.0, np.abs(p).max() * np.abs(a).max())
    assert np.abs(a @ p @ a - a).max() <= 1e-10 * np.abs(a).max()
    assert np.abs(p @ a @ p - p).max() <= 1e-10 * np.abs(p).max()
    assert np.abs((a @ p).T - a @ p).max() <= tol
    assert np.abs((p @ a).T - p @ a).max() <= tol
    ref = np.linalg.pinv(a, rtol=1e-6)  # the kernel's eigenvalue cutoff 1e-12 as a singular value one
    assert np.abs(p - ref).max() <= 1e-10 * np.abs(ref).max()


@pytest.mark.parametrize("seed", range(20))
def test_pinv_random(seed):
    rng = np.random.default_rng(seed)
    m, n = int(rng.integers(1, 5)), int(rng.integers(1, 9))
    a = rng.normal(size=(m, n)) * 10.0 ** rng.uniform(-6, 3)
    p, rank = kernel_pinv(a, lda_pad=seed % 3, offset=seed % 4)
    check_pinv(a, p)
    assert rank == min(m, n)


@pytest.mark.parametrize("seed", range(20))
def test_pinv_rank_deficient(seed):
    rng = np.random.default_rng(100 + seed)
    m, n = int(rng.integers(2, 5)), int(rng.integers(2, 9))
    k = int(rng.integers(1, min(m, n)))
    a = rng.normal(size=(m, k)) @ rng.normal(size=(k, n))
    if seed % 3 == 1:
        a[:, rng.integers(0, n)] = 0.0  # a zero column
    elif seed % 3 == 2:
        a[-1] = a[0]  # a repeated row
    p, rank = kernel_pinv(a)
    check_pinv(a, p)
    assert rank == np.linalg.matrix_rank(a)


def test_pinv_of_zero_is_zero():
    p, rank = kernel_pinv(np.zeros((4, 6)))
    assert rank == 0 and not p.any()


@pytest.mark.parametrize("rows", [3, 4])
def test_pinv_of_the_hexa_with_any_rotors_pinned(rows):
    for count in range(N + 1):
        for pinned in itertools.combinations(range(N), count):
            b = B[:rows].copy()
            b[:, list(pinned)] = 0.0
            p, rank = kernel_pinv(b)
            check_pinv(b, p)
            assert rank == np.linalg.matrix_rank(b, rtol=1e-6)


# ------------------------------------------------------------------ compiled and plain agree bit for bit


def hex_run():
    """float.hex of mix outputs on random demands, some saturating, some with failed rotors."""
    rng = np.random.default_rng(7)
    lines = []
    configs = [((), True), ((1,), True), ((4,), True), ((0, 1), True), ((2, 5), True), ((3,), False)]
    for failed, reallocate in configs:
        c = block(failed, reallocate)
        lines.append(" ".join(float(v).hex() for v in c))
        for w in demands(rng, 84) + [(float("nan"), 0.0, 0.0, 0.0), (W, 0.0, 0.0, float("inf"))]:
            flag, omega, wrench, scales = mix(c, *w)
            lines.append(f"{flag} " + " ".join(float(v).hex() for v in omega + wrench + scales))
    return lines


def test_compiled_and_plain_python_give_the_same_bits():
    pytest.importorskip("numba")
    if not jit.HAVE_NUMBA:
        pytest.skip("the mixer is not compiled here")
    env = dict(os.environ, MAVHEXA_JIT="0")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); from mavhexa.core.flight import jit; "
            "assert not jit.HAVE_NUMBA; from tests.core.test_mixer import hex_run; "
            "print(chr(10).join(hex_run()))")
    plain = subprocess.run([sys.executable, "-c", code, str(ROOT)], env=env, cwd=ROOT, capture_output=True,
                           text=True, timeout=300, check=True).stdout.splitlines()
    compiled = hex_run()
    assert len(plain) == len(compiled) == 6 * 87
    assert sum(line[0] == "1" for line in compiled) > 100  # many saturate
    assert plain == compiled
