"""Autopilots whose vehicles are stepped together: one compiled call a tick for the whole fleet.

Each :class:`~mavhexa.core.autopilot.autopilot.Autopilot` keeps everything of its own (its
slow loop, modes, missions, failsafes, parameters, messages and telemetry); only the flight
core's step is shared, through one :class:`~mavhexa.core.batch.Batch` whose rows are the
vehicles' own buffers. Vehicle k of a fleet flies exactly as its autopilot ticked alone would
(``tests/core/test_fleet.py``)::

    >>> from mavhexa.core.autopilot.autopilot import Autopilot
    >>> from mavhexa.core.autopilot.params import Tree
    >>> fleet = Fleet([Autopilot(Tree(), sysid=k + 1) for k in range(3)])
    >>> out = fleet.tick(1.0 / 400.0)   # one list of (peer or None, message) per autopilot
    >>> len(out)
    3
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.batch import Batch
from mavhexa.core.frames import geodetic_from_ned


def grid_homes(home: Sequence[float], count: int, spacing_m: float) -> list[tuple[float, ...]]:
    """``count`` homes (lat, lon deg, alt m AMSL, heading deg) on a square grid ``spacing_m``
    apart, rows to the north and columns to the east of ``home`` (its heading for all)."""
    side = math.ceil(math.sqrt(count))
    heading = home[3] if len(home) > 3 else 0.0
    return [(*geodetic_from_ned((spacing_m * (i // side), spacing_m * (i % side), 0.0),
                                tuple(home[:3])), heading) for i in range(count)]


class Fleet:
    """N autopilots ticked together (all on one ``dt_s``: the first one's rate)."""

    def __init__(self, autopilots: Sequence[Autopilot]) -> None:
        if not autopilots:
            raise ValueError("a fleet needs at least one autopilot")
        self.autopilots = list(autopilots)
        self.batch = Batch.of([ap.vehicle for ap in self.autopilots],
                              [ap.env for ap in self.autopilots])
        self.batch.step(0)  # loads the compiled step now (0.3-0.5 s), not at the first tick

    def __len__(self) -> int:
        return len(self.autopilots)

    def tick(self, dt_s: float) -> list[list[tuple[Any, Any]]]:
        """Tick every autopilot by ``dt_s`` (s); each one's messages now due, in order."""
        aps, batch = self.autopilots, self.batch
        stepping = [ap.tick_begin(dt_s) for ap in aps]
        batch.adopt([ap.vehicle for ap in aps], [ap.env for ap in aps])  # rebuilt by a reset
        for k, ap in enumerate(aps):
            if stepping[k]:
                batch.load(k, ap.setpoint)
        batch.dt_s = dt_s
        batch.step(1, stepping)
        return [ap.tick_end(dt_s) if s else [] for ap, s in zip(aps, stepping)]
