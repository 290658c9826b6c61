"""Telemetry logs in the tlog format of MAVProxy and QGC: per frame, a big-endian uint64
timestamp in microseconds since the Unix epoch, then the raw MAVLink frame.

Records collect in memory and reach the file at :meth:`TlogWriter.flush`, which the runtime
calls after every batch of ticks and datagrams (about once a millisecond of wall time at most),
so a ``kill -9`` loses at most the last batch.

The file holds whole records only, in order: only new records are ever dropped, and when the
kernel took part of one (a disk filling up), the rest of it goes first once writing works
again. A write that fails (full disk, I/O error) never raises: :attr:`TlogWriter.fault` says
why, the unwritten records wait (at most :data:`MAX_PENDING_BYTES`; newer ones are dropped
whole and counted in :attr:`TlogWriter.lost_records`) and writing is retried every
:data:`RETRY_S`.
"""

from __future__ import annotations

import errno
import os
import struct
import time
from collections.abc import Callable

_STAMP = struct.Struct(">Q")
FLUSH_BYTES = 64 * 1024             # a batch this large is written at once, flush or not
MAX_PENDING_BYTES = 4 * 1024 * 1024  # unwritten records kept while writing fails, at most
RETRY_S = 1.0                       # a failed write is retried this often (clock seconds)


class TlogWriter:
    """Append frames to a .tlog file; :meth:`flush` writes them out, :meth:`close` also syncs.

    Opening raises OSError (a bad path is a startup error); nothing after that does.
    ``clock`` (seconds, monotonic) paces the retries.
    """

    def __init__(self, path: str | os.PathLike, clock: Callable[[], float] = time.monotonic) -> None:
        self.path = path
        self._fh = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by close()
        self._clock = clock
        self._pending = bytearray()   # unwritten bytes: whole records, maybe after a record's rest
        self._retry_at = 0.0          # while failing: no write before this clock time
        self.frames = 0               # records accepted
        self.lost_records = 0         # records dropped whole: the pending bytes were full
        self.write_errors = 0         # writes that failed
        self.fault: str | None = None  # why the last write failed; None once one succeeds

    @property
    def pending_bytes(self) -> int:
        """Bytes accepted but not yet in the file."""
        return len(self._pending)

    def write(self, time_us: int, frame: bytes) -> None:
        """Queue one record (dropped, and counted, if the pending bytes are full)."""
        if len(self._pending) + _STAMP.size + len(frame) > MAX_PENDING_BYTES:
            self.lost_records += 1
            return
        self._pending += _STAMP.pack(time_us)
        self._pending += frame
        self.frames += 1
        if len(self._pending) >= FLUSH_BYTES:
            self.flush()

    def flush(self) -> None:
        """Hand the pending bytes to the kernel (no fsync); after a failure, only once
        RETRY_S has passed."""
        if self._pending and not self._fh.closed and (self.fault is None
                                                      or self._clock() >= self._retry_at):
            self._write_pending()

    def close(self) -> None:
        """A last write (even before the retry time), fsync, close. What could not be
        written stays counted in :attr:`pending_bytes`."""
        if self._fh.closed:
            return
        if self._pending:
            self._write_pending()
        try:
            os.fsync(self._fh.fileno())
        except OSError as exc:
            self._failed(exc)
        try:
            self._fh.close()
        except OSError as exc:
            self._failed(exc)

    def _write_pending(self) -> None:
        try:
            while self._pending:
                written = self._fh.write(self._pending)
                if not written:  # never for a regular file; do not spin on it
                    raise OSError(errno.EIO, "the write took no bytes")
                del self._pending[:written]
        except OSError as exc:
            self._failed(exc)
        else:
            self.fault = None

    def _failed(self, exc: OSError) -> None:
        self.write_errors += 1
        self.fault = f"log {self.path}: {exc.strerror or exc}"
        self._retry_at = self._clock() + RETRY_S
