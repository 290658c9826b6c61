"""The swarm fixtures: ``mavhexa_swarm_sim`` (N vehicles in lockstep, stepped together) and
``mavhexa_swarm`` (a ``mavhexa --count N`` process), with the same waits as one vehicle."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

M = mavutil.mavlink


def _command(sim, cmd: int, *params: float):
    p = (list(params) + [0.0] * 7)[:7]
    sim.mav.command_long_send(sim.target_system, 1, cmd, 0, *p)
    while True:
        ack = sim.recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)
        assert ack is not None
        if ack.command == cmd:
            return ack


def test_one_vehicle_of_a_lockstep_swarm_takes_off_and_the_others_wait(mavhexa_swarm_sim):
    swarm = mavhexa_swarm_sim
    assert len(swarm) == 3 and [s.target_system for s in swarm.sims] == [1, 2, 3]
    v = swarm[1]
    assert _command(v, M.MAV_CMD_DO_SET_MODE, 1, 4).result == M.MAV_RESULT_ACCEPTED
    assert _command(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert _command(v, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 4).result == M.MAV_RESULT_ACCEPTED
    v.advance(12.0)
    assert abs(-v.vehicle.signals().kin.pos_ned_m[2] - 4.0) < 0.2
    assert {s.time_s for s in swarm.sims} == {swarm.time_s}  # one clock
    for other in (swarm[0], swarm[2]):
        assert not other.autopilot.modes.armed and abs(other.vehicle.signals().kin.pos_ned_m[2]) < 0.05
    homes = {s.autopilot.home[:2] for s in swarm.sims}
    assert len(homes) == 3  # a grid, 5 m apart


@pytest.mark.mavhexa(count=2, speedup=10)
def test_the_swarm_process_fixture_hears_every_vehicle(mavhexa_swarm):
    conn = mavhexa_swarm.conn
    heard = set()
    for _ in range(50):
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
        if hb is not None:
            heard.add(hb.get_srcSystem())
        if heard == {1, 2}:
            break
    assert heard == {1, 2}


@pytest.mark.mavhexa(count=5)
def test_five_vehicles_fly_their_own_missions_at_once(mavhexa_swarm_sim):
    """Each vehicle of the swarm gets its own plan (take off, a waypoint of its own, land there)
    through the mission protocol; all five fly together and each ends where its plan says."""
    from ground_tools.common import command, set_mode
    from ground_tools.mission import upload
    from ground_tools.missionfile import Mission, item_int
    from mavhexa.core.frames import geodetic_from_ned

    swarm = mavhexa_swarm_sim
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    goals = [(6.0 + 2.0 * k, -3.0 * k, 4.0 + k) for k in range(5)]  # north, east m of home; alt m
    for sim, (north, east, alt) in zip(swarm.sims, goals):
        home = sim.autopilot.home
        lat, lon, _ = geodetic_from_ned((north, east, -alt), home)
        items = (item_int(1, rel, M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, None), 0, 0, alt),
                 item_int(2, rel, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, None), lat, lon, alt),
                 item_int(3, rel, M.MAV_CMD_NAV_LAND, (0, 0, 0, None), lat, lon, 0))
        assert upload(sim, Mission(home, items)) == 4
    for sim in swarm.sims:
        set_mode(sim, "GUIDED")
        assert command(sim, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        set_mode(sim, "AUTO")
        assert command(sim, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    swarm.advance(5.0)
    assert all(s.autopilot.modes.armed for s in swarm.sims)  # all flying at once
    for _ in range(60):
        if not any(s.autopilot.modes.armed for s in swarm.sims):
            break
        swarm.advance(2.0)
    for sim, (north, east, _) in zip(swarm.sims, goals):
        assert not sim.autopilot.modes.armed, sim.target_system
        n, e, d = sim.autopilot.position_ned_m()  # from its origin, its own home
        assert abs(n - north) < 1.0 and abs(e - east) < 1.0 and abs(d) < 0.3, (sim.target_system, n, e)
