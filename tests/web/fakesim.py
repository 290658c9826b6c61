"""A small stand-in for the vehicle runtime: a real Vehicle + Environment behind Simulator.

:class:`FakeSim` flies a :class:`mavhexa.core.vehicle.Vehicle` hovering at 10 m with a yaw step
every 10 s, in a real :class:`mavhexa.core.model.environment.Environment`, and maps the nine
``SIM_*`` parameters the page uses onto the environment parameters. ``FakeSim(count=N)``
flies N such vehicles (system ids 1..N, their origins ``spacing_m`` apart to the east,
vehicle i hovering ``ALT_STEP_M`` * i higher than the first, so each plots differently);
the FakeSim is the first one's view, and pause, resume and the tick count are the
fleet's. :class:`SimThread`
runs it, paced by a tiny asyncio loop at 400 Hz, with a :class:`~mavhexa.core.dashboard.Dashboard`
on 127.0.0.1 port 0, in a thread of its own, so tests can drive it from outside (a
websocket client, a browser) and measure its tick rate.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import threading
from collections.abc import Callable

import numpy as np

from mavhexa.core.model.environment import Environment
from mavhexa.core.params import Config, ConfigError, Disturbance
from mavhexa.core.vehicle import Setpoint, Signals, Vehicle
from mavhexa.shell.dashboard import Dashboard
from tests.timing import TIMEOUT_FACTOR

HOVER_NED_M = (0.0, 0.0, -10.0)
ALT_STEP_M = 2.0               # vehicle i of a fake fleet hovers this much higher than i - 1
YAW_STEP_RAD = math.radians(30.0)
YAW_STEP_PERIOD_S = 20.0       # yaw 0 for the first half of each period, 30 deg for the second
MAX_CATCH_UP_TICKS = 40        # behind by more than this: count an overrun and drop the time
BATTERY_FULL_V, BATTERY_EMPTY_V, BATTERY_LIFE_S = 25.2, 21.0, 1200.0

# page parameter -> (EnvironmentParams field, vector index or None, SI units per page unit)
PARAMS: dict[str, tuple[str, int | None, float]] = {
    "SIM_WIND_SPD": ("wind_speed_m_s", None, 1.0),
    "SIM_WIND_DIR": ("wind_from_rad", None, math.pi / 180.0),
    "SIM_WIND_TURB": ("turbulence_w20_m_s", None, 1.0),
    **{f"SIM_DIST_F{axis}": ("force_ned_n", i, 1.0) for i, axis in enumerate("NED")},
    **{f"SIM_DIST_M{axis}": ("moment_ned_nm", i, 1.0) for i, axis in enumerate("NED")},
}


def hover_with_yaw_steps(t_s: float, hover_ned_m=HOVER_NED_M) -> Setpoint:
    """Hover at ``hover_ned_m`` (10 m); heading 0 then 30 deg, alternating every half
    YAW_STEP_PERIOD_S."""
    second_half = (t_s % YAW_STEP_PERIOD_S) >= YAW_STEP_PERIOD_S / 2
    return Setpoint(hover_ned_m, YAW_STEP_RAD if second_half else 0.0)


class FakeSim:
    """Simulator over real vehicles (one, or ``count``); :meth:`tick` advances one physics
    step."""

    def __init__(self, config: Config | None = None, seed: int = 0, count: int = 1,
                 spacing_m: float = 6.0, *, _lead: FakeSim | None = None, _index: int = 0) -> None:
        self.config = config or Config()
        self.rate_hz = self.config.sim.rate_hz
        self.sysid = 1 + _index
        self.origin_ned_m = (0.0, spacing_m * _index, 0.0)  # from the first vehicle's origin
        self.hover_ned_m = (0.0, 0.0, HOVER_NED_M[2] - ALT_STEP_M * _index)
        self.env = Environment(self.config.environment, np.random.default_rng(seed + _index))
        self.vehicle = self._new_vehicle()
        self.lead = self if _lead is None else _lead  # the first vehicle: the fleet's state
        self.fleet = [self] if _lead is None else _lead.fleet
        self.paused = False
        self.gcs_connected = False
        self.ticks = 0
        self.tick_overruns = 0
        self.rtf = 0.0
        self.commands: list[tuple[str, dict]] = []
        self._listeners: list[Callable[[str, float], None]] = []
        if _lead is None:
            self.fleet += [FakeSim(config, seed, count, spacing_m, _lead=self, _index=i)
                           for i in range(1, count)]

    def _new_vehicle(self) -> Vehicle:
        return Vehicle(self.config, self.hover_ned_m, 0.0, hovering=True)

    @property
    def time_s(self) -> float:
        return self.vehicle.time_s

    def tick(self) -> None:
        """One physics step of 1/rate_hz s, of every vehicle."""
        for sim in self.fleet:
            v = sim.vehicle
            v.step(1.0 / self.rate_hz, hover_with_yaw_steps(v.time_s, sim.hover_ned_m), sim.env)
        self.lead.ticks += 1

    # ------------------------------------------------------------------ Simulator

    def signals(self) -> Signals:
        return self.vehicle.signals()

    def status(self) -> dict:
        sig, lead = self.vehicle.signals(), self.lead
        used = min(sig.time_s / BATTERY_LIFE_S, 1.0)
        return {"sysid": self.sysid, "mode": "GUIDED", "armed": sig.armed,
                "landed": sig.on_ground,
                "battery_v": BATTERY_FULL_V - used * (BATTERY_FULL_V - BATTERY_EMPTY_V),
                "battery_pct": 100.0 * (1.0 - used), "gcs_connected": self.gcs_connected,
                "paused": lead.paused, "tick_overruns": lead.tick_overruns,
                "ticks": lead.ticks, "rtf": lead.rtf}

    def get_param(self, name: str) -> float:
        field, index, scale = PARAMS[name]
        value = getattr(self.env.params, field)
        return (value if index is None else value[index]) / scale

    def set_param(self, name: str, value: float) -> str | None:
        if name not in PARAMS:
            return f"unknown parameter {name}"
        field, index, scale = PARAMS[name]
        new = value * scale
        if index is not None:
            vec = list(getattr(self.env.params, field))
            vec[index] = new
            new = tuple(vec)
        try:
            self.env.set_params(dataclasses.replace(self.env.params, **{field: new}))
        except ConfigError as exc:
            return str(exc)
        for callback in self._listeners:
            callback(name, self.get_param(name))
        return None

    def command(self, action: str, **kwargs) -> str | None:
        self.commands.append((action, kwargs))
        if action in ("pause", "resume"):
            self.lead.paused = action == "pause"
        elif action == "reset":
            self.vehicle = self._new_vehicle()
            self.env.set_params(dataclasses.replace(self.env.params, disturbances=()))
        elif action == "gust":
            now = self.vehicle.time_s
            gust = Disturbance(kind="gust", target="force", vector_ned=tuple(kwargs["vector_ned_n"]),
                               t0_s=now, duration_s=kwargs["duration_s"])
            live = tuple(d for d in self.env.params.disturbances if d.t0_s + d.duration_s > now)
            self.env.set_params(dataclasses.replace(self.env.params, disturbances=live + (gust,)))
        elif action == "fail_rotor":
            index = kwargs["index"]
            self.vehicle.fail_rotors([] if index < 0 else [index])
        else:
            return f"unknown action {action}"
        return None

    def rotor_count(self) -> int:
        return len(self.config.airframe.motors)

    def add_param_listener(self, callback: Callable[[str, float], None]) -> None:
        self._listeners.append(callback)

    def vehicles(self) -> list[int]:
        return [sim.sysid for sim in self.fleet]

    def view(self, sysid: int) -> FakeSim:
        for sim in self.fleet:
            if sim.sysid == sysid:
                return sim
        raise KeyError(sysid)

    def positions_ned_m(self) -> list[tuple[float, float, float]]:
        return [tuple(o + p for o, p in zip(sim.origin_ned_m, sim.vehicle.kin.pos_ned_m))
                for sim in self.fleet]


async def run_paced(sim: FakeSim, on_tick: Callable[[float], None], stop: asyncio.Event,
                    speed: float = 1.0) -> None:
    """Tick ``sim`` at rate_hz x ``speed`` of wall time until ``stop``; ``on_tick(now_s)``."""
    loop = asyncio.get_running_loop()
    dt_wall = 1.0 / (sim.rate_hz * speed)
    start = loop.time()
    paced = 0  # ticks' worth of wall time accounted for, paused or not
    rtf_wall, rtf_sim = start, sim.time_s
    while not stop.is_set():
        now = loop.time()
        target = int((now - start) / dt_wall)
        if target - paced > MAX_CATCH_UP_TICKS:
            sim.tick_overruns += 1
            paced = target - MAX_CATCH_UP_TICKS
        while paced < target:
            if not sim.paused:
                sim.tick()
                on_tick(sim.time_s)
            paced += 1
        if now - rtf_wall >= 1.0:
            sim_s = sim.time_s
            sim.rtf = max(sim_s - rtf_sim, 0.0) / (now - rtf_wall)
            rtf_wall, rtf_sim = now, sim_s
        await asyncio.sleep(dt_wall)


class SimThread:
    """FakeSim + Dashboard on 127.0.0.1:0 in a background thread with its own event loop.

    ``with SimThread() as st:`` gives ``st.url``, ``st.sim``, ``st.dash``; ``st.call(fn)``
    runs ``fn()`` in the loop's thread and returns its result.
    """

    def __init__(self, speed: float = 1.0, rate_hz: float = 50.0, token: str | None = None,
                 seed: int = 0, count: int = 1) -> None:
        self.speed, self.rate_hz, self.token = speed, rate_hz, token
        self.sim = FakeSim(seed=seed, count=count)
        self.dash: Dashboard | None = None
        self.url = ""
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="fake-sim", daemon=True)

    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # reported to the test thread
            self._error = exc
            self._ready.set()

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        self.dash = Dashboard(self.sim, host="127.0.0.1", port=0, token=self.token,
                              rate_hz=self.rate_hz)
        await self.dash.start()
        self.url = self.dash.url
        self._ready.set()
        try:
            await run_paced(self.sim, self.dash.publish, self._stop, self.speed)
        finally:
            await self.dash.stop()

    def __enter__(self) -> SimThread:
        self._thread.start()
        if not self._ready.wait(10 * TIMEOUT_FACTOR) or self._error is not None:
            raise RuntimeError(f"fake simulator did not start: {self._error!r}")
        return self

    def __exit__(self, *exc) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(10 * TIMEOUT_FACTOR)

    def call(self, fn: Callable, *args):
        """``fn(*args)`` in the simulator's thread; its result."""
        async def run():
            return fn(*args)
        return asyncio.run_coroutine_threadsafe(run(), self._loop).result(10 * TIMEOUT_FACTOR)

    @property
    def ws_url(self) -> str:
        """The websocket URL (with the token, if any)."""
        base, _, query = self.url.partition("?")
        return base.replace("http://", "ws://") + "ws" + (f"?{query}" if query else "")
