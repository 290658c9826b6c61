"""The tlog on a full disk: no exception, a fault to report, whole records only, bounded
memory, paced retries, and writing resumes once there is space again.

The full disk is a small tmpfs mounted under tmp_path (we run as root); where mounting is
not permitted the tlog goes to /dev/full instead, so the failure path is always tested (only
the test that needs space to come back then skips, with the reason in the report).
"""

from __future__ import annotations

import errno
import os
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.shell.tlog import FLUSH_BYTES, MAX_PENDING_BYTES, RETRY_S, TlogWriter

SMALL_DISK_BYTES = 2 * MAX_PENDING_BYTES  # room for what the writer keeps once freed
FILL_CHUNK = 4096
STAMP = struct.Struct(">Q")
CRC_LEN = 2


@dataclass
class SmallDisk:
    """A mounted tmpfs of SMALL_DISK_BYTES (``folder``), or None and why not."""

    folder: Path | None
    why_not: str = ""

    def fill(self) -> Path:
        """Take every free byte with a filler file (delete it to free the space)."""
        assert self.folder is not None
        filler = self.folder / "filler"
        with open(filler, "ab", buffering=0) as fh:
            try:
                while True:
                    fh.write(bytes(FILL_CHUNK))
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
        return filler


@pytest.fixture
def small_disk(tmp_path):
    """A tiny tmpfs under tmp_path, unmounted at the end (SmallDisk(None) if not permitted)."""
    folder = tmp_path / "small_disk"
    folder.mkdir()
    cmd = ["mount", "-t", "tmpfs", "-o", f"size={SMALL_DISK_BYTES}", "tmpfs", str(folder)]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        r = subprocess.CompletedProcess(cmd, 1, "", str(exc))
    if r.returncode != 0:
        yield SmallDisk(None, f"mount not permitted: {r.stderr.strip()}")
        return
    try:
        yield SmallDisk(folder)
    finally:
        if subprocess.run(["umount", str(folder)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(folder)], check=True)  # still open: detach


class FakeClock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def frames() -> list[bytes]:
    """Real MAVLink 2 frames of several lengths (STATUSTEXT trims its padding)."""
    mav = mavlink.MAVLink(None, 1, 1)
    return [bytes(mav.statustext_encode(6, b"x" * n).pack(mav)) for n in (1, 7, 20, 33, 50)]


class Feed:
    """Writes numbered records in turn and remembers the ones the writer accepted."""

    def __init__(self, log: TlogWriter) -> None:
        self.log, self.frames, self.accepted, self.sent = log, frames(), [], 0

    def write(self, count: int) -> None:
        for _ in range(count):
            record = (self.sent, self.frames[self.sent % len(self.frames)])
            before = self.log.frames
            self.log.write(*record)
            self.sent += 1
            if self.log.frames > before:
                self.accepted.append(record)

    def expected_bytes(self) -> bytes:
        return b"".join(STAMP.pack(t) + f for t, f in self.accepted)

    def boundaries(self) -> set[int]:
        """Offsets in the stream where a record ends."""
        ends, pos = {0}, 0
        for _, f in self.accepted:
            pos += STAMP.size + len(f)
            ends.add(pos)
        return ends


def parse_records(data: bytes) -> list[tuple[int, bytes]]:
    """(timestamp, frame) of each record; fails on anything that is not whole records."""
    out, pos = [], 0
    while pos < len(data):
        assert data[pos + STAMP.size] == mavlink.PROTOCOL_MARKER_V2, f"not a record at {pos}"
        (stamp,) = STAMP.unpack_from(data, pos)
        payload_len, flags = data[pos + STAMP.size + 1], data[pos + STAMP.size + 2]
        frame_len = mavlink.HEADER_LEN_V2 + payload_len + CRC_LEN
        if flags & mavlink.MAVLINK_IFLAG_SIGNED:
            frame_len += mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
        end = pos + STAMP.size + frame_len
        assert end <= len(data), f"half a record at {pos}"
        out.append((stamp, data[pos + STAMP.size:end]))
        pos = end
    return out


@pytest.fixture
def full_tlog(small_disk, tmp_path):
    """(path of a tlog that cannot be written, the SmallDisk): on the tmpfs, filled, or
    /dev/full where mounting is not permitted."""
    if small_disk.folder is None:
        return Path("/dev/full"), small_disk
    small_disk.fill()
    return small_disk.folder / "x.tlog", small_disk


def test_full_disk_never_raises_and_bounds_memory(full_tlog):
    path, _ = full_tlog
    clock = FakeClock()
    log = TlogWriter(path, clock=clock)
    feed = Feed(log)
    feed.write(100)
    log.flush()
    assert log.fault == f"log {path}: {os.strerror(errno.ENOSPC)}"
    errors = log.write_errors
    feed.write(MAX_PENDING_BYTES // 40)  # ~5 MB of records: more than the writer keeps
    log.flush()
    assert log.write_errors == errors, "no retry before RETRY_S"
    assert log.lost_records > 0 and log.lost_records + len(feed.accepted) == feed.sent
    assert log.pending_bytes <= MAX_PENDING_BYTES
    clock.now_s += RETRY_S
    log.flush()
    assert log.write_errors == errors + 1, "one retry per RETRY_S"
    log.close()  # a last try; no exception either
    assert log.fault is not None and log.pending_bytes > 0


def test_full_disk_keeps_whole_records_and_resumes_when_space_is_freed(small_disk):
    if small_disk.folder is None:
        pytest.skip(f"needs space to come back: {small_disk.why_not} (the /dev/full test ran)")
    path = small_disk.folder / "x.tlog"
    clock = FakeClock()
    log = TlogWriter(path, clock=clock)
    feed = Feed(log)
    feed.write(20)
    log.flush()
    assert log.fault is None and path.stat().st_size % FILL_CHUNK != 0  # room left in its page
    filler = small_disk.fill()
    feed.write(FLUSH_BYTES // 40)  # more than the room: a write stops part-way, then ENOSPC
    assert log.fault is not None and "No space left on device" in log.fault
    cut = path.stat().st_size
    assert cut not in feed.boundaries(), "the kernel took part of a record"
    feed.write(MAX_PENDING_BYTES // 40)
    assert log.lost_records > 0

    filler.unlink()
    log.flush()
    assert log.fault is not None, "not retried before RETRY_S"
    clock.now_s += RETRY_S
    log.flush()
    assert log.fault is None and log.pending_bytes == 0
    feed.write(100)
    log.close()
    data = path.read_bytes()
    assert data == feed.expected_bytes(), "the accepted records, whole and in order"
    assert parse_records(data) == feed.accepted
    tlog = mavutil.mavlink_connection(str(path))
    count = 0
    while (msg := tlog.recv_match()) is not None:
        assert msg.get_type() == "STATUSTEXT"
        count += 1
    tlog.close()
    assert count == len(feed.accepted)


def test_healthy_writes_do_not_drop_or_fault(tmp_path):
    log = TlogWriter(tmp_path / "x.tlog")
    feed = Feed(log)
    feed.write(3 * MAX_PENDING_BYTES // 40)  # written out every FLUSH_BYTES: never full
    log.close()
    assert log.lost_records == 0 and log.write_errors == 0 and log.fault is None
    assert (tmp_path / "x.tlog").read_bytes() == feed.expected_bytes()
