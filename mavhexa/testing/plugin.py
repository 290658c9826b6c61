"""The pytest plugin (entry point ``pytest11``): fixtures ``mavhexa_vehicle`` and ``mavhexa_sim``.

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
(process: a TOML path; sim: the same tables as a dict).
"""

from __future__ import annotations

import shutil
import tempfile

import pytest

_FAILED = pytest.StashKey[bool]()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "mavhexa(speedup=10, seed=0, params=None, config=None): "
                            "options for the mavhexa_vehicle and mavhexa_sim fixtures")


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


@pytest.fixture
def mavhexa_vehicle(request: pytest.FixtureRequest):
    """A running mavhexa process; ``.conn`` (pymavlink), ``.api_url``, ``.tlog_path``."""
    from mavhexa.testing.process import VehicleProcess  # imported when used, not at start-up

    opts = _options(request)
    workdir = tempfile.mkdtemp(prefix="mavhexa-")
    vehicle = VehicleProcess(workdir, speedup=opts.get("speedup", 10), seed=opts.get("seed", 0),
                             params=opts.get("params"), config=opts.get("config"))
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
def mavhexa_sim(request: pytest.FixtureRequest):
    """The vehicle in-process and in lockstep (LockstepSim): ``.mav``, ``recv_match``, ``advance``."""
    from mavhexa.testing.lockstep import LockstepSim

    opts = _options(request)
    return LockstepSim(config=opts.get("config"), params=opts.get("params"), seed=opts.get("seed", 0),
                       trusted=opts.get("trusted", False))
