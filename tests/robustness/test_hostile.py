"""The hostile-peer campaign at its CI size: one test per finding of the hostile review, each
asserting what the vehicle must now do. The campaign runs once for the module (about 30 s; the
scenarios run side by side, each with its own vehicle on free loopback ports); the assertions
are about behaviour only -- what was refused, answered, saved, kept -- never about timing."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness import hostile
from mavhexa.core.autopilot import ratelimit
from mavhexa.core.autopilot.params import ParamRegistry
from mavhexa.shell.udp import PEERS_MAX

M = mavlink
PARAMS = len(ParamRegistry())


@pytest.fixture(scope="module")
def report():
    return hostile.campaign(full=False)


def entry(report, name: str) -> dict:
    e = report[name]
    assert e["ok"], (e["problems"], e)
    assert e["problems"] == []
    return e


@pytest.mark.slow
def test_every_finding_has_a_scenario_and_none_failed(report):
    assert set(hostile.ORDER) <= set(report)
    assert report["scenarios"] == len(hostile.ORDER) == 9
    assert report["failures"] == [], {n: report[n]["problems"] for n in report["failures"]}
    keys = {"scenario", "finding", "ok", "problems", "seconds"}
    assert all(keys <= set(report[n]) for n in hostile.ORDER)


@pytest.mark.slow
def test_1_setup_signing_beyond_48_bits_is_refused_and_the_vehicle_goes_on(report):
    e = entry(report, "setup_signing_48bit")
    assert "not from a trusted link" in e["stranger_text"]
    assert "beyond 48 bits" in e["trusted_text"]
    assert e["process_alive"] and e["heartbeats_in_2_s"] >= 1
    assert e["internal_faults"] == 0 and e["still_keyless"]
    assert e["vehicle_exit_status"] == 0 and e["vehicle_tracebacks"] == 0


@pytest.mark.slow
def test_2_a_stranger_cannot_lock_the_owner_out(report):
    e = entry(report, "setup_signing_lockout")
    assert e["stranger_refused"] == e["stranger_attempts"] == 7
    assert e["refused_frames_counted_errors_count2"] >= 6
    assert e["operator_accepted"] == e["operator_commands"] == 4
    assert e["key_set_over_trusted_link"] and e["cleared_over_trusted_link"]


@pytest.mark.slow
def test_3_write_failures_are_told_block_arming_and_recover(report):
    e = entry(report, "write_failures")
    if e["disk"].startswith("tmpfs"):
        disk = e["full_disk"]
        ground, air = disk["on_the_ground"], disk["in_flight"]
        for episode in (ground, air):
            assert episode["log_text"].startswith("Log write failed: ")
            assert episode["params_text"].startswith("Parameters write failed: ")
            assert episode["log_recovered_s"] is not None and episode["params_recovered_s"] is not None
        assert ground["arm_result"] != M.MAV_RESULT_ACCEPTED
        assert "Log not writable" in ground["prearm_text"]
        assert "Parameters not writable" in ground["prearm_text"]
        assert air["still_flying"] and air["flew_on_s_sim"] > 0
        assert ground["params_file_value"] == 11.0 and air["params_file_value"] == 12.0
        assert disk["exit_status"] == 0 and disk["tlog_bad_records"] == 0 and disk["params_file_whole"]
    else:  # no mount: --log /dev/full
        assert e["dev_full"]["still_flying"] and e["dev_full"]["arm_result"] != M.MAV_RESULT_ACCEPTED
    folder = e["removed_folder"]
    assert folder["text"].startswith("Parameters write failed: ") and folder["alive_while_failing"]
    assert folder["arm_result"] != M.MAV_RESULT_ACCEPTED
    assert "Parameters not writable" in folder["prearm_text"]
    assert folder["recovered_s"] is not None and folder["file_value"] == 13.0
    assert folder["arm_after_recovery"] == M.MAV_RESULT_ACCEPTED


@pytest.mark.slow
def test_4_strangers_never_push_the_gcs_off_its_link(report):
    e = entry(report, "peer_table")
    variants = {v["variant"]: v for v in e["variants"]}
    assert set(variants) == {"junk", "valid", "junk signed", "valid signed"}
    for v in variants.values():
        assert v["ok"], v
        assert v["interval_kept"] and v["message_interval_us"] == hostile.VFR_HUD_US
        assert v["download_complete"] and v["params_received"] == v["params_count"] == PARAMS
        assert v["attitude_received"] > 0
    assert variants["junk"]["attackers_admitted"] == variants["junk signed"]["attackers_admitted"] == 0
    assert variants["valid"]["attackers_admitted"] == PEERS_MAX - 1  # the GCS holds the 16th place
    assert variants["valid"]["refused_counted"]["errors_count3"] > 0
    assert variants["valid signed"]["attackers_admitted"] == 0
    assert variants["valid signed"]["refused_counted"]["errors_count2"] > 0


@pytest.mark.slow
def test_5_only_sysid_mygcs_keeps_the_gcs_failsafe_quiet(report):
    e = entry(report, "gcs_failsafe_sysid")
    dead = e["qgc_dies"]
    timeout = e["fs_gcs_timeout_s"]
    assert dead["mode"] == "RTL" and timeout <= dead["action_after_qgc_s"] <= timeout + 1
    script = e["sysid_mygcs_245"]
    assert script["mode"] == "GUIDED" and script["action_after_qgc_s"] is None
    assert script["then_script_stops"]["mode"] == "RTL"


@pytest.mark.slow
def test_6_texts_a_peer_triggers_are_rate_limited_and_every_request_answered(report):
    e = entry(report, "statustext_flood")
    assert e["command_acks"] == 2000 and 1 <= e["operator_warnings"] <= 3
    assert e["operator_unknown_texts"] <= e["unknown_texts_bound"] < 500
    assert e["operator_unknown_texts"] >= 1 and e["paced_reads_answered"] == 20
    assert e["param_values"] == 500 and e["operator_refused_texts"] <= e["refused_texts_bound"]
    assert e["operator_unknown_texts"] <= ratelimit.BURST + ratelimit.RATE_HZ * e["unknown_s"] + 1


@pytest.mark.slow
def test_7_a_param_set_flood_is_saved_whole_and_newest(report):
    e = entry(report, "param_save_load")
    saved, plain = e["with_params"], e["without_params"]
    assert saved["file_whole"]
    assert saved["file_value"] == saved["newest_sent"] == hostile.FLOOD_BASE + saved["sent"]
    assert saved["sent"] == plain["sent"] == 2000
    for run in (saved, plain):
        assert run["exit_status"] == 0 and run["ticks"] > 0 and run["vehicle_tracebacks"] == 0
        assert isinstance(run["late_fraction"], float)  # a figure, not a check


@pytest.mark.slow
def test_8_every_parameter_at_its_limits_survives_a_restart(report):
    e = entry(report, "param_file_roundtrip")
    assert e["mismatches"] == 0
    assert [r["round"] for r in e["rounds"]] == ["lo", "hi"]
    for r in e["rounds"]:
        assert r["restart"] == "running" and r["stop_exit_status"] == 0
        assert r["set"] == PARAMS and r["compared"] + len(r["refused"]) == PARAMS
        assert r["refused_kept_wrong"] == []
    assert e["last_exit_status"] == 0


@pytest.mark.slow
def test_9_the_dashboard_survives_huge_numbers_and_idle_connections(report):
    e = entry(report, "dashboard")
    assert e["huge_number_reply"]["type"] == "error" and e["connection_kept"]
    assert e["idle_opened"] == hostile.IDLE_CONNECTIONS and e["vehicle_fd_limit"] == hostile.CHILD_FD_LIMIT
    assert e["param_saved"] and e["write_failed_text"] is None
    assert e["new_websocket_after_s"] is not None and e["alive"] and e["heartbeats_after"] >= 1
    assert not e["overflow_error_logged"] and not e["too_many_open_files_logged"]


@pytest.mark.slow
def test_the_report_summary_counts_the_scenarios(report):
    from ground_tools.robustness.cli import summary
    s = summary({"hostile": report})
    assert s["hostile_scenarios"] == 9 and s["hostile_failures"] == [] and s["ok"]


def test_text_chunks_are_joined():
    peer = hostile.Peer("t")
    try:
        long = "x" * 50 + "y" * 50 + "end"
        for seq, start in enumerate(range(0, len(long), 50)):
            peer._record(M.MAVLink_statustext_message(4, long[start:start + 50].encode(), 7, seq), b"")
        peer._record(M.MAVLink_statustext_message(4, b"short", 0, 0), b"")
        assert [t for _, t in peer.texts] == [long, "short"]
    finally:
        peer.close()


def test_the_flooder_refuses_unbounded_runs():
    for bad in (["--rate", "1e6", "--seconds", "1"], ["--rate", "10", "--seconds", "1000"]):
        with pytest.raises(SystemExit) as exc:
            hostile.main(["--param-flood", "9", *bad])
        assert exc.value.code == 2
