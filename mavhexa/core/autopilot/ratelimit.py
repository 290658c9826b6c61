"""Rate limits for the STATUSTEXTs that a peer can make the vehicle send.

A peer decides how often the vehicle complains: every unsupported request, refused parameter
or bad set point it sends is answered by a warning to *every* GCS. :class:`TextLimiter` keeps
that bounded, on simulation time:

- **per cause**: a cause (who asked: the message and command, plus the text with its numbers
  taken out) speaks at most once every :data:`PER_CAUSE_S`;
- **in all**: every cause together draws from one token bucket of :data:`BURST` texts, filled
  at :data:`RATE_HZ`, so varying the cause (a new parameter name each time) does not help.

Suppressed texts are counted (:attr:`TextLimiter.suppressed`); the answer proper (COMMAND_ACK,
PARAM_VALUE, MISSION_ACK) is never suppressed. The vehicle's own events (failsafes, landing,
mission progress) do not pass through here.
"""

from __future__ import annotations

import math
import re
from collections.abc import Hashable

PER_CAUSE_S = 2.0   # one text per cause per this much simulation time
BURST = 10          # texts at once, all causes together
RATE_HZ = 2.0       # ... and on average, per simulated second
CAUSES_KEPT = 64    # causes remembered; beyond this the oldest go first

_NUMBER = re.compile(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?")


def text_shape(text: str) -> str:
    """``text`` with its numbers replaced by '#': "PARAM_SET: X = 1e9 refused" and "... = 2"
    are one cause."""
    return _NUMBER.sub("#", text)


class TextLimiter:
    """Decides which peer-triggered texts go out; :meth:`allow` at simulation time ``now_s``."""

    def __init__(self) -> None:
        self._last: dict[Hashable, float] = {}  # cause -> when it last spoke (oldest first)
        self._tokens = float(BURST)
        self._filled_s = -math.inf
        self.suppressed = 0
        self.allowed = 0

    def allow(self, cause: Hashable, now_s: float) -> bool:
        """True if a text of ``cause`` may go out now (and count it as sent)."""
        last = self._last.get(cause)
        if last is not None and 0.0 <= now_s - last < PER_CAUSE_S:  # time goes back at a reset
            self.suppressed += 1
            return False
        if math.isfinite(self._filled_s):
            self._tokens = min(float(BURST), self._tokens + max(0.0, now_s - self._filled_s) * RATE_HZ)
        self._filled_s = now_s
        if self._tokens < 1.0:
            self.suppressed += 1
            return False
        self._tokens -= 1.0
        self._last.pop(cause, None)
        if len(self._last) >= CAUSES_KEPT:
            self._last = {c: t for c, t in self._last.items() if 0.0 <= now_s - t < PER_CAUSE_S}
            while len(self._last) >= CAUSES_KEPT:
                del self._last[next(iter(self._last))]
        self._last[cause] = now_s
        self.allowed += 1
        return True
