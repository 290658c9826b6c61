"""A swarm in one process (``mavhexa --count N``): one GCS link for all, told apart by system id;
a command reaches the vehicle it targets, and a hostile one leaves the others untouched."""

from __future__ import annotations

import math

import pytest
from pymavlink import mavutil

from tests.integration.conftest import SPEEDUP, VehicleProcess

M = mavutil.mavlink


@pytest.mark.parametrize("args,words", [
    (["--count", "0"], "--count must be 1..250"),
    (["--count", "251"], "--count must be 1..250"),
    (["--count", "10", "--sysid", "250"], "the last is 255"),
    (["--count", "3", "--params", "p.parm"], "{sysid}"),
    (["--count", "2", "--spacing", "-1"], "--spacing"),
])
def test_bad_counts_are_one_line_errors(args, words):
    rc, err = VehicleProcess(*args).wait(15)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and words in lines[0], err


def test_homes_file_must_have_one_home_per_vehicle(tmp_path):
    homes = tmp_path / "homes.txt"
    homes.write_text("-35.36,149.16,584\n-35.37,149.16,584\n")
    rc, err = VehicleProcess("--count", "3", "--homes", str(homes)).wait(15)
    assert rc == 2 and "2 homes for --count 3" in err, err


def from_(sysid: int):
    return lambda m: m.get_srcSystem() == sysid


def test_one_gcs_link_commands_each_vehicle_by_system_id(vehicle, client):
    gcs = client()
    v = vehicle("--count", "3", "--sysid", "7", "--link", gcs.url, "--speedup", str(SPEEDUP),
                "--spacing", "10")
    seen = set()
    while len(seen) < 3:
        seen.add(gcs.recv("HEARTBEAT", 10).get_srcSystem())
    assert seen == {7, 8, 9}
    homes = {s: gcs.recv("HOME_POSITION", 10, from_(s)) for s in seen}
    assert homes[7].latitude != homes[8].latitude or homes[7].longitude != homes[8].longitude

    mav = gcs.m.mav
    def command(sysid: int, cmd: int, *params: float):
        p = (list(params) + [0.0] * 7)[:7]
        mav.command_long_send(sysid, 1, cmd, 0, *p)
        return gcs.recv("COMMAND_ACK", 5, lambda a: a.get_srcSystem() == sysid and a.command == cmd)

    assert command(8, M.MAV_CMD_DO_SET_MODE, 1, 4).result == M.MAV_RESULT_ACCEPTED
    assert command(8, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert command(8, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 6).result == M.MAV_RESULT_ACCEPTED
    # hostile input to vehicle 9: a NaN takeoff altitude and a NaN set point
    assert command(9, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, math.nan).result != M.MAV_RESULT_ACCEPTED
    mav.set_position_target_local_ned_send(0, 9, 1, M.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                           math.nan, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
    gcs.recv("GLOBAL_POSITION_INT", 30, lambda p: from_(8)(p) and abs(p.relative_alt - 6000) < 300)
    for other in (7, 9):
        hb = gcs.recv("HEARTBEAT", 5, from_(other))
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert abs(gcs.recv("GLOBAL_POSITION_INT", 5, from_(other)).relative_alt) < 100
    assert gcs.recv("HEARTBEAT", 5, from_(8)).base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    rc, err = v.stop()
    assert rc == 0 and "3 vehicles, sysid 7..9" in err


def test_mavsdk_sees_three_systems_on_one_connection_and_arms_one(vehicle):
    mavsdk = pytest.importorskip("mavsdk.asyncio", reason="the mavsdk package (>= 4) is not installed")
    import asyncio

    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    from tests.integration.conftest import free_udp_port, timeout

    async def main():
        port = free_udp_port()
        config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        async with mavsdk.Mavsdk(config) as sdk:
            await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            vehicle("--count", "3", "--link", f"udpout:127.0.0.1:{port}", "--speedup", str(SPEEDUP))
            for _ in range(int(timeout(20) / 0.1)):
                if await sdk.system_count() == 3:
                    break
                await asyncio.sleep(0.1)
            systems = {await s.get_system_id(): s for s in await sdk.get_systems()}
            assert set(systems) == {1, 2, 3}
            # the plugins live as long as the connection, as in MAVSDK's examples: one that is
            # collected while MAVSDK shuts down can abort the process
            tels = {sysid: TelemetryAsync(system) for sysid, system in systems.items()}
            action = ActionAsync(systems[2])
            await action.arm()
            for sysid, tel in tels.items():
                for _ in range(int(timeout(10) / 0.1)):
                    if await tel.armed() == (sysid == 2):
                        break
                    await asyncio.sleep(0.1)
                assert await tel.armed() == (sysid == 2), sysid
            return tels, action
    plugins = asyncio.run(main())
    del plugins  # after MAVSDK has shut down
