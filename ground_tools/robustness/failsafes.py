"""Failsafe and fault scenarios in simulation time, each with its measured outcome.

Every scenario but :func:`gcs_loss_process` runs in lockstep (:class:`Hovering`, GUIDED at
10 m) and returns a dict: ``scenario``, ``outcome`` (what happened, in words), ``ok`` (whether
that is what the vehicle should do) and the figures behind it. Faults are injected the way a
GCS or the dashboard does: PARAM_SET (SIM_ENGINE_FAIL, FS_*, BATT_*, FENCE_*) and gusts.

The design bound of a gust: the SMC rejects an unestimated disturbance acceleration up to its
reaching gain k (2 m/s^2 horizontally, 3 vertically, i.e. 8 N and 12 N on the 4 kg airframe),
and the actuators limit the horizontal authority to g*tan(35 deg) = 6.9 m/s^2 (27 N). The gust
scenarios go far beyond both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness.fuzz import ALT_M, Hovering
from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.params import Airframe
from mavhexa.testing import LockstepSim

m = mavlink
SAMPLE_S = 0.05
CONTACT_M = 0.05  # this close to the ground counts as touching it
HOVER_NED_M = (0.0, 0.0, -ALT_M)
#: the campaign flies the default frame, the paper's HEXA/PLUS; the pairs are its motor indices
ROTORS = len(Airframe().motors)
OPPOSITE_PAIRS = ((0, 1), (2, 3), (4, 5))  # motor indices 180 deg apart (paper motors 1-2, 3-4, 5-6)
ADJACENT_PAIR = (2, 5)                     # 60 deg apart (motors 3 and 6): for contrast


@dataclass
class Flight:
    """What the vehicle did, sampled every SAMPLE_S of simulation time."""

    t_s: list[float] = field(default_factory=list)
    pos_ned_m: list[tuple[float, float, float]] = field(default_factory=list)
    vel_ned_m_s: list[tuple[float, float, float]] = field(default_factory=list)
    tilt_deg: list[float] = field(default_factory=list)
    mode: list[int] = field(default_factory=list)
    armed: list[bool] = field(default_factory=list)
    on_ground: list[bool] = field(default_factory=list)
    texts: list[tuple[float, str]] = field(default_factory=list)
    finite: bool = True

    def first(self, condition: Callable[[int], bool]) -> float | None:
        """The first sample time where ``condition(i)`` holds."""
        return next((self.t_s[i] for i in range(len(self.t_s)) if condition(i)), None)

    def max_dist_m(self, point: tuple[float, float, float]) -> float:
        return max((math.dist(p, point) for p in self.pos_ned_m), default=0.0)

    def touchdown_speed_m_s(self) -> float | None:
        """The speed at the last sample before the vehicle first came within CONTACT_M of the
        ground from the air (None: it never did); the ground model stops it at contact."""
        i = next((i for i in range(1, len(self.t_s)) if -self.pos_ned_m[i][2] < CONTACT_M
                  and -self.pos_ned_m[i - 1][2] >= CONTACT_M), None)
        return None if i is None else math.hypot(*self.vel_ned_m_s[i - 1])

    def said(self, words: str) -> float | None:
        """When a STATUSTEXT containing ``words`` came."""
        return next((t for t, text in self.texts if words in text), None)


def fly(sim: LockstepSim, seconds: float, until: Callable[[LockstepSim], bool] | None = None,
        flight: Flight | None = None, each_s: Callable[[LockstepSim], None] | None = None) -> Flight:
    """Step ``seconds`` of simulation time (or until ``until(sim)``), sampling; ``each_s`` is
    called once per simulated second (a GCS heartbeat, say)."""
    flight = flight or Flight()
    next_each = sim.time_s
    for _ in range(int(round(seconds / SAMPLE_S))):
        if each_s is not None and sim.time_s >= next_each:
            each_s(sim)
            next_each += 1.0
        sim.advance(SAMPLE_S)
        sig, ap = sim.vehicle.signals(), sim.autopilot
        k = sig.kin
        flight.t_s.append(sim.time_s)
        flight.pos_ned_m.append(k.pos_ned_m)
        flight.vel_ned_m_s.append(k.vel_ned_m_s)
        flight.tilt_deg.append(math.degrees(math.acos(max(-1.0, min(1.0, math.cos(k.euler_rad[0])
                                                                   * math.cos(k.euler_rad[1]))))))
        flight.mode.append(int(ap.modes.mode))
        flight.armed.append(ap.modes.armed)
        flight.on_ground.append(bool(sig.on_ground))
        flight.texts += [(sim.time_s, t.text) for t in sim.drain("STATUSTEXT")]
        flight.finite = flight.finite and all(math.isfinite(v) for v in (*k.pos_ned_m, *k.vel_ned_m_s,
                                                                         *k.euler_rad))
        if until is not None and until(sim):
            break
    return flight


def disarmed(sim: LockstepSim) -> bool:
    return not sim.autopilot.modes.armed


def set_param(sim: LockstepSim, name: str, value: float) -> None:
    sim.mav.param_set_send(1, 1, name.encode(), value, m.MAV_PARAM_TYPE_REAL32)


def goto(sim: LockstepSim, north_m: float, east_m: float, alt_m: float, seconds: float = 10.0) -> None:
    sim.mav.set_position_target_local_ned_send(0, 1, 1, m.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                               north_m, east_m, -alt_m, 0, 0, 0, 0, 0, 0, 0, 0)
    sim.advance(seconds)
    sim.drain()


def gcs_heartbeat(sim: LockstepSim) -> None:
    sim.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def _landed_outcome(f: Flight, sim: LockstepSim) -> dict:
    k = sim.vehicle.signals().kin
    return {"landed_disarmed": disarmed(sim) and bool(f.on_ground and f.on_ground[-1]),
            "touchdown_m_s": _round(f.touchdown_speed_m_s()), "finite": f.finite,
            "final_tilt_deg": _round(f.tilt_deg[-1] if f.tilt_deg else 0.0),
            "final_ned_m": [round(v, 2) for v in k.pos_ned_m]}


def _round(v: float | None, digits: int = 2) -> float | None:
    return None if v is None else round(v, digits)


# --------------------------------------------------------------------------- scenarios


def gcs_loss(enable: int, timeout_s: float = 5.0) -> dict:
    """FS_GCS_ENABLE ``enable`` (0 none, 1 RTL, 5 LAND): heartbeats every second at (20, 0,
    10 m), then none."""
    h = Hovering(params={"FS_GCS_ENABLE": enable, "FS_GCS_TIMEOUT": timeout_s})
    sim = h.sim
    goto(sim, 20.0, 0.0, ALT_M)
    fly(sim, 5.0, each_s=gcs_heartbeat)
    last_hb_s = sim.autopilot.gcs_last_s
    f = fly(sim, 90.0, until=disarmed)
    changed = f.first(lambda i: f.mode[i] != Mode.GUIDED)
    out = {"scenario": f"GCS loss, FS_GCS_ENABLE={enable}", "timeout_s": timeout_s,
           "action_after_s": _round(None if changed is None else changed - last_hb_s),
           "mode": Mode(sim.autopilot.modes.mode).name, **_landed_outcome(f, sim)}
    want = {0: Mode.GUIDED, 1: Mode.RTL, 5: Mode.LAND}[enable]
    end = sim.vehicle.signals().kin.pos_ned_m
    if enable == 0:
        out["ok"] = sim.autopilot.modes.mode == want and not disarmed(sim)
        out["outcome"] = "no action: holds position"
    else:
        where = (0.0, 0.0) if want == Mode.RTL else (20.0, 0.0)
        out["landing_error_m"] = round(math.dist(end[:2], where), 2)
        out["ok"] = (f.first(lambda i: f.mode[i] == want) is not None and out["landed_disarmed"]
                     and timeout_s <= out["action_after_s"] <= timeout_s + 0.2
                     and out["landing_error_m"] < 1.5)
        out["outcome"] = f"{want.name} after {out['action_after_s']} s, landed and disarmed"
    return out


def failed_rotors(indices: tuple[int, ...], hover_s: float = 5.0) -> tuple[dict, Flight]:
    """Motors ``indices`` fail together in a 10 m hover: ``hover_s`` of hover, then LAND at
    1.5 m/s; the figures (times from the failure) and the whole flight."""
    sim = Hovering(params={"LAND_SPEED": 150}).sim
    t0 = sim.time_s
    set_param(sim, "SIM_ENGINE_FAIL", sum(1 << i for i in indices))
    f = fly(sim, hover_s)
    n = len(f.t_s)
    sim.mav.command_long_send(1, 1, m.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
    fly(sim, 60.0, until=disarmed, flight=f)
    lost, crash = f.said("Control lost"), f.said("Crash")
    return {"hover_max_tilt_deg": round(max(f.tilt_deg[:n]), 2),
            "hover_max_dev_m": round(Flight(pos_ned_m=f.pos_ned_m[:n]).max_dist_m(HOVER_NED_M), 3),
            "descent_max_tilt_deg": round(max(f.tilt_deg[n:] or [0.0]), 2),
            "drift_m": round(math.dist(f.pos_ned_m[-1][:2], (0.0, 0.0)), 2),
            "control_lost_s": _round(None if lost is None else lost - t0),
            "crash_s": _round(None if crash is None else crash - t0), **_landed_outcome(f, sim)}, f


def rotor_failure(index: int) -> dict:
    """Motor ``index`` fails in a 10 m hover: the allocator re-solves; it holds, then lands."""
    figures, f = failed_rotors((index,))
    out = {"scenario": f"rotor {index + 1} failed", **figures}
    out["ok"] = (out["hover_max_tilt_deg"] < 15 and out["hover_max_dev_m"] < 1.0
                 and out["landed_disarmed"] and f.finite and out["control_lost_s"] is None)
    out["outcome"] = "held the hover, landed" if out["ok"] else "lost control"
    return out


def two_rotors(pair: tuple[int, int]) -> dict:
    """Motors ``pair`` fail together in a 10 m hover: can it hold, and land under control?"""
    figures, f = failed_rotors(pair)
    opposite = abs(pair[0] - pair[1]) == 1 and min(pair) % 2 == 0
    kind = "opposite" if opposite else "adjacent"
    out = {"scenario": f"rotors {pair[0] + 1} and {pair[1] + 1} failed ({kind})", **figures}
    controlled = (out["hover_max_dev_m"] < 1.0 and out["descent_max_tilt_deg"] < 20
                  and out["landed_disarmed"] and (out["touchdown_m_s"] or 0.0) < 2.0)
    out["outcome"] = ("controlled descent and landing" if controlled else
                      "fell; crash detected, disarmed" if out["crash_s"] and out["landed_disarmed"] else
                      "uncontrolled")
    out["ok"] = controlled if opposite else out["landed_disarmed"] and f.finite
    return out


def battery() -> dict:
    """A 200 mAh pack (low at 120 mAh left: RTL; critical at 60: LAND), 30 m from home."""
    sim = Hovering(params={"BATT_CAPACITY": 200, "BATT_LOW_MAH": 120, "BATT_CRT_MAH": 60}).sim
    goto(sim, 30.0, 0.0, ALT_M, seconds=1.0)
    f = fly(sim, 240.0, until=disarmed)
    low, crit = f.said("battery low"), f.said("battery critical")
    rtl, land = (f.first(lambda i, mode=mode: f.mode[i] == mode) for mode in (Mode.RTL, Mode.LAND))
    out = {"scenario": "battery low then critical", "low_s": _round(low), "rtl_s": _round(rtl),
           "critical_s": _round(crit), "land_s": _round(land), **_landed_outcome(f, sim)}
    out["ok"] = None not in (low, rtl, crit, land) and low <= rtl < crit <= land and out["landed_disarmed"]
    out["outcome"] = "RTL on low, LAND on critical, disarmed" if out["ok"] else "missed an action"
    return out


def fence() -> dict:
    """FENCE_ALT_MAX 20 m, a GUIDED climb to 30 m: breach -> RTL -> back inside -> lands."""
    ceiling = 20.0
    sim = Hovering(params={"FENCE_ENABLE": 1, "FENCE_ALT_MAX": ceiling}).sim
    sim.mav.set_position_target_local_ned_send(0, 1, 1, m.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                               0, 0, -30.0, 0, 0, 0, 0, 0, 0, 0, 0)
    f = fly(sim, 120.0, until=disarmed)
    alt = [-p[2] for p in f.pos_ned_m]
    breach = f.first(lambda i: alt[i] > ceiling)
    inside = None if breach is None else f.first(lambda i: f.t_s[i] > breach and alt[i] < ceiling - 1.0)
    out = {"scenario": "altitude fence breach", "fence_alt_max_m": ceiling, "peak_alt_m": round(max(alt), 2),
           "breach_s": _round(breach), "rtl": f.first(lambda i: f.mode[i] == Mode.RTL) is not None,
           "back_inside_after_s": _round(None if inside is None else inside - breach),
           **_landed_outcome(f, sim)}
    out["ok"] = out["rtl"] and inside is not None and out["landed_disarmed"]
    out["outcome"] = f"RTL, back inside after {out['back_inside_after_s']} s" if out["ok"] else "stayed out"
    return out


def gust(force_ned_n: tuple[float, float, float], duration_s: float, window_s: float = 150.0) -> dict:
    """A 1 - cos gust far beyond the design bound in a 10 m hover: recovers, or says it cannot."""
    sim = Hovering().sim
    t0 = sim.time_s
    sim.autopilot.gust(force_ned_n, duration_s)
    f = fly(sim, window_s)
    lost, regained = f.said("Control lost"), f.said("Control regained")
    dev = [math.dist(p, HOVER_NED_M) for p in f.pos_ned_m]
    back = f.first(lambda i: f.t_s[i] > t0 + duration_s and dev[i] < 0.5)
    axis = max(range(3), key=lambda i: abs(force_ned_n[i]))
    way = ("north", "east", "down")[axis] if force_ned_n[axis] > 0 else ("south", "west", "up")[axis]
    out = {"scenario": f"gust {math.hypot(*force_ned_n):.0f} N {way} for {duration_s:g} s",
           "max_dev_m": round(max(dev), 2), "told_gcs_s": _round(None if lost is None else lost - t0),
           "regained_s": _round(None if regained is None else regained - t0),
           "recovered_after_s": _round(None if back is None else back - t0), "finite": f.finite,
           "still_flying": sim.autopilot.modes.flying}
    out["ok"] = f.finite and out["still_flying"] and (back is not None or lost is not None)
    out["outcome"] = ("recovered" + (", after telling the GCS it could not hold" if lost else "")
                      if back is not None else "told the GCS it cannot hold; still returning"
                      if lost else "neither recovered nor told the GCS")
    return out


def ground_contact(kind: str) -> dict:
    """``fast_land``: LAND from 40 m with GDN_SPD_DN 20 m/s; ``free_fall``: all six motors fail
    at 10 m. Either way: landed and disarmed, nothing non-finite."""
    if kind == "fast_land":
        sim = Hovering(params={"GDN_SPD_DN": 20.0}).sim
        goto(sim, 0.0, 0.0, 40.0, seconds=20.0)
        sim.mav.command_long_send(1, 1, m.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
    else:
        sim = Hovering().sim
        set_param(sim, "SIM_ENGINE_FAIL", 63)
    f = fly(sim, 60.0, until=disarmed)
    out = {"scenario": f"ground contact at speed ({kind.replace('_', ' ')})",
           "crash_detected": f.said("Crash") is not None, **_landed_outcome(f, sim)}
    out["ok"] = out["landed_disarmed"] and f.finite and (out["touchdown_m_s"] or 0.0) > 2.0
    out["outcome"] = (f"hit the ground at {out['touchdown_m_s']} m/s; landed and disarmed"
                      if out["landed_disarmed"] else "still armed")
    return out


def gcs_loss_process(speedup: float = 50.0, timeout_s: float = 10.0, workdir: str | None = None) -> dict:
    """FS_GCS_ENABLE 1 on a ``python -m mavhexa`` process at ``speedup``: a GCS sends one
    heartbeat per simulated second, then stops; RTL follows FS_GCS_TIMEOUT simulated seconds
    later (0.2 s of wall time at 50x). ``ok`` is that RTL came at all: *when* depends on wall
    latencies (1 ms is 0.05 simulated seconds here), so the test checks that with a margin."""
    import tempfile

    from mavhexa.testing.process import VehicleProcess

    with tempfile.TemporaryDirectory() as tmp:
        v = VehicleProcess(workdir or tmp, speedup=speedup,
                           params={"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": timeout_s})
        v.start()
        try:
            conn = v.conn
            mav = conn.mav
            mav.command_long_send(1, 1, m.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
            mav.command_long_send(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            mav.command_long_send(1, 1, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, ALT_M)
            last_hb_sim = _heartbeats_until(conn, speedup, sim_s=15.0)
            rtl_sim, mode, now_sim = None, None, last_hb_sim
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline and rtl_sim is None:
                msg = conn.recv_match(type=["HEARTBEAT", "ATTITUDE"], blocking=True, timeout=1.0)
                if msg is None:
                    continue
                if msg.get_type() == "ATTITUDE":
                    now_sim = msg.time_boot_ms / 1000.0
                elif msg.get_srcSystem() == 1 and msg.custom_mode == Mode.RTL:
                    rtl_sim, mode = now_sim, "RTL"
        finally:
            v.stop()
    after = None if rtl_sim is None else rtl_sim - last_hb_sim
    out = {"scenario": f"GCS loss at speed-up {speedup:g} (process)", "timeout_s": timeout_s,
           "action_after_s": _round(after), "mode": mode}
    out["ok"] = after is not None
    out["outcome"] = f"RTL {out['action_after_s']} s after the last heartbeat" if out["ok"] else "no RTL"
    return out


def _heartbeats_until(conn, speedup: float, sim_s: float) -> float:
    """Send a GCS heartbeat every simulated second until the vehicle's clock reaches ``sim_s``;
    the vehicle time (s) of the last one sent."""
    now_sim, next_hb, last = 0.0, 0.0, 0.0
    while now_sim < sim_s:
        if now_sim >= next_hb:
            conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            last, next_hb = now_sim, now_sim + 1.0
        msg = conn.recv_match(type="ATTITUDE", blocking=True, timeout=1.0 / speedup)
        if msg is not None:
            now_sim = msg.time_boot_ms / 1000.0
    return last


def campaign(full: bool = False, process: bool = True) -> list[dict]:
    """Every scenario, in order (``process``: also the speed-up 50 process run)."""
    out = [gcs_loss(1), gcs_loss(5), gcs_loss(0)]
    out += [rotor_failure(i) for i in range(ROTORS)]
    out += [two_rotors(p) for p in (*OPPOSITE_PAIRS, ADJACENT_PAIR)]
    out += [battery(), fence(), gust((200.0, 0.0, 0.0), 0.5), gust((400.0, 0.0, 0.0), 1.0),
            gust((0.0, 0.0, -400.0), 1.0), ground_contact("fast_land"), ground_contact("free_fall")]
    if process:
        out.append(gcs_loss_process())
    return out
