"""One axis's control law, for each law the core has: first-order SMC, super-twisting, PID.

Sliding-mode laws (paper Section 5, sign corrected): with e = reference - state and the surface
S = de + lam e, the law

    U = (reference acceleration) + lam de + w(S)  (- modelled drift - d_hat, by the caller)

makes dS/dt = -w(S) - (d - d_hat), d the lumped disturbance acceleration:

- :func:`smc`: w = k sw(S), sw = sign() or the boundary layer sat(S / phi); S dS/dt <= -eta |S|
  outside the layer whenever k >= |d - d_hat| + eta (correction 8 in docs/model.md: the paper
  prints -k sign(S), which diverges).
- :func:`sta`: Levant's super-twisting algorithm, w = k1 sqrt|S| sign(S) + v with
  dv/dt = k2 sign(S). The discontinuity is integrated, so w is continuous (no boundary layer),
  and S and dS/dt reach zero in finite time for any perturbation whose rate is bounded by L
  when k2 > L and k1 is large enough (k1 = 1.5 sqrt(L), k2 = 1.1 L is the usual choice); v
  converges to -(d - d_hat), so the law needs no observer. On the inner (attitude) axes the
  caller leaves the reference acceleration out of U and to v: the command filter's
  acceleration w_f^2 (target - value) - 2 w_f rate jumps with every step of the outer loop's
  tilt demand, and fed forward it would put those jumps into the moments.

:func:`pid`: output = p e + integral + d de/dt, the integrator clamped to +-imax, the derivative
on the error (zero at the first step).
"""

from __future__ import annotations

import math

from mavhexa.core.flight.guidance import clamp
from mavhexa.core.flight.jit import kernel


@kernel
def sign(s):
    """sign(s), 0 at 0."""
    return 0.0 if s == 0.0 else math.copysign(1.0, s)


@kernel
def smc(s, k, phi, use_sign):
    """The first-order reaching term k sw(S): sign(S), or sat(S / phi) in the boundary layer."""
    if use_sign:
        return k * sign(s)
    v = s / phi
    return k * (-1.0 if v < -1.0 else 1.0 if v > 1.0 else v)


@kernel
def sta(s, k1, k2, st, at, dt):
    """The super-twisting term k1 sqrt|S| sign(S) + v, with v = st[at] advanced by k2 sign(S) dt."""
    sg = sign(s)
    v = st[at]
    st[at] = v + k2 * sg * dt
    return k1 * math.sqrt(abs(s)) * sg + v


@kernel
def pid(err, dt, p, i, d, imax, st, at):
    """One PID step on ``err``; st[at:at+3] = (integral, previous error, has previous)."""
    integral = clamp(st[at] + i * err * dt, -imax, imax)
    deriv = (err - st[at + 1]) / dt if st[at + 2] != 0.0 else 0.0
    st[at], st[at + 1], st[at + 2] = integral, err, 1.0
    return p * err + integral + d * deriv
