"""ParamStore: save() never blocks nor raises, writes coalesce to the newest tree, failures
(folder removed, disk full, out of file descriptors) are a fault retried every retry_s until
a write succeeds, close() writes the newest and stops the thread."""

from __future__ import annotations

import errno
import os
import random
import resource
import shutil
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mavhexa.core.autopilot.params import ParamRegistry, Tree
from mavhexa.core.params import ConfigError
from mavhexa.shell.paramfile import ParamStore, apply_file, load_file, remove_stale_temps, save_file
from tests.link.test_tlog import small_disk  # noqa: F401 - the tmpfs fixture

REG = ParamRegistry()
RETRY_S = 0.05        # the stores under test retry this often
WAIT_S = 5.0          # generous bound for what should take milliseconds
SLOW_SAVE_S = 0.2     # a slow disk: each write takes this long


def tree_n(n: int) -> Tree:
    """A tree told apart by ``n``."""
    return REG.set(Tree(), "SIM_DIST_FN", n / 100.0)


def file_tree(path: Path) -> Tree:
    tree, unknown = apply_file(REG, Tree(), path)
    assert unknown == []
    return tree


def until(condition, timeout_s: float = WAIT_S) -> bool:
    end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.005)
    return True


def writer_alive(store: ParamStore) -> bool:
    return any(t.name == f"params {store.path}" for t in threading.enumerate())


def slow_save(path, values):
    time.sleep(SLOW_SAVE_S)
    save_file(path, values)


def test_many_saves_coalesce_into_few_writes_of_the_newest(tmp_path):
    path = tmp_path / "v.parm"
    trees = [tree_n(n) for n in range(1000)]  # built first: the saves come faster than a write
    store = ParamStore(path, REG, save_file=slow_save)
    for tree in trees:
        store.save(tree)
    assert store.flush(WAIT_S) and not store.pending
    assert store.requested == 1000 and store.written <= 3  # the first, maybe one more, the newest
    assert file_tree(path) == tree_n(999)
    assert [p.name for p in tmp_path.iterdir()] == ["v.parm"]  # no temporary left
    assert store.close()


def test_save_returns_at_once_on_a_slow_disk(tmp_path):
    store = ParamStore(tmp_path / "v.parm", REG, save_file=slow_save)
    trees = [tree_n(n) for n in range(1000)]
    costs = []
    for tree in trees:
        t0 = time.perf_counter()
        store.save(tree)
        costs.append(time.perf_counter() - t0)
    assert statistics.median(costs) < 50e-6, "microseconds, not the write's SLOW_SAVE_S"
    assert sum(costs) < SLOW_SAVE_S
    assert store.close()


def test_removed_folder_is_a_fault_retried_until_it_is_back(tmp_path):
    folder = tmp_path / "params"
    folder.mkdir()
    path = folder / "v.parm"
    store = ParamStore(path, REG, retry_s=RETRY_S)
    store.save(tree_n(1))
    assert store.flush(WAIT_S) and store.fault is None
    shutil.rmtree(folder)
    store.save(tree_n(2))
    assert until(lambda: store.fault is not None)
    assert store.fault == f"params {path}: {os.strerror(errno.ENOENT)}"
    failed, t0 = store.failed, time.monotonic()
    for n in range(3, 1000):  # a flood while failing does not speed up the retries
        store.save(tree_n(n))
    time.sleep(10 * RETRY_S)
    retries = store.failed - failed
    assert 1 <= retries <= (time.monotonic() - t0) / RETRY_S + 1
    assert not store.flush(0.0) and store.pending

    folder.mkdir()
    assert store.flush(WAIT_S) and store.fault is None
    assert file_tree(path) == tree_n(999)
    assert store.close()


def test_full_disk_is_a_fault_until_space_is_freed(small_disk, tmp_path):  # noqa: F811
    if small_disk.folder is not None:
        path = small_disk.folder / "v.parm"
        store = ParamStore(path, REG, retry_s=RETRY_S)
        store.save(tree_n(1))
        assert store.flush(WAIT_S)
        free = small_disk.fill().unlink
    else:  # no tmpfs here: the kernel's answer, injected
        full = threading.Event()
        full.set()

        def save(path, values):
            if full.is_set():
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            save_file(path, values)
        (tmp_path / "store").mkdir()
        path, free = tmp_path / "store" / "v.parm", full.clear
        store = ParamStore(path, REG, retry_s=RETRY_S, save_file=save)
    store.save(tree_n(2))
    assert until(lambda: store.fault is not None)
    assert store.fault == f"params {path}: {os.strerror(errno.ENOSPC)}"
    assert {p.name for p in path.parent.iterdir()} <= {"filler", "v.parm"}  # no temp kept
    free()
    assert store.flush(WAIT_S) and store.fault is None
    assert file_tree(path) == tree_n(2)
    assert store.close()


def test_out_of_file_descriptors_is_a_fault_until_one_is_free(tmp_path):
    path = tmp_path / "v.parm"
    store = ParamStore(path, REG, retry_s=RETRY_S)
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    lowest_free = os.open(os.devnull, os.O_RDONLY)
    os.close(lowest_free)
    resource.setrlimit(resource.RLIMIT_NOFILE, (lowest_free, hard))  # no new descriptor
    try:
        store.save(tree_n(1))
        assert until(lambda: store.fault is not None)
    finally:
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
    assert store.fault == f"params {path}: {os.strerror(errno.EMFILE)}"
    assert store.flush(WAIT_S) and store.fault is None
    assert file_tree(path) == tree_n(1)
    assert store.close()


def test_any_failure_is_a_fault_and_the_writer_lives_on(tmp_path):
    calls = []

    def buggy(path, values):
        calls.append(1)
        if len(calls) == 1:
            raise ValueError("a bug")
        save_file(path, values)
    store = ParamStore(tmp_path / "v.parm", REG, retry_s=RETRY_S, save_file=buggy)
    store.save(tree_n(1))
    assert until(lambda: store.fault is not None) and "a bug" in store.fault
    assert store.flush(WAIT_S) and store.fault is None and store.failed == 1
    assert store.close()


def test_close_writes_the_newest_and_stops_the_writer(tmp_path):
    path = tmp_path / "v.parm"
    store = ParamStore(path, REG, save_file=slow_save)
    assert writer_alive(store)
    for n in range(1, 50):
        store.save(tree_n(n))
    assert store.close()
    assert file_tree(path) == tree_n(49)
    assert not writer_alive(store)


def test_close_gives_up_after_its_timeout_when_writes_fail(tmp_path):
    store = ParamStore(tmp_path / "gone" / "v.parm", REG, retry_s=RETRY_S)
    store.save(tree_n(1))
    t0 = time.monotonic()
    assert not store.close(timeout_s=0.2)
    assert time.monotonic() - t0 < 1.0 and not writer_alive(store)
    assert store.fault is not None and store.pending


@pytest.mark.parametrize("saves", [0, 1])
def test_flush_with_nothing_new_returns_at_once(tmp_path, saves):
    store = ParamStore(tmp_path / "v.parm", REG)
    for n in range(saves):
        store.save(tree_n(n))
    assert store.flush(WAIT_S)
    t0 = time.monotonic()
    assert store.flush(WAIT_S) and time.monotonic() - t0 < 0.1
    assert store.close()


SAVER = """
import sys
from mavhexa.core.autopilot.params import ParamRegistry, Tree
from mavhexa.shell.paramfile import ParamStore
reg = ParamRegistry()
store = ParamStore(sys.argv[1], reg)
n = 0
while True:
    n += 1
    store.save(reg.set(reg.set(Tree(), "SIM_DIST_FN", n / 100.0), "SIM_DIST_FE", n / 100.0))
    if n == 1:
        store.flush(10.0)
        print("saved", flush=True)
"""


def test_kill9_while_saving_leaves_a_whole_file_from_one_save(tmp_path):
    rng = random.Random(0)
    path = tmp_path / "v.parm"
    for _ in range(3):
        proc = subprocess.Popen([sys.executable, "-c", SAVER, str(path)], stdout=subprocess.PIPE,
                                text=True)
        try:
            assert proc.stdout.readline() == "saved\n"
            time.sleep(rng.uniform(0.05, 0.3))
        finally:
            proc.kill()  # SIGKILL, most likely mid-write
            proc.wait()
            proc.stdout.close()
        values = {name: value for _, name, value in load_file(path)}
        assert set(values) == set(REG.index)
        assert values["SIM_DIST_FN"] == values["SIM_DIST_FE"] > 0, "one complete save"
        remove_stale_temps(path)
        assert [p.name for p in tmp_path.iterdir()] == ["v.parm"]


def test_a_file_loads_whatever_the_order_of_values_that_only_fit_together(tmp_path):
    """SIM_GPS1_HZ 50 needs a lag below 20 ms, which comes later in the (sorted) file."""
    path = tmp_path / "v.parm"
    path.write_text("SIM_GPS1_HZ 50\nSIM_GPS1_LAG_MS 10\n")
    tree, _ = apply_file(REG, Tree(), path)
    assert (tree.config.sensors.gps_rate_hz, tree.config.sensors.gps_lag_s) == (50.0, 0.01)
    path.write_text("SIM_GPS1_HZ 50\nSIM_GPS1_LAG_MS 300\n")
    with pytest.raises(ConfigError, match=r"v.parm:1: SIM_GPS1_HZ = 50 refused"):
        apply_file(REG, Tree(), path)
