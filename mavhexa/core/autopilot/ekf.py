"""The estimator's health as ArduPilot reports it, and ArduCopter's EKF failsafe.

From the flight core's :class:`~mavhexa.core.vehicle.Estimate` (test ratios: innovation over
its gate, 1 at the gate; the time since the GPS and the barometer were last fused) this
module derives what a ground station sees of the estimator: EKF_STATUS_REPORT's flags and
"variances" (ArduPilot sends the test ratios there), the SYS_STATUS health of the GPS,
compass, barometer, gyro and accelerometer, the pre-arm checks, and when home may be set.

:class:`EkfCheck` is ArduCopter's ``ekf_check``: ten times a second it asks whether the
estimate is bad (two of the compass and velocity ratios at FS_EKF_THRESH, the velocity at
twice it counting as two, or the position ratio with one of them; or no position at all). A
bad check counts up, a good one down: at ten (1 s) it says "EKF variance" and switches to
FS_EKF_ACTION's mode (LAND, or ALT_HOLD) if the vehicle is armed in a mode that needs a
position; back at zero it is cleared. A glitching GPS (a sample refused by the gate) is told as ArduCopter tells
it: "GPS Glitch or Compass error", then "Glitch cleared".

While the vehicle flies on the truth (AHRS_EKF_TYPE 10, SITL's own) the estimate is healthy
from the start, as ArduPilot reports it then; the GPS's own fix still counts for its bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.failsafe import Request
from mavhexa.core.autopilot.modes import Mode
from mavhexa.core.params import Params, spec
from mavhexa.core.vehicle import Estimate

CHECK_PERIOD_S = 0.1    # ekf_check runs at 10 Hz
CHECK_ITERATIONS = 10   # bad (or good) checks in a row to trigger (or clear) the failsafe
GPS_TIMEOUT_S = 1.0     # no GPS fused this long: no absolute horizontal position
BARO_TIMEOUT_S = 1.0    # no height fused this long: no vertical position
POS_SIGMA_OK_M = 2.0    # a horizontal position this uncertain or better is a position
#: the modes that need a position (ArduCopter's requires_GPS()): the failsafe acts in them
POSITION_MODES = frozenset({Mode.AUTO, Mode.GUIDED, Mode.LOITER, Mode.RTL, Mode.CIRCLE,
                            Mode.POSHOLD, Mode.BRAKE})
#: FS_EKF_ACTION: 1 LAND, 2 ALT_HOLD, 3 LAND even in a mode that needs no position
EKF_ACTIONS = {1: Mode.LAND, 2: Mode.ALT_HOLD, 3: Mode.LAND}
ACTION_ANY_MODE = 3

A = mavlink
ATTITUDE_FLAGS = A.EKF_ATTITUDE
VELOCITY_FLAGS = A.EKF_VELOCITY_HORIZ
VERTICAL_FLAGS = A.EKF_VELOCITY_VERT | A.EKF_POS_VERT_ABS  # no range finder: no AGL height
POSITION_FLAGS = (A.EKF_POS_HORIZ_REL | A.EKF_POS_HORIZ_ABS | A.EKF_PRED_POS_HORIZ_REL
                  | A.EKF_PRED_POS_HORIZ_ABS)
GPS_GLITCHING = 32768   # EKF_STATUS_FLAGS bit 15 (ArduPilot's gps_glitching)
UNINITIALIZED = 1024    # EKF_UNINITIALIZED
HEALTHY_FLAGS = ATTITUDE_FLAGS | VELOCITY_FLAGS | VERTICAL_FLAGS | POSITION_FLAGS  # 831
#: what ArduPilot reports on SITL's own estimate (AHRS_EKF_TYPE 10): every good flag, 895
TRUTH_FLAGS = HEALTHY_FLAGS | A.EKF_POS_VERT_AGL


@dataclass(frozen=True)
class EkfParams(Params):
    """ArduCopter's EKF failsafe (FS_EKF_*)."""

    action: int = spec(1, 0, 3, doc="EKF failsafe: 0 report only, 1 LAND, 2 ALT_HOLD, "
                                    "3 LAND even in a mode that needs no position")
    thresh: float = spec(0.8, 0.0, 1.0, doc="test ratio at which a check is bad; 0 = never")


class NavHealth(NamedTuple):
    """What the estimate is good for now."""

    flags: int                     # EKF_STATUS_FLAGS
    ratios: tuple[float, float, float, float]  # velocity, horizontal position, height, compass
    attitude: bool
    position: bool                 # an absolute horizontal position
    height: bool
    compass: bool                  # the compass agrees with the estimate (ratio < 1)
    gps: bool                      # a 3D fix, fused
    glitching: bool


def health(est: Estimate, gps_fix: int, on_estimate: bool) -> NavHealth:
    """The estimate's health. The estimator starts at boot from the sensors' first samples,
    within its gates from the first tick (ArduPilot's EKF3 takes several seconds to accept
    its GPS): a client may arm at once."""
    vel, pos, hgt, mag = est.ratios
    if not on_estimate:  # the truth is always there
        return NavHealth(TRUTH_FLAGS, (0.0, 0.0, 0.0, 0.0), True, True, True, True, gps_fix >= 3,
                         False)
    if not est.started:
        return NavHealth(UNINITIALIZED, (0.0, 0.0, 0.0, 0.0), False, False, False, False, False,
                         False)
    gps = gps_fix >= 3 and est.gps_age_s < GPS_TIMEOUT_S
    sigma2 = max(est.pos_var_m2[0], est.pos_var_m2[1])
    position = gps and sigma2 < POS_SIGMA_OK_M ** 2
    height = est.baro_age_s < BARO_TIMEOUT_S or gps
    glitching = pos > 1.0 and est.gps_age_s > 0.0
    flags = ATTITUDE_FLAGS | (VELOCITY_FLAGS if gps else 0) | (VERTICAL_FLAGS if height else 0) \
        | (POSITION_FLAGS if position else 0) | (GPS_GLITCHING if glitching else 0)
    if not gps:
        flags |= A.EKF_CONST_POS_MODE
    return NavHealth(flags, (vel, pos, hgt, mag), True, position, height, mag < 1.0, gps,
                     glitching)


class EkfCheck:
    """ArduCopter's EKF failsafe and its glitch messages, in simulation time."""

    def __init__(self, params: EkfParams) -> None:
        self.params = params
        self.failed = False        # the failsafe is in force
        self._count = 0            # bad checks in a row (good ones while failed)
        self._next_s = 0.0
        self._glitching = False

    def bad(self, h: NavHealth) -> bool:
        """ekf_over_threshold: the variances, or no position at all."""
        thresh = self.params.thresh
        if thresh <= 0.0:
            return False
        if not h.position:
            return True
        vel, pos, _, mag = h.ratios
        over = (1 if mag >= thresh else 0) + (2 if vel >= 2.0 * thresh else 1 if vel >= thresh else 0)
        return (pos >= thresh and over >= 1) or over >= 2

    def due(self, now_s: float) -> bool:
        """Whether a check is due at ``now_s`` (s): every CHECK_PERIOD_S."""
        if now_s + 1e-9 < self._next_s:
            return False
        self._next_s += CHECK_PERIOD_S
        if self._next_s <= now_s:  # far behind (a restart): from now on
            self._next_s = now_s + CHECK_PERIOD_S
        return True

    def check(self, h: NavHealth, armed: bool, mode: int) -> list[Request]:
        """What starts or ends at this check (call when :meth:`due`). It runs disarmed too;
        only an armed vehicle's mode changes."""
        out: list[Request] = []
        if h.glitching != self._glitching:
            self._glitching = h.glitching
            out.append(Request("GPS Glitch or Compass error" if h.glitching else "Glitch cleared",
                               None))
        if self.bad(h):  # a bad check counts up to the trigger, a good one down to the clear
            if not self.failed:
                self._count += 1
                if self._count >= CHECK_ITERATIONS:
                    self.failed = True
                    out.append(self._started(armed, mode))
        elif self._count > 0:
            self._count -= 1
            if self.failed and self._count == 0:
                self.failed = False
                out.append(Request("EKF Failsafe Cleared", None))
        return out

    def _started(self, armed: bool, mode: int) -> Request:
        action = self.params.action
        target = EKF_ACTIONS.get(action)
        if not armed or target is None or (mode not in POSITION_MODES and action != ACTION_ANY_MODE):
            return Request("EKF variance", None)
        return Request("EKF variance", target)
