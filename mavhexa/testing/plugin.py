"""The pytest plugin (entry point ``pytest11``): fixtures ``mavhexa_vehicle`` and ``mavhexa_sim``,
and for a swarm ``mavhexa_swarm`` and ``mavhexa_swarm_sim``.

Options come from the ``mavhexa`` marker, overridden by indirect parametrisation::

    @pytest.mark.mavhexa(speedup=20, seed=3, params={"SIM_WIND_SPD": 5.0})
    def test_my_mission(mavhexa_vehicle):
        conn = mavhexa_vehicle.conn          # a connected pymavlink connection
        my_script(mavhexa_vehicle.api_url)   # or point your own code at the vehicle

``mavhexa_vehicle`` starts ``python -m mavhexa`` on free loopback ports and stops it after
the test, also when the test fails; on failure its output and tlog are kept and their paths
reported. ``mavhexa_sim`` is the same vehicle in-process and in lockstep
(:class:`~mavhexa.testing.LockstepSim`): deterministic and much faster than real time.
Marker keys: ``speedup`` (process only), ``seed``, ``params`` (MAVLink names), ``config``
(process: a TOML path; sim: the same tables as a dict), ``count`` (the swarm fixtures' vehicles,
default 3: system ids 1..count; ``mavhexa_swarm.conn`` hears them all on one link,
``mavhexa_swarm_sim[k]`` is vehicle k, and stepping any of them steps them all).
"""

from __future__ import annotations

import shutil
import tempfile

import pytest

_FAILED = pytest.StashKey[bool]()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "mavhexa(speedup=10, seed=0, params=None, config=None, "
                            "count=3): options for the mavhexa_vehicle, mavhexa_sim, mavhexa_swarm "
                            "and mavhexa_swarm_sim fixtures")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    outcome = yield
    report = outcome.get_result()
    if report.failed:
        item.stash[_FAILED] = True


def _options(request: pytest.FixtureRequest) -> dict:
    marker = request.node.get_closest_marker("mavhexa")
    options = dict(marker.kwargs) if marker else {}
    options.update(getattr(request, "param", None) or {})
    return options


def _process(request: pytest.FixtureRequest, count: int):
    """A running mavhexa process of ``count`` vehicles, stopped after the test; its output and
    tlog kept (and their paths reported) if the test failed."""
    from mavhexa.testing.process import VehicleProcess  # imported when used, not at start-up

    opts = _options(request)
    workdir = tempfile.mkdtemp(prefix="mavhexa-")
    vehicle = VehicleProcess(workdir, speedup=opts.get("speedup", 10), seed=opts.get("seed", 0),
                             params=opts.get("params"), config=opts.get("config"), count=count)
    try:
        vehicle.start()
        yield vehicle
    finally:
        vehicle.stop()
        if request.node.stash.get(_FAILED, False):
            request.node.add_report_section(
                "teardown", "mavhexa", f"vehicle output kept: {vehicle.log_path}\n"
                f"telemetry log kept: {vehicle.tlog_path}")
        else:
            shutil.rmtree(workdir, ignore_errors=True)


@pytest.fixture
def mavhexa_vehicle(request: pytest.FixtureRequest):
    """A running mavhexa process; ``.conn`` (pymavlink), ``.api_url``, ``.tlog_path``."""
    yield from _process(request, 1)


@pytest.fixture
def mavhexa_swarm(request: pytest.FixtureRequest):
    """A running ``mavhexa --count N`` process (marker ``count``, default 3); ``.conn`` hears
    every vehicle, told apart by system id (1..N)."""
    yield from _process(request, _options(request).get("count", 3))


@pytest.fixture
def mavhexa_sim(request: pytest.FixtureRequest):
    """The vehicle in-process and in lockstep (LockstepSim): ``.mav``, ``recv_match``, ``advance``."""
    from mavhexa.testing.lockstep import LockstepSim

    opts = _options(request)
    return LockstepSim(config=opts.get("config"), params=opts.get("params"), seed=opts.get("seed", 0),
                       trusted=opts.get("trusted", False))


@pytest.fixture
def mavhexa_swarm_sim(request: pytest.FixtureRequest):
    """N vehicles in-process and in lockstep (LockstepSwarm; marker ``count``, default 3)."""
    from mavhexa.testing.lockstep import LockstepSwarm

    opts = _options(request)
    return LockstepSwarm(opts.get("count", 3), config=opts.get("config"), params=opts.get("params"),
                         seed=opts.get("seed", 0))
