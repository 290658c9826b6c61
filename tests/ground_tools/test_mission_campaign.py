"""Mission campaigns: a QGC plan flown in AUTO by whole autopilots, run by run, the rows the same
whatever the batching, the file's checks, and the sweep's command line end to end."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pytest

from ground_tools import cluster, montecarlo, sweep
from ground_tools.campaign import Campaign, draw
from mavhexa.core.params import ConfigError

HOME = (-35.363261, 149.16523, 584.0)
NORTH_10M = 10.0 / 111_195.0  # degrees of latitude in 10 m


def plan(items: list[dict]) -> dict:
    return {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "firmwareType": 3, "vehicleType": 2,
                        "plannedHomePosition": list(HOME), "items": items},
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2}}


def item(command: int, lat: float, lon: float, alt: float, frame: int = 3) -> dict:
    return {"type": "SimpleItem", "autoContinue": True, "command": command, "frame": frame,
            "params": [0, 0, 0, None, lat, lon, alt]}


#: take off to 8 m, fly 10 m north, land there
OUT_AND_LAND = [item(22, HOME[0], HOME[1], 8.0), item(16, HOME[0] + NORTH_10M, HOME[1], 8.0),
                item(21, 0, 0, 0)]  # lat, lon 0: where it is


@pytest.fixture
def mission_file(tmp_path) -> Path:
    path = tmp_path / "out_and_land.plan"
    path.write_text(json.dumps(plan(OUT_AND_LAND)))
    return path


def campaign_of(tmp_path: Path, text: str) -> Campaign:
    (tmp_path / "c.toml").write_text(text)
    args = argparse.Namespace(campaign=tmp_path / "c.toml", runs=None, seed=None, seconds=None,
                              mission=None)
    return cluster.campaign_of(args)


def test_a_mission_campaign_flies_the_plan_to_its_end_in_each_run(tmp_path, mission_file):
    cp = campaign_of(tmp_path, f'mission = "{mission_file.name}"\nruns = 3\nseconds = 60\n'
                               'configs = ["smc", "pid"]\n[spread]\nrotor_failure_prob = 0.0\n')
    assert len(cp.mission) == 3 and cp.mission_home == HOME
    for name in ("smc", "pid"):
        rows = montecarlo.fly(cp, name, [0, 1, 2])
        for row in rows:
            assert row["completed"] and row["final_mode"] == "AUTO", row  # landed in AUTO
            assert 10.0 < row["mission_s"] < 60.0  # climb, 10 m, descend at 0.5 m/s from 8 m
            assert 0.0 < row["track_rms_m"] < 0.3 and row["track_peak_m"] < 1.5
            assert not row["lost_control"] and not row["crashed"] and row["nan_rejects"] == 0
            assert row["chattering"] < 1.0  # the descent's rotor commands do not ripple
            assert row["run"] in (0, 1, 2) and row["config"] == name
            assert set(draw(cp, row["run"]).values) <= set(row)


def test_mission_rows_are_the_same_whatever_the_batching(tmp_path, mission_file):
    cp = campaign_of(tmp_path, f'mission = "{mission_file.name}"\nseconds = 40\n'
                               '[spread]\nrotor_failure_prob = 0.5\n')
    together = montecarlo.fly(cp, "smc", [0, 1, 2, 3])
    apart = montecarlo.fly(cp, "smc", [2]) + montecarlo.fly(cp, "smc", [3, 0, 1])
    key = lambda r: r["run"]  # noqa: E731
    a, b = sorted(together, key=key), sorted(apart, key=key)
    assert [json.dumps(r, sort_keys=True, default=str) for r in a] == \
           [json.dumps(r, sort_keys=True, default=str) for r in b]


def test_a_rotor_failure_or_too_little_time_shows_in_the_row(tmp_path, mission_file):
    cp = campaign_of(tmp_path, f'mission = "{mission_file.name}"\nseconds = 8\n')
    (row,) = montecarlo.fly(cp, "smc", [0])
    assert not row["completed"] and math.isnan(row["mission_s"]) and row["final_mode"] == "AUTO"
    failing = campaign_of(tmp_path, f'mission = "{mission_file.name}"\nseconds = 40\n'
                                    '[spread]\nrotor_failure_prob = 1.0\n')
    (row,) = montecarlo.fly(failing, "smc", [0])
    assert row["failed_rotor"] >= 0 and 4.0 <= row["failure_t_s"] <= 36.0
    assert row["nan_rejects"] == 0  # whatever the failure did to the flight, it stayed finite


@pytest.mark.parametrize("text, error", [
    ('mission = "missing.plan"', "mission: cannot read"),
    ('mission = "m.plan"\nschedule = [[0, 0, 0, 10, 0]]', "mission and schedule exclude each other"),
    ('mission = "no_takeoff.plan"', "first navigation item must be a takeoff"),
    ('mission = "bad_item.plan"', "mission item 2: "),
    ('mission = 3', "mission must name a mission file"),
])
def test_a_bad_mission_gets_an_error_naming_it(tmp_path, text, error):
    (tmp_path / "m.plan").write_text(json.dumps(plan(OUT_AND_LAND)))
    (tmp_path / "no_takeoff.plan").write_text(json.dumps(plan(OUT_AND_LAND[1:])))
    bad = [OUT_AND_LAND[0], item(16, 95.0, HOME[1], 8.0)]  # latitude out of range
    (tmp_path / "bad_item.plan").write_text(json.dumps(plan(bad)))
    with pytest.raises(ConfigError, match=error):
        campaign_of(tmp_path, text)


def test_the_sweep_flies_a_mission_on_a_local_cluster(tmp_path, mission_file, capsys):
    out = tmp_path / "out"
    status = sweep.main(["--mission", str(mission_file), "--runs", "4", "--seconds", "40",
                         "--configs", "smc", "--workers", "1", "--out", str(out), "--json"])
    assert status == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    s = summary["configs"]["smc"]
    assert s["completed_frac"] == 1.0 and s["lost_control_frac"] == 0.0
    for m in ("track_rms_m", "track_peak_m", "mission_s", "chattering"):
        assert 0.0 < s[m]["p50"] <= s[m]["p95"] <= s[m]["max"], m
    assert summary["runs"] == 4 and summary["vehicle_steps"] < 4 * 40 * 400  # each until its end
    assert (out / "runs.csv").read_text().count("\n") == 5
    assert all(Path(p).stat().st_size > 10_000 for p in summary["paths"]["figures"])
