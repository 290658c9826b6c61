"""Monte Carlo campaigns: the campaign file's checks, what each run draws, and the batch runner's
rows, which are the paper scenario's metrics of each run, the same whatever the batching."""

from __future__ import annotations

import math

import pytest

from ground_tools import montecarlo
from ground_tools import paper_scenario as ps
from ground_tools.campaign import Campaign, configs_of, draw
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
    smc, truth = configs_of("smc", a)
    pid, pid_truth = configs_of("pid", a)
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
        config, truth = configs_of("smc", d)
        m = ps.metrics(ps.fly("smc", cp.seconds, d.env_seed, config, truth, failure=d.failure))
        for name in montecarlo.METRICS:
            assert row[name] == pytest.approx(m[name], rel=1e-12, abs=1e-15), name
        assert row["nan_rejects"] == 0
        if d.failure is None:
            assert not row["lost_control"] and not row["crashed"]


def test_the_same_rows_whatever_the_batching():
    cp = Campaign.from_dict({**SHORT, "runs": 4, "spread": {"rotor_failure_prob": 0.5}})
    together = montecarlo.fly(cp, "sta", [0, 1, 2, 3])
    apart = montecarlo.fly(cp, "sta", [2]) + montecarlo.fly(cp, "sta", [3, 0]) + montecarlo.fly(cp, "sta", [1])
    assert sorted(apart, key=lambda r: r["run"]) == together
    assert any(r["failed_rotor"] >= 0 for r in together)
    assert all(math.isfinite(r["alt_rms_m"]) for r in together)
