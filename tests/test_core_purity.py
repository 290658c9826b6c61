"""The core is sans-I/O: no clocks, sockets, event loops, threads, files, environment or global
random state, and no edits of ``sys.modules``. Every module under mavhexa/core/ is checked, and
none of them imports a shell; mavhexa/shell/ (the runtime, the command line, UDP, the tlog, the
parameter and config files, the dashboard's server) is the only place that may do any of it."""

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "mavhexa"
CORE = sorted((PACKAGE / "core").rglob("*.py"))
#: what lives beside the core and the shells: the package's docstring, ``python -m mavhexa``,
#: and the process's compile switch (it reads the environment and configures numba for the core)
TOP_LEVEL = {"__init__.py", "__main__.py", "numba_setup.py"}
FOLDERS = {"core", "shell", "testing"}
FORBIDDEN_MODULES = {"asyncio", "socket", "time", "random", "datetime", "threading", "select",
                     "selectors", "subprocess", "os", "pathlib", "shutil", "tempfile", "io",
                     "concurrent", "multiprocessing", "signal"}
FORBIDDEN_CALLS = {"print", "input", "open"}
GLOBAL_RANDOM = {"seed", "rand", "randn", "random", "normal", "uniform", "randint", "choice"}


def test_the_tree_is_the_core_the_shells_and_the_test_tools():
    top = {p.name for p in PACKAGE.iterdir() if p.name != "__pycache__"}
    assert top == TOP_LEVEL | FOLDERS
    assert len(CORE) > 40


def _imports(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield node, [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            yield node, [node.module or ""]


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_core_module_imports_no_shell(path):
    where = str(path.relative_to(PACKAGE))
    for node, names in _imports(ast.parse(path.read_text())):
        for name in names:
            assert not name.startswith(("mavhexa.shell", "mavhexa.testing", "ground_tools")), \
                f"{where}:{node.lineno} imports {name}"


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_core_module_does_no_io(path):
    tree = ast.parse(path.read_text())
    where = str(path.relative_to(PACKAGE))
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
