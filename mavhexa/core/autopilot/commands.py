"""COMMAND_LONG / COMMAND_INT: one dispatch table, one handler per MAV_CMD, every one ACKed.

A handler gets the vehicle (a :class:`CommandHost`: the Autopilot, seen through only what the
handlers use), the normalised :class:`Command` and the sender, and returns a
:class:`Reply`: the MAV_RESULT, an optional STATUSTEXT explaining a refusal, and messages to
send to the sender after the ACK (REQUEST_MESSAGE). An unknown command is answered
MAV_RESULT_UNSUPPORTED. Handlers are idempotent where a client may repeat a command (MAVSDK
retries after 0.5 s; pymavlink's set_mode leaves the ACK unread): arming while armed,
selecting the current mode, a takeoff during the climb all answer ACCEPTED and change nothing.

Results follow ArduPilot: DENIED for parameters that can never work, FAILED for a state that
does not allow the command now.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20 import development

from mavhexa.core.autopilot.modes import GuidedRequest, Mode
from mavhexa.core.autopilot.setpoints import SetpointRefused, global_position_ned
from mavhexa.core.autopilot.telemetry import BY_ID

if TYPE_CHECKING:
    from mavhexa.core.autopilot.geofence import Geofence
    from mavhexa.core.autopilot.missions import Missions
    from mavhexa.core.autopilot.modes import ModeMachine
    from mavhexa.core.autopilot.telemetry import Telemetry, View

Geo = tuple[float, float, float]
Vec3 = tuple[float, float, float]

ACCEPTED, DENIED, FAILED, UNSUPPORTED = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_DENIED,
                                         mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_UNSUPPORTED)
FORCE_MAGIC = (2989.0, 21196.0)  # COMPONENT_ARM_DISARM param2: force arm / force disarm
INT32_MAX = 2**31 - 1
#: MAV_STANDARD_MODE -> our mode, for DO_SET_STANDARD_MODE
FROM_STANDARD = {1: Mode.LOITER, 4: Mode.ALT_HOLD, 5: Mode.RTL, 6: Mode.AUTO, 7: Mode.LAND}
#: DO_CHANGE_SPEED param1 (speed type) -> the parameter it sets
SPEED_PARAMS = {0: "GDN_SPD_XY", 1: "GDN_SPD_XY", 2: "GDN_SPD_UP", 3: "GDN_SPD_DN"}


@dataclass(frozen=True, slots=True)
class Command:
    """A command from COMMAND_LONG or COMMAND_INT: param1..4, a position, the frame.

    ``x``, ``y``, ``z`` are param5..7 of COMMAND_LONG (degrees, degrees, metres) or the
    x, y (degE7, turned into degrees) and z of COMMAND_INT; ``frame`` is None for COMMAND_LONG.
    """

    command: int
    p1: float
    p2: float
    p3: float
    p4: float
    x: float
    y: float
    z: float
    frame: int | None
    confirmation: int = 0

    @classmethod
    def from_message(cls, msg: Any) -> Command:
        if msg.get_type() == "COMMAND_INT":
            x = math.nan if msg.x == INT32_MAX else msg.x * 1e-7
            y = math.nan if msg.y == INT32_MAX else msg.y * 1e-7
            return cls(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z,
                       msg.frame)
        return cls(msg.command, msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                   msg.param6, msg.param7, None, msg.confirmation)


class CommandHost(Protocol):
    """What the command handlers use of the vehicle (the Autopilot is one): its time, origin and
    home (geodetic: lat, lon deg, alt m AMSL), where it is (NED m, heading rad), the modes, the
    mission runner, the fence, the telemetry schedule and its snapshot, and the actions: arm, a
    mode, a GUIDED target, a parameter, home, a reboot, the banner."""

    time_s: float
    origin: Geo
    home: Geo
    modes: ModeMachine
    missions: Missions
    geofence: Geofence
    telemetry: Telemetry

    def position_ned_m(self) -> Vec3: ...
    def yaw_rad(self) -> float: ...
    def geodetic(self, pos_ned_m: Vec3) -> Geo: ...
    def view(self) -> View: ...
    def arm(self, force: bool) -> tuple[int, str]: ...
    def set_mode(self, number: int) -> tuple[int, str]: ...
    def guided(self, req: GuidedRequest) -> tuple[int, str]: ...
    def set_param(self, name: str, value: float, persist: bool = False) -> tuple[int, str]: ...
    def set_home(self, home_ned_m: Vec3 | None) -> tuple[int, str]: ...
    def reboot(self) -> None: ...
    def banner_messages(self) -> list[Any]: ...


@dataclass
class Reply:
    """A handler's answer: MAV_RESULT, a reason for a STATUSTEXT, messages to follow the ACK."""

    result: int
    text: str = ""
    follow: list[Any] = field(default_factory=list)


Handler = Callable[[CommandHost, Command, Any], Reply]
TABLE: dict[int, Handler] = {}


def handles(*commands: int) -> Callable[[Handler], Handler]:
    def register(fn: Handler) -> Handler:
        for c in commands:
            TABLE[c] = fn
        return fn
    return register


def dispatch(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """Run the command's handler (UNSUPPORTED if there is none)."""
    handler = TABLE.get(cmd.command)
    if handler is None:
        return Reply(UNSUPPORTED)
    try:
        return handler(ap, cmd, peer)
    except (ValueError, OverflowError, ArithmeticError) as exc:  # a value no check foresaw
        return Reply(DENIED, f"command {cmd.command}: invalid parameters ({exc})")


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


# --------------------------------------------------------------------------- arming, modes


@handles(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
def arm_disarm(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    force = cmd.p2 in FORCE_MAGIC
    if cmd.p1 == 1.0:
        return Reply(*ap.arm(force))
    if cmd.p1 == 0.0:
        return Reply(*ap.modes.disarm(force))
    return Reply(DENIED, "COMPONENT_ARM_DISARM: param1 must be 0 or 1")


@handles(mavlink.MAV_CMD_DO_SET_MODE)
def do_set_mode(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    if not _finite(cmd.p1, cmd.p2) or not int(cmd.p1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return Reply(DENIED, "DO_SET_MODE: only custom modes (base_mode with CUSTOM_MODE_ENABLED)")
    return Reply(*ap.set_mode(int(cmd.p2)))


@handles(mavlink.MAV_CMD_DO_SET_STANDARD_MODE)
def do_set_standard_mode(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    mode = FROM_STANDARD.get(int(cmd.p1)) if _finite(cmd.p1) else None
    if mode is None:
        return Reply(DENIED, f"Standard mode {cmd.p1:g} not supported")
    return Reply(*ap.set_mode(mode))


@handles(mavlink.MAV_CMD_NAV_TAKEOFF)
def nav_takeoff(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    alt = cmd.z
    if cmd.frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
        alt = -alt
    return Reply(*ap.modes.takeoff(alt))


@handles(mavlink.MAV_CMD_NAV_LAND)
def nav_land(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    return Reply(*ap.set_mode(Mode.LAND))


@handles(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
def nav_rtl(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    return Reply(*ap.set_mode(Mode.RTL))


# --------------------------------------------------------------------------- guided targets


def yaw_target_rad(angle_deg: float, direction: float, relative: float, yaw_rad: float) -> float:
    """CONDITION_YAW's heading (rad): ``angle_deg`` absolute, or with ``relative`` != 0 a turn
    from ``yaw_rad``, counter-clockwise if ``direction`` < 0."""
    angle = math.radians(angle_deg)
    if relative != 0.0:
        angle = yaw_rad + (-angle if direction < 0 else angle)
    return angle


@handles(mavlink.MAV_CMD_CONDITION_YAW)
def condition_yaw(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 angle (deg), param2 rate (ignored: the guidance yaw limits apply), param3
    direction -1 CCW / 1 CW (relative turns), param4 1 relative / 0 absolute."""
    if not _finite(cmd.p1, cmd.p3, cmd.p4) or not 0.0 <= cmd.p1 <= 360.0:
        return Reply(DENIED, "CONDITION_YAW: angle must be 0..360 deg")
    if ap.modes.mode != Mode.GUIDED or not ap.modes.flying:
        return Reply(FAILED, "CONDITION_YAW needs GUIDED and flying")
    return Reply(*ap.guided(GuidedRequest(yaw_rad=yaw_target_rad(cmd.p1, cmd.p3, cmd.p4, ap.yaw_rad()))))


@handles(mavlink.MAV_CMD_DO_FENCE_ENABLE)
def do_fence_enable(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 0 disables the fence, 1 enables it (FENCE_ENABLE, not stored), 2 disables the
    floor only, as ArduPilot (MAVProxy's ``fence enable``, ``fence disable``)."""
    if cmd.p1 not in (0.0, 1.0, 2.0):
        return Reply(DENIED, "DO_FENCE_ENABLE: param1 must be 0, 1 or 2")
    ap.geofence.floor_disabled = cmd.p1 == 2.0
    if cmd.p1 == 2.0:
        return Reply(ACCEPTED)
    return Reply(*ap.set_param("FENCE_ENABLE", cmd.p1))


@handles(mavlink.MAV_CMD_DO_CHANGE_SPEED)
def do_change_speed(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 0/1 horizontal, 2 climb, 3 descent; param2 m/s (<= 0: no change)."""
    if not _finite(cmd.p1, cmd.p2) or int(cmd.p1) not in SPEED_PARAMS:
        return Reply(DENIED, "DO_CHANGE_SPEED: speed type must be 0..3")
    if cmd.p2 <= 0.0:
        return Reply(ACCEPTED)
    return Reply(*ap.set_param(SPEED_PARAMS[int(cmd.p1)], cmd.p2))


@handles(mavlink.MAV_CMD_DO_REPOSITION)
def do_reposition(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """Fly to lat/lon/alt in GUIDED (param2 bit 1: switch to GUIDED first). NaN / INT32_MAX
    keep the current horizontal position or altitude; yaw (param4) is ignored, as ArduPilot does."""
    if not ap.modes.armed or not ap.modes.flying:
        return Reply(FAILED, "DO_REPOSITION needs the vehicle flying")
    if ap.modes.mode != Mode.GUIDED:
        if not (_finite(cmd.p2) and int(cmd.p2) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE):
            return Reply(FAILED, "DO_REPOSITION needs GUIDED (or the change-mode flag)")
        ap.set_mode(Mode.GUIDED)
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT if cmd.frame is None else cmd.frame
    pos = ap.position_ned_m()
    here = ap.geodetic(pos)
    keep_xy = not _finite(cmd.x, cmd.y)
    keep_z = not _finite(cmd.z)
    try:
        ned = global_position_ned(frame, here[0] if keep_xy else cmd.x, here[1] if keep_xy else cmd.y,
                                  0.0 if keep_z else cmd.z, ap.origin, ap.home)
    except SetpointRefused as exc:
        result = mavlink.MAV_RESULT_DENIED
        if cmd.frame is not None and "frame" in str(exc):
            result = getattr(mavlink, "MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME", DENIED)
        return Reply(result, f"DO_REPOSITION {exc}")
    req = GuidedRequest((None if keep_xy else ned[0], None if keep_xy else ned[1],
                         None if keep_z else ned[2]))
    return Reply(*ap.guided(req))


def roi_ned_m(ap: CommandHost, frame: int | None, lat_deg: float, lon_deg: float,
              alt_m: float) -> tuple[float, float, float] | None:
    """A region of interest in NED (m), or None for "no ROI" (latitude, longitude and altitude
    all 0, as ArduPilot reads it). COMMAND_LONG's altitude is above home. SetpointRefused if
    it cannot be placed."""
    if lat_deg == 0.0 and lon_deg == 0.0 and alt_m == 0.0:
        return None
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT if frame is None else frame
    return global_position_ned(frame, lat_deg, lon_deg, alt_m if _finite(alt_m) else 0.0,
                               ap.origin, ap.home)


@handles(mavlink.MAV_CMD_DO_SET_ROI, mavlink.MAV_CMD_DO_SET_ROI_LOCATION)
def do_set_roi(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """Point the nose at lat/lon (param5/6; the altitude, param7, changes nothing: no gimbal)
    in GUIDED and AUTO; all zero clears it. DO_SET_ROI's param1 (the ROI mode) must be 0 or
    MAV_ROI_LOCATION: the location decides, as DroneKit's ``set_roi`` sends 0."""
    if cmd.command == mavlink.MAV_CMD_DO_SET_ROI and cmd.p1 not in (0.0, mavlink.MAV_ROI_LOCATION):
        return Reply(DENIED, f"DO_SET_ROI: ROI mode {cmd.p1:g} is not supported (0 or 3)")
    try:
        ap.modes.set_roi(roi_ned_m(ap, cmd.frame, cmd.x, cmd.y, cmd.z))
    except SetpointRefused as exc:
        return Reply(DENIED, f"DO_SET_ROI {exc}")
    return Reply(ACCEPTED)


@handles(mavlink.MAV_CMD_DO_SET_ROI_NONE)
def do_set_roi_none(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    ap.modes.set_roi(None)
    return Reply(ACCEPTED)


@handles(mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN)
def reboot(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 1: reboot the autopilot (disarmed only), as ArduPilot SITL does: silence for a
    moment, then a fresh start with the stored parameters. Shutting down is not simulated."""
    if cmd.p1 != 1.0:
        return Reply(UNSUPPORTED, "PREFLIGHT_REBOOT_SHUTDOWN: only param1 = 1 (reboot) is supported")
    if ap.modes.armed:
        return Reply(FAILED, "Reboot refused: disarm first")
    ap.reboot()
    return Reply(ACCEPTED)


@handles(mavlink.MAV_CMD_DO_SET_HOME)
def do_set_home(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 1: here; else lat/lon/alt (AMSL for COMMAND_LONG, as ArduPilot reads it)."""
    if cmd.p1 == 1.0:
        return Reply(*ap.set_home(None))
    frame = mavlink.MAV_FRAME_GLOBAL if cmd.frame is None else cmd.frame
    try:
        ned = global_position_ned(frame, cmd.x, cmd.y, cmd.z, ap.origin, ap.home)
    except SetpointRefused as exc:
        return Reply(DENIED, f"DO_SET_HOME {exc}")
    return Reply(*ap.set_home(ned))


# --------------------------------------------------------------------------- missions


@handles(mavlink.MAV_CMD_MISSION_START)
def mission_start(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 first item (0: resume, or from 1 after a completed mission); param2 (last item)
    is ignored. Armed: switches to AUTO and flies."""
    if not _finite(cmd.p1):
        return Reply(DENIED, "MISSION_START: first item must be finite")
    return Reply(*ap.missions.runner.start(ap.modes, int(cmd.p1)))


@handles(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT)
def do_set_mission_current(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 item (-1: keep the current one), param2 1 resets a completed mission."""
    if not _finite(cmd.p1, cmd.p2) or cmd.p1 < -1:
        return Reply(DENIED, "DO_SET_MISSION_CURRENT: item must be -1 or a mission item")
    runner = ap.missions.runner
    seq = runner.seq if cmd.p1 == -1 else int(cmd.p1)
    if cmd.p2 == 1.0:
        runner.reset_completed()
    ok, text = runner.set_current(ap.modes, seq)
    return Reply(ACCEPTED if ok else DENIED, text)


# --------------------------------------------------------------------------- messages


@handles(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
def set_message_interval(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 message id, param2 interval in us (-1 off, 0 default). Any message of the
    telemetry table, the ones sent only on request (HIGHRES_IMU) too, as ArduPilot streams any
    message it can send."""
    if not _finite(cmd.p1, cmd.p2):
        return Reply(DENIED)
    msg_id, us = int(cmd.p1), cmd.p2
    if msg_id not in BY_ID:
        return Reply(DENIED, f"SET_MESSAGE_INTERVAL: message {msg_id} is not sent by this vehicle")
    interval = None if us == 0 else 0.0 if us < 0 else us * 1e-6
    ap.telemetry.set_interval(peer, msg_id, interval, ap.time_s)
    return Reply(ACCEPTED)


@handles(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL)
def get_message_interval(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    msg_id = int(cmd.p1) if _finite(cmd.p1) else -1
    interval = ap.telemetry.interval_s(peer, msg_id)
    if interval is None:
        return Reply(DENIED)
    us = -1 if interval <= 0 else int(round(interval * 1e6))
    return Reply(ACCEPTED, follow=[mavlink.MAVLink_message_interval_message(msg_id, us)])


@handles(mavlink.MAV_CMD_REQUEST_MESSAGE)
def request_message(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """param1 message id (AVAILABLE_MODES: param2 the 1-based mode index, 0 all)."""
    if not _finite(cmd.p1):
        return Reply(DENIED)
    msg_id = int(cmd.p1)
    msgs = ap.telemetry.encode(msg_id, ap.view())
    if msg_id == development.MAVLINK_MSG_ID_AVAILABLE_MODES and _finite(cmd.p2) and cmd.p2 >= 1:
        msgs = msgs[int(cmd.p2) - 1:int(cmd.p2)]
    if not msgs:
        return Reply(DENIED, "" if msg_id in BY_ID else f"REQUEST_MESSAGE: {msg_id} not supported")
    return Reply(ACCEPTED, follow=msgs)


@handles(mavlink.MAV_CMD_DO_SEND_BANNER)
def send_banner(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    """The firmware and frame texts, to the sender (MAVProxy's and Mission Planner's request)."""
    return Reply(ACCEPTED, follow=ap.banner_messages())


@handles(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES)
def request_autopilot_capabilities(ap: CommandHost, cmd: Command, peer: Any) -> Reply:
    return Reply(ACCEPTED, follow=ap.telemetry.encode(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, ap.view()))


def supported_commands() -> list[str]:
    """Names of the handled MAV_CMDs (for the docs)."""
    names = {v: k for k, v in vars(mavlink).items() if k.startswith("MAV_CMD_")}
    return sorted(names.get(c, str(c)) for c in TABLE)
