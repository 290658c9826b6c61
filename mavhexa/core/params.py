"""Parameters: frozen dataclasses with each default defined once, TOML overrides, validation.

Every scalar field is declared with :func:`spec`, which records its allowed range (or
choices) and unit. Construction validates every field, so an instance in hand is always
sane. A TOML file whose tables mirror the dataclass tree (read by the shell's
:func:`mavhexa.shell.configfile.load_config`) overrides the defaults::

    [airframe]
    mass_kg = 4.2
    [smc.z]
    k = 6.0
    [[environment.disturbances]]
    kind = "step"
    target = "force"
    vector_ned = [0.0, 2.0, 0.0]
    t0_s = 5.0

An unknown key, a wrong type or a value out of range raises :class:`ConfigError`, whose
message names the dotted key and what is allowed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any, get_args, get_origin, get_type_hints

from mavhexa.core.model.motors import FRAMES, Motor, frame_motors, supported_frames


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    """A Params class's resolved annotations (resolving them compiles each string: once)."""
    return get_type_hints(cls)


class ConfigError(ValueError):
    """A configuration value or key is not acceptable; the message names the key."""


def spec(default: Any, lo: float | None = None, hi: float | None = None, *,
         unit: str = "", doc: str = "", choices: tuple[str, ...] | None = None) -> Any:
    """Declare a parameter field: default, inclusive range [lo, hi] or choices, unit, doc."""
    return field(default=default, metadata={"lo": lo, "hi": hi, "unit": unit, "doc": doc,
                                            "choices": choices})


def allowed(f: dataclasses.Field) -> str:
    """Human-readable statement of what field ``f`` accepts."""
    md = f.metadata
    if md.get("choices"):
        return "one of " + ", ".join(repr(c) for c in md["choices"])
    lo, hi, unit = md.get("lo"), md.get("hi"), md.get("unit", "")
    text = f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
    return f"{text} {unit}".strip()


def check_value(f: dataclasses.Field, value: Any, key: str) -> Any:
    """Validate one scalar ``value`` for field ``f``; return it (ints become floats)."""
    md = f.metadata
    if md.get("choices"):
        if value not in md["choices"]:
            raise ConfigError(f"{key} = {value!r} is not allowed; {allowed(f)}")
        return value
    if isinstance(f.default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} = {value!r} must be true or false")
        return value
    if isinstance(f.default, int) and not isinstance(f.default, bool):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key} = {value!r} must be an integer in {allowed(f)}")
    elif isinstance(f.default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} = {value!r} must be a number in {allowed(f)}")
        value = float(value)
    else:
        return value
    if not math.isfinite(value):
        raise ConfigError(f"{key} = {value!r} must be finite, in {allowed(f)}")
    lo, hi = md.get("lo"), md.get("hi")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{key} = {value!r} is out of range; allowed {allowed(f)}")
    return value


class Params:
    """Mixin for parameter dataclasses: validates every declared field on construction."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if "lo" in f.metadata:
                object.__setattr__(self, f.name, check_value(f, getattr(self, f.name), f.name))

    @classmethod
    def from_dict(cls, data: dict[str, Any], prefix: str = "", base: Any = None) -> Any:
        """Override ``base`` (default: the defaults) field by field from a (TOML) mapping.

        Unknown keys and bad values raise ConfigError naming the dotted key.
        """
        if not isinstance(data, dict):
            raise ConfigError(f"{prefix.rstrip('.') or 'config'} must be a table")
        base = cls() if base is None else base
        hints = _type_hints(cls)
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            dotted = prefix + key
            if key not in fields:
                raise ConfigError(f"unknown config key {dotted!r}; known keys here: "
                                  + ", ".join(sorted(fields)))
            kwargs[key] = _convert(hints[key], fields[key], value, dotted, getattr(base, key, None))
        try:
            return dataclasses.replace(base, **kwargs)
        except ConfigError as exc:
            raise ConfigError(f"{prefix}{exc}") from None

    def replace(self, **changes: Any) -> Any:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _convert(hint: Any, f: dataclasses.Field, value: Any, key: str, base: Any) -> Any:
    if isinstance(hint, type) and issubclass(hint, Params):
        return hint.from_dict(value, key + ".", base)
    origin = get_origin(hint)
    if origin is tuple:
        item = get_args(hint)[0]
        if not isinstance(value, list):
            raise ConfigError(f"{key} must be a list")
        if isinstance(item, type) and issubclass(item, Params):
            return tuple(item.from_dict(v, f"{key}[{i}].") for i, v in enumerate(value))
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise ConfigError(f"{key} must be a list of numbers")
        return tuple(float(v) for v in value)
    return check_value(f, value, key)


FORCE_LIMIT_N = 1000.0     # |component| of a disturbance force
MOMENT_LIMIT_NM = 100.0    # |component| of a disturbance moment
WIND_LIMIT_M_S = 100.0     # |component| of a scripted wind


def vector3(value: tuple[float, ...], key: str, limit: float) -> tuple[float, float, float]:
    """Validate a finite 3-vector with |component| <= limit."""
    if len(value) != 3 or not all(math.isfinite(v) and abs(v) <= limit for v in value):
        raise ConfigError(f"{key} = {list(value)!r} must be 3 finite numbers within "
                          f"[-{limit}, {limit}]")
    return tuple(float(v) for v in value)  # type: ignore[return-value]


# --------------------------------------------------------------------------- airframe


@dataclass(frozen=True)
class Airframe(Params):
    """Rigid body, rotor aerodynamics and the frame; defaults are the paper's Table 1 and its
    hexacopter (HEXA/PLUS, the frame table's FRAME_CLASS 2, FRAME_TYPE 0)."""

    mass_kg: float = spec(4.0, 0.1, 100.0, unit="kg")
    gravity_m_s2: float = spec(9.806, 0.0, 30.0, unit="m/s^2")
    arm_m: float = spec(0.36, 0.01, 5.0, unit="m", doc="CG to rotor centre")
    ixx_kg_m2: float = spec(3.8e-3, 1e-5, 10.0, unit="kg m^2")
    iyy_kg_m2: float = spec(3.8e-3, 1e-5, 10.0, unit="kg m^2")
    izz_kg_m2: float = spec(7.1e-3, 1e-5, 10.0, unit="kg m^2")
    blade_radius_m: float = spec(0.15, 0.01, 2.0, unit="m")
    disc_area_m2: float = spec(0.071, 1e-4, 12.0, unit="m^2")
    drag_n_s_m: float = spec(4.8e-2, 0.0, 10.0, unit="N s/m", doc="translational drag k_t")
    damping_nm_s_rad: float = spec(6.4e-4, 0.0, 1.0, unit="N m s/rad", doc="rotational k_r")
    thrust_coeff: float = spec(0.01458, 1e-5, 1.0, doc="C_T")
    torque_coeff: float = spec(1.037e-3, 1e-6, 1.0, doc="C_Q")
    air_density_kg_m3: float = spec(1.293, 0.1, 2.0, unit="kg/m^3")
    frame_class: int = spec(2, 0, 17, doc="ArduPilot FRAME_CLASS: 1 quad, 2 hexa, 3 octa")
    frame_type: int = spec(0, 0, 19, doc="ArduPilot FRAME_TYPE: 0 plus, 1 X")
    cg_x_m: float = spec(0.0, -0.2, 0.2, unit="m",
                         doc="centre of gravity ahead of the rotors' centre (FRD x)")
    cg_y_m: float = spec(0.0, -0.2, 0.2, unit="m",
                         doc="centre of gravity right of the rotors' centre (FRD y)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.frame_class, self.frame_type) not in FRAMES:
            raise ConfigError(f"frame_class = {self.frame_class}, frame_type = {self.frame_type} is "
                              f"not a supported frame; frame_class/frame_type: {supported_frames()}")

    @property
    def motors(self) -> tuple[Motor, ...]:
        """The frame's motors (number, azimuth, spin) in output order, from the frame table."""
        return frame_motors(self.frame_class, self.frame_type)

    @property
    def kt_n_per_rad2_s2(self) -> float:
        """Thrust constant kT = rho C_T A R^2, N/(rad/s)^2."""
        return self.air_density_kg_m3 * self.thrust_coeff * self.disc_area_m2 * self.blade_radius_m ** 2

    @property
    def kq_nm_per_rad2_s2(self) -> float:
        """Torque constant kQ = rho C_Q A R^3, N m/(rad/s)^2."""
        return self.air_density_kg_m3 * self.torque_coeff * self.disc_area_m2 * self.blade_radius_m ** 3

    @property
    def inertia_kg_m2(self) -> tuple[float, float, float]:
        return (self.ixx_kg_m2, self.iyy_kg_m2, self.izz_kg_m2)


@dataclass(frozen=True)
class Rotor(Params):
    """Motor and propeller properties the paper leaves out (documented in docs/model.md)."""

    inertia_kg_m2: float = spec(2.5e-5, 0.0, 1e-2, unit="kg m^2", doc="J_r, rotor + bell")
    time_constant_s: float = spec(0.03, 1e-3, 1.0, unit="s", doc="first-order motor lag")
    omega_max_rad_s: float = spec(700.0, 50.0, 5000.0, unit="rad/s")
    omega_min_rad_s: float = spec(0.0, 0.0, 1000.0, unit="rad/s", doc="lowest speed")


# --------------------------------------------------------------------------- control


@dataclass(frozen=True)
class AxisGains(Params):
    """One sliding-mode law on S = de + lam e: first order (``smc``: reaching gain k, boundary
    layer phi) or super-twisting (``sta``: k1 sqrt|S| sign(S) + the integral of k2 sign(S))."""

    lam: float = spec(1.0, 0.0, 1000.0, unit="1/s")
    k: float = spec(1.0, 0.0, 1e4, unit="axis accel (m/s^2 or rad/s^2)")
    phi: float = spec(0.5, 1e-4, 100.0, unit="axis rate (m/s or rad/s)")
    law: str = spec("smc", choices=("smc", "sta"), doc="first-order SMC or super-twisting")
    k1: float = spec(2.0, 0.0, 1e4, unit="axis accel / sqrt(axis rate)", doc="STA sqrt gain")
    k2: float = spec(2.0, 0.0, 1e5, unit="axis accel / s", doc="STA integral gain")


def nested(cls: type, *args: Any) -> Any:
    """A dataclass field whose default is ``cls(*args)``."""
    return field(default_factory=lambda: cls(*args))


@dataclass(frozen=True)
class SmcGains(Params):
    """The six sliding-mode laws and their options."""

    # (lam, k, phi, law, k1, k2): the STA gains are those of docs/results.md's `sta`
    x: AxisGains = nested(AxisGains, 1.2, 2.0, 0.6, "smc", 0.5, 0.1)
    y: AxisGains = nested(AxisGains, 1.2, 2.0, 0.6, "smc", 0.5, 0.1)
    z: AxisGains = nested(AxisGains, 1.5, 3.0, 0.6, "smc", 0.1, 0.05)
    roll: AxisGains = nested(AxisGains, 12.0, 40.0, 1.5, "smc", 2.0, 2.0)
    pitch: AxisGains = nested(AxisGains, 12.0, 40.0, 1.5, "smc", 2.0, 2.0)
    yaw: AxisGains = nested(AxisGains, 3.0, 4.0, 0.8, "smc", 1.0, 0.2)
    switching: str = spec("sat", choices=("sat", "sign"), doc="sign() or boundary layer")
    feedforward: str = spec("estimated", choices=("none", "oracle", "estimated"))
    observer_lin_1_s: float = spec(4.0, 0.1, 200.0, unit="1/s", doc="force observer gain (its bandwidth)")
    observer_ang_1_s: float = spec(8.0, 0.1, 500.0, unit="1/s", doc="moment observer gain (its bandwidth)")


@dataclass(frozen=True)
class PidAxis(Params):
    """One PID stage: output = p e + i int(e) + d de/dt, integrator clamped to +-imax."""

    p: float = spec(1.0, 0.0, 1e4)
    i: float = spec(0.0, 0.0, 1e4)
    d: float = spec(0.0, 0.0, 1e3)
    imax: float = spec(1.0, 0.0, 1e4)


@dataclass(frozen=True)
class PidGains(Params):
    """Cascaded PID baseline in the style of ArduPilot: pos P -> vel PID -> angle P -> rate PID."""

    pos_xy: PidAxis = nested(PidAxis, 1.0, 0.0, 0.0, 0.0)
    vel_xy: PidAxis = nested(PidAxis, 2.0, 0.5, 0.0, 2.0)
    pos_z: PidAxis = nested(PidAxis, 1.0, 0.0, 0.0, 0.0)
    vel_z: PidAxis = nested(PidAxis, 4.0, 2.0, 0.0, 4.0)
    angle_rp: PidAxis = nested(PidAxis, 6.0, 0.0, 0.0, 0.0)
    angle_yaw: PidAxis = nested(PidAxis, 3.0, 0.0, 0.0, 0.0)
    rate_rp: PidAxis = nested(PidAxis, 20.0, 10.0, 0.3, 20.0)
    rate_yaw: PidAxis = nested(PidAxis, 8.0, 2.0, 0.0, 5.0)


@dataclass(frozen=True)
class Guidance(Params):
    """Set-point shaping and limits shared by both controllers."""

    tilt_max_rad: float = spec(0.61, 0.05, 1.2, unit="rad", doc="about 35 deg")
    speed_xy_max_m_s: float = spec(8.0, 0.1, 50.0, unit="m/s")
    speed_up_max_m_s: float = spec(3.0, 0.1, 20.0, unit="m/s")
    speed_down_max_m_s: float = spec(1.5, 0.1, 20.0, unit="m/s")
    accel_xy_max_m_s2: float = spec(4.0, 0.1, 30.0, unit="m/s^2")
    accel_z_max_m_s2: float = spec(3.0, 0.1, 30.0, unit="m/s^2")
    yaw_rate_max_rad_s: float = spec(1.5, 0.05, 20.0, unit="rad/s")
    yaw_accel_max_rad_s2: float = spec(3.0, 0.05, 100.0, unit="rad/s^2")
    pos_gain_1_s: float = spec(1.2, 0.05, 20.0, unit="1/s", doc="reference shaper gain near target")
    yaw_gain_1_s: float = spec(2.0, 0.05, 20.0, unit="1/s")
    attitude_filter_rad_s: float = spec(25.0, 1.0, 500.0, unit="rad/s",
                                        doc="command filter natural frequency for angle set points")


# --------------------------------------------------------------------------- environment


@dataclass(frozen=True)
class Disturbance(Params):
    """One scripted disturbance term, in the earth (NED) frame.

    kind: ``constant`` (always on), ``step`` (on from t0_s), ``pulse`` (on for duration_s
    from t0_s), ``gust`` (1 - cos shaped pulse of duration_s from t0_s) or ``sine``
    (vector * sin(2 pi freq_hz (t - t0_s) + phase_rad), from t0_s).
    """

    kind: str = spec("step", choices=("constant", "step", "pulse", "gust", "sine"))
    target: str = spec("force", choices=("force", "moment"), doc="N (force) or N m (moment)")
    vector_ned: tuple[float, ...] = (0.0, 0.0, 0.0)
    t0_s: float = spec(0.0, 0.0, 1e7, unit="s")
    duration_s: float = spec(1.0, 1e-3, 1e7, unit="s")
    freq_hz: float = spec(0.5, 0.0, 100.0, unit="Hz")
    phase_rad: float = spec(0.0, -10.0, 10.0, unit="rad")

    def __post_init__(self) -> None:
        super().__post_init__()
        limit = FORCE_LIMIT_N if self.target == "force" else MOMENT_LIMIT_NM
        object.__setattr__(self, "vector_ned", vector3(self.vector_ned, "vector_ned", limit))


@dataclass(frozen=True)
class ProfilePoint(Params):
    """One knot of a scripted time profile; values are linearly interpolated between knots."""

    t_s: float = spec(0.0, 0.0, 1e7, unit="s")
    force_ned_n: tuple[float, ...] = (0.0, 0.0, 0.0)
    moment_ned_nm: tuple[float, ...] = (0.0, 0.0, 0.0)
    wind_ned_m_s: tuple[float, ...] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "force_ned_n", vector3(self.force_ned_n, "force_ned_n", FORCE_LIMIT_N))
        object.__setattr__(self, "moment_ned_nm", vector3(self.moment_ned_nm, "moment_ned_nm", MOMENT_LIMIT_NM))
        object.__setattr__(self, "wind_ned_m_s", vector3(self.wind_ned_m_s, "wind_ned_m_s", WIND_LIMIT_M_S))


@dataclass(frozen=True)
class EnvironmentParams(Params):
    """Wind, turbulence and disturbance forces/moments (all earth frame).

    The mean wind blows *from* ``wind_from_rad`` (0 = from north, pi/2 = from east), like
    ArduPilot's SIM_WIND_DIR. ``turbulence_w20_m_s`` is W20, the wind speed at 20 ft that sets
    the MIL-HDBK-1797 low-altitude Dryden intensities (sigma_w = 0.1 W20); 0 turns it off.
    """

    wind_speed_m_s: float = spec(0.0, 0.0, 50.0, unit="m/s")
    wind_from_rad: float = spec(0.0, -7.0, 7.0, unit="rad")
    wind_up_m_s: float = spec(0.0, -10.0, 10.0, unit="m/s", doc="vertical wind, positive up")
    turbulence_w20_m_s: float = spec(0.0, 0.0, 50.0, unit="m/s")
    turbulence_min_airspeed_m_s: float = spec(1.0, 0.1, 50.0, unit="m/s",
                                              doc="floor on V in the Dryden filters")
    force_ned_n: tuple[float, ...] = (0.0, 0.0, 0.0)
    moment_ned_nm: tuple[float, ...] = (0.0, 0.0, 0.0)
    disturbances: tuple[Disturbance, ...] = ()
    profile: tuple[ProfilePoint, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "force_ned_n", vector3(self.force_ned_n, "force_ned_n", FORCE_LIMIT_N))
        object.__setattr__(self, "moment_ned_nm", vector3(self.moment_ned_nm, "moment_ned_nm", MOMENT_LIMIT_NM))
        times = [p.t_s for p in self.profile]
        if times != sorted(times):
            raise ConfigError("profile knots must be in increasing t_s")


# --------------------------------------------------------------------------- sensors


#: the largest accelerometer bias (m/s^2, each axis): a third of g, within what the estimator
#: learns in flight (20 m/s^2 up made it believe the vehicle was falling: it climbed 380 m in 8 s)
ACCEL_BIAS_MAX_M_S2 = 3.5


@dataclass(frozen=True)
class Sensors(Params):
    """The simulated sensors (ArduPilot SITL's SIM_* parameters where they exist, in SI units
    here) and what the controller flies on.

    Noise is uniform in +-amplitude, white, per sample and axis, as SITL's ``rand_float()``
    noise. The IMU is sampled every tick (the vehicle's rate), the barometer and magnetometer
    too, the GPS at ``gps_rate_hz`` with ``gps_lag_s`` of delay. ``navigation``: fly on the
    estimator's state (``estimate``, ArduPilot's EKF3, AHRS_EKF_TYPE 3) or on the plant's truth
    (``truth``, SITL's AHRS_EKF_TYPE 10).
    """

    navigation: str = spec("truth", choices=("estimate", "truth"))
    gyro_noise_rad_s: float = spec(0.04 * math.pi / 180.0, 0.0, 1.0, unit="rad/s")
    gyro_bias_frd_rad_s: tuple[float, ...] = (0.0, 0.0, 0.0)
    accel_noise_m_s2: float = spec(0.01, 0.0, 20.0, unit="m/s^2")
    accel_bias_frd_m_s2: tuple[float, ...] = (0.0, 0.0, 0.0)
    gyro_walk_rad_s: float = spec(0.0, 0.0, 0.1, unit="rad/s/sqrt(s)", doc="gyro bias random walk")
    accel_walk_m_s2: float = spec(0.0, 0.0, 1.0, unit="m/s^2/sqrt(s)",
                                  doc="accelerometer bias random walk")
    gps_enable: int = spec(1, 0, 1, doc="0: the GPS is off (no fix)")
    gps_rate_hz: float = spec(5.0, 1.0, 50.0, unit="Hz")
    gps_lag_s: float = spec(0.1, 0.0, 0.5, unit="s", doc="less than one GPS period")
    gps_noise_m: float = spec(0.0, 0.0, 100.0, unit="m", doc="position noise, each axis")
    gps_vel_noise_m_s: tuple[float, ...] = (0.0, 0.0, 0.0)
    gps_glitch_ned_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    gps_numsats: int = spec(10, 0, 50)
    gps_hdop: float = spec(1.21, 0.5, 99.0)
    baro_enable: int = spec(1, 0, 1, doc="0: the barometer is off")
    baro_noise_m: float = spec(0.2, 0.0, 100.0, unit="m")
    baro_drift_m_s: float = spec(0.0, -10.0, 10.0, unit="m/s", doc="an altitude error growing at this rate")
    baro_glitch_m: float = spec(0.0, -1000.0, 1000.0, unit="m", doc="a constant altitude error")
    mag_enable: int = spec(1, 0, 1, doc="0: the compass is off")
    mag_noise_mgauss: float = spec(0.0, 0.0, 1000.0, unit="mGauss")
    mag_offset_frd_mgauss: tuple[float, ...] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name, limit in (("gyro_bias_frd_rad_s", 1.0), ("accel_bias_frd_m_s2", ACCEL_BIAS_MAX_M_S2),
                            ("gps_vel_noise_m_s", 50.0), ("gps_glitch_ned_m", 10_000.0),
                            ("mag_offset_frd_mgauss", 5000.0)):
            object.__setattr__(self, name, vector3(getattr(self, name), name, limit))
        if self.gps_lag_s >= 1.0 / self.gps_rate_hz:
            raise ConfigError(f"gps_lag_s = {self.gps_lag_s} must be less than one GPS period "
                              f"(1 / gps_rate_hz = {1.0 / self.gps_rate_hz:g} s)")


# --------------------------------------------------------------------------- simulation


@dataclass(frozen=True)
class Simulation(Params):
    """Plant model, integrator and rates."""

    model: str = spec("full", choices=("full", "paper"))
    integrator: str = spec("rk4", choices=("rk4", "rk2"))
    controller: str = spec("smc", choices=("smc", "pid"))
    rate_hz: float = spec(400.0, 5.0, 4000.0, unit="Hz")


@dataclass(frozen=True)
class Config(Params):
    """The whole configuration tree; a TOML file overrides any part of it."""

    airframe: Airframe = field(default_factory=Airframe)
    rotor: Rotor = field(default_factory=Rotor)
    smc: SmcGains = field(default_factory=SmcGains)
    pid: PidGains = field(default_factory=PidGains)
    guidance: Guidance = field(default_factory=Guidance)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)
    sensors: Sensors = field(default_factory=Sensors)
    sim: Simulation = field(default_factory=Simulation)

