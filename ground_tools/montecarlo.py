"""Fly a chunk of a campaign's runs on the batch core, and reduce each run to its row: the paper
scenario's metrics (``ground_tools.paper_scenario``'s definitions, accumulated in the compiled
loop by the flight statistics instead of over stored series: equal to about 1e-12), the peak
errors held, loss-of-control and crash flags (the autopilot's failsafe thresholds), and the
values drawn.

The chunk is stepped from event to event (a set point change, a hold window's edge, a rotor
failure): one compiled call for every vehicle of the chunk and every tick between two events.

A mission campaign's chunk is a :class:`~mavhexa.core.fleet.Fleet` of whole autopilots instead,
ticked together (one compiled call a tick for the chunk's vehicles; each autopilot's slow loop
in Python). Its rows hold what a mission is judged by: whether it completed (ran its last item,
landed if that item lands) and when, the distance to the shaped reference the controller was
given (RMS over the flight until then, and its peak), the mode it ended in, and the same
chattering, saturation and loss-of-control figures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.campaign import Campaign, draw
from ground_tools.paper_scenario import hold_mask
from mavhexa.core.autopilot.autopilot import Autopilot
from mavhexa.core.autopilot.failsafe import CRASH_S, TRACK_LOST_M, TRACK_LOST_S
from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.autopilot.params import Tree
from mavhexa.core.batch import Batch
from mavhexa.core.fleet import Fleet
from mavhexa.core.model.rotors import hover_speed_rad_s

METRICS = ("alt_rms_m", "yaw_rms_deg", "horiz_rms_m", "chattering", "saturation_frac")
MISSION_METRICS = ("track_rms_m", "track_peak_m", "mission_s", "chattering", "saturation_frac")
M = mavlink


def fly(campaign: Campaign, name: str, runs: Sequence[int],
        overrides: dict[str, Any] | None = None) -> list[dict]:
    """Rows of runs ``runs`` of configuration ``name`` (with ``overrides`` merged into it, as
    :meth:`~ground_tools.campaign.Campaign.configs_of` does), flown together in one batch to
    the campaign's schedule (or its mission: :func:`fly_mission`)."""
    if campaign.mission:
        return fly_mission(campaign, name, runs, overrides)[0]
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


def mission_autopilot(campaign: Campaign, name: str, d, overrides: dict[str, Any] | None = None
                      ) -> Autopilot:
    """Run ``d``'s autopilot of configuration ``name``: its draw's controller config and truth,
    environment seed and the campaign's mission, started as a ground station starts one
    (GUIDED, arm, AUTO, MISSION_START; ValueError naming the step the vehicle refused)."""
    config, truth = campaign.configs_of(name, d, overrides)
    ap = Autopilot(Tree(config=config), home=(*campaign.mission_home, 0.0), seed=d.env_seed,
                   truth=truth)
    ap.missions.commit(campaign.mission)
    steps = (("GUIDED", M.MAV_CMD_DO_SET_MODE, (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.GUIDED)),
             ("arming", M.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
             ("AUTO", M.MAV_CMD_DO_SET_MODE, (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.AUTO)),
             ("MISSION_START", M.MAV_CMD_MISSION_START, (0, 0)))
    for what, command, params in steps:
        p = [*map(float, params), *[0.0] * (7 - len(params))]
        acks = [m for _, m in ap.handle(M.MAVLink_command_long_message(ap.sysid, ap.compid, command,
                                                                       0, *p), None)
                if m.get_type() == "COMMAND_ACK"]
        if not acks or acks[0].result != M.MAV_RESULT_ACCEPTED:
            raise ValueError(f"run {d.run}, {name}: {what} refused")
    return ap


class Track(NamedTuple):
    """One run's time history (``fly_mission(record=True)``): time (s), position and shaped
    reference (NED m) after each tick."""

    t: np.ndarray
    pos_ned_m: np.ndarray
    ref_ned_m: np.ndarray


def fly_mission(campaign: Campaign, name: str, runs: Sequence[int],
                overrides: dict[str, Any] | None = None, record: bool = False
                ) -> tuple[list[dict], list[Track]]:
    """Rows of runs ``runs`` of configuration ``name`` flying the campaign's mission (each for
    at most ``campaign.seconds``), ticked together as one fleet; and each run's track when
    ``record``. A run's figures are taken when its mission completes, or at the end."""
    draws = [draw(campaign, k) for k in runs]
    aps = [mission_autopilot(campaign, name, d, overrides) for d in draws]
    fleet = Fleet(aps)
    batch, n = fleet.batch, len(aps)
    dt = 1.0 / aps[0].tree.config.sim.rate_hz
    ticks = int(round(campaign.seconds / dt))
    failing: dict[int, list[tuple[int, int]]] = {}
    for k, d in enumerate(draws):
        if d.failure is not None:
            failing.setdefault(int(round(d.failure[1] / dt)), []).append((k, d.failure[0]))
    batch.start_stats(TRACK_LOST_M, TRACK_LOST_S, CRASH_S)
    runners = [ap.missions.runner for ap in aps]
    ended: list[tuple[float, Any] | None] = [None] * n  # (mission time s, stats) when it completed
    left = n
    tracks: list[list[tuple[float, Any, Any]]] = [[] for _ in range(n)]
    for i in range(ticks):
        for k, rotor in failing.get(i, ()):
            aps[k].vehicle.fail_rotors([rotor])
        fleet.tick(dt)
        if record:
            for k, ap in enumerate(aps):
                sig = ap.vehicle.signals()
                tracks[k].append((ap.time_s, sig.kin.pos_ned_m, sig.ref.pos_ned_m))
        for k, runner in enumerate(runners):
            if ended[k] is None and runner.state == M.MISSION_STATE_COMPLETE:
                ended[k], left = (aps[k].time_s, batch.stats()), left - 1
        if not left:
            break
    final = batch.stats()
    rotors = len(aps[0].tree.config.airframe.motors)
    rows = []
    for k, (d, ap) in enumerate(zip(draws, aps)):
        mission_s, s = ended[k] if ended[k] is not None else (math.nan, final)
        hover = hover_speed_rad_s((ap.vehicle.truth or ap.tree.config).airframe, rotors)
        span = s.ticks[k] * dt
        rows.append({
            "config": name, "run": d.run, "completed": ended[k] is not None, "mission_s": mission_s,
            "track_rms_m": float(s.track_rms_m[k]), "track_peak_m": float(s.track_peak_m[k]),
            "chattering": float(s.cmd_variation_rad_s[k] / rotors / max(span, dt) / hover),
            "saturation_frac": float(s.saturated_frac[k]),
            "lost_control": bool(final.lost_control[k]), "crashed": bool(final.crashed[k]),
            "nan_rejects": int(batch.nan_rejects[k]), "final_mode": ap.modes.mode.name,
            **d.values})
    out = [Track(np.array([r[0] for r in tr]), np.array([r[1] for r in tr]),
                 np.array([r[2] for r in tr])) for tr in tracks] if record else []
    return rows, out
