"""The pymavlink example of docs/quickstart.md flies as printed."""

import subprocess
import sys
from pathlib import Path

from tests.integration.conftest import REPO, SPEEDUP, free_udp_port, timeout

DOC = Path(REPO, "docs", "quickstart.md").read_text()


def test_quickstart_pymavlink_block_runs(vehicle):
    block = DOC.split("<!-- quickstart-pymavlink", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    port = free_udp_port()
    script = block.replace("udpin:0.0.0.0:14540", f"udpin:127.0.0.1:{port}")  # loopback only
    assert script != block
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        vehicle("--link", f"udpout:127.0.0.1:{port}", "--speedup", str(SPEEDUP))
        out, _ = proc.communicate(timeout=timeout(60))
    finally:
        proc.kill()
    last = out.splitlines()[-1].split()
    assert proc.returncode == 0
    assert float(last[4]) == 15.0 or abs(float(last[4]) - 15.0) < 0.05  # alt
    assert abs(float(last[7]) - 90.0) < 1.0                              # yaw
