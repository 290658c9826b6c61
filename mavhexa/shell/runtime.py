"""The asyncio shell: a fixed-rate scheduler on the monotonic clock, and the datagram plumbing.

Tick k of the run is due at ``t0 + k * dt / speedup`` on the monotonic clock, so the pace
never drifts. A tick that starts more than one period (plus the event loop's 1 ms timer
resolution) after its due time is *late*: it runs anyway (ticks are caught up, not dropped)
and is counted. If the vehicle falls more than
:data:`SLIP_AFTER_S` of wall time behind (a speed-up the CPU cannot keep), the schedule is
moved forward instead and the skipped wall time is counted as a *slip*; simulation time never
jumps. ``speedup = inf`` runs as fast as the CPU allows.

Before each tick at most :data:`INPUT_PER_TICK` datagrams are decoded and handled, so a flood
cannot starve the physics; the rest wait in the link's bounded inbox. A datagram that arrives
while the loop waits for the next tick is handled at once (within the same bound), so a
command is answered without waiting for a tick.

Nothing a peer sends stops the loop: a datagram, a tick or a hook that raises is a fault for
the autopilot to count and report (``Autopilot.fault``), and the loop goes on. Decoding,
handling and encoding are the :class:`~mavhexa.core.link.session.PeerSession`'s; this shell moves
its frames to and from the links, and decides whether a stranger has room to become a peer
(:meth:`Runtime._datagram`, :meth:`UdpLink.admit`).
After every batch the log's and the parameter file's write failures (``fault``) are told to
the autopilot (a STATUSTEXT, a pre-arm failure), and the first traceback of each new kind of
fault goes to standard error.

This module paces simulation time on the wall clock (the log and parameter writers read one
only to time their retries). :class:`SimControl` gives the dashboard
(``mavhexa.core.dashboard``) its view of the running simulator: signals, status, parameters, pause,
reset, gusts and rotor failures.
"""

from __future__ import annotations

import asyncio
import math
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.fleet import Fleet
from mavhexa.core.frames import ned_from_geodetic
from mavhexa.core.link.codec import CodecStats, PeerCodec
from mavhexa.core.link.session import PeerSession
from mavhexa.core.link.signing import timestamp_from_unix, unsigned_frame
from mavhexa.shell.paramfile import ParamStore
from mavhexa.shell.tlog import TlogWriter
from mavhexa.shell.udp import UdpLink

INPUT_PER_TICK = 32      # datagrams handled before each tick, at most
SLIP_AFTER_S = 0.5       # this far behind schedule (wall time), the schedule slips
BATCH_WALL_S = 0.001     # at most this long stepping before the loop gets to read sockets
ERRORS_KEPT = 20000      # tick-time errors kept for percentiles
RTF_WINDOW_S = 1.0       # wall time over which the real-time factor is measured
PAUSED_POLL_S = 0.01     # while paused: how often the loop reads the sockets
TIMER_RESOLUTION_S = 0.001  # epoll waits whole milliseconds
#: a tick this close to due (a fraction of its period) is due: a clock that wakes a rounding
#: error early must not be answered with a sleep of 1e-18 s, again and again
DUE_TOLERANCE = 1e-6


@dataclass
class RuntimeStats:
    """What the scheduler and the links did."""

    ticks: int = 0
    late_ticks: int = 0           # started more than one period after their due time
    slips: int = 0                # times the schedule was moved forward
    slipped_s: float = 0.0        # wall time given up by those moves
    datagrams: int = 0
    tick_errors_s: deque = field(default_factory=lambda: deque(maxlen=ERRORS_KEPT))
    wall_s: float = 0.0
    rtf: float = 0.0              # simulated seconds per wall second, over the last RTF_WINDOW_S
    kernel_dropped: int = 0       # datagrams the kernel shed (full receive buffers), all links

    def summary(self, codecs: list[CodecStats], sim_s: float, links: list[UdpLink]) -> str:
        malformed = sum(c.malformed for c in codecs)
        unknown = sum(c.unknown for c in codecs)
        dropped = sum(link.rx_dropped for link in links)
        signing = sum(c.unsigned + c.bad_signature + c.replay for c in codecs)
        rtf = sim_s / self.wall_s if self.wall_s > 0 else 0.0
        errors = sorted(self.tick_errors_s)
        p50, p99 = ((1e3 * errors[int(q * (len(errors) - 1))] for q in (0.5, 0.99)) if errors
                    else (0.0, 0.0))
        return (f"{sim_s:.1f} s simulated in {self.wall_s:.1f} s ({rtf:.1f}x), {self.ticks} ticks, "
                f"{self.late_ticks} late, {self.slips} slips, tick error p50 {p50:.3f} ms, "
                f"p99 {p99:.3f} ms; {self.datagrams} datagrams in, "
                f"{malformed} malformed, {unknown} unknown, {dropped} dropped, "
                f"{self.kernel_dropped} shed by the kernel, {signing} refused by signing")


class Runtime:
    """Runs an Autopilot (or a swarm of them, stepped as one :class:`Fleet`) against UDP links
    until ``stop`` is set (or ``duration_s`` simulated).

    ``owners[i]`` says which vehicles (indices into ``autopilots``) link i serves; None, the
    default, is all of them: a datagram is given to each, and each answers for itself (a message
    for another system id is not its own). ``stores[k]`` saves vehicle k's parameters.
    """

    def __init__(self, autopilots: Autopilot | Sequence[Autopilot], links: list[UdpLink],
                 rate_hz: float, speedup: float = 1.0, tlog: TlogWriter | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 epoch: Callable[[], float] = time.time,
                 store: ParamStore | Sequence[ParamStore | None] | None = None,
                 owners: Sequence[Sequence[int] | None] | None = None) -> None:
        if not rate_hz > 0 or not speedup > 0:
            raise ValueError("rate_hz and speedup must be > 0")
        aps = [autopilots] if isinstance(autopilots, Autopilot) else list(autopilots)
        stores = list(store) if isinstance(store, (list, tuple)) else [store] + [None] * (len(aps) - 1)
        self.aps, self.stores = aps, stores
        self.ap, self.links, self.tlog, self.store = aps[0], links, tlog, stores[0]
        everyone = tuple(range(len(aps)))
        self.owners = [everyone if o is None else tuple(o)
                       for o in (owners if owners is not None else [None] * len(links))]
        self.dt_s = 1.0 / rate_hz
        self.speedup = speedup
        self._clock, self._epoch = clock, epoch
        self._epoch_us = int(epoch() * 1e6)
        self.sessions = [PeerSession(ap, log=None if tlog is None else self._logger(ap))
                         for ap in aps]
        self.session = self.sessions[0]
        self.fleet = Fleet(aps) if len(aps) > 1 else None
        self.stats = RuntimeStats()
        self._next_link = 0
        self.paused = False
        self._wake_pending = False
        self._shed_seen = 0  # inbox and kernel drops already told to the autopilot
        self._kernel_drops: list[int] = []  # per link, as last read
        self.on_tick: list[Callable[[float], None]] = []  # called with the simulation time

    # ------------------------------------------------------------------ running

    async def run(self, stop: asyncio.Event, duration_s: float | None = None) -> None:
        """Tick at the configured pace until ``stop`` is set or ``duration_s`` is simulated."""
        loop = asyncio.get_running_loop()
        for i, link in enumerate(self.links):
            if link.fixed is not None:
                for k in self.owners[i]:
                    self.sessions[k].connect((i, link.fixed), trusted=link.trusts(link.fixed),
                                             link_id=i)
            link.on_datagram = lambda: self._wake(loop)
        period = self.dt_s / self.speedup if math.isfinite(self.speedup) else 0.0
        clock, stats = self._clock, self.stats
        start = t0 = clock()
        rtf_wall, rtf_sim = start, self.ap.time_s
        self._advance_signing_clocks()
        n = 0
        end_tick = math.inf if duration_s is None else round(duration_s / self.dt_s)
        try:
            while not stop.is_set() and n < end_tick:
                now = clock()
                if now - rtf_wall >= RTF_WINDOW_S:
                    stats.rtf = max(self.ap.time_s - rtf_sim, 0.0) / (now - rtf_wall)
                    rtf_wall, rtf_sim = now, self.ap.time_s
                    self._advance_signing_clocks()
                    self._read_kernel_drops()
                if self.paused:  # answer messages, do not tick; resume without a catch-up
                    self._pump()
                    self._end_batch()
                    await asyncio.sleep(PAUSED_POLL_S)
                    t0 = clock() - n * period
                    continue
                if period > 0.0:
                    behind = int((now - t0) / period + DUE_TOLERANCE) + 1 - n
                    if behind <= 0:
                        await asyncio.sleep(t0 + n * period - now)
                        continue
                    if behind * period > SLIP_AFTER_S:
                        skip = behind - 1
                        t0 += skip * period
                        stats.slips += 1
                        stats.slipped_s += skip * period
                else:
                    behind = math.inf
                batch_end = now + BATCH_WALL_S
                queued = True  # datagrams may have come in while the event loop ran
                while behind > 0 and n < end_tick and not self.paused:
                    if period > 0.0:
                        err = now - (t0 + n * period)
                        stats.tick_errors_s.append(err)
                        if err > period + TIMER_RESOLUTION_S:
                            stats.late_ticks += 1
                    if queued:  # none arrive during a batch: empty inboxes stay empty until it ends
                        queued = self._pump()
                    self._tick()
                    if self.on_tick:
                        self._run_hooks()
                    n += 1
                    stats.ticks += 1
                    behind -= 1
                    now = clock()
                    if now >= batch_end:
                        break
                self._end_batch()
                await asyncio.sleep(0)
        finally:
            stats.wall_s = clock() - start
            self._read_kernel_drops()
            for link in self.links:
                link.on_datagram = None

    def _advance_signing_clocks(self) -> None:
        stamp = timestamp_from_unix(self._epoch())
        for ap in self.aps:
            ap.signing.advance_clock(stamp)

    def _tick(self) -> None:
        """One tick of the autopilot (every vehicle of a swarm in one step of the flight core),
        and what it sends. An exception here (the flight core itself failed) is a fault like any
        other: counted and reported, the loop goes on."""
        try:
            if self.fleet is None:
                self.session.tick(self.dt_s)
            else:
                for session, out in zip(self.sessions, self.fleet.tick(self.dt_s)):
                    session.ticked(self.dt_s, out)
        except Exception as exc:  # noqa: BLE001 - the loop must not stop
            self.ap.fault("in the flight core", exc)
        self._transmit()

    def _wake(self, loop: asyncio.AbstractEventLoop) -> None:
        """A datagram arrived: handle the inbox as soon as the loop is free (once per burst)."""
        if not self._wake_pending:
            self._wake_pending = True
            loop.call_soon(self._pump_now)

    def _pump_now(self) -> None:
        self._wake_pending = False
        self._pump()
        self._end_batch()

    def _end_batch(self) -> None:
        """After a batch: the tlog reaches the file (so a kill -9 loses at most this batch),
        and datagrams the inboxes shed are told to the autopilot."""
        if self.tlog is not None:
            self.tlog.flush()
        shed = sum(link.rx_dropped for link in self.links) + sum(self._kernel_drops)
        for ap, store in zip(self.aps, self.stores):
            if self.tlog is not None:
                ap.storage_fault("log", self.tlog.fault)
            if store is not None:
                ap.storage_fault("parameters", store.fault)
            if shed > self._shed_seen:
                ap.rejected("shed", shed - self._shed_seen)
            if ap.fault_traces:  # a new kind of fault: its traceback once, for a bug report
                for trace in ap.fault_traces:
                    print(f"mavhexa: internal error (vehicle {ap.sysid} goes on):\n{trace}",
                          file=sys.stderr, end="", flush=True)
                ap.fault_traces.clear()
        self._shed_seen = max(self._shed_seen, shed)

    def _read_kernel_drops(self) -> None:
        """What the kernel shed on each link since start (once per RTF window: it reads /proc)."""
        self._kernel_drops = [link.kernel_drops() or 0 for link in self.links]
        self.stats.kernel_dropped = sum(self._kernel_drops)

    def _run_hooks(self) -> None:
        """Per-tick hooks (the dashboard); one that raises is reported once and dropped, so a
        viewer's bug never stops the vehicle."""
        for hook in list(self.on_tick):
            try:
                hook(self.ap.time_s)
            except Exception as exc:  # noqa: BLE001 - isolate the vehicle from its viewers
                self.on_tick.remove(hook)
                print(f"mavhexa: {getattr(hook, '__qualname__', hook)} failed and is off: "
                      f"{type(exc).__name__}: {exc}", file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ datagrams

    def _pump(self) -> bool:
        """Handle up to INPUT_PER_TICK queued datagrams, taking the links in turn; whether any
        are still queued."""
        links, budget = self.links, INPUT_PER_TICK
        idle = 0
        while budget > 0 and idle < len(links):
            i = self._next_link = (self._next_link + 1) % len(links)
            link = links[i]
            if not link.inbox:
                idle += 1
                continue
            idle = 0
            data, addr = link.inbox.popleft()
            budget -= 1
            try:
                self._datagram(i, link, data, addr)
            except Exception as exc:  # noqa: BLE001 - no datagram may stop the loop
                self.ap.fault("receiving a datagram", exc)
            self._transmit()
        return budget == 0 and any(link.inbox for link in links)

    def _datagram(self, i: int, link: UdpLink, data: bytes, addr: tuple[str, int]) -> None:
        """Decode one datagram and handle its frames, in each vehicle the link serves. A sender
        becomes a peer on its first valid frame (with a signing key: its first signed frame,
        unless the link is trusted) if the link has room (:meth:`UdpLink.admit`); until then it
        gets nothing."""
        self.stats.datagrams += 1
        peer, trusted = (i, addr), link.trusts(addr)
        for k in self.owners[i]:
            session = self.sessions[k]
            if peer in session:
                if session.receive_data(peer, data):
                    link.heard(addr, self._clock())
                continue
            msgs = session.receive_stranger(data, trusted)
            if not msgs:
                continue
            admitted, evicted = link.admit(addr, self._clock())
            if evicted is not None:
                for j in self.owners[i]:
                    self.sessions[j].disconnect((i, evicted))
            if not admitted:
                session.ap.rejected("peer_limit", len(msgs))
                continue
            session.admit(peer, msgs, trusted, link_id=i)

    def _transmit(self) -> None:
        """Hand every frame the sessions encoded to the link of its peer."""
        for session in self.sessions:
            for (link_index, addr), frame in session.all_data_to_send():
                self.links[link_index].send(frame, addr)

    def _logger(self, ap: Autopilot) -> Callable[[Any, bool], None]:
        """The tlog hook of one vehicle: a message as received (signature stripped), or as the
        vehicle sends it (unsigned, its own system id and sequence)."""
        codec = PeerCodec(ap.sysid, ap.compid, on_fault=ap.fault)

        def log(msg: Any, incoming: bool) -> None:
            frame = unsigned_frame(msg) if incoming else codec.encode(msg)
            if frame is not None:
                self.tlog.write(self._stamp_us(), frame)
        return log

    def _stamp_us(self) -> int:
        """tlog time: the wall clock at the start plus the simulation time run (a reset or a
        reboot restarts the vehicle's clock, not the log's)."""
        return self._epoch_us + int(self.session.ticked_s * 1e6)

    def codec_stats(self) -> list[CodecStats]:
        return [s for session in self.sessions for s in session.codec_stats()]


class SimControl:
    """The simulator as the dashboard sees it (``mavhexa.core.dashboard.Simulator``), over a
    Runtime: a view of its first vehicle, and through :meth:`view` of each of the others.

    Parameter changes go through the vehicle's one registry: a GCS sees them as PARAM_VALUE
    and they are saved to ``--params`` like a PARAM_SET.
    """

    GCS_SEEN_S = 5.0  # wall seconds: a GCS heartbeat this recent counts as connected

    def __init__(self, runtime: Runtime, clock: Callable[[], float] = time.monotonic,
                 index: int = 0, views: dict[int, SimControl] | None = None) -> None:
        self.runtime, self._clock, self._index = runtime, clock, index
        self._gcs_seen: tuple[float | None, float] = (None, -math.inf)
        self._views = {} if views is None else views  # sysid -> view, shared by every view
        self._views.setdefault(self.ap.sysid, self)

    @property
    def ap(self) -> Autopilot:
        return self.runtime.aps[self._index]

    def signals(self):
        return self.ap.signals()

    def status(self) -> dict:
        ap, stats = self.ap, self.runtime.stats
        last, wall = self._gcs_seen
        if ap.gcs_last_s != last:
            self._gcs_seen = (ap.gcs_last_s, self._clock())
        b = ap.battery.state
        return {"sysid": ap.sysid, "mode": ap.modes.mode.name, "armed": ap.modes.armed,
                "landed": ap.modes.landed_state() == mavlink.MAV_LANDED_STATE_ON_GROUND,
                "battery_v": b.voltage_v, "battery_pct": 100.0 * b.remaining,
                "gcs_connected": ap.gcs_last_s is not None
                and self._clock() - self._gcs_seen[1] < self.GCS_SEEN_S,
                "paused": self.runtime.paused, "tick_overruns": stats.late_ticks,
                "ticks": stats.ticks, "rtf": stats.rtf}

    def get_param(self, name: str) -> float:
        if name not in self.ap.registry.index:
            raise KeyError(name)
        return self.ap.params.value(name)  # a reboot-only parameter: the stored value

    def set_param(self, name: str, value: float) -> str | None:
        result, text = self.ap.set_param(name, value, persist=True)
        return None if result == mavlink.MAV_RESULT_ACCEPTED else text

    def command(self, action: str, **kwargs: Any) -> str | None:
        if action in ("pause", "resume"):
            self.runtime.paused = action == "pause"
        elif action == "reset":
            self.ap.reset()
        elif action == "gust":
            try:
                self.ap.gust(kwargs["vector_ned_n"], kwargs["duration_s"])
            except (KeyError, ValueError) as exc:
                return str(exc)
        elif action == "fail_rotor":
            index = int(kwargs.get("index", -1))
            return self.set_param("SIM_ENGINE_FAIL", 0 if index < 0 else 1 << index)
        else:
            return f"unknown action {action}"
        return None

    def rotor_count(self) -> int:
        return len(self.ap.tree.config.airframe.motors)

    def add_param_listener(self, callback: Callable[[str, float], None]) -> None:
        self.ap.param_listeners.append(callback)

    def vehicles(self) -> list[int]:
        return [ap.sysid for ap in self.runtime.aps]

    def view(self, sysid: int) -> SimControl:
        view = self._views.get(sysid)
        if view is None:
            sysids = self.vehicles()
            if sysid not in sysids:
                raise KeyError(sysid)
            view = SimControl(self.runtime, self._clock, sysids.index(sysid), self._views)
        return view

    def positions_ned_m(self) -> list[tuple[float, float, float]]:
        """Each vehicle's position, m, NED from the first vehicle's origin (each flies in its
        own origin's tangent plane: through latitude, longitude and altitude)."""
        aps = self.runtime.aps
        common = aps[0].origin
        return [ap.position_ned_m() if ap.origin == common
                else ned_from_geodetic(*ap.geodetic(ap.position_ned_m()), common) for ap in aps]
