"""ground_tools.bench runs and reports its figures (no timing thresholds: it only measures)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("tick_us", "plant_step_us", "tick_us_reference", "plant_step_us_reference",
        "numba_import_s", "first_tick_s")


def run_bench(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "ground_tools.bench", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def test_quick_json_has_every_figure_positive_and_finite():
    out = run_bench("--json", "--quick")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert isinstance(result["jit"], bool)
    for key in KEYS:
        value = result[key]
        if key == "numba_import_s" and value is None:
            continue  # numba is not installed
        assert isinstance(value, float) and math.isfinite(value) and value > 0.0, (key, value)


def test_help():
    out = run_bench("--help")
    assert out.returncode == 0 and "--quick" in out.stdout and "--json" in out.stdout
