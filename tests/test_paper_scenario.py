"""The paper's scenario tool writes its figures and metrics, and the metrics mean something."""

import json
import subprocess
import sys

import pytest

from ground_tools import paper_scenario as ps

KEYS = {"alt_rise_s", "alt_settling_s", "alt_overshoot_pct", "alt_rms_m", "yaw_rms_deg",
        "tilt_rms_deg", "chattering", "saturation_frac", "max_abs_S"}


def test_cli_writes_four_figures_and_metrics(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "ground_tools.paper_scenario", "--out", str(out),
                           "--seconds", "16", "--only", "paper,smc"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in ("fig6_altitude.png", "fig7_pitch.png", "fig8_roll.png", "fig9_yaw.png"):
        assert (out / name).stat().st_size > 10_000
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"paper", "smc"}
    for m in metrics.values():
        assert KEYS <= set(m)
        assert set(m["max_abs_S"]) == {"x", "y", "z", "roll", "pitch", "yaw"}


def test_unknown_configuration_is_refused(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ground_tools.paper_scenario", "--out", str(tmp_path),
                           "--only", "lqr"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "lqr" in proc.stderr


def test_step_metrics_on_a_known_response():
    import numpy as np
    t = np.linspace(0, 20, 20001)
    y = 10 * (1 - np.exp(-t))  # first order, tau = 1 s
    m = ps.step_metrics(t, y, 0.0, 20.0, 0.0, 10.0)
    assert m["rise_s"] == pytest.approx(np.log(9), abs=2e-3)  # 10-90 %: tau ln 9
    assert m["settling_s"] == pytest.approx(np.log(50), abs=2e-3)  # 2 %: tau ln 50
    assert m["overshoot_pct"] == 0.0
