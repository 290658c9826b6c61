"""docs/dashboard.md documents exactly the keys the server sends in a frame and a fleet message."""

import json
import re
from pathlib import Path

from websockets.sync.client import connect

from mavhexa.core.dashboard import messages
from tests.web.fakesim import TIMEOUT_FACTOR, FakeSim, SimThread

DOC = Path(__file__).resolve().parents[2] / "docs" / "dashboard.md"


def documented_frame_keys(marker: str = "frame-keys") -> list[str]:
    """The backticked first-column keys of the table after the ``marker`` comment."""
    text = DOC.read_text(encoding="utf-8").split(f"<!-- {marker}", 1)[1]
    keys = []
    for line in text.splitlines()[1:]:
        if not line.startswith("|"):
            if keys:
                break
            continue
        m = re.match(r"\|\s*`([a-z0-9_]+)`\s*\|", line)
        if m:
            keys.append(m.group(1))
    return keys


def test_documented_keys_are_the_keys_built():
    sim = FakeSim()
    sim.tick()
    built = messages.build_frame(sim.signals(), sim.status(), 1, 50.0)
    assert documented_frame_keys() == list(built)


def test_documented_keys_are_the_keys_sent():
    with SimThread() as st, connect(st.ws_url, open_timeout=10 * TIMEOUT_FACTOR) as ws:
        while True:
            message = json.loads(ws.recv(timeout=10 * TIMEOUT_FACTOR))
            if message["type"] == "frame":
                break
    assert list(message) == documented_frame_keys()


def test_documented_fleet_keys_are_the_keys_sent():
    with SimThread(count=2) as st, connect(st.ws_url, open_timeout=10 * TIMEOUT_FACTOR) as ws:
        while True:
            message = json.loads(ws.recv(timeout=10 * TIMEOUT_FACTOR))
            if message["type"] == "fleet":
                break
    assert list(message) == documented_frame_keys("fleet-keys")
    assert list(messages.fleet_message(0.0, [1], [(0.0, 0.0, 0.0)])) == list(message)
