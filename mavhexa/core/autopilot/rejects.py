"""Input the link layer refused: counted for SYS_STATUS, summed up in a rate-limited STATUSTEXT.

The shells (the runtime, LockstepSim) tell the autopilot (``Autopilot.rejected``) of every frame
a codec dropped and of every datagram a full inbox shed. SYS_STATUS carries the totals since
start, each saturating at 65535:

- ``errors_comm``: everything refused or shed;
- ``errors_count1``: framing (a bad prefix, length or CRC, a truncated frame, an unknown id);
- ``errors_count2``: signing (unsigned and not read-only, a bad signature, a replay or stale
  timestamp, an unsigned sender that is not a peer);
- ``errors_count3``: shed (datagrams dropped unread by a full inbox during a flood, frames of
  new senders refused because the peer table is full);
- ``errors_count4``: internal faults (exceptions the vehicle caught and survived), not input.

A STATUSTEXT ("Refused 37 frames: 30 malformed, 7 unsigned") sums up what was refused since the
previous one, at most once every :data:`REPORT_EVERY_S` of simulation time.
"""

from __future__ import annotations

import math

REPORT_EVERY_S = 5.0
UINT16_MAX = 65535
#: reason -> SYS_STATUS group: 0 framing (errors_count1), 1 signing (2), 2 shed (3).
#: "stranger": a valid but unsigned frame from a sender not yet a peer, with a key set;
#: "peer_limit": a frame from a new sender while the link's peer table is full of live peers
GROUPS = {"malformed": 0, "unknown": 0, "unsigned": 1, "bad_signature": 1, "replay": 1,
          "stranger": 1, "shed": 2, "peer_limit": 2}


class RejectLog:
    """Totals by reason, and the refusals not yet reported."""

    def __init__(self) -> None:
        self.totals = dict.fromkeys(GROUPS, 0)
        self._groups = [0, 0, 0]  # the totals summed by group, for SYS_STATUS
        self._pending: dict[str, int] = {}
        self._reported_s = -math.inf

    @property
    def total(self) -> int:
        return sum(self.totals.values())

    def add(self, reason: str, count: int, now_s: float) -> str | None:
        """Count ``count`` refusals for ``reason`` (a GROUPS key) at simulation time ``now_s``;
        the report text if one is due."""
        self.totals[reason] += count
        self._groups[GROUPS[reason]] += count
        self._pending[reason] = self._pending.get(reason, 0) + count
        if now_s - self._reported_s < REPORT_EVERY_S:
            return None
        self._reported_s = now_s
        pending, self._pending = self._pending, {}
        detail = ", ".join(f"{n} {name}" for name, n in sorted(pending.items(), key=lambda kv: -kv[1]))
        return f"Refused {sum(pending.values())} frames: {detail}"

    def sys_status_errors(self, faults: int = 0) -> tuple[int, int, int, int, int]:
        """SYS_STATUS (errors_comm, errors_count1, .._count2, .._count3, .._count4); ``faults``:
        exceptions the vehicle caught (``Autopilot.faults``), carried in errors_count4."""
        framing, signing, shed = self._groups
        totals = (framing + signing + shed, framing, signing, shed, faults)
        return tuple(min(v, UINT16_MAX) for v in totals)  # type: ignore[return-value]
