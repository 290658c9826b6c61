"""The process's compile switch, decided once at import: whether the flight core is compiled by
numba (``MAVHEXA_JIT=0`` or ``NUMBA_DISABLE_JIT=1`` say no, and so does numba's absence), and
numba's configuration for it: the loop vectoriser off, the core's functions cached under a stamp
of all the core's sources, numba's CPU target started without probing scipy's BLAS.

This is the one module that reads the environment and touches ``sys.modules`` on the core's
behalf; the core (:mod:`mavhexa.core.flight.jit`) only reads :data:`HAVE_NUMBA`.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

try:
    if os.environ.get("MAVHEXA_JIT", "1") == "0":
        raise ImportError("MAVHEXA_JIT=0")
    import numba
    from numba.core import caching
    HAVE_NUMBA = not numba.config.DISABLE_JIT
except ImportError:
    numba = None
    HAVE_NUMBA = False

CORE_DIR = Path(__file__).resolve().parent / "core" / "flight"


def core_stamp() -> tuple:
    """(name, mtime, size) of every core source: what a cached kernel was compiled from."""
    return tuple((p.name, p.stat().st_mtime_ns, p.stat().st_size)
                 for p in sorted(CORE_DIR.glob("*.py")))


def _install_core_locators() -> None:
    """numba keys a cached function on its own file alone, but a kernel inlines the core
    functions it calls from other files: after an edit there (or an upgrade that touches only
    one file) the stale machine code would load. The core's functions are cached under a stamp
    of every core source instead (numba's three file-backed cache places, in its order)."""
    stamp = core_stamp()

    def locator(base):
        class CoreLocator(base):
            def get_source_stamp(self):
                return stamp

            @classmethod
            def from_function(cls, py_func, py_file):
                if Path(py_file).resolve().parent != CORE_DIR:
                    return None
                return super().from_function(py_func, py_file)
        return CoreLocator

    ours = [locator(base) for base in (caching.UserProvidedCacheLocator,
                                       caching.InTreeCacheLocator, caching.UserWideCacheLocator)]
    caching.CacheImpl._locator_classes[:0] = ours


def _start_numba() -> None:
    """Start numba's CPU target now, with scipy.linalg hidden unless something imported it already:
    numba probes scipy's BLAS as it starts (0.1-0.2 s, most of a warm start), and the core needs
    no linear algebra. numba's own np.linalg still finds scipy when imported later."""
    hide = "scipy.linalg" not in sys.modules
    if hide:
        sys.modules["scipy.linalg"] = None  # type: ignore[assignment]  # import -> ImportError
    try:
        from numba.core.registry import cpu_target
        cpu_target.target_context.refresh()
    finally:
        if hide and sys.modules.get("scipy.linalg", 0) is None:
            del sys.modules["scipy.linalg"]


if HAVE_NUMBA:
    if "NUMBA_LOOP_VECTORIZE" not in os.environ:
        # The core's loops are short (6 rotors, 19 states) and run between scalar stores and
        # loads of the same buffer: vectorised, they cost more than they save (overlap checks,
        # remainder loops, vector loads of values just stored one by one, which the CPU cannot
        # forward). Scalar code has the same bits (numba vectorises no float reductions).
        # This is numba's setting for the whole process.
        numba.config.LOOP_VECTORIZE = 0
    _install_core_locators()
    _start_numba()


