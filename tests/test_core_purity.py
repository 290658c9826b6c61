"""The core is sans-I/O: no clocks, sockets, event loops, threads, files, environment or global
random state, and no edits of ``sys.modules``. Every module of the pure packages is checked;
the shells (the runtime, the command line, UDP, the tlog, the parameter and config files, the
dashboard's server) are the only places that may do any of it."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "mavhexa"
#: the shell modules (and numba_setup.py, the process's compile switch, which reads the
#: environment and configures numba for the core): everything else under mavhexa/ but testing/
#: (the tools for tests) and the entry points is core
SHELLS = {"cli.py", "runtime.py", "configfile.py", "numba_setup.py", "link/udp.py", "link/tlog.py",
          "link/paramfile.py", "web/server.py"}
CORE = sorted(p for p in ROOT.rglob("*.py")
              if str(p.relative_to(ROOT)) not in SHELLS and p.name != "__main__.py"  # entry points
              and p.relative_to(ROOT).parts[0] != "testing")
FORBIDDEN_MODULES = {"asyncio", "socket", "time", "random", "datetime", "threading", "select",
                     "selectors", "subprocess", "os", "pathlib", "shutil", "tempfile", "io",
                     "concurrent", "multiprocessing", "signal"}
FORBIDDEN_CALLS = {"print", "input", "open"}
GLOBAL_RANDOM = {"seed", "rand", "randn", "random", "normal", "uniform", "randint", "choice"}


def test_the_split_covers_the_package():
    assert len(CORE) > 40 and all((ROOT / s).is_file() for s in SHELLS)


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(ROOT)))
def test_core_module_does_no_io(path):
    tree = ast.parse(path.read_text())
    where = str(path.relative_to(ROOT))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name.split(".")[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [(node.module or "").split(".")[0]]
        else:
            names = []
        assert not FORBIDDEN_MODULES & set(names), f"{where}:{node.lineno} imports {names}"
        if isinstance(node, ast.Attribute) and node.attr in GLOBAL_RANDOM:
            base = node.value
            if isinstance(base, ast.Attribute) and base.attr == "random":
                pytest.fail(f"{where}:{node.lineno} uses the global numpy random state")
        if isinstance(node, ast.Attribute) and node.attr == "modules" and \
                isinstance(node.value, ast.Name) and node.value.id == "sys":
            pytest.fail(f"{where}:{node.lineno} touches sys.modules")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in FORBIDDEN_CALLS, f"{where}:{node.lineno} calls {node.func.id}"
