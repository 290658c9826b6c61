"""Many dashboard connections: beyond MAX_CLIENTS websockets are refused cleanly, beyond
MAX_CONNECTIONS TCP connections are closed at once, idle ones time out, and 1100 idle
connections leave a 1024-descriptor process its descriptors; the others go on."""

from __future__ import annotations

import json
import logging
import math
import resource
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from mavhexa.shell import dashboard as server
from tests.web import fdchild
from tests.web.fakesim import TIMEOUT_FACTOR, SimThread
from tests.web.test_server import T, frames_for, http_get, next_message, stalled_client, ws_connect

IDLE = 1100                  # idle connections in the descriptor test: more than fdchild allows
CONNECT_BATCH = 50           # connections opened before a pause that lets the server accept them:
CONNECT_PAUSE_S = 0.02       # a full accept queue (100) drops the SYN, and connect() waits 1 s
REFUSED_WITHIN_S = 0.5 * TIMEOUT_FACTOR  # a connection over the cap is closed within this
REPO = Path(__file__).resolve().parents[2]


def idle_connections(port: int, n: int) -> list[socket.socket]:
    """``n`` TCP connections to the dashboard that never send anything."""
    socks: list[socket.socket] = []
    try:
        for i in range(n):
            if i and i % CONNECT_BATCH == 0:
                time.sleep(CONNECT_PAUSE_S)
            socks.append(socket.create_connection(("127.0.0.1", port), timeout=T))
    except BaseException:
        close_all(socks)
        raise
    return socks


def close_all(socks: list[socket.socket]) -> None:
    for s in socks:
        s.close()
    socks.clear()


def closed_after(sock: socket.socket, timeout: float) -> float | None:
    """Seconds until the server closes ``sock`` (end of stream or reset); None if it does not
    within ``timeout``."""
    sock.settimeout(timeout)
    t0 = time.monotonic()
    try:
        data = sock.recv(4096)
    except ConnectionResetError:
        data = b""
    except TimeoutError:
        return None
    assert data == b"", data
    return time.monotonic() - t0


def wait_for(condition, what: str, timeout: float = T) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"{what}: not within {timeout} s"
        time.sleep(0.01)


def logged(caplog) -> list[str]:
    """Records a default setup shows (warnings and worse, on stderr) and any of the dashboard's
    or asyncio's; websockets' INFO lines ("connection closed", one per connection, as for any
    request) are not counted."""
    return [f"{r.name}: {r.getMessage()}" for r in caplog.records
            if r.levelno >= logging.WARNING or not r.name.startswith("websockets")]


def test_limits_are_the_documented_ones():
    assert (server.MAX_CLIENTS, server.MAX_CONNECTIONS) == (32, 64)
    assert server.OPEN_TIMEOUT_S == 5.0


def test_connections_beyond_the_limit_are_refused_and_the_others_go_on():
    with SimThread() as st, ws_connect(st) as reader:
        idle = [stalled_client(st.dash.port) for _ in range(server.MAX_CLIENTS - 1)]
        try:
            for _ in range(3):
                with pytest.raises(InvalidStatus) as refused:
                    ws_connect(st)
                assert refused.value.response.status_code == 503
            assert len(frames_for(reader, 0.5)) > 20  # the connected ones go on
            idle.pop().close()
            deadline = time.monotonic() + T
            while True:  # the server sees the close within a few loop turns
                try:
                    with ws_connect(st) as again:
                        assert next_message(again)["type"] == "hello"
                    break
                except InvalidStatus:
                    assert time.monotonic() < deadline, "a freed place was never offered again"
                    time.sleep(0.01)
        finally:
            for s in idle:
                s.close()


def test_tcp_connections_beyond_the_cap_are_closed_at_once_and_the_others_go_on(caplog):
    caplog.set_level(logging.INFO)
    cap = server.MAX_CONNECTIONS
    with SimThread() as st:
        port, count = st.dash.port, lambda: st.call(lambda: st.dash.open_connections)
        with ws_connect(st) as ws:
            idle = idle_connections(port, cap - 2)  # with the websocket: one place left
            try:
                wait_for(lambda: count() == cap - 1, "idle connections counted")
                status, _, body = http_get(st.url)  # the last place: the page still loads
                assert status == 200 and b"static/app.js" in body
                wait_for(lambda: count() == cap - 1, "the page's connection released")
                idle += idle_connections(port, 1)
                wait_for(lambda: count() == cap, "at the cap")
                refused = [socket.create_connection(("127.0.0.1", port), timeout=T)
                           for _ in range(3)]
                closed = [closed_after(s, T) for s in refused]
                close_all(refused)
                print(f"\nat the cap of {cap}: new connections closed after "
                      + ", ".join(f"{t * 1e3:.1f} ms" for t in closed))
                assert all(t is not None and t < REFUSED_WITHIN_S for t in closed)
                with pytest.raises(OSError):  # reset or closed without a response
                    http_get(st.url)
                assert count() == cap
                assert len(frames_for(ws, 0.5)) > 20  # the websocket goes on
                idle.pop().close()  # the server sees the end of stream and frees the place
                wait_for(lambda: count() == cap - 1, "a closed idle connection released")
                with ws_connect(st) as again:
                    assert next_message(again)["type"] == "hello"
            finally:
                close_all(idle)
        t_stop = time.monotonic()
    assert time.monotonic() - t_stop < TIMEOUT_FACTOR  # stop() does not wait for handshakes
    assert logged(caplog) == []  # nothing per idle or refused connection


def test_a_connection_without_a_complete_request_is_closed_after_the_open_timeout(monkeypatch,
                                                                                     caplog):
    caplog.set_level(logging.INFO)
    timeout_s, drip_s = 1.0, 0.2
    monkeypatch.setattr(server, "OPEN_TIMEOUT_S", timeout_s)  # read by start(); 5 s is real
    with SimThread() as st, ws_connect(st) as ws:
        port = st.dash.port
        t0 = time.monotonic()
        idle = idle_connections(port, 3)
        slow = socket.create_connection(("127.0.0.1", port), timeout=T)  # a header now and then:
        slow.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())  # never complete
        closed: dict[socket.socket, float] = {}
        try:
            next_drip = t0 + drip_s
            while len(closed) < 4 and time.monotonic() < t0 + T:
                ready, _, _ = select.select([s for s in (*idle, slow) if s not in closed], [], [],
                                            0.01)
                now = time.monotonic()
                for s in ready:
                    assert closed_after(s, T) is not None  # readable: the end of the stream
                    closed[s] = now - t0
                if slow not in closed and now >= next_drip:
                    try:
                        slow.sendall(b"X-Slow: 1\r\n")
                    except OSError:  # closed just now: the next select sees it
                        pass
                    next_drip += drip_s
            print(f"\nopen timeout {timeout_s} s: idle connections closed after "
                  + ", ".join(f"{closed.get(s, math.inf):.2f}" for s in idle)
                  + f" s, the slow request after {closed.get(slow, math.inf):.2f} s")
            assert len(closed) == 4
            assert all(timeout_s <= t < timeout_s + 0.5 * TIMEOUT_FACTOR for t in closed.values())
            assert st.call(lambda: st.dash.open_connections) == 1  # the websocket
            assert len(frames_for(ws, 0.5)) > 20  # an open websocket has no such deadline
        finally:
            close_all(idle)
            slow.close()
    assert logged(caplog) == []


def raise_soft_fd_limit(need: int) -> tuple[int, int]:
    """Raise this process's RLIMIT_NOFILE soft limit to ``need`` (the client sockets are here);
    the old limits, to restore. Skips the test if the hard limit is lower."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < need:
        if hard != resource.RLIM_INFINITY and hard < need:
            pytest.skip(f"needs {need} file descriptors, the hard limit is {hard}")
        resource.setrlimit(resource.RLIMIT_NOFILE, (need, hard))
    return soft, hard


class Child:
    """tests.web.fdchild in a subprocess: the dashboard in a process limited to 1024 fds."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.web.fdchild"], cwd=REPO,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.port = int(self._line())

    def _line(self) -> str:
        ready, _, _ = select.select([self.proc.stdout], [], [], 2 * T)
        assert ready, "the dashboard process did not answer"
        line = self.proc.stdout.readline()
        assert line, f"the dashboard process ended: {self.proc.stderr.read()}"
        return line.strip()

    def ask(self, command: str) -> str:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return self._line()

    def fds(self) -> int:
        return int(self.ask("fds"))

    def quit(self) -> tuple[int, str]:
        """Exit code and everything it wrote to stderr."""
        self.proc.stdin.write("quit\n")
        self.proc.stdin.close()
        stderr = self.proc.stderr.read()
        code = self.proc.wait(T)
        self._close()
        return code, stderr

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(T)
        self._close()

    def _close(self) -> None:
        for pipe in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            pipe.close()


def test_idle_connections_cannot_use_up_the_vehicles_file_descriptors():
    assert IDLE > fdchild.FD_LIMIT
    old = raise_soft_fd_limit(IDLE + 256)
    child = Child()
    try:
        base = child.fds()
        t0 = time.monotonic()
        idle = idle_connections(child.port, IDLE)
        try:
            connect_s = time.monotonic() - t0
            # accepted in order: once the last is closed, every refused one before it is too
            assert closed_after(idle[-1], T) is not None
            held = child.fds() - base
            files = child.ask("files")  # as a parameter save or a log would
            at_cap = socket.create_connection(("127.0.0.1", child.port), timeout=T)
            refused_s = closed_after(at_cap, T)
            at_cap.close()
            with pytest.raises(OSError):  # at the cap, the page too is closed at once
                http_get(f"http://127.0.0.1:{child.port}/")
            print(f"\n{IDLE} idle connections in {connect_s:.2f} s: the dashboard process "
                  f"(limit {fdchild.FD_LIMIT}) holds {held} descriptors for them (base {base}); "
                  f"{fdchild.FILES} files at once: {files}; one more connection closed after "
                  f"{refused_s * 1e3:.1f} ms")
            assert held <= server.MAX_CONNECTIONS
            assert files == "ok"
            assert refused_s is not None and refused_s < REFUSED_WITHIN_S
        finally:
            close_all(idle)
        wait_for(lambda: child.fds() <= base, "the idle connections released")
        with connect(f"ws://127.0.0.1:{child.port}/ws", open_timeout=T, close_timeout=2) as ws:
            assert json.loads(ws.recv(timeout=T))["type"] == "hello"
        assert http_get(f"http://127.0.0.1:{child.port}/")[0] == 200
        rc, stderr = child.quit()
        assert rc == 0
        assert stderr == ""  # nothing logged, per connection or at all
    finally:
        child.kill()
        resource.setrlimit(resource.RLIMIT_NOFILE, old)
