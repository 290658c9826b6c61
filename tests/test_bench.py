"""ground_tools.bench runs and reports its figures (no timing thresholds: it only measures)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("tick_us", "tick_us_pid", "tick_us_rotor_failed", "rotor_failed_saturated_fraction",
        "plant_step_us", "kernel_tick_us", "env_sample_us", "signals_us", "realtime_factor",
        "tick_us_plain", "first_tick_s")
NUMBA_KEYS = ("numba_import_s", "call_overhead_us")  # None without numba
PROCESS_KEYS = ("startup_s", "rtf_max", "jitter_p50_ms", "jitter_p99_ms", "ack_rtt_p50_ms",
                "ack_rtt_p99_ms")
BATCH_N = ("1", "10", "100", "1000", "10000")
BATCH_N_PLAIN = ("1", "10", "100")


def run_bench(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "ground_tools.bench", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


def positive(value) -> bool:
    return isinstance(value, float) and math.isfinite(value) and value > 0.0


@pytest.fixture(scope="module")
def quick() -> dict:
    out = run_bench("--json", "--quick")  # about 30 s on 2 cores, the process figures included
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.slow
def test_quick_json_has_every_figure_positive_and_finite(quick):
    assert isinstance(quick["jit"], bool)
    assert isinstance(quick["python"], str) and quick["python"].startswith("3.")
    assert isinstance(quick["cores"], int) and quick["cores"] >= 1
    for key in KEYS + PROCESS_KEYS:
        assert positive(quick[key]), (key, quick.get(key))
    for key in NUMBA_KEYS:
        assert positive(quick[key]) if quick["jit"] else quick[key] is None, (key, quick[key])
    assert quick["rotor_failed_saturated_fraction"] <= 1.0
    assert "first_tick_cold_s" not in quick and "process_error" not in quick


@pytest.mark.slow
def test_quick_json_has_the_batch_at_every_n(quick):
    for key, sizes in (("batch_vehicle_steps_per_s", BATCH_N),
                       ("batch_vehicle_steps_per_s_plain", BATCH_N_PLAIN)):
        assert tuple(quick[key]) == sizes, key
        for n, value in quick[key].items():
            assert positive(value), (key, n, value)


@pytest.mark.slow
def test_the_table_shows_the_figures_and_no_process_section_without_them(quick):
    from ground_tools.bench import table
    text = table(quick)
    assert "Vehicle.step, SMC" in text and "N=10000" in text and "vehicle process" in text
    alone = {k: v for k, v in quick.items() if k not in PROCESS_KEYS}
    assert "vehicle process" not in table(alone)


def test_help():
    out = run_bench("--help")
    assert out.returncode == 0
    assert all(flag in out.stdout for flag in ("--quick", "--json", "--cold", "--no-process"))
