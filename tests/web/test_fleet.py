"""The dashboard of several vehicles over real sockets, against the fake simulator's fleet:
each client watches the vehicle it selects, fleet messages map them all, fleet-wide
parameters, and refused selections that change nothing."""

from __future__ import annotations

import json

import pytest

from mavhexa.core.dashboard import controls
from tests.web.fakesim import ALT_STEP_M, HOVER_NED_M, SimThread
from tests.web.test_server import frames_for, next_message, request, ws_connect

is_frame = lambda m: m["type"] == "frame"  # noqa: E731


def test_each_client_watches_the_vehicle_it_selects():
    with SimThread(count=3) as st, ws_connect(st) as page, ws_connect(st) as other:
        assert next_message(page, is_frame)["sysid"] == 1  # the first, until it selects
        assert request(page, type="select", sysid=3) == {
            "type": "ack", "id": request.n, "request": "select", "sysid": 3, "rotor_count": 6}
        f = next_message(page, lambda m: is_frame(m) and m["sysid"] == 3)
        assert f["pos_ned_m"][2] == pytest.approx(HOVER_NED_M[2] - 2 * ALT_STEP_M, abs=0.3)
        assert all(f["sysid"] == 3 for f in frames_for(page, 0.5))
        assert all(f["sysid"] == 1 for f in frames_for(other, 0.5))  # the other tab: its own

        # parameters and commands go to the vehicle watched; its watchers alone hear of them
        assert request(page, type="set_param", name="SIM_WIND_SPD", value=6)["value"] == 6.0
        assert request(other, type="set_param", name="SIM_DIST_FE", value=-2)["type"] == "ack"
        assert request(page, type="command", action="fail_rotor", index=4)["type"] == "ack"
        request.n += 1
        page.send(json.dumps({"type": "get_params", "names": ["SIM_WIND_SPD"], "id": request.n}))
        seen = [next_message(page)]
        while seen[-1].get("id") != request.n:  # everything up to the reply
            seen.append(next_message(page))
        assert [m["name"] for m in seen if m["type"] == "param"] == []  # SIM_DIST_FE was vehicle 1's
        assert seen[-1]["values"] == {"SIM_WIND_SPD": 6.0}
        fleet = st.sim.fleet
        assert [s.env.params.wind_speed_m_s for s in fleet] == [0.0, 0.0, 6.0]
        assert [s.env.params.force_ned_n[1] for s in fleet] == [-2.0, 0.0, 0.0]
        assert [s.vehicle.failed for s in fleet] == [frozenset(), frozenset(), {4}]

        # pause is the fleet's, from any client
        assert request(page, type="command", action="pause")["type"] == "ack"
        assert next_message(other, lambda m: m["type"] == "status")["paused"] is True
        assert next_message(page, lambda m: m["type"] == "status")["sysid"] == 3


def test_fleet_messages_map_every_vehicle_at_5_hz_and_one_vehicle_has_none():
    with SimThread(count=3, speed=4.0) as st, ws_connect(st) as ws:
        fleet = [next_message(ws, lambda m: m["type"] == "fleet") for _ in range(11)]
        assert all(m["sysids"] == [1, 2, 3] for m in fleet)
        spacing_s = sorted(b["time_s"] - a["time_s"] for a, b in zip(fleet, fleet[1:]))
        assert spacing_s[0] > 0.2 - 1e-6 and spacing_s[5] == pytest.approx(0.2, abs=1e-6)  # 5 Hz
        for i, (n, e, d) in enumerate(fleet[-1]["pos_ned_m"]):  # 6 m apart, 2 m up each
            assert (n, e, d) == pytest.approx((0.0, 6.0 * i, -10.0 - ALT_STEP_M * i), abs=0.3)
    with SimThread() as st, ws_connect(st) as ws:
        frames_seen = 0
        while frames_seen < 60:  # > 1 s of simulation time at 50 Hz
            m = next_message(ws)
            assert m["type"] in ("hello", "frame"), m
            frames_seen += m["type"] == "frame"


HOSTILE = [
    ({"type": "select", "sysid": 9}, "select: no vehicle has system id 9"),
    ({"type": "select", "sysid": "2"}, "sysid must be an integer in [1, 255]"),
    ({"type": "select", "sysid": 2.0}, "sysid must be an integer in [1, 255]"),
    ({"type": "select", "sysid": True}, "sysid must be an integer in [1, 255]"),
    ({"type": "select", "sysid": 0}, "sysid must be an integer in [1, 255]"),
    ({"type": "select", "sysid": 2**64}, "sysid must be an integer in [1, 255]"),
    ({"type": "select"}, "select: missing field(s) sysid"),
    ({"type": "select", "sysid": 2, "all": True}, "select: unknown field(s) all"),
    ({"type": "select", "sysid": 2, "pad": "x" * controls.MAX_MESSAGE_BYTES}, "longer than 2048"),
    ({"type": "set_fleet_param", "name": "SIM_WIND_SPD", "value": -3}, "out of range"),
    ({"type": "set_fleet_param", "name": "NO_SUCH", "value": 1}, "NO_SUCH: unknown parameter"),
    ({"type": "set_fleet_param", "name": "SIM_WIND_SPD", "value": "5"}, "value must be a number"),
]


@pytest.mark.parametrize("count", [1, 3])
def test_hostile_selections_and_fleet_parameters_are_refused_and_change_nothing(count):
    with SimThread(count=count) as st, ws_connect(st) as ws:
        for fields, reason in HOSTILE:
            ws.send(json.dumps(fields))
            err = next_message(ws, lambda m: m["type"] not in ("frame", "hello", "fleet"))
            assert err["type"] == "error" and reason in err["error"], (fields, err)
        assert all(f["sysid"] == 1 for f in frames_for(ws, 0.3))  # still watching the first
        assert all(s.commands == [] and s.env.params.wind_speed_m_s == 0.0 for s in st.sim.fleet)
        assert request(ws, type="set_fleet_param", name="SIM_WIND_SPD", value=3) == {
            "type": "ack", "id": request.n, "request": "set_fleet_param", "name": "SIM_WIND_SPD",
            "value": 3.0, "vehicles": count}
        assert [s.env.params.wind_speed_m_s for s in st.sim.fleet] == [3.0] * count
        assert request(ws, type="select", sysid=1)["type"] == "ack"  # one vehicle: itself
