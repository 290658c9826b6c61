"""``python -m ground_tools.robustness``: the command line end to end on one quick campaign, and
the report's summary over every campaign. Each campaign's own figures are checked by its own
tests (test_fuzz, test_signing, test_failsafes, test_nothing_lost, test_load, test_hostile),
which run it; this file does not run them again."""

from __future__ import annotations

import json
import subprocess
import sys

from ground_tools.robustness.cli import CAMPAIGNS, summary, text


def test_json_report_of_one_campaign():
    proc = subprocess.run([sys.executable, "-m", "ground_tools.robustness", "--json", "--only", "signing"],
                          capture_output=True, text=True, timeout=120)
    report = json.loads(proc.stdout)
    assert report["size"] == "ci" and set(report) == {"size", "signing", "seconds", "elapsed_s", "summary"}
    s = report["summary"]
    assert s["signing_tried"] > 10 and s["signing_failures"] == []
    assert s["signing_refused"] == report["signing"]["expected_refused"]
    assert s["ok"] and s["campaign_errors"] == [] and proc.returncode == 0


def _report(**changes) -> dict:
    """A report with every campaign, in the shapes the campaigns return."""
    r = {"size": "ci", "elapsed_s": 1.0,
         "fuzz": {"datagrams": 6000, "rejected": 900, "crashes": 0, "problems": []},
         "signing": {"tried": 19, "refused": 14, "failures": [], "expected_refused": 14},
         "failsafes": [{"scenario": "gcs loss", "outcome": "RTL", "ok": True}],
         "kill9": {"param_kills": 3, "param_files_valid": 3, "tlog": {"ok": True}},
         "load": {"flood": {"rate_held_per_s": 20000, "longest_step": {"late_fraction": 0.01, "ack_p99_ms": 2.0}},
                  "many_links": {"ok": True}},
         "hostile": {"scenarios": 9, "failures": [], "observations": {}}}
    r.update(changes)
    return r


def test_the_summary_of_every_campaign_and_what_makes_it_not_ok():
    assert set(CAMPAIGNS) <= set(_report())
    s = summary(_report())
    assert s["ok"] and s["campaign_errors"] == []
    assert (s["datagrams"], s["crashes"], s["signing_refused"], s["kill9_param_files_valid"]) == (6000, 0, 14, 3)
    assert s["failsafes"] == {"gcs loss": "RTL"} and s["hostile_scenarios"] == 9
    assert {"flood_rate_held_per_s", "flood_late_tick_fraction", "flood_ack_p99_ms", "links_ok"} <= set(s)
    assert "fuzz: 6000 datagrams, 900 rejected, 0 crashes" in text({**_report(), "summary": s})
    bad = [_report(fuzz={"datagrams": 1, "rejected": 0, "crashes": 1, "problems": []}),
           _report(signing={"tried": 1, "refused": 0, "failures": ["x"]}),
           _report(failsafes=[{"scenario": "battery", "outcome": "none", "ok": False}]),
           _report(kill9={"param_kills": 3, "param_files_valid": 2, "tlog": {"ok": True}}),
           _report(hostile={"scenarios": 9, "failures": ["2"], "observations": {}}),
           _report(load={"error": "OSError: no"})]
    for r in bad:
        assert not summary(r)["ok"], r
    assert summary(bad[-1])["campaign_errors"] == ["load"]


def test_help_and_a_bad_campaign_name():
    ok = subprocess.run([sys.executable, "-m", "ground_tools.robustness", "--help"],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "usage: python -m ground_tools.robustness" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "ground_tools.robustness", "--only", "nope"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "invalid choice" in bad.stderr
