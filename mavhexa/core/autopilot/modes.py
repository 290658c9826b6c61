"""ArduCopter flight modes, arming and landing, producing one vehicle Setpoint per tick.

Every mode steers one :class:`Target` (a position and heading, with per-axis velocity
"carrots"); :meth:`ModeMachine.step` advances it and returns the
:class:`~mavhexa.core.vehicle.Setpoint` for the vehicle, or ``None`` while the motors are off
(disarmed, or armed and idling on the ground). Positions are NED metres from the origin
(where the vehicle starts; the ground is z = 0), headings radians. Time is simulation time.

Modes (ArduCopter numbers):

- GUIDED (4): position, velocity and yaw targets from SET_POSITION_TARGET_*, DO_REPOSITION,
  CONDITION_YAW, MISSION_ITEM with ``current`` 2 or 3; NAV_TAKEOFF; attitude targets from
  SET_ATTITUDE_TARGET (:meth:`ModeMachine.guided_attitude`), as in GUIDED_NOGPS.
- GUIDED_NOGPS (20): attitude targets only: roll, pitch, heading or yaw rate, and a climb rate
  (or a thrust); the horizontal position is not held. Without a fresh target for 3 s it levels
  and holds its altitude and heading, as ArduCopter's angle control does.
- LOITER (5) and POSHOLD (16): hold position and heading; sticks move them.
- STABILIZE (0): the pilot's sticks as ArduCopter reads them: roll and pitch sticks are lean
  angles (full deflection ANGLE_MAX), the throttle a thrust (mid-stick the hover thrust), the
  yaw stick a yaw rate.
- ACRO (1): roll, pitch and yaw sticks are rates (ACRO_RP_RATE, ACRO_Y_RATE at full
  deflection); with the sticks centred the attitude levels (ArduCopter's ACRO_TRAINER 2:
  levelling and limited to ANGLE_MAX); the throttle as in STABILIZE.
- ALT_HOLD (2): lean angles and yaw rate as in STABILIZE, the throttle a climb rate (mid-stick
  holds the altitude); the horizontal position is not held (it drifts with the wind).
- RTL (6): climb to RTL_ALT (if lower), fly home or to the nearest rally point (the
  :attr:`ModeMachine.rtl_destination` the autopilot gives, as ArduCopter's AP_Rally chooses),
  land, disarm. The return altitude is the highest of RTL_ALT, the rally point's and the
  current one, kept below the fence ceiling.
- CIRCLE (7): orbit a centre CIRCLE_RADIUS ahead of where the mode starts, at CIRCLE_RATE
  (positive clockwise seen from above), nose to the centre, at the altitude it had; the rate is
  held within the horizontal speed and acceleration limits, and ramps up from rest, as
  ArduCopter's AC_Circle does.
- LAND (9): descend where it is (fast above 10 m, LAND_SPEED below), disarm on touchdown.
- BRAKE (17): stop as hard as the limits allow, then hold.
- AUTO (3): fly the uploaded mission. The :class:`Navigator` (the mission runner in
  ``missions.py``) decides what each item does with the primitives :meth:`ModeMachine.climb_to`,
  :meth:`~ModeMachine.fly_to`, :meth:`~ModeMachine.face`, :meth:`~ModeMachine.start_landing`
  and :meth:`~ModeMachine.start_rtl`; without a navigator AUTO is refused.

The heading, as ArduCopter's auto-yaw: a region of interest (:meth:`ModeMachine.set_roi`,
from DO_SET_ROI*) points the nose at a place while flying in GUIDED and AUTO; otherwise a
position target without a heading (a GUIDED go-to, an AUTO waypoint) turns the nose as
WP_YAW_BEHAVIOR says: 0 never, 1 towards the target (RTL's return too), 2 towards the target
except in RTL (the default, as ArduCopter), 3 along the ground course. An explicit heading (a
yaw target, CONDITION_YAW) or a mode change ends either.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.flight.guidance import LEASH_M, YAW_LEASH_RAD, carrot, yaw_carrot
from mavhexa.core.frames import wrap_pi
from mavhexa.core.model.rotors import max_thrust_n, thrust_n
from mavhexa.core.params import Config, Params, spec
from mavhexa.core.vehicle import Setpoint

Vec3 = tuple[float, float, float]
Notify = Callable[[int, str], None]

LAND_DETECT_S = 1.0      # on the ground this long, with a target at the ground: landed
TAKEOFF_DONE_M = 0.5     # takeoff is complete within this of the target altitude
TAKEOFF_MIN_M, TAKEOFF_MAX_M = 0.5, 1000.0  # takeoff altitudes above home
NEAR_GROUND_M = 0.5      # a target below this altitude means "on the ground"
CLIMB_LIFTS_M_S = 0.1    # a GUIDED climb velocity above this lifts off, as a target in the air does
LAND_FAST_ABOVE_M = 10.0  # LAND descends at the guidance speed limit above this height
VEL_TIMEOUT_S = 3.0      # a GUIDED velocity or attitude command holds this long without a repeat
RTL_HOME_M = 1.0         # RTL starts landing within this horizontal distance of its destination
RTL_CLIMB_DONE_M = 0.2   # RTL turns for home within this of its altitude
STICK_DEADBAND = 0.05
ACRO_RP_RATE_RAD_S = math.radians(360.0)  # ACRO's roll and pitch rate at full stick (ArduCopter)
ACRO_Y_RATE_RAD_S = math.radians(202.5)   # and its yaw rate
ACRO_LEVEL_1_S = 1.0     # ACRO with the sticks centred: the attitude levels at this rate (ACRO_BAL_*)
HOVER_THROTTLE_RANGE = (0.125, 0.6875)  # MOT_THST_HOVER's range in ArduCopter
ROI_NEAR_M = 1.0         # closer than this (horizontally) to the ROI, the heading is kept
LOOK_NEAR_M = 2.0        # closer than this to the target, WP_YAW_BEHAVIOR keeps the heading
COURSE_MIN_M_S = 1.0     # WP_YAW_BEHAVIOR 3 turns along the course only above this ground speed
YAW_NEVER, YAW_TARGET, YAW_TARGET_NOT_RTL, YAW_COURSE = 0, 1, 2, 3  # WP_YAW_BEHAVIOR


class Mode(IntEnum):
    """ArduCopter custom_mode numbers (the supported ones are in SUPPORTED)."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    CIRCLE = 7
    LAND = 9
    POSHOLD = 16
    BRAKE = 17
    GUIDED_NOGPS = 20


class RtlStage(IntEnum):
    """Where a return stands (RTL, or AUTO's RETURN_TO_LAUNCH and LAND items): OFF is falsy."""

    OFF = 0
    CLIMB = 1    # to the return altitude
    RETURN = 2   # to home or the rally point
    LAND = 3     # the descent


SUPPORTED: tuple[Mode, ...] = (Mode.STABILIZE, Mode.ACRO, Mode.ALT_HOLD, Mode.GUIDED, Mode.LOITER,
                               Mode.POSHOLD, Mode.RTL, Mode.CIRCLE, Mode.LAND, Mode.BRAKE,
                               Mode.AUTO, Mode.GUIDED_NOGPS)
#: modes that take NAV_TAKEOFF (the command) on the ground
USER_TAKEOFF = frozenset((Mode.GUIDED, Mode.LOITER, Mode.ALT_HOLD, Mode.POSHOLD))
#: modes that allow arming: AUTO too, as ArduCopter with AUTO_OPTIONS bit 0 (MISSION_START flies)
ARMABLE = USER_TAKEOFF | {Mode.AUTO, Mode.GUIDED_NOGPS, Mode.STABILIZE, Mode.ACRO}
#: modes that take SET_ATTITUDE_TARGET (ArduCopter's in_guided_mode)
ATTITUDE_MODES = frozenset((Mode.GUIDED, Mode.GUIDED_NOGPS))
STICK_MODES = frozenset((Mode.LOITER, Mode.ALT_HOLD, Mode.POSHOLD, Mode.STABILIZE, Mode.ACRO))
#: the modes whose roll and pitch sticks fly the attitude, not a velocity
ATTITUDE_STICK_MODES = frozenset((Mode.STABILIZE, Mode.ACRO, Mode.ALT_HOLD))
ROI_MODES = frozenset((Mode.GUIDED, Mode.AUTO))  # the modes that point at a region of interest
#: MAVLink standard modes (MAV_STANDARD_MODE) of our custom modes; others are NON_STANDARD (0)
STANDARD_MODE = {Mode.LOITER: 1, Mode.ALT_HOLD: 4, Mode.RTL: 5, Mode.AUTO: 6, Mode.LAND: 7}


def mode_name(number: int) -> str:
    try:
        return Mode(number).name
    except ValueError:
        return str(number)


@dataclass(frozen=True)
class NavParams(Params):
    """Navigation, landing and arming settings (ArduPilot's RTL_ALT, LAND_SPEED, ...)."""

    rtl_alt_m: float = spec(15.0, 0.3, 3000.0, unit="m", doc="RTL return altitude above home")
    land_speed_m_s: float = spec(0.5, 0.3, 2.0, unit="m/s", doc="final descent speed")
    disarm_delay_s: float = spec(10.0, 0.0, 127.0, unit="s",
                                 doc="disarm after idling this long on the ground; 0 = never")
    arming_check: int = spec(1, 0, 0x7FFFFFFF, doc="0 skips the pre-arm checks")
    max_dist_m: float = spec(10000.0, 1.0, 1e6, unit="m",
                             doc="guided targets farther than this from home are refused")
    stick_timeout_s: float = spec(3.0, 0.1, 120.0, unit="s",
                                  doc="sticks and RC overrides lapse after this long without a repeat")
    circle_radius_m: float = spec(10.0, 0.0, 2000.0, unit="m", doc="CIRCLE's radius")
    circle_rate_rad_s: float = spec(math.radians(20.0), -math.radians(90.0), math.radians(90.0),
                                    unit="rad/s", doc="CIRCLE's turn rate, positive clockwise")
    guid_options: int = spec(0, 0, 0xFFFF, doc="GUIDED options; bit 3 (8): SET_ATTITUDE_TARGET's "
                                              "thrust is a thrust, not a climb rate")
    wp_yaw_behavior: int = spec(YAW_TARGET_NOT_RTL, 0, 3,
                                doc="heading on a go-to or waypoint without one: 0 keep, 1 face the "
                                    "target, 2 face it except in RTL, 3 along the course")
    rally_limit_km: float = spec(0.3, 0.0, 50.0, unit="km", doc="RTL goes home instead of to a rally "
                                                              "point farther than this; 0 = no limit")
    rally_incl_home: int = spec(1, 0, 1, doc="1: RTL goes home when home is nearer than any rally point")


class Target:
    """What the active mode wants: position and heading, each axis either held or driven by
    a velocity (a carrot that moves at that velocity, on a leash to the vehicle)."""

    def __init__(self, pos_ned_m: Vec3, yaw_rad: float) -> None:
        self.hold(pos_ned_m, yaw_rad)

    def hold(self, pos_ned_m: Vec3, yaw_rad: float) -> None:
        """Hold this position and heading, nothing moving."""
        self.pos_ned_m = list(pos_ned_m)
        self.vel_ned_m_s = [0.0, 0.0, 0.0]
        self.carrot = [False, False, False]
        self.yaw_rad, self.yaw_rate_rad_s, self.yaw_carrot = yaw_rad, 0.0, False
        self.attitude_rad: tuple[float, float] | None = None  # roll, pitch (rad) instead of north, east
        self.thrust: float | None = None  # 0..1 of the maximum instead of the altitude

    def stop_carrots(self) -> None:
        for i in range(3):
            if self.carrot[i]:
                self.carrot[i], self.vel_ned_m_s[i] = False, 0.0
        if self.yaw_carrot:
            self.yaw_carrot, self.yaw_rate_rad_s = False, 0.0

    def set_heading(self, yaw_rad: float | None, yaw_rate_rad_s: float | None,
                    current_yaw_rad: float) -> bool:
        """A heading (rad; with a rate, turning on from there at it, as ArduCopter's angle-and-rate
        yaw), or a yaw rate (rad/s) alone: a carrot from the current heading; neither keeps the
        target. True when a rate drives it."""
        if yaw_rad is not None:
            rate = yaw_rate_rad_s or 0.0
            self.yaw_rad, self.yaw_rate_rad_s, self.yaw_carrot = wrap_pi(yaw_rad), rate, rate != 0.0
            return rate != 0.0
        elif yaw_rate_rad_s is not None:
            if not self.yaw_carrot:
                self.yaw_rad = current_yaw_rad
            self.yaw_rate_rad_s, self.yaw_carrot = yaw_rate_rad_s, True
            return True
        return False

    def advance(self, dt_s: float, pos_ned_m: Vec3, yaw_rad: float) -> None:
        """Move the carrots by their velocities, keeping them on the leash."""
        for i in range(3):
            if self.carrot[i]:
                self.pos_ned_m[i] = carrot(self.pos_ned_m[i], self.vel_ned_m_s[i], dt_s,
                                           pos_ned_m[i], LEASH_M)
        if self.yaw_carrot:
            self.yaw_rad = yaw_carrot(self.yaw_rad, self.yaw_rate_rad_s, dt_s, yaw_rad, YAW_LEASH_RAD)

    def setpoint(self) -> Setpoint:
        return Setpoint((self.pos_ned_m[0], self.pos_ned_m[1], self.pos_ned_m[2]), self.yaw_rad,
                        (self.vel_ned_m_s[0], self.vel_ned_m_s[1], self.vel_ned_m_s[2]), self.yaw_rate_rad_s, self.attitude_rad,
                        self.thrust)


@dataclass(frozen=True, slots=True)
class GuidedRequest:
    """A GUIDED target change: per axis an absolute NED position, a velocity, or None (keep)."""

    pos_ned_m: tuple[float | None, float | None, float | None] = (None, None, None)
    vel_ned_m_s: tuple[float | None, float | None, float | None] = (None, None, None)
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None


@dataclass(frozen=True, slots=True)
class AttitudeRequest:
    """An attitude target (SET_ATTITUDE_TARGET): roll and pitch (rad), a heading (rad) or a yaw
    rate (rad/s), and a climb rate (m/s, up) or a thrust (0..1 of the maximum)."""

    roll_rad: float | None
    pitch_rad: float | None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    climb_m_s: float | None = 0.0
    thrust: float | None = None
    rates_rad_s: tuple[float, float] | None = None  # roll, pitch rates when no attitude is given


class Navigator(Protocol):
    """What AUTO asks of the mission runner (every call gets the ModeMachine)."""

    def can_enter(self, modes: ModeMachine) -> str:
        """Why AUTO cannot be entered now ("" if it can)."""

    def enter(self, modes: ModeMachine) -> None:
        """AUTO was entered."""

    def exit(self, modes: ModeMachine) -> None:
        """AUTO stops: another mode, or disarmed."""

    def step(self, modes: ModeMachine, dt_s: float) -> None:
        """One guidance step in AUTO while armed."""

    def landed(self, modes: ModeMachine) -> None:
        """The vehicle has just landed in AUTO."""


def stopping_point(pos: Vec3, vel: Vec3, accel_xy: float, accel_z: float) -> Vec3:
    """Where the vehicle stops when it decelerates at the given limits (NED, m)."""
    acc = (accel_xy, accel_xy, accel_z)
    return tuple(p + v * abs(v) / (2.0 * a) for p, v, a in zip(pos, vel, acc))  # type: ignore


class ModeMachine:
    """The mode, arming state and target, stepped once per tick."""

    def __init__(self, nav: NavParams, config: Config, home_ned_m: Vec3, yaw_rad: float,
                 notify: Notify) -> None:
        self.nav, self.config = nav, config
        self.home_ned_m = home_ned_m
        self.notify = notify
        self.mode = Mode.STABILIZE  # as ArduCopter starts
        self.armed = False
        self.flying = False
        self.takeoff_active = False
        self.rtl_stage = RtlStage.OFF
        self.rtl_ceiling_m = math.inf  # RTL's highest altitude above home (the fence's), set by the autopilot
        #: where RTL goes from a position (NED, m; the down is the rally point's altitude, or
        #: home's); set by the autopilot, home when None
        self.rtl_destination: Callable[[Vec3], Vec3] | None = None
        self._rtl_to: Vec3 = home_ned_m
        self.target = Target(home_ned_m, yaw_rad)
        self.roi_ned_m: Vec3 | None = None  # where the nose points in GUIDED and AUTO
        self.face_target = False  # a position target without a heading: WP_YAW_BEHAVIOR decides
        self.auto: Navigator | None = None  # AUTO's mission runner, set by the autopilot
        self._ground_s = 0.0   # time on the ground with a ground target, while flying
        self._idle_s = 0.0     # time armed and idle on the ground
        self._vel_until_s = 0.0
        self._attitude_rates: tuple[float, float] | None = None  # SET_ATTITUDE_TARGET rates only
        self._circle_centre = (0.0, 0.0)  # CIRCLE: centre (NED, m), angle (rad) and rate (rad/s)
        self._circle_angle = self._circle_rate = 0.0
        self._sticks = (0.0, 0.0, 0.0, 0.0)
        self._sticks_until_s = -1.0
        self._pos: Vec3 = home_ned_m
        self._vel: Vec3 = (0.0, 0.0, 0.0)
        self._yaw = yaw_rad
        self._on_ground = True
        self._now_s = 0.0

    # ------------------------------------------------------------------ state for others

    @property
    def pos_ned_m(self) -> Vec3:
        """The vehicle's position at the latest step (NED, m)."""
        return self._pos

    @property
    def vel_ned_m_s(self) -> Vec3:
        return self._vel

    @property
    def yaw_rad(self) -> float:
        return self._yaw

    def landed_state(self) -> int:
        """MAV_LANDED_STATE for EXTENDED_SYS_STATE."""
        if not self.armed or not self.flying:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.takeoff_active:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if self.mode == Mode.LAND or self.rtl_stage == RtlStage.LAND:
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    # ------------------------------------------------------------------ commands

    def set_mode(self, number: int) -> tuple[int, str]:
        """Switch mode; (MAV_RESULT, reason). Re-selecting the current mode changes nothing."""
        if number not in SUPPORTED:
            return mavlink.MAV_RESULT_DENIED, f"Mode {mode_name(number)} not supported"
        mode = Mode(number)
        if mode == self.mode:
            return mavlink.MAV_RESULT_ACCEPTED, ""
        if mode == Mode.AUTO:
            reason = self.auto.can_enter(self) if self.auto is not None else "AUTO refused: no mission"
            if reason:
                return mavlink.MAV_RESULT_FAILED, reason
        self._enter(mode)
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def arm(self, failures: list[str], force: bool) -> tuple[int, str]:
        """Arm unless a pre-arm check failed (``force`` skips them); arming twice is fine."""
        if self.armed:
            return mavlink.MAV_RESULT_ACCEPTED, ""
        if failures and not force:
            return mavlink.MAV_RESULT_FAILED, "PreArm: " + "; ".join(failures)
        self.armed, self.flying, self.takeoff_active = True, False, False
        self._idle_s = 0.0
        self.target.hold(self._pos, self._yaw)
        self.face_target = False
        self.notify(mavlink.MAV_SEVERITY_INFO, "Arming motors")
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def disarm(self, force: bool, reason: str = "") -> tuple[int, str]:
        """Disarm; refused in the air unless forced."""
        if not self.armed:
            return mavlink.MAV_RESULT_ACCEPTED, ""
        if self.flying and not self._on_ground and not force:
            return mavlink.MAV_RESULT_FAILED, "Disarm refused: flying (force with 21196)"
        self.armed = self.flying = self.takeoff_active = False
        self.rtl_stage = RtlStage.OFF
        if self.mode == Mode.AUTO and self.auto is not None:
            self.auto.exit(self)
        self.notify(mavlink.MAV_SEVERITY_INFO, "Disarming motors" + (f": {reason}" if reason else ""))
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def takeoff(self, alt_m: float) -> tuple[int, str]:
        """Climb to ``alt_m`` above home from the ground; a repeat during the climb is harmless."""
        if not math.isfinite(alt_m) or not TAKEOFF_MIN_M <= alt_m <= TAKEOFF_MAX_M:
            return mavlink.MAV_RESULT_DENIED, f"Takeoff altitude must be {TAKEOFF_MIN_M:g}..{TAKEOFF_MAX_M:g} m"
        if not self.armed:
            return mavlink.MAV_RESULT_FAILED, "Takeoff refused: disarmed"
        if self.mode not in USER_TAKEOFF:
            return mavlink.MAV_RESULT_FAILED, f"Takeoff refused in {self.mode.name}"
        if self.flying:
            if self.takeoff_active:
                return mavlink.MAV_RESULT_ACCEPTED, ""
            return mavlink.MAV_RESULT_FAILED, "Takeoff refused: already flying"
        self._lift_off(self.home_ned_m[2] - alt_m)
        return mavlink.MAV_RESULT_ACCEPTED, ""

    def _lift_off(self, z_ned_m: float) -> None:
        """Climb straight up from the ground to ``z_ned_m``."""
        self.target.hold((self._pos[0], self._pos[1], z_ned_m), self._yaw)
        self.flying, self.takeoff_active = True, True
        self._ground_s = 0.0
        self.notify(mavlink.MAV_SEVERITY_INFO, f"Takeoff to {self.home_ned_m[2] - z_ned_m:.1f} m")

    def guided(self, req: GuidedRequest) -> bool:
        """Apply a GUIDED target change (already validated); False outside GUIDED."""
        if self.mode != Mode.GUIDED:
            return False
        t = self.target
        if t.attitude_rad is not None:  # from angle control back to position control, from here
            t.hold(self._pos, self._yaw)
        for i in range(3):
            p, v = req.pos_ned_m[i], req.vel_ned_m_s[i]
            if p is not None:  # with a velocity, the position moves at it (ArduCopter's pos-vel)
                t.pos_ned_m[i], t.vel_ned_m_s[i], t.carrot[i] = p, (v or 0.0), bool(v)
            elif v is not None:
                if not t.carrot[i]:
                    t.pos_ned_m[i] = self._pos[i]
                t.vel_ned_m_s[i], t.carrot[i] = v, True
        if any(v is not None for v in req.vel_ned_m_s):
            self._vel_until_s = self._now_s + VEL_TIMEOUT_S
        if req.pos_ned_m[2] is not None or req.vel_ned_m_s[2] is not None:
            self.takeoff_active = False  # a new altitude target supersedes the takeoff
        if req.yaw_rad is not None or req.yaw_rate_rad_s is not None:
            self.roi_ned_m, self.face_target = None, False  # an explicit heading ends both
        elif req.pos_ned_m[0] is not None or req.pos_ned_m[1] is not None:
            self.face_target = True
        if t.set_heading(req.yaw_rad, req.yaw_rate_rad_s, self._yaw):
            self._vel_until_s = self._now_s + VEL_TIMEOUT_S
        climb = req.vel_ned_m_s[2] is not None and req.vel_ned_m_s[2] < -CLIMB_LIFTS_M_S
        if self.armed and not self.flying and (t.pos_ned_m[2] < -NEAR_GROUND_M or climb):
            self.flying, self._ground_s = True, 0.0  # a target in the air, or a climb, lifts off
        return True

    def guided_attitude(self, req: AttitudeRequest) -> bool:
        """Fly an attitude target (already validated) in GUIDED or GUIDED_NOGPS; False in any other
        mode. It holds for 3 s; a positive climb (or thrust) lifts off from the ground."""
        if self.mode not in ATTITUDE_MODES:
            return False
        t = self.target
        if t.attitude_rad is None:
            t.hold(self._pos, self._yaw)
            t.attitude_rad = (0.0, 0.0)
        self._attitude_rates = req.rates_rad_s
        if req.roll_rad is not None and req.pitch_rad is not None:
            t.attitude_rad = (req.roll_rad, req.pitch_rad)
        t.thrust = req.thrust
        if req.thrust is None:
            if not t.carrot[2]:
                t.pos_ned_m[2] = self._pos[2]
            t.vel_ned_m_s[2], t.carrot[2] = -(req.climb_m_s or 0.0), True
        else:
            t.pos_ned_m[2], t.vel_ned_m_s[2], t.carrot[2] = self._pos[2], 0.0, False
        t.set_heading(req.yaw_rad, req.yaw_rate_rad_s, self._yaw)
        self.roi_ned_m, self.face_target, self.takeoff_active = None, False, False
        self._vel_until_s = self._now_s + VEL_TIMEOUT_S
        lifts = (req.climb_m_s or 0.0) > CLIMB_LIFTS_M_S or (req.thrust or 0.0) > 0.0
        if self.armed and not self.flying and lifts:
            self.flying, self._ground_s = True, 0.0
        return True

    def _level_off(self) -> None:
        """Angle control without a fresh target: level, holding the altitude and heading."""
        t = self.target
        t.attitude_rad, t.thrust, self._attitude_rates = (0.0, 0.0), None, None
        t.pos_ned_m[2], t.vel_ned_m_s[2], t.carrot[2] = self._pos[2], 0.0, False
        if t.yaw_carrot:
            t.yaw_rad, t.yaw_rate_rad_s, t.yaw_carrot = self._yaw, 0.0, False
        t.yaw_rate_rad_s = 0.0

    def hold_here(self) -> None:
        """Stop (at the guidance's deceleration limits) and hold there (a refused GUIDED mask);
        without position control (GUIDED_NOGPS), level off."""
        if self.mode == Mode.GUIDED_NOGPS:
            self._level_off()
            return
        g = self.config.guidance
        self.face_target = False
        self.target.hold(stopping_point(self._pos, self._vel, g.accel_xy_max_m_s2, g.accel_z_max_m_s2),
                         self._yaw)

    def set_sticks(self, x: float, y: float, z: float, r: float) -> None:
        """Pilot sticks, each -1..1: forward, right, climb, yaw right; they time out."""
        self._sticks = tuple(0.0 if abs(v) < STICK_DEADBAND else min(max(v, -1.0), 1.0)
                             for v in (x, y, z, r))  # type: ignore[assignment]
        self._sticks_until_s = self._now_s + self.nav.stick_timeout_s

    def set_home(self, home_ned_m: Vec3) -> None:
        self.home_ned_m = home_ned_m

    def set_roi(self, roi_ned_m: Vec3 | None) -> None:
        """Point the nose at ``roi_ned_m`` (NED, m) in GUIDED and AUTO; None ends it."""
        self.roi_ned_m = roi_ned_m

    # ------------------------------------------------------------------ AUTO's primitives

    def climb_to(self, z_ned_m: float) -> None:
        """Take off to ``z_ned_m`` (NED, m) from the ground, or climb to it in the air (never down)."""
        self.rtl_stage = RtlStage.OFF
        if not self.flying:
            self._lift_off(z_ned_m)
        elif z_ned_m < self.target.pos_ned_m[2]:
            self.target.stop_carrots()
            self.target.pos_ned_m[2] = z_ned_m

    def change_altitude(self, z_ned_m: float) -> None:
        """Climb or descend to ``z_ned_m`` (NED, m), horizontally where the target is."""
        self.rtl_stage = RtlStage.OFF
        self.target.stop_carrots()
        self.target.pos_ned_m[2] = z_ned_m

    def fly_to(self, pos_ned_m: Vec3, yaw_rad: float | None = None) -> None:
        """Fly to a position (NED, m) and hold there, at heading ``yaw_rad`` (rad), or None: as
        WP_YAW_BEHAVIOR says."""
        self.rtl_stage = RtlStage.OFF
        self.face_target = yaw_rad is None
        self.target.hold(pos_ned_m, self.target.yaw_rad if yaw_rad is None else wrap_pi(yaw_rad))

    def face(self, yaw_rad: float) -> None:
        """Turn to a heading (rad) where the vehicle is held (it ends an ROI and WP_YAW_BEHAVIOR)."""
        self.roi_ned_m, self.face_target = None, False
        t = self.target
        t.yaw_rad, t.yaw_rate_rad_s, t.yaw_carrot = wrap_pi(yaw_rad), 0.0, False

    def start_landing(self) -> None:
        """Descend here as LAND does; the vehicle disarms on touchdown."""
        t = self.target
        t.hold((t.pos_ned_m[0], t.pos_ned_m[1], self._pos[2]), t.yaw_rad)
        self.rtl_stage = RtlStage.LAND
        self._descend()

    def start_rtl(self) -> None:
        """Return as RTL does: climb to the return altitude (if lower), fly home or to the
        rally point, land, disarm."""
        home = self.home_ned_m
        self._rtl_to = to = home if self.rtl_destination is None else self.rtl_destination(self._pos)
        alt_m = min(max(self.nav.rtl_alt_m, home[2] - to[2]), self.rtl_ceiling_m)
        self.rtl_stage = RtlStage.CLIMB
        self.target.pos_ned_m[2] = min(self._pos[2], home[2] - alt_m)

    # ------------------------------------------------------------------ stepping

    def step(self, dt_s: float, now_s: float, pos_ned_m: Vec3, vel_ned_m_s: Vec3, yaw_rad: float,
             on_ground: bool) -> Setpoint | None:
        """Advance the mode by ``dt_s``; the vehicle's setpoint, or None for motors off."""
        self._now_s, self._pos, self._vel, self._yaw = now_s, pos_ned_m, vel_ned_m_s, yaw_rad
        self._on_ground = on_ground
        if not self.armed:
            return None
        if self.mode in (Mode.LAND, Mode.RTL) and not self.flying:
            self.disarm(False, "landed")
            return None
        self._update_mode(dt_s)
        if self.flying:
            self._detect_landing(dt_s)
        if not self.flying:
            if self.armed:
                self._idle_s += dt_s
                delay = self.nav.disarm_delay_s
                if delay > 0.0 and self._idle_s >= delay:
                    self.disarm(False, "idle on the ground")
            return None
        self._idle_s = 0.0
        t = self.target
        if self.roi_ned_m is not None and self.mode in ROI_MODES:
            self._look_at(pos_ned_m, self.roi_ned_m, ROI_NEAR_M)
        else:
            self._auto_yaw(pos_ned_m)
        t.advance(dt_s, pos_ned_m, yaw_rad)
        if self.takeoff_active and abs(pos_ned_m[2] - t.pos_ned_m[2]) < TAKEOFF_DONE_M:
            self.takeoff_active = False
            self.notify(mavlink.MAV_SEVERITY_INFO, "Takeoff complete")
        return t.setpoint()

    def _look_at(self, pos_ned_m: Vec3, point_ned_m, near_m: float) -> None:
        """Point the nose at ``point_ned_m`` unless it is within ``near_m`` horizontally."""
        dn, de = point_ned_m[0] - pos_ned_m[0], point_ned_m[1] - pos_ned_m[1]
        if math.hypot(dn, de) > near_m:
            t = self.target
            t.yaw_rad, t.yaw_rate_rad_s, t.yaw_carrot = math.atan2(de, dn), 0.0, False

    def _auto_yaw(self, pos_ned_m: Vec3) -> None:
        """WP_YAW_BEHAVIOR for a target without a heading (GUIDED, AUTO, RTL's return)."""
        behavior = self.nav.wp_yaw_behavior
        rtl = self.rtl_stage == RtlStage.RETURN
        if behavior == YAW_NEVER or not (rtl or (self.face_target and self.mode in ROI_MODES)):
            return
        if rtl and behavior == YAW_TARGET_NOT_RTL:
            return
        if behavior == YAW_COURSE:
            vn, ve = self._vel[0], self._vel[1]
            if math.hypot(vn, ve) > COURSE_MIN_M_S:
                t = self.target
                t.yaw_rad, t.yaw_rate_rad_s, t.yaw_carrot = math.atan2(ve, vn), 0.0, False
            return
        self._look_at(pos_ned_m, self.target.pos_ned_m, LOOK_NEAR_M)

    def _detect_landing(self, dt_s: float) -> None:
        if self._on_ground and not self.takeoff_active and self.target.pos_ned_m[2] > -NEAR_GROUND_M:
            self._ground_s += dt_s
        else:
            self._ground_s = 0.0
        if self._ground_s >= LAND_DETECT_S:
            self.flying, self._ground_s, self._idle_s = False, 0.0, 0.0
            self.target.hold(self._pos, self._yaw)
            self.notify(mavlink.MAV_SEVERITY_INFO, "Landed")
            if self.mode == Mode.AUTO and self.auto is not None:
                self.auto.landed(self)
            if self.mode in (Mode.LAND, Mode.RTL) or self.rtl_stage == RtlStage.LAND:
                self.disarm(False, "landed")

    # ------------------------------------------------------------------ per-mode logic

    def _enter(self, mode: Mode) -> None:
        g = self.config.guidance
        leaving_auto = self.mode == Mode.AUTO
        self.mode, self.rtl_stage, self.takeoff_active = mode, RtlStage.OFF, False
        self.roi_ned_m, self.face_target = None, False  # as ArduCopter: the mode's default heading
        if leaving_auto and self.auto is not None:
            self.auto.exit(self)
        pos, yaw = self._pos, self._yaw
        if mode == Mode.BRAKE:
            pos = stopping_point(pos, self._vel, g.accel_xy_max_m_s2, g.accel_z_max_m_s2)
        self.target.hold(pos, yaw)
        if mode == Mode.RTL:
            self.start_rtl()
        elif mode == Mode.LAND:
            self._descend()
        elif mode == Mode.AUTO and self.auto is not None:
            self.auto.enter(self)
        elif mode == Mode.GUIDED_NOGPS:
            self._level_off()
        elif mode == Mode.CIRCLE:
            r = self.nav.circle_radius_m
            self._circle_centre = (pos[0] + r * math.cos(yaw), pos[1] + r * math.sin(yaw))
            self._circle_angle = wrap_pi(yaw + math.pi) if r > 0.0 else yaw  # where it is on it
            self._circle_rate = 0.0

    def _descend(self) -> None:
        t, g = self.target, self.config.guidance
        height = -self._pos[2]
        t.carrot[2] = True
        t.vel_ned_m_s[2] = g.speed_down_max_m_s if height > LAND_FAST_ABOVE_M else self.nav.land_speed_m_s

    def _update_mode(self, dt_s: float) -> None:
        """The current mode's step (:data:`MODE_STEPS`)."""
        step = MODE_STEPS.get(self.mode)
        if step is not None:
            step(self, dt_s)

    def _step_guided(self, dt_s: float) -> None:
        """GUIDED and GUIDED_NOGPS: an attitude target levels off after VEL_TIMEOUT_S without a
        repeat (rates alone are integrated into it); velocity carrots stop likewise."""
        t = self.target
        if t.attitude_rad is not None:
            if self._now_s > self._vel_until_s and (t.attitude_rad != (0.0, 0.0) or t.thrust is not None
                                                    or t.carrot[2] or t.yaw_carrot):
                self._level_off()
            elif self._attitude_rates is not None:
                lim = self.config.guidance.tilt_max_rad
                t.attitude_rad = tuple(min(max(a + r * dt_s, -lim), lim)
                                   for a, r in zip(t.attitude_rad, self._attitude_rates))
        elif self.mode == Mode.GUIDED and self._now_s > self._vel_until_s and (any(t.carrot) or t.yaw_carrot):
            t.stop_carrots()

    def _step_circle(self, dt_s: float) -> None:
        if self.flying:
            self._fly_circle(dt_s)

    def _step_land(self, dt_s: float) -> None:
        if self.flying:
            self._descend()

    def _step_rtl(self, dt_s: float) -> None:
        if self.flying:
            self._fly_rtl()

    def _step_auto(self, dt_s: float) -> None:
        """The navigator's item; its RETURN_TO_LAUNCH or LAND flies as RTL does."""
        if self.auto is not None:
            self.auto.step(self, dt_s)
        if self.rtl_stage and self.flying:
            self._fly_rtl()

    def _fly_sticks(self, dt_s: float) -> None:
        g, t = self.config.guidance, self.target
        x, y, z, r = self._sticks if self._now_s <= self._sticks_until_s else (0.0, 0.0, 0.0, 0.0)
        if not self.flying:
            if z > 0.2 and self.armed:
                self.flying, self._ground_s = True, 0.0
                t.hold(self._pos, self._yaw)
            else:
                return
        if self.mode in ATTITUDE_STICK_MODES:
            self._fly_attitude_sticks(x, y, z, r, dt_s)
            return
        cy, sy = math.cos(self._yaw), math.sin(self._yaw)
        vn = (cy * x - sy * y) * g.speed_xy_max_m_s
        ve = (sy * x + cy * y) * g.speed_xy_max_m_s
        for i, v in ((0, vn), (1, ve)):
            if v != 0.0:
                t.vel_ned_m_s[i], t.carrot[i] = v, True
            elif t.carrot[i]:
                t.vel_ned_m_s[i], t.carrot[i] = 0.0, False
        self._climb_stick(z)
        self._yaw_stick(r * g.yaw_rate_max_rad_s)

    def _climb_stick(self, z: float) -> None:
        """The throttle stick as a climb rate (GDN_SPD_UP / DN at full deflection)."""
        g, t = self.config.guidance, self.target
        if z != 0.0:
            t.vel_ned_m_s[2] = -z * (g.speed_up_max_m_s if z > 0 else g.speed_down_max_m_s)
            t.carrot[2] = True
        elif t.carrot[2]:
            t.vel_ned_m_s[2], t.carrot[2] = 0.0, False

    def _yaw_stick(self, rate_rad_s: float) -> None:
        t = self.target
        if rate_rad_s != 0.0:
            t.yaw_rate_rad_s, t.yaw_carrot = rate_rad_s, True
        elif t.yaw_carrot:
            t.yaw_rate_rad_s, t.yaw_carrot = 0.0, False

    def _fly_attitude_sticks(self, x: float, y: float, z: float, r: float, dt_s: float) -> None:
        """STABILIZE, ACRO, ALT_HOLD: forward x, right y, throttle z, yaw r, each -1..1."""
        g, t = self.config.guidance, self.target
        lim = g.tilt_max_rad
        if t.attitude_rad is None:
            t.hold(self._pos, self._yaw)
            t.attitude_rad = (0.0, 0.0)
        if self.mode == Mode.ACRO:  # rates, levelling when centred, within ANGLE_MAX
            roll, pitch = t.attitude_rad
            roll += (y * ACRO_RP_RATE_RAD_S if y else -ACRO_LEVEL_1_S * roll) * dt_s
            pitch += (-x * ACRO_RP_RATE_RAD_S if x else -ACRO_LEVEL_1_S * pitch) * dt_s
            t.attitude_rad = (min(max(roll, -lim), lim), min(max(pitch, -lim), lim))
            self._yaw_stick(r * ACRO_Y_RATE_RAD_S)
        else:
            t.attitude_rad = (y * lim, -x * lim)  # a forward stick pitches the nose down
            self._yaw_stick(r * g.yaw_rate_max_rad_s)
        if self.mode == Mode.ALT_HOLD:
            t.thrust = None
            self._climb_stick(z)
            return
        t.thrust = self.throttle_to_thrust(0.5 * (z + 1.0))
        t.pos_ned_m[2], t.vel_ned_m_s[2], t.carrot[2] = self._pos[2], 0.0, False

    def throttle_to_thrust(self, throttle: float) -> float:
        """ArduCopter's manual throttle curve: 0..1 of the stick to 0..1 of the rotors' maximum
        thrust, mid-stick giving the hover thrust (MOT_THST_HOVER, here from the airframe)."""
        a = self.config.airframe
        hover = a.mass_kg * a.gravity_m_s2 / max_thrust_n(self.config)
        hover = min(max(hover, HOVER_THROTTLE_RANGE[0]), HOVER_THROTTLE_RANGE[1])
        if throttle <= 0.5:
            return 2.0 * throttle * hover
        return hover + (throttle - 0.5) * 2.0 * (1.0 - hover)

    def _fly_circle(self, dt_s: float) -> None:
        """Move the target along the circle; the nose to the centre (radius 0: turn in place)."""
        g, t = self.config.guidance, self.target
        (cn, ce), r = self._circle_centre, self.nav.circle_radius_m
        want = self.nav.circle_rate_rad_s
        if r > 0.0:  # within the speed limit, the centripetal acceleration, and ramped up
            limit = min(g.speed_xy_max_m_s / r, math.sqrt(g.accel_xy_max_m_s2 / r))
            want = min(max(want, -limit), limit)
            step = g.accel_xy_max_m_s2 / r * dt_s
        else:
            step = g.yaw_accel_max_rad_s2 * dt_s
        self._circle_rate += min(max(want - self._circle_rate, -step), step)
        self._circle_angle = wrap_pi(self._circle_angle + self._circle_rate * dt_s)
        a, w = self._circle_angle, self._circle_rate
        t.pos_ned_m[0], t.pos_ned_m[1] = cn + r * math.cos(a), ce + r * math.sin(a)
        t.vel_ned_m_s[0], t.vel_ned_m_s[1] = -r * w * math.sin(a), r * w * math.cos(a)
        t.carrot[0] = t.carrot[1] = False
        t.yaw_rad, t.yaw_rate_rad_s, t.yaw_carrot = wrap_pi(a + math.pi) if r > 0.0 else wrap_pi(a), w, False

    def _fly_rtl(self) -> None:
        t, to = self.target, self._rtl_to
        if self.rtl_stage == RtlStage.CLIMB and self._pos[2] <= t.pos_ned_m[2] + RTL_CLIMB_DONE_M:
            self.rtl_stage = RtlStage.RETURN
            t.pos_ned_m[0], t.pos_ned_m[1] = to[0], to[1]
        elif self.rtl_stage == RtlStage.RETURN:
            dist = math.hypot(self._pos[0] - to[0], self._pos[1] - to[1])
            if dist < RTL_HOME_M and math.hypot(self._vel[0], self._vel[1]) < 0.5:
                self.rtl_stage = RtlStage.LAND
        if self.rtl_stage == RtlStage.LAND:
            self._descend()


#: each mode's step (BRAKE holds its stopping point: nothing to step)
MODE_STEPS: dict[Mode, Callable[[ModeMachine, float], None]] = {
    Mode.GUIDED: ModeMachine._step_guided, Mode.GUIDED_NOGPS: ModeMachine._step_guided,
    **{m: ModeMachine._fly_sticks for m in STICK_MODES},
    Mode.CIRCLE: ModeMachine._step_circle, Mode.LAND: ModeMachine._step_land,
    Mode.RTL: ModeMachine._step_rtl, Mode.AUTO: ModeMachine._step_auto}


def prearm_failures(mode: int, on_ground: bool, healthy: bool, config: Config,
                    battery_low: bool, extra: list[str]) -> list[str]:
    """Why arming would be refused now (empty: ready). ``extra`` adds other modules' reasons."""
    out = []
    if mode not in ARMABLE:
        out.append(f"Mode {mode_name(mode)} not armable")
    if not on_ground:
        out.append("Not landed")
    if not healthy:
        out.append("State not healthy (NaN guard)")
    a, r = config.airframe, config.rotor
    weight, rotors = a.mass_kg * a.gravity_m_s2, len(a.motors)
    max_thrust = max_thrust_n(config)
    if max_thrust < 1.2 * weight:
        out.append(f"Thrust/weight {max_thrust / weight:.2f} < 1.2")
    if thrust_n(a, r.omega_min_rad_s, rotors) >= weight:
        out.append("SIM_MOT_WMIN lifts more than the weight: it could never descend")
    if battery_low:
        out.append("Battery low")
    return out + extra
