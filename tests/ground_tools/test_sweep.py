"""The campaign command line end to end: on an embedded LocalCluster, on an existing scheduler
with its own worker processes, and with a worker killed mid-campaign; the rows are the same
whatever the workers, the batching or the losses."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ground_tools import cluster, sweep

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
TIMEOUT_S = 300.0  # a cold numba cache compiles the batch core once in every worker (~45 s)
#: 2 x 100 runs of the whole scenario: long enough (a few seconds) to lose a worker in the middle
CAMPAIGN = """\
runs = 100
seconds = 65.0
configs = ["smc", "pid"]
[spread]
rotor_failure_prob = 0.2
"""


def run_sweep(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run([sys.executable, "-m", "ground_tools.sweep", *args], cwd=ROOT, env=ENV,
                          capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    if check:
        assert done.returncode == 0, done.stderr
    return done


def read_rows(out: Path) -> list[dict]:
    with open(out / "runs.csv", newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("campaign") / "campaign.toml"
    path.write_text(CAMPAIGN)
    return path


@pytest.fixture(scope="module")
def reference(campaign_file, tmp_path_factory):
    """The campaign on an embedded LocalCluster of 2 workers, 7 runs a task, with figures."""
    out = tmp_path_factory.mktemp("reference")
    done = run_sweep(str(campaign_file), "--workers", "2", "--batch", "7", "--out", str(out), "--json")
    return out, done


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Processes:
    """Processes started for a test, their stderr in files; all stopped at the end."""

    def __init__(self, directory: Path) -> None:
        self.directory, self.procs, self.logs = directory, [], []

    def start(self, name: str, *args: str, ready: str) -> subprocess.Popen:
        """Start ``python -m args`` and wait until its stderr shows ``ready``."""
        log = self.directory / f"{name}.log"
        self.logs.append(open(log, "w"))  # noqa: SIM115 (open while the process runs)
        proc = subprocess.Popen([sys.executable, "-m", *args], cwd=ROOT, env=ENV,
                                stdout=subprocess.DEVNULL, stderr=self.logs[-1])
        self.procs.append(proc)
        deadline = time.monotonic() + 60.0
        while ready not in log.read_text():
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        return proc

    def stop(self) -> None:
        """Stop them last started first (workers before their scheduler: a worker told to stop
        while its scheduler closes can hang)."""
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=10.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        for fh in self.logs:
            fh.close()


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A ``dask scheduler`` and two ``dask worker`` processes on loopback (free ports); yields
    (address, Processes) to start more workers with ``start_worker``."""
    procs = Processes(tmp_path_factory.mktemp("dask"))
    address = f"tcp://127.0.0.1:{free_port()}"
    try:
        procs.start("scheduler", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                    "--port", address.rsplit(":", 1)[1], "--no-dashboard",
                    "--dashboard-address", "127.0.0.1:0", ready="Scheduler at")
        for i in range(2):
            start_worker(procs, address, f"worker{i}")
        yield address, procs
    finally:
        procs.stop()


def start_worker(procs: Processes, address: str, name: str) -> subprocess.Popen:
    """A one-thread worker process without a nanny (so its pid is the worker's), which gives up by
    itself 30 s after losing its scheduler."""
    return procs.start(name, "distributed.cli.dask_worker", address, "--host", "127.0.0.1",
                       "--name", name, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--death-timeout", "30",
                       "--local-directory", str(procs.directory / name), ready="Registered to")


def test_a_campaign_end_to_end(reference):
    out, done = reference
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary == json.loads((out / "summary.json").read_text())
    rows = read_rows(out)
    assert [(r["config"], int(r["run"])) for r in rows] == [
        (c, k) for c in ("pid", "smc") for k in range(100)]  # each run once, sorted
    assert summary["runs"] == 200 and summary["workers"] == 2 and summary["batch"] == 7
    assert summary["vehicle_steps"] == 200 * 65 * 400
    assert summary["vehicle_steps_per_s"] == pytest.approx(summary["vehicle_steps"] / summary["wall_s"])
    for name in ("smc", "pid"):
        mine = [r for r in rows if r["config"] == name]
        s = summary["configs"][name]
        for m in sweep.METRICS:
            v = np.array([float(r[m]) for r in mine])
            assert [s[m][q] for q in ("p50", "p95", "p99")] == pytest.approx(np.percentile(v, [50, 95, 99]))
            assert s[m]["max"] == v.max()
        assert s["lost_control_frac"] == sum(r["lost_control"] == "True" for r in mine) / 100
        assert s["crashed_frac"] == sum(r["crashed"] == "True" for r in mine) / 100
    assert any(int(r["failed_rotor"]) >= 0 for r in rows)  # the rotor failures were drawn
    figures = [Path(p) for p in summary["paths"]["figures"]]
    assert {p.name for p in figures} == {"cdf.png", "history_smc.png"}
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figures)
    assert "200/200 runs" in done.stderr and "vehicle-steps/s" in done.stderr
    assert "runs," not in done.stdout  # progress goes to stderr alone


def test_the_same_rows_whatever_the_workers_and_the_batching(reference, campaign_file, tmp_path):
    run_sweep(str(campaign_file), "--workers", "1", "--batch", "40", "--out", str(tmp_path), "--no-figures")
    assert (tmp_path / "runs.csv").read_text() == (reference[0] / "runs.csv").read_text()


def test_the_options_override_the_file(reference, campaign_file, tmp_path):
    done = run_sweep(str(campaign_file), "--runs", "3", "--configs", "sta", "--seed", "9", "--seconds", "5",
                     "--workers", "1", "--out", str(tmp_path), "--no-figures", "--json")
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert list(summary["configs"]) == ["sta"] and summary["runs"] == 3
    assert (summary["seed"], summary["seconds"]) == (9, 5.0)


@pytest.mark.parametrize("file_text, args, key", [
    ("[spread]\nmass_pct = -5\n", [], "spread.mass_pct"),
    ("spred = 1\n", [], "spred"),
    ("runs = \n", [], "not valid TOML"),
    ("", ["--runs", "0"], "runs"),
    ("", ["--configs", "smc,nope"], "configs"),
    ("", ["--seconds", "0.1"], "seconds"),
    ("", ["--workers", "0"], "--workers"),
    ("", ["--batch", "x"], "--batch"),
])
def test_a_bad_campaign_or_option_exits_2_naming_the_key(tmp_path, capsys, file_text, args, key):
    path = tmp_path / "campaign.toml"
    path.write_text(file_text)
    try:
        status = sweep.main([str(path), *args, "--out", str(tmp_path / "out")])
    except SystemExit as exc:  # argparse's own checks
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1 and key in err, err
    assert not (tmp_path / "out").exists()


def test_an_existing_scheduler_and_its_workers(reference, campaign_file, dask_cluster, tmp_path):
    address, _ = dask_cluster
    done = run_sweep(str(campaign_file), "--scheduler", address, "--batch", "11", "--out", str(tmp_path),
                     "--no-figures", "--json")
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["scheduler"] == address and summary["workers"] >= 2
    assert (tmp_path / "runs.csv").read_text() == (reference[0] / "runs.csv").read_text()


def test_a_worker_killed_mid_campaign_loses_no_row(reference, campaign_file, dask_cluster, tmp_path):
    address, procs = dask_cluster
    victim = start_worker(procs, address, "victim")
    sweeping = subprocess.Popen(
        [sys.executable, "-m", "ground_tools.sweep", str(campaign_file), "--scheduler", address,
         "--batch", "3", "--out", str(tmp_path), "--no-figures", "--json"],
        cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    watchdog = threading.Timer(TIMEOUT_S, sweeping.kill)
    watchdog.start()
    try:
        first = next((line for line in sweeping.stderr if "/200 runs" in line), "")
        assert first and not first.startswith("200/"), first  # the first tenth is done, no more
        victim.send_signal(signal.SIGKILL)
        _, stderr = sweeping.communicate()
    finally:
        watchdog.cancel()
        if sweeping.poll() is None:
            sweeping.kill()
            sweeping.wait()
    assert sweeping.returncode == 0, stderr
    assert victim.wait(timeout=10.0) == -signal.SIGKILL
    assert "200/200 runs" in stderr
    assert (tmp_path / "runs.csv").read_text() == (reference[0] / "runs.csv").read_text()
    removed = [line for line in (procs.directory / "scheduler.log").read_text().splitlines()
               if "Remove worker" in line]
    assert any("name: victim" in line for line in removed), removed



@pytest.mark.parametrize("runs, configs, workers, batch", [
    (1000, 1, 2, 250), (1000, 1, 1, 250), (200, 3, 2, 100), (200, 3, 1, 200), (10, 1, 4, 3),
    (200, 4, 2, 200), (200, 3, 64, 10)])
def test_the_default_batch_keeps_every_worker_busy(runs, configs, workers, batch):
    assert cluster.default_batch(runs, configs, workers) == batch
