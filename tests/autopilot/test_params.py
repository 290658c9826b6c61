"""The parameter registry, the PARAM_* protocol, live effect, refusals and persistence."""

import math
import os

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.params import DEFINITIONS, ParamError, ParamRegistry, Tree, define
from mavhexa.core.model.motors import FRAMES, frame_motors
from mavhexa.core.params import ConfigError
from mavhexa.shell.configfile import load_tree
from mavhexa.shell.paramfile import apply_file, load_file, save_file
from tests.autopilot.conftest import Gcs

REQUIRED = ["SMC_X_LAM", "SMC_X_K", "SMC_X_PHI", "SMC_YAW_PHI", "SMC_FF", "PSC_VELXY_P",
            "ATC_RAT_RP_D", "SIM_MASS", "SIM_IXX", "SIM_WIND_SPD", "SIM_WIND_DIR", "SIM_WIND_TURB",
            "SIM_DIST_FN", "SIM_DIST_MD", "SIM_ENGINE_FAIL", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT",
            "RTL_ALT", "FENCE_ALT_MAX", "BATT_LOW_VOLT", "BATT_FS_LOW_ACT", "ARMING_CHECK"]


def test_registry_names():
    reg = ParamRegistry()
    names = [p.name for p in DEFINITIONS]
    assert len(names) == len(set(names)) and all(len(n) <= 16 and n.isupper() for n in names)
    assert set(REQUIRED) <= set(names)
    for axis in ("X", "Y", "Z", "ROLL", "PITCH", "YAW"):
        for g in ("LAM", "K", "PHI"):
            assert f"SMC_{axis}_{g}" in reg.index


def test_every_parameter_round_trips_its_own_value():
    reg, tree = ParamRegistry(), Tree()
    for p in reg.defs:
        value = reg.get(tree, p.name)
        assert reg.get(reg.set(tree, p.name, value), p.name) == pytest.approx(value)


def test_units_at_the_boundary():
    reg, tree = ParamRegistry(), Tree()
    assert reg.get(tree, "RTL_ALT") == 1500.0  # cm, as ArduPilot
    tree = reg.set(tree, "SIM_WIND_DIR", 90.0)  # degrees on the wire
    assert tree.config.environment.wind_from_rad == pytest.approx(math.pi / 2)
    tree = reg.set(tree, "SMC_FF", 1)
    assert tree.config.smc.feedforward == "oracle"


@pytest.mark.parametrize("name,value,why", [
    ("SIM_MASS", 1000.0, "allowed"), ("SIM_MASS", math.nan, "finite"), ("SIM_WIND_SPD", math.inf, "finite"),
    ("FS_GCS_ENABLE", 1.5, "integer"), ("SMC_FF", 3, "allowed"), ("SIM_DIST_FN", 5000.0, "allowed"),
    ("NOT_A_PARAM", 1.0, "unknown")])
def test_refusals(name, value, why):
    with pytest.raises(ParamError, match=why):
        ParamRegistry().set(Tree(), name, value)


def param_set(gcs, name, value, ptype=mavlink.MAV_PARAM_TYPE_REAL32):
    return gcs.send(gcs.tx.param_set_encode(1, 1, name.encode(), value, ptype))


def test_request_list_count_and_index(gcs):
    gcs.send(gcs.tx.param_request_list_encode(1, 1))
    msgs = gcs.run(1.0)
    values = [m for m in msgs if m.get_type() == "PARAM_VALUE"]
    n = len(DEFINITIONS)
    assert len(values) == n
    assert {m.param_count for m in values} == {n}
    assert sorted(m.param_index for m in values) == list(range(n))
    by_name = {m.param_id: m for m in values}
    assert by_name["ARMING_CHECK"].param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert by_name["SIM_MASS"].param_type == mavlink.MAV_PARAM_TYPE_REAL32


def test_request_read_by_name_and_index(gcs):
    r = gcs.send(gcs.tx.param_request_read_encode(1, 1, b"RTL_ALT", -1))
    assert r[0].param_id == "RTL_ALT" and r[0].param_value == 1500.0
    i = r[0].param_index
    r = gcs.send(gcs.tx.param_request_read_encode(1, 1, b"", i))
    assert r[0].param_id == "RTL_ALT"
    assert gcs.send(gcs.tx.param_request_read_encode(1, 1, b"NOPE", -1)) == []


def test_param_set_takes_effect_live(gcs):
    ap = gcs.ap
    gcs.guided_takeoff(5.0)
    r = param_set(gcs, "SIM_WIND_SPD", 7.0)
    assert r[0].param_id == "SIM_WIND_SPD" and r[0].param_value == 7.0
    assert ap.env.params.wind_speed_m_s == 7.0
    gcs.run(0.5)
    assert math.hypot(*ap.signals().env.wind_ned_m_s[:2]) == pytest.approx(7.0, abs=0.01)
    param_set(gcs, "SMC_Z_K", 5.5)
    assert ap.vehicle.config.smc.z.k == 5.5
    param_set(gcs, "SIM_DIST_FE", 4.0)
    assert ap.env.params.force_ned_n == (0.0, 4.0, 0.0)
    param_set(gcs, "SIM_ENGINE_FAIL", 1, mavlink.MAV_PARAM_TYPE_INT32)
    assert ap.vehicle.failed == frozenset({0})
    gcs.run(5.0)
    assert all(math.isfinite(v) for v in ap.position_ned_m())
    assert ap.signals().kin.omega_rad_s[0] < 50.0  # motor 1 spun down
    param_set(gcs, "SIM_MASS", 4.4)
    assert ap.vehicle.config.airframe.mass_kg == pytest.approx(4.4)


def test_param_set_refused_answers_the_old_value(gcs):
    for name, value, ptype in (("SIM_MASS", 500.0, 9), ("SIM_MASS", math.nan, 9),
                               ("ARMING_CHECK", 0.5, 6), ("SIM_MASS", 4.5, 0)):
        r = param_set(gcs, name, value, ptype)
        pv = [m for m in r if m.get_type() == "PARAM_VALUE"]
        assert pv and pv[0].param_value == pytest.approx(4.0 if name == "SIM_MASS" else 1.0)
        assert any(m.get_type() == "STATUSTEXT" and name in m.text for m in r)
    assert gcs.ap.tree.config.airframe.mass_kg == 4.0
    assert param_set(gcs, "NO_SUCH_PARAM", 1.0)[0].get_type() == "STATUSTEXT"


def test_int_param_accepts_real32_type_like_ardupilot(gcs):
    r = param_set(gcs, "FS_GCS_ENABLE", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
    assert r[0].param_value == 1.0 and gcs.ap.tree.settings.failsafe.gcs_enable == 1


def reboot(gcs) -> list:
    """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, then simulation time until the vehicle is back."""
    assert gcs.command(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == mavlink.MAV_RESULT_ACCEPTED
    return gcs.run(3.0)


def test_frame_type_is_stored_echoed_and_applied_at_the_next_reboot(gcs):
    ap = gcs.ap
    hexa_x = frame_motors(2, 1)
    r = param_set(gcs, "FRAME_TYPE", 1, mavlink.MAV_PARAM_TYPE_INT32)
    assert [(m.get_type(), getattr(m, "param_value", None)) for m in r][0] == ("PARAM_VALUE", 1.0)
    assert "FRAME_TYPE = 1 stored: reboot to apply" in gcs.texts(r)
    assert ap.stored_tree.config.airframe.frame_type == 1  # stored
    assert ap.tree.config.airframe.frame_type == 0 and len(ap.tree.config.airframe.motors) == 6
    assert ap.vehicle.config.airframe.frame_type == 0  # the vehicle in flight keeps its frame
    assert read_param(gcs, "FRAME_TYPE") == 1.0  # what a GCS reads back: the stored value
    gcs.send(gcs.tx.param_request_list_encode(1, 1))
    listed = {m.param_id: m.param_value for m in gcs.run(1.0) if m.get_type() == "PARAM_VALUE"}
    assert listed["FRAME_TYPE"] == 1.0 and listed["FRAME_CLASS"] == 2.0
    assert "Frame: HEXA/PLUS" in gcs.texts(gcs.send(gcs.tx.command_long_encode(
        1, 1, mavlink.MAV_CMD_DO_SEND_BANNER, 0, 0, 0, 0, 0, 0, 0, 0)))
    gcs.inbox.clear()
    after = reboot(gcs)
    assert "Frame: HEXA/X" in gcs.texts() and "Frame: HEXA/PLUS" not in gcs.texts()
    a = ap.tree.config.airframe
    assert (a.frame_class, a.frame_type) == (2, 1) and a.motors == hexa_x
    assert ap.vehicle.config.airframe.motors == hexa_x  # the rebuilt vehicle has the new geometry
    assert read_param(gcs, "FRAME_TYPE") == 1.0
    assert [m.type for m in after if m.get_type() == "HEARTBEAT"][-1] == mavlink.MAV_TYPE_HEXAROTOR
    r = param_set(gcs, "FRAME_TYPE", 1, mavlink.MAV_PARAM_TYPE_INT32)  # nothing pending: no notice
    assert [m.get_type() for m in r] == ["PARAM_VALUE"]


def test_frame_class_changes_the_rotor_count_after_a_reboot(gcs):
    ap = gcs.ap
    param_set(gcs, "FRAME_CLASS", 1, mavlink.MAV_PARAM_TYPE_INT32)
    assert len(ap.tree.config.airframe.motors) == 6
    assert ap.view().rotors == 6
    reboot(gcs)
    assert "Frame: QUAD/PLUS" in gcs.texts()
    assert ap.tree.config.airframe.motors == frame_motors(1, 0) and ap.view().rotors == 4
    hb = gcs.last("HEARTBEAT")
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR
    assert gcs.last("SERVO_OUTPUT_RAW").servo5_raw == 0  # four rotors, four channels


def test_an_unsupported_frame_is_refused_naming_the_supported_ones(gcs):
    r = param_set(gcs, "FRAME_CLASS", 5, mavlink.MAV_PARAM_TYPE_INT32)  # Y6: not in the table
    assert [m.param_value for m in r if m.get_type() == "PARAM_VALUE"] == [2.0]
    text = " ".join(gcs.texts(r))
    assert "FRAME_CLASS" in text and "frame_class" in text and "frame_type" in text
    assert all(f.name in text for f in FRAMES.values())
    assert gcs.ap.stored_tree.config.airframe.frame_class == 2
    with pytest.raises(ParamError, match="2/1 HEXA/X"):
        ParamRegistry().set(Tree(), "FRAME_TYPE", 3)  # H


def test_a_frame_set_from_the_dashboard_path_is_stored_too(gcs):
    ap, heard = gcs.ap, []
    ap.param_listeners.append(lambda name, value: heard.append((name, value)))
    gcs.set_params(FRAME_CLASS=3)
    assert ap.tree.config.airframe.frame_class == 2 and ap.stored_tree.config.airframe.frame_class == 3
    assert heard == [("FRAME_CLASS", 3.0)] and ap.params.value("FRAME_CLASS") == 3.0
    reboot(gcs)
    assert "Frame: OCTA/PLUS" in gcs.texts() and len(ap.tree.config.airframe.motors) == 8


def test_persistence_atomic_and_reloaded(tmp_path, ap):
    path = tmp_path / "vehicle.parm"
    saved = []
    ap.params.persist = lambda tree, name: (save_file(path, ap.registry.values(tree)), saved.append(1))
    g = Gcs(ap)
    param_set(g, "RTL_ALT", 2500)
    param_set(g, "SIM_MASS", 999.0)  # refused: not saved
    assert len(saved) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["vehicle.parm"]  # no temporary left behind
    lines = dict(line.split() for line in path.read_text().splitlines())
    assert float(lines["RTL_ALT"]) == 2500 and len(lines) == len(DEFINITIONS)
    tree, unknown = apply_file(ParamRegistry(), Tree(), path)
    assert tree.settings.nav.rtl_alt_m == 25.0 and unknown == []


def test_params_file_format_and_errors(tmp_path):
    p = tmp_path / "p.parm"
    p.write_text("# comment\nRTL_ALT 2000\nSIM_MASS,4.2\n\nUNKNOWN_ONE 3\n")
    assert [x[1:] for x in load_file(p)] == [("RTL_ALT", 2000.0), ("SIM_MASS", 4.2), ("UNKNOWN_ONE", 3.0)]
    tree, unknown = apply_file(ParamRegistry(), Tree(), p)
    assert unknown == ["UNKNOWN_ONE"] and tree.config.airframe.mass_kg == pytest.approx(4.2)
    p.write_text("SIM_MASS 1000\n")
    with pytest.raises(ConfigError, match=r"p.parm:1: SIM_MASS"):
        apply_file(ParamRegistry(), Tree(), p)
    p.write_text("just-a-word\n")
    with pytest.raises(ConfigError, match="expected NAME VALUE"):
        load_file(p)


def test_save_replaces_atomically(tmp_path, monkeypatch):
    path = tmp_path / "x.parm"
    save_file(path, {"A": 1.0})
    real_replace = os.replace

    def boom(src, dst):
        raise OSError("disk full")
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        save_file(path, {"A": 2.0})
    monkeypatch.setattr(os, "replace", real_replace)
    assert path.read_text() == "A 1\n" and len(list(tmp_path.iterdir())) == 1


def test_toml_autopilot_table(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[airframe]\nmass_kg = 4.5\n[autopilot.nav]\nrtl_alt_m = 30.0\n")
    tree = load_tree(f)
    assert tree.config.airframe.mass_kg == 4.5 and tree.settings.nav.rtl_alt_m == 30.0
    f.write_text("[autopilot.nav]\nrtl_alt = 30.0\n")
    with pytest.raises(ConfigError, match="autopilot.nav.rtl_alt"):
        load_tree(f)


# --------------------------------------------------------------------------- limits, exactly

# Limits the tree refuses for a parameter set alone (a constraint between fields, checked by
# the dataclasses' validation), as {(name, "lo" | "hi"): why}; these are skipped. Only the
# frame today: FRAME_CLASS and FRAME_TYPE span ArduPilot's numbers, and the pair must be in
# the frame table (SIM_MOT_WMIN >= SIM_MOT_WMAX is a pre-arm failure, not a refusal). One that
# appears fails the tests until it is listed here.
CROSS_FIELD_CONFLICTS: dict[tuple[str, str], str] = {
    ("FRAME_CLASS", "lo"): "0 (undefined) is not in the frame table",
    ("FRAME_CLASS", "hi"): "17 (dynamic scripting matrix) is not in the frame table",
    ("FRAME_TYPE", "hi"): "19 (Y4) is not in the frame table",
    ("SIM_GPS1_HZ", "hi"): "50 Hz is a shorter period than the default 100 ms lag",
    ("SIM_GPS1_LAG_MS", "hi"): "500 ms is longer than the default 200 ms period",
}
SIDES = ("lo", "hi")


def bits(values: dict[str, float]) -> dict[str, str]:
    """Values compared bit for bit (float.hex tells -0.0 from 0.0)."""
    return {name: float(v).hex() for name, v in values.items()}


def float32(value: float) -> float:
    return float(np.float32(value))


def limits(side: str, skip_conflicts: bool = True):
    """(ParamDef, its ``side`` limit) of every parameter that has one."""
    for p in DEFINITIONS:
        limit = getattr(p, side)
        if limit is not None and not (skip_conflicts and (p.name, side) in CROSS_FIELD_CONFLICTS):
            yield p, limit


@pytest.mark.parametrize("side", SIDES)
def test_every_parameter_at_its_limit_round_trips(side):
    reg, refused = ParamRegistry(), set()
    for p, limit in limits(side, skip_conflicts=False):
        try:
            tree = reg.set(Tree(), p.name, limit)
        except ParamError:
            refused.add((p.name, side))
            continue
        got = reg.get(tree, p.name)
        assert got.hex() == float(limit).hex(), p.name
        assert reg.get(reg.set(tree, p.name, got), p.name) == got, p.name  # accepted again
    assert refused == {k for k in CROSS_FIELD_CONFLICTS if k[1] == side}


@pytest.mark.parametrize("side", SIDES)
def test_every_parameter_at_its_limit_saves_and_loads_bit_for_bit(tmp_path, side):
    reg, tree = ParamRegistry(), Tree()
    for p, limit in limits(side):  # all in one tree
        tree = reg.set(tree, p.name, limit)
    path = tmp_path / "limits.parm"
    save_file(path, reg.values(tree))
    loaded, unknown = apply_file(reg, Tree(), path)
    assert unknown == [] and bits(reg.values(loaded)) == bits(reg.values(tree))
    assert loaded == tree


@pytest.mark.parametrize("side", SIDES)
def test_every_limit_survives_a_float32_round_trip(side):
    """A GCS reads the limit as float32 and writes it back: accepted, at the limit or the
    float32 value inside it; a float32 step beyond is refused."""
    reg = ParamRegistry()
    for p, limit in limits(side):
        sent = float32(reg.get(reg.set(Tree(), p.name, limit), p.name))
        got = reg.get(reg.set(Tree(), p.name, sent), p.name)
        inside = p.lo <= sent <= p.hi
        assert got == (sent if inside else limit), p.name
        assert float32(got) == sent, p.name
        outward = np.float32(math.inf if side == "hi" else -math.inf)
        beyond = float(np.nextafter(np.float32(limit), outward))  # the next float32 out
        with pytest.raises(ParamError, match="allowed"):
            reg.set(Tree(), p.name, beyond)


@pytest.mark.parametrize("side", SIDES)
def test_a_gcs_writes_back_every_limit_it_read(gcs, side):
    """PARAM_SET of the limit, PARAM_REQUEST_READ, PARAM_SET of what was read: all accepted."""
    for p, limit in limits(side):
        default = read_param(gcs, p.name)
        assert_accepted(param_set(gcs, p.name, limit, p.mav_type), limit, p.name)
        assert_accepted(param_set(gcs, p.name, read_param(gcs, p.name), p.mav_type), limit, p.name)
        param_set(gcs, p.name, default, p.mav_type)


def assert_accepted(replies: list, value: float, name: str) -> None:
    """One PARAM_VALUE with ``value`` (as float32), no STATUSTEXT (a refusal's)."""
    assert [(m.get_type(), m.param_value) for m in replies] == [("PARAM_VALUE", float32(value))], name


def read_param(gcs, name: str) -> float:
    (reply,) = gcs.send(gcs.tx.param_request_read_encode(1, 1, name.encode(), -1))
    return reply.param_value


@pytest.mark.parametrize("name,value,text", [
    ("SIM_WIND_DIR", 7.0 * 180.0 / math.pi, "401.07045659157626"),
    ("ARMING_CHECK", 2147483647, "2147483647"),
    ("SIM_DIST_FN", -0.0, "-0.0"), ("SIM_MASS", 4.0, "4"), ("SIM_CT", 1e-05, "1e-05")])
def test_values_are_saved_exactly(tmp_path, name, value, text):
    path = tmp_path / "p.parm"
    save_file(path, {name: value})
    assert path.read_text() == f"{name} {text}\n"
    ((_, _, loaded),) = load_file(path)
    assert loaded.hex() == float(value).hex()


@given(st.sampled_from([p for p in DEFINITIONS if p.lo is not None and p.hi is not None]),
       st.floats(0.0, 1.0))
@settings(max_examples=300, deadline=None)
def test_any_value_saves_and_loads_bit_for_bit(tmp_path_factory, p, fraction):
    reg = ParamRegistry()
    value = p.lo + fraction * (p.hi - p.lo)
    if p.integer:
        value = round(value)
    if p.name in ("FRAME_CLASS", "FRAME_TYPE"):  # the pair must be in the frame table
        assume((value, 0) in FRAMES if p.name == "FRAME_CLASS" else (2, value) in FRAMES)
    if p.codes:  # a coded choice: one of its codes
        assume(value in p.codes)
    if p.name in ("SIM_GPS1_HZ", "SIM_GPS1_LAG_MS"):  # the lag must be shorter than the period
        lag_s, rate_hz = (0.1, value) if p.name == "SIM_GPS1_HZ" else (value / 1000.0, 5.0)
        assume(lag_s < 1.0 / rate_hz)
    tree = reg.set(Tree(), p.name, value)
    path = tmp_path_factory.mktemp("any") / "p.parm"
    save_file(path, reg.values(tree))
    loaded, _ = apply_file(reg, Tree(), path)
    assert bits(reg.values(loaded)) == bits(reg.values(tree))


def test_a_limit_scaled_to_the_wire_and_back_stays_in_the_field_range():
    """7 rad x 0.3 = 2.1 on the wire, and 2.1 / 0.3 = 7.000000000000001: still taken as 7."""
    p = define("WIND_DIR_X", "config.environment.wind_from_rad", scale=0.3)
    reg = ParamRegistry((p,))
    for side in SIDES:
        limit = getattr(p, side)
        assert limit / p.scale != p.field.metadata[side]  # what would be refused
        tree = reg.set(Tree(), p.name, limit)
        assert tree.config.environment.wind_from_rad == p.field.metadata[side]
        assert reg.get(tree, p.name) == limit
