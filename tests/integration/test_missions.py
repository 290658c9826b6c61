"""Missions over real UDP: pymavlink and ``python -m ground_tools.mission`` against a ``mavhexa``
process at speed-up (mavhexa.testing.VehicleProcess). ``--help`` and the no-vehicle error of
the tool are in tests/ground_tools/test_tools.py with the other tools'."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from pymavlink import mavutil

from ground_tools.mission import upload
from ground_tools.missionfile import Mission, item_int
from mavhexa.core.autopilot.autopilot import DEFAULT_HOME
from mavhexa.core.frames import geodetic_from_ned
from mavhexa.testing import VehicleProcess
from tests.integration.conftest import SPEEDUP, timeout

M = mavutil.mavlink
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
HOME = DEFAULT_HOME[:3]
NAN = math.nan


def latlon(north_m: float, east_m: float) -> tuple[float, float]:
    lat, lon, _ = geodetic_from_ned((north_m, east_m, 0.0), HOME)
    return lat, lon


@pytest.fixture
def vp(tmp_path):
    with VehicleProcess(tmp_path, speedup=SPEEDUP) as v:
        yield v


def recv(conn, kind, seconds, cond=None):
    end = time.monotonic() + timeout(seconds)
    while time.monotonic() < end:
        m = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is not None and (cond is None or cond(m)):
            return m
    raise AssertionError(f"no {kind} within {seconds} s")


def latest(conn, kind, seconds=5):
    """The next ``kind`` after everything already queued (which may be old)."""
    while conn.recv_match(blocking=False) is not None:
        pass
    return recv(conn, kind, seconds)


def download(conn) -> list:
    conn.mav.mission_request_list_send(1, 1, 0)
    count = recv(conn, "MISSION_COUNT", 5).count
    items = []
    for seq in range(count):
        conn.mav.mission_request_int_send(1, 1, seq, 0)
        items.append(recv(conn, "MISSION_ITEM_INT", 5, lambda m, s=seq: m.seq == s))
    conn.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, 0)
    return items


def test_upload_download_clear_and_timing(vp):
    conn = vp.conn
    n = 200
    waypoints = tuple(item_int(i, REL, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, NAN), *latlon(i, -i), 5.0 + i % 7)
                      for i in range(1, n + 1))
    t0 = time.monotonic()
    assert upload(conn, Mission(HOME, waypoints)) == n + 1
    upload_s = time.monotonic() - t0
    t0 = time.monotonic()
    got = download(conn)
    download_s = time.monotonic() - t0
    assert len(got) == n + 1 and got[0].x == round(HOME[0] * 1e7)
    assert [(m.command, m.x, m.y, m.z) for m in got[1:]] == [(w.command, w.x, w.y, w.z) for w in waypoints]
    conn.mav.mission_clear_all_send(1, 1, 0)
    assert recv(conn, "MISSION_ACK", 5).type == M.MAV_MISSION_ACCEPTED
    assert len(download(conn)) == 1
    print(f"\nupload of {n} items + home {upload_s * 1e3:.0f} ms ({upload_s / (n + 1) * 1e3:.2f} ms/item), "
          f"download {download_s * 1e3:.0f} ms, at speed-up {SPEEDUP}")


def test_an_unanswered_upload_is_re_requested_then_cancelled(vp):
    conn = vp.conn
    conn.mav.mission_count_send(1, 1, 3, 0)
    t0 = time.monotonic()
    requests, ack = [], None
    while ack is None:
        m = recv(conn, ["MISSION_REQUEST", "MISSION_ACK"], 10)
        if m.get_type() == "MISSION_ACK":
            ack = m
        else:
            requests.append(m.seq)
    wall_s = time.monotonic() - t0
    assert requests == [0] * 6 and ack.type == M.MAV_MISSION_OPERATION_CANCELLED  # first ask + 5 retries
    assert wall_s < 1.5  # 1.5 s of simulation time is 0.15 s of wall time at speed-up 10
    print(f"\ncancelled after {wall_s * 1e3:.0f} ms wall")


def test_pymavlink_flies_a_mission_in_auto(vp):
    """Takeoff 10 m, waypoint (20, 0) hold 2 s, waypoint (20, 15) at 12 m hold 1 s within 1 m,
    loiter 3 s at (0, 15), land: MISSION_ITEM_REACHED for each, where it should be, facing
    along each leg (the waypoints' yaw, 90 and 180, is ignored, as ArduCopter does), disarmed."""
    conn = vp.conn
    items = (item_int(1, REL, M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, NAN), 0, 0, 10),
             item_int(2, REL, M.MAV_CMD_NAV_WAYPOINT, (2, 0, 0, 90), *latlon(20, 0), 10),
             item_int(3, REL, M.MAV_CMD_NAV_WAYPOINT, (1, 1, 0, 180), *latlon(20, 15), 12),
             item_int(4, REL, M.MAV_CMD_NAV_LOITER_TIME, (3, 0, 0, 0), *latlon(0, 15), 12),
             item_int(5, REL, M.MAV_CMD_NAV_LAND, (0, 0, 0, NAN), 0, 0, 0))
    assert upload(conn, Mission(HOME, items)) == 6
    conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, conn.mode_mapping()["GUIDED"], 0, 0, 0, 0, 0)
    assert recv(conn, "COMMAND_ACK", 5, lambda a: a.command == M.MAV_CMD_DO_SET_MODE).result == 0
    conn.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert recv(conn, "COMMAND_ACK", 5, lambda a: a.command == M.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
    t0 = time.monotonic()
    conn.mav.command_long_send(1, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)
    assert recv(conn, "COMMAND_ACK", 5, lambda a: a.command == M.MAV_CMD_MISSION_START).result == 0
    reached, pos, att, start_ms, armed = {}, None, None, None, True
    end = time.monotonic() + timeout(30)
    while armed and time.monotonic() < end:
        m = conn.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE", "MISSION_ITEM_REACHED", "HEARTBEAT"],
                            blocking=True, timeout=0.2)
        if m is None:
            continue
        kind = m.get_type()
        if kind == "LOCAL_POSITION_NED":
            pos, start_ms = m, start_ms or m.time_boot_ms
        elif kind == "ATTITUDE":
            att = m
        elif kind == "MISSION_ITEM_REACHED":
            reached[m.seq] = (pos.x, pos.y, pos.z, att.yaw, (pos.time_boot_ms - start_ms) / 1000.0)
        elif m.get_srcComponent() == 1:
            armed = bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    wall_s = time.monotonic() - t0
    assert not armed and sorted(reached) == [1, 2, 3, 4, 5], reached
    # positions from 10 Hz telemetry: the hold time runs inside the acceptance radius (item 3:
    # 1 m for 1 s); after 2 and 3 s holds the vehicle has settled; LAND: on the ground there
    for seq, (n, e, d), tol in ((2, (20, 0, -10), 0.3), (3, (20, 15, -12), 1.0), (4, (0, 15, -12), 0.3)):
        assert math.dist(reached[seq][:3], (n, e, d)) < tol, (seq, reached[seq])
    assert abs(reached[2][3]) < math.radians(3)               # north, along the first leg
    assert abs(reached[3][3] - math.pi / 2) < math.radians(3)  # east, along the second
    assert -reached[1][2] > 9.4 and abs(reached[5][2]) < 0.2 and math.dist(reached[5][:2], (0, 15)) < 0.5
    flight_s = reached[5][4]
    print(f"\nmission flight: {flight_s:.1f} s simulated in {wall_s:.1f} s wall at speed-up {SPEEDUP}; "
          f"reached at (s): " + ", ".join(f"{s}: {r[4]:.1f}" for s, r in sorted(reached.items())))


PLAN = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "geoFence": {"circles": [], "polygons": [], "version": 2}, "rallyPoints": {"points": [], "version": 2},
        "mission": {"cruiseSpeed": 15, "firmwareType": 3, "hoverSpeed": 5, "vehicleType": 2, "version": 2,
                    "plannedHomePosition": list(HOME), "items": [
                        {"type": "SimpleItem", "command": 22, "frame": 3, "autoContinue": True,
                         "doJumpId": 1, "params": [0, 0, 0, None, HOME[0], HOME[1], 8]},
                        {"type": "SimpleItem", "command": 178, "frame": 2, "autoContinue": True,
                         "doJumpId": 2, "params": [1, 4, -1, 0, 0, 0, 0]},
                        {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
                         "doJumpId": 3, "params": [1, 0, 0, 90, *latlon(15, 5), 8]},
                        {"type": "SimpleItem", "command": 115, "frame": 2, "autoContinue": True,
                         "doJumpId": 4, "params": [180, 0, 1, 0, 0, 0, 0]},
                        {"type": "SimpleItem", "command": 20, "frame": 2, "autoContinue": True,
                         "doJumpId": 5, "params": [0, 0, 0, 0, 0, 0, 0]}]}}
WPL = "QGC WPL 110\n" + "".join("\t".join(str(v) for v in row) + "\n" for row in [
    (0, 1, 0, 16, 0, 0, 0, 0, *HOME, 1),
    (1, 0, 3, 22, 0, 0, 0, 0, 0, 0, 6, 1),
    (2, 0, 3, 16, 0, 0, 0, 0, *latlon(0, 12), 6, 1),
    (3, 0, 3, 112, 2, 0, 0, 0, 0, 0, 0, 1),
    (4, 0, 3, 19, 2, 0, 0, 0, *latlon(10, 10), 7, 1),
    (5, 0, 3, 21, 0, 0, 0, 0, 0, 0, 0, 1)])


@pytest.mark.parametrize("name, text, last, where", [
    ("m.plan", json.dumps(PLAN), 5, (0.0, 0.0)),     # ends with RTL: home
    ("m.txt", WPL, 5, (10.0, 10.0)),                 # ends with LAND at the loiter point
], ids=["qgc-plan", "wpl-110"])
def test_ground_tools_mission_flies_a_file(vp, tmp_path, name, text, last, where):
    path = tmp_path / name
    path.write_text(text)
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "ground_tools.mission", str(path), "--connect", vp.api_url,
                           "--timeout", "10", "--timeout-flight", str(timeout(60))],
                          capture_output=True, text=True, timeout=timeout(90))
    wall_s = time.monotonic() - t0
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    assert f"uploaded {last} items (plus home)" in lines
    assert [f"reached item {s} of {last}" for s in range(1, last + 1)] == [
        line for line in lines if line.startswith("reached item")]
    assert lines[-1] == "landed and disarmed"
    pos = latest(vp.conn, "LOCAL_POSITION_NED")
    assert math.dist((pos.x, pos.y), where) < 1.0 and abs(pos.z) < 0.2
    print(f"\n{name}: uploaded and flown by ground_tools.mission in {wall_s:.1f} s wall")


def test_ground_tools_mission_names_a_bad_file(tmp_path):
    bad = tmp_path / "bad.plan"
    bad.write_text('{"mission": {"items": [{"type": "ComplexItem"}]}}')
    proc = subprocess.run([sys.executable, "-m", "ground_tools.mission", str(bad), "--timeout", "1"],
                          capture_output=True, text=True, timeout=timeout(30))
    assert proc.returncode == 2 and proc.stderr.startswith(f"error: {bad}: item 0 is a 'ComplexItem'")


@pytest.mark.parametrize("legacy", [False, True], ids=["MISSION_ITEM_INT", "MISSION_ITEM"])
def test_the_upload_handshake_asks_with_mission_request_and_takes_either_item(vp, legacy):
    """As ArduPilot: MISSION_REQUEST for every item; QGC/MAVSDK/MAVProxy answer with
    MISSION_ITEM_INT, DroneKit with MISSION_ITEM (float degrees)."""
    conn = vp.conn
    items = [item_int(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, 0), *HOME[:2], HOME[2]),
             item_int(1, REL, M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, NAN), 0, 0, 10),
             item_int(2, REL, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, 0), *latlon(20, 5), 12)]
    conn.mav.mission_count_send(1, 1, len(items), 0)
    asked = []
    while True:
        m = recv(conn, ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], 10)
        if m.get_type() == "MISSION_ACK":
            break
        asked.append((m.get_type(), m.seq))
        it = items[m.seq]
        if legacy:
            conn.mav.mission_item_send(1, 1, it.seq, it.frame, it.command, 0, 1, it.param1, it.param2,
                                       it.param3, it.param4, it.x * 1e-7, it.y * 1e-7, it.z)
        else:
            conn.mav.send(it)
    # a request may be repeated (its timeout is in simulated time, here 10x faster than the
    # wall clock of a loaded machine); each is a MISSION_REQUEST, item by item
    assert {kind for kind, _ in asked} == {"MISSION_REQUEST"} and m.type == M.MAV_MISSION_ACCEPTED
    assert [seq for i, (_, seq) in enumerate(asked) if i == 0 or asked[i - 1][1] != seq] == [0, 1, 2]
    got = download(conn)
    assert abs(got[2].x - items[2].x) <= (20 if legacy else 0) and got[2].z == 12


def test_guided_mission_items_and_roi_over_the_wire(vp):
    """MISSION_ITEM current 2 (go to), current 3 (altitude), DO_SET_ROI: what DroneKit sends."""
    conn = vp.conn
    for cmd, params in ((M.MAV_CMD_DO_SET_MODE, (1, 4)), (M.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
                        (M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 6))):
        conn.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0] * 7)[:7])
        assert recv(conn, "COMMAND_ACK", 5, lambda a, c=cmd: a.command == c).result == 0
    recv(conn, "GLOBAL_POSITION_INT", 30, lambda p: p.relative_alt > 5500)
    lat, lon = latlon(25, -10)
    conn.mav.mission_item_send(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 2, 0,
                               0, 0, 0, 0, lat, lon, 9)
    assert recv(conn, "MISSION_ACK", 5).type == M.MAV_MISSION_ACCEPTED
    lat32, lon32 = (float(np.float32(v)) * 1e7 for v in (lat, lon))  # MISSION_ITEM carries float32
    pos = recv(conn, "GLOBAL_POSITION_INT", 40,
               lambda p: abs(p.lat - lat32) < 10 and abs(p.lon - lon32) < 10
               and abs(p.relative_alt - 9000) < 300)
    conn.mav.mission_item_send(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 3, 0,
                               0, 0, 0, 0, 0, 0, 14)
    assert recv(conn, "MISSION_ACK", 5).type == M.MAV_MISSION_ACCEPTED
    recv(conn, "GLOBAL_POSITION_INT", 30, lambda p: abs(p.relative_alt - 14000) < 300
         and abs(p.lat - pos.lat) < 30)
    roi_lat, roi_lon = latlon(25, 30)  # due east of the vehicle
    conn.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_ROI, 0, 0, 0, 0, 0, roi_lat, roi_lon, 0)
    assert recv(conn, "COMMAND_ACK", 5, lambda a: a.command == M.MAV_CMD_DO_SET_ROI).result == 0
    att = recv(conn, "ATTITUDE", 20, lambda a: abs(a.yaw - math.pi / 2) < math.radians(2))
    assert abs(att.yaw - math.pi / 2) < math.radians(2)
