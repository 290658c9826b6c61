"""Outgoing telemetry: one small encoder per message, one table of default rates, per-peer rates.

Each encoder maps a :class:`View` (the vehicle's Signals plus the autopilot state the
messages need) to pymavlink message objects, or to nothing when it has nothing to say. As a
real autopilot's, the state messages (ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
VFR_HUD) carry what the vehicle believes (its estimate, or the truth when it flies on the
truth), the sensor messages (GPS_RAW_INT, RAW_IMU, SCALED_IMU, SCALED_PRESSURE) the sensors'
samples, and SIMSTATE the truth.
:data:`STREAMS` lists every streamed message with its default rate (simulation Hz) and the
REQUEST_DATA_STREAM group it belongs to. :class:`Telemetry` keeps, per peer, when each
message is next due; SET_MESSAGE_INTERVAL sets a rate that REQUEST_DATA_STREAM (which
MAVProxy repeats every 15 s) does not override.

Units on the wire are MAVLink's: degE7, mm, cm/s, cdeg; everything inside is SI and radians.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20 import development

from mavhexa import __version__
from mavhexa.core.autopilot.battery import BatteryState
from mavhexa.core.autopilot.ekf import NavHealth
from mavhexa.core.autopilot.geofence import ALT_MAX, ALT_MIN, FenceStatus
from mavhexa.core.autopilot.modes import STANDARD_MODE, SUPPORTED
from mavhexa.core.autopilot.rc import CHANNELS, REST_US
from mavhexa.core.frames import geodetic_from_ned
from mavhexa.core.model.motors import DEFAULT_FRAME, frame_motors
from mavhexa.core.vehicle import SensorSample, Signals

Msg = Any
Geo = tuple[float, float, float]

UINT16_MAX = 65535
INT16_MAX = 32767

#: sensors we simulate (SYS_STATUS onboard_control_sensors_*)
SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
           | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
           | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mavlink.MAV_SYS_STATUS_AHRS
           | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_GEOFENCE
           | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
STATE_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                 | mavlink.MAV_SYS_STATUS_AHRS)

#: AUTOPILOT_VERSION capabilities: only what is implemented
CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY)

#: MISSION_CURRENT.mission_mode: in AUTO, or not
MISSION_MODE_ACTIVE, MISSION_MODE_SUSPENDED = 1, 2

G0_M_S2 = 9.80665  # standard gravity: accelerations on the wire are in milli-g
ISA_P0_PA, ISA_T0_K, ISA_LAPSE_K_M, ISA_EXPONENT = 101325.0, 288.15, 0.0065, 5.25588
ISA_ALT_MIN_M, ISA_ALT_MAX_M = -1000.0, 11000.0  # where the troposphere formula holds
#: GPS_RAW_INT's VDOP, in units of the HDOP (SITL's 2.00 and 1.21); the satellites a GPS
#: without a fix reports (as SITL's)
VDOP_PER_HDOP = 2.0 / 1.21
NO_FIX_SATS = 3


@dataclass(frozen=True, slots=True)
class MissionStatus:
    """MISSION_CURRENT's content: the current item, the items (home excluded), MISSION_STATE_*,
    and whether the vehicle is in AUTO."""

    seq: int = 0
    total: int = UINT16_MAX  # MAVLink: UINT16_MAX when there is no mission
    state: int = mavlink.MISSION_STATE_NO_MISSION
    mode: int = MISSION_MODE_SUSPENDED


class View(NamedTuple):
    """What the encoders read: one consistent snapshot, built when something is due (a named
    tuple: immutable, and about four times cheaper to build than a frozen dataclass)."""

    time_s: float
    sig: Signals                 # sig.nav: what the vehicle believes (its estimate, or the truth)
    sensors: SensorSample
    health: NavHealth
    gps_numsats: int
    gps_hdop: float
    sysid: int
    mode: int
    armed: bool
    landed_state: int
    system_status: int
    origin: Geo                 # geodetic of NED (0, 0, 0)
    home_ned_m: tuple[float, float, float]
    home: Geo
    battery: BatteryState
    battery_level: int          # 0 ok, 1 low, 2 critical
    battery_cells: int
    sensors_enabled: int
    sensors_health: int
    omega_max_rad_s: float
    thrust_max_n: float
    mission: MissionStatus = MissionStatus()
    rx_errors: tuple[int, int, int, int, int] = (0, 0, 0, 0, 0)  # SYS_STATUS errors_comm, _count1..4
    rc_us: tuple[int, ...] = REST_US   # RC channels 1..18 (us)
    state_healthy: bool = True         # no NaN-guard trip lately
    home_set: bool = True              # HOME_POSITION is sent once the estimate has a position
    rotors: int = len(frame_motors(*DEFAULT_FRAME))  # the configured frame's rotor count
    fence: FenceStatus | None = None   # None while no fence is enabled


def _ms(v: View) -> int:
    return int(v.time_s * 1000.0) & 0xFFFFFFFF


def _us(v: View) -> int:
    return int(v.time_s * 1e6)


def _e7(deg: float) -> int:
    return int(round(deg * 1e7))


def _cdeg_heading(yaw_rad: float) -> int:
    return int(round(math.degrees(yaw_rad) * 100.0)) % 36000


# --------------------------------------------------------------------------- encoders


def heartbeat(v: View) -> Msg:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED \
        | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if v.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return mavlink.MAVLink_heartbeat_message(mav_type(v.rotors),
                                             mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, v.mode,
                                             v.system_status, 3)


def sys_status(v: View) -> Msg:
    b = v.battery
    return mavlink.MAVLink_sys_status_message(
        SENSORS, v.sensors_enabled, v.sensors_health, 0, int(b.voltage_v * 1000.0),
        int(b.current_a * 100.0), int(round(b.remaining * 100.0)), 0, *v.rx_errors)


def attitude(v: View) -> Msg:
    k = v.sig.nav
    r, p, y = k.euler_rad
    return mavlink.MAVLink_attitude_message(_ms(v), r, p, y, *k.rate_frd_rad_s)


def attitude_quaternion(v: View) -> Msg:
    k = v.sig.nav
    return mavlink.MAVLink_attitude_quaternion_message(_ms(v), *k.quat_frd_to_ned, *k.rate_frd_rad_s,
                                                       (0.0, 0.0, 0.0, 0.0))


def local_position_ned(v: View) -> Msg:
    k = v.sig.nav
    return mavlink.MAVLink_local_position_ned_message(_ms(v), *k.pos_ned_m, *k.vel_ned_m_s)


def global_position_int(v: View) -> Msg:
    k = v.sig.nav
    lat, lon, alt = geodetic_from_ned(k.pos_ned_m, v.origin)
    vn, ve, vd = (int(round(x * 100.0)) for x in k.vel_ned_m_s)
    return mavlink.MAVLink_global_position_int_message(
        _ms(v), _e7(lat), _e7(lon), int(round(alt * 1000.0)),
        int(round((alt - v.home[2]) * 1000.0)), vn, ve, vd, _cdeg_heading(k.euler_rad[2]))


def gps_raw_int(v: View) -> Msg:
    """The GPS's latest sample (with its noise, lag and glitch); with no fix, ArduPilot's
    NO_FIX and the last position."""
    g = v.sensors
    lat, lon, alt = geodetic_from_ned(g.gps_pos_ned_m, v.origin)
    vn, ve = g.gps_vel_ned_m_s[0], g.gps_vel_ned_m_s[1]
    speed = math.hypot(vn, ve)
    cog = _cdeg_heading(math.atan2(ve, vn)) if speed > 0.1 else UINT16_MAX
    fix = mavlink.GPS_FIX_TYPE_3D_FIX if g.gps_fix >= 3 else mavlink.GPS_FIX_TYPE_NO_FIX
    hdop = min(int(round(v.gps_hdop * 100.0)), UINT16_MAX - 1)
    vdop = min(int(round(v.gps_hdop * VDOP_PER_HDOP * 100.0)), UINT16_MAX - 1)
    return mavlink.MAVLink_gps_raw_int_message(
        int(g.gps_time_s * 1e6), fix, _e7(lat), _e7(lon), int(round(alt * 1000.0)), hdop, vdop,
        int(round(speed * 100.0)), cog, v.gps_numsats if g.gps_fix >= 3 else min(v.gps_numsats, NO_FIX_SATS))


def simstate(v: View) -> Msg:
    """The truth, as ArduPilot SITL sends it: attitude (rad) and rates (rad/s), the position
    (degE7); the acceleration is the accelerometer's latest sample (m/s^2, body)."""
    k = v.sig.kin
    lat, lon, _ = geodetic_from_ned(k.pos_ned_m, v.origin)
    acc = v.sensors.accel_frd_m_s2
    return mavlink.MAVLink_simstate_message(*k.euler_rad, *acc, *k.rate_frd_rad_s, _e7(lat), _e7(lon))


def vfr_hud(v: View) -> Msg:
    k, sig = v.sig.nav, v.sig
    air = tuple(a - w for a, w in zip(k.vel_ned_m_s, sig.env.wind_ned_m_s))
    thrust = sig.control.thrust_n if sig.control is not None else 0.0
    throttle = int(round(min(max(thrust / v.thrust_max_n, 0.0), 1.0) * 100.0))
    alt = v.origin[2] - k.pos_ned_m[2]
    heading = int(round(math.degrees(k.euler_rad[2]))) % 360
    return mavlink.MAVLink_vfr_hud_message(math.hypot(*air), math.hypot(k.vel_ned_m_s[0], k.vel_ned_m_s[1]),
                                           heading, throttle, alt, -k.vel_ned_m_s[2])


def rc_channels(v: View) -> Msg:
    """The RC input (no radio: ArduPilot SITL's resting pulses, moved by overrides)."""
    return mavlink.MAVLink_rc_channels_message(_ms(v), CHANNELS, *v.rc_us, 255)


def _imu(v: View) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """The IMU's and the compass's latest samples: specific force (m/s^2), body rates (rad/s),
    the field in the body frame (gauss)."""
    s = v.sensors
    return s.accel_frd_m_s2, s.gyro_frd_rad_s, tuple(m / 1000.0 for m in s.mag_frd_mgauss)


def _milli(values) -> list[int]:
    return [int(round(x * 1000.0)) for x in values]


def raw_imu(v: View) -> Msg:
    """The IMU in mg, mrad/s and mgauss."""
    acc, gyro, mag = _imu(v)
    return mavlink.MAVLink_raw_imu_message(_us(v), *_milli(a / G0_M_S2 for a in acc), *_milli(gyro),
                                           *_milli(mag), 0, 0)


def scaled_imu(v: View) -> Msg:
    """As RAW_IMU (mg, mrad/s, mgauss), with the barometer's temperature (cdegC)."""
    acc, gyro, mag = _imu(v)
    return mavlink.MAVLink_scaled_imu_message(_ms(v), *_milli(a / G0_M_S2 for a in acc), *_milli(gyro),
                                              *_milli(mag), _isa(v)[1])


def highres_imu(v: View) -> Msg:
    """The IMU and barometer in SI (m/s^2, rad/s, gauss, hPa, m, degC): on request."""
    acc, gyro, mag = _imu(v)
    press_hpa, temp_cdeg, alt_m = _isa(v)
    return mavlink.MAVLink_highres_imu_message(_us(v), *acc, *gyro, *mag, press_hpa, 0.0, alt_m,
                                               temp_cdeg / 100.0, 0x1FFF, 0)


def _isa(v: View) -> tuple[float, int, float]:
    """The ISA standard atmosphere at the barometer's altitude above sea level (its
    troposphere formula: held at -1 km and 11 km): pressure (hPa), temperature (cdegC), the
    altitude (m)."""
    alt_m = min(max(v.origin[2] + v.sensors.baro_alt_m, ISA_ALT_MIN_M), ISA_ALT_MAX_M)
    temp_k = ISA_T0_K - ISA_LAPSE_K_M * alt_m
    press_pa = ISA_P0_PA * (temp_k / ISA_T0_K) ** ISA_EXPONENT
    return press_pa / 100.0, int(round((temp_k - 273.15) * 100.0)), alt_m


def scaled_pressure(v: View) -> Msg:
    """The barometer: pressure (hPa) and temperature of the standard atmosphere."""
    press_hpa, temp_cdeg, _ = _isa(v)
    return mavlink.MAVLink_scaled_pressure_message(_ms(v), press_hpa, 0.0, temp_cdeg, 0)


def ekf_status_report(v: View) -> Msg:
    """The estimator's flags and test ratios (velocity, horizontal position, height, compass;
    1 at the gate), as ArduPilot sends them; none after a NaN-guard trip."""
    if not v.state_healthy:
        return mavlink.MAVLink_ekf_status_report_message(0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0)
    vel, pos, hgt, mag = v.health.ratios
    return mavlink.MAVLink_ekf_status_report_message(v.health.flags, vel, pos, hgt, mag, 0.0, 0.0)


def extended_sys_state(v: View) -> Msg:
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, v.landed_state)


def fence_status(v: View) -> Msg | None:
    """While a fence is enabled, as ArduPilot: the latest breach's kind (a ceiling, a floor, or
    a boundary: the circle or a zone) and time; no avoidance, so no mitigation."""
    f = v.fence
    if f is None:
        return None
    kind = (mavlink.FENCE_BREACH_MAXALT if f.kinds & ALT_MAX else mavlink.FENCE_BREACH_MINALT
            if f.kinds & ALT_MIN else mavlink.FENCE_BREACH_BOUNDARY if f.kinds else mavlink.FENCE_BREACH_NONE)
    return mavlink.MAVLink_fence_status_message(int(f.breached), min(f.count, UINT16_MAX), kind,
                                                int(f.time_s * 1000.0) & 0xFFFFFFFF,
                                                mavlink.FENCE_MITIGATE_NONE)


def home_position(v: View) -> Msg | None:
    """Home, once it is set (the estimate has had a position)."""
    if not v.home_set:
        return None
    lat, lon, alt = v.home
    return mavlink.MAVLink_home_position_message(
        _e7(lat), _e7(lon), int(round(alt * 1000.0)), *v.home_ned_m, (1.0, 0.0, 0.0, 0.0),
        0.0, 0.0, 0.0, _us(v))


def battery_status(v: View) -> Msg:
    b = v.battery
    cells = min(v.battery_cells, 10)  # the pack voltage is shared equally among the cells
    per_cell = int(b.voltage_v * 1000.0 / cells)
    voltages = [per_cell] * cells + [UINT16_MAX] * (10 - cells)
    state = (mavlink.MAV_BATTERY_CHARGE_STATE_OK, mavlink.MAV_BATTERY_CHARGE_STATE_LOW,
             mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL)[v.battery_level]
    remaining_s = int(b.remaining_mah / 1000.0 / max(b.current_a, 0.1) * 3600.0)
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, INT16_MAX, voltages,
        int(b.current_a * 100.0), int(b.used_mah), int(b.energy_j / 100.0),
        int(round(b.remaining * 100.0)), remaining_s, state, (0, 0, 0, 0), 0, 0)


def position_target_local_ned(v: View) -> Msg | None:
    sp = v.sig.setpoint
    if sp is None:
        return None
    mask = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
    return mavlink.MAVLink_position_target_local_ned_message(
        _ms(v), mavlink.MAV_FRAME_LOCAL_NED, mask, *sp.pos_ned_m, *sp.vel_ff_ned_m_s, 0.0, 0.0, 0.0,
        sp.yaw_rad, sp.yaw_rate_ff_rad_s)


def nav_controller_output(v: View) -> Msg | None:
    """The attitude set points (deg) and the distance and altitude error to the target."""
    sig = v.sig
    if sig.control is None or sig.setpoint is None:
        return None
    roll, pitch, yaw = sig.control.attitude_sp_rad
    pos, sp = sig.nav.pos_ned_m, sig.setpoint.pos_ned_m
    dn, de = sp[0] - pos[0], sp[1] - pos[1]
    bearing = int(round(math.degrees(math.atan2(de, dn)))) % 360
    return mavlink.MAVLink_nav_controller_output_message(
        math.degrees(roll), math.degrees(pitch), int(round(math.degrees(yaw))) % 360, bearing,
        min(int(math.hypot(dn, de)), 65535), pos[2] - sp[2], 0.0, 0.0)


def servo_output_raw(v: View) -> Msg:
    """Rotor speeds as PWM, 1000 + 1000 w / w_max, in the frame's motor order (motor 1 in
    servo1); the channels beyond the frame's rotors are 0."""
    w = v.sig.kin.omega_rad_s[:v.rotors]
    pwm = [int(round(1000.0 + 1000.0 * min(max(x / v.omega_max_rad_s, 0.0), 1.0))) for x in w]
    pwm = (pwm + [0] * 8)[:8]
    return mavlink.MAVLink_servo_output_raw_message(_us(v) & 0xFFFFFFFF, 0, *pwm)


#: controller signals, in DEBUG_FLOAT_ARRAY order; NAMED_VALUE_FLOAT uses the names
CONTROL_SIGNALS: tuple[str, ...] = (
    "S_x", "S_y", "S_z", "S_roll", "S_pitch", "S_yaw",
    "U_x", "U_y", "U_z", "U_p", "U_q", "U_r",
    "dhat_ax", "dhat_ay", "dhat_az", "dhat_p", "dhat_q", "dhat_r",
    "d_ax", "d_ay", "d_az", "d_p", "d_q", "d_r")


def control_values(sig: Signals) -> tuple[float, ...] | None:
    """The CONTROL_SIGNALS of the latest step (None while the motors are off)."""
    c = sig.control
    if c is None:
        return None
    return (*c.surfaces, *c.u_thrust_ned_m_s2, *c.u_ang_rad_s2, *c.dist_acc_est_ned_m_s2,
            *c.dist_ang_est_rad_s2, *sig.truth.acc_ned_m_s2, *sig.truth.ang_rad_s2)


def named_value_float(v: View) -> list[Msg] | None:
    values = control_values(v.sig)
    if values is None:
        return None
    t = _ms(v)
    return [mavlink.MAVLink_named_value_float_message(t, n.encode(), x)
            for n, x in zip(CONTROL_SIGNALS, values)]


def debug_float_array(v: View) -> Msg | None:
    values = control_values(v.sig)
    if values is None:
        return None
    data = list(values) + [0.0] * (58 - len(values))
    return mavlink.MAVLink_debug_float_array_message(_us(v), b"mavhexa", 1, data)


def current_mode(v: View) -> Msg:
    return development.MAVLink_current_mode_message(STANDARD_MODE.get(v.mode, 0), v.mode, v.mode)


def available_modes(v: View) -> list[Msg]:
    n = len(SUPPORTED)
    return [development.MAVLink_available_modes_message(n, i, STANDARD_MODE.get(m, 0), int(m), 0,
                                                        m.name.encode())
            for i, m in enumerate(SUPPORTED, 1)]


def mission_current_message(m: MissionStatus) -> Msg:
    """MISSION_CURRENT (streamed, and broadcast at once when the current item changes)."""
    return mavlink.MAVLink_mission_current_message(m.seq, m.total, m.state, m.mode)


def mission_current(v: View) -> Msg:
    return mission_current_message(v.mission)


#: the ArduCopter release whose behaviour the vehicle follows: AUTOPILOT_VERSION reports it, so
#: that clients gating features on the ArduPilot version judge the vehicle right
ARDUCOPTER_VERSION = (4, 6, 0)


#: HEARTBEAT type by rotor count, as ArduPilot reports its frame
MAV_TYPES = {4: mavlink.MAV_TYPE_QUADROTOR, 6: mavlink.MAV_TYPE_HEXAROTOR, 8: mavlink.MAV_TYPE_OCTOROTOR}


def mav_type(rotors: int) -> int:
    """The HEARTBEAT type of a frame with ``rotors`` rotors (MAV_TYPE_GENERIC if none fits)."""
    return MAV_TYPES.get(rotors, mavlink.MAV_TYPE_GENERIC)


def banner(frame: str) -> tuple[str, ...]:
    """The boot texts (ArduPilot's banner): the firmware line, then the frame ("HEXA/PLUS",
    :func:`mavhexa.core.model.motors.frame_name`)."""
    return (f"ArduCopter V{'.'.join(map(str, ARDUCOPTER_VERSION))} (mavhexa {__version__})",
            f"Frame: {frame}")


def autopilot_version(v: View) -> Msg:
    """ArduCopter's version (type OFFICIAL) in ``flight_sw_version``; mavhexa's own version, as
    text, in ``flight_custom_version`` (where ArduPilot puts 8 characters of its git hash)."""
    major, minor, patch = ARDUCOPTER_VERSION
    version = (major << 24) | (minor << 16) | (patch << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
    custom = list(__version__.encode()[:8].ljust(8, b"\0"))
    uid = 0x6D61766865780000 | v.sysid
    return mavlink.MAVLink_autopilot_version_message(CAPABILITIES, version, 0, 0, 0, custom,
                                                     [0] * 8, [0] * 8, 0, 0, uid)


# --------------------------------------------------------------------------- the rate table


@dataclass(frozen=True)
class Stream:
    """One outgoing message: its encoder, default rate (Hz, 0 = on request only), data stream."""

    msg_id: int
    encode: Callable[[View], Msg | list[Msg] | None]
    rate_hz: float
    group: int | None  # MAV_DATA_STREAM_* it belongs to, None: not controlled by REQUEST_DATA_STREAM


DS = mavlink
STREAMS: tuple[Stream, ...] = (
    Stream(mavlink.MAVLINK_MSG_ID_HEARTBEAT, heartbeat, 1.0, None),
    Stream(mavlink.MAVLINK_MSG_ID_SYS_STATUS, sys_status, 1.0, DS.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream(mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, gps_raw_int, 2.0, DS.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream(mavlink.MAVLINK_MSG_ID_ATTITUDE, attitude, 15.0, DS.MAV_DATA_STREAM_EXTRA1),
    Stream(mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, attitude_quaternion, 5.0, DS.MAV_DATA_STREAM_EXTRA1),
    Stream(mavlink.MAVLINK_MSG_ID_SIMSTATE, simstate, 4.0, DS.MAV_DATA_STREAM_EXTRA1),
    Stream(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, local_position_ned, 10.0, DS.MAV_DATA_STREAM_POSITION),
    Stream(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, global_position_int, 5.0, DS.MAV_DATA_STREAM_POSITION),
    Stream(mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, servo_output_raw, 2.0, DS.MAV_DATA_STREAM_RC_CHANNELS),
    Stream(mavlink.MAVLINK_MSG_ID_RC_CHANNELS, rc_channels, 2.0, DS.MAV_DATA_STREAM_RC_CHANNELS),
    Stream(mavlink.MAVLINK_MSG_ID_RAW_IMU, raw_imu, 2.0, DS.MAV_DATA_STREAM_RAW_SENSORS),
    Stream(mavlink.MAVLINK_MSG_ID_SCALED_IMU, scaled_imu, 2.0, DS.MAV_DATA_STREAM_RAW_SENSORS),
    Stream(mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, highres_imu, 0.0, None),
    Stream(mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE, scaled_pressure, 2.0, DS.MAV_DATA_STREAM_RAW_SENSORS),
    Stream(mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT, ekf_status_report, 1.0, DS.MAV_DATA_STREAM_EXTRA3),
    Stream(mavlink.MAVLINK_MSG_ID_VFR_HUD, vfr_hud, 4.0, DS.MAV_DATA_STREAM_EXTRA2),
    Stream(mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, position_target_local_ned, 4.0,
           DS.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream(mavlink.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, nav_controller_output, 10.0,
           DS.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream(mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, battery_status, 1.0, DS.MAV_DATA_STREAM_EXTRA3),
    Stream(mavlink.MAVLINK_MSG_ID_FENCE_STATUS, fence_status, 1.0, DS.MAV_DATA_STREAM_EXTRA3),
    Stream(mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, extended_sys_state, 1.0,
           DS.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream(mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, mission_current, 1.0, DS.MAV_DATA_STREAM_EXTENDED_STATUS),
    Stream(mavlink.MAVLINK_MSG_ID_HOME_POSITION, home_position, 0.5, None),
    Stream(mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, named_value_float, 2.0, DS.MAV_DATA_STREAM_RAW_CONTROLLER),
    Stream(mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY, debug_float_array, 10.0, DS.MAV_DATA_STREAM_RAW_CONTROLLER),
    Stream(development.MAVLINK_MSG_ID_CURRENT_MODE, current_mode, 0.5, None),
    Stream(development.MAVLINK_MSG_ID_AVAILABLE_MODES, available_modes, 0.0, None),
    Stream(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, autopilot_version, 0.0, None),
)
BY_ID = {s.msg_id: s for s in STREAMS}


def as_list(result: Msg | list[Msg] | None) -> list[Msg]:
    if result is None:
        return []
    return result if isinstance(result, list) else [result]


class _Entry:
    __slots__ = ("interval_s", "next_s", "explicit")

    def __init__(self, interval_s: float, next_s: float) -> None:
        self.interval_s, self.next_s, self.explicit = interval_s, next_s, False


#: the fastest any one message goes to one peer (Hz): SET_MESSAGE_INTERVAL and
#: REQUEST_DATA_STREAM asking for more get this, so a peer cannot make the vehicle spend its
#: ticks encoding (at most len(STREAMS) * RATE_MAX_HZ messages/s to a peer)
RATE_MAX_HZ = 100.0


class Telemetry:
    """Per-peer schedules over STREAMS. ``due(now)`` says what to send to whom."""

    def __init__(self, streams: Sequence[Stream] = STREAMS, phase_s: float = 0.0) -> None:
        self.streams = {s.msg_id: s for s in streams}
        self.phase_s = phase_s  # a peer's streams start this long after it is added (or a restart)
        self._peers: dict[Any, dict[int, _Entry]] = {}
        self._soonest: dict[Any, float] = {}  # per peer: when its next message is due
        self._next_s = math.inf  # at most the soonest of them: before it, ``due`` has nothing to do

    def _soon(self, peer: Any, at_s: float) -> None:
        """Something for ``peer`` may be due at ``at_s``."""
        self._soonest[peer] = min(self._soonest[peer], at_s)
        self._next_s = min(self._next_s, at_s)

    def add_peer(self, peer: Any, now_s: float) -> None:
        if peer in self._peers:
            return
        start = now_s + self.phase_s
        self._peers[peer] = {s.msg_id: _Entry(1.0 / s.rate_hz if s.rate_hz > 0 else 0.0, start)
                             for s in self.streams.values()}
        self._soonest[peer] = start
        self._next_s = min(self._next_s, start)

    def remove_peer(self, peer: Any) -> None:
        self._peers.pop(peer, None)
        self._soonest.pop(peer, None)

    def __contains__(self, peer: Any) -> bool:
        return peer in self._peers

    def set_interval(self, peer: Any, msg_id: int, interval_s: float | None, now_s: float) -> bool:
        """Rate of ``msg_id`` to ``peer``: seconds (at least 1/RATE_MAX_HZ), 0 off, None the
        default. False if unknown."""
        stream = self.streams.get(msg_id)
        entries = self._peers.get(peer)
        if stream is None or entries is None:
            return False
        e = entries[msg_id]
        if interval_s is None:
            e.interval_s = 1.0 / stream.rate_hz if stream.rate_hz > 0 else 0.0
            e.explicit = False
        else:
            e.interval_s, e.explicit = (max(interval_s, 1.0 / RATE_MAX_HZ) if interval_s > 0.0
                                        else 0.0), True
        e.next_s = now_s
        self._soon(peer, now_s)
        return True

    def expedite(self, msg_id: int, now_s: float) -> None:
        """Send ``msg_id`` to every peer at the next tick (a change worth announcing)."""
        for peer, entries in self._peers.items():
            e = entries.get(msg_id)
            if e is not None and e.interval_s > 0.0:
                e.next_s = now_s
                self._soon(peer, now_s)

    def restart(self, now_s: float) -> None:
        """Time went back (a reset): everything is due from ``now_s`` (+ the phase) again, rates
        kept."""
        start = now_s + self.phase_s
        for peer, entries in self._peers.items():
            for e in entries.values():
                e.next_s = start
            self._soonest[peer] = start
        self._next_s = start

    def interval_s(self, peer: Any, msg_id: int) -> float | None:
        entries = self._peers.get(peer)
        if entries is None or msg_id not in entries:
            return None
        return entries[msg_id].interval_s

    def request_stream(self, peer: Any, group: int, rate_hz: float, start: bool, now_s: float) -> None:
        """REQUEST_DATA_STREAM: set a group's rate (ALL: every group); explicit rates stay."""
        entries = self._peers.get(peer)
        if entries is None:
            return
        interval = 1.0 / min(rate_hz, RATE_MAX_HZ) if start and rate_hz > 0 else 0.0
        for msg_id, e in entries.items():
            g = self.streams[msg_id].group
            if g is None or e.explicit or (group != mavlink.MAV_DATA_STREAM_ALL and g != group):
                continue
            e.interval_s, e.next_s = interval, now_s
        self._soonest[peer] = now_s
        self._next_s = min(self._next_s, now_s)

    def due(self, now_s: float) -> list[tuple[Any, list[int]]]:
        """The (peer, message ids) due at ``now_s``; advances the schedules."""
        out: list[tuple[Any, list[int]]] = []
        eps = 1e-9
        if now_s + eps < self._next_s:
            return out
        for peer, entries in self._peers.items():
            if now_s + eps < self._soonest[peer]:
                continue
            ids = []
            soonest = math.inf
            for msg_id, e in entries.items():
                if e.interval_s <= 0.0:
                    continue
                if now_s + eps >= e.next_s:
                    ids.append(msg_id)
                    e.next_s += e.interval_s
                    if e.next_s <= now_s:
                        e.next_s = now_s + e.interval_s
                soonest = min(soonest, e.next_s)
            self._soonest[peer] = soonest
            if ids:
                out.append((peer, ids))
        self._next_s = min(self._soonest.values(), default=math.inf)
        return out

    def encode(self, msg_id: int, view: View) -> list[Msg]:
        """The message(s) ``msg_id`` of ``view`` (for REQUEST_MESSAGE); [] if unknown or silent."""
        stream = self.streams.get(msg_id)
        return [] if stream is None else as_list(stream.encode(view))
