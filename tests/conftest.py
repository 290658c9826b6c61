"""Shared fixtures for the core tests."""

import numpy as np
import pytest

from mavhexa.model.environment import Environment
from mavhexa.params import Config, EnvironmentParams


@pytest.fixture
def calm():
    """An environment with no wind and no disturbance."""
    return Environment(EnvironmentParams(), np.random.default_rng(0))


def fly(vehicle, env, seconds, setpoint, every=None):
    """Step ``vehicle`` for ``seconds`` at its configured rate; return sampled Signals."""
    dt = 1.0 / vehicle.config.sim.rate_hz
    out = []
    for i in range(int(round(seconds / dt))):
        sp = setpoint(vehicle.time_s) if callable(setpoint) else setpoint
        vehicle.step(dt, sp, env)
        if every is not None and i % every == 0:
            out.append(vehicle.signals())
    return out


def config(**sections):
    """A Config from nested dicts, as a TOML file would give."""
    return Config.from_dict(sections)
