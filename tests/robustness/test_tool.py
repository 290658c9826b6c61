"""``python -m ground_tools.robustness --json`` at the CI size: the report's shape and the
invariants that never depend on timing (no crash, every check right)."""

from __future__ import annotations

import json
import subprocess
import sys

from ground_tools.robustness.cli import CAMPAIGNS


def test_ci_size_report_has_every_figure_and_no_crash():
    proc = subprocess.run([sys.executable, "-m", "ground_tools.robustness", "--json"],
                          capture_output=True, text=True, timeout=300)
    report = json.loads(proc.stdout)
    assert set(CAMPAIGNS) <= set(report) and report["size"] == "ci"
    s = report["summary"]
    assert s["campaign_errors"] == [], [report[n] for n in s["campaign_errors"]]
    assert s["crashes"] == 0 and s["fuzz_problems"] == [] and s["datagrams"] >= 5000, report["fuzz"]
    assert 0 < s["rejected"] < s["datagrams"]
    assert s["signing_tried"] > 10 and s["signing_failures"] == []
    assert s["signing_refused"] == report["signing"]["expected_refused"]
    assert len(s["failsafes"]) == len(report["failsafes"]) >= 15
    assert s["failsafes_not_ok"] == [], [r for r in report["failsafes"] if not r["ok"]]
    assert all({"scenario", "outcome", "ok"} <= set(r) for r in report["failsafes"])
    assert s["kill9_param_files_valid"] == s["kill9_param_kills"] > 0 and s["kill9_tlog_ok"], report["kill9"]
    flood = report["load"]["flood"]
    assert {"rate_held_per_s", "longest_step", "steps"} <= set(flood)
    assert all({"late_fraction", "ack_p99_ms", "attitude_max_gap_ms", "sent", "handled"} <= set(step)
               for step in flood["steps"])
    assert {"flood_rate_held_per_s", "flood_late_tick_fraction", "flood_ack_p99_ms"} <= set(s)
    assert report["load"]["many_links"]["links"] == 20
    assert s["hostile_scenarios"] == report["hostile"]["scenarios"] == 9
    assert s["hostile_failures"] == [], {n: report["hostile"][n]["problems"] for n in s["hostile_failures"]}
    assert s["ok"] and proc.returncode == 0


def test_help_and_a_bad_campaign_name():
    ok = subprocess.run([sys.executable, "-m", "ground_tools.robustness", "--help"],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "usage: python -m ground_tools.robustness" in ok.stdout
    bad = subprocess.run([sys.executable, "-m", "ground_tools.robustness", "--only", "nope"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "invalid choice" in bad.stderr
