"""Telemetry logs in the tlog format of MAVProxy and QGC: per frame, a big-endian uint64
timestamp in microseconds since the Unix epoch, then the raw MAVLink frame.

Records collect in memory and reach the file at :meth:`TlogWriter.flush`, which the runtime
calls after every batch of ticks and datagrams (about once a millisecond of wall time at most),
so a ``kill -9`` loses at most the last batch; one ``write`` per flush carries whole records
only, so the file never ends in half a record unless the kernel itself is cut off mid-write.
"""

from __future__ import annotations

import os
import struct

_STAMP = struct.Struct(">Q")
FLUSH_BYTES = 64 * 1024  # a batch this large is written at once, flush or not


class TlogWriter:
    """Append frames to a .tlog file; :meth:`flush` writes them out, :meth:`close` also syncs."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = path
        self._fh = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by close()
        self._pending = bytearray()
        self.frames = 0

    def write(self, time_us: int, frame: bytes) -> None:
        self._pending += _STAMP.pack(time_us)
        self._pending += frame
        self.frames += 1
        if len(self._pending) >= FLUSH_BYTES:
            self.flush()

    def flush(self) -> None:
        """Hand every whole record so far to the kernel (one write; no fsync)."""
        data, self._pending = memoryview(self._pending), bytearray()
        while data:
            data = data[self._fh.write(data):]

    def close(self) -> None:
        if self._fh.closed:
            return
        self.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
