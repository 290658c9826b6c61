"""Frames and attitude: NED world, FRD body, Euler angles (ZYX), quaternions, geodetic.

Conventions used throughout mavhexa:

- world frame NED (x north, y east, z down); body frame FRD (x forward, y right, z down);
- Euler angles (roll, pitch, yaw) in rad, ZYX order: C_b^n = Rz(yaw) Ry(pitch) Rx(roll);
- quaternions (w, x, y, z), Hamilton product, rotating body vectors into NED;
- ``S(roll, pitch)`` maps body rates to Euler-angle rates: d(euler)/dt = S @ rate_frd.

Scalar ``math`` on tuples: these run every tick and numpy's per-call overhead dominates at 3x3.
"""

from __future__ import annotations

import math

from mavhexa.core.flight.plant import quat_from_euler  # noqa: F401  (one definition, the core's)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def dcm_from_euler(roll: float, pitch: float, yaw: float) -> Mat3:
    """C_b^n, body FRD -> NED, from ZYX Euler angles (rad): the paper's matrix."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return ((cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy),
            (cp * sy, cr * cy + sr * sp * sy, cr * sp * sy - sr * cy),
            (-sp, sr * cp, cr * cp))


def euler_rate_matrix(roll: float, pitch: float) -> Mat3:
    """S: d(roll, pitch, yaw)/dt = S @ (p, q, r); singular at pitch = +-pi/2."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    return ((1.0, sr * tp, cr * tp),
            (0.0, cr, -sr),
            (0.0, sr / cp, cr / cp))


def euler_rates_from_body(roll: float, pitch: float, rate_frd: Vec3) -> Vec3:
    """S @ rate_frd without building S (rad/s)."""
    p, q, r = rate_frd
    cr, sr = math.cos(roll), math.sin(roll)
    cp, tp = math.cos(pitch), math.tan(pitch)
    return (p + (sr * q + cr * r) * tp, cr * q - sr * r, (sr * q + cr * r) / cp)


def body_rates_from_euler(roll: float, pitch: float, euler_rate: Vec3) -> Vec3:
    """S^-1 @ euler_rate (rad/s): the body rates that produce the given Euler rates."""
    dr, dp, dy = euler_rate
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    return (dr - sp * dy, cr * dp + sr * cp * dy, -sr * dp + cr * cp * dy)


def euler_from_quat(q: Quat) -> Vec3:
    """ZYX Euler angles (rad) of a unit quaternion; pitch clamped at +-pi/2."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = 2.0 * (w * y - z * x)
    pitch = math.asin(-1.0 if sp < -1.0 else 1.0 if sp > 1.0 else sp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def dcm_from_quat(q: Quat) -> Mat3:
    """C_b^n of a unit quaternion."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def quat_multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product a * b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def mat_vec(m: Mat3, v: Vec3) -> Vec3:
    """m @ v."""
    return (m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2])


def mat_t_vec(m: Mat3, v: Vec3) -> Vec3:
    """m.T @ v (for a rotation: the inverse rotation)."""
    return (m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
            m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
            m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2])


def ned_from_geodetic(lat_deg: float, lon_deg: float, alt_m: float,
                      home: tuple[float, float, float]) -> Vec3:
    """Local NED (m) of a point relative to home (lat_deg, lon_deg, alt_m); flat-earth tangent."""
    lat0, lon0, alt0 = home
    north = math.radians(lat_deg - lat0) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return (north, east, alt0 - alt_m)


def geodetic_from_ned(pos_ned_m: Vec3, home: tuple[float, float, float]) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of a local NED point relative to home; flat-earth tangent."""
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(pos_ned_m[0] / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(pos_ned_m[1] / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return (lat, lon, alt0 - pos_ned_m[2])
