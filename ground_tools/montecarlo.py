"""Fly a chunk of a campaign's runs on the batch core, one compiled call a tick for all of them,
and reduce each run to its row: the paper scenario's metrics (``ground_tools.paper_scenario``'s
definitions, accumulated tick by tick instead of over stored series: equal to about 1e-12),
loss-of-control and crash flags (the autopilot's failsafe thresholds), and the values drawn."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ground_tools.campaign import Campaign, configs_of, draw
from ground_tools.paper_scenario import SCHEDULE, hold_mask
from mavhexa.core.autopilot.failsafe import CRASH_S, TRACK_LOST_M, TRACK_LOST_S
from mavhexa.core.batch import Batch
from mavhexa.core.flight import layout as L
from mavhexa.core.model.rotors import hover_speed_rad_s

METRICS = ("alt_rms_m", "yaw_rms_deg", "horiz_rms_m", "chattering", "saturation_frac")


def fly(campaign: Campaign, name: str, runs: Sequence[int]) -> list[dict]:
    """Rows of runs ``runs`` of configuration ``name``, flown together in one batch."""
    draws = [draw(campaign, k) for k in runs]
    pairs = [configs_of(name, d) for d in draws]
    configs, truths = [p[0] for p in pairs], [p[1] for p in pairs]
    batch = Batch(configs, seeds=[d.env_seed for d in draws], truths=truths)
    n, dt = len(batch), batch.dt_s
    ticks = int(round(campaign.seconds / dt))
    rotors = len(configs[0].airframe.motors)
    hover = np.array([hover_speed_rad_s(t.airframe, rotors) for t in truths])
    fail_at: dict[int, list[tuple[int, int]]] = {}  # tick -> (vehicle, rotor) failing then
    for k, d in enumerate(draws):
        if d.failure is not None:
            fail_at.setdefault(int(round(d.failure[1] / dt)), []).append((k, d.failure[0]))
    t = np.cumsum(np.full(ticks, dt))  # the time after each step, summed as the vehicle sums it
    hold = hold_mask(t)
    sq = {m: np.zeros(n) for m in ("alt", "yaw", "horiz")}
    held = 0
    chatter = np.zeros((n, rotors))
    saturated = np.zeros(n)
    prev = None
    off_s, down_s = np.zeros(n), np.zeros(n)
    lost, crashed = np.zeros(n, bool), np.zeros(n, bool)
    row = -1
    for i in range(ticks):
        now = float(batch.time_s[0])
        while row + 1 < len(SCHEDULE) and SCHEDULE[row + 1][0] <= now:
            row += 1
            _, north, east, alt, yaw = SCHEDULE[row]
            sp_pos = np.array([north, east, -alt])
            sp_yaw = math.radians(yaw)
            batch.set_setpoints(pos_ned_m=np.tile(sp_pos, (n, 1)), yaw_rad=np.full(n, sp_yaw))
        for k, rotor in fail_at.get(i, ()):
            batch.vehicles[k].fail_rotors([rotor])
        batch.step(1)
        st = batch.st
        pos, yaw = st[:, L.K_POS:L.K_POS + 3], st[:, L.K_EUL + 2]
        cmd = st[:, L.S_CMD:L.S_CMD + rotors]
        if prev is not None:
            chatter += np.abs(cmd - prev)
        prev = cmd.copy()
        saturated += st[:, L.F_SATURATED] != 0.0
        if hold[i]:
            held += 1
            sq["alt"] += (-pos[:, 2] + sp_pos[2]) ** 2
            sq["yaw"] += np.degrees(np.angle(np.exp(1j * (yaw - sp_yaw)))) ** 2
            sq["horiz"] += (pos[:, 0] - sp_pos[0]) ** 2 + (pos[:, 1] - sp_pos[1]) ** 2
        ref = st[:, [L.S_SHAPER, L.S_SHAPER + 3, L.S_SHAPER + 6]]
        off = np.linalg.norm(ref - pos, axis=1) > TRACK_LOST_M
        off_s = np.where(off, off_s + dt, 0.0)
        down_s = np.where(off & (st[:, L.F_GROUND] != 0.0), down_s + dt, 0.0)
        lost |= off_s >= TRACK_LOST_S
        crashed |= down_s >= CRASH_S
    span = t[-1] - t[0]
    out = []
    for k, d in enumerate(draws):
        out.append({"config": name, "run": d.run,
                    "alt_rms_m": math.sqrt(sq["alt"][k] / held),
                    "yaw_rms_deg": math.sqrt(sq["yaw"][k] / held),
                    "horiz_rms_m": math.sqrt(sq["horiz"][k] / held),
                    "chattering": float((chatter[k] / span / hover[k]).mean()),
                    "saturation_frac": float(saturated[k] / ticks),
                    "lost_control": bool(lost[k]), "crashed": bool(crashed[k]),
                    "nan_rejects": int(st[k, L.F_NAN]), **d.values})
    return out
