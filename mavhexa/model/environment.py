"""Environment: mean wind, Dryden turbulence and scripted disturbance force/moment, NED.

Everything is in the earth frame (x north, y east, z down), SI units, angles in radians.
The code is pure and deterministic: the only randomness is the ``numpy.random.Generator``
given to :class:`Environment` (or :class:`Dryden`). See docs/environment.md.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mavhexa.params import Disturbance, EnvironmentParams

FT_M = 0.3048                    # metres per foot (the Dryden scale formulas are in feet)
H_MIN_FT, H_MAX_FT = 10.0, 1000.0  # altitude range of the low-altitude Dryden form
RETUNE_REL = 0.01                # relative change of V, h or dt that recomputes coefficients
CALM_M_S = 1e-3                  # below this horizontal mean wind the u axis points north
NOISE_BLOCK = 4000               # Gaussian numbers drawn per generator call (5 used per step)
SERIES_MAX_X = 1.0               # below this x = dt V / L the noise covariance uses a series

_SQRT3 = math.sqrt(3.0)
# output weights: (1 + sqrt3 T s)/(1 + T s)^2 = C1/(1 + T s) + C2/(1 + T s)^2
_C1, _C2 = _SQRT3, 1.0 - _SQRT3
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class EnvSample:
    """The environment at one instant, earth (NED) frame."""

    wind_ned_m_s: tuple[float, float, float]    # air-mass velocity: mean + turbulence, m/s
    force_ned_n: tuple[float, float, float]     # disturbance force, N
    moment_ned_nm: tuple[float, float, float]   # disturbance moment about the earth axes, N m


# --------------------------------------------------------------------------- Dryden


def dryden_scales(alt_m: float, w20_m_s: float) -> tuple[float, float, float, float, float, float]:
    """MIL-HDBK-1797 low-altitude Dryden scales: (L_u, L_v, L_w) m, (sigma_u, sigma_v, sigma_w) m/s.

    The altitude is clamped to [10, 1000] ft; ``w20_m_s`` is the wind speed at 20 ft.
    """
    h_ft = min(max(alt_m / FT_M, H_MIN_FT), H_MAX_FT)
    k = 0.177 + 0.000823 * h_ft
    l_uv_m = h_ft / k ** 1.2 * FT_M
    sigma_w = 0.1 * w20_m_s
    sigma_uv = sigma_w / k ** 0.4
    return l_uv_m, l_uv_m, h_ft * FT_M, sigma_uv, sigma_uv, sigma_w


def exp_moment(m: int, x: float) -> float:
    """Integral of s^m exp(-2 s) over [0, x] (x >= 0), accurate also for tiny x."""
    if x < SERIES_MAX_X:  # sum_k (-2)^k x^(k+m+1) / (k! (k+m+1)); closed form cancels here
        total, term, k = 0.0, x ** (m + 1), 0
        while abs(term) > 1e-18 * abs(total):
            total += term / (k + m + 1)
            k += 1
            term *= -2.0 * x / k
        return total
    partial, term = 0.0, 1.0  # m!/2^(m+1) (1 - e^(-2x) sum_{j<=m} (2x)^j / j!)
    for j in range(m + 1):
        partial += term
        term *= 2.0 * x / (j + 1)
    return math.factorial(m) / 2.0 ** (m + 1) * (1.0 - math.exp(-2.0 * x) * partial)


def first_order_coeffs(x: float) -> tuple[float, float]:
    """Exact step of the unit-variance Gauss-Markov (Dryden u) shape filter, x = dt V / L.

    Returns (a, b) for z <- a z + b n with n ~ N(0, 1): a = exp(-x), b = sqrt(1 - a^2).
    """
    return math.exp(-x), math.sqrt(-math.expm1(-2.0 * x))


def second_order_coeffs(x: float) -> tuple[float, float, float, float, float]:
    """Exact step of the unit-variance Dryden v/w shape filter, x = dt V / L > 0.

    The state is z1 = n/(1 + T s), z2 = z1/(1 + T s) (T = L/V, white n scaled so that the
    output C1 z1 + C2 z2 has unit variance). Over one step z <- Phi z + chol(Q) (n1, n2) with
    Phi = exp(-x) [[1, 0], [x, 1]] and Q = int_0^x exp(-2s) [[1, s], [s, s^2]] ds.
    Returns (a, a x, l11, l21, l22): a = exp(-x), chol(Q) = [[l11, 0], [l21, l22]].
    """
    a = math.exp(-x)
    q11, q12, q22 = exp_moment(0, x), exp_moment(1, x), exp_moment(2, x)
    l11 = math.sqrt(q11)
    return a, a * x, l11, q12 / l11, math.sqrt(max(q11 * q22 - q12 * q12, 0.0) / q11)


def _advance2(z: tuple[float, float], c: tuple[float, float, float, float, float],
              n1: float, n2: float) -> tuple[float, float]:
    """One exact step of a second-order shape state z with coefficients c (second_order_coeffs)."""
    z1, z2 = z
    a, ax, l11, l21, l22 = c
    return a * z1 + l11 * n1, ax * z1 + a * z2 + l21 * n1 + l22 * n2


class Dryden:
    """Dryden turbulence (u, v, w) in the wind axes, m/s, by exact discrete filters.

    The states are unit-variance shape processes started in their stationary distribution;
    the outputs are those scaled by sigma_u, sigma_v, sigma_w. Filter coefficients are
    recomputed only when V, h or dt moves more than RETUNE_REL from the values they were
    computed for, so they are exact while the flight condition is steady.
    """

    def __init__(self, rng: np.random.Generator, block: int = NOISE_BLOCK) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng must be a numpy.random.Generator")
        self._rng = rng
        self._block = 5 * max(1, block // 5)
        self._noise: list[float] = []
        self._next = 0
        n = self._take5()
        half = math.sqrt(0.5)  # chol of the stationary covariance [[1/2, 1/4], [1/4, 1/4]]
        self._zu = n[0]
        self._zv = (half * n[1], 0.5 * half * (n[1] + n[2]))
        self._zw = (half * n[3], 0.5 * half * (n[3] + n[4]))
        self._v_m_s = self._h_ft = self._dt_s = 0.0  # condition the coefficients are for
        self._sigma_per_w20 = (0.0, 0.0, 0.0)
        self._coeffs: tuple = ()

    def _take5(self) -> list[float]:
        """The next five N(0, 1) numbers from the block, refilled from the generator."""
        i = self._next
        if i + 5 > len(self._noise):
            self._noise = self._rng.standard_normal(self._block).tolist()
            i = 0
        self._next = i + 5
        return self._noise[i:i + 5]

    def _retune(self, v_m_s: float, h_ft: float, dt_s: float) -> None:
        l_u, l_v, l_w, s_u, s_v, s_w = dryden_scales(h_ft * FT_M, 1.0)
        self._v_m_s, self._h_ft, self._dt_s = v_m_s, h_ft, dt_s
        self._sigma_per_w20 = (s_u, s_v, s_w)
        if dt_s > 0.0:
            x = dt_s * v_m_s
            self._coeffs = (first_order_coeffs(x / l_u), second_order_coeffs(x / l_v),
                            second_order_coeffs(x / l_w))

    def step(self, dt_s: float, airspeed_m_s: float, alt_m: float,
             w20_m_s: float) -> tuple[float, float, float]:
        """Advance by dt_s (0: no advance) at airspeed V > 0 and altitude; return (u, v, w), m/s."""
        h_ft = alt_m / FT_M
        h_ft = H_MIN_FT if h_ft < H_MIN_FT else H_MAX_FT if h_ft > H_MAX_FT else h_ft
        if (abs(airspeed_m_s - self._v_m_s) > RETUNE_REL * self._v_m_s
                or abs(h_ft - self._h_ft) > RETUNE_REL * self._h_ft
                or (dt_s > 0.0 and abs(dt_s - self._dt_s) > RETUNE_REL * self._dt_s)):
            if airspeed_m_s <= 0.0:
                raise ValueError(f"airspeed_m_s = {airspeed_m_s} must be > 0")
            self._retune(airspeed_m_s, h_ft, dt_s if dt_s > 0.0 else self._dt_s)
        if dt_s > 0.0:
            n0, n1, n2, n3, n4 = self._take5()
            (au, bu), cv, cw = self._coeffs
            self._zu = au * self._zu + bu * n0
            self._zv = _advance2(self._zv, cv, n1, n2)
            self._zw = _advance2(self._zw, cw, n3, n4)
        elif dt_s < 0.0:
            raise ValueError(f"dt_s = {dt_s} must be >= 0")
        s_u, s_v, s_w = self._sigma_per_w20
        v1, v2 = self._zv
        w1, w2 = self._zw
        return (w20_m_s * s_u * self._zu, w20_m_s * s_v * (_C1 * v1 + _C2 * v2),
                w20_m_s * s_w * (_C1 * w1 + _C2 * w2))


# --------------------------------------------------------------------------- disturbances


def disturbance_shape(d: Disturbance, t_s: float) -> float:
    """Time shape (dimensionless) of one scripted disturbance at t_s; multiplies d.vector_ned."""
    kind = d.kind
    if kind == "constant":
        return 1.0
    if t_s < d.t0_s:
        return 0.0
    if kind == "step":
        return 1.0
    if kind == "sine":
        return math.sin(_TWO_PI * d.freq_hz * (t_s - d.t0_s) + d.phase_rad)
    if t_s >= d.t0_s + d.duration_s:
        return 0.0
    if kind == "pulse":
        return 1.0
    return 0.5 * (1.0 - math.cos(_TWO_PI * (t_s - d.t0_s) / d.duration_s))  # gust: 1 - cos


def mean_wind_from(params: EnvironmentParams) -> tuple[float, float, float]:
    """Mean wind of the scalar parameters (no profile), NED m/s: blowing FROM wind_from_rad."""
    v = params.wind_speed_m_s
    return (-v * math.cos(params.wind_from_rad), -v * math.sin(params.wind_from_rad),
            -params.wind_up_m_s)


# --------------------------------------------------------------------------- environment


class Environment:
    """Wind (mean + Dryden turbulence) and disturbance force/moment at the vehicle, NED."""

    def __init__(self, params: EnvironmentParams, rng: np.random.Generator) -> None:
        self._dryden = Dryden(rng)
        self.set_params(params)

    @property
    def params(self) -> EnvironmentParams:
        """The parameters in force."""
        return self._params

    def set_params(self, params: EnvironmentParams) -> None:
        """Change the parameters live; the turbulence filter state carries on."""
        self._params = params
        # steady terms as 9 numbers: force (N), moment (N m), mean wind (m/s)
        self._base = params.force_ned_n + params.moment_ned_nm + mean_wind_from(params)
        self._disturbances = tuple((d, 0 if d.target == "force" else 3)
                                   for d in params.disturbances)
        self._knot_t = [p.t_s for p in params.profile]
        self._knot_v = [p.force_ned_n + p.moment_ned_nm + p.wind_ned_m_s for p in params.profile]

    def _steady(self, t_s: float) -> list[float]:
        """Constant terms plus the profile at t_s: [force(3) N, moment(3) N m, mean wind(3) m/s]."""
        knots = self._knot_t
        if not knots:
            return list(self._base)
        i = bisect_right(knots, t_s)
        if i == 0 or i == len(knots):  # hold the end values
            return [b + k for b, k in zip(self._base, self._knot_v[i - 1 if i else 0])]
        w = (t_s - knots[i - 1]) / (knots[i] - knots[i - 1])
        return [b + k0 + w * (k1 - k0)
                for b, k0, k1 in zip(self._base, self._knot_v[i - 1], self._knot_v[i])]

    def mean_wind_ned_m_s(self, t_s: float) -> tuple[float, float, float]:
        """Mean wind at t_s (parameters + profile, no turbulence), NED m/s."""
        s = self._steady(t_s)
        return (s[6], s[7], s[8])

    def sample(self, t_s: float, dt_s: float, pos_ned_m: Sequence[float],
               vel_ned_m_s: Sequence[float]) -> EnvSample:
        """Environment at sim time t_s (s); advances the turbulence by dt_s (0: no advance).

        pos_ned_m (m) and vel_ned_m_s (m/s) are the vehicle's NED position and velocity.
        """
        acc = self._steady(t_s)
        for d, off in self._disturbances:
            s = disturbance_shape(d, t_s)
            if s:
                vx, vy, vz = d.vector_ned
                acc[off] += s * vx
                acc[off + 1] += s * vy
                acc[off + 2] += s * vz
        wn, we, wd = acc[6], acc[7], acc[8]
        params = self._params
        if params.turbulence_w20_m_s > 0.0:
            airspeed = math.hypot(vel_ned_m_s[0] - wn, vel_ned_m_s[1] - we, vel_ned_m_s[2] - wd)
            if airspeed < params.turbulence_min_airspeed_m_s:
                airspeed = params.turbulence_min_airspeed_m_s
            tu, tv, tw = self._dryden.step(dt_s, airspeed, -pos_ned_m[2], params.turbulence_w20_m_s)
            horiz = math.hypot(wn, we)
            c, s = (wn / horiz, we / horiz) if horiz > CALM_M_S else (1.0, 0.0)
            wn, we, wd = wn + c * tu - s * tv, we + s * tu + c * tv, wd + tw
        return EnvSample((wn, we, wd), (acc[0], acc[1], acc[2]), (acc[3], acc[4], acc[5]))
