"""The native MAVSDK binding (mavsdk >= 4) flies the vehicle the way its examples do."""

import asyncio
import contextlib
import math

import pytest

from tests.integration.conftest import SPEEDUP, free_udp_port, timeout

mavsdk = pytest.importorskip("mavsdk.asyncio", reason="the mavsdk package (>= 4) is not installed")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402


async def first(gen, cond, seconds):
    """The first item of an async generator that satisfies ``cond``, within ``seconds``."""
    async def scan():
        async for item in gen:
            if cond(item):
                return item
    try:
        return await asyncio.wait_for(scan(), timeout(seconds))
    finally:
        await gen.aclose()


@contextlib.asynccontextmanager
async def connected(vehicle):
    """A vehicle process and MAVSDK (as a ground station, as its examples connect) on it: its
    telemetry, action and offboard plugins, and the system for others."""
    port = free_udp_port()
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        vehicle("--link", f"udpout:127.0.0.1:{port}", "--speedup", str(SPEEDUP))
        system = await sdk.first_autopilot(timeout_s=timeout(15))
        assert system is not None
        yield TelemetryAsync(system), ActionAsync(system), OffboardAsync(system), system


def test_mavsdk_health_arm_takeoff_goto_offboard_land(vehicle):
    async def main():
        async with connected(vehicle) as (tel, action, offboard, _):

            # MAVSDK sets global-position-OK from GPS_RAW_INT and armable from SYS_STATUS, so
            # the first health with a position may predate the first SYS_STATUS it processed
            health = await first(tel.subscribe_health(),
                                 lambda h: h.is_global_position_ok and h.is_home_position_ok
                                 and h.is_armable, 15)
            assert health.is_local_position_ok and health.is_armable
            assert health.is_gyrometer_calibration_ok and health.is_accelerometer_calibration_ok
            home = await tel.home()
            assert home.latitude_deg == pytest.approx(-35.363261, abs=1e-6)

            await action.arm()
            await action.set_takeoff_altitude(5.0)
            await action.takeoff()
            await first(tel.subscribe_in_air(), bool, 15)
            pos = await first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 4.7, 20)
            assert pos.latitude_deg == pytest.approx(home.latitude_deg, abs=1e-6)
            att = await tel.attitude_euler()
            assert abs(att.roll_deg) < 2 and abs(att.pitch_deg) < 2

            # goto: 20 m north at 8 m above home
            north = home.latitude_deg + math.degrees(20.0 / 6378137.0)
            await action.goto_location(north, home.longitude_deg, home.absolute_altitude_m + 8.0, 0.0)
            await first(tel.subscribe_position(),
                        lambda p: abs(p.latitude_deg - north) < 2e-6 and abs(p.relative_altitude_m - 8) < 0.3, 30)

            # offboard (GUIDED for ArduPilot): a NED position with a heading
            await offboard.set_position_ned(PositionNedYaw(0.0, 10.0, -6.0, 90.0))
            await offboard.start()
            for _ in range(int(40 * timeout(1))):
                await offboard.set_position_ned(PositionNedYaw(0.0, 10.0, -6.0, 90.0))
                odo = await tel.position_velocity_ned()
                if math.dist((odo.position.north_m, odo.position.east_m, odo.position.down_m),
                             (0.0, 10.0, -6.0)) < 0.3:
                    break
                await asyncio.sleep(0.05)
            else:
                raise AssertionError("offboard position not reached")
            heading = await tel.attitude_euler()
            assert heading.yaw_deg == pytest.approx(90.0, abs=3.0)
            await offboard.stop()

            await action.land()
            await first(tel.subscribe_in_air(), lambda air: not air, 60)
            await first(tel.subscribe_armed(), lambda armed: not armed, 30)

    asyncio.run(main())


async def offboard_lift_off(tel, action, offboard, send, rest, climb, alt_m: float) -> None:
    """Arm on the ground, start offboard (GUIDED for ArduPilot) with ``rest`` sent, then send
    ``climb`` until the vehicle is ``alt_m`` up: MAVSDK's offboard examples expect to fly."""
    await first(tel.subscribe_health(), lambda h: h.is_armable and h.is_home_position_ok, 15)
    await action.arm()
    await send(rest)
    await offboard.start()
    for _ in range(int(60 * timeout(1))):
        await send(climb)
        if (await tel.position()).relative_altitude_m > alt_m:
            return
        await asyncio.sleep(0.05 / SPEEDUP)
    raise AssertionError("it never lifted off")


async def offboard_land(tel, action, offboard) -> None:
    assert await tel.armed()
    await offboard.stop()
    await action.land()
    await first(tel.subscribe_armed(), lambda armed: not armed, 60)


def test_mavsdk_offboard_velocity_from_the_ground(vehicle):
    """MAVSDK's offboard_velocity_ned: arm, start offboard on the ground, climb by velocity."""
    from mavsdk.asyncio.plugins.offboard import VelocityNedYaw

    async def main():
        async with connected(vehicle) as (tel, action, offboard, _):
            await offboard_lift_off(tel, action, offboard, offboard.set_velocity_ned,
                                    VelocityNedYaw(0.0, 0.0, 0.0, 0.0),
                                    VelocityNedYaw(0.0, 0.0, -2.0, 0.0), 4.0)
            await offboard_land(tel, action, offboard)

    asyncio.run(main())


def test_mavsdk_offboard_attitude_from_the_ground(vehicle):
    """MAVSDK's offboard_attitude: arm, start offboard (GUIDED) on the ground, climb on thrust 0.8
    (ArduCopter reads it as a climb rate), then roll 20° right at thrust 0.5 (hold altitude)."""
    from mavsdk.asyncio.plugins.offboard import Attitude

    async def main():
        async with connected(vehicle) as (tel, action, offboard, _):
            await offboard_lift_off(tel, action, offboard, offboard.set_attitude,
                                    Attitude(0.0, 0.0, 0.0, 0.0), Attitude(0.0, 0.0, 0.0, 0.8), 3.0)
            for _ in range(40):
                await offboard.set_attitude(Attitude(20.0, 0.0, 0.0, 0.5))
                await asyncio.sleep(0.05 / SPEEDUP)
            att = await tel.attitude_euler()
            assert abs(att.roll_deg - 20.0) < 2.0 and abs(att.pitch_deg) < 2.0
            assert (await tel.position()).relative_altitude_m > 2.5
            await offboard_land(tel, action, offboard)

    asyncio.run(main())


def _plan(home, north_m):
    """A QGroundControl plan around ``home`` (lat, lon): take off to 10 m, fly ``north_m`` north,
    RTL; an inclusion polygon 200 m square and an exclusion circle; one rally point 10 m beyond
    the waypoint, which RTL from there takes, as it is nearer than home."""
    def at(n, e):
        return [home[0] + math.degrees(n / 6378137.0),
                home[1] + math.degrees(e / (6378137.0 * math.cos(math.radians(home[0]))))]
    square = [at(n, e) for n, e in ((-100, -100), (-100, 100), (100, 100), (100, -100))]
    wp = at(north_m, 0)
    items = [{"type": "SimpleItem", "command": 22, "frame": 3, "params": [0, 0, 0, None, *at(0, 0), 10],
              "autoContinue": True, "doJumpId": 1},
             {"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, None, *wp, 10],
              "autoContinue": True, "doJumpId": 2},
             {"type": "SimpleItem", "command": 20, "frame": 2, "params": [0, 0, 0, 0, 0, 0, 0],
              "autoContinue": True, "doJumpId": 3}]
    return {"fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
            "mission": {"version": 2, "firmwareType": 3, "vehicleType": 2, "cruiseSpeed": 5,
                        "hoverSpeed": 5, "plannedHomePosition": [*at(0, 0), 584], "items": items},
            "geoFence": {"version": 2, "polygons": [{"inclusion": True, "polygon": square, "version": 1}],
                         "circles": [{"inclusion": False, "version": 1,
                                      "circle": {"center": at(-50, -50), "radius": 10}}]},
            "rallyPoints": {"version": 2, "points": [[*at(north_m + 10, 0), 12]]}}


def test_mavsdk_imports_a_plan_with_fence_and_rally_and_flies_it(vehicle):
    """MAVSDK's mission_import: a QGC plan's mission, fence and rally points uploaded; the
    geofence plugin reads the fence back; the mission's RTL lands at the rally point."""
    import json

    from mavsdk.asyncio.plugins.geofence import GeofenceAsync
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.param import ParamAsync

    async def main():
        async with connected(vehicle) as (tel, action, _, system):
            raw, fence, param = MissionRawAsync(system), GeofenceAsync(system), ParamAsync(system)
            home = await first(tel.subscribe_home(), lambda h: math.isfinite(h.latitude_deg), 15)
            plan = await raw.import_qgroundcontrol_mission_from_string(
                json.dumps(_plan((home.latitude_deg, home.longitude_deg), 30.0)))
            assert (len(plan.mission_items), len(plan.geofence_items), len(plan.rally_items)) == (4, 5, 1)
            await raw.upload_mission(plan.mission_items)
            await raw.upload_geofence(plan.geofence_items)
            await raw.upload_rally_points(plan.rally_items)
            down = await fence.download_geofence()
            assert (len(down.polygons), len(down.circles)) == (1, 1)
            assert len(down.polygons[0].points) == 4 and down.circles[0].radius == pytest.approx(10.0)
            await param.set_param_int("FENCE_ENABLE", 1)
            await first(tel.subscribe_health(), lambda h: h.is_armable, 15)
            await action.arm()
            await raw.start_mission()
            await first(tel.subscribe_in_air(), bool, 15)
            await first(tel.subscribe_armed(), lambda armed: not armed, 120)
            odo = await tel.position_velocity_ned()
            assert math.hypot(odo.position.north_m - 40.0, odo.position.east_m) < 2.0

    asyncio.run(main())


def test_mavsdk_position_health_follows_the_gps_and_the_estimate(vehicle):
    """MAVSDK's position health reads the GPS bit, which is healthy only with a fix fused into
    the estimate: a script waiting for health waits for the GPS, and sees it go."""
    from mavsdk.asyncio.plugins.param import ParamAsync

    async def main():
        async with connected(vehicle) as (tel, _, _, system):
            param = ParamAsync(system)
            await first(tel.subscribe_health(), lambda h: h.is_global_position_ok
                        and h.is_local_position_ok and h.is_home_position_ok, 15)
            await param.set_param_int("SIM_GPS1_ENABLE", 0)
            gone = await first(tel.subscribe_health(), lambda h: not h.is_global_position_ok, 10)
            assert not gone.is_local_position_ok and gone.is_gyrometer_calibration_ok
            raw = await first(tel.subscribe_gps_info(), lambda g: g.num_satellites <= 3, 10)
            assert raw.num_satellites == 3
            await param.set_param_int("SIM_GPS1_ENABLE", 1)
            back = await first(tel.subscribe_health(), lambda h: h.is_global_position_ok, 10)
            assert back.is_local_position_ok

    asyncio.run(main())
