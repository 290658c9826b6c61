"""Fly a Monte Carlo campaign (the paper scenario, a set-point schedule or a mission) on a Dask
cluster; write its rows, a summary and figures.

    python -m ground_tools.sweep [CAMPAIGN.toml] [--runs N] [--seed N] [--seconds S]
        [--mission FILE] [--configs smc,sta] [--workers N | --scheduler tcp://HOST:8786] [--batch N] [--out DIR]
        [--no-figures] [--json]

Every (configuration, chunk of runs) is one task, flown as one compiled batch on one core of a
worker. Outputs in --out (default sweep-out/): runs.csv (one row per run, sorted by
configuration then run; runs.parquet too when pyarrow is there), summary.json (also printed last
on stdout with --json), cdf.png (each metric's distribution per configuration) and
history_<config>.png (the first configuration's worst run by alt_rms_m, or by track_rms_m for
a mission, beside its median run, flown again alone). The rows depend on the campaign alone,
not on --workers or --batch.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ground_tools import cluster
from ground_tools.campaign import Campaign, draw
from ground_tools.paper_scenario import COLOURS
from mavhexa.core.params import ConfigError

#: the metrics summarised and drawn (a row's other metrics are summarised when present)
METRICS = ("alt_rms_m", "yaw_rms_deg", "horiz_rms_m", "chattering")
EXTRA_METRICS = ("saturation_frac", "alt_peak_m", "horiz_peak_m")
#: a mission campaign's (``montecarlo.fly_mission``)
MISSION_METRICS = ("track_rms_m", "track_peak_m", "mission_s", "chattering")
MISSION_EXTRA_METRICS = ("saturation_frac",)
LOG_SPAN = 30.0  # a CDF's axis is logarithmic when its values span more than this factor
UNITS = {"alt_rms_m": "m", "yaw_rms_deg": "deg", "horiz_rms_m": "m", "chattering": "1/s",
         "track_rms_m": "m", "track_peak_m": "m", "mission_s": "s"}


def metrics_of(rows: Sequence[dict]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(the metrics drawn, the others summarised) of these rows' kind of campaign."""
    if "track_rms_m" in rows[0] and "alt_rms_m" not in rows[0]:
        return MISSION_METRICS, MISSION_EXTRA_METRICS
    return METRICS, EXTRA_METRICS


class Progress:
    """Runs done of the total and vehicle-steps/s on ``stream`` (stderr): a ``\\r``-updated line
    on a terminal, otherwise a line at each tenth of the runs."""

    def __init__(self, total_runs: int, stream: TextIO = sys.stderr) -> None:
        self.total, self.done, self.steps = total_runs, 0, 0
        self.stream = stream
        self.tty = stream.isatty()
        self.t0 = self.shown_s = time.perf_counter()
        self.next_tenth = 1

    @property
    def steps_per_s(self) -> float:
        return self.steps / max(time.perf_counter() - self.t0, 1e-9)

    def add(self, runs: int, steps: int) -> None:
        """``runs`` more runs done, of ``steps`` vehicle steps in all."""
        self.done += runs
        self.steps += steps
        now = time.perf_counter()
        text = (f"{self.done}/{self.total} runs, {self.steps_per_s / 1e6:.2f} M vehicle-steps/s, "
                f"{now - self.t0:.1f} s")
        if self.tty:
            if now - self.shown_s >= 0.2 or self.done >= self.total:
                self.stream.write("\r" + text)
                self.shown_s = now
        elif self.done * 10 >= self.next_tenth * self.total:
            self.stream.write(text + "\n")
            self.next_tenth = self.done * 10 // self.total + 1
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def fly(c: Any, campaign: Campaign, batch: int, progress: Progress | None = None,
        overrides: dict[str, Any] | None = None) -> list[dict]:
    """Every run of every configuration of ``campaign`` on the client's cluster, in tasks of
    ``batch`` runs; the rows sorted by (configuration, run)."""
    from distributed import as_completed

    rows: dict[tuple[str, int], dict] = {}
    futures = [f for name in campaign.configs
               for f in cluster.submit(c, campaign, name, range(campaign.runs), batch, overrides)]
    for _, chunk in as_completed(futures, with_results=True):
        new = [r for r in chunk if (r["config"], r["run"]) not in rows]
        rows.update(((r["config"], r["run"]), r) for r in chunk)
        if progress is not None:
            progress.add(len(new), sum(cluster.steps_of(campaign, r) for r in new))
    if progress is not None:
        progress.close()
    expected = {(name, k) for name in campaign.configs for k in range(campaign.runs)}
    if set(rows) != expected:
        raise RuntimeError(f"{len(expected - set(rows))} runs missing from the results")
    return [rows[key] for key in sorted(rows)]


# ---------------------------------------------------------------------------- outputs


def finite(x: float) -> float | None:
    """``x``, or None when it is not finite (JSON has no NaN)."""
    return float(x) if math.isfinite(x) else None


def stats(rows: Sequence[dict]) -> dict[str, Any]:
    """p50, p95, p99 and max of each metric over ``rows`` (NaN runs left out: a mission that did
    not complete has no mission_s), the fractions of runs that lost control or crashed (and,
    for a mission, completed), and the count of runs."""
    out: dict[str, Any] = {"runs": len(rows)}
    drawn, extra = metrics_of(rows)
    for m in drawn + tuple(m for m in extra if m in rows[0]):
        v = np.array([r[m] for r in rows], dtype=float)
        v = v[np.isfinite(v)]
        q = np.percentile(v, [50, 95, 99]) if v.size else [math.nan] * 3
        out[m] = {"p50": finite(q[0]), "p95": finite(q[1]), "p99": finite(q[2]),
                  "max": finite(v.max()) if v.size else None}
    out["lost_control_frac"] = sum(bool(r["lost_control"]) for r in rows) / len(rows)
    out["crashed_frac"] = sum(bool(r["crashed"]) for r in rows) / len(rows)
    out["nan_runs"] = sum(int(r["nan_rejects"]) > 0 for r in rows)
    if "completed" in rows[0]:
        out["completed_frac"] = sum(bool(r["completed"]) for r in rows) / len(rows)
    return out


def by_config(rows: Iterable[dict]) -> dict[str, list[dict]]:
    """Rows grouped by their ``config``, in order of first appearance."""
    out: dict[str, list[dict]] = {}
    for r in rows:
        out.setdefault(r["config"], []).append(r)
    return out


def write_rows(rows: Sequence[dict], out: Path) -> dict[str, str]:
    """runs.csv (and runs.parquet when pyarrow is importable); their paths."""
    columns = list(dict.fromkeys(k for r in rows for k in r))
    paths = {"runs_csv": out / "runs.csv"}
    with open(paths["runs_csv"], "w", newline="") as fh:
        writer = csv.DictWriter(fh, columns, restval="")
        writer.writeheader()
        writer.writerows(rows)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pass
    else:
        paths["runs_parquet"] = out / "runs.parquet"
        pq.write_table(pa.Table.from_pylist(list(rows)), paths["runs_parquet"])
    return {k: str(v) for k, v in paths.items()}


def pyplot():
    """matplotlib's pyplot on the Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_cdfs(groups: dict[str, Sequence[dict]], path: Path, title: str) -> Path:
    """One panel per metric: its empirical CDF over the runs, one line per group."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for ax, m in zip(axes.flat, metrics_of(next(iter(groups.values())))[0]):
        for label, rows in groups.items():
            v = np.array([r[m] for r in rows], dtype=float)
            ax.ecdf(v[np.isfinite(v)], label=label, color=COLOURS.get(label))
        ax.set_xlabel(f"{m} ({UNITS[m]})")
        ax.set_ylabel("fraction of runs")
        v = np.array([r[m] for rows in groups.values() for r in rows], dtype=float)
        v = v[np.isfinite(v)]
        if v.size and v.min() > 0 and v.max() > LOG_SPAN * v.min():
            ax.set_xscale("log")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def spans(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """The (start, end) times of each run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return [(float(t[i]), float(t[j - 1])) for i, j in zip(edges[::2], edges[1::2])]


def plot_history(campaign: Campaign, name: str, rows: Sequence[dict], path: Path) -> Path:
    """The worst run of ``rows`` by alt_rms_m beside its median run, each flown again alone
    (``paper_scenario.fly``): the altitude error and the horizontal error (m) over time."""
    from ground_tools import paper_scenario

    order = sorted(rows, key=lambda r: (r["alt_rms_m"] if math.isfinite(r["alt_rms_m"]) else math.inf,
                                        r["run"]))  # a run that met a NaN is the worst
    picks = (("worst", order[-1]), ("median", order[(len(order) - 1) // 2]))
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, sharex=True, sharey="row", figsize=(12, 6.5))
    for col, (what, row) in enumerate(picks):
        d = draw(campaign, row["run"])
        config, truth = campaign.configs_of(name, d)
        run = paper_scenario.fly(name, campaign.seconds, d.env_seed, config=config, truth=truth,
                                 failure=d.failure, schedule=campaign.schedule)
        title = f"{name} {what}: run {row['run']}, alt_rms_m {row['alt_rms_m']:.4f}"
        if d.failure is not None:
            title += f" (rotor {d.failure[0]} failed at {d.failure[1]:.1f} s)"
        top, bottom = axes[0, col], axes[1, col]
        top.set_title(title, fontsize=10)
        top.plot(run.t, -run.sp_pos[:, 2], "--", lw=0.8, color="grey", label="set point")
        top.plot(run.t, -run.pos[:, 2], lw=1.0, label="altitude")
        top.set_ylabel("altitude (m)")
        top.legend(fontsize=8, loc="lower right")
        bottom.semilogy(run.t, np.abs(run.pos[:, 2] - run.sp_pos[:, 2]), lw=0.8, label="|altitude error|")
        bottom.semilogy(run.t, np.hypot(*(run.pos[:, :2] - run.sp_pos[:, :2]).T), lw=0.8,
                        label="horizontal error")
        bottom.set_ylim(1e-4, 20.0)
        bottom.set_ylabel("error (m)")
        bottom.set_xlabel("time (s)")
        bottom.legend(fontsize=8, loc="lower right")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
            for t0, t1 in spans(paper_scenario.hold_mask(run.t, campaign.schedule), run.t):
                ax.axvspan(t0, t1, color="tab:green", alpha=0.12, lw=0)
    fig.suptitle("shaded: the hold windows the RMS figures cover")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_mission(campaign: Campaign, name: str, rows: Sequence[dict], path: Path) -> Path:
    """The worst run of ``rows`` by track_rms_m beside its median run, each flown again alone
    (``montecarlo.fly_mission``): the path flown over the reference from above, and the
    distance to the reference (m) over time."""
    from ground_tools import montecarlo

    order = sorted(rows, key=lambda r: (r["track_rms_m"] if math.isfinite(r["track_rms_m"]) else math.inf,
                                        r["run"]))
    picks = (("worst", order[-1]), ("median", order[(len(order) - 1) // 2]))
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), gridspec_kw={"height_ratios": [2, 1]})
    for col, (what, row) in enumerate(picks):
        _, (track,) = montecarlo.fly_mission(campaign, name, [row["run"]], record=True)
        top, bottom = axes[0, col], axes[1, col]
        done = f"{row['mission_s']:.1f} s" if row["completed"] else f"not completed ({row['final_mode']})"
        top.set_title(f"{name} {what}: run {row['run']}, track_rms_m {row['track_rms_m']:.4f}, {done}",
                      fontsize=10)
        top.plot(track.ref_ned_m[:, 1], track.ref_ned_m[:, 0], "--", lw=0.8, color="grey",
                 label="reference")
        top.plot(track.pos_ned_m[:, 1], track.pos_ned_m[:, 0], lw=1.0, label="flown")
        top.set_xlabel("east (m)")
        top.set_ylabel("north (m)")
        top.set_aspect("equal", adjustable="datalim")
        top.legend(fontsize=8)
        err = np.linalg.norm(track.pos_ned_m - track.ref_ned_m, axis=1)
        bottom.semilogy(track.t, np.maximum(err, 1e-5), lw=0.8)
        bottom.set_ylim(1e-4, 20.0)
        bottom.set_ylabel("distance to the reference (m)")
        bottom.set_xlabel("time (s)")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def table(summary: dict[str, Any]) -> str:
    """The summary's per-configuration figures as a text table (p50 / p95 / max)."""
    def cell(s: dict[str, Any], m: str) -> str:
        return " / ".join("-" if s[m][q] is None else f"{s[m][q]:.3g}" for q in ("p50", "p95", "max"))

    first = next(iter(summary["configs"].values()))
    drawn = MISSION_METRICS if "completed_frac" in first else METRICS
    done = "completed_frac" in first
    lines = [f"{'config':<11}" + "".join(f"{m:>26}" for m in drawn) + "   lost crashed"
             + (" completed" if done else "")]
    for name, s in summary["configs"].items():
        lines.append(f"{name:<11}" + "".join(f"{cell(s, m):>26}" for m in drawn)
                     + f"  {s['lost_control_frac']:5.3f}   {s['crashed_frac']:5.3f}"
                     + (f"     {s['completed_frac']:5.3f}" if done else ""))
    return "\n".join(lines)


# ---------------------------------------------------------------------------- command line


def parser() -> cluster.ToolParser:
    p = cluster.ToolParser(prog="python -m ground_tools.sweep", description=__doc__.split("\n\n")[0])
    cluster.add_campaign_args(p)
    p.add_argument("--configs", metavar="A,B", help="comma-separated configurations")
    cluster.add_cluster_args(p)
    p.add_argument("--out", type=Path, default=Path("sweep-out"), metavar="DIR",
                   help="output directory (default sweep-out)")
    p.add_argument("--no-figures", action="store_true", help="rows and summary only")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object, last")
    return p


def run_campaign(args: Any, campaign: Campaign) -> tuple[list[dict], dict[str, Any]]:
    """Fly ``campaign`` on the cluster the options name; (rows, what was measured)."""
    t0 = time.perf_counter()
    with cluster.client(args.workers, args.scheduler) as c:
        cluster.warm_workers(c, campaign)
        started = time.perf_counter()
        workers = cluster.worker_count(c)
        batch = args.batch or cluster.default_batch(campaign.runs, len(campaign.configs), workers)
        rows = fly(c, campaign, batch, Progress(campaign.runs * len(campaign.configs)))
        wall = time.perf_counter() - started
    steps = sum(cluster.steps_of(campaign, r) for r in rows)
    return rows, {"runs": len(rows), "wall_s": wall, "cluster_start_s": started - t0,
                  "vehicle_steps": steps, "vehicle_steps_per_s": steps / wall,
                  "workers": workers, "batch": batch, "scheduler": args.scheduler}


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    configs = None if args.configs is None else [c for c in args.configs.split(",") if c]
    try:
        campaign = cluster.campaign_of(args, configs=configs)
    except ConfigError as exc:
        return cluster.fail(p.prog, exc)
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        rows, measured = run_campaign(args, campaign)
    except (OSError, TimeoutError) as exc:
        return cluster.fail(p.prog, f"the cluster: {exc}")
    groups = by_config(rows)
    paths = write_rows(rows, args.out)
    summary: dict[str, Any] = {
        **measured, "runs_per_config": campaign.runs, "seed": campaign.seed,
        "seconds": campaign.seconds, "configs": {name: stats(groups[name]) for name in campaign.configs},
        "paths": {**paths, "summary": str(args.out / "summary.json")}}
    if not args.no_figures:
        first = campaign.configs[0]
        summary["paths"]["figures"] = [
            str(plot_cdfs(groups, args.out / "cdf.png",
                          f"{campaign.runs} runs per configuration, seed {campaign.seed}")),
            str((plot_mission if campaign.mission else plot_history)(
                campaign, first, groups[first], args.out / f"history_{first}.png"))]
    text = json.dumps(summary, indent=2, allow_nan=False)
    (args.out / "summary.json").write_text(text + "\n")
    if args.json:
        print(json.dumps(summary, allow_nan=False))
    else:
        print(table(summary))
        print(f"{summary['runs']} runs in {summary['wall_s']:.1f} s on {summary['workers']} workers: "
              f"{summary['vehicle_steps_per_s'] / 1e6:.2f} M vehicle-steps/s; outputs in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
