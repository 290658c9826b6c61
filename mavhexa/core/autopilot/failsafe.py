"""Failsafes on simulation time: GCS heartbeat loss, the battery, NaN guard, loss of control
and crashes (the fence is ``geofence.py``; its parameters are here, with the other failsafes').

Each condition latches when it starts and asks once for its configured action (a mode, in
ArduPilot's numbering of FS_GCS_ENABLE and BATT_FS_*_ACT); the autopilot applies it. Timing uses simulation time only, so a run at speed-up X needs a GCS heartbeat
X times as often as a real-time one (or a larger FS_GCS_TIMEOUT); FS_GCS_ENABLE is 0 by default.

Control: the vehicle tracks a shaped reference (``Signals.ref``) within centimetres in normal
flight. When a disturbance beyond what the actuators can reject (a gust beyond the design
bound, failed rotors) pushes it more than TRACK_LOST_M off for TRACK_LOST_S, the GCS is told it
cannot hold the reference, and told again when it is back within TRACK_BACK_M. Off the
reference *and on the ground* for CRASH_S while flying is a crash (ground contact at speed,
thrust lost): the motors stop (disarm), as ArduCopter's crash check does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from mavhexa.core.autopilot.battery import BatteryParams, BatteryState
from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.params import Params, spec
from mavhexa.core.vehicle import Signals

#: FS_GCS_ENABLE -> mode (ArduPilot: 1 RTL, 2 continue mission/RTL, 3 SmartRTL/RTL,
#: 4 SmartRTL/LAND, 5 LAND, 6 auto DO_LAND_START/RTL, 7 BRAKE/LAND)
GCS_ACTIONS = {1: Mode.RTL, 2: Mode.RTL, 3: Mode.RTL, 4: Mode.LAND, 5: Mode.LAND, 6: Mode.RTL,
               7: Mode.BRAKE}
#: BATT_FS_LOW_ACT / BATT_FS_CRT_ACT -> mode (0 none, 1 LAND, 2 RTL, 3 SmartRTL/RTL, 4 SmartRTL/LAND)
BATTERY_ACTIONS = {1: Mode.LAND, 2: Mode.RTL, 3: Mode.RTL, 4: Mode.LAND}

NAN_UNHEALTHY_S = 5.0      # the state counts as unhealthy this long after a NaN guard trip
TRACK_LOST_M = 5.0         # this far from the shaped reference, the vehicle cannot hold it
TRACK_LOST_S = 0.5         # ... for this long (simulation time)
TRACK_BACK_M = 1.0         # back within this: control regained
CRASH_S = 2.0              # off the reference on the ground this long while flying: a crash
TRACK_PERIOD_S = 0.1       # how often the reference error is measured


@dataclass(frozen=True)
class FailsafeParams(Params):
    """GCS-loss and fence failsafes (ArduPilot's FS_GCS_*, FENCE_*)."""

    gcs_enable: int = spec(0, 0, 7, doc="action on GCS heartbeat loss; 0 = off")
    gcs_timeout_s: float = spec(5.0, 2.0, 120.0, unit="s", doc="simulation seconds")
    gcs_sysid: int = spec(255, 1, 255, doc="system id of the GCS whose heartbeats (and sticks) "
                                           "keep the link alive; MAVSDK is 245")
    fence_enable: int = spec(0, 0, 1)
    fence_type: int = spec(7, 0, 15, doc="fences in force: 1 ceiling, 2 circle about home, "
                                        "4 uploaded zones, 8 floor")
    fence_alt_max_m: float = spec(100.0, 10.0, 1000.0, unit="m", doc="ceiling above home")
    fence_alt_min_m: float = spec(-10.0, -100.0, 100.0, unit="m", doc="floor above home")
    fence_radius_m: float = spec(300.0, 30.0, 10000.0, unit="m", doc="circle about home")
    fence_margin_m: float = spec(2.0, 1.0, 10.0, unit="m", doc="RTL stays this far inside the ceiling")
    fence_action: int = spec(1, 0, 5, doc="action on a fence breach; 0 = report only")
    fence_options: int = spec(0, 0, 7, doc="bit 2: inside any inclusion zone is enough (their union)")


@dataclass(frozen=True, slots=True)
class Request:
    """A failsafe that just started: what to say, the mode it asks for (None: say only), and
    whether to stop the motors at once (a crash)."""

    text: str
    mode: Mode | None
    disarm: bool = False


class Failsafe:
    """Watches the conditions; :meth:`check` returns the failsafes that just started."""

    def __init__(self, params: FailsafeParams, battery: BatteryParams) -> None:
        self.params, self.battery_params = params, battery
        self.gcs_lost = False
        self.battery_level = 0  # 0 ok, 1 low, 2 critical (latched)
        self._low_since_s: float | None = None
        self._crit_since_s: float | None = None
        self._nan_rejects = 0
        self._nan_at_s: float | None = None
        self.track_lost = False
        self.crashed = False
        self._track_at_s = -math.inf
        self._off_since_s: float | None = None
        self._down_since_s: float | None = None

    def healthy(self, now_s: float) -> bool:
        """False for a while after the NaN guard rejected a step."""
        return self._nan_at_s is None or now_s - self._nan_at_s > NAN_UNHEALTHY_S

    def check(self, now_s: float, armed: bool, flying: bool,
              gcs_last_s: float | None, battery: BatteryState, nan_rejects: int,
              signals: Callable[[], Signals] | None = None) -> list[Request]:
        """The failsafes that start now (``gcs_last_s`` None: no GCS yet;
        ``signals``: the vehicle's, read every TRACK_PERIOD_S for the control checks while
        flying)."""
        out: list[Request] = []
        if signals is not None and now_s - self._track_at_s >= TRACK_PERIOD_S:
            self._track_at_s = now_s
            out.extend(self._control(now_s, armed and flying, signals))
        p = self.params
        if nan_rejects != self._nan_rejects:
            self._nan_rejects, self._nan_at_s = nan_rejects, now_s
            out.append(Request("NaN guard: a non-finite state was rejected", None))
        lost = (p.gcs_enable > 0 and armed and gcs_last_s is not None
                and now_s - gcs_last_s > p.gcs_timeout_s)
        if lost and not self.gcs_lost:
            out.append(Request("Failsafe: GCS heartbeat lost", GCS_ACTIONS.get(p.gcs_enable)))
        elif self.gcs_lost and not lost:
            out.append(Request("GCS failsafe cleared", None))
        self.gcs_lost = lost
        out.extend(self._battery(now_s, battery))
        return out

    def _control(self, now_s: float, flying: bool, signals: Callable[[], Signals]) -> list[Request]:
        """Loss of control (off the shaped reference) and crashes (off it, on the ground)."""
        if not flying:  # nothing to hold: start afresh, quietly (no Signals record to build)
            self.track_lost = self.crashed = False
            self._off_since_s = self._down_since_s = None
            return []
        sig = signals()
        err = reference_error_m(sig)
        off = err > TRACK_LOST_M
        down = off and bool(sig.on_ground)
        self._off_since_s = _since(self._off_since_s, off, now_s)
        self._down_since_s = _since(self._down_since_s, down, now_s)
        out = []
        if off and not self.track_lost and now_s - self._off_since_s >= TRACK_LOST_S:
            self.track_lost = True
            out.append(Request(f"Control lost: {err:.0f} m off the reference", None))
        elif self.track_lost and err < TRACK_BACK_M:
            self.track_lost = False
            out.append(Request("Control regained", None))
        if down and not self.crashed and now_s - self._down_since_s >= CRASH_S:
            self.crashed = True
            out.append(Request(f"Crash: down, {err:.0f} m off the reference", Mode.LAND, disarm=True))
        return out

    def _battery(self, now_s: float, b: BatteryState) -> list[Request]:
        bp = self.battery_params
        low = self._below(now_s, b, bp.low_volt, bp.low_mah, "_low_since_s")
        crit = self._below(now_s, b, bp.crit_volt, bp.crit_mah, "_crit_since_s")
        if crit and self.battery_level < 2:
            self.battery_level = 2
            return [Request(f"Failsafe: battery critical {b.voltage_v:.1f} V",
                            BATTERY_ACTIONS.get(bp.crit_action))]
        if low and self.battery_level < 1:
            self.battery_level = 1
            return [Request(f"Failsafe: battery low {b.voltage_v:.1f} V",
                            BATTERY_ACTIONS.get(bp.low_action))]
        return []

    def _below(self, now_s: float, b: BatteryState, volt: float, mah: float, attr: str) -> bool:
        if mah > 0.0 and b.remaining_mah < mah:
            return True
        if volt <= 0.0 or b.voltage_v >= volt:
            setattr(self, attr, None)
            return False
        since = getattr(self, attr)
        if since is None:
            setattr(self, attr, now_s)
            since = now_s
        return now_s - since >= self.battery_params.low_timer_s


def _since(start_s: float | None, holds: bool, now_s: float) -> float | None:
    """When a condition that ``holds`` now started (None while it does not)."""
    return (now_s if start_s is None else start_s) if holds else None


def reference_error_m(sig: Signals) -> float:
    """How far the vehicle is from the reference it tracks (m); 0 with the motors off."""
    if sig.setpoint is None:
        return 0.0
    return math.dist(sig.ref.pos_ned_m, sig.kin.pos_ned_m)
