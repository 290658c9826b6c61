"""The hostile-input campaign, in process: datagrams through the real codec into a hovering vehicle.

:class:`Hovering` is a :class:`~mavhexa.testing.LockstepSim` flying GUIDED at 10 m. Datagrams
go in between ticks; :meth:`Hovering.problems` checks the invariants: a finite state, a
COMMAND_ACK for a valid command, a HEARTBEAT within 1.5 s of simulation time. :func:`campaign`
feeds it :func:`~ground_tools.robustness.corpus.datagrams` and the systematic NaN/inf set, and
reports what was tried, refused and whether anything raised.
"""

from __future__ import annotations

import math
import random
import traceback
import resource

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness import corpus
from mavhexa.testing import LockstepSim

ALT_M = 10.0
HEARTBEAT_WITHIN_S = 1.5  # simulation time; HEARTBEAT is sent at 1 Hz
CHECK_EVERY = 250         # datagrams between invariant checks in the campaign
m = mavlink


class Hovering:
    """A vehicle in GUIDED at ALT_M, fed datagrams between ticks. ``params``: MAVLink
    parameters set before the flight."""

    def __init__(self, seed: int = 0, params: dict[str, float] | None = None) -> None:
        self.sim = sim = LockstepSim(params=params, seed=seed, keep=10_000)
        mav = sim.mav
        mav.command_long_send(1, 1, m.MAV_CMD_DO_SET_MODE, 0, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4,
                              0, 0, 0, 0, 0)
        mav.command_long_send(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        mav.command_long_send(1, 1, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, ALT_M)
        sim.advance(8.0)
        sim.drain()
        self.datagrams = 0

    @property
    def rejected(self) -> int:
        """Frames the codec refused so far (what SYS_STATUS errors_comm counts)."""
        return self.sim.autopilot.rejects.total

    def feed(self, datagram: bytes, ticks: int = 0) -> None:
        """One datagram, then ``ticks`` control ticks."""
        self.datagrams += 1
        self.sim.deliver(datagram)
        for _ in range(ticks):
            self.sim.step()

    def finite(self) -> bool:
        k = self.sim.vehicle.signals().kin
        return all(math.isfinite(v) for v in (*k.pos_ned_m, *k.vel_ned_m_s, *k.euler_rad,
                                             *k.rate_frd_rad_s, *k.omega_rad_s))

    def restore(self) -> None:
        """Back to the hover at ALT_M: valid frames may legitimately move it (a zero-filled
        short set point, say, is a landing at home)."""
        mav = self.sim.mav
        mav.command_long_send(1, 1, m.MAV_CMD_DO_SET_MODE, 0, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4,
                              0, 0, 0, 0, 0)
        mav.command_long_send(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        mav.command_long_send(1, 1, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, ALT_M)
        mav.set_position_target_local_ned_send(0, 1, 1, m.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                               0, 0, -ALT_M, 0, 0, 0, 0, 0, 0, 0, 0)
        self.sim.drain()

    def problems(self) -> list[str]:
        """What is wrong now (empty: finite, answering commands, sending heartbeats)."""
        sim, out = self.sim, []
        if not self.finite():
            out.append("state not finite")
        sim.drain()
        sim.mav.command_long_send(1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, m.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                  0, 0, 0, 0, 0, 0)
        if not any(a.command == m.MAV_CMD_REQUEST_MESSAGE for a in sim.drain("COMMAND_ACK")):
            out.append("no COMMAND_ACK")
        if sim.recv_match(type="HEARTBEAT", blocking=True, timeout=HEARTBEAT_WITHIN_S) is None:
            out.append("no HEARTBEAT")
        sim.drain()
        return out


def campaign(full: bool = False, seed: int = 0) -> dict:
    """Random hostile datagrams (5,000, or 100,000 with ``full``) and every NaN/inf variant into
    a hovering vehicle; the figures. ``rss_growth_kib``: the peak resident size's growth over
    the second half (a leak would show there)."""
    count = 100_000 if full else 5_000
    target = Hovering(seed)
    rng = random.Random(seed)
    crashes, problems, first_crash = 0, set(), None
    systematic = list(corpus.not_finite_variants())
    stream = [*systematic, *corpus.datagrams(count, seed)]
    half = len(stream) // 2
    for i, data in enumerate(stream):
        if i == half:  # from here on, with the inbox drained, memory should stay flat
            problems.update(target.problems())
            rss0 = _peak_rss_kib()
        try:
            target.feed(data, rng.randrange(4))
        except Exception:  # noqa: BLE001 - a crash is what this campaign counts
            crashes += 1
            first_crash = first_crash or traceback.format_exc(limit=3)
        if i % CHECK_EVERY == CHECK_EVERY - 1:
            problems.update(target.problems())
            target.restore()
    problems.update(target.problems())
    k = target.sim.vehicle.signals().kin
    return {"datagrams": target.datagrams, "not_finite_variants": len(systematic),
            "rejected": target.rejected, "rejected_by_reason": dict(target.sim.autopilot.rejects.totals),
            "crashes": crashes, "first_crash": first_crash, "problems": sorted(problems),
            "still_flying": target.sim.autopilot.modes.flying, "altitude_m": -k.pos_ned_m[2],
            "rss_growth_kib": _peak_rss_kib() - rss0}


def _peak_rss_kib() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
