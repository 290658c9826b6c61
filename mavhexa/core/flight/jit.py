"""The compile decorators: :func:`kernel` compiles a core function with numba, or leaves it as it is.

numba is used unless it is missing, ``MAVHEXA_JIT=0`` is set, or ``NUMBA_DISABLE_JIT=1``
(:data:`HAVE_NUMBA` tells which): the process decides that once, in :mod:`mavhexa.numba_setup`,
which is also where numba is configured and its on-disk cache keyed; this module only reads the
decision. Compiled functions are cached on disk (numba's cache: ``__pycache__`` beside the
source, or ``NUMBA_CACHE_DIR``). Without numba the same functions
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

from mavhexa.numba_setup import HAVE_NUMBA, numba

__all__ = ["HAVE_NUMBA", "borrow", "floats", "kernel", "numba", "objects", "parallel_kernel",
           "prange", "standalone_kernel"]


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


def objects(items):
    """A list of objects for compiled code (numba's typed List when compiled, else a list)."""
    if HAVE_NUMBA:
        from numba.typed import List
        return List(items)
    return list(items)


def floats(values):
    """A flat float buffer for the core: a float64 array when compiled, a list of floats when not
    (plain Python is several times faster on lists than on numpy scalars)."""
    if HAVE_NUMBA:
        import numpy as np
        return np.array(values, dtype=np.float64)
    return [float(v) for v in values]
