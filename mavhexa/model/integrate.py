"""Fixed-step explicit integrators over flat state lists.

``f(x) -> dx/dt`` is a closure over the inputs, which are held constant over the step
(zero-order hold, as a digital autopilot applies them).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

Derivative = Callable[[Sequence[float]], list[float]]


def rk4_step(f: Derivative, x: Sequence[float], dt: float) -> list[float]:
    """Classic fourth-order Runge-Kutta step."""
    h2 = 0.5 * dt
    k1 = f(x)
    k2 = f([a + h2 * b for a, b in zip(x, k1)])
    k3 = f([a + h2 * b for a, b in zip(x, k2)])
    k4 = f([a + dt * b for a, b in zip(x, k3)])
    h6 = dt / 6.0
    return [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]


def rk2_step(f: Derivative, x: Sequence[float], dt: float) -> list[float]:
    """Second-order Runge-Kutta (Heun's method), the paper's integrator."""
    k1 = f(x)
    k2 = f([a + dt * b for a, b in zip(x, k1)])
    h2 = 0.5 * dt
    return [a + h2 * (b + c) for a, b, c in zip(x, k1, k2)]


INTEGRATORS = {"rk4": rk4_step, "rk2": rk2_step}
