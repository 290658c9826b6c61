"""DroneKit-Python (the maintained fork, ``dronekit2``) flies the vehicle as its examples do:
connect and wait until armable, arm, take off, go to a point, fly a mission, override RC
channels, reboot. Real process, real client, 127.0.0.1, bounded waits."""

from __future__ import annotations

import math
import time

import pytest

from tests.integration.conftest import SPEEDUP, free_udp_port, timeout

dronekit = pytest.importorskip("dronekit", reason="the dronekit2 package is not installed")
from dronekit import Command, LocationGlobalRelative, VehicleMode  # noqa: E402
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
EARTH_R_M = 6378137.0


def wait_for(cond, seconds: float, what: str):
    """Poll ``cond`` (wall time, scaled) until true; fail naming ``what``."""
    end = time.monotonic() + timeout(seconds)
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def drone(vehicle):
    """A vehicle process and a DroneKit connection to it (closed at the end)."""
    made = []

    def connect(*args: str):
        port = free_udp_port()
        proc = vehicle("--link", f"udpout:127.0.0.1:{port}", "--speedup", str(SPEEDUP), *args)
        v = dronekit.connect(f"udpin:127.0.0.1:{port}", wait_ready=True, timeout=timeout(30),
                             heartbeat_timeout=timeout(30))
        made.append(v)
        return v, proc
    yield connect
    for v in made:
        v.close()


def offset(loc, north_m: float, east_m: float, alt_m: float) -> LocationGlobalRelative:
    lat = loc.lat + math.degrees(north_m / EARTH_R_M)
    lon = loc.lon + math.degrees(east_m / (EARTH_R_M * math.cos(math.radians(loc.lat))))
    return LocationGlobalRelative(lat, lon, alt_m)


def distance_m(a, b) -> float:
    dn = math.radians(b.lat - a.lat) * EARTH_R_M
    de = math.radians(b.lon - a.lon) * EARTH_R_M * math.cos(math.radians(a.lat))
    return math.hypot(dn, de)


def take_off(v, alt_m: float) -> None:
    wait_for(lambda: v.is_armable, 20, "is_armable (EKF_STATUS_REPORT, a GPS fix)")
    v.mode = VehicleMode("GUIDED")
    wait_for(lambda: v.mode.name == "GUIDED", 10, "GUIDED")
    v.armed = True
    wait_for(lambda: v.armed, 10, "armed")
    v.simple_takeoff(alt_m)
    wait_for(lambda: v.location.global_relative_frame.alt >= alt_m * 0.95, 30, "the takeoff altitude")


def test_armable_takeoff_and_simple_goto(drone):
    v, _ = drone()
    assert v.ekf_ok and v.gps_0.fix_type == 3 and v.is_armable
    assert v.home_location is None or abs(v.home_location.lat + 35.363261) < 1e-5
    take_off(v, 10.0)
    home = v.location.global_frame
    target = offset(home, 30.0, -20.0, 15.0)
    v.simple_goto(target)  # MISSION_ITEM with current = 2: a GUIDED go-to
    here = wait_for(lambda: (distance_m(v.location.global_relative_frame, target) < 1.0
                             and abs(v.location.global_relative_frame.alt - 15.0) < 0.5
                             and v.location.global_relative_frame), 40, "the go-to target")
    assert here.alt == pytest.approx(15.0, abs=0.5)
    v.mode = VehicleMode("RTL")
    wait_for(lambda: not v.armed, 90, "RTL to land and disarm")
    assert distance_m(v.location.global_frame, home) < 1.0


def test_a_mission_uploads_downloads_and_flies(drone):
    v, _ = drone()
    cmds = v.commands
    cmds.download()
    cmds.wait_ready(timeout=timeout(20))
    home = v.location.global_frame
    cmds.clear()
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    cmds.add(Command(0, 0, 0, rel, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0, 8))
    points = [(20.0, 0.0, 8.0), (20.0, 15.0, 10.0), (0.0, 15.0, 10.0)]
    for n, e, a in points:
        p = offset(home, n, e, a)
        cmds.add(Command(0, 0, 0, rel, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, 0, 0, p.lat, p.lon, a))
    cmds.add(Command(0, 0, 0, rel, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0, 0))
    cmds.upload(timeout=timeout(20))  # MISSION_COUNT, then MISSION_REQUEST -> MISSION_ITEM
    cmds.download()
    cmds.wait_ready(timeout=timeout(20))
    assert [c.command for c in cmds] == [M.MAV_CMD_NAV_TAKEOFF] + [M.MAV_CMD_NAV_WAYPOINT] * 3 + \
        [M.MAV_CMD_NAV_RETURN_TO_LAUNCH]
    assert cmds[2].x == pytest.approx(offset(home, 20.0, 15.0, 10.0).lat, abs=5e-6)  # float32 degrees
    wait_for(lambda: v.is_armable, 20, "is_armable")
    v.mode = VehicleMode("GUIDED")
    v.armed = True
    wait_for(lambda: v.armed, 10, "armed")
    v.simple_takeoff(8.0)  # DroneKit's mission_basic takes off in GUIDED, then switches to AUTO
    wait_for(lambda: v.location.global_relative_frame.alt >= 7.5, 30, "the takeoff")
    cmds.next = 0
    v.mode = VehicleMode("AUTO")
    seen = set()

    def progress():
        seen.add(cmds.next)
        return not v.armed
    wait_for(progress, 120, "the mission to end with RTL and a landing")
    assert {2, 3, 4, 5} <= seen, seen
    assert distance_m(v.location.global_frame, home) < 1.0


def test_channel_overrides_are_read_back(drone):
    v, _ = drone()
    wait_for(lambda: v.channels["3"] is not None, 10, "RC_CHANNELS")
    assert (v.channels["1"], v.channels["3"]) == (1500, 1000)  # no radio: SITL's resting pulses
    v.channels.overrides = {"1": 1600, "2": 1400, "5": 1900}
    wait_for(lambda: (v.channels["1"], v.channels["2"], v.channels["5"]) == (1600, 1400, 1900), 10,
             "the overrides in RC_CHANNELS")
    v.channels.overrides = {}  # DroneKit releases them (0)
    wait_for(lambda: (v.channels["1"], v.channels["5"]) == (1500, 1500), 10, "the release")


def test_reboot_silences_the_heartbeat_and_reloads_stored_parameters(drone):
    v, _ = drone()
    v.parameters["RTL_ALT"] = 2500  # PARAM_SET: stored
    wait_for(lambda: v.parameters["RTL_ALT"] == 2500, 10, "RTL_ALT stored")
    last = []
    v.add_message_listener("HEARTBEAT", lambda _v, _name, m: last.append(time.monotonic()))
    texts = []
    v.add_message_listener("STATUSTEXT", lambda _v, _name, m: texts.append(m.text))
    wait_for(lambda: last, 10, "a heartbeat")
    v.reboot()
    wait_for(lambda: any("Rebooted" in t for t in texts), 20, "the reboot")
    gaps = [b - a for a, b in zip(last, last[1:])]
    assert max(gaps) > 1.5 / SPEEDUP  # the heartbeat paused (2 simulated seconds)
    wait_for(lambda: len(last) >= 2 and time.monotonic() - last[-1] < 1.0, 10, "heartbeats again")
    v.parameters["RTL_ALT"]  # noqa: B018 - read back after the reboot
    wait_for(lambda: v.parameters["RTL_ALT"] == 2500, 10, "RTL_ALT after the reboot")


def test_guided_nogps_attitude_targets_as_the_set_attitude_target_example_sends_them(drone):
    """The set_attitude_target example's messages: GUIDED_NOGPS, thrust 0.7 climbs, 0.5 holds,
    a pitch of -5° flies forward (type_mask 0b100, the yaw rate ignored)."""
    v, _ = drone()
    wait_for(lambda: v.is_armable, 20, "is_armable")
    v.mode = VehicleMode("GUIDED_NOGPS")
    wait_for(lambda: v.mode.name == "GUIDED_NOGPS", 10, "GUIDED_NOGPS")
    v.armed = True
    wait_for(lambda: v.armed, 10, "armed")

    def send(pitch_deg: float, thrust: float) -> None:
        half = math.radians(pitch_deg) / 2
        v.send_mavlink(v.message_factory.set_attitude_target_encode(
            0, 1, 1, 0b00000100, [math.cos(half), 0.0, math.sin(half), 0.0], 0, 0, 0, thrust))

    def hold(pitch_deg: float, thrust: float, cond, seconds: float, what: str):
        end = time.monotonic() + timeout(seconds)
        while time.monotonic() < end:
            send(pitch_deg, thrust)
            if cond():
                return
            time.sleep(0.1 / SPEEDUP)
        raise AssertionError(f"timed out waiting for {what}")

    hold(0.0, 0.7, lambda: v.location.global_relative_frame.alt > 2.4, 20, "the climb to 2.4 m")
    north0 = v.location.local_frame.north or 0.0
    hold(-5.0, 0.5, lambda: (v.location.local_frame.north or 0.0) > north0 + 2.0, 20,
         "2 m forward at -5° pitch")
    assert abs(math.degrees(v.attitude.pitch) + 5.0) < 1.0
    assert v.location.global_relative_frame.alt > 2.0
