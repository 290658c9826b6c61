"""The dashboard's core (its messages, control validation, access rules, the protocol) is sans-I/O."""

import pathlib

import pytest

from tests import test_core_purity as purity

WEB = pathlib.Path(__file__).resolve().parents[2] / "mavhexa" / "web"
PURE = [WEB / name for name in ("messages.py", "controls.py", "access.py", "simulator.py")]


@pytest.mark.parametrize("path", PURE, ids=lambda p: p.name)
def test_web_core_module_does_no_io(path):
    purity.test_core_module_does_no_io(path)
