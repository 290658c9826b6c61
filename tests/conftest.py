"""Shared fixtures for the core tests."""

import numpy as np
import pytest

from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config, EnvironmentParams


#: the longest test files (about 20-50 s each on 2 cores), handed out first: a worker left
#: alone with one of them at the end would add its whole length to the suite's
SLOW_FIRST = ("tests/ground_tools/test_sweep.py", "tests/robustness/test_hostile.py",
              "tests/integration/test_missions.py", "tests/ground_tools/test_tools.py",
              "tests/integration/test_cli.py", "tests/test_bench.py", "tests/ground_tools/test_tune.py")


def pytest_sessionstart(session):
    """Compile the flight core before any test starts a vehicle process: numba caches it on disk,
    but a cold compile takes longer than a process test waits for its first heartbeat."""
    from mavhexa.core.flight import jit
    if jit.HAVE_NUMBA:
        from mavhexa.core.vehicle import Setpoint, Vehicle
        cfg = Config()
        Vehicle(cfg, sensors=True).step(1.0 / cfg.sim.rate_hz, Setpoint((0.0, 0.0, -1.0)),
                                        Environment(cfg.environment, np.random.default_rng(0)))


def pytest_collection_modifyitems(session, config, items):
    """The SLOW_FIRST files first, the rest in their order (each xdist worker sorts alike)."""
    rank = {path: i for i, path in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))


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
