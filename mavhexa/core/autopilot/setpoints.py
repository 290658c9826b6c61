"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT and positional commands -> GuidedRequest;
SET_ATTITUDE_TARGET -> AttitudeRequest.

Frames (as ArduPilot reads them):

- LOCAL_NED: x, y from the origin, z from home's altitude; velocities NED.
- LOCAL_OFFSET_NED: position offset from the vehicle, NED axes; velocities NED.
- BODY_NED, BODY_OFFSET_NED: position offset from the vehicle with x forward, y right
  (rotated by the heading); velocities likewise; the yaw is relative to the heading in both
  (as ArduCopter's ``handle_set_position_target_local_ned``).
- GLOBAL(_INT): altitude AMSL; GLOBAL_RELATIVE_ALT(_INT): above home;
  GLOBAL_TERRAIN_ALT(_INT): above the ground (flat, z = 0).

``type_mask`` is read per axis: a position axis given sets it (with the velocity as
feed-forward if that is given too), a velocity alone drives it, neither keeps it.
Accelerations given beside a position or velocity are ignored, and so is the FORCE_SET bit
(as ArduPilot does: 0xFF8 is a common position mask). A mask that asks for acceleration
only, or for nothing at all, or for half of a body-frame pair, raises
:class:`MaskUnsupported` (the vehicle then holds). A frame we do not know, or a
used field that is NaN, infinite or absurd, raises :class:`SetpointRefused` (the previous
target stays in force).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.modes import AttitudeRequest, GuidedRequest
from mavhexa.core.frames import euler_from_quat, ned_from_geodetic

Vec3 = tuple[float, float, float]
Geo = tuple[float, float, float]  # lat_deg, lon_deg, alt_m AMSL

VEL_MAX_M_S = 50.0        # a velocity component above this is absurd
YAW_RATE_MAX_RAD_S = 20.0
BELOW_GROUND_MAX_M = 1.0  # a position target deeper than this under the ground is refused

POS_BITS = (mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE, mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE,
            mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE)
VEL_BITS = (mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE, mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE,
            mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
ACC_BITS = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
YAW_BIT = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
YAW_RATE_BIT = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE

LOCAL_FRAMES = {mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
                mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED}
BODY_FRAMES = {mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED}
AMSL_FRAMES = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
RELATIVE_FRAMES = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
TERRAIN_FRAMES = {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
GLOBAL_FRAMES = AMSL_FRAMES | RELATIVE_FRAMES | TERRAIN_FRAMES


class SetpointRefused(ValueError):
    """Refused: the previous target stays in force. The message is for a STATUSTEXT."""


class MaskUnsupported(SetpointRefused):
    """A type_mask the vehicle cannot follow: it holds where it is."""


def _given(type_mask: int, bits) -> tuple[bool, bool, bool]:
    return tuple(not type_mask & b for b in bits)  # type: ignore[return-value]


def _finite(name: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise SetpointRefused(f"setpoint refused: {name} is not finite")


def _rotate(x: float, y: float, yaw_rad: float) -> tuple[float, float]:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return c * x - s * y, s * x + c * y


def _check_mask(type_mask: int, pos: tuple[bool, ...], vel: tuple[bool, ...], body: bool) -> None:
    yaw, rate = not type_mask & YAW_BIT, not type_mask & YAW_RATE_BIT
    if not any(pos) and not any(vel):
        if (type_mask & ACC_BITS) != ACC_BITS:
            raise MaskUnsupported(f"type_mask 0x{type_mask:x}: acceleration-only is not supported")
        if not yaw and not rate:
            raise MaskUnsupported(f"type_mask 0x{type_mask:x} asks for nothing")
    if body and (pos[0] != pos[1] or vel[0] != vel[1]):
        raise MaskUnsupported(f"type_mask 0x{type_mask:x}: body-frame x and y must come together")


def _yaw(msg, type_mask: int, relative: bool, yaw_rad: float) -> tuple[float | None, float | None]:
    yaw = rate = None
    if not type_mask & YAW_BIT:
        _finite("yaw", msg.yaw)
        yaw = msg.yaw + yaw_rad if relative else msg.yaw
    if not type_mask & YAW_RATE_BIT:
        _finite("yaw_rate", msg.yaw_rate)
        if abs(msg.yaw_rate) > YAW_RATE_MAX_RAD_S:
            raise SetpointRefused(f"setpoint refused: |yaw_rate| > {YAW_RATE_MAX_RAD_S} rad/s")
        rate = msg.yaw_rate
    return yaw, rate


def _velocity(msg, given: tuple[bool, ...], body: bool, yaw_rad: float):
    vx, vy, vz = msg.vx, msg.vy, msg.vz
    used = [v for v, g in zip((vx, vy, vz), given) if g]
    _finite("velocity", *used)
    if any(abs(v) > VEL_MAX_M_S for v in used):
        raise SetpointRefused(f"setpoint refused: a velocity above {VEL_MAX_M_S} m/s")
    if body and given[0]:
        vx, vy = _rotate(vx, vy, yaw_rad)
    return tuple(v if g else None for v, g in zip((vx, vy, vz), given))


def local_request(msg, pos_ned_m: Vec3, yaw_rad: float, home_ned_m: Vec3) -> GuidedRequest:
    """Decode SET_POSITION_TARGET_LOCAL_NED against the vehicle's position and heading."""
    frame, mask = msg.coordinate_frame, msg.type_mask
    if frame not in LOCAL_FRAMES:
        raise SetpointRefused(f"setpoint refused: frame {frame} is not a local NED frame")
    body = frame in BODY_FRAMES
    pos_g, vel_g = _given(mask, POS_BITS), _given(mask, VEL_BITS)
    _check_mask(mask, pos_g, vel_g, body)
    x, y, z = msg.x, msg.y, msg.z
    _finite("position", *(v for v, g in zip((x, y, z), pos_g) if g))
    if frame == mavlink.MAV_FRAME_LOCAL_NED:
        pos = (x, y, z + home_ned_m[2])
    else:
        if body and pos_g[0]:
            x, y = _rotate(x, y, yaw_rad)
        pos = (pos_ned_m[0] + x, pos_ned_m[1] + y, pos_ned_m[2] + z)
    yaw, rate = _yaw(msg, mask, frame in BODY_FRAMES, yaw_rad)
    return GuidedRequest(tuple(p if g else None for p, g in zip(pos, pos_g)),  # type: ignore[arg-type]
                         _velocity(msg, vel_g, body, yaw_rad), yaw, rate)


def global_position_ned(frame: int, lat_deg: float, lon_deg: float, alt_m: float,
                        origin: Geo, home: Geo) -> Vec3:
    """NED (m, from the origin) of a global position given in ``frame``."""
    if frame not in GLOBAL_FRAMES:
        raise SetpointRefused(f"refused: frame {frame} is not a global frame")
    _finite("position", lat_deg, lon_deg, alt_m)
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        raise SetpointRefused("refused: latitude/longitude out of range")
    if frame in RELATIVE_FRAMES:
        alt_m += home[2]
    elif frame in TERRAIN_FRAMES:
        alt_m += origin[2]
    return ned_from_geodetic(lat_deg, lon_deg, alt_m, origin)


def global_request(msg, yaw_rad: float, origin: Geo, home: Geo, pos_ned_m: Vec3) -> GuidedRequest:
    """Decode SET_POSITION_TARGET_GLOBAL_INT (lat/lon in degE7)."""
    mask = msg.type_mask
    pos_g, vel_g = _given(mask, POS_BITS), _given(mask, VEL_BITS)
    _check_mask(mask, pos_g, vel_g, False)
    if pos_g[0] != pos_g[1]:
        raise MaskUnsupported(f"type_mask 0x{mask:x}: latitude and longitude must come together")
    lat = msg.lat_int * 1e-7 if pos_g[0] else home[0]
    lon = msg.lon_int * 1e-7 if pos_g[0] else home[1]
    alt = msg.alt if pos_g[2] else 0.0
    ned = global_position_ned(msg.coordinate_frame, lat, lon, alt, origin, home)
    yaw, rate = _yaw(msg, mask, False, yaw_rad)
    return GuidedRequest(tuple(p if g else None for p, g in zip(ned, pos_g)),  # type: ignore[arg-type]
                         _velocity(msg, vel_g, False, yaw_rad), yaw, rate)


def check_distance(req: GuidedRequest, home_ned_m: Vec3, max_dist_m: float) -> None:
    """Refuse a position target farther than ``max_dist_m`` from home (3-D), or more than
    BELOW_GROUND_MAX_M under the (flat) ground at z = 0."""
    pos = req.pos_ned_m
    if all(p is None for p in pos):
        return
    if pos[2] is not None and pos[2] > BELOW_GROUND_MAX_M:
        raise SetpointRefused(f"setpoint refused: {pos[2]:.0f} m below the ground")
    d = math.sqrt(sum((p - h) ** 2 for p, h in zip(pos, home_ned_m) if p is not None))
    if d > max_dist_m:
        raise SetpointRefused(f"setpoint refused: {d:.0f} m from home is beyond {max_dist_m:.0f} m")


ATT_RATE_BITS = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
                 mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
                 mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
UNIT_QUAT_TOL = 1e-3  # |q|^2 within this of 1, as ArduPilot's Quaternion::is_unit_length
THRUST_AS_THRUST = 8  # GUID_OPTIONS bit 3


def attitude_request(msg, speed_up_m_s: float, speed_down_m_s: float,
                     guid_options: int) -> AttitudeRequest:
    """SET_ATTITUDE_TARGET as ArduCopter's ``handle_message_set_attitude_target`` reads it.

    The quaternion (unit length within 1e-3) gives roll, pitch and heading; the body rates go
    all together or not at all, and with the attitude ignored they are flown as rates (roll and
    pitch integrated by the caller, yaw as a rate). One partial mask is read as ArduCopter 4.2
    and older read it: only the yaw rate ignored, beside an attitude (DroneKit's
    ``set_attitude_target`` example), flies the attitude; ArduCopter 4.3 and later hold. The thrust (0..1) is a climb rate, 0.5
    holding the altitude and 1 climbing at WPNAV_SPEED_UP (0 descending at the down speed),
    unless GUID_OPTIONS bit 3 makes it a thrust. A thrust that is ignored, half-given rates
    or a quaternion that is not a rotation raise :class:`MaskUnsupported` (hold); a non-finite
    field :class:`SetpointRefused`.
    """
    mask = msg.type_mask
    rates_given = _given(mask, ATT_RATE_BITS)
    if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
        raise MaskUnsupported("SET_ATTITUDE_TARGET: the thrust is ignored")
    if rates_given == (True, True, False) and not mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
        rates_given = (False, False, False)  # DroneKit's mask 0b100: the attitude alone
    if any(rates_given) and not all(rates_given):
        raise MaskUnsupported("SET_ATTITUDE_TARGET: body rates must be given all together")
    attitude = not mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
    _finite("thrust", msg.thrust)
    rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate) if all(rates_given) else None
    if rates is not None:
        _finite("body rate", *rates)
        if max(abs(r) for r in rates) > YAW_RATE_MAX_RAD_S:
            raise SetpointRefused(f"setpoint refused: body rates beyond {YAW_RATE_MAX_RAD_S:g} rad/s")
    if attitude:
        _finite("attitude", *msg.q)
        if abs(sum(v * v for v in msg.q) - 1.0) > UNIT_QUAT_TOL:
            raise MaskUnsupported("SET_ATTITUDE_TARGET: the quaternion is not of unit length")
        roll, pitch, yaw = euler_from_quat(tuple(msg.q))
    elif rates is None:
        raise MaskUnsupported("SET_ATTITUDE_TARGET: neither an attitude nor body rates")
    else:
        roll = pitch = yaw = None
    t = min(max(msg.thrust, 0.0), 1.0)
    if guid_options & THRUST_AS_THRUST:
        climb, thrust = None, t
    else:
        climb, thrust = (t - 0.5) * 2.0 * (speed_up_m_s if t > 0.5 else speed_down_m_s), None
    return AttitudeRequest(roll, pitch, yaw, None if rates is None else rates[2], climb, thrust,
                           None if attitude or rates is None else rates[:2])
