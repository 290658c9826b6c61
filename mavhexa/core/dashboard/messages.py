"""The dashboard's JSON messages (the websocket frames it sends; coordinate frames are mavhexa.core.frames).

Pure functions from :class:`~mavhexa.core.vehicle.Signals` and the simulator's status to plain
dicts, and one encoder. Keys carry frame and unit (``pos_ned_m``, ``u_ang_rad_s2``);
angles are radians; vectors are lists in the order their name says (NED: north, east,
down; FRD: forward, right, down; Euler: roll, pitch, yaw). A value that does not exist
yet (no control output while disarmed) is ``null``. docs/dashboard.md is the schema.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from mavhexa.core.dashboard.simulator import STATUS_KEYS
from mavhexa.core.vehicle import Signals

PROTOCOL_VERSION = 1
DIGITS = 6  # decimals kept in frame floats: 1 um, 1 urad, well below anything plotted
MAP_DIGITS = 2  # decimals kept in fleet positions: 1 cm, a fraction of a pixel on the map


def _vec(values: Iterable[float]) -> list[float]:
    return [round(v, DIGITS) for v in values]


def _field(record: Any, attr: str) -> list[float] | None:
    """A vector attribute of ``record`` rounded, or None when there is no record."""
    return None if record is None else _vec(getattr(record, attr))


def build_frame(sig: Signals, status: Mapping[str, Any], seq: int, frame_rate_hz: float) -> dict:
    """One telemetry frame: the latest Signals plus the simulator's status.

    ``seq`` counts frames built since the dashboard started (a gap in it at the client is a
    dropped frame); ``frame_rate_hz`` is the decimated rate in force (simulation time).
    """
    kin, ref, out, sp, env, truth = sig.kin, sig.ref, sig.control, sig.setpoint, sig.env, sig.truth
    surfaces = out.surfaces if out is not None else None
    frame = {
        "type": "frame",
        "seq": seq,
        "time_s": round(sig.time_s, DIGITS),
        "frame_rate_hz": frame_rate_hz,
        "pos_ned_m": _vec(kin.pos_ned_m),
        "pos_ref_ned_m": _vec(ref.pos_ned_m),
        "pos_sp_ned_m": _field(sp, "pos_ned_m"),
        "vel_ned_m_s": _vec(kin.vel_ned_m_s),
        "vel_ref_ned_m_s": _vec(ref.vel_ned_m_s),
        "att_rad": _vec(kin.euler_rad),
        "att_sp_rad": _field(out, "attitude_sp_rad"),
        "yaw_sp_rad": round(sp.yaw_rad, DIGITS) if sp is not None else None,
        "rate_frd_rad_s": _vec(kin.rate_frd_rad_s),
        "euler_rate_rad_s": _vec(kin.euler_rate_rad_s),
        "euler_rate_sp_rad_s": _field(out, "attitude_sp_rate_rad_s"),
        "thrust_n": round(out.thrust_n, DIGITS) if out is not None else None,
        "moment_frd_nm": _field(out, "moment_frd_nm"),
        "u_thrust_ned_m_s2": _field(out, "u_thrust_ned_m_s2"),
        "u_ang_rad_s2": _field(out, "u_ang_rad_s2"),
        "surface_pos_m_s": None if surfaces is None else _vec(surfaces[:3]),
        "surface_att_rad_s": None if surfaces is None else _vec(surfaces[3:]),
        "omega_rad_s": _vec(kin.omega_rad_s),
        "omega_cmd_rad_s": _vec(sig.omega_cmd_rad_s),
        "failed_rotors": sorted(sig.failed_rotors),
        "mixer_saturated": bool(sig.mix is not None and sig.mix.saturated),
        "on_ground": sig.on_ground,
        "wind_ned_m_s": _vec(env.wind_ned_m_s),
        "dist_force_ned_n": _vec(env.force_ned_n),
        "dist_moment_ned_nm": _vec(env.moment_ned_nm),
        "dist_acc_ned_m_s2": _vec(truth.acc_ned_m_s2),
        "dist_ang_rad_s2": _vec(truth.ang_rad_s2),
        "dist_acc_est_ned_m_s2": _field(out, "dist_acc_est_ned_m_s2"),
        "dist_ang_est_rad_s2": _field(out, "dist_ang_est_rad_s2"),
        "nan_rejects": sig.nan_rejects,
        "pos_est_ned_m": _vec(sig.nav.pos_ned_m),
        "vel_est_ned_m_s": _vec(sig.nav.vel_ned_m_s),
        "att_est_rad": _vec(sig.nav.euler_rad),
    }
    frame.update(status_fields(status))
    return frame


def status_fields(status: Mapping[str, Any]) -> dict:
    """The simulator status keys (:data:`STATUS_KEYS`), in order; a missing one is ``null``."""
    return {key: status.get(key) for key in STATUS_KEYS}


def status_message(status: Mapping[str, Any]) -> dict:
    """A status-only message, sent while no frames flow (paused, or before the first tick)."""
    return {"type": "status", **status_fields(status)}


def hello_message(frame_rate_hz: float, max_message_bytes: int, rotor_count: int) -> dict:
    """The first message on every connection: what this server speaks."""
    return {"type": "hello", "protocol": PROTOCOL_VERSION, "frame_rate_hz": frame_rate_hz,
            "max_message_bytes": max_message_bytes, "rotor_count": rotor_count}


def fleet_message(time_s: float, sysids: Sequence[int],
                  positions_ned_m: Sequence[Sequence[float]]) -> dict:
    """Every vehicle's position for the map: ``pos_ned_m[i]`` (m, NED, relative to the first
    vehicle's origin, to 1 cm) is vehicle ``sysids[i]``'s, at simulation time ``time_s``."""
    return {"type": "fleet", "time_s": round(time_s, DIGITS), "sysids": list(sysids),
            "pos_ned_m": [[round(v, MAP_DIGITS) for v in pos] for pos in positions_ned_m]}


def param_message(name: str, value: float) -> dict:
    """A parameter's new value, from any source (dashboard, MAVLink, reload)."""
    return {"type": "param", "name": name, "value": value}


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    return value


def encode(message: Mapping[str, Any]) -> str:
    """Compact JSON text; NaN and infinities (not JSON) become ``null``."""
    try:
        return json.dumps(message, separators=(",", ":"), allow_nan=False)
    except ValueError:  # rare: only a non-finite value gets here
        return json.dumps(_finite_or_none(dict(message)), separators=(",", ":"))
