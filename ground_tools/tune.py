"""Tune the sliding-mode gains for the bad cases of a Monte Carlo campaign, with optuna.

    python -m ground_tools.tune [CAMPAIGN.toml] [--law smc|sta] [--trials 50] [--vehicles 200]
        [--sampler tpe|cmaes] [--seed N] [--storage FILE] [--workers N | --scheduler ADDRESS]
        [--out tuned.toml] [--holdout-seed N] [--json]

Every trial flies the same ``--vehicles`` runs of the campaign (common random numbers: each set
of gains is judged on the same weather and the same airframes), costs each run (``cost``) and
scores the trial by the 95th percentile of the costs. Trials run several at a time on the Dask
cluster (ask and tell, ``--parallel`` per generation); the best gains are written as a config
file that ``mavhexa --config tuned.toml`` flies. ``--holdout-seed`` flies the default and the
tuned gains on another seed's draws afterwards, for an honest comparison.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ground_tools import cluster, sweep
from ground_tools.campaign import Campaign, merged
from ground_tools.paper_scenario import CONFIGS
from mavhexa.core.params import AxisGains, Config, ConfigError

#: gains searched together: the vehicle is symmetric in x/y and, nominally, in roll/pitch
GROUPS = {"xy": ("x", "y"), "z": ("z",), "rp": ("roll", "pitch"), "yaw": ("yaw",)}
#: the gains searched per law (the boundary layer phi and the observers stay as they are)
FIELDS = {"smc": ("lam", "k"), "sta": ("lam", "k1", "k2")}
SPAN = 4.0  # each gain is searched in [default / SPAN, default * SPAN], log-scaled, within its range
DIGITS = 4  # significant digits a gain is flown and written with

# the cost of a run, in metres of error: altitude RMS + horizontal RMS + yaw RMS at 0.1 m per
# degree + chattering at 0.1 m per unit (mean |d omega_cmd / dt| over the hover speed, 1/s) +
# the saturated fraction of ticks at 1 m per unit; a run that lost control, crashed or met a NaN
# costs FAILED_M
YAW_M_PER_DEG = 0.1
CHATTERING_M = 0.1
SATURATION_M = 1.0
FAILED_M = 10.0
QUANTILE = 95.0  # a trial's value: this percentile of its runs' costs


def cost(row: Mapping[str, Any]) -> float:
    """One run's cost (m, see the module's constants)."""
    value = (row["alt_rms_m"] + row["horiz_rms_m"] + YAW_M_PER_DEG * row["yaw_rms_deg"]
             + CHATTERING_M * row["chattering"] + SATURATION_M * row["saturation_frac"])
    failed = row["lost_control"] or row["crashed"] or row["nan_rejects"] > 0
    return FAILED_M if failed or not math.isfinite(value) else float(value)


def score(rows: list[Mapping[str, Any]]) -> float:
    """A trial's value: the QUANTILE-th percentile of its runs' costs."""
    return float(np.percentile([cost(r) for r in rows], QUANTILE))


def space(law: str) -> dict[str, Any]:
    """The search space of ``law``: ``group.field`` -> a log-uniform distribution around the
    default gain (the first axis of the group's), within the field's allowed range."""
    from optuna.distributions import FloatDistribution

    base = Config.from_dict(CONFIGS[law]).smc
    limits = {f.name: (f.metadata["lo"], f.metadata["hi"]) for f in dataclasses.fields(AxisGains)}
    out = {}
    for group, axes in GROUPS.items():
        for name in FIELDS[law]:
            default = getattr(getattr(base, axes[0]), name)
            lo, hi = limits[name]
            out[f"{group}.{name}"] = FloatDistribution(max(lo, default / SPAN), min(hi, default * SPAN),
                                                       log=True)
    return out


def default_params(law: str) -> dict[str, float]:
    """The default gains of ``law`` as a point of its space."""
    base = Config.from_dict(CONFIGS[law]).smc
    return {key: getattr(getattr(base, GROUPS[key.split(".")[0]][0]), key.split(".")[1])
            for key in space(law)}


def round_sig(x: float, digits: int = DIGITS) -> float:
    """``x`` to ``digits`` significant digits."""
    return float(f"{x:.{digits - 1}e}")


def overrides(params: Mapping[str, float]) -> dict[str, Any]:
    """A point of the space as config tables, e.g. ``{"smc": {"x": {"lam": 1.2}, ...}}``."""
    axes: dict[str, dict[str, float]] = {}
    for key, value in params.items():
        group, name = key.split(".")
        for axis in GROUPS[group]:
            axes.setdefault(axis, {})[name] = round_sig(value)
    return {"smc": axes}


# ---------------------------------------------------------------------------- the config file


def toml_value(v: Any) -> str:
    """A scalar as TOML."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"{v!r} has no TOML form here")
    return repr(v)


def toml_text(tree: Mapping[str, Any], comments: list[str]) -> str:
    """Nested tables of scalars as TOML, after ``# comments``."""
    lines = [f"# {c}" for c in comments]

    def table(path: list[str], d: Mapping[str, Any]) -> None:
        scalars = [(k, v) for k, v in d.items() if not isinstance(v, Mapping)]
        if scalars and path:
            lines.extend(["", f"[{'.'.join(path)}]"])
        lines.extend(f"{k} = {toml_value(v)}" for k, v in scalars)
        for k, v in d.items():
            if isinstance(v, Mapping):
                table(path + [k], v)

    table([], tree)
    return "\n".join(lines) + "\n"


def write_config(path: Path, law: str, gains: dict[str, Any], comments: list[str]) -> Config:
    """Write configuration ``law`` with ``gains`` merged in; read it back and check the gains."""
    from mavhexa.shell.configfile import load_config

    path.write_text(toml_text(merged(CONFIGS[law], gains), comments))
    config = load_config(path)
    for axis, values in gains["smc"].items():
        for name, value in values.items():
            if getattr(getattr(config.smc, axis), name) != value:
                raise RuntimeError(f"{path}: smc.{axis}.{name} reads back as "
                                   f"{getattr(getattr(config.smc, axis), name)!r}, not {value!r}")
    return config


# ---------------------------------------------------------------------------- the study


def storage_of(spec: str | None) -> Any:
    """An optuna storage: None (in memory), an RDB URL (``sqlite:///tune.db``), or a journal file."""
    if spec is None or "://" in spec:
        return spec
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    return JournalStorage(JournalFileBackend(spec))


def open_study(args: Any) -> Any:
    """The study (resumed from --storage when there), its sampler seeded by --seed and the trials
    it holds, its interrupted trials failed, and a new study's first trial the default gains."""
    import optuna
    from optuna.trial import TrialState

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = storage_of(args.storage)
    name = args.study or f"tune-{args.law}"
    try:
        held = len(optuna.load_study(study_name=name, storage=storage).trials) if storage else 0
    except KeyError:
        held = 0
    seed = int(np.random.SeedSequence([args.seed, held]).generate_state(1)[0])
    if args.sampler == "cmaes":  # its mean starts at the centre of the space: the defaults
        sampler = optuna.samplers.CmaEsSampler(seed=seed)
    else:
        sampler = optuna.samplers.TPESampler(seed=seed)
    study = optuna.create_study(study_name=name, storage=storage, sampler=sampler,
                                direction="minimize", load_if_exists=True)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)  # left running when a run was stopped
    if not study.trials:
        study.enqueue_trial(default_params(args.law), user_attrs={"default": True})
    return study


def completed(study: Any) -> list[Any]:
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def run_trials(c: Any, study: Any, campaign: Campaign, law: str, trials: int, parallel: int,
               batch: int) -> int:
    """Run trials until the study holds ``trials`` complete ones, ``parallel`` per generation:
    a generation is asked together, flown together, each trial told as it finishes, and the next
    generation asked when all are told (so the trials depend on the seed, not on timing)."""
    from distributed import as_completed

    space_ = space(law)
    new = 0
    t0 = time.perf_counter()
    while (done := len(completed(study))) < trials:
        generation = {t.number: t for t in (study.ask(space_) for _ in range(min(parallel, trials - done)))}
        owner, rows = {}, {n: {} for n in generation}
        for n, trial in generation.items():
            for f in cluster.submit(c, campaign, law, range(campaign.runs), batch,
                                    overrides(trial.params)):
                owner[f] = n
        for future, chunk in as_completed(list(owner), with_results=True):
            n = owner[future]
            rows[n].update((r["run"], r) for r in chunk)
            if len(rows[n]) < campaign.runs:
                continue
            trial_rows = [rows[n][k] for k in sorted(rows[n])]
            value = score(trial_rows)
            for key, s in sweep.stats(trial_rows).items():  # each metric's p95, the failure fractions
                if key != "runs":
                    generation[n].set_user_attr(f"{key}_p95" if isinstance(s, dict) else key,
                                                s["p95"] if isinstance(s, dict) else s)
            study.tell(generation[n], value)
            new += 1
            best = study.best_trial
            print(f"trial {n}: p95 cost {value:.4f} m (best {best.value:.4f}, trial {best.number}); "
                  f"{len(completed(study))}/{trials} done, {time.perf_counter() - t0:.1f} s",
                  file=sys.stderr, flush=True)
    return new


def holdout(c: Any, campaign: Campaign, law: str, gains: dict[str, Any], seed: int, runs: int,
            batch: int, figure: Path | None) -> dict[str, Any]:
    """The default and the tuned gains flown on ``runs`` draws of seed ``seed``: each one's
    summary and p95 cost (and a CDF figure)."""
    check = campaign.replace(seed=seed, runs=runs, configs=(law,))
    groups = {f"{law} default": sweep.fly(c, check, batch),
              f"{law} tuned": sweep.fly(c, check, batch, overrides=gains)}
    if figure is not None:
        sweep.plot_cdfs(groups, figure, f"{law}: default and tuned gains, {runs} held-out runs "
                                        f"(seed {seed}, {campaign.seconds:g} s)")
    return {"seed": seed, "runs": runs, "figure": None if figure is None else str(figure),
            **{label.split()[-1]: {"cost_p95": score(rows), **sweep.stats(rows)}
               for label, rows in groups.items()}}


# ---------------------------------------------------------------------------- command line


def parser() -> cluster.ToolParser:
    p = cluster.ToolParser(prog="python -m ground_tools.tune", description=__doc__.split("\n\n")[0])
    cluster.add_campaign_args(p, "--vehicles",
                              "runs per trial, the same for every trial (default: the campaign's, 200)",
                              "the campaign's seed (which draws the runs), and the sampler's")
    p.add_argument("--law", choices=tuple(FIELDS), default="smc",
                   help="the configuration whose gains are tuned (default smc)")
    p.add_argument("--trials", type=cluster.positive_int, default=50, metavar="N",
                   help="complete trials the study ends with (a resumed study counts its own; default 50)")
    p.add_argument("--parallel", type=cluster.positive_int, default=4, metavar="N",
                   help="trials asked and flown together (default 4)")
    p.add_argument("--sampler", choices=("tpe", "cmaes"), default="tpe",
                   help="optuna's TPE (default) or CMA-ES (needs the cmaes package)")
    p.add_argument("--storage", metavar="FILE",
                   help="a journal file (or an RDB URL such as sqlite:///tune.db) to keep the study in "
                        "and resume it from")
    p.add_argument("--study", metavar="NAME", help="the study's name (default tune-LAW)")
    cluster.add_cluster_args(p)
    p.add_argument("--out", type=Path, default=Path("tuned.toml"), metavar="FILE.toml",
                   help="the tuned config (default tuned.toml)")
    p.add_argument("--holdout-seed", type=int, metavar="N",
                   help="afterwards fly the default and the tuned gains on this campaign seed's draws")
    p.add_argument("--holdout-runs", type=cluster.positive_int, default=1000, metavar="N",
                   help="held-out runs (default 1000)")
    p.add_argument("--holdout-figure", type=Path, metavar="PNG", help="their CDFs")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object, last")
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    try:
        campaign = cluster.campaign_of(args, configs=[args.law])
        if args.holdout_seed is not None:
            campaign.replace(seed=args.holdout_seed)  # checked before the cluster starts
    except ConfigError as exc:
        return cluster.fail(p.prog, exc)
    args.seed = campaign.seed
    try:
        study = open_study(args)
    except ImportError as exc:
        return cluster.fail(p.prog, f"--sampler {args.sampler}: {exc}")
    t0 = time.perf_counter()
    try:
        with cluster.client(args.workers, args.scheduler) as c:
            cluster.warm_workers(c, campaign)
            workers = cluster.worker_count(c)
            batch = args.batch or cluster.default_batch(campaign.runs, args.parallel, workers)
            started = time.perf_counter()
            new = run_trials(c, study, campaign, args.law, args.trials, args.parallel, batch)
            wall = time.perf_counter() - started
            best = study.best_trial
            gains = overrides(best.params)
            check = None if args.holdout_seed is None else holdout(
                c, campaign, args.law, gains, args.holdout_seed, args.holdout_runs,
                args.batch or cluster.default_batch(args.holdout_runs, 1, workers), args.holdout_figure)
    except (OSError, TimeoutError) as exc:
        return cluster.fail(p.prog, f"the cluster: {exc}")
    default = next((t for t in completed(study) if t.user_attrs.get("default")), None)
    versus = "" if default is None else f" (default gains: {default.value:.4f} m)"
    comments = [(f"python -m ground_tools.tune --law {args.law}: trial {best.number} of "
                 f"{len(study.trials)}, p95 cost {best.value:.4f} m{versus}"),
                (f"over runs 0-{campaign.runs - 1} of the campaign (seed {campaign.seed}, "
                 f"{campaign.seconds:g} s); cost: ground_tools/tune.py")]
    write_config(args.out, args.law, gains, comments)
    steps = new * campaign.runs * cluster.steps_per_run(campaign, args.law)
    result = {
        "law": args.law, "sampler": args.sampler, "study": study.study_name, "storage": args.storage,
        "trials": len(completed(study)), "new_trials": new, "vehicles": campaign.runs,
        "seconds": campaign.seconds, "seed": campaign.seed, "workers": workers, "batch": batch,
        "parallel": args.parallel, "wall_s": wall, "total_s": time.perf_counter() - t0,
        "vehicle_steps_per_s": steps / wall if wall > 0 else None,
        "best": {"trial": best.number, "value": best.value, "gains": gains},
        "default": None if default is None else {"trial": default.number, "value": default.value},
        "out": str(args.out), "holdout": check}
    if args.json:
        print(json.dumps(result, allow_nan=False))
    else:
        print(f"best: trial {best.number}, p95 cost {best.value:.4f} m; written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
