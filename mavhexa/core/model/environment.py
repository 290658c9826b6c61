"""Environment: mean wind, Dryden turbulence and scripted disturbance force/moment, NED.

Everything is in the earth frame (x north, y east, z down), SI units, angles in radians. The
formulas are the kernels of :mod:`mavhexa.core.flight.environment`; :class:`Environment` holds their
buffers and the only randomness, the ``numpy.random.Generator`` it is given. See
docs/environment.md.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from mavhexa.core.flight import jit
from mavhexa.core.flight.environment import (
    ES_SENSOR_RNG,
    ES_SIZE,
    SAMPLE_SIZE,
    dryden_start,
    env_sample,
    pack_constants,
    refill,
    steady_terms,
)
from mavhexa.core.flight.sensors import seed_words
from mavhexa.core.params import EnvironmentParams


class EnvSample(NamedTuple):
    """The environment at one instant, earth (NED) frame."""

    wind_ned_m_s: tuple[float, float, float]    # air-mass velocity: mean + turbulence, m/s
    force_ned_n: tuple[float, float, float]     # disturbance force, N
    moment_ned_nm: tuple[float, float, float]   # disturbance moment about the earth axes, N m


class Environment:
    """Wind (mean + Dryden turbulence) and disturbance force/moment at the vehicle, NED.

    ``es`` and ``ec`` are the state and constants buffers of mavhexa.core.flight.environment; ``rng``
    fills es's noise block, NOISE_BLOCK standard normals at a time.
    """

    def __init__(self, params: EnvironmentParams, rng: np.random.Generator) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng must be a numpy.random.Generator")
        self.rng = rng
        self.es = jit.floats([0.0] * ES_SIZE)
        # the sensors' generator, seeded from rng's state as it is given (not drawn from it)
        seed = zlib.crc32(repr(rng.bit_generator.state).encode())
        self.es[ES_SENSOR_RNG:ES_SENSOR_RNG + 2] = seed_words(seed * 2654435761 + seed)
        self._out = jit.floats([0.0] * SAMPLE_SIZE)
        self.refill()
        if dryden_start(self.es):
            self.refill()
        self.set_params(params)

    @property
    def params(self) -> EnvironmentParams:
        """The parameters in force."""
        return self._params

    def set_params(self, params: EnvironmentParams) -> None:
        """Change the parameters live (repacks ec); the turbulence state carries on."""
        self._params = params
        self.ec = jit.floats(pack_constants(params))

    def refill(self) -> None:
        """Draw the next NOISE_BLOCK standard normals from rng into es; reset its cursor."""
        refill(self.es, self.rng)

    def _values(self) -> list[float]:
        out = self._out
        return out if type(out) is list else out.tolist()

    def mean_wind_ned_m_s(self, t_s: float) -> tuple[float, float, float]:
        """Mean wind at t_s (s) (parameters + profile, no turbulence), NED m/s."""
        steady_terms(self.ec, t_s, self._out, 0)
        v = self._values()
        return (v[0], v[1], v[2])

    def sample(self, t_s: float, dt_s: float, pos_ned_m: Sequence[float],
               vel_ned_m_s: Sequence[float]) -> EnvSample:
        """Environment at sim time t_s (s); advances the turbulence by dt_s (s, 0: no advance).

        pos_ned_m (m) and vel_ned_m_s (m/s) are the vehicle's NED position and velocity.
        """
        if env_sample(self.es, self.ec, t_s, dt_s, pos_ned_m[0], pos_ned_m[1], pos_ned_m[2],
                      vel_ned_m_s[0], vel_ned_m_s[1], vel_ned_m_s[2], self._out, 0):
            self.refill()
        v = self._values()
        return EnvSample((v[0], v[1], v[2]), (v[3], v[4], v[5]), (v[6], v[7], v[8]))
