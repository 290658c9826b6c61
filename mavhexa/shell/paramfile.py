"""The ``--params`` file: its format, and saving it off the event loop.

The format is MAVProxy's: ``NAME VALUE`` lines (or ``NAME,VALUE``), ``#`` comments; values are
written so that they read back exactly (:func:`format_value`). :func:`save_file` writes
atomically: a temporary file, fsync, rename, folder fsync, so a ``kill -9`` leaves the previous
complete save, plus at most a temporary file that :func:`remove_stale_temps` removes at the next
start. :func:`apply_file` reads a file into a :class:`~mavhexa.core.autopilot.params.Tree`.

:meth:`ParamStore.save` only records the newest tree (an immutable value, safe to hand across
threads) and wakes one background writer thread, which writes it with :func:`save_file`. Saves
requested while a write is under way coalesce: the next write carries only the newest tree, so
the file is always the newest complete save.

A write that fails (folder removed, disk full, out of file descriptors) never reaches the
caller: :attr:`ParamStore.fault` says why and the newest tree is retried every
:data:`RETRY_S` until a write succeeds, which clears the fault.
"""

from __future__ import annotations

import math
import os
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

from mavhexa.core.autopilot.params import ParamError, ParamRegistry, Tree
from mavhexa.core.params import ConfigError

TEMP_SUFFIX = ".tmp"   # save_file's temporary files: .NAME.<random>.tmp beside the file
RETRY_S = 1.0          # s: a failed write is retried this often
CLOSE_TIMEOUT_S = 3.0  # s: close() waits this long for the newest tree to be written

EXACT_INT_MAX = 2 ** 53  # whole numbers up to this are written as integers


def format_value(value: float) -> str:
    """Text that reads back (``float(text)``) as exactly ``value``: a whole number as an
    integer ("2147483647"), anything else as its repr ("401.07045659157626", "-0.0")."""
    value = float(value)
    negative_zero = value == 0.0 and math.copysign(1.0, value) < 0.0
    if value.is_integer() and abs(value) <= EXACT_INT_MAX and not negative_zero:
        return str(int(value))
    return repr(value)


def save_file(path: str | os.PathLike, values: dict[str, float]) -> None:
    """Write ``NAME VALUE`` lines (values exact: :func:`format_value`) atomically: a temporary
    file, fsync, rename, fsync the folder."""
    path = Path(path)
    text = "".join(f"{name} {format_value(value)}\n" for name, value in sorted(values.items()))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent or ".", os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files that saves of ``path`` left behind when the process was
    killed mid-save (the file itself is whole: the rename is atomic); the ones removed."""
    path = Path(path)
    stale = sorted((path.parent or Path(".")).glob(f".{path.name}.*{TEMP_SUFFIX}"))
    for tmp in stale:
        tmp.unlink(missing_ok=True)
    return stale


def load_file(path: str | os.PathLike) -> list[tuple[int, str, float]]:
    """(line number, name, value) of a parameter file: ``NAME VALUE`` or ``NAME,VALUE`` lines,
    ``#`` comments. ConfigError on a line that is neither."""
    out = []
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"cannot read params {path}: {exc.strerror}") from None
    for n, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        try:
            if len(parts) < 2:
                raise ValueError
            out.append((n, parts[0], float(parts[1])))
        except ValueError:
            raise ConfigError(f"{path}:{n}: expected NAME VALUE, got {line!r}") from None
    return out


def apply_file(registry: ParamRegistry, tree: Tree, path: str | os.PathLike
               ) -> tuple[Tree, list[str]]:
    """The tree with a parameter file's values; (tree, names not known). ConfigError on a bad value.

    A file is one set of values: one refused only because of another's value still to come
    (SIM_GPS1_HZ before the SIM_GPS1_LAG_MS that makes it fit) is tried again after the rest,
    until the set is in or nothing more goes in (the first refusal left is the error)."""
    unknown, pending = [], []
    for n, name, value in load_file(path):
        if name not in registry.index:
            unknown.append(name)
        else:
            pending.append((n, name, value))
    while pending:
        refused: list[tuple[int, str, float, ParamError]] = []
        for n, name, value in pending:
            try:
                tree = registry.set(tree, name, value)
            except ParamError as exc:
                refused.append((n, name, value, exc))
        if len(refused) == len(pending):
            n, _, _, exc = refused[0]
            raise ConfigError(f"{path}:{n}: {exc}")
        pending = [(n, name, value) for n, name, value, _ in refused]
    return tree, unknown


SaveFile = Callable[[Path, dict[str, float]], None]


class ParamStore:
    """Saves the newest tree to ``path`` on a daemon writer thread.

    ``save_file`` (default :func:`save_file`) and ``retry_s`` are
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
