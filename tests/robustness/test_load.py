"""Load, on loopback: a flood from a second process, and 20 GCS links at once. Bounded in
count and time; the assertions are about behaviour (telemetry never stops, commands are
answered, excess input is shed), with generous bounds for a busy 2-core machine."""

from __future__ import annotations

from ground_tools.robustness import load


def test_a_20000_per_s_flood_is_shed_while_ticks_telemetry_and_acks_go_on():
    r = load.flood_step(20000, 2.0)
    assert r["sent"] == 40000 and r["sent_per_s"] > 15000, r
    assert r["probes_lost"] == 0 and r["acks"] > 20, r          # every probe command answered
    assert r["attitude_max_gap_ms"] < 500, r                     # telemetry never stopped
    assert r["late_fraction"] < 0.05 and r["slips"] == 0, r       # the control loop kept its pace
    assert r["handled"] + r["shed_by_inbox"] + r["shed_by_kernel"] >= r["sent"] - 10, r
    if r["shed_by_inbox"] + r["shed_by_kernel"] > 100:  # what was shed is told in SYS_STATUS
        assert r["shed_reported"] > 0, r


def test_twenty_gcs_links_each_get_their_streams_and_answers():
    r = load.many_links(20, seconds=2.0)
    assert r["ok"] and r["acked"] == 20 and r["attitude_hz_min"] > 12, r


def test_the_flooder_refuses_unbounded_runs():
    assert load.main(["--flood", "9", "--rate", "1", "--seconds", "0.001"]) == 0
    for bad in (["--rate", "1e6", "--seconds", "1"], ["--rate", "10", "--seconds", "1000"]):
        try:
            load.main(["--flood", "9", *bad])
        except SystemExit as exc:
            assert exc.code == 2
        else:
            raise AssertionError(bad)
