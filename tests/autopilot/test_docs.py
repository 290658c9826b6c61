"""docs/mavlink.md lists every parameter, command, message and mode the code supports."""

import re
from pathlib import Path

from pymavlink.dialects.v20 import all as every

from mavhexa.core.autopilot.autopilot import HANDLED_MESSAGES
from mavhexa.core.autopilot.commands import supported_commands
from mavhexa.core.autopilot.modes import SUPPORTED
from mavhexa.core.autopilot.params import markdown_table
from mavhexa.core.autopilot.telemetry import STREAMS

DOC = (Path(__file__).resolve().parents[2] / "docs" / "mavlink.md").read_text()
MSG_NAMES = {v: k.removeprefix("MAVLINK_MSG_ID_") for k, v in vars(every).items()
             if k.startswith("MAVLINK_MSG_ID_")}


def test_parameter_table_is_the_generated_one():
    body = DOC.split("<!-- params:begin", 1)[1].split("-->", 1)[1].split("<!-- params:end -->")[0]
    assert body.strip() == markdown_table().strip(), "regenerate: mavhexa --param-table"


def test_every_command_message_and_mode_is_documented():
    for name in supported_commands():
        assert f"| {name} (" in DOC, name
    for name in HANDLED_MESSAGES:
        assert f"| {name} |" in DOC or f"| {name}, " in DOC or f", {name} |" in DOC, name
    for mode in SUPPORTED:
        assert re.search(rf"\| {int(mode)} \| {mode.name} \|", DOC), mode


def test_telemetry_table_matches_the_rates():
    for s in STREAMS:
        name = MSG_NAMES[s.msg_id]
        rate = "on request" if s.rate_hz == 0 else f"{s.rate_hz:g}"
        assert re.search(rf"\| {name} \| {re.escape(rate)} \|", DOC), (name, rate)
