"""The compile switch: :func:`kernel` compiles a core function with numba, or leaves it as it is.

numba is used unless it is missing, ``MAVHEXA_JIT=0`` is set, or ``NUMBA_DISABLE_JIT=1``
(:data:`HAVE_NUMBA` tells which). Compiled functions are cached on disk (numba's cache:
``__pycache__`` beside the source, or ``NUMBA_CACHE_DIR``). Without numba the same functions
run as plain Python on lists of floats, with the same arithmetic and so the same bits: the core
avoids what the two disagree on (``sum``, ``math.hypot``, ``**``, ``min``/``max`` with NaN).

numba keeps Python's error model here: a float division by zero raises ZeroDivisionError in
both modes. (numpy's model, which drops the zero test, was faster while the tick was a tree of
calls, but once they are inlined it is slower: the tests' branches keep LLVM from turning the
tick's guarded divisions and square roots into unconditional ones on the critical path.)

Two decorators: :func:`kernel` for the functions of the tick, which numba inlines into their
compiled callers (a call between compiled functions passes every array as seven words and
checks an error status afterwards), and :func:`standalone_kernel` for the entry points and the
big or rarely run parts (the mixer's saturated path, the turbulence retune, the PID and the
paper model), which stay calls so that the tick compiles in reasonable time.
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

CORE_DIR = Path(__file__).resolve().parent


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


def standalone_kernel(fn):
    """``fn`` compiled (nopython, cached) when numba is on, else ``fn`` itself; compiled
    callers call it."""
    if not HAVE_NUMBA:
        return fn
    return numba.njit(cache=True)(fn)


def kernel(fn):
    """As :func:`standalone_kernel`, and inlined into compiled callers (numba IR inlining)."""
    if not HAVE_NUMBA:
        return fn
    return numba.njit(cache=True, inline="always")(fn)


def parallel_kernel(fn):
    """As :func:`standalone_kernel`, with ``prange`` loops run across the cores."""
    if not HAVE_NUMBA:
        return fn
    return numba.njit(cache=True, parallel=True)(fn)


if HAVE_NUMBA:
    from numba.core import cgutils
    from numba.extending import intrinsic

    prange = numba.prange

    @intrinsic
    def borrow(typingctx, array):
        """A view of ``array`` without reference counting (a null meminfo), valid while the
        caller holds ``array``. numba counts references to an array with an atomic add at
        assignments and calls, and its pruning leaves dozens of such pairs in a tick; on a
        borrowed view they do nothing, and the rows of a batch, which share their parent's
        count, no longer contend for it across the cores."""
        def codegen(context, builder, sig, args):
            src = context.make_array(sig.args[0])(context, builder, args[0])
            view = context.make_array(sig.return_type)(context, builder)
            for field in ("parent", "nitems", "itemsize", "data", "shape", "strides"):
                setattr(view, field, getattr(src, field))
            view.meminfo = cgutils.get_null_value(view.meminfo.type)
            return view._getvalue()
        return array(array), codegen
else:
    prange = range

    def borrow(array):
        """``array`` itself (plain Python counts its references anyway)."""
        return array


def floats(values):
    """A flat float buffer for the core: a float64 array when compiled, a list of floats when not
    (plain Python is several times faster on lists than on numpy scalars)."""
    if HAVE_NUMBA:
        import numpy as np
        return np.array(values, dtype=np.float64)
    return [float(v) for v in values]
