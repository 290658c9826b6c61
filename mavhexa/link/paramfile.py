"""The ``--params`` file, saved off the event loop.

:meth:`ParamStore.save` only records the newest :class:`~mavhexa.autopilot.params.Tree` (an
immutable value, safe to hand across threads) and wakes one background writer thread, which
writes it with :func:`~mavhexa.autopilot.params.save_file` (temporary file, fsync, rename,
folder fsync: a ``kill -9`` leaves the previous complete save, plus at most a temporary file
that :func:`~mavhexa.autopilot.params.remove_stale_temps` removes at the next start). Saves
requested while a write is under way coalesce: the next write carries only the newest tree,
so the file is always the newest complete save.

A write that fails (folder removed, disk full, out of file descriptors) never reaches the
caller: :attr:`ParamStore.fault` says why and the newest tree is retried every
:data:`RETRY_S` until a write succeeds, which clears the fault.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from pathlib import Path

from mavhexa.autopilot.params import ParamRegistry, Tree, save_file

RETRY_S = 1.0          # s: a failed write is retried this often
CLOSE_TIMEOUT_S = 3.0  # s: close() waits this long for the newest tree to be written

SaveFile = Callable[[Path, dict[str, float]], None]


class ParamStore:
    """Saves the newest tree to ``path`` on a daemon writer thread.

    ``save_file`` (default :func:`~mavhexa.autopilot.params.save_file`) and ``retry_s`` are
    there for tests. Counters: ``requested`` (save() calls), ``written`` (successful writes),
    ``failed`` (failed writes).
    """

    def __init__(self, path: str | os.PathLike, registry: ParamRegistry, *,
                 retry_s: float = RETRY_S, save_file: SaveFile = save_file) -> None:
        self.path, self.registry, self.retry_s = Path(path), registry, retry_s
        self._save_file = save_file
        self._cond = threading.Condition()
        self._newest: Tree | None = None  # the tree of save() number `requested`, unwritten
        self._written_seq = 0             # the save() number the file holds
        self._stop = False
        self.requested = self.written = self.failed = 0
        self.fault: str | None = None
        self._thread = threading.Thread(target=self._run, name=f"params {self.path}", daemon=True)
        self._thread.start()

    @property
    def pending(self) -> bool:
        """A save() the file does not hold yet."""
        return self._written_seq < self.requested

    def save(self, tree: Tree) -> None:
        """Have ``tree`` written soon; returns at once and never raises."""
        with self._cond:
            self._newest = tree
            self.requested += 1
            self._cond.notify()

    def flush(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` until the file holds the newest save(); whether it does."""
        with self._cond:
            target = self.requested
            return self._cond.wait_for(lambda: self._written_seq >= target, timeout_s)

    def close(self, timeout_s: float = CLOSE_TIMEOUT_S) -> bool:
        """Flush (up to ``timeout_s``), then stop the writer; whether the newest was written."""
        done = self.flush(timeout_s)
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(timeout_s)
        return done

    # ------------------------------------------------------------------ writer thread

    def _run(self) -> None:
        cond = self._cond
        while True:
            with cond:
                cond.wait_for(lambda: self._newest is not None or self._stop)
                if self._stop:
                    return
                tree, seq, self._newest = self._newest, self.requested, None
            try:
                self._save_file(self.path, self.registry.values(tree))
            except Exception as exc:  # noqa: BLE001 - the thread must outlive any failure
                with cond:
                    self.failed += 1
                    self.fault = f"params {self.path}: {getattr(exc, 'strerror', None) or exc}"
                    if self._newest is None:  # nothing newer: retry this one
                        self._newest = tree
                    cond.wait_for(lambda: self._stop, self.retry_s)
                continue
            with cond:
                self.written += 1
                self._written_seq = seq
                self.fault = None
                cond.notify_all()
