"""The dashboard server: the page over HTTP and frames over a websocket, on one port.

The thin asyncio shell around :mod:`mavhexa.core.dashboard.messages` (what is sent),
:mod:`mavhexa.core.dashboard.controls` (what is accepted) and :mod:`mavhexa.core.dashboard.access` (who may
connect). The runtime calls :meth:`Dashboard.publish` on every physics tick; it never
awaits and does nothing until a frame is due in simulation time. Each client has its own
sender task and a one-frame slot: a frame not yet sent when the next one is due is
replaced (counted as dropped), so a slow client costs one frame of memory plus the
websocket's bounded write buffer, and never slows the loop or the other clients.

With several vehicles each client watches one (the first, until it sends ``select``): a
frame is built once per due time for each vehicle watched, and a ``fleet`` message of every
vehicle's position goes to every client at most FLEET_RATE_HZ, in a one-message slot too.

Connections are counted from the TCP accept on, before any HTTP is read: beyond
MAX_CONNECTIONS (HTTP requests, handshakes and websockets together) a new one is closed
as soon as it is accepted, and one that has not sent its request and had its answer within
OPEN_TIMEOUT_S is closed, so idle sockets cannot use up the process's file descriptors.
An unexpected exception is logged once per cause with its traceback, then at most every
ERROR_LOG_EVERY_S as one line with a count.
"""

from __future__ import annotations

import asyncio
import email.utils
import functools
import logging
import math
import mimetypes
import socket
import time
from collections import deque
from importlib import resources

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response
from websockets.protocol import State

from mavhexa.core.dashboard import access, controls, messages
from mavhexa.core.dashboard.simulator import Simulator

log = logging.getLogger(__name__)

WS_PATH = "/ws"
STATIC_PREFIX = "/static/"
MAX_WIRE_BYTES = 64 * 1024   # a message above this closes the connection (1009); see controls
WRITE_LIMIT_BYTES = 32 * 1024  # per-client websocket write buffer (high-water mark)
SEND_BUFFER_BYTES = 32 * 1024  # per-client kernel send buffer (SO_SNDBUF; Linux doubles it):
                               # without it, autotuning lets megabytes of stale frames queue
EVENT_QUEUE = 64             # replies and param changes waiting per client (oldest dropped)
MAX_CLIENTS = 32             # websocket clients at once; more are refused (503, or close 1013)
MAX_CONNECTIONS = 64         # TCP connections at once (HTTP requests, handshakes, websockets);
                             # one more is closed as soon as accepted, with no response
OPEN_TIMEOUT_S = 5.0         # s from accept to a request read and answered (page, file or
                             # websocket handshake); a connection still at it is closed
CLOSE_TIMEOUT_S = 1.0        # a client that does not answer the closing handshake is cut off
STATUS_EVERY_S = 0.5         # wall time without frames after which a status message goes out
ERROR_LOG_EVERY_S = 60.0     # an internal error's repeats are logged at most this often (s)
FLEET_RATE_HZ = 5.0          # fleet positions per second of simulation time (several vehicles)
TIME_SLACK = 1e-7            # fraction of a frame period: tick-sum rounding still counts as due
PAGE_CSP = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
            "connect-src 'self'; frame-ancestors 'none'")


class _Client:
    """One websocket client: the vehicle it watches, latest-frame and latest-fleet slots, a
    bounded event queue, a sender task."""

    __slots__ = ("ws", "sysid", "sim", "frame", "fleet", "events", "wake", "frames_sent",
                 "frames_dropped", "events_dropped")

    def __init__(self, ws: ServerConnection, sysid: int, sim: Simulator) -> None:
        self.ws, self.sysid, self.sim = ws, sysid, sim
        self.frame: str | None = None
        self.fleet: str | None = None
        self.events: deque[str] = deque(maxlen=EVENT_QUEUE)
        self.wake = asyncio.Event()
        self.frames_sent = self.frames_dropped = self.events_dropped = 0

    def offer_frame(self, data: str) -> None:
        """Put ``data`` in the slot, replacing (dropping) an unsent frame."""
        if self.frame is not None:
            self.frames_dropped += 1
        self.frame = data
        self.wake.set()

    def offer_fleet(self, data: str) -> None:
        """Put ``data`` in the fleet slot, replacing an unsent one."""
        self.fleet = data
        self.wake.set()

    def select(self, sysid: int, sim: Simulator) -> None:
        """Watch vehicle ``sysid`` (whose view is ``sim``) from the next frame on."""
        self.sysid, self.sim = sysid, sim

    def offer_event(self, data: str) -> None:
        """Queue a reply or event; the oldest goes if the queue is full."""
        if len(self.events) == EVENT_QUEUE:
            self.events_dropped += 1
        self.events.append(data)
        self.wake.set()

    async def send_forever(self) -> None:
        """Send events, then the latest frame, whenever there is something; until closed."""
        ws, events = self.ws, self.events
        while True:
            await self.wake.wait()
            self.wake.clear()
            while events:
                await ws.send(events.popleft())
            fleet, self.fleet = self.fleet, None
            if fleet is not None:
                await ws.send(fleet)
            data, self.frame = self.frame, None
            if data is not None:
                await ws.send(data)
                self.frames_sent += 1


class _CountedConnection(ServerConnection):
    """A connection in ``registry`` from its TCP accept to its close; when the registry
    already holds MAX_CONNECTIONS, it is aborted at once (its descriptor freed)."""

    def __init__(self, registry: set[ServerConnection], *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.registry = registry

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        super().connection_made(transport)
        if len(self.registry) >= MAX_CONNECTIONS:
            transport.abort()
        else:
            self.registry.add(self)

    def connection_lost(self, exc: Exception | None) -> None:
        self.registry.discard(self)
        super().connection_lost(exc)


class _ErrorLog:
    """Unexpected exceptions, logged without flooding: each cause (exception type and the
    line that raised it) with its traceback the first time, then at most once every
    ERROR_LOG_EVERY_S as one line with the number of repeats."""

    def __init__(self) -> None:
        self._causes: dict[tuple, list] = {}  # cause -> [monotonic s last logged, repeats since]

    def error(self, what: str, exc: BaseException) -> None:
        tb = exc.__traceback__
        while tb is not None and tb.tb_next is not None:
            tb = tb.tb_next
        cause = (type(exc), None if tb is None else (tb.tb_frame.f_code.co_filename, tb.tb_lineno))
        now = time.monotonic()
        seen = self._causes.get(cause)
        if seen is None:
            self._causes[cause] = [now, 0]
            log.error("%s", what, exc_info=exc)
            return
        seen[1] += 1
        if now - seen[0] >= ERROR_LOG_EVERY_S:
            log.error("%s: %s: %s (%d times since it was last logged)", what,
                      type(exc).__name__, exc, seen[1])
            seen[:] = [now, 0]


def _load_assets() -> dict[str, tuple[str, bytes]]:
    """Every file of the package's static/ folder as URL path -> (content type, bytes)."""
    assets: dict[str, tuple[str, bytes]] = {}
    root = resources.files("mavhexa.shell") / "static"

    def walk(folder, prefix: str) -> None:
        for entry in folder.iterdir():
            if entry.is_dir():
                walk(entry, f"{prefix}{entry.name}/")
            elif not entry.name.startswith("."):
                ctype = mimetypes.guess_type(entry.name)[0] or "application/octet-stream"
                if ctype.startswith("text/") or ctype.endswith("javascript"):
                    ctype += "; charset=utf-8"
                assets[f"{STATIC_PREFIX}{prefix}{entry.name}"] = (ctype, entry.read_bytes())

    walk(root, "")
    assets["/"] = assets.pop(f"{STATIC_PREFIX}index.html")  # the page lives at / only
    return assets


def _response(status: int, reason: str, ctype: str, body: bytes, csp: bool = False) -> Response:
    headers = Headers([("Date", email.utils.formatdate(usegmt=True)), ("Connection", "close"),
                       ("Content-Type", ctype), ("Content-Length", str(len(body))),
                       ("Cache-Control", "no-cache"), ("X-Content-Type-Options", "nosniff")])
    if csp:
        headers["Content-Security-Policy"] = PAGE_CSP
    return Response(status, reason, headers, body)


class Dashboard:
    """The live dashboard of one simulator.

    ``Dashboard(sim, host, port, token, rate_hz)`` checks the bind policy at once
    (``ValueError`` for a non-loopback host without a token). ``await start()`` binds
    (port 0: any free port; :attr:`url` then has the real one), ``publish(now_s)`` on every
    tick, ``await stop()`` at the end. ``rate_hz`` is frames per second of simulation time.
    """

    def __init__(self, sim: Simulator, host: str = "127.0.0.1", port: int = 8765,
                 token: str | None = None, rate_hz: float = 50.0) -> None:
        access.check_bind(host, token)
        self.sim, self.host, self.port, self.token = sim, host, port, token or None
        self._loopback_only = access.is_loopback(host)
        self._period_s = 0.0
        self.set_rate(controls.check_rate_hz(rate_hz, "rate_hz"))
        self._due_s = -math.inf  # simulation time the next frame is due
        self._next_frame_s = -math.inf  # the same, less TIME_SLACK: what publish() compares
        self._last_frame_s = -math.inf  # simulation time of the last frame (to see resets)
        self._fleet_due_s = -math.inf  # simulation time the next fleet message is due
        self._sysids: list[int] = []  # the vehicles (from start())
        self.frames_built = 0
        self._clients: list[_Client] = []
        self._connections: set[ServerConnection] = set()  # TCP connections, websockets or not
        self._errors = _ErrorLog()
        self._server: Server | None = None
        self._status_task: asyncio.Task | None = None
        self._assets: dict[str, tuple[str, bytes]] = {}
        self._frames_at_status = 0
        self._listening = False

    # ------------------------------------------------------------------ life cycle

    @property
    def url(self) -> str:
        """The one URL to open (with the token, if any); the real port once started."""
        host = self.host
        if host in ("", "0.0.0.0", "::"):  # every interface (so a token is set): this machine's name
            host = socket.gethostname()
        query = f"?token={self.token}" if self.token else ""
        return f"http://{access.url_host(host)}:{self.port}/{query}"

    async def start(self) -> None:
        """Bind and serve; the param listener and the status heartbeat start too."""
        self._assets = _load_assets()
        self._server = await serve(self._handle, self.host, self.port,
                                   process_request=self._process_request, compression=None,
                                   max_size=MAX_WIRE_BYTES, write_limit=WRITE_LIMIT_BYTES,
                                   open_timeout=OPEN_TIMEOUT_S, close_timeout=CLOSE_TIMEOUT_S,
                                   server_header=None,
                                   create_connection=functools.partial(_CountedConnection,
                                                                       self._connections))
        self.port = self._server.sockets[0].getsockname()[1]
        if not self._listening:
            self._sysids = list(self.sim.vehicles())
            for sysid in self._sysids:
                self.sim.view(sysid).add_param_listener(functools.partial(self._on_param, sysid))
            self._listening = True
        self._status_task = asyncio.create_task(self._status_forever())

    async def stop(self) -> None:
        """Close every connection and the listening socket."""
        if self._status_task is not None:
            self._status_task.cancel()
            await asyncio.gather(self._status_task, return_exceptions=True)
            self._status_task = None
        if self._server is not None:
            for conn in list(self._connections):  # no websocket yet, or stalled: no closing
                if (conn.state is State.CONNECTING  # frame can reach it, so it is cut off
                        or conn.transport.get_write_buffer_size() >= WRITE_LIMIT_BYTES):
                    conn.transport.abort()
            self._server.close()
            try:  # one that stops reading during the closing handshake is cut off too
                await asyncio.wait_for(asyncio.shield(self._server.wait_closed()),
                                       2 * CLOSE_TIMEOUT_S)
            except TimeoutError:
                for conn in list(self._connections):
                    conn.transport.abort()
                await self._server.wait_closed()
            self._server = None

    # ------------------------------------------------------------------ the tick path

    def publish(self, now_s: float) -> None:
        """Called every physics tick with the simulation time (s); never blocks.

        Builds and hands out a frame only when one is due (every 1/rate_hz s of simulation
        time, phase-locked; at once after time goes backwards, as after a reset).
        """
        if self._last_frame_s <= now_s < self._next_frame_s:
            return
        self._frame_due(now_s)

    def _frame_due(self, now_s: float) -> None:
        period = self._period_s
        due = self._due_s + period
        if now_s < self._last_frame_s or not now_s < due:  # reset, start or a jump ahead
            due = now_s + period
        self._due_s = due
        self._next_frame_s = due - TIME_SLACK * period
        self._last_frame_s = now_s
        if not self._clients:
            return
        self.frames_built += 1
        built: dict[int, str] = {}  # sysid -> this due time's frame
        for client in self._clients:
            data = built.get(client.sysid)
            if data is None:
                view = client.sim
                data = built[client.sysid] = messages.encode(messages.build_frame(
                    view.signals(), view.status(), self.frames_built, 1.0 / period))
            client.offer_frame(data)
        if len(self._sysids) > 1:
            self._fleet_due(now_s)

    def _fleet_due(self, now_s: float) -> None:
        """A fleet message if one is due (phase-locked, as the frames; at once after time went
        back or jumped ahead)."""
        period, due = 1.0 / FLEET_RATE_HZ, self._fleet_due_s
        if due - period <= now_s < due - TIME_SLACK * period:
            return
        self._fleet_due_s = due + period if due - period <= now_s < due + period else now_s + period
        data = messages.encode(messages.fleet_message(now_s, self._sysids, self.sim.positions_ned_m()))
        for client in self._clients:
            client.offer_fleet(data)

    def set_rate(self, rate_hz: float) -> None:
        """Frames per second of simulation time, from the next frame on."""
        self._period_s = 1.0 / rate_hz

    @property
    def rate_hz(self) -> float:
        return 1.0 / self._period_s

    @property
    def open_connections(self) -> int:
        """TCP connections open now: handshakes, HTTP requests and websockets."""
        return len(self._connections)

    def client_stats(self) -> list[dict]:
        """Per connected client: frames sent and dropped, events dropped, write buffer bytes."""
        return [{"frames_sent": c.frames_sent, "frames_dropped": c.frames_dropped,
                 "events_dropped": c.events_dropped,
                 "write_buffer_bytes": c.ws.transport.get_write_buffer_size()}
                for c in self._clients]

    # ------------------------------------------------------------------ events

    def _on_param(self, sysid: int, name: str, value: float) -> None:
        """A parameter of vehicle ``sysid`` changed: the clients watching it hear of it."""
        if self._server is not None:
            data = messages.encode(messages.param_message(name, float(value)))
            for client in self._clients:
                if client.sysid == sysid:
                    client.offer_event(data)

    async def _status_forever(self) -> None:
        """While no frames flow (paused, stopped clock), send the status every STATUS_EVERY_S
        (each client its vehicle's)."""
        while True:
            await asyncio.sleep(STATUS_EVERY_S)
            if self._clients and self.frames_built == self._frames_at_status:
                try:
                    sent: dict[int, str] = {}
                    for client in self._clients:
                        if client.sysid not in sent:
                            sent[client.sysid] = messages.encode(
                                messages.status_message(client.sim.status()))
                        client.offer_event(sent[client.sysid])
                except Exception as exc:  # a broken status() must not end the heartbeat
                    self._errors.error("dashboard: sim.status() failed", exc)
            self._frames_at_status = self.frames_built

    # ------------------------------------------------------------------ connections

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        refusal = access.check_request(request.path, request.headers, self.port,
                                       self._loopback_only, self.token)
        if refusal is not None:
            return connection.respond(refusal.status, refusal.reason + "\n")
        route = request.path.partition("?")[0]
        if route == WS_PATH:
            if len(self._clients) >= MAX_CLIENTS:
                return connection.respond(503, f"at most {MAX_CLIENTS} dashboard clients at once\n")
            return None  # go on with the websocket handshake
        asset = self._assets.get(route)
        if asset is None:
            return connection.respond(404, "not found\n")
        return _response(200, "OK", asset[0], asset[1], csp=route == "/")

    async def _handle(self, ws: ServerConnection) -> None:
        sock = ws.transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        if len(self._clients) >= MAX_CLIENTS:  # handshakes that raced past the 503
            await ws.close(1013, "too many dashboard clients")
            return
        client = _Client(ws, self._sysids[0], self.sim)
        client.offer_event(messages.encode(messages.hello_message(
            self.rate_hz, controls.MAX_MESSAGE_BYTES, self.sim.rotor_count())))
        self._clients.append(client)
        sender = asyncio.create_task(client.send_forever())
        try:
            async for message in ws:
                client.offer_event(messages.encode(self._reply(client, message)))
        except ConnectionClosed:
            pass
        finally:
            self._clients.remove(client)
            sender.cancel()
            await asyncio.gather(sender, return_exceptions=True)

    def _reply(self, client: _Client, message: str | bytes) -> dict:
        try:
            return controls.handle_text(message, client.sim, self._set_rate_everywhere,
                                        client.select)
        except Exception as exc:  # a simulator bug must not end the connection
            self._errors.error("dashboard: control message failed", exc)
            return controls.error_message(f"internal error: {type(exc).__name__}: {exc}")

    def _set_rate_everywhere(self, rate_hz: float) -> None:
        self.set_rate(rate_hz)
        self._due_s = self._next_frame_s = -math.inf
