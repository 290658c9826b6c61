"""Monte Carlo campaigns: the campaign file's checks, what each run draws, and the batch runner's
rows, which are the paper scenario's metrics of each run, the same whatever the batching."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ground_tools import montecarlo
from ground_tools import paper_scenario as ps
from ground_tools.campaign import Campaign, draw
from mavhexa.core.params import ConfigError

SHORT = {"seconds": 20.0}


@pytest.mark.parametrize("data, key", [
    ({"spred": {}}, "spred"),
    ({"spread": {"mass_pct": -5}}, "spread.mass_pct"),
    ({"spread": {"wind_speed_m_s": "fast"}}, "spread.wind_speed_m_s"),
    ({"configs": ["smc", "nope"]}, "configs"),
    ({"configs": "smc"}, "configs"),
    ({"runs": 0}, "runs"),
    ({"seconds": 2.0}, "seconds"),
    ({"schedule": [[1, 0, 0, 10, 0]]}, r"schedule\[0\]"),
    ({"schedule": [[0, 0, 0, 10, 0], [0, 0, 0, 12, 0]]}, r"schedule\[1\]"),
    ({"schedule": [[0, 0, 0, 10]]}, r"schedule\[0\]"),
    ({"schedule": [[0, 0, 0, 900, 0]]}, r"schedule\[0\]"),
    ({"config": {"mine": {"smc": {"z": {"k": -1}}}}, "configs": ["mine"]}, "config.mine.smc.z.k"),
    ({"config": {"mine": {"smc": {}}}, "configs": ["other"]}, "configs"),
])
def test_a_bad_campaign_names_the_key(data, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        Campaign.from_dict(data)


def test_a_run_draws_from_its_own_seed_and_every_configuration_shares_it():
    cp = Campaign.from_dict({"spread": {"rotor_failure_prob": 1.0}})
    a, b = draw(cp, 5), draw(cp, 5)
    assert a == b and draw(cp, 6).values != a.values
    assert draw(Campaign.from_dict({"seed": 2}), 5).values != draw(Campaign(), 5).values
    assert 0 <= a.failure[0] < 6 and 0.1 * cp.seconds <= a.failure[1] <= 0.9 * cp.seconds
    smc, truth = cp.configs_of("smc", a)
    pid, pid_truth = cp.configs_of("pid", a)
    assert smc.environment == pid.environment and truth.airframe == pid_truth.airframe
    assert truth.airframe.mass_kg == pytest.approx(smc.airframe.mass_kg * a.scales["mass"])
    assert abs(a.scales["mass"] - 1.0) <= 0.2 and smc.airframe.mass_kg == 4.0  # the controller's


@pytest.mark.parametrize("failure_prob", [0.0, 1.0])
def test_rows_are_the_paper_scenarios_metrics_of_each_run(failure_prob):
    """The same run flown alone by the paper scenario (its rotor failure too) has the same
    metrics."""
    cp = Campaign.from_dict({**SHORT, "runs": 2, "spread": {"rotor_failure_prob": failure_prob}})
    rows = montecarlo.fly(cp, "smc", [0, 1])
    for row in rows:
        d = draw(cp, row["run"])
        assert (d.failure is not None) == (failure_prob == 1.0)
        config, truth = cp.configs_of("smc", d)
        m = ps.metrics(ps.fly("smc", cp.seconds, d.env_seed, config, truth, failure=d.failure))
        for name in montecarlo.METRICS:
            assert row[name] == pytest.approx(m[name], rel=1e-12, abs=1e-15), name
        assert row["nan_rejects"] == 0
        if d.failure is None:
            assert not row["lost_control"] and not row["crashed"]


def test_the_same_rows_whatever_the_batching():
    cp = Campaign.from_dict({**SHORT, "runs": 4, "spread": {"rotor_failure_prob": 0.5,
                                                            "cg_offset_m": 0.02}})
    together = montecarlo.fly(cp, "sta", [0, 1, 2, 3])
    apart = montecarlo.fly(cp, "sta", [2]) + montecarlo.fly(cp, "sta", [3, 0]) + montecarlo.fly(cp, "sta", [1])
    assert sorted(apart, key=lambda r: r["run"]) == together
    assert any(r["failed_rotor"] >= 0 for r in together)
    assert all(0.0 <= r["cg_offset_m"] <= 0.02 for r in together) and any(r["cg_offset_m"] > 0 for r in together)
    assert all(math.isfinite(r["alt_rms_m"]) for r in together)


def test_a_campaign_of_its_own_schedule_and_configuration():
    # A set-point schedule and a configuration table of the campaign's own: the rows are the
    # errors of the same flights flown alone.
    schedule = [[0, 0, 0, 5, 0], [8, 2, -1, 6, 30], [14, 2, -1, 6, -30]]
    cp = Campaign.from_dict({"seconds": 20.0, "runs": 1, "schedule": schedule,
                             "configs": ["stiff", "pid"],
                             "config": {"stiff": {"smc": {"z": {"k": 3.0}, "switching": "sat"}}}})
    assert cp.configs_of("stiff", draw(cp, 0))[0].smc.z.k == 3.0
    for name in cp.configs:
        (row,) = montecarlo.fly(cp, name, [0])
        d = draw(cp, 0)
        config, truth = cp.configs_of(name, d)
        run = ps.fly(name, cp.seconds, d.env_seed, config, truth, schedule=cp.schedule)
        assert abs(-run.pos[-1, 2] - 6.0) < 0.3 and abs(run.pos[-1, 0] - 2.0) < 0.3, name
        hold = ps.hold_mask(run.t, cp.schedule)
        err = run.pos[hold] - run.sp_pos[hold]
        yaw = np.degrees(np.angle(np.exp(1j * (run.euler[hold, 2] - run.yaw_sp[hold]))))
        assert row["alt_rms_m"] == pytest.approx(np.sqrt(np.mean(err[:, 2] ** 2)), rel=1e-9)
        assert row["horiz_rms_m"] == pytest.approx(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2)), rel=1e-9)
        assert row["yaw_rms_deg"] == pytest.approx(np.sqrt(np.mean(yaw ** 2)), rel=1e-9)


def test_a_config_file_named_by_the_campaign(tmp_path):
    import argparse

    from ground_tools import cluster
    (tmp_path / "tuned.toml").write_text("[smc.z]\nk = 2.5\n")
    (tmp_path / "c.toml").write_text('configs = ["smc", "tuned.toml"]\nruns = 3\n')
    args = argparse.Namespace(campaign=tmp_path / "c.toml", runs=None, seed=None, seconds=None,
                              mission=None)
    cp = cluster.campaign_of(args)
    assert cp.configs == ("smc", "tuned.toml") and cp.runs == 3
    assert cp.configs_of("tuned.toml", draw(cp, 0))[0].smc.z.k == 2.5
    (tmp_path / "c.toml").write_text('configs = ["gone.toml"]\n')
    with pytest.raises(ConfigError, match="configs: cannot read config"):
        cluster.campaign_of(args)
