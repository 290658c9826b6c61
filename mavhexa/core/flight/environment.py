"""The environment: mean wind, scripted disturbances, time profile and Dryden turbulence, NED.

Earth frame (x north, y east, z down), SI units, angles in radians. An environment is two flat
float buffers:

- ``ec``, its constants (``E_*`` offsets), packed from ``EnvironmentParams`` by
  :func:`pack_constants`: the steady terms, the turbulence settings, then the disturbance table
  (``D_*`` columns) and the profile-knot table (``K_*`` columns). Its length depends on the two
  counts it stores, so zeros padded at the end are ignored.
- ``es``, its state (``ES_*`` offsets, ``ES_SIZE`` floats): the Dryden shape states, the flight
  condition and coefficients of the filters, a block of ``NOISE_BLOCK`` N(0, 1) numbers with
  its cursor, and the last sample.

A sample is 9 floats (``S_*`` offsets): wind m/s, force N, moment N m, all NED. The noise block
is filled by :func:`refill` from the numpy Generator it is given (by
:meth:`mavhexa.core.model.environment.Environment.refill`, or inside a batch's compiled loop);
nothing else here draws random numbers, and there is no global random state. See
docs/environment.md for the model.
"""

from __future__ import annotations

import math

from mavhexa.core.flight.jit import kernel, standalone_kernel

FT_M = 0.3048                    # metres per foot (the Dryden scale formulas are in feet)
H_MIN_FT = 10.0                  # altitude range of the low-altitude Dryden form, ft
H_MAX_FT = 1000.0
RETUNE_REL = 0.01                # relative change of V, h or dt that recomputes coefficients
CALM_M_S = 1e-3                  # below this horizontal mean wind the u axis points north
NOISE_BLOCK = 4000               # N(0, 1) numbers per refill (5 used per step)
SERIES_MAX_X = 1.0               # below this x = dt V / L the noise covariance uses a series

SQRT3 = math.sqrt(3.0)
# output weights: (1 + sqrt3 T s)/(1 + T s)^2 = C1/(1 + T s) + C2/(1 + T s)^2
C1 = SQRT3
C2 = 1.0 - SQRT3
TWO_PI = 2.0 * math.pi
SQRT_HALF = math.sqrt(0.5)       # chol of the stationary covariance [[1/2, 1/4], [1/4, 1/4]]

# disturbance kinds, stored as floats in D_KIND
KIND_CONSTANT = 0
KIND_STEP = 1
KIND_PULSE = 2
KIND_GUST = 3
KIND_SINE = 4
KIND_CODES = {"constant": KIND_CONSTANT, "step": KIND_STEP, "pulse": KIND_PULSE,
              "gust": KIND_GUST, "sine": KIND_SINE}

# a sample: out[o + S_*]
S_WIND = 0                       # wind (mean + turbulence) 3, m/s
S_FORCE = 3                      # disturbance force 3, N
S_MOMENT = 6                     # disturbance moment about the earth axes 3, N m
SAMPLE_SIZE = 9

# ec: the constants
E_STEADY = 0                     # steady terms in sample order (S_* offsets from here), 9
E_WIND = E_STEADY + S_WIND       # mean wind of the scalar parameters 3, m/s
E_FORCE = E_STEADY + S_FORCE     # constant force 3, N
E_MOMENT = E_STEADY + S_MOMENT   # constant moment 3, N m
E_W20 = 9                        # Dryden W20, m/s (0: no turbulence)
E_MIN_AIRSPEED = 10              # floor on the Dryden airspeed, m/s
E_N_DIST = 11                    # number of disturbance rows
E_N_KNOTS = 12                   # number of profile knots
E_TABLES = 13                    # E_N_DIST rows of D_SIZE, then E_N_KNOTS rows of K_SIZE

# a disturbance row
D_KIND = 0                       # KIND_* code
D_TARGET = 1                     # sample offset it adds to: S_FORCE or S_MOMENT
D_VEC = 2                        # vector 3, N or N m
D_T0 = 5                         # start, s
D_DURATION = 6                   # pulse / gust length, s
D_FREQ = 7                       # sine frequency, Hz
D_PHASE = 8                      # sine phase, rad
D_SIZE = 9

# a profile-knot row
K_T = 0                          # knot time, s
K_VALUES = 1                     # 9 values in sample order: wind m/s, force N, moment N m
K_SIZE = 1 + SAMPLE_SIZE

# es: the state
ES_ZU = 0                        # u shape state (unit variance)
ES_ZV = 1                        # v shape states z1, z2
ES_ZW = 3                        # w shape states z1, z2
ES_V = 5                         # airspeed the coefficients are for, m/s
ES_H_FT = 6                      # altitude they are for (clamped), ft
ES_DT = 7                        # step they are for, s
ES_SIGMA = 8                     # sigma_u, sigma_v, sigma_w per unit W20
ES_CU = 11                       # u coefficients (a, b): first_order_coeffs
ES_CV = 13                       # v coefficients (a, a x, l11, l21, l22): second_order_coeffs
ES_CW = 18                       # w coefficients, as ES_CV
ES_CURSOR = 23                   # next unused index in the noise block
ES_NOISE = 24                    # NOISE_BLOCK N(0, 1) numbers
ES_LAST = ES_NOISE + NOISE_BLOCK  # the last sample, SAMPLE_SIZE
ES_SENSOR_RNG = ES_LAST + SAMPLE_SIZE  # the sensors' generator (mavhexa.core.flight.sensors), 2
ES_SIZE = ES_SENSOR_RNG + 2


# --------------------------------------------------------------------------- Dryden


@standalone_kernel
def dryden_scales(alt_m, w20_m_s):
    """MIL-HDBK-1797 low-altitude Dryden scales: (L_u, L_v, L_w) m, (sigma_u, sigma_v, sigma_w) m/s.

    The altitude is clamped to [10, 1000] ft; ``w20_m_s`` is the wind speed at 20 ft.
    """
    h_ft = alt_m / FT_M
    if h_ft < H_MIN_FT:
        h_ft = H_MIN_FT
    elif h_ft > H_MAX_FT:
        h_ft = H_MAX_FT
    k = 0.177 + 0.000823 * h_ft
    l_uv_m = h_ft / math.pow(k, 1.2) * FT_M
    sigma_w = 0.1 * w20_m_s
    sigma_uv = sigma_w / math.pow(k, 0.4)
    return l_uv_m, l_uv_m, h_ft * FT_M, sigma_uv, sigma_uv, sigma_w


@standalone_kernel
def exp_moment(m, x):
    """Integral of s^m exp(-2 s) over [0, x] (integer m >= 0, x >= 0), accurate also for tiny x."""
    if x < SERIES_MAX_X:  # sum_k (-2)^k x^(k+m+1) / (k! (k+m+1)); closed form cancels here
        term = x
        for _ in range(m):
            term *= x
        total = 0.0
        k = 0
        while abs(term) > 1e-18 * abs(total):
            total += term / (k + m + 1)
            k += 1
            term *= -2.0 * x / k
        return total
    partial = 0.0  # m!/2^(m+1) (1 - e^(-2x) sum_{j<=m} (2x)^j / j!)
    term = 1.0
    for j in range(m + 1):
        partial += term
        term *= 2.0 * x / (j + 1)
    m_factorial = 1.0
    two_pow = 2.0
    for j in range(m):
        m_factorial *= j + 1
        two_pow *= 2.0
    return m_factorial / two_pow * (1.0 - math.exp(-2.0 * x) * partial)


@standalone_kernel
def first_order_coeffs(x):
    """Exact step of the unit-variance Gauss-Markov (Dryden u) shape filter, x = dt V / L.

    Returns (a, b) for z <- a z + b n with n ~ N(0, 1): a = exp(-x), b = sqrt(1 - a^2).
    """
    return math.exp(-x), math.sqrt(-math.expm1(-2.0 * x))


@standalone_kernel
def second_order_coeffs(x):
    """Exact step of the unit-variance Dryden v/w shape filter, x = dt V / L > 0.

    The state is z1 = n/(1 + T s), z2 = z1/(1 + T s) (T = L/V, white n scaled so that the
    output C1 z1 + C2 z2 has unit variance). Over one step z <- Phi z + chol(Q) (n1, n2) with
    Phi = exp(-x) [[1, 0], [x, 1]] and Q = int_0^x exp(-2s) [[1, s], [s, s^2]] ds.
    Returns (a, a x, l11, l21, l22): a = exp(-x), chol(Q) = [[l11, 0], [l21, l22]].
    """
    a = math.exp(-x)
    q11 = exp_moment(0, x)
    q12 = exp_moment(1, x)
    q22 = exp_moment(2, x)
    l11 = math.sqrt(q11)
    det = q11 * q22 - q12 * q12
    if det < 0.0:
        det = 0.0
    return a, a * x, l11, q12 / l11, math.sqrt(det / q11)


@standalone_kernel
def dryden_retune(es, airspeed_m_s, h_ft, dt_s):
    """Sigmas and filter coefficients of es for airspeed V (m/s), altitude h (ft) and step dt (s).

    With dt_s == 0 only the condition and the sigmas change (the coefficients wait for a step).
    """
    l_u, l_v, l_w, s_u, s_v, s_w = dryden_scales(h_ft * FT_M, 1.0)
    es[ES_V] = airspeed_m_s
    es[ES_H_FT] = h_ft
    es[ES_DT] = dt_s
    es[ES_SIGMA] = s_u
    es[ES_SIGMA + 1] = s_v
    es[ES_SIGMA + 2] = s_w
    if dt_s > 0.0:
        x = dt_s * airspeed_m_s
        a, b = first_order_coeffs(x / l_u)
        es[ES_CU] = a
        es[ES_CU + 1] = b
        for at, length in ((ES_CV, l_v), (ES_CW, l_w)):
            es[at], es[at + 1], es[at + 2], es[at + 3], es[at + 4] = second_order_coeffs(x / length)


@kernel
def take5(es):
    """Index in es of the next five N(0, 1) numbers; moves the cursor on.

    A block without five numbers left (not refilled when it should have been) is reused from
    its start.
    """
    i = int(es[ES_CURSOR])
    if i + 5 > NOISE_BLOCK:
        i = 0
    es[ES_CURSOR] = float(i + 5)
    return ES_NOISE + i


@standalone_kernel
def refill(es, rng):
    """Draw the next NOISE_BLOCK standard normals from ``rng`` (a numpy Generator; compiled, numba
    draws the same numbers numpy would) into es's noise block, and reset its cursor."""
    for i in range(NOISE_BLOCK):
        es[ES_NOISE + i] = rng.standard_normal()
    es[ES_CURSOR] = 0.0


@kernel
def noise_used_up(es):
    """1 when es's noise block has fewer than five numbers left (refill before a step), else 0."""
    if es[ES_CURSOR] + 5.0 > NOISE_BLOCK:
        return 1
    return 0


@standalone_kernel
def dryden_start(es):
    """Start es's shape states in their stationary distribution (five numbers from the block).

    Returns noise_used_up(es).
    """
    n = take5(es)
    es[ES_ZU] = es[n]
    es[ES_ZV] = SQRT_HALF * es[n + 1]
    es[ES_ZV + 1] = 0.5 * SQRT_HALF * (es[n + 1] + es[n + 2])
    es[ES_ZW] = SQRT_HALF * es[n + 3]
    es[ES_ZW + 1] = 0.5 * SQRT_HALF * (es[n + 3] + es[n + 4])
    return noise_used_up(es)


@kernel
def advance2(es, z, c, n1, n2):
    """One exact step of the second-order shape state es[z:z+2] with coefficients es[c:c+5]."""
    z1 = es[z]
    z2 = es[z + 1]
    a = es[c]
    es[z] = a * z1 + es[c + 2] * n1
    es[z + 1] = es[c + 1] * z1 + a * z2 + es[c + 3] * n1 + es[c + 4] * n2


@kernel
def dryden_step(es, dt_s, airspeed_m_s, alt_m, w20_m_s, out, o):
    """Dryden turbulence (u, v, w) in the wind axes, m/s, into out[o:o+3]; advances es by dt_s.

    dt_s (s) >= 0 (0: no advance), airspeed V (m/s) > 0, altitude (m), W20 (m/s). The shape
    states are unit-variance processes, scaled by sigma; coefficients are recomputed only when
    V, h or dt moves more than RETUNE_REL from the values they were computed for. Returns
    noise_used_up(es) after an advance, else 0.
    """
    if dt_s < 0.0:
        raise ValueError("dt_s must be >= 0")
    h_ft = alt_m / FT_M
    if h_ft < H_MIN_FT:
        h_ft = H_MIN_FT
    elif h_ft > H_MAX_FT:
        h_ft = H_MAX_FT
    v0 = es[ES_V]
    h0 = es[ES_H_FT]
    dt0 = es[ES_DT]
    if (abs(airspeed_m_s - v0) > RETUNE_REL * v0 or abs(h_ft - h0) > RETUNE_REL * h0
            or (dt_s > 0.0 and abs(dt_s - dt0) > RETUNE_REL * dt0)):
        if airspeed_m_s <= 0.0:
            raise ValueError("airspeed_m_s must be > 0")
        dryden_retune(es, airspeed_m_s, h_ft, dt_s if dt_s > 0.0 else dt0)
    used_up = 0
    if dt_s > 0.0:
        n = take5(es)
        es[ES_ZU] = es[ES_CU] * es[ES_ZU] + es[ES_CU + 1] * es[n]
        advance2(es, ES_ZV, ES_CV, es[n + 1], es[n + 2])
        advance2(es, ES_ZW, ES_CW, es[n + 3], es[n + 4])
        used_up = noise_used_up(es)
    out[o] = w20_m_s * es[ES_SIGMA] * es[ES_ZU]
    out[o + 1] = w20_m_s * es[ES_SIGMA + 1] * (C1 * es[ES_ZV] + C2 * es[ES_ZV + 1])
    out[o + 2] = w20_m_s * es[ES_SIGMA + 2] * (C1 * es[ES_ZW] + C2 * es[ES_ZW + 1])
    return used_up


# --------------------------------------------------------------------------- disturbances, profile


@kernel
def disturbance_shape(ec, r, t_s):
    """Time shape (dimensionless) at t_s (s) of the disturbance row starting at ec[r].

    It multiplies the row's vector: constant 1; step 1 from t0; pulse 1 over [t0, t0 + duration);
    gust 1 - cos over the same window; sine sin(2 pi f (t - t0) + phase) from t0.
    """
    kind = ec[r + D_KIND]
    if kind == KIND_CONSTANT:
        return 1.0
    t0_s = ec[r + D_T0]
    if t_s < t0_s:
        return 0.0
    if kind == KIND_STEP:
        return 1.0
    if kind == KIND_SINE:
        return math.sin(TWO_PI * ec[r + D_FREQ] * (t_s - t0_s) + ec[r + D_PHASE])
    duration_s = ec[r + D_DURATION]
    if t_s >= t0_s + duration_s:
        return 0.0
    if kind == KIND_PULSE:
        return 1.0
    return 0.5 * (1.0 - math.cos(TWO_PI * (t_s - t0_s) / duration_s))  # gust: 1 - cos


@kernel
def steady_terms(ec, t_s, out, o):
    """Steady terms plus the profile at t_s (s) into out[o:o+9]: mean wind m/s, force N, moment N m.

    The profile is linear between knots and holds its end values outside them; of knots at the
    same time the later one applies from that time.
    """
    n_knots = int(ec[E_N_KNOTS])
    if n_knots == 0:
        for j in range(SAMPLE_SIZE):
            out[o + j] = ec[E_STEADY + j]
        return
    k0 = E_TABLES + int(ec[E_N_DIST]) * D_SIZE
    lo = 0  # bisect_right over the knot times
    hi = n_knots
    while lo < hi:
        mid = (lo + hi) // 2
        if t_s < ec[k0 + mid * K_SIZE + K_T]:
            hi = mid
        else:
            lo = mid + 1
    if lo == 0 or lo == n_knots:  # hold the end values
        r = k0 + (lo - 1 if lo > 0 else 0) * K_SIZE + K_VALUES
        for j in range(SAMPLE_SIZE):
            out[o + j] = ec[E_STEADY + j] + ec[r + j]
        return
    r1 = k0 + lo * K_SIZE
    r0 = r1 - K_SIZE
    w = (t_s - ec[r0 + K_T]) / (ec[r1 + K_T] - ec[r0 + K_T])
    for j in range(SAMPLE_SIZE):
        v0 = ec[r0 + K_VALUES + j]
        out[o + j] = ec[E_STEADY + j] + v0 + w * (ec[r1 + K_VALUES + j] - v0)


# --------------------------------------------------------------------------- the sample


@kernel
def env_sample(es, ec, t_s, dt_s, pn, pe, pd, vn, ve, vd, out, o):
    """The environment at sim time t_s (s) for a vehicle at NED position (m) and velocity (m/s).

    Advances the turbulence by dt_s (s, >= 0; 0: no advance). Writes (wind m/s, force N,
    moment N m), NED, to out[o:o+9] and es[ES_LAST:]. Returns 1 when the noise block has just
    been used up (refill es before the next advancing call), else 0.
    """
    if dt_s < 0.0:
        raise ValueError("dt_s must be >= 0")
    steady_terms(ec, t_s, out, o)
    n_dist = int(ec[E_N_DIST])
    for k in range(n_dist):
        r = E_TABLES + k * D_SIZE
        shape = disturbance_shape(ec, r, t_s)
        if shape != 0.0:
            d = o + int(ec[r + D_TARGET])
            out[d] += shape * ec[r + D_VEC]
            out[d + 1] += shape * ec[r + D_VEC + 1]
            out[d + 2] += shape * ec[r + D_VEC + 2]
    used_up = 0
    w20_m_s = ec[E_W20]
    if w20_m_s > 0.0:
        wn = out[o + S_WIND]
        we = out[o + S_WIND + 1]
        wd = out[o + S_WIND + 2]
        an = vn - wn  # airspeed against the mean wind
        ae = ve - we
        ad = vd - wd
        airspeed_m_s = math.sqrt(an * an + ae * ae + ad * ad)
        if airspeed_m_s < ec[E_MIN_AIRSPEED]:
            airspeed_m_s = ec[E_MIN_AIRSPEED]
        used_up = dryden_step(es, dt_s, airspeed_m_s, -pd, w20_m_s, es, ES_LAST)
        tu = es[ES_LAST]
        tv = es[ES_LAST + 1]
        tw = es[ES_LAST + 2]
        horiz_m_s = math.sqrt(wn * wn + we * we)  # u along the mean air motion, v to its right
        if horiz_m_s > CALM_M_S:
            c = wn / horiz_m_s
            s = we / horiz_m_s
        else:
            c = 1.0
            s = 0.0
        out[o + S_WIND] = wn + c * tu - s * tv
        out[o + S_WIND + 1] = we + s * tu + c * tv
        out[o + S_WIND + 2] = wd + tw
    for j in range(SAMPLE_SIZE):
        es[ES_LAST + j] = out[o + j]
    return used_up


# --------------------------------------------------------------------------- packing


def mean_wind_from(params) -> tuple[float, float, float]:
    """Mean wind of the scalar parameters (no profile), NED m/s: blowing FROM wind_from_rad."""
    v = params.wind_speed_m_s
    return (-v * math.cos(params.wind_from_rad), -v * math.sin(params.wind_from_rad),
            -params.wind_up_m_s)


def pack_disturbance(d) -> list[float]:
    """One disturbance row (D_* columns) of a ``Disturbance``."""
    return [float(v) for v in (KIND_CODES[d.kind], S_FORCE if d.target == "force" else S_MOMENT,
                               *d.vector_ned, d.t0_s, d.duration_s, d.freq_hz, d.phase_rad)]


def pack_constants(params) -> list[float]:
    """The ec buffer (E_* layout) of an ``EnvironmentParams``."""
    ec = [*mean_wind_from(params), *params.force_ned_n, *params.moment_ned_nm,
          params.turbulence_w20_m_s, params.turbulence_min_airspeed_m_s,
          len(params.disturbances), len(params.profile)]
    for d in params.disturbances:
        ec += pack_disturbance(d)
    for p in params.profile:
        ec += [p.t_s, *p.wind_ned_m_s, *p.force_ned_n, *p.moment_ned_nm]
    return [float(v) for v in ec]
