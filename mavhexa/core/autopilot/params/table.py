"""The definition table: every MAVLink parameter (at most 16 characters) is one scalar field of
the :class:`~mavhexa.core.autopilot.params.tree.Tree`, or one component of a vector field, found by its
dotted path; :class:`ParamRegistry` gets and (validated) sets them by name.

Ranges, units and documentation come from the fields' :func:`~mavhexa.core.params.spec` metadata; a
``scale`` converts SI field values into ArduPilot's units where a parameter shares an ArduPilot
name (RTL_ALT in cm, LAND_SPEED in cm/s) and angles into degrees. A string choice field is an
integer parameter indexing its choices. A parameter that ArduCopter keeps as an integer is INT32
on the wire here too, whatever the field (RTL_ALT, LAND_SPEED, DISARM_DELAY, BATT_CAPACITY,
BATT_LOW_TIMER): clients such as MAVSDK read those with integer calls.

A change is validated twice (the parameter's range here, then the dataclass itself) and refused
with a :class:`ParamError` whose message names the parameter; the tree is never left half-changed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.params.tree import Tree
from mavhexa.core.params import ACCEL_BIAS_MAX_M_S2, FORCE_LIMIT_N, MOMENT_LIMIT_NM, ConfigError

NAME_MAX = 16
DEG = 180.0 / math.pi


class ParamError(ValueError):
    """A parameter change was refused; the message says why (for a STATUSTEXT)."""


# --------------------------------------------------------------------------- definitions


@dataclass(frozen=True)
class ParamDef:
    """One MAVLink parameter: its field, and how its value maps onto the wire."""

    name: str
    path: tuple[str, ...]        # attribute names from the Tree
    item: int | None             # index into a vector field, or None
    field: dataclasses.Field
    scale: float                 # wire value = field value * scale
    unit: str
    lo: float | None             # wire units
    hi: float | None
    choices: tuple[str, ...] | None
    integer: bool                # INT32 on the wire (whole wire values only)
    doc: str
    reboot: bool = False         # stored at once, applied at the next reboot (RebootRequired)
    codes: tuple[int, ...] | None = None  # the wire value of each choice (default: its index)

    @property
    def mav_type(self) -> int:
        return mavlink.MAV_PARAM_TYPE_INT32 if self.integer else mavlink.MAV_PARAM_TYPE_REAL32

    def code(self, index: int) -> int:
        """The wire value of choice ``index``."""
        return index if self.codes is None else self.codes[index]

    def allowed(self) -> str:
        if self.choices:
            return ", ".join(f"{self.code(i)} {c}" for i, c in enumerate(self.choices))
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"[{lo}, {hi}] {self.unit}".strip()


def _walk(tree: Tree, path: tuple[str, ...]) -> Any:
    obj: Any = tree
    for name in path:
        obj = getattr(obj, name)
    return obj


def define(name: str, dotted: str, scale: float = 1.0, unit: str | None = None,
           lo: float | None = None, hi: float | None = None, doc: str = "",
           reboot: bool = False, wire_int: bool = False,
           codes: tuple[int, ...] | None = None) -> ParamDef:
    """A ParamDef for the field at ``dotted`` ("config.smc.x.lam", "config.environment.force_ned_n[1]");
    ``reboot``: the value is stored at once and applied at the next reboot; ``wire_int``: an
    INT32 parameter (whole wire units) over a float field, as ArduCopter types it; ``codes``:
    a choice field's wire values (ArduPilot's numbers), one per choice."""
    if len(name) > NAME_MAX:
        raise ValueError(f"parameter name {name!r} is longer than {NAME_MAX}")
    item = None
    if dotted.endswith("]"):
        dotted, _, index = dotted[:-1].partition("[")
        item = int(index)
    path = tuple(dotted.split("."))
    parent = _walk(Tree(), path[:-1])
    f = {x.name: x for x in dataclasses.fields(parent)}[path[-1]]
    md = f.metadata
    choices = md.get("choices")
    integer = wire_int or bool(choices) or (isinstance(f.default, int) and not isinstance(f.default, bool))
    if lo is None and md.get("lo") is not None:
        lo = md["lo"] * scale
    if hi is None and md.get("hi") is not None:
        hi = md["hi"] * scale
    if choices:
        lo, hi = (0, len(choices) - 1) if codes is None else (min(codes), max(codes))
    return ParamDef(name, path, item, f, scale, md.get("unit", "") if unit is None else unit,
                    lo, hi, choices, integer, doc or md.get("doc", ""), reboot, codes)


def _definitions() -> tuple[ParamDef, ...]:
    d: list[ParamDef] = []
    af = "config.airframe."
    for name, key in (("SIM_MASS", "mass_kg"), ("SIM_GRAVITY", "gravity_m_s2"), ("SIM_ARM", "arm_m"),
                      ("SIM_IXX", "ixx_kg_m2"), ("SIM_IYY", "iyy_kg_m2"), ("SIM_IZZ", "izz_kg_m2"),
                      ("SIM_BLADE_R", "blade_radius_m"), ("SIM_DISC_AREA", "disc_area_m2"),
                      ("SIM_DRAG", "drag_n_s_m"), ("SIM_ROT_DAMP", "damping_nm_s_rad"),
                      ("SIM_CT", "thrust_coeff"), ("SIM_CQ", "torque_coeff"),
                      ("SIM_RHO", "air_density_kg_m3")):
        d.append(define(name, af + key))
    d += [define("FRAME_CLASS", af + "frame_class", reboot=True),
          define("FRAME_TYPE", af + "frame_type", reboot=True)]
    for name, key in (("SIM_MOT_J", "inertia_kg_m2"), ("SIM_MOT_TAU", "time_constant_s"),
                      ("SIM_MOT_WMAX", "omega_max_rad_s"), ("SIM_MOT_WMIN", "omega_min_rad_s")):
        d.append(define(name, "config.rotor." + key))
    smc_doc = {"lam": "sliding surface slope lambda", "k": "reaching gain k",
               "phi": "boundary layer width Phi", "law": "law: 0 first-order SMC, 1 super-twisting",
               "k1": "super-twisting sqrt gain k1", "k2": "super-twisting integral gain k2"}
    for axis in ("x", "y", "z", "roll", "pitch", "yaw"):
        for gain in ("lam", "k", "phi", "law", "k1", "k2"):
            d.append(define(f"SMC_{axis.upper()}_{gain.upper()}", f"config.smc.{axis}.{gain}",
                            doc=f"SMC {axis} axis: {smc_doc[gain]}"))
    d.append(define("SMC_SWITCH", "config.smc.switching"))
    d.append(define("SMC_FF", "config.smc.feedforward"))
    d.append(define("SMC_OBS_LIN", "config.smc.observer_lin_1_s"))
    d.append(define("SMC_OBS_ANG", "config.smc.observer_ang_1_s"))
    for prefix, stage in (("PSC_POSXY", "pos_xy"), ("PSC_VELXY", "vel_xy"), ("PSC_POSZ", "pos_z"),
                          ("PSC_VELZ", "vel_z"), ("ATC_ANG_RP", "angle_rp"),
                          ("ATC_ANG_YAW", "angle_yaw"), ("ATC_RAT_RP", "rate_rp"),
                          ("ATC_RAT_YAW", "rate_yaw")):
        for gain in ("p", "i", "d", "imax"):
            d.append(define(f"{prefix}_{gain.upper()}", f"config.pid.{stage}.{gain}",
                            doc=f"PID baseline, {stage.replace('_', ' ')} stage: "
                                + ("integrator limit" if gain == "imax" else f"{gain.upper()} gain")))
    g = "config.guidance."
    d += [define("GDN_TILT_MAX", g + "tilt_max_rad", DEG, "deg"),
          define("GDN_SPD_XY", g + "speed_xy_max_m_s"), define("GDN_SPD_UP", g + "speed_up_max_m_s"),
          define("GDN_SPD_DN", g + "speed_down_max_m_s"), define("GDN_ACC_XY", g + "accel_xy_max_m_s2"),
          define("GDN_ACC_Z", g + "accel_z_max_m_s2"),
          define("GDN_YAW_RATE", g + "yaw_rate_max_rad_s", DEG, "deg/s"),
          define("GDN_YAW_ACC", g + "yaw_accel_max_rad_s2", DEG, "deg/s^2"),
          define("GDN_POS_GAIN", g + "pos_gain_1_s"), define("GDN_YAW_GAIN", g + "yaw_gain_1_s"),
          define("GDN_ATT_FILT", g + "attitude_filter_rad_s")]
    e = "config.environment."
    d += [define("SIM_WIND_SPD", e + "wind_speed_m_s"),
          define("SIM_WIND_DIR", e + "wind_from_rad", DEG, "deg", doc="direction the wind blows from"),
          define("SIM_WIND_UP", e + "wind_up_m_s"),
          define("SIM_WIND_TURB", e + "turbulence_w20_m_s", doc="Dryden W20; 0 = no turbulence"),
          define("SIM_TURB_VMIN", e + "turbulence_min_airspeed_m_s")]
    # the limits are EnvironmentParams' own vector3 checks
    for i, axis in enumerate("NED"):
        d.append(define(f"SIM_DIST_F{axis}", f"{e}force_ned_n[{i}]", unit="N", lo=-FORCE_LIMIT_N,
                        hi=FORCE_LIMIT_N, doc=f"constant disturbance force, {axis} component"))
    for i, axis in enumerate("NED"):
        d.append(define(f"SIM_DIST_M{axis}", f"{e}moment_ned_nm[{i}]", unit="N m", lo=-MOMENT_LIMIT_NM,
                        hi=MOMENT_LIMIT_NM, doc=f"constant disturbance moment about the {axis} axis"))
    d += _sensor_definitions()
    s = "settings."
    d += [define("FS_EKF_ACTION", s + "ekf.action"), define("FS_EKF_THRESH", s + "ekf.thresh"),
          define("SIM_ENGINE_FAIL", s + "faults.engine_fail_mask"),
          define("SIM_FAIL_REALLOC", s + "faults.fail_reallocate"),
          define("RTL_ALT", s + "nav.rtl_alt_m", 100.0, "cm", wire_int=True),
          define("LAND_SPEED", s + "nav.land_speed_m_s", 100.0, "cm/s", wire_int=True),
          define("DISARM_DELAY", s + "nav.disarm_delay_s", wire_int=True),
          define("ARMING_CHECK", s + "nav.arming_check"),
          define("GUID_DIST_MAX", s + "nav.max_dist_m"),
          define("RC_OVERRIDE_TIME", s + "nav.stick_timeout_s"),
          define("WP_YAW_BEHAVIOR", s + "nav.wp_yaw_behavior"),
          define("GUID_OPTIONS", s + "nav.guid_options"),
          define("CIRCLE_RADIUS", s + "nav.circle_radius_m", 100.0, "cm"),
          define("CIRCLE_RATE", s + "nav.circle_rate_rad_s", DEG, "deg/s"),
          define("FS_GCS_ENABLE", s + "failsafe.gcs_enable"),
          define("FS_GCS_TIMEOUT", s + "failsafe.gcs_timeout_s"),
          define("SYSID_MYGCS", s + "failsafe.gcs_sysid"),
          define("RALLY_LIMIT_KM", s + "nav.rally_limit_km"),
          define("RALLY_INCL_HOME", s + "nav.rally_incl_home"),
          define("FENCE_ENABLE", s + "failsafe.fence_enable"),
          define("FENCE_TYPE", s + "failsafe.fence_type"),
          define("FENCE_ALT_MAX", s + "failsafe.fence_alt_max_m"),
          define("FENCE_ALT_MIN", s + "failsafe.fence_alt_min_m"),
          define("FENCE_RADIUS", s + "failsafe.fence_radius_m"),
          define("FENCE_MARGIN", s + "failsafe.fence_margin_m"),
          define("FENCE_ACTION", s + "failsafe.fence_action"),
          define("FENCE_OPTIONS", s + "failsafe.fence_options")]
    b = s + "battery."
    d += [define("BATT_CAPACITY", b + "capacity_mah", wire_int=True), define("BATT_LOW_VOLT", b + "low_volt"),
          define("BATT_LOW_MAH", b + "low_mah"), define("BATT_CRT_VOLT", b + "crit_volt"),
          define("BATT_CRT_MAH", b + "crit_mah"), define("BATT_LOW_TIMER", b + "low_timer_s", wire_int=True),
          define("BATT_FS_LOW_ACT", b + "low_action"), define("BATT_FS_CRT_ACT", b + "crit_action"),
          define("SIM_BATT_CELLS", b + "cells"), define("SIM_BATT_VFULL", b + "cell_full_v"),
          define("SIM_BATT_VEMPTY", b + "cell_empty_v"), define("SIM_BATT_RES", b + "resistance_ohm"),
          define("SIM_BATT_EFF", b + "efficiency"), define("SIM_BATT_AUX_A", b + "avionics_a")]
    return tuple(sorted(d, key=lambda p: p.name))


def _sensor_definitions() -> list[ParamDef]:
    """The sensors' SIM_* parameters (ArduPilot SITL's names and units) and AHRS_EKF_TYPE."""
    n = "config.sensors."
    d = [define("AHRS_EKF_TYPE", n + "navigation", codes=(3, 10),
                doc="what the vehicle flies on: 3 its estimate (EKF3), 10 the truth (SITL)"),
         define("SIM_GYR1_RND", n + "gyro_noise_rad_s", DEG, "deg/s"),
         define("SIM_ACC1_RND", n + "accel_noise_m_s2"),
         define("SIM_GYR1_WALK", n + "gyro_walk_rad_s", doc="gyro bias random walk (not in ArduPilot)"),
         define("SIM_ACC1_WALK", n + "accel_walk_m_s2",
                doc="accelerometer bias random walk (not in ArduPilot)"),
         define("SIM_GPS1_ENABLE", n + "gps_enable"),
         define("SIM_GPS1_HZ", n + "gps_rate_hz"),
         define("SIM_GPS1_LAG_MS", n + "gps_lag_s", 1000.0, "ms", wire_int=True),
         define("SIM_GPS1_NOISE", n + "gps_noise_m"),
         define("SIM_GPS1_NUMSATS", n + "gps_numsats"),
         define("SIM_GPS1_HDOP", n + "gps_hdop"),
         define("SIM_BARO_RND", n + "baro_noise_m"),
         define("SIM_BARO_DRIFT", n + "baro_drift_m_s"),
         define("SIM_BARO_GLITCH", n + "baro_glitch_m"),
         define("SIM_MAG_RND", n + "mag_noise_mgauss")]
    for i, axis in enumerate("XYZ"):
        d += [define(f"SIM_GYR1_BIAS_{axis}", f"{n}gyro_bias_frd_rad_s[{i}]", unit="rad/s", lo=-1.0,
                     hi=1.0, doc=f"gyro bias, {axis} (FRD)"),
              define(f"SIM_ACC1_BIAS_{axis}", f"{n}accel_bias_frd_m_s2[{i}]", unit="m/s^2",
                     lo=-ACCEL_BIAS_MAX_M_S2, hi=ACCEL_BIAS_MAX_M_S2, doc=f"accelerometer bias, {axis} (FRD)"),
              define(f"SIM_GPS1_VERR_{axis}", f"{n}gps_vel_noise_m_s[{i}]", unit="m/s", lo=0.0,
                     hi=50.0, doc=f"GPS velocity noise, {'NED'[i]}"),
              define(f"SIM_GPS1_JUMP_{'NED'[i]}", f"{n}gps_glitch_ned_m[{i}]", unit="m", lo=-10000.0,
                     hi=10000.0, doc=f"GPS position offset (a glitch), {'NED'[i]}; ArduPilot's "
                                     "SIM_GPS1_GLTCH_X/Y are in degrees"),
              define(f"SIM_MAG1_OFS_{axis}", f"{n}mag_offset_frd_mgauss[{i}]", unit="mGauss",
                     lo=-5000.0, hi=5000.0, doc=f"compass offset (interference), {axis} (FRD)")]
    return d


DEFINITIONS = _definitions()


class ParamRegistry:
    """Name <-> index <-> field, with get and (validated) set on a Tree."""

    def __init__(self, defs: tuple[ParamDef, ...] = DEFINITIONS) -> None:
        self.defs = defs
        self.index = {p.name: i for i, p in enumerate(defs)}
        if len(self.index) != len(defs):
            raise ValueError("duplicate parameter names")

    def __len__(self) -> int:
        return len(self.defs)

    def reboot_required(self, name: str) -> bool:
        """True if ``name`` is stored at once but applied only at the next reboot."""
        return name in self.index and self.defs[self.index[name]].reboot

    @property
    def reboot_names(self) -> tuple[str, ...]:
        """The parameters applied only at a reboot."""
        return tuple(p.name for p in self.defs if p.reboot)

    def get(self, tree: Tree, name: str) -> float:
        """The wire value of ``name``."""
        p = self.defs[self.index[name]]
        v = _walk(tree, p.path)
        if p.item is not None:
            v = v[p.item]
        if p.choices:
            return float(p.code(p.choices.index(v)))
        return float(round(v * p.scale)) if p.integer else float(v) * p.scale

    def values(self, tree: Tree) -> dict[str, float]:
        return {p.name: self.get(tree, p.name) for p in self.defs}

    def set(self, tree: Tree, name: str, value: float) -> Tree:
        """A new Tree with ``name`` = ``value`` (wire units); ParamError if refused.

        A value outside the range by no more than float32 rounding of the limit (what a GCS
        sends back after reading the limit) is taken as the limit itself.
        """
        if name not in self.index:
            raise ParamError(f"unknown parameter {name}")
        p = self.defs[self.index[name]]
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
            raise ParamError(f"{name} = {value!r} refused: not a finite number")
        value = _within(p, value)
        if p.integer and value != round(value):
            raise ParamError(f"{name} = {value:g} refused: must be an integer")
        new: Any
        if p.choices:
            index = int(round(value)) if p.codes is None else (
                p.codes.index(int(value)) if int(value) in p.codes else -1)
            if index < 0:
                raise ParamError(f"{name} = {value:g} refused: allowed {p.allowed()}")
            new = p.choices[index]
        elif p.integer and not isinstance(p.field.default, float):
            new = int(round(value))
        else:
            new = _field_value(p, value)
        if p.item is not None:
            old = list(_walk(tree, p.path))
            old[p.item] = new
            new = tuple(old)
        try:
            return _replace(tree, p.path, new)
        except ConfigError as exc:
            raise ParamError(f"{name} = {value:g} refused: {exc}") from None

    def value_message(self, tree: Tree, index: int) -> mavlink.MAVLink_param_value_message:
        p = self.defs[index]
        return mavlink.MAVLink_param_value_message(p.name.encode(), self.get(tree, p.name),
                                                   p.mav_type, len(self.defs), index)


def _float32(value: float) -> float:
    """``value`` rounded to float32, as MAVLink carries it (inf beyond float32's range)."""
    with np.errstate(over="ignore"):
        return float(np.float32(value))


def _within(p: ParamDef, value: float) -> float:
    """``value`` (wire units) if in range; the limit if it is only float32 rounding of it
    outside; else ParamError."""
    for limit, outside in ((p.lo, p.lo is not None and value < p.lo),
                           (p.hi, p.hi is not None and value > p.hi)):
        if outside:
            if _float32(value) != _float32(limit):
                raise ParamError(f"{p.name} = {value:g} refused: allowed {p.allowed()}")
            return limit
    return value


def _field_value(p: ParamDef, value: float) -> float:
    """The field value of an in-range wire value: divided by the scale, and kept within the
    field's own range (where the parameter's range is that range scaled), which the
    division can miss by an ulp near a limit."""
    new = float(value) / p.scale
    for bound, keep in (("lo", max), ("hi", min)):
        limit = p.field.metadata.get(bound)
        if limit is not None and limit * p.scale == getattr(p, bound):
            new = keep(new, limit)
    return new


def _replace(obj: Any, path: tuple[str, ...], value: Any) -> Any:
    if not path:
        return value
    child = _replace(getattr(obj, path[0]), path[1:], value)
    return dataclasses.replace(obj, **{path[0]: child})
