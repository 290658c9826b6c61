"""Control messages: validation and their effect on a Simulator (no sockets)."""

import json
import re

import pytest

from mavhexa.core.dashboard import controls
from mavhexa.core.dashboard.controls import (
    Command,
    ControlError,
    GetParams,
    SetParam,
    SetRate,
    apply_control,
    handle_text,
    parse_control,
)
from mavhexa.core.params import Airframe
from tests.web.fakesim import PARAMS, FakeSim


def msg(**fields) -> str:
    return json.dumps(fields)


@pytest.mark.parametrize("text, request_", [
    (msg(type="set_param", name="SIM_WIND_SPD", value=5), SetParam("SIM_WIND_SPD", 5.0)),
    (msg(type="set_param", name="SIM_DIST_FE", value=-2.5, id=3), SetParam("SIM_DIST_FE", -2.5)),
    (msg(type="get_params", names=["SIM_WIND_SPD", "SIM_WIND_DIR"]),
     GetParams(("SIM_WIND_SPD", "SIM_WIND_DIR"))),
    (msg(type="set_rate", rate_hz=20), SetRate(20.0)),
    (msg(type="command", action="pause"), Command("pause")),
    (msg(type="command", action="reset", id="r1"), Command("reset")),
    (msg(type="command", action="gust", vector_ned_n=[0, 12.5, -1], duration_s=2),
     Command("gust", (("vector_ned_n", (0.0, 12.5, -1.0)), ("duration_s", 2.0)))),
    (msg(type="command", action="fail_rotor", index=5), Command("fail_rotor", (("index", 5),))),
    (msg(type="command", action="fail_rotor", index=-1), Command("fail_rotor", (("index", -1),))),
])
def test_valid_messages_parse_to_typed_requests(text, request_):
    assert parse_control(text) == request_


@pytest.mark.parametrize("text, reason", [
    (b'{"type": "get_params", "names": []}', "not binary"),
    ("not json", "not valid JSON"),
    ("[1, 2]", "JSON object"),
    ('{"type": "set_param", "name": "SIM_WIND_SPD", "value": NaN}', "NaN is not a JSON number"),
    ('{"type": "set_param", "name": "SIM_WIND_SPD", "value": Infinity}', "not a JSON number"),
    ("[" * 3000 + "]" * 3000, "longer than 2048"),
    ("[" * 1000 + "]" * 1000, "JSON"),
    (msg(type="nope"), "type must be one of"),
    (msg(name="SIM_WIND_SPD"), "type must be one of"),
    (msg(type="set_param", name="SIM_WIND_SPD"), "missing field(s) value"),
    (msg(type="set_param", name="SIM_WIND_SPD", value=1, extra=2), "unknown field(s) extra"),
    (msg(type="set_param", name="SIM_WIND_SPD", value="5"), "value must be a number"),
    (msg(type="set_param", name="SIM_WIND_SPD", value=True), "value must be a number"),
    (msg(type="set_param", name="SIM_WIND_SPD", value=1e12), "out of range"),
    (msg(type="set_param", name="SIM WIND", value=1), "parameter name"),
    (msg(type="set_param", name="A" * 17, value=1), "parameter name"),
    (msg(type="set_param", name=5, value=1), "parameter name"),
    (msg(type="get_params", names="SIM_WIND_SPD"), "list of at most 64"),
    (msg(type="get_params", names=["X"] * 65), "list of at most 64"),
    (msg(type="set_rate", rate_hz=0), "out of range [1, 200]"),
    (msg(type="set_rate", rate_hz=1000), "out of range [1, 200]"),
    (msg(type="command"), "action must be one of"),
    (msg(type="command", action="explode"), "action must be one of"),
    (msg(type="command", action="pause", index=1), "pause: unknown field(s) index"),
    (msg(type="command", action="gust", vector_ned_n=[0, 1], duration_s=1), "list of 3 numbers"),
    (msg(type="command", action="gust", vector_ned_n=[0, 1, 2]), "missing field(s) duration_s"),
    (msg(type="command", action="gust", vector_ned_n=[0, 1e4, 0], duration_s=1),
     "vector_ned_n[1] = 10000.0 is out of range"),
    (msg(type="command", action="gust", vector_ned_n=[0, 1, 0], duration_s=0), "out of range"),
    (msg(type="command", action="fail_rotor", index=8), "index must be an integer in [-1, 7]"),
    (msg(type="command", action="fail_rotor", index=1.0), "index must be an integer"),
    (msg(type="command", action="pause", id=[1]), "id must be"),
    (msg(type="command", action="pause", id="x" * 65), "id must be"),
])
def test_bad_messages_are_refused_with_a_reason(text, reason):
    with pytest.raises(ControlError) as err:
        parse_control(text)
    assert reason in str(err.value)


HUGE = "1" + "0" * 400  # a JSON integer no float can hold: float() raises OverflowError


@pytest.mark.parametrize("template, reason", [
    ('{"type": "set_param", "name": "SIM_WIND_SPD", "value": %s}', "value is not a finite number"),
    ('{"type": "set_rate", "rate_hz": %s}', "rate_hz is not a finite number"),
    ('{"type": "command", "action": "gust", "vector_ned_n": [0, 0, %s], "duration_s": 1}',
     "vector_ned_n[2] is not a finite number"),
    ('{"type": "command", "action": "gust", "vector_ned_n": [0, 0, 1], "duration_s": %s}',
     "duration_s is not a finite number"),
    ('{"type": "command", "action": "fail_rotor", "index": %s}', "index must be an integer in"),
    ('{"type": "command", "action": "pause", "id": %s}', "id must be an integer in"),
])
@pytest.mark.parametrize("number", [HUGE, "-" + HUGE, "1e400", "-1e400", HUGE + ".5"])
def test_numbers_beyond_the_float_range_are_refused_naming_the_field(template, reason, number):
    text = template % number
    with pytest.raises(ControlError) as err:
        parse_control(text)
    assert reason in str(err.value) and len(str(err.value)) < 100  # the number is not echoed
    reply = handle_text(text, FakeSim(), lambda r: None)
    assert reply["type"] == "error" and reason in reply["error"]


def test_integer_ids_are_bounded_to_what_javascript_holds_exactly():
    sim = FakeSim()
    for mid in (controls.ID_INT_MAX, -controls.ID_INT_MAX, 0):
        assert handle_text(msg(type="command", action="pause", id=mid), sim, lambda r: None) == {
            "type": "ack", "id": mid, "request": "command", "action": "pause"}
    for mid in (controls.ID_INT_MAX + 1, -controls.ID_INT_MAX - 1, int(HUGE)):
        reply = handle_text(msg(type="command", action="pause", id=mid), sim, lambda r: None)
        assert reply["id"] is None and "id must be an integer in" in reply["error"]


def test_size_limit_counts_bytes_not_characters():
    name = "é" * 1100  # 1100 characters, 2200 bytes
    with pytest.raises(ControlError, match="longer than"):
        parse_control(msg(type="set_param", name=name, value=1))


def test_set_param_goes_through_the_registry_and_reports_the_stored_value():
    sim = FakeSim()
    heard = []
    sim.add_param_listener(lambda n, v: heard.append((n, v)))
    reply = apply_control(SetParam("SIM_WIND_SPD", 7.0), sim, lambda r: None, 4)
    assert reply == {"type": "ack", "id": 4, "request": "set_param", "name": "SIM_WIND_SPD",
                     "value": 7.0}
    assert sim.env.params.wind_speed_m_s == 7.0 and heard == [("SIM_WIND_SPD", 7.0)]
    refused = apply_control(SetParam("SIM_WIND_SPD", -1.0), sim, lambda r: None, 5)
    assert refused["type"] == "error" and refused["id"] == 5 and "out of range" in refused["error"]
    assert sim.env.params.wind_speed_m_s == 7.0  # unchanged
    unknown = apply_control(SetParam("NOPE", 1.0), sim, lambda r: None)
    assert unknown["type"] == "error" and "unknown parameter NOPE" in unknown["error"]


def test_get_params_lists_values_and_the_unknown():
    sim = FakeSim()
    sim.set_param("SIM_WIND_DIR", 90.0)
    reply = apply_control(GetParams((*PARAMS, "NOPE")), sim, lambda r: None, 1)
    assert reply["type"] == "params" and reply["unknown"] == ["NOPE"]
    assert reply["values"].keys() == PARAMS.keys()
    assert reply["values"]["SIM_WIND_DIR"] == pytest.approx(90.0)


def test_commands_and_rate_reach_their_targets():
    sim = FakeSim()
    rates = []
    assert apply_control(SetRate(20.0), sim, rates.append)["rate_hz"] == 20.0 and rates == [20.0]
    gust = parse_control(msg(type="command", action="gust", vector_ned_n=[1, 2, 3], duration_s=1))
    assert apply_control(gust, sim, rates.append, 9) == {"type": "ack", "id": 9, "request": "command",
                                                         "action": "gust"}
    assert sim.commands[-1] == ("gust", {"vector_ned_n": (1.0, 2.0, 3.0), "duration_s": 1.0})
    assert sim.env.params.disturbances[-1].vector_ned == (1.0, 2.0, 3.0)


def test_handle_text_echoes_the_id_and_type_of_a_refused_message():
    sim = FakeSim()
    reply = handle_text(msg(type="set_rate", rate_hz=0, id=12), sim, lambda r: None)
    assert reply["type"] == "error" and reply["id"] == 12 and reply["request"] == "set_rate"
    reply = handle_text("{", sim, lambda r: None)
    assert reply == {"type": "error", "id": None, "request": None, "error": "not valid JSON"}
    reply = handle_text(msg(type="wat", id=1), sim, lambda r: None)
    assert reply["request"] is None and reply["id"] == 1


def test_a_refused_command_becomes_an_error_frame():
    class Refusing(FakeSim):
        def command(self, action, **kwargs):
            return "not while landed"

    reply = handle_text(msg(type="command", action="reset", id=2), Refusing(), lambda r: None)
    assert reply == {"type": "error", "id": 2, "request": "command", "error": "reset: not while landed"}


def test_fail_rotor_is_bounded_by_the_simulators_frame():
    sim = FakeSim()  # the default frame: six rotors
    assert sim.rotor_count() == 6
    reply = handle_text(msg(type="command", action="fail_rotor", index=6, id=4), sim, lambda r: None)
    assert reply == {"type": "error", "id": 4, "request": "command",
                     "error": "fail_rotor: index must be an integer in [-1, 5]"}
    reply = handle_text(msg(type="command", action="fail_rotor", index=5), sim, lambda r: None)
    assert reply["type"] == "ack"

    class Octa(FakeSim):  # an eight-rotor frame: index 7 reaches the simulator
        def rotor_count(self):
            return len(Airframe(frame_class=3, frame_type=1).motors)

        def command(self, action, **kwargs):
            self.commands.append((action, kwargs))

    octa = Octa()
    reply = handle_text(msg(type="command", action="fail_rotor", index=7), octa, lambda r: None)
    assert reply["type"] == "ack"
    assert octa.commands == [("fail_rotor", {"index": 7})]


def test_limits_are_the_documented_ones():
    assert controls.MAX_MESSAGE_BYTES == 2048 and controls.ROTOR_INDEX_MAX == 7
    assert (controls.RATE_MIN_HZ, controls.RATE_MAX_HZ) == (1.0, 200.0)


# --------------------------------------------------------------------------- several vehicles


def test_select_and_fleet_parameters_parse():
    assert parse_control(msg(type="select", sysid=255)) == controls.Select(255)
    assert parse_control(msg(type="set_fleet_param", name="SIM_WIND_DIR", value=90)) == \
        controls.SetFleetParam("SIM_WIND_DIR", 90.0)
    for bad, reason in [(msg(type="select", sysid=256), "sysid must be an integer in [1, 255]"),
                        (msg(type="select", sysid=[2]), "sysid must be an integer"),
                        (msg(type="select", sysid=None), "sysid must be an integer"),
                        (msg(type="set_fleet_param", name="A B", value=1), "parameter name")]:
        with pytest.raises(ControlError, match=re.escape(reason)):
            parse_control(bad)


def test_select_hands_the_vehicles_view_over_or_refuses_an_unknown_one():
    sim, chosen = FakeSim(count=3), []
    select = lambda sysid, view: chosen.append((sysid, view))  # noqa: E731
    reply = handle_text(msg(type="select", sysid=2, id=1), sim, lambda r: None, select)
    assert reply == {"type": "ack", "id": 1, "request": "select", "sysid": 2, "rotor_count": 6}
    assert chosen == [(2, sim.fleet[1])]
    reply = handle_text(msg(type="select", sysid=4, id=2), sim, lambda r: None, select)
    assert reply == {"type": "error", "id": 2, "request": "select",
                     "error": "select: no vehicle has system id 4"}
    reply = handle_text(msg(type="select", sysid=2), sim, lambda r: None)  # no one to hand it to
    assert reply["type"] == "error" and "not available" in reply["error"] and len(chosen) == 1


def test_a_fleet_parameter_is_set_on_every_vehicle_or_on_none():
    sim = FakeSim(count=3)
    reply = apply_control(controls.SetFleetParam("SIM_WIND_SPD", 5.0), sim.fleet[1], lambda r: None, 3)
    assert reply == {"type": "ack", "id": 3, "request": "set_fleet_param", "name": "SIM_WIND_SPD",
                     "value": 5.0, "vehicles": 3}
    assert [s.get_param("SIM_WIND_SPD") for s in sim.fleet] == [5.0] * 3
    heard = []
    sim.fleet[0].add_param_listener(lambda n, v: heard.append(v))
    sim.fleet[2].set_param = lambda name, value: "not on this one"  # the last vehicle refuses
    reply = apply_control(controls.SetFleetParam("SIM_WIND_SPD", 8.0), sim, lambda r: None)
    assert reply["type"] == "error"
    assert reply["error"] == "SIM_WIND_SPD: not on this one (vehicle 3; no vehicle changed)"
    assert [s.get_param("SIM_WIND_SPD") for s in sim.fleet] == [5.0] * 3 and heard == [8.0, 5.0]
