"""Telemetry logs in the tlog format of MAVProxy and QGC: per frame, a big-endian uint64
timestamp in microseconds since the Unix epoch, then the raw MAVLink frame."""

from __future__ import annotations

import os
import struct

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Append frames to a .tlog file; :meth:`close` flushes and syncs it."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = path
        self._fh = open(path, "wb")  # noqa: SIM115 - closed by close()
        self.frames = 0

    def write(self, time_us: int, frame: bytes) -> None:
        self._fh.write(_STAMP.pack(time_us))
        self._fh.write(frame)
        self.frames += 1

    def close(self) -> None:
        if self._fh.closed:
            return
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
