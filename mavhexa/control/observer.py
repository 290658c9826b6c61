"""Disturbance observer: estimates the unknown part of the accelerations.

For a measured velocity-like signal v with known dynamics dv/dt = f(x, u) + d, the
observer (Chen's nonlinear disturbance observer, first order per component)::

    d_hat = z + L v,      dz/dt = -L (f + d_hat)

gives d_hat -> d with time constant 1/L for a constant d, without differentiating v.
mavhexa runs two: one on the NED velocity (d in m/s^2: F_d/m plus the wind's drag), one on
the body rates (d in rad/s^2: J^-1 C_n^b M_d plus unmodelled gyroscopic terms).
"""

from __future__ import annotations


class DisturbanceObserver:
    """Three independent first-order observers with gain ``gain_rad_s`` (1/s)."""

    def __init__(self, gain_rad_s: float) -> None:
        self.gain = gain_rad_s
        self.estimate = (0.0, 0.0, 0.0)
        self._z: list[float] | None = None

    def reset(self) -> None:
        """Forget the estimate (e.g. while resting on the ground, where contact forces act)."""
        self.estimate = (0.0, 0.0, 0.0)
        self._z = None

    def update(self, measured, known_rate, dt_s: float) -> tuple[float, float, float]:
        """Advance by ``dt_s``; ``known_rate`` is f(x, u), the modelled part of d(measured)/dt."""
        g = self.gain
        if self._z is None:
            self._z = [-g * m for m in measured]
        z = self._z
        d_hat = self.estimate
        for i in range(3):
            z[i] -= dt_s * g * (known_rate[i] + d_hat[i])
        self.estimate = (z[0] + g * measured[0], z[1] + g * measured[1], z[2] + g * measured[2])
        return self.estimate
