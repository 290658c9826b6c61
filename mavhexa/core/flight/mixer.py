"""The mixer: a body wrench to rotor speeds, within the rotor bounds, with failed rotors.

Variables are ``omega^2`` in (rad/s)^2; the allocation matrix B (4 x n, rows thrust N, roll,
pitch, yaw N m) maps them to the wrench. :func:`mix` works in steps:

1. The minimum-norm solution omega^2 = B^+ w; if inside its bounds, done (the common case).
2. Redistributed pseudo-inverse: rotors that leave their bounds are pinned there and the rest
   re-solved, which uses the null space of B (needed with a rotor out).
3. If the full wrench is out of reach, yaw goes first: solve thrust, roll and pitch with yaw
   free, then move yaw towards the demand as far as still fits (bisection).
4. If thrust and roll/pitch alone are out of reach: keep roll/pitch, shift thrust within the
   window that fits, and only then scale roll/pitch down (bisection).

A rotor the mixer knows has failed is pinned at zero in every step. The parameters live in a
flat block (``M_*`` offsets, built by :func:`pack_mixer`); the per-call work lives in a scratch
region of :data:`MIX_SCRATCH` floats that the caller provides.
"""

from __future__ import annotations

import math

import numpy as np

from mavhexa.core.flight.jit import floats, kernel, standalone_kernel

MOTORS_MAX = 8  # rotors a mixer block holds
ROWS = 4  # thrust, roll, pitch, yaw

# ------------------------------------------------------------------ constants block (from its start)
M_N = 0  # number of rotors n
M_B = 1  # allocation matrix, 4 x 8 row-major (B[r][j] at M_B + 8 r + j), zero-padded
M_PINV = M_B + ROWS * MOTORS_MAX  # B^+, known-failed rotors pinned, 8 x 4 (P[j][r] at M_PINV + 4 j + r)
M_LO = M_PINV + MOTORS_MAX * ROWS  # per-rotor lower bound on omega^2, (rad/s)^2 (0 if known failed)
M_HI = M_LO + MOTORS_MAX  # per-rotor upper bound on omega^2, (rad/s)^2 (0 if known failed)
M_SCALE = M_HI + MOTORS_MAX  # row scales max|B[r]| omega_max^2 (N, N m) for the feasibility tolerance
M_PINNED = M_SCALE + ROWS  # 1.0 for a rotor known to have failed, else 0.0
M_EXACT = M_PINNED + MOTORS_MAX  # 1.0 if the pinned B has rank 4 (B B^+ = I), else 0.0
M_SIZE = M_EXACT + 1

# ------------------------------------------------------------------ mix output region (from o)
MIX_OMEGA = 0  # n rotor speed commands, rad/s (the rest of the 8 slots zero)
MIX_WRENCH = MOTORS_MAX  # achieved thrust N, roll, pitch, yaw N m
MIX_SCALES = MOTORS_MAX + ROWS  # thrust, attitude (roll/pitch) and yaw scales, 1 = as asked
MIX_OUT = MIX_SCALES + 3

# ------------------------------------------------------------------ numerical settings
# Eigenvalues of B B^T at or below this fraction of the largest count as zero. Forming B B^T
# squares the singular values, and rounding leaves a zero eigenvalue at about 1e-16 of the
# largest: 1e-12 is 1e4 above that noise (a singular value cutoff of 1e-6), and far below the
# smallest genuine eigenvalue of a multirotor's allocation (the yaw row, (kQ / kT)^2 ~ 1e-4).
PINV_CUTOFF = 1e-12
JACOBI_SWEEPS = 40  # cap on cyclic Jacobi sweeps (a 4 x 4 converges in about 5)
FEASIBLE_TOL = 1e-6  # a solve meets the wrench if every row is within this fraction of its scale
YAW_STEPS = 12  # bisection steps on the yaw moment
ATTITUDE_STEPS = 20  # bisection steps on the roll/pitch scale
PINV_WORK = 3 * ROWS * ROWS  # work floats :func:`pinv` needs for up to 4 rows

# ------------------------------------------------------------------ scratch region (from s0)
MIX_CACHE = 16  # pseudo-inverses kept during one saturated call
_ENTRY = 1 + MOTORS_MAX * ROWS  # key, then an 8 x 4 pseudo-inverse
_X_U = 0  # 8: a solve's omega^2
_X_PIN = 8  # 8: pinned mask of the current solve
_X_PVAL = 16  # 8: pinned values, (rad/s)^2
_X_REST = 24  # 4: the wrench left for the free rotors
_X_WANT = 28  # 4: the wrench a solve must meet
_X_BEST = 32  # 8: best omega^2 so far
_X_UT = 40  # 8: thrust part of the minimum-norm solution
_X_URP = 48  # 8: roll/pitch part of the minimum-norm solution
_X_TMP = 56  # 8: scaled roll/pitch part
_X_WIN = 64  # 2: thrust window (low, high)
_X_COUNT = 66  # 1: pseudo-inverses cached
_X_MAT = 67  # 32: B with the pinned columns zeroed
_X_WORK = _X_MAT + ROWS * MOTORS_MAX  # PINV_WORK
_X_CACHE = _X_WORK + PINV_WORK  # MIX_CACHE entries of _ENTRY
MIX_SCRATCH = _X_CACHE + MIX_CACHE * _ENTRY


@standalone_kernel
def pinv(a, a0, lda, rows, cols, out, o, ldo, work, w0):
    """Moore-Penrose pseudo-inverse of a small matrix, by B^+ = B^T (B B^T)^+.

    B is ``rows`` x ``cols`` at ``a[a0 + r lda + j]``; B^+ (cols x rows) goes to
    ``out[o + j ldo + r]``. (B B^T)^+ comes from a cyclic Jacobi eigen-decomposition, with
    eigenvalues at or below PINV_CUTOFF times the largest taken as zero, so a rank-deficient
    B gives the least-squares minimum-norm inverse. ``work`` needs 3 rows^2 floats from ``w0``.
    Returns the rank (the eigenvalues kept).
    """
    g = w0  # B B^T, diagonalised in place
    v = w0 + rows * rows  # eigenvectors (columns)
    h = v + rows * rows  # (B B^T)^+
    dmax = 0.0
    for r in range(rows):
        for s in range(r, rows):
            acc = 0.0
            for j in range(cols):
                acc += a[a0 + r * lda + j] * a[a0 + s * lda + j]
            work[g + r * rows + s] = acc
            work[g + s * rows + r] = acc
            work[v + r * rows + s] = 0.0
            work[v + s * rows + r] = 0.0
        work[v + r * rows + r] = 1.0
        if work[g + r * rows + r] > dmax:
            dmax = work[g + r * rows + r]
    if not dmax > 0.0:  # a zero matrix
        for j in range(cols):
            for r in range(rows):
                out[o + j * ldo + r] = 0.0
        return 0
    negligible = 1e-18 * dmax
    for _ in range(JACOBI_SWEEPS):
        rotated = False
        for p in range(rows - 1):
            for q in range(p + 1, rows):
                apq = work[g + p * rows + q]
                if abs(apq) <= negligible:
                    continue
                rotated = True
                theta = (work[g + q * rows + q] - work[g + p * rows + p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                cs = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * cs
                work[g + p * rows + p] -= t * apq
                work[g + q * rows + q] += t * apq
                work[g + p * rows + q] = 0.0
                work[g + q * rows + p] = 0.0
                for r in range(rows):
                    if r != p and r != q:
                        grp = work[g + r * rows + p]
                        grq = work[g + r * rows + q]
                        new_p = cs * grp - sn * grq
                        new_q = sn * grp + cs * grq
                        work[g + r * rows + p] = new_p
                        work[g + p * rows + r] = new_p
                        work[g + r * rows + q] = new_q
                        work[g + q * rows + r] = new_q
                    vrp = work[v + r * rows + p]
                    vrq = work[v + r * rows + q]
                    work[v + r * rows + p] = cs * vrp - sn * vrq
                    work[v + r * rows + q] = sn * vrp + cs * vrq
        if not rotated:
            break
    lmax = work[g]
    for k in range(1, rows):
        if work[g + k * rows + k] > lmax:
            lmax = work[g + k * rows + k]
    cutoff = PINV_CUTOFF * lmax
    rank = 0
    for k in range(rows):  # the diagonal becomes the inverse eigenvalues (0 for the null space)
        lam = work[g + k * rows + k]
        if lam > cutoff:
            work[g + k * rows + k] = 1.0 / lam
            rank += 1
        else:
            work[g + k * rows + k] = 0.0
    for r in range(rows):
        for s in range(r, rows):
            acc = 0.0
            for k in range(rows):
                acc += work[v + r * rows + k] * work[v + s * rows + k] * work[g + k * rows + k]
            work[h + r * rows + s] = acc
            work[h + s * rows + r] = acc
    for j in range(cols):
        for r in range(rows):
            acc = 0.0
            for s in range(rows):
                acc += a[a0 + s * lda + j] * work[h + s * rows + r]
            out[o + j * ldo + r] = acc
    return rank


@standalone_kernel
def _pinv_pinned(c, m0, nrows, scratch, s0):
    """Scratch offset of the pseudo-inverse (stride 4) of B's first ``nrows`` rows with the
    rotors of the scratch pinned mask removed, computed once per key during a call."""
    n = int(c[m0 + M_N])
    code = nrows * 256
    for j in range(n):
        if scratch[s0 + _X_PIN + j] != 0.0:
            code += 1 << j
    key = float(code)
    count = int(scratch[s0 + _X_COUNT])
    for e in range(count):
        base = s0 + _X_CACHE + e * _ENTRY
        if scratch[base] == key:
            return base + 1
    if count < MIX_CACHE:
        e = count
        scratch[s0 + _X_COUNT] = float(count + 1)
    else:
        e = MIX_CACHE - 1
    base = s0 + _X_CACHE + e * _ENTRY
    mat = s0 + _X_MAT
    for r in range(nrows):
        for j in range(n):
            if scratch[s0 + _X_PIN + j] != 0.0:
                scratch[mat + r * n + j] = 0.0
            else:
                scratch[mat + r * n + j] = c[m0 + M_B + MOTORS_MAX * r + j]
    for i in range(MOTORS_MAX * ROWS):
        scratch[base + 1 + i] = 0.0
    pinv(scratch, mat, n, nrows, n, scratch, base + 1, ROWS, scratch, s0 + _X_WORK)
    scratch[base] = key
    return base + 1


@standalone_kernel
def _solve(c, m0, nrows, scratch, s0):
    """Redistributed pseudo-inverse: omega^2 within bounds meeting the wanted wrench on the first
    ``nrows`` rows (scratch _X_WANT) into scratch _X_U; 1 if found, 0 if out of reach."""
    n = int(c[m0 + M_N])
    pin, pval, u = s0 + _X_PIN, s0 + _X_PVAL, s0 + _X_U
    rest, want = s0 + _X_REST, s0 + _X_WANT
    for j in range(n):
        scratch[pin + j] = c[m0 + M_PINNED + j]
        scratch[pval + j] = 0.0
    for _ in range(n + 1):
        p = _pinv_pinned(c, m0, nrows, scratch, s0)
        for r in range(nrows):
            acc = 0.0
            for j in range(n):
                if scratch[pin + j] != 0.0:
                    acc += c[m0 + M_B + MOTORS_MAX * r + j] * scratch[pval + j]
            scratch[rest + r] = scratch[want + r] - acc
        for j in range(n):
            if scratch[pin + j] != 0.0:
                scratch[u + j] = scratch[pval + j]
            else:
                acc = 0.0
                for r in range(nrows):
                    acc += scratch[p + ROWS * j + r] * scratch[rest + r]
                scratch[u + j] = acc
        left = False
        for j in range(n):
            if scratch[pin + j] == 0.0:
                x, lo, hi = scratch[u + j], c[m0 + M_LO + j], c[m0 + M_HI + j]
                if not lo <= x <= hi:
                    if lo > x:
                        x = lo
                    if hi < x:
                        x = hi
                    scratch[pin + j] = 1.0
                    scratch[pval + j] = x
                    left = True
        if not left:
            for r in range(nrows):
                acc = 0.0
                for j in range(n):
                    acc += c[m0 + M_B + MOTORS_MAX * r + j] * scratch[u + j]
                if not abs(acc - scratch[want + r]) <= FEASIBLE_TOL * c[m0 + M_SCALE + r]:
                    return 0
            return 1
    return 0


@standalone_kernel
def _thrust_window(c, m0, a, b, scratch, s0):
    """Interval of thrust scales beta >= 0 with lo <= beta a + b <= hi for every rotor (a, b at
    scratch offsets) into scratch _X_WIN; 1 if there is one, 0 if not."""
    n = int(c[m0 + M_N])
    amax = abs(scratch[a])
    hmax = c[m0 + M_HI]
    for j in range(1, n):
        if abs(scratch[a + j]) > amax:
            amax = abs(scratch[a + j])
        if c[m0 + M_HI + j] > hmax:
            hmax = c[m0 + M_HI + j]
    eps = 1e-9 * amax
    tol = 1e-9 * hmax
    blo, bhi = 0.0, math.inf
    for j in range(n):
        aj, bj = scratch[a + j], scratch[b + j]
        lo, hi = c[m0 + M_LO + j], c[m0 + M_HI + j]
        if aj > eps:
            x, y = (lo - bj) / aj, (hi - bj) / aj
        elif aj < -eps:
            x, y = (hi - bj) / aj, (lo - bj) / aj
        else:
            if not lo - tol <= bj <= hi + tol:
                return 0
            continue
        if x > blo:
            blo = x
        if y < bhi:
            bhi = y
    scratch[s0 + _X_WIN] = blo
    scratch[s0 + _X_WIN + 1] = bhi
    return 1 if blo <= bhi * (1.0 + 1e-12) else 0


@standalone_kernel
def _mix_saturated(c, m0, thrust_n, roll_nm, pitch_nm, yaw_nm, out, o, scratch, s0):
    """Steps 2 to 4 of :func:`mix` (same arguments); returns 1."""
    n = int(c[m0 + M_N])
    want, u, best = s0 + _X_WANT, s0 + _X_U, s0 + _X_BEST
    # the stored pseudo-inverse is the first cache entry
    code = 4 * 256
    for j in range(n):
        if c[m0 + M_PINNED + j] != 0.0:
            code += 1 << j
    base = s0 + _X_CACHE
    scratch[base] = float(code)
    for i in range(MOTORS_MAX * ROWS):
        scratch[base + 1 + i] = c[m0 + M_PINV + i]
    scratch[s0 + _X_COUNT] = 1.0
    thrust_scale, attitude_scale, yaw_scale = 1.0, 1.0, 1.0
    scratch[want] = thrust_n
    scratch[want + 1] = roll_nm
    scratch[want + 2] = pitch_nm
    scratch[want + 3] = yaw_nm
    if _solve(c, m0, 4, scratch, s0):
        for j in range(n):
            scratch[best + j] = scratch[u + j]
    elif _solve(c, m0, 3, scratch, s0):  # yaw free fits: move yaw from there towards the demand
        yaw0 = 0.0
        for j in range(n):
            scratch[best + j] = scratch[u + j]
            yaw0 += c[m0 + M_B + MOTORS_MAX * 3 + j] * scratch[u + j]
        lo_s, hi_s = 0.0, 1.0
        for _ in range(YAW_STEPS):
            mid = 0.5 * (lo_s + hi_s)
            scratch[want + 3] = yaw0 + mid * (yaw_nm - yaw0)
            if _solve(c, m0, 4, scratch, s0):
                for j in range(n):
                    scratch[best + j] = scratch[u + j]
                lo_s = mid
            else:
                hi_s = mid
        achieved = yaw0 + lo_s * (yaw_nm - yaw0)
        yaw_scale = achieved / yaw_nm if yaw_nm != 0.0 else 1.0
    else:  # roll/pitch first: the thrust that best fits them, then shrink them if none does
        ut, urp, tmp = s0 + _X_UT, s0 + _X_URP, s0 + _X_TMP
        for j in range(n):
            p = m0 + M_PINV + ROWS * j
            scratch[ut + j] = c[p] * thrust_n
            scratch[urp + j] = c[p + 1] * roll_nm + c[p + 2] * pitch_nm
        if not _thrust_window(c, m0, ut, urp, scratch, s0):
            lo_s, hi_s = 0.0, 1.0
            for _ in range(ATTITUDE_STEPS):
                mid = 0.5 * (lo_s + hi_s)
                for j in range(n):
                    scratch[tmp + j] = mid * scratch[urp + j]
                if _thrust_window(c, m0, ut, tmp, scratch, s0):
                    lo_s = mid
                else:
                    hi_s = mid
            attitude_scale = lo_s
            for j in range(n):
                scratch[urp + j] = lo_s * scratch[urp + j]
            if not _thrust_window(c, m0, ut, urp, scratch, s0):
                scratch[s0 + _X_WIN] = 0.0
                scratch[s0 + _X_WIN + 1] = 0.0
        thrust_scale = 1.0
        if scratch[s0 + _X_WIN] > thrust_scale:
            thrust_scale = scratch[s0 + _X_WIN]
        if scratch[s0 + _X_WIN + 1] < thrust_scale:
            thrust_scale = scratch[s0 + _X_WIN + 1]
        yaw_scale = 0.0
        for j in range(n):
            scratch[best + j] = thrust_scale * scratch[ut + j] + scratch[urp + j]
    for j in range(n):  # within the bounds
        x, lo, hi = scratch[best + j], c[m0 + M_LO + j], c[m0 + M_HI + j]
        if lo > x:
            x = lo
        if hi < x:
            x = hi
        scratch[best + j] = x
    for r in range(ROWS):
        acc = 0.0
        for j in range(n):
            acc += c[m0 + M_B + MOTORS_MAX * r + j] * scratch[best + j]
        out[o + MIX_WRENCH + r] = acc
    for j in range(n):
        out[o + j] = math.sqrt(scratch[best + j])
    out[o + MIX_SCALES] = thrust_scale
    out[o + MIX_SCALES + 1] = attitude_scale
    out[o + MIX_SCALES + 2] = yaw_scale
    return 1


@kernel
def mix(c, m0, thrust_n, roll_nm, pitch_nm, yaw_nm, out, o, scratch, s0):
    """Rotor speed commands for a body wrench (thrust N, roll, pitch, yaw N m), saturating by
    priority, with the mixer block at ``c[m0]``.

    Writes the n commands (rad/s) to ``out[o:o+n]`` (zeros up to 8), the achieved wrench to
    ``out[o+8:o+12]`` and the thrust, attitude and yaw scales to ``out[o+12:o+15]``. ``scratch``
    holds MIX_SCRATCH floats from ``s0`` (used only when saturated).

    Returns 0 on the unsaturated fast path (achieved = demand, scales 1). Returns 1 when it
    saturated, i.e. the checked steps 2 to 4 ran: the minimum-norm solution left the bounds, or
    the pinned B is rank-deficient so that B^+ w need not meet w (M_EXACT 0). The scales may
    then still all be 1, when the redistributed solve met the demand.
    """
    n = int(c[m0 + M_N])
    for j in range(n, MOTORS_MAX):
        out[o + j] = 0.0
    if c[m0 + M_EXACT] == 0.0:  # B^+ w may miss w: only the checked solves will do
        return _mix_saturated(c, m0, thrust_n, roll_nm, pitch_nm, yaw_nm, out, o, scratch, s0)
    for j in range(n):
        p = m0 + M_PINV + ROWS * j
        x = c[p] * thrust_n + c[p + 1] * roll_nm + c[p + 2] * pitch_nm + c[p + 3] * yaw_nm
        if not c[m0 + M_LO + j] <= x <= c[m0 + M_HI + j]:
            return _mix_saturated(c, m0, thrust_n, roll_nm, pitch_nm, yaw_nm, out, o, scratch, s0)
        out[o + j] = x
    for j in range(n):
        out[o + j] = math.sqrt(out[o + j])
    out[o + MIX_WRENCH] = thrust_n
    out[o + MIX_WRENCH + 1] = roll_nm
    out[o + MIX_WRENCH + 2] = pitch_nm
    out[o + MIX_WRENCH + 3] = yaw_nm
    out[o + MIX_SCALES] = 1.0
    out[o + MIX_SCALES + 1] = 1.0
    out[o + MIX_SCALES + 2] = 1.0
    return 0


def pack_mixer(matrix, omega_min_rad_s: float, omega_max_rad_s: float, failed=(),
               reallocate: bool = True) -> list[float]:
    """The mixer constants block (M_SIZE floats) for a 4 x n allocation matrix (n <= 8, rows
    thrust, roll, pitch, yaw per omega^2), rotor speed limits (rad/s) and failed rotors (0-based).

    With ``reallocate`` False the failed rotors are ignored: the block allocates as if every rotor
    worked (the caller zeroes the failed commands).
    """
    b = np.asarray(matrix, dtype=np.float64)
    if b.ndim != 2 or b.shape[0] != ROWS or not 1 <= b.shape[1] <= MOTORS_MAX:
        raise ValueError(f"the allocation matrix must be 4 x n with 1 <= n <= {MOTORS_MAX}, "
                         f"not {b.shape}")
    if not 0.0 <= omega_min_rad_s <= omega_max_rad_s:
        raise ValueError(f"rotor speed limits {omega_min_rad_s}, {omega_max_rad_s} rad/s are not ordered")
    n = b.shape[1]
    known = {int(i) for i in failed} if reallocate else set()
    if any(not 0 <= i < n for i in known):
        raise ValueError(f"failed rotors {sorted(known)} are not all in 0..{n - 1}")
    lo, hi = float(omega_min_rad_s) * float(omega_min_rad_s), float(omega_max_rad_s) * float(omega_max_rad_s)
    block = [0.0] * M_SIZE
    block[M_N] = float(n)
    for r in range(ROWS):
        for j in range(n):
            block[M_B + MOTORS_MAX * r + j] = float(b[r, j])
        block[M_SCALE + r] = float(np.abs(b[r]).max()) * hi
    for j in range(n):
        pinned = j in known
        block[M_LO + j] = 0.0 if pinned else lo
        block[M_HI + j] = 0.0 if pinned else hi
        block[M_PINNED + j] = 1.0 if pinned else 0.0
    mat = floats([0.0 if j in known else float(b[r, j]) for r in range(ROWS) for j in range(n)])
    inv = floats([0.0] * (MOTORS_MAX * ROWS))
    work = floats([0.0] * PINV_WORK)
    rank = pinv(mat, 0, n, ROWS, n, inv, 0, ROWS, work, 0)
    block[M_EXACT] = 1.0 if rank == ROWS else 0.0
    block[M_PINV:M_PINV + MOTORS_MAX * ROWS] = [float(v) for v in inv]
    return block
