"""Nothing lost: parameter saves survive SIGKILL whole; the tlog is flushed per batch and
parses to the end after SIGKILL."""

from __future__ import annotations

import struct

from ground_tools.robustness import killnine
from mavhexa.core.autopilot.params import ParamRegistry, Tree
from mavhexa.shell.paramfile import load_file, remove_stale_temps, save_file
from mavhexa.shell.tlog import TlogWriter


def test_kill9_during_parameter_saves_leaves_a_whole_file_from_one_save():
    r = killnine.param_kill(rounds=3, seed=1)
    assert r["files_valid"] == 3, r["runs"]
    assert all(run["saved"] > 0 for run in r["runs"]), "the floods did save"
    assert r["temp_files_after_restart"] == 0


def test_kill9_while_flying_the_tlog_parses_up_to_the_last_second():
    r = killnine.tlog_kill()
    assert r["ok"], r


def test_tlog_records_reach_the_file_whole_at_each_flush(tmp_path):
    path = tmp_path / "x.tlog"
    log = TlogWriter(path)
    log.write(1_000_000, b"\xfd\x00" + bytes(10))
    assert path.stat().st_size == 0  # collected in memory until the batch ends
    log.flush()
    assert path.read_bytes() == struct.pack(">Q", 1_000_000) + b"\xfd\x00" + bytes(10)
    for i in range(2000):  # a large batch goes out by itself, in whole records
        log.write(i, bytes(40))
    size = path.stat().st_size
    assert size > 20 and (size - 20) % 48 == 0
    log.close()
    assert path.stat().st_size == 20 + 2000 * 48


def test_stale_temporary_files_of_a_killed_save_are_removed(tmp_path):
    path = tmp_path / "vehicle.parm"
    save_file(path, ParamRegistry().values(Tree()))
    assert [p.name for p in tmp_path.iterdir()] == ["vehicle.parm"]  # a save leaves no temp
    (tmp_path / ".vehicle.parm.abc123.tmp").write_text("SIM_MASS 4\nSIM_")  # killed mid-write
    (tmp_path / ".other.parm.x.tmp").write_text("")
    assert [p.name for p in remove_stale_temps(path)] == [".vehicle.parm.abc123.tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.parm.x.tmp", "vehicle.parm"]
    assert len(load_file(path)) == len(ParamRegistry().defs)
