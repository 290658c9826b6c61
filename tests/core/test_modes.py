"""The core compiled and as plain Python: the same bits, branch by branch.

tests/core/scenarios.py flies every branch of the core (both plants, both integrators, SMC
with each switching and feed-forward, super-twisting, PID, the saturating mixer with failed
rotors known and unknown, ground contact, arming and disarming, live parameter changes,
turbulence, scripted disturbances and a profile) and digests the state buffer every 50 ticks.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mavhexa.core.flight import jit
from tests.core import scenarios

ROOT = Path(__file__).resolve().parents[2]


def run_in_subprocess(jit_on: bool) -> dict:
    env = {**os.environ, "MAVHEXA_JIT": "1" if jit_on else "0"}
    out = subprocess.run([sys.executable, "-m", "tests.core.scenarios"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600, check=True).stdout
    return json.loads(out)


@pytest.fixture(scope="module")
def plain():
    return run_in_subprocess(jit_on=False)


@pytest.mark.skipif(not jit.HAVE_NUMBA, reason="numba is not installed (or MAVHEXA_JIT=0)")
def test_compiled_and_plain_python_give_the_same_bits(plain):
    compiled = scenarios.run()
    assert compiled.keys() == plain.keys()
    for name in compiled:
        mismatch = [i for i, (a, b) in enumerate(zip(compiled[name], plain[name])) if a != b]
        assert not mismatch, f"{name}: first differing digest at tick {50 * mismatch[0]}"


def test_plain_python_flies_every_scenario(plain):
    """Plain Python is what runs without numba: it must go through every branch too."""
    assert set(plain) == {s[0] for s in scenarios._scenarios()}
    assert all(len(d) > 3 for d in plain.values())
