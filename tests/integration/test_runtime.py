"""The scheduler in-process: pace without drift, catch-up and slips counted, pause, hooks,
and the dashboard's SimControl view of it. The pacing tests run on the event loop's clock made
virtual by looptime (the runtime is given the loop's clock), so they wait for no wall time and
their figures are exact. (looptime's loop is used directly; its pytest plugin is off, see
pyproject.toml.)"""

import asyncio
import math
import time

import looptime
import pytest

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.frames import geodetic_from_ned
from mavhexa.shell.runtime import Runtime, SimControl
from mavhexa.shell.udp import LinkUrl, UdpLink
from tests.autopilot.conftest import tree


def on_virtual_time(main):
    """Run the coroutine function ``main`` on an event loop whose clock is virtual: it moves
    on, at once, to the next timer whenever every task waits."""
    loop = looptime.new_event_loop()
    try:
        return loop.run_until_complete(main())
    finally:
        loop.close()


def runtime(speedup, clock=None, rate_hz=100.0):
    """A runtime on ``clock`` (default: the running loop's, which looptime makes virtual)."""
    link = UdpLink(LinkUrl("udpout", "127.0.0.1", 9))  # never opened: sends go nowhere
    link.fixed = ("127.0.0.1", 9)
    clock = asyncio.get_running_loop().time if clock is None else clock
    return Runtime(Autopilot(tree()), [link], rate_hz, speedup, clock=clock)


def test_paced_run_keeps_time_without_drift():
    async def main():
        rt = runtime(10.0)
        await rt.run(asyncio.Event(), duration_s=3.0)
        return rt
    rt = on_virtual_time(main)
    assert rt.stats.ticks == 300 and rt.ap.time_s == pytest.approx(3.0)
    assert rt.stats.wall_s == pytest.approx(0.299, abs=1e-9)  # tick k at k periods: the last at 299
    assert max(rt.stats.tick_errors_s) < 1e-9 and rt.stats.slips == 0 and rt.stats.late_ticks == 0


def test_max_speed_runs_flat_out():
    """On the real clock: as fast as the machine goes."""
    async def main():
        rt = runtime(math.inf, time.monotonic)
        await rt.run(asyncio.Event(), duration_s=5.0)
        return rt
    rt = asyncio.run(main())
    assert rt.stats.ticks == 500 and rt.stats.wall_s < 1.0


class JumpingClock:
    """The loop's clock, jumping ahead once after ``jump_at`` reads, as if the process had been
    stopped for ``jump_s`` seconds."""

    def __init__(self, jump_at: int, jump_s: float) -> None:
        self._time, self.calls = asyncio.get_running_loop().time, 0
        self.jump_at, self.jump_s = jump_at, jump_s

    def __call__(self) -> float:
        self.calls += 1
        return self._time() + (self.jump_s if self.calls > self.jump_at else 0.0)


def test_late_ticks_are_caught_up_and_a_long_stall_slips():
    async def main(jump_s, duration_s):
        rt = runtime(1.0, JumpingClock(20, jump_s))
        await rt.run(asyncio.Event(), duration_s=duration_s)
        return rt
    rt = on_virtual_time(lambda: main(0.3, 0.5))  # 0.3 s late: caught up (30 ticks), counted late
    assert rt.stats.late_ticks >= 25 and rt.stats.slips == 0 and rt.stats.ticks == 50
    rt = on_virtual_time(lambda: main(3.0, 0.3))  # 3 s behind: the schedule slips instead
    assert rt.stats.slips == 1 and rt.stats.slipped_s == pytest.approx(3.0, abs=0.02)


def test_pause_resume_and_hooks():
    seen = []

    def broken(now_s):
        raise RuntimeError("viewer bug")

    async def main():
        rt = runtime(5.0)
        sim = SimControl(rt, asyncio.get_running_loop().time)
        rt.on_tick.append(seen.append)
        rt.on_tick.append(broken)
        stop = asyncio.Event()
        task = asyncio.create_task(rt.run(stop))
        await asyncio.sleep(0.1)
        assert rt.ap.time_s == pytest.approx(0.5)  # 0.1 s at 5x
        assert sim.command("pause") is None and sim.status()["paused"]
        await asyncio.sleep(0.05)
        t = rt.ap.time_s
        await asyncio.sleep(0.2)
        assert rt.ap.time_s == t  # paused: no ticks
        sim.command("resume")
        await asyncio.sleep(0.1)
        assert rt.ap.time_s > t
        stop.set()
        await task
        return rt
    rt = on_virtual_time(main)
    assert seen and seen == sorted(seen) and broken not in rt.on_tick


def test_simcontrol_parameters_commands_and_status():
    rt = runtime(1.0, time.monotonic)
    sim = SimControl(rt)
    changes = []
    sim.add_param_listener(lambda name, value: changes.append((name, value)))
    assert sim.set_param("SIM_WIND_SPD", 3.0) is None and sim.get_param("SIM_WIND_SPD") == 3.0
    assert changes == [("SIM_WIND_SPD", 3.0)]
    assert "SIM_MASS" in sim.set_param("SIM_MASS", 1e9)
    with pytest.raises(KeyError):
        sim.get_param("NOPE")
    assert sim.command("fail_rotor", index=2) is None and rt.ap.vehicle.failed == frozenset({2})
    assert sim.command("fail_rotor", index=-1) is None and rt.ap.vehicle.failed == frozenset()
    assert sim.command("gust", vector_ned_n=[0.0, 12.0, 0.0], duration_s=2.0) is None
    assert rt.ap.tree.config.environment.disturbances[-1].kind == "gust"
    assert sim.command("gust", vector_ned_n=[0.0, 1e5, 0.0], duration_s=2.0) is not None
    for _ in range(50):
        rt.ap.tick(0.01)
    assert sim.command("reset") is None and rt.ap.time_s == 0.0
    assert rt.ap.tree.config.environment.disturbances == ()
    assert sim.command("dance") is not None
    status = sim.status()
    assert status["mode"] == "STABILIZE" and status["armed"] is False and status["landed"] is True
    assert status["gcs_connected"] is False and 99 < status["battery_pct"] <= 100
    assert type(sim.signals().on_ground) is bool


def test_simcontrol_views_every_vehicle_of_a_swarm():
    origin = (47.397742, 8.545594, 488.0)
    homes = [origin, geodetic_from_ned((0.0, 5.0, 0.0), origin), geodetic_from_ned((5.0, 0.0, -2.0), origin)]
    aps = [Autopilot(tree(), home=home, sysid=10 + i) for i, home in enumerate(homes)]
    link = UdpLink(LinkUrl("udpout", "127.0.0.1", 9))
    rt = Runtime(aps, [link], 100.0, clock=time.monotonic)
    sim = SimControl(rt)
    assert sim.vehicles() == [10, 11, 12] and sim.view(10) is sim
    second = sim.view(11)
    assert second is sim.view(11) and second.ap is aps[1] and second.status()["sysid"] == 11
    with pytest.raises(KeyError):
        sim.view(13)
    heard = []
    second.add_param_listener(lambda name, value: heard.append((name, value)))
    assert second.set_param("SIM_WIND_SPD", 4.0) is None and heard == [("SIM_WIND_SPD", 4.0)]
    assert [s.get_param("SIM_WIND_SPD") for s in map(sim.view, sim.vehicles())] == [0.0, 4.0, 0.0]
    assert second.command("fail_rotor", index=1) is None
    assert [ap.vehicle.failed for ap in aps] == [frozenset(), {1}, frozenset()]
    assert second.command("pause") is None and rt.paused and sim.status()["paused"]
    expected = [(0.0, 0.0, 0.0), (0.0, 5.0, 0.0), (5.0, 0.0, -2.0)]  # on the ground, each at home
    for got, want in zip(sim.positions_ned_m(), expected):
        assert got == pytest.approx(want, abs=1e-6)
