"""The dashboard over real sockets on 127.0.0.1, against the fake simulator, with the
websockets client: page, frame rate in simulation time, controls, errors, slow clients,
access."""

from __future__ import annotations

import base64
import http.client
import json
import logging
import os
import socket
import threading
import time
import urllib.error
import urllib.request

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from mavhexa.core.dashboard import controls
from mavhexa.shell import dashboard as server
from tests.web.fakesim import TIMEOUT_FACTOR, SimThread

T = 10 * TIMEOUT_FACTOR  # seconds: the longest any single wait may take


def ws_connect(st: SimThread, url: str | None = None, **kwargs):
    return connect(url or st.ws_url, open_timeout=T, close_timeout=2, **kwargs)


def next_message(ws, want=lambda m: True, timeout: float = T) -> dict:
    """The next message (frames included) for which ``want`` is true."""
    deadline = time.monotonic() + timeout
    while True:
        m = json.loads(ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
        if want(m):
            return m


def request(ws, **fields) -> dict:
    """Send a control message with a fresh id; its reply (ack, params or error)."""
    request.n += 1
    ws.send(json.dumps({**fields, "id": request.n}))
    return next_message(ws, lambda m: m["type"] != "frame" and m.get("id") == request.n)


request.n = 0


def frames_for(ws, sim_seconds: float) -> list[dict]:
    """Frames until they span ``sim_seconds`` of simulation time."""
    out = [next_message(ws, lambda m: m["type"] == "frame")]
    while out[-1]["time_s"] - out[0]["time_s"] < sim_seconds:
        out.append(next_message(ws, lambda m: m["type"] == "frame"))
    return out


def spacing(frames: list[dict]) -> list[float]:
    """Simulation time between frames with consecutive seq (not across a dropped frame)."""
    return [b["time_s"] - a["time_s"] for a, b in zip(frames, frames[1:]) if b["seq"] == a["seq"] + 1]


def mean_rate_hz(frames: list[dict]) -> float:
    return (frames[-1]["seq"] - frames[0]["seq"]) / (frames[-1]["time_s"] - frames[0]["time_s"])


class Reader(threading.Thread):
    """A client that reads everything as fast as it can and counts the frames."""

    def __init__(self, st: SimThread) -> None:
        super().__init__(daemon=True)
        self.st = st
        self.frames = 0
        self.done = threading.Event()

    def run(self) -> None:
        with ws_connect(self.st) as ws:
            while not self.done.is_set():
                try:
                    if json.loads(ws.recv(timeout=0.5))["type"] == "frame":
                        self.frames += 1
                except TimeoutError:
                    pass
                except ConnectionClosed:
                    return

    def stop(self) -> None:
        self.done.set()
        self.join(T)


def stalled_client(port: int) -> socket.socket:
    """A websocket client that completes the handshake and then never reads again."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.settimeout(T)
    s.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
              f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
              .encode())
    assert s.recv(12) == b"HTTP/1.1 101"
    return s


def ticks_per_s(st: SimThread, wall_s: float) -> float:
    t0, n0 = time.monotonic(), st.sim.ticks
    time.sleep(wall_s)
    return (st.sim.ticks - n0) / (time.monotonic() - t0)


def http_get(url: str, **headers) -> tuple[int, dict, bytes]:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=T) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as err:
        return err.code, dict(err.headers), err.read()


# --------------------------------------------------------------------------- the page


def test_page_and_assets_are_served_over_http_on_the_same_port():
    with SimThread() as st:
        status, headers, body = http_get(st.url)
        assert status == 200 and headers["Content-Type"].startswith("text/html")
        assert "default-src 'self'" in headers["Content-Security-Policy"]
        assert b"static/app.js" in body and b"static/vendor/uPlot.iife.min.js" in body
        base = st.url.rstrip("/")
        for path, ctype in [("/static/app.js", "javascript"), ("/static/app.css", "text/css"),
                            ("/static/vendor/uPlot.iife.min.js", "javascript"),
                            ("/static/vendor/uPlot.min.css", "text/css"),
                            ("/static/vendor/uPlot.LICENSE", ""), ("/static/favicon.svg", "svg")]:
            status, headers, body = http_get(base + path)
            assert status == 200 and ctype in headers["Content-Type"] and body, path
        assert http_get(base + "/nope")[0] == 404
        assert http_get(base + "/static/index.html")[0] == 404  # the page is at / only
        assert http_get(base + "/static/../server.py")[0] == 404


# --------------------------------------------------------------------------- frames


def test_frames_arrive_at_the_set_rate_in_simulation_time():
    with SimThread(speed=4.0) as st, ws_connect(st) as ws:
        hello = next_message(ws)
        assert hello == {"type": "hello", "protocol": 1, "frame_rate_hz": 50.0,
                         "max_message_bytes": controls.MAX_MESSAGE_BYTES, "rotor_count": 6}
        got = frames_for(ws, 4.0)  # in simulation seconds, whatever the speed-up
        assert mean_rate_hz(got) == pytest.approx(50.0, rel=0.01)
        assert all(d == pytest.approx(0.02, abs=1e-6) for d in spacing(got))  # 8 ticks each
        assert request(ws, type="set_rate", rate_hz=30) == {
            "type": "ack", "id": request.n, "request": "set_rate", "rate_hz": 30.0}
        got = [f for f in frames_for(ws, 6.0) if f["frame_rate_hz"] == 30.0]
        assert mean_rate_hz(got) == pytest.approx(30.0, rel=0.02)
        tick = 1.0 / 400.0
        assert all(1 / 30 - tick - 1e-6 <= d <= 1 / 30 + tick + 1e-6 for d in spacing(got))


def test_gust_shows_in_the_disturbance_truth_the_estimate_and_the_response():
    with SimThread(speed=2.0) as st, ws_connect(st) as ws:
        before = frames_for(ws, 1.0)
        assert request(ws, type="command", action="gust", vector_ned_n=[0, 12, 0],
                       duration_s=2.0)["type"] == "ack"
        after = frames_for(ws, 3.0)
        east = lambda key: max(f[key][1] for f in after)  # noqa: E731
        assert max(abs(f["dist_force_ned_n"][1]) for f in before) < 1e-9
        assert east("dist_force_ned_n") == pytest.approx(12.0, rel=0.05)  # 1 - cos peak
        assert east("dist_acc_ned_m_s2") == pytest.approx(3.0, rel=0.05)  # 12 N / 4 kg
        assert east("dist_acc_est_ned_m_s2") > 0.7 * east("dist_acc_ned_m_s2")
        assert max(abs(f["pos_ned_m"][1]) for f in after) > 0.02  # pushed east, then recovers
        assert max(abs(f["att_rad"][0]) for f in after) > 0.05  # rolls against it
        assert max(abs(f["u_thrust_ned_m_s2"][1]) for f in after) > 1.0


def test_commands_pause_resume_reset_and_fail_a_rotor():
    with SimThread(speed=2.0) as st, ws_connect(st) as ws:
        assert request(ws, type="command", action="fail_rotor", index=2)["type"] == "ack"
        f = next_message(ws, lambda m: m["type"] == "frame" and m["failed_rotors"] == [2])
        assert f["omega_cmd_rad_s"][2] == 0.0
        assert request(ws, type="command", action="fail_rotor", index=-1)["type"] == "ack"
        next_message(ws, lambda m: m["type"] == "frame" and m["failed_rotors"] == [])
        assert request(ws, type="command", action="pause")["type"] == "ack"
        status = next_message(ws, lambda m: m["type"] == "status")  # frames stop, status goes on
        assert status["paused"] is True and status["mode"] == "GUIDED"
        ticks = st.sim.ticks
        time.sleep(0.3)
        assert st.sim.ticks == ticks
        assert request(ws, type="command", action="resume")["type"] == "ack"
        t_before = next_message(ws, lambda m: m["type"] == "frame" and not m["paused"])["time_s"]
        assert request(ws, type="command", action="reset")["type"] == "ack"
        f = next_message(ws, lambda m: m["type"] == "frame" and m["time_s"] < t_before)
        assert f["time_s"] < 0.5  # time went back, and frames go on from the new start
        assert mean_rate_hz(frames_for(ws, 1.0)) == pytest.approx(50.0, rel=0.02)


# --------------------------------------------------------------------------- controls


def test_controls_change_the_parameters_and_every_client_hears_of_it():
    with SimThread() as st, ws_connect(st) as page, ws_connect(st) as other:
        reply = request(page, type="get_params", names=["SIM_WIND_SPD", "SIM_DIST_FE", "NOPE"])
        assert reply["values"] == {"SIM_WIND_SPD": 0.0, "SIM_DIST_FE": 0.0} and reply["unknown"] == ["NOPE"]
        assert request(page, type="set_param", name="SIM_WIND_SPD", value=6)["value"] == 6.0
        assert request(page, type="set_param", name="SIM_WIND_DIR", value=90)["type"] == "ack"
        assert request(page, type="set_param", name="SIM_DIST_FE", value=-3.5)["type"] == "ack"
        assert st.call(st.sim.get_param, "SIM_WIND_SPD") == 6.0
        assert st.sim.env.params.force_ned_n == (0.0, -3.5, 0.0)
        heard = next_message(other, lambda m: m["type"] == "param" and m["name"] == "SIM_DIST_FE")
        assert heard["value"] == -3.5
        # a change from another source (as MAVLink PARAM_SET would make) reaches the page
        assert st.call(st.sim.set_param, "SIM_WIND_TURB", 3.0) is None
        heard = next_message(page, lambda m: m["type"] == "param" and m["name"] == "SIM_WIND_TURB")
        assert heard["value"] == 3.0
        f = next_message(page, lambda m: m["type"] == "frame" and m["dist_force_ned_n"][1] == -3.5)
        assert f["wind_ned_m_s"][1] < -2.0  # 6 m/s from the east blows west


BAD = [
    "not json", "[]", '{"type": "nope", "id": 1}', '{"type": "set_param", "name": "SIM_WIND_SPD"}',
    '{"type": "set_param", "name": "SIM_WIND_SPD", "value": NaN}',
    '{"type": "set_param", "name": "SIM_WIND_SPD", "value": -5}',  # the registry's range
    '{"type": "set_param", "name": "NO_SUCH_PARAM", "value": 1}',
    '{"type": "command", "action": "fail_rotor", "index": 6}',
    '{"type": "command", "action": "gust", "vector_ned_n": [1, 2], "duration_s": 1}',
    '{"type": "set_rate", "rate_hz": 0}', "x" * (controls.MAX_MESSAGE_BYTES + 1),
]


def test_bad_messages_get_error_frames_and_the_link_and_vehicle_go_on():
    with SimThread() as st, ws_connect(st) as ws:
        ticks = st.sim.ticks
        for i, text in enumerate(BAD):
            ws.send(text)
            err = next_message(ws, lambda m: m["type"] not in ("frame", "hello", "param"))
            assert err["type"] == "error" and err["error"], text
        ws.send(b"\x00binary")
        assert "binary" in next_message(ws, lambda m: m["type"] == "error")["error"]
        assert st.sim.get_param("SIM_WIND_SPD") == 0.0
        assert request(ws, type="set_param", name="SIM_WIND_SPD", value=1)["type"] == "ack"
        assert len(frames_for(ws, 0.5)) > 20
        assert st.sim.ticks > ticks


HUGE = "1" + "0" * 400  # beyond the float range as an integer; 1e400 parses as inf
HUGE_NUMBERS = [
    ('{"type":"set_param","name":"SIM_WIND_SPD","value":%s}', "value"),
    ('{"type":"set_rate","rate_hz":%s}', "rate_hz"),
    ('{"type":"command","action":"gust","vector_ned_n":[%s,0,0],"duration_s":1}',
     "vector_ned_n[0]"),
    ('{"type":"command","action":"gust","vector_ned_n":[0,0,0],"duration_s":%s}', "duration_s"),
    ('{"type":"command","action":"fail_rotor","index":%s}', "index"),
    ('{"type":"command","action":"pause","id":%s}', "id"),
]


def test_numbers_beyond_the_float_range_get_error_frames_naming_the_field(caplog):
    with SimThread() as st, ws_connect(st) as ws:
        for template, field in HUGE_NUMBERS:
            for number in (HUGE, "-" + HUGE, "1e400", "-1e400"):
                ws.send(template % number)
                err = next_message(ws, lambda m: m["type"] not in ("frame", "hello", "param"))
                assert err["type"] == "error" and err["error"].startswith(field + " "), err
                assert "internal error" not in err["error"]
        assert st.sim.get_param("SIM_WIND_SPD") == 0.0 and st.sim.commands == []
        assert request(ws, type="set_param", name="SIM_WIND_SPD", value=2)["type"] == "ack"
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []


def test_an_internal_error_is_logged_once_per_cause_and_the_link_goes_on(caplog, monkeypatch):
    def broken(name, value):
        raise RuntimeError(f"registry is broken for {value}")

    def failures() -> list[logging.LogRecord]:
        return [r for r in caplog.records if r.name == server.__name__]

    with SimThread() as st, ws_connect(st) as ws:
        st.sim.set_param = broken
        for i in range(51):
            if i == 50:
                monkeypatch.setattr(server, "ERROR_LOG_EVERY_S", 0.0)  # as if a minute went by
            ws.send(json.dumps({"type": "set_param", "name": "SIM_WIND_SPD", "value": i}))
            reply = next_message(ws, lambda m: m["type"] == "error")
            assert reply["error"] == f"internal error: RuntimeError: registry is broken for {i}.0"
            if i == 49:
                assert len(failures()) == 1 and failures()[0].exc_info is not None  # a traceback
        assert len(failures()) == 2 and failures()[1].exc_info is None  # a count, no traceback
        assert "(50 times since it was last logged)" in failures()[1].getMessage()
        assert request(ws, type="command", action="pause")["type"] == "ack"  # the link goes on
        assert len(failures()) == 2


def test_a_broken_status_is_logged_once_and_the_heartbeat_goes_on(caplog):
    def broken():
        raise RuntimeError("no status")

    with SimThread() as st, ws_connect(st) as ws:
        assert request(ws, type="command", action="pause")["type"] == "ack"  # frames stop
        next_message(ws, lambda m: m["type"] == "status")
        st.sim.status = broken
        time.sleep(3 * server.STATUS_EVERY_S)  # three heartbeats
        logged = [r for r in caplog.records if r.name == server.__name__]
        assert len(logged) == 1 and "sim.status() failed" in logged[0].getMessage()
        del st.sim.status  # mended: the heartbeat still runs
        assert next_message(ws, lambda m: m["type"] == "status")["paused"] is True


def test_a_message_over_the_hard_limit_closes_only_that_connection():
    with SimThread() as st, ws_connect(st) as good, ws_connect(st) as bad:
        bad.send("x" * (server.MAX_WIRE_BYTES + 1))
        with pytest.raises(ConnectionClosed) as closed:
            while True:
                bad.recv(timeout=T)
        assert closed.value.rcvd.code == 1009  # message too big
        assert len(frames_for(good, 0.5)) > 20
        with ws_connect(st) as again:
            assert next_message(again)["type"] == "hello"


# --------------------------------------------------------------------------- slow clients


def test_a_stalled_client_slows_neither_the_loop_nor_the_other_clients():
    with SimThread(rate_hz=200.0) as st:
        reader = Reader(st)
        reader.start()
        try:
            base_ticks = ticks_per_s(st, 1.5)
            sockets = [stalled_client(st.dash.port) for _ in range(3)]
            deadline = time.monotonic() + T
            while time.monotonic() < deadline:  # until the stalled clients' buffers are full
                stats = st.call(st.dash.client_stats)
                if sum(s["frames_dropped"] > 20 for s in stats) >= 3:
                    break
                time.sleep(0.1)
            else:
                pytest.fail(f"the stalled clients never filled up: {stats}")
            frames0 = reader.frames
            stalled_ticks = ticks_per_s(st, 2.0)
            reader_rate = (reader.frames - frames0) / 2.0
            stats = st.call(st.dash.client_stats)
            print(f"\nticks/s: {base_ticks:.0f} alone, {stalled_ticks:.0f} with 3 stalled clients; "
                  f"reader {reader_rate:.0f} frames/s of 200; stalled clients: {stats}")
            assert stalled_ticks > 0.9 * 400 and stalled_ticks > 0.9 * base_ticks
            assert reader_rate > 0.85 * 200 * st.sim.rtf
            for s in stats:  # each holds at most one frame + the bounded write buffer
                assert s["write_buffer_bytes"] <= server.WRITE_LIMIT_BYTES + 4096
        finally:
            reader.stop()
        t_stop = time.monotonic()
    assert time.monotonic() - t_stop < 3.0  # stop() does not wait on the stalled clients
    for s in sockets:
        s.close()


def test_publish_builds_a_frame_only_when_one_is_due():
    """An idle publish() (called every tick) builds nothing; a due one builds one frame. Its
    cost is printed, not judged."""
    def measure(dash) -> tuple[float, float, int, int]:
        n = 100_000
        now = dash._last_frame_s  # a frame was just sent: none due
        built0 = dash.frames_built
        t0 = time.perf_counter()
        for _ in range(n):
            dash.publish(now)
        idle = (time.perf_counter() - t0) / n
        built_idle = dash.frames_built - built0
        period, start = 1.0 / dash.rate_hz, dash._due_s + 1.0
        t0 = time.perf_counter()
        for i in range(500):
            dash.publish(start + i * period)  # each call due
        due = (time.perf_counter() - t0) / 500
        return idle, due, built_idle, dash.frames_built - built0 - built_idle

    with SimThread() as st:
        reader = Reader(st)
        reader.start()
        try:
            next_frames = reader.frames + 5
            deadline = time.monotonic() + T
            while reader.frames < next_frames and time.monotonic() < deadline:
                time.sleep(0.05)
            idle_s, due_s, built_idle, built_due = st.call(measure, st.dash)
        finally:
            reader.stop()
    print(f"\npublish(): {idle_s * 1e9:.0f} ns idle, {due_s * 1e6:.1f} us with a frame due "
          f"(1 client)")
    assert built_idle == 0
    assert built_due == 500


# --------------------------------------------------------------------------- access


def test_token_origin_and_host_are_enforced_on_the_wire():
    with SimThread(token="s3cret") as st:
        assert "?token=s3cret" in st.url
        base = st.url.partition("?")[0]
        assert http_get(st.url)[0] == 200
        assert http_get(base)[0] == 401
        assert http_get(base + "?token=wrong")[0] == 401
        assert http_get(base + "static/app.js")[0] == 200  # public package files
        ws_base = st.ws_url.partition("?")[0]
        for url in (ws_base, ws_base + "?token=wrong"):
            with pytest.raises(InvalidStatus) as refused:
                ws_connect(st, url)
            assert refused.value.response.status_code == 401
        with pytest.raises(InvalidStatus) as refused:
            ws_connect(st, origin="http://evil.example")
        assert refused.value.response.status_code == 403
        with ws_connect(st, origin=f"http://127.0.0.1:{st.dash.port}") as ws:
            assert next_message(ws)["type"] == "hello"
        conn = http.client.HTTPConnection("127.0.0.1", st.dash.port, timeout=T)
        conn.putrequest("GET", "/?token=s3cret", skip_host=True)
        conn.putheader("Host", f"rebound.example:{st.dash.port}")
        conn.endheaders()
        assert conn.getresponse().status == 421
        conn.close()
