"""The gain tuner: its cost, a tiny study on a Dask cluster that writes a config the vehicle
loads, the same study from the same seed, and a study resumed from its storage."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ground_tools import tune
from mavhexa.core.params import Config
from mavhexa.shell.configfile import load_config, load_tree
from tests.ground_tools.test_sweep import ENV, ROOT, TIMEOUT_S, dask_cluster, free_port  # noqa: F401 (a fixture)

TINY = ("--vehicles", "4", "--seconds", "12", "--parallel", "2")


def run_tune(address: str, *args: str) -> dict:
    done = subprocess.run([sys.executable, "-m", "ground_tools.tune", *TINY, "--scheduler", address,
                           "--json", *args], cwd=ROOT, env=ENV, capture_output=True, text=True,
                          timeout=TIMEOUT_S, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def tiny(dask_cluster, tmp_path_factory):  # noqa: F811 (the fixture imported above)
    """Four trials of the smc gains, seed 3."""
    out = tmp_path_factory.mktemp("tune") / "tuned.toml"
    return out, run_tune(dask_cluster[0], "--trials", "4", "--seed", "3", "--out", str(out))


def test_a_run_costs_its_errors_in_metres_and_a_failure_ten():
    row = {"alt_rms_m": 0.03, "horiz_rms_m": 0.02, "yaw_rms_deg": 0.5, "chattering": 0.1,
           "saturation_frac": 0.01, "lost_control": False, "crashed": False, "nan_rejects": 0}
    assert tune.cost(row) == pytest.approx(0.03 + 0.02 + 0.05 + 0.01 + 0.01)
    assert tune.cost({**row, "crashed": True}) == tune.cost({**row, "alt_rms_m": float("nan")}) == 10.0
    assert tune.score([{**row, "alt_rms_m": a} for a in range(101)]) == pytest.approx(95.0 + tune.cost(row) - 0.03)


def test_the_space_is_the_gains_around_their_defaults_within_their_ranges():
    space = tune.space("sta")
    assert set(space) == {f"{g}.{f}" for g in tune.GROUPS for f in ("lam", "k1", "k2")}
    for key, value in tune.default_params("sta").items():
        assert space[key].log and space[key].low * tune.SPAN == pytest.approx(value) == space[key].high / tune.SPAN
    gains = tune.overrides({"rp.k": 41.23456, "z.lam": 1.5})
    assert gains == {"smc": {"roll": {"k": 41.23}, "pitch": {"k": 41.23}, "z": {"lam": 1.5}}}


def test_a_tiny_study_writes_a_config_that_flies_its_best_gains(tiny):
    out, result = tiny
    assert result["trials"] == result["new_trials"] == 4 and result["vehicles"] == 4
    assert result["default"]["trial"] == 0 and result["best"]["value"] <= result["default"]["value"]
    config = load_config(out)
    assert load_tree(out).config.smc == config.smc  # what `mavhexa --config` flies
    for axis, gains in result["best"]["gains"]["smc"].items():
        for name, value in gains.items():
            assert getattr(getattr(config.smc, axis), name) == value
    assert config.smc.feedforward == "estimated" and config.environment == Config().environment
    flown = subprocess.run([sys.executable, "-m", "mavhexa", "--config", str(out), "--duration", "1",
                            "--speedup", "max", "--no-ws", "--link", f"udpout:127.0.0.1:{free_port()}"],
                           cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=TIMEOUT_S,
                           check=False)
    assert flown.returncode == 0 and "1.0 s simulated" in flown.stderr + flown.stdout, flown.stderr


def test_the_same_seed_gives_the_same_study_whatever_the_batching(tiny, dask_cluster, tmp_path):  # noqa: F811
    again = run_tune(dask_cluster[0], "--trials", "4", "--seed", "3", "--batch", "1",
                     "--out", str(tmp_path / "again.toml"))
    assert again["best"] == tiny[1]["best"]
    assert (tmp_path / "again.toml").read_text() == tiny[0].read_text()


def test_a_study_resumes_from_its_storage(dask_cluster, tmp_path):  # noqa: F811
    import optuna

    storage = str(tmp_path / "study.log")
    first = run_tune(dask_cluster[0], "--trials", "2", "--storage", storage, "--out", str(tmp_path / "a.toml"))
    second = run_tune(dask_cluster[0], "--trials", "4", "--storage", storage, "--out", str(tmp_path / "b.toml"))
    assert (first["trials"], first["new_trials"], second["trials"], second["new_trials"]) == (2, 2, 4, 2)
    study = optuna.load_study(study_name="tune-smc", storage=tune.storage_of(storage))
    assert [t.number for t in study.trials] == [0, 1, 2, 3]
    assert [t.user_attrs.get("default", False) for t in study.trials] == [True, False, False, False]
    assert second["best"]["value"] == min(t.value for t in study.trials)


def test_cma_es_tunes_the_super_twisting_gains(dask_cluster, tmp_path):  # noqa: F811
    result = run_tune(dask_cluster[0], "--law", "sta", "--sampler", "cmaes", "--trials", "3",
                      "--out", str(tmp_path / "sta.toml"))
    config = load_config(tmp_path / "sta.toml")
    assert config.smc.z.law == "sta" and set(result["best"]["gains"]["smc"]["z"]) == {"lam", "k1", "k2"}
    assert config.smc.z.k2 == result["best"]["gains"]["smc"]["z"]["k2"]


@pytest.mark.parametrize("args, key", [(["--trials", "0"], "--trials"), (["--vehicles", "0"], "runs"),
                                       (["--law", "pid"], "--law"), (["--seed", "-1"], "seed")])
def test_a_bad_option_exits_2_naming_it(capsys, args, key):
    try:
        status = tune.main(args)
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1 and key in err, err
