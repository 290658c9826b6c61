"""What the campaign tools (``sweep``, ``tune``) share: their command-line parser, the campaign
they fly (a TOML file with options over it), the Dask cluster, and the task that flies one chunk
of a campaign on a worker.

A task is one ``montecarlo.fly`` call: one configuration, a chunk of runs, one compiled batch, on
one core. The rows come back keyed by (configuration, run), so a task that is retried (its worker
lost) can neither duplicate nor drop a row.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

from ground_tools.campaign import Campaign, MissionPlan
from mavhexa.core.autopilot.missions import MissionItem
from mavhexa.core.params import Config, ConfigError
from mavhexa.shell.configfile import read_toml

DEFAULT_BATCH = 250  # runs per task at most
CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
WORKER_WAIT_S = 60.0  # how long an existing scheduler may take to show its first worker


class ToolParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``prog: error: ...``) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive integer")
    return value


def add_campaign_args(parser: argparse.ArgumentParser, runs_flag: str = "--runs",
                      runs_help: str = "runs per configuration",
                      seed_help: str = "the campaign's seed") -> None:
    """The campaign file and the options that override its keys (``runs`` as ``runs_flag``)."""
    parser.add_argument("campaign", nargs="?", type=Path, metavar="CAMPAIGN.toml",
                        help="the campaign file (default: the paper scenario, default spreads)")
    parser.add_argument(runs_flag, dest="runs", type=int, metavar="N", help=runs_help)
    parser.add_argument("--seed", type=int, metavar="N", help=seed_help)
    parser.add_argument("--seconds", type=float, metavar="S", help="flight length (s)")
    parser.add_argument("--mission", type=Path, metavar="FILE",
                        help="fly this mission (.plan or QGC WPL 110) instead of the set points")


def add_cluster_args(parser: argparse.ArgumentParser) -> None:
    """Where the tasks run, and how many runs a task flies."""
    parser.add_argument("--workers", type=positive_int, metavar="N",
                        help=f"local worker processes, one core each (default: the core count, {CORES})")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786 (then --workers "
                             "is ignored)")
    parser.add_argument("--batch", type=positive_int, metavar="N",
                        help=f"runs per task, flown as one batch (default: up to {DEFAULT_BATCH}, "
                             "fewer when the workers would otherwise idle)")


def campaign_of(args: argparse.Namespace, **keys: Any) -> Campaign:
    """The campaign file's campaign (or the defaults) with the options given over it, both
    validated; ConfigError names the key (and the file, for the file's own keys)."""
    campaign = Campaign()
    if args.campaign is not None:
        try:
            data = with_files(read_toml(args.campaign), args.campaign.parent)
            campaign = Campaign.from_dict(data)
        except ConfigError as exc:
            raise ConfigError(f"{args.campaign}: {exc}") from None
    options = {"runs": args.runs, "seed": args.seed, "seconds": args.seconds,
               "mission": None if args.mission is None else str(args.mission), **keys}
    options = with_files({k: v for k, v in options.items() if v is not None}, Path.cwd())
    return Campaign.from_dict(options, base=campaign)


def with_files(data: dict[str, Any], where: Path) -> dict[str, Any]:
    """``data`` with the files it names (relative to ``where``) read: each ``.toml``
    configuration into its ``[config.NAME]`` table, and the ``mission`` file into a
    :class:`~ground_tools.campaign.MissionPlan`."""
    data = with_config_files(data, where)
    name = data.get("mission")
    if not isinstance(name, str):
        return data
    from ground_tools.missionfile import MissionFileError, load_mission

    try:
        plan = load_mission(where / name)
    except MissionFileError as exc:
        raise ConfigError(f"mission: {exc}") from None
    items = tuple(MissionItem.from_message(m) for m in plan.items)
    return {**data, "mission": MissionPlan(plan.home, items)}


def with_config_files(data: dict[str, Any], where: Path) -> dict[str, Any]:
    """``data`` with each configuration named by a ``.toml`` path (relative to ``where``) read
    into its ``[config.NAME]`` table, named by the path as given."""
    files = [c for c in data.get("configs") or () if isinstance(c, str) and c.endswith(".toml")]
    if not files:
        return data
    tables = dict(data.get("config") or {})
    for name in files:
        try:
            tables[name] = read_toml(where / name)
        except ConfigError as exc:
            raise ConfigError(f"configs: {exc}") from None
    return {**data, "config": tables}


def fail(prog: str, exc: Exception | str) -> int:
    """Print one error line for ``exc``; the exit status of a bad input (2)."""
    print(f"{prog}: error: {exc}", file=sys.stderr)
    return 2


# ---------------------------------------------------------------------------- the cluster


def quiet() -> None:
    """Dask's logs at ERROR only in this process (the workers get ``silence_logs``)."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.ERROR)


@contextmanager
def client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A Dask client: of ``scheduler`` (an address) when given, else of an embedded
    ``LocalCluster`` of ``workers`` processes (default: one per core), one thread each, on
    loopback, no dashboard. Everything it started is closed on exit."""
    from distributed import Client, LocalCluster

    quiet()
    if scheduler is not None:
        with Client(scheduler, timeout="30s") as c:
            c.wait_for_workers(1, timeout=WORKER_WAIT_S)
            yield c
        return
    with (LocalCluster(n_workers=workers or CORES, threads_per_worker=1, processes=True,
                       host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                       # the scheduler's HTTP routes on a free loopback port, not 8787
                       scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster,
          Client(cluster) as c):
        yield c


def worker_count(c: Any) -> int:
    """The workers connected to the client's scheduler now."""
    return len(c.nthreads())


def default_batch(runs: int, n_configs: int, workers: int) -> int:
    """Runs per task of ``n_configs`` configurations of ``runs`` runs on ``workers`` workers: at
    most DEFAULT_BATCH, enough tasks for every worker, and a total of tasks the workers share
    evenly when at most twice as many tasks make it so."""
    least = max(math.ceil(runs / DEFAULT_BATCH), math.ceil(workers / n_configs))
    per_config = next((m for m in range(least, 2 * least + 1) if n_configs * m % workers == 0), least)
    return max(1, math.ceil(runs / per_config))


def chunks(runs: Iterable[int], batch: int) -> list[list[int]]:
    """``runs`` in consecutive chunks of ``batch``."""
    runs = list(runs)
    return [runs[i:i + batch] for i in range(0, len(runs), batch)]


def one_core() -> None:
    """Let the batch core use one thread here: a worker owns one core (without numba, nothing)."""
    try:
        import numba
    except ImportError:
        return
    numba.set_num_threads(1)


def warm(campaign: Campaign) -> None:
    """Load what a task of ``campaign`` needs (the batch core from numba's cache, or its
    compile): one 5 s run of each of its configurations."""
    for name in campaign.configs:
        fly_chunk(campaign.replace(runs=1, seconds=5.0), name, [0])


def warm_workers(c: Any, campaign: Campaign) -> None:
    """:func:`warm` as a task on each worker connected now (a task, not ``Client.run``: a cold
    compile takes about 45 s, which must not block the worker's event loop)."""
    c.gather([c.submit(warm, campaign, workers=[w], allow_other_workers=False, pure=False)
              for w in c.nthreads()])


def fly_chunk(campaign: Campaign, name: str, runs: Sequence[int],
              overrides: dict[str, Any] | None = None) -> list[dict]:
    """The task: runs ``runs`` of configuration ``name`` (with ``overrides``) in one batch."""
    from ground_tools import montecarlo

    one_core()
    return montecarlo.fly(campaign, name, list(runs), overrides=overrides)


def submit(c: Any, campaign: Campaign, name: str, runs: Sequence[int], batch: int,
           overrides: dict[str, Any] | None = None) -> list[Any]:
    """Futures of ``runs`` of ``name`` in tasks of ``batch`` runs."""
    return [c.submit(fly_chunk, campaign, name, chunk, overrides, pure=False)
            for chunk in chunks(runs, batch)]


def steps_per_run(campaign: Campaign, name: str) -> int:
    """Vehicle steps in one run of ``name``: seconds x its rate (Hz) (at most, for a mission)."""
    return round(campaign.seconds * Config.from_dict(campaign.table(name)).sim.rate_hz)


def steps_of(campaign: Campaign, row: dict) -> int:
    """Vehicle steps run ``row`` flew: a mission's until it completed."""
    full = steps_per_run(campaign, row["config"])
    done = row.get("mission_s", math.nan)
    return full if not math.isfinite(done) else min(full, round(done / campaign.seconds * full))
