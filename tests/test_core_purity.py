"""The core is sans-I/O: no clocks, sockets, event loops or global random state."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "mavhexa"
CORE = [ROOT / "params.py", ROOT / "frames.py", ROOT / "vehicle.py", ROOT / "batch.py",
        *sorted((ROOT / "model").glob("*.py")), *sorted((ROOT / "core").glob("*.py")),
        ROOT / "link" / "codec.py", ROOT / "link" / "signing.py", ROOT / "autopilot" / "rejects.py",
        ROOT / "autopilot" / "failsafe.py"]
FORBIDDEN_MODULES = {"asyncio", "socket", "time", "random", "datetime", "threading", "select",
                     "selectors", "subprocess"}
GLOBAL_RANDOM = {"seed", "rand", "randn", "random", "normal", "uniform", "randint", "choice"}


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(ROOT)))
def test_core_module_does_no_io(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name.split(".")[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [(node.module or "").split(".")[0]]
        else:
            names = []
        assert not FORBIDDEN_MODULES & set(names), f"{path.name} imports {names}"
        if isinstance(node, ast.Attribute) and node.attr in GLOBAL_RANDOM:
            base = node.value
            if isinstance(base, ast.Attribute) and base.attr == "random":
                pytest.fail(f"{path.name}:{node.lineno} uses the global numpy random state")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in {"print", "input"}, f"{path.name}:{node.lineno}"
