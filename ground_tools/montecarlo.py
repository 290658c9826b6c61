"""Fly a chunk of a campaign's runs on the batch core, and reduce each run to its row: the paper
scenario's metrics (``ground_tools.paper_scenario``'s definitions, accumulated in the compiled
loop by the flight statistics instead of over stored series: equal to about 1e-12), the peak
errors held, loss-of-control and crash flags (the autopilot's failsafe thresholds), and the
values drawn.

The chunk is stepped from event to event (a set point change, a hold window's edge, a rotor
failure): one compiled call for every vehicle of the chunk and every tick between two events.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ground_tools.campaign import Campaign, draw
from ground_tools.paper_scenario import hold_mask
from mavhexa.core.autopilot.failsafe import CRASH_S, TRACK_LOST_M, TRACK_LOST_S
from mavhexa.core.batch import Batch
from mavhexa.core.model.rotors import hover_speed_rad_s

METRICS = ("alt_rms_m", "yaw_rms_deg", "horiz_rms_m", "chattering", "saturation_frac")


def fly(campaign: Campaign, name: str, runs: Sequence[int],
        overrides: dict[str, Any] | None = None) -> list[dict]:
    """Rows of runs ``runs`` of configuration ``name`` (with ``overrides`` merged into it, as
    :meth:`~ground_tools.campaign.Campaign.configs_of` does), flown together in one batch to
    the campaign's schedule."""
    draws = [draw(campaign, k) for k in runs]
    pairs = [campaign.configs_of(name, d, overrides) for d in draws]
    configs, truths = [p[0] for p in pairs], [p[1] for p in pairs]
    batch = Batch(configs, seeds=[d.env_seed for d in draws], truths=truths)
    n, dt = len(batch), batch.dt_s
    ticks = int(round(campaign.seconds / dt))
    rotors = len(configs[0].airframe.motors)
    hover = np.array([hover_speed_rad_s(t.airframe, rotors) for t in truths])
    t = np.cumsum(np.full(ticks, dt))  # the time after each step, summed as the vehicle sums it
    before = np.concatenate(([0.0], t[:-1]))  # and before it
    # the set point row of each tick: the last whose time has come before the tick
    schedule = campaign.schedule
    row = np.searchsorted([r[0] for r in schedule], before, side="right") - 1
    hold = hold_mask(t, schedule)
    failing: dict[int, list[tuple[int, int]]] = {}  # tick -> (vehicle, rotor) failing then
    for k, d in enumerate(draws):
        if d.failure is not None:
            failing.setdefault(int(round(d.failure[1] / dt)), []).append((k, d.failure[0]))
    edges = {0, ticks, *failing, *np.flatnonzero(np.diff(row) != 0) + 1,
             *np.flatnonzero(np.diff(hold.astype(np.int8)) != 0) + 1}
    edges = sorted(e for e in edges if 0 <= e <= ticks)
    batch.start_stats(TRACK_LOST_M, TRACK_LOST_S, CRASH_S)
    for i, j in zip(edges, edges[1:]):
        _, north, east, alt, yaw = schedule[row[i]]
        batch.set_setpoints(pos_ned_m=np.tile((north, east, -alt), (n, 1)),
                            yaw_rad=np.full(n, math.radians(yaw)))
        batch.hold(bool(hold[i]))
        for k, rotor in failing.get(i, ()):
            batch.vehicles[k].fail_rotors([rotor])
        batch.step(j - i)
    s = batch.stats()
    span = t[-1] - t[0]
    chattering = s.cmd_variation_rad_s / rotors / span / hover
    nan = batch.nan_rejects
    return [{"config": name, "run": d.run,
             "alt_rms_m": float(s.alt_rms_m[k]), "yaw_rms_deg": float(s.yaw_rms_deg[k]),
             "horiz_rms_m": float(s.horiz_rms_m[k]), "chattering": float(chattering[k]),
             "saturation_frac": float(s.saturated_frac[k]),
             "alt_peak_m": float(s.alt_peak_m[k]), "horiz_peak_m": float(s.horiz_peak_m[k]),
             "lost_control": bool(s.lost_control[k]), "crashed": bool(s.crashed[k]),
             "nan_rejects": int(nan[k]), **d.values}
            for k, d in enumerate(draws)]
