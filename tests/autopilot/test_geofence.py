"""The fence and the rally points: their uploads, the zones' geometry, breaches and their
actions, arming and GUIDED targets against the fence, and RTL to the nearest rally point."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot import geofence
from mavhexa.core.autopilot.geofence import Zone, inside_polygon
from mavhexa.core.autopilot.missions import MissionItem
from mavhexa.core.autopilot.modes import Mode
from tests.autopilot.test_missions import download, fields, item, send_upload

M = mavlink
FENCE, RALLY = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY
POLY_IN, POLY_OUT = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_IN, CIRCLE_OUT = M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
SQUARE = ((-20.0, -20.0), (-20.0, 20.0), (20.0, 20.0), (20.0, -20.0))  # NE, m: 40 m about home


def fence_items(ap, *zones):
    """Fence items, numbered: ("poly", inclusion, vertices) or ("circle", inclusion, centre, r)."""
    out = []
    for z in zones:
        if z[0] == "poly":
            command = POLY_IN if z[1] else POLY_OUT
            out += [(command, (len(z[2]), 0, 0, 0), v) for v in z[2]]
        else:
            out.append((CIRCLE_IN if z[1] else CIRCLE_OUT, (z[3], 0, 0, 0), z[2]))
    return [item(ap, i, c, p, ne, frame=M.MAV_FRAME_GLOBAL_INT, mission_type=FENCE)
            for i, (c, p, ne) in enumerate(out)]


def rally_item(ap, seq, north_east, alt_m):
    return item(ap, seq, M.MAV_CMD_NAV_RALLY_POINT, (0, 0, 0, 0), north_east, alt_m, mission_type=RALLY)


def velocity(gcs, vn, ve, vd=0.0):
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111000111,
                                                         0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0))


def fly_until(gcs, seconds, until, push=None):
    """Run, repeating ``push`` (a GUIDED command) every 0.5 s, until ``until(ap)``."""
    for _ in range(int(seconds / 0.5)):
        if push is not None and gcs.ap.modes.mode == Mode.GUIDED:
            push()
        gcs.run(0.5)
        if until(gcs.ap):
            return True
    return False


# --------------------------------------------------------------------------- geometry


def test_fence_names_are_ardupilots():
    assert geofence.fence_names(geofence.POLYGON) == "Polygon fence"
    assert geofence.fence_names(geofence.ALT_MAX | geofence.POLYGON) == "Max Alt and Polygon fences"
    assert geofence.fence_names(15) == "Max Alt, Circle, Polygon and Min Alt fences"


def test_inside_polygon_and_signed_distances():
    assert inside_polygon((0.0, 0.0), SQUARE) and not inside_polygon((25.0, 0.0), SQUARE)
    concave = ((0.0, 0.0), (0.0, 30.0), (30.0, 30.0), (30.0, 20.0), (10.0, 20.0), (10.0, 0.0))
    assert inside_polygon((5.0, 5.0), concave) and not inside_polygon((20.0, 5.0), concave)
    square = Zone(True, SQUARE)
    assert square.outside_m((0.0, 0.0)) == pytest.approx(-20.0)
    assert square.outside_m((30.0, 0.0)) == pytest.approx(10.0)
    assert square.outside_m((30.0, 30.0)) == pytest.approx(10.0 * math.sqrt(2.0))
    circle = Zone(False, centre=(10.0, 0.0), radius_m=5.0)
    assert circle.outside_m((10.0, 3.0)) == pytest.approx(-2.0)


def _items(*spec):
    return [MissionItem(i, M.MAV_FRAME_GLOBAL_INT, c, 1, p1, 0, 0, 0, 1, 1, 0.0) for i, (c, p1) in enumerate(spec)]


def test_item_and_sequence_checks():
    assert geofence.item_error(_items((CIRCLE_IN, 0.0))[0])[0] == M.MAV_MISSION_INVALID_PARAM1
    assert geofence.item_error(_items((CIRCLE_OUT, -3.0))[0])[0] == M.MAV_MISSION_INVALID_PARAM1
    assert geofence.item_error(_items((CIRCLE_IN, math.nan))[0])[0] == M.MAV_MISSION_INVALID_PARAM1
    assert geofence.item_error(_items((POLY_IN, 2.0))[0])[0] == M.MAV_MISSION_INVALID_PARAM1
    assert geofence.item_error(_items((POLY_IN, 3.5))[0])[0] == M.MAV_MISSION_INVALID_PARAM1
    assert geofence.item_error(_items((M.MAV_CMD_NAV_WAYPOINT, 0.0))[0])[0] == M.MAV_MISSION_UNSUPPORTED
    assert geofence.item_error(_items((CIRCLE_IN, 10.0))[0]) is None
    assert geofence.sequence_error(_items((POLY_IN, 3), (POLY_IN, 3), (POLY_IN, 3), (CIRCLE_IN, 5))) is None
    assert "3 vertices" in geofence.sequence_error(_items((POLY_IN, 3), (POLY_IN, 3), (CIRCLE_IN, 5)))
    assert geofence.sequence_error(_items((POLY_IN, 3), (POLY_IN, 3), (POLY_OUT, 3)))
    assert geofence.sequence_error(_items((POLY_IN, 3), (POLY_IN, 3)))
    assert "return point" in geofence.sequence_error(_items((geofence.RETURN_POINT, 0), (geofence.RETURN_POINT, 0)))


# --------------------------------------------------------------------------- the protocol


def test_fence_upload_and_download(ap, gcs):
    items = fence_items(ap, ("poly", True, SQUARE), ("circle", False, (10.0, 10.0), 4.0))
    ack, requests = send_upload(gcs, items, mission_type=FENCE)
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, FENCE)
    assert requests == [("MISSION_REQUEST", s) for s in range(5)]  # no home item
    assert "Fence received: 5 items" in gcs.texts()
    assert [fields(m) for m in download(gcs, mission_type=FENCE)] == [fields(m) for m in items]
    zones = ap.geofence.zones
    assert [z.inclusion for z in zones] == [True, False]
    assert sum(zones[0].vertices, ()) == pytest.approx(sum(SQUARE, ()), abs=0.01)
    assert zones[1].centre == pytest.approx((10.0, 10.0), abs=0.01) and zones[1].radius_m == 4.0
    assert len(download(gcs)) == 1  # the mission is untouched


@pytest.mark.parametrize("bad, result, text", [
    (("circle", True, (0.0, 0.0), 0.0), M.MAV_MISSION_INVALID_PARAM1, "Fence item 0 refused: circle radius 0 m"),
    (("circle", False, (0.0, 0.0), -5.0), M.MAV_MISSION_INVALID_PARAM1, "Fence item 0 refused: circle radius -5"),
])
def test_a_bad_fence_item_is_refused_and_the_old_fence_stays(ap, gcs, bad, result, text):
    assert send_upload(gcs, fence_items(ap, ("poly", True, SQUARE)), mission_type=FENCE)[0].type == 0
    ack, _ = send_upload(gcs, fence_items(ap, bad), mission_type=FENCE)
    assert (ack.type, ack.mission_type) == (result, FENCE)
    assert any(t.startswith(text) for t in gcs.texts())
    assert len(download(gcs, mission_type=FENCE)) == 4 and len(ap.geofence.zones) == 1


def test_a_polygon_short_of_its_vertices_is_refused(ap, gcs):
    items = fence_items(ap, ("poly", True, SQUARE))[:3]  # says 4, sends 3
    ack, _ = send_upload(gcs, items, mission_type=FENCE)
    assert ack.type == M.MAV_MISSION_ERROR
    assert any(t.startswith("Fence refused: polygon at item 0: expected 4 vertices") for t in gcs.texts())
    assert ap.geofence.zones == ()


def test_rally_upload_download_and_refusals(ap, gcs):
    items = [rally_item(ap, 0, (40.0, 0.0), 12.0), rally_item(ap, 1, (0.0, -60.0), 20.0)]
    ack, _ = send_upload(gcs, items, mission_type=RALLY)
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, RALLY)
    assert [fields(m) for m in download(gcs, mission_type=RALLY)] == [fields(m) for m in items]
    assert sum(ap.missions.rally_points_ned_m(), ()) == pytest.approx((40.0, 0.0, -12.0, 0.0, -60.0, -20.0), abs=0.01)
    bad = item(ap, 0, M.MAV_CMD_NAV_WAYPOINT, north_east=(1.0, 1.0), alt=5.0, mission_type=RALLY)
    ack, _ = send_upload(gcs, [bad], mission_type=RALLY)
    assert ack.type == M.MAV_MISSION_UNSUPPORTED
    assert any(t.startswith("Rally item 0 refused: command NAV_WAYPOINT") for t in gcs.texts())
    local = item(ap, 0, M.MAV_CMD_NAV_RALLY_POINT, frame=M.MAV_FRAME_LOCAL_NED, mission_type=RALLY)
    assert send_upload(gcs, [local], mission_type=RALLY)[0].type == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert len(ap.missions.rally_points_ned_m()) == 2


def test_clear_all_types_clears_the_three_lists(ap, gcs):
    send_upload(gcs, fence_items(ap, ("circle", True, (0.0, 0.0), 50.0)), mission_type=FENCE)
    send_upload(gcs, [rally_item(ap, 0, (40.0, 0.0), 12.0)], mission_type=RALLY)
    [ack] = [m for m in gcs.send(gcs.tx.mission_clear_all_encode(1, 1, M.MAV_MISSION_TYPE_ALL))
             if m.get_type() == "MISSION_ACK"]
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert ap.geofence.zones == () and ap.missions.rally_points_ned_m() == ()


def test_a_fence_upload_beside_a_mission_upload(ap, gcs):
    """Each list has its own upload: a fence can be sent while a mission upload waits."""
    replies = gcs.send(gcs.tx.mission_count_encode(1, 1, 3, 0))
    assert replies[0].get_type() == "MISSION_REQUEST" and replies[0].mission_type == 0
    ack, _ = send_upload(gcs, fence_items(ap, ("circle", True, (0.0, 0.0), 50.0)), mission_type=FENCE)
    assert ack.type == M.MAV_MISSION_ACCEPTED and ap.missions.uploading


# --------------------------------------------------------------------------- the fence in flight


def test_leaving_an_inclusion_polygon_is_a_breach_and_rtl_brings_it_back(ap, gcs):
    send_upload(gcs, fence_items(ap, ("poly", True, SQUARE)), mission_type=FENCE)
    gcs.set_params(FENCE_ENABLE=1, FENCE_TYPE=4)
    gcs.guided_takeoff(10.0)
    assert fly_until(gcs, 20.0, lambda ap: ap.modes.mode == Mode.RTL, lambda: velocity(gcs, 4.0, 0.0))
    assert -ap.position_ned_m()[0] < -19.0  # left through the north edge
    assert "Polygon fence breached" in gcs.texts()
    gcs.run(1.1)
    status = gcs.last("FENCE_STATUS")
    assert status.breach_type == M.FENCE_BREACH_BOUNDARY and status.breach_count == 1
    health = gcs.last("SYS_STATUS").onboard_control_sensors_health
    gcs.run(90.0, until=lambda ap: not ap.modes.armed)
    assert not ap.modes.armed and math.hypot(*ap.position_ned_m()[:2]) < 1.5
    assert gcs.last("FENCE_STATUS").breach_status == 0 and not health & M.MAV_SYS_STATUS_GEOFENCE


def test_an_exclusion_circle_and_the_home_circle(ap, gcs):
    send_upload(gcs, fence_items(ap, ("circle", False, (15.0, 0.0), 5.0)), mission_type=FENCE)
    gcs.set_params(FENCE_ENABLE=1, FENCE_TYPE=4 | 2, FENCE_RADIUS=30, FENCE_ACTION=4)  # BRAKE
    gcs.guided_takeoff(5.0)
    assert fly_until(gcs, 20.0, lambda ap: ap.modes.mode == Mode.BRAKE, lambda: velocity(gcs, 3.0, 0.0))
    assert 9.5 < ap.position_ned_m()[0] < 11.0 and "Polygon fence breached" in gcs.texts()
    gcs.run(3.0)
    gcs.command(M.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)
    assert fly_until(gcs, 30.0, lambda ap: ap.modes.mode == Mode.BRAKE, lambda: velocity(gcs, 0.0, -3.0))
    assert math.hypot(*ap.position_ned_m()[:2]) == pytest.approx(30.0, abs=1.0)
    assert "Circle fence breached" in gcs.texts()


def test_report_only_and_the_backup_ceiling(ap, gcs):
    """FENCE_ACTION 0 says so and flies on; 20 m past the breach the ceiling breaches again."""
    gcs.set_params(FENCE_ENABLE=1, FENCE_TYPE=1, FENCE_ALT_MAX=12, FENCE_ACTION=0, RTL_ALT=800)
    gcs.guided_takeoff(10.0)
    fly_until(gcs, 30.0, lambda ap: -ap.position_ned_m()[2] > 34.0, lambda: velocity(gcs, 0.0, 0.0, -3.0))
    assert gcs.ap.modes.mode == Mode.GUIDED
    assert gcs.texts().count("Max Alt fence breached") == 2  # at 12 m, and again 20 m higher
    assert ap.geofence.count == 2


def test_beyond_the_give_up_distance_the_action_is_land(ap, gcs):
    gcs.set_params(FENCE_TYPE=2, FENCE_RADIUS=30)
    gcs.guided_takeoff(5.0)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                         140, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(60.0, until=lambda ap: ap.position_ned_m()[0] > 139.0)
    assert gcs.command(M.MAV_CMD_DO_FENCE_ENABLE, 1).result == M.MAV_RESULT_ACCEPTED
    gcs.run(0.1)
    assert ap.modes.mode == Mode.LAND
    assert "Circle fence breached" in gcs.texts() and ap.geofence.count == 1


def test_arming_and_guided_targets_against_the_fence(ap, gcs):
    far = [(v[0] + 100.0, v[1]) for v in SQUARE]  # an inclusion square 100 m north: home is outside
    send_upload(gcs, fence_items(ap, ("poly", True, far)), mission_type=FENCE)
    gcs.set_params(FENCE_ENABLE=1, FENCE_TYPE=4)
    gcs.command(M.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED)
    ack = gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result != M.MAV_RESULT_ACCEPTED
    assert any("Vehicle breaching Polygon fence" in t for t in gcs.texts())
    send_upload(gcs, fence_items(ap, ("poly", True, SQUARE)), mission_type=FENCE)
    gcs.guided_takeoff(5.0)
    ack = gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, *_latlon(ap, (60.0, 0.0)), 5.0)
    assert ack.result == M.MAV_RESULT_DENIED
    assert any("outside the fence" in t for t in gcs.texts())
    ack = gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, *_latlon(ap, (10.0, 0.0)), 5.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED


def _latlon(ap, ne):
    from mavhexa.core.frames import geodetic_from_ned
    lat, lon, _ = geodetic_from_ned((ne[0], ne[1], 0.0), ap.origin)
    return lat, lon


def test_do_fence_enable(ap, gcs):
    assert gcs.command(M.MAV_CMD_DO_FENCE_ENABLE, 1).result == M.MAV_RESULT_ACCEPTED
    assert ap.tree.settings.failsafe.fence_enable == 1 and ap.geofence.enabled == 7
    assert gcs.command(M.MAV_CMD_DO_FENCE_ENABLE, 2).result == M.MAV_RESULT_ACCEPTED
    gcs.set_params(FENCE_TYPE=15)
    assert ap.geofence.enabled == 7  # the floor is off
    assert gcs.command(M.MAV_CMD_DO_FENCE_ENABLE, 0).result == M.MAV_RESULT_ACCEPTED
    assert ap.geofence.enabled == 0
    assert gcs.command(M.MAV_CMD_DO_FENCE_ENABLE, 3).result == M.MAV_RESULT_DENIED


# --------------------------------------------------------------------------- rally points


def rtl_from(gcs, ne, alt_m=10.0):
    """Take off, fly to ``ne`` (m) at ``alt_m``, RTL; the peak altitude and where it landed."""
    gcs.guided_takeoff(alt_m)
    gcs.send(gcs.tx.set_position_target_local_ned_encode(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                         ne[0], ne[1], -alt_m, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.run(60.0, until=lambda ap: math.dist(ap.position_ned_m()[:2], ne) < 0.5)
    assert gcs.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
    peak = 0.0
    for _ in range(240):
        gcs.run(0.5)
        peak = max(peak, -gcs.ap.position_ned_m()[2])
        if not gcs.ap.modes.armed:
            break
    assert not gcs.ap.modes.armed
    return peak, gcs.ap.position_ned_m()[:2]


def test_rtl_lands_at_the_nearest_rally_point_at_its_altitude(ap, gcs):
    items = [rally_item(ap, 0, (60.0, 0.0), 25.0), rally_item(ap, 1, (-80.0, 0.0), 12.0)]
    send_upload(gcs, items, mission_type=RALLY)
    peak, landed = rtl_from(gcs, (50.0, 0.0))
    assert math.dist(landed, (60.0, 0.0)) < 1.5
    assert peak == pytest.approx(25.0, abs=0.5)  # the rally point's altitude, above RTL_ALT


def test_rtl_goes_home_when_home_is_nearer_or_the_rally_point_too_far(ap, gcs):
    send_upload(gcs, [rally_item(ap, 0, (60.0, 0.0), 12.0)], mission_type=RALLY)
    assert ap.rtl_destination((20.0, 0.0, -10.0)) == ap.home_ned_m  # home nearer (RALLY_INCL_HOME 1)
    assert ap.rtl_destination((50.0, 0.0, -10.0)) == pytest.approx((60.0, 0.0, -12.0), abs=0.01)
    gcs.set_params(RALLY_INCL_HOME=0)
    assert ap.rtl_destination((20.0, 0.0, -10.0)) == pytest.approx((60.0, 0.0, -12.0), abs=0.01)
    gcs.set_params(RALLY_LIMIT_KM=0.05)
    assert ap.rtl_destination((0.0, 0.0, -10.0)) == ap.home_ned_m  # 60 m is beyond 50 m
    gcs.set_params(RALLY_LIMIT_KM=0)
    assert ap.rtl_destination((0.0, 0.0, -10.0)) == pytest.approx((60.0, 0.0, -12.0), abs=0.01)
    send_upload(gcs, fence_items(ap, ("circle", True, (0.0, 0.0), 40.0)), mission_type=FENCE)
    gcs.set_params(FENCE_ENABLE=1)
    assert ap.rtl_destination((0.0, 0.0, -10.0)) == ap.home_ned_m  # outside the fence: not valid
    peak, landed = rtl_from(gcs, (20.0, 0.0))
    assert math.hypot(*landed) < 1.5


def test_a_mission_item_enables_the_fence(ap, gcs):
    from tests.autopilot.test_missions import home
    items = [home(ap), item(ap, 1, M.MAV_CMD_NAV_TAKEOFF, alt=5.0),
             item(ap, 2, M.MAV_CMD_DO_FENCE_ENABLE, (1, 0, 0, 0), frame=M.MAV_FRAME_MISSION),
             item(ap, 3, M.MAV_CMD_NAV_LAND)]
    assert send_upload(gcs, items)[0].type == M.MAV_MISSION_ACCEPTED
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, 1, Mode.GUIDED).result == 0
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert gcs.command(M.MAV_CMD_MISSION_START).result == 0
    gcs.run(60.0, until=lambda ap: not ap.modes.armed)
    assert not ap.modes.armed and ap.tree.settings.failsafe.fence_enable == 1
    bad = items[:2] + [item(ap, 2, M.MAV_CMD_DO_FENCE_ENABLE, (5, 0, 0, 0), frame=M.MAV_FRAME_MISSION)]
    assert send_upload(gcs, bad)[0].type == M.MAV_MISSION_INVALID_PARAM1


def test_inclusion_zones_intersect_unless_fence_options_says_union(ap, gcs):
    """Two inclusion circles, home in one only: breaching with the intersection (ArduPilot's
    default), not with the union (FENCE_OPTIONS bit 2)."""
    send_upload(gcs, fence_items(ap, ("circle", True, (0.0, 0.0), 30.0), ("circle", True, (100.0, 0.0), 30.0)),
                mission_type=FENCE)
    gcs.set_params(FENCE_ENABLE=1, FENCE_TYPE=4)
    here = (0.0, 0.0, 0.0)
    assert ap.geofence.outside(here, ap.home_ned_m) == {geofence.POLYGON: pytest.approx(70.0, abs=0.1)}
    assert ap.geofence.prearm(here, ap.home_ned_m) == ["Vehicle breaching Polygon fence"]
    gcs.set_params(FENCE_OPTIONS=4)
    assert ap.geofence.outside(here, ap.home_ned_m) == {} and ap.geofence.prearm(here, ap.home_ned_m) == []
    assert ap.geofence.outside((50.0, 0.0, 0.0), ap.home_ned_m) == {geofence.POLYGON: pytest.approx(20.0, abs=0.1)}
