"""A Monte Carlo campaign of the paper's scenario: what to compare and what each run draws.

A campaign is a TOML file (every key optional)::

    runs = 200                 # per configuration
    seed = 1
    configs = ["smc", "sta", "pid"]   # ground_tools.paper_scenario's, or tables below
    seconds = 65.0
    # the set points: (t s, north m, east m, altitude m, yaw deg) from t = 0 (default: the paper's)
    schedule = [[0, 0, 0, 10, 0], [15, 0, 0, 10, 45], [25, 0, 0, 12, 45], [32, 3, 0, 12, 45],
                [40, 3, 3, 12, 45], [50, 3, 3, 10, 0]]
    # or, instead of a schedule: a mission the autopilot flies in AUTO from the ground, in at most
    # `seconds` (a QGC .plan or QGC WPL 110 file, relative to this file; it must start with a
    # takeoff)
    mission = "survey.plan"
    [config.tuned]             # a configuration of its own: the tables of mavhexa --config
    smc = { z = { k = 2.0 } }
    [spread]
    wind_speed_m_s = 6.0       # the mean wind, uniform in [0, this], from any direction
    turbulence_w20_m_s = 4.0   # Dryden W20, uniform in [0, this]
    force_step_n = 3.0         # a force step, each component uniform in +-this, at a random time
    moment_step_nm = 0.02      # a moment step likewise
    gust_n = 6.0               # a 2 s 1 - cos gust of up to this, random direction and time
    mass_pct = 20.0            # the true mass uniform in +-20 % of what the controller assumes
    inertia_pct = 30.0         # the true inertia likewise (each axis)
    drag_pct = 10.0            # k_t
    damping_pct = 10.0         # k_r
    motor_tau_pct = 30.0       # the motors' time constant
    rotor_failure_prob = 0.0   # the chance that one rotor, chosen at random, fails at a random time
    cg_offset_m = 0.0          # the centre of gravity up to this far from the rotors' centre, any way

Run ``k`` draws from ``numpy.random.default_rng([seed, k])`` alone, and every configuration
flies the same draw (common random numbers, so configurations are compared on the same
weather and the same airframes). A run's row is therefore the same whatever the batching, the
order or the number of workers. The model error is the plant's: the controller flies the
nominal airframe it is configured with (``Vehicle(truth=...)``).

A mission campaign flies each run on a whole autopilot (its modes, mission runner and
failsafes, stepped together as a :class:`~mavhexa.core.fleet.Fleet`), started as a ground
station starts an ArduCopter mission: GUIDED, arm, AUTO, MISSION_START.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as M

from ground_tools.paper_scenario import CONFIGS, DISTURBANCES, SCHEDULE, build_config
from mavhexa.core.autopilot.missions import NAV_COMMANDS, ItemRefused, MissionItem, check_item
from mavhexa.core.autopilot.autopilot import DEFAULT_HOME
from mavhexa.core.params import Config, ConfigError, Params, spec


@dataclass(frozen=True)
class Spread(Params):
    """How far each drawn quantity ranges (uniform draws; 0 turns one off)."""

    wind_speed_m_s: float = spec(6.0, 0.0, 30.0, unit="m/s")
    turbulence_w20_m_s: float = spec(4.0, 0.0, 20.0, unit="m/s")
    force_step_n: float = spec(3.0, 0.0, 50.0, unit="N")
    moment_step_nm: float = spec(0.02, 0.0, 1.0, unit="N m")
    gust_n: float = spec(6.0, 0.0, 50.0, unit="N")
    mass_pct: float = spec(20.0, 0.0, 50.0, unit="%")
    inertia_pct: float = spec(30.0, 0.0, 50.0, unit="%")
    drag_pct: float = spec(10.0, 0.0, 50.0, unit="%")
    damping_pct: float = spec(10.0, 0.0, 50.0, unit="%")
    motor_tau_pct: float = spec(30.0, 0.0, 80.0, unit="%")
    rotor_failure_prob: float = spec(0.0, 0.0, 1.0)
    cg_offset_m: float = spec(0.0, 0.0, 0.2, unit="m")


@dataclass(frozen=True)
class Campaign(Params):
    """Runs per configuration, the seed, the configurations, the flight length, the spreads."""

    runs: int = spec(200, 1, 10_000_000)
    seed: int = spec(1, 0, 2**63 - 1)
    configs: tuple[str, ...] = ("smc", "sta", "pid")
    seconds: float = spec(65.0, 2.5, 3600.0, unit="s")  # the gust needs 2 s inside 10-90 %
    spread: Spread = field(default_factory=Spread)
    #: the set points, rows of (t s, north m, east m, altitude m, yaw deg), the first at t = 0
    schedule: tuple[tuple[float, float, float, float, float], ...] = SCHEDULE
    #: configurations of the campaign's own: (name, config tables as ``mavhexa --config`` takes)
    tables: tuple[tuple[str, dict], ...] = ()
    #: a mission (items 1..n) to fly instead of the schedule, from ``mission_home``
    mission: tuple[MissionItem, ...] = ()
    mission_home: tuple[float, float, float] = DEFAULT_HOME[:3]  # lat, lon deg, alt m AMSL

    def __post_init__(self) -> None:
        super().__post_init__()
        # the paper's 20 Hz configuration is tuned for its own scenario alone (docs/results.md)
        known = [*(c for c in CONFIGS if c != "paper"), *(name for name, _ in self.tables)]
        if not self.configs or any(c not in known for c in self.configs):
            raise ConfigError(f"configs = {list(self.configs)!r}: each must be one of {', '.join(known)}")
        check_schedule(self.schedule)
        check_mission(self.mission)

    def table(self, name: str) -> dict[str, Any]:
        """Configuration ``name``'s tables (before its draw's environment)."""
        return dict(self.tables).get(name) or CONFIGS[name]

    def configs_of(self, name: str, d: Draw, overrides: dict[str, Any] | None = None
                   ) -> tuple[Config, Config]:
        """(what the controller is configured with, the truth it flies) for configuration
        ``name`` in run ``d``, with ``overrides`` (config tables, e.g.
        ``{"smc": {"z": {"k": 2.0}}}``) merged into it; the truth has the same gains."""
        return configs_of(self.table(name), d, overrides)

    @classmethod
    def from_dict(cls, data: dict[str, Any], prefix: str = "", base: Any = None) -> Campaign:
        """A campaign from its TOML tables; ConfigError names the key."""
        data = dict(data)
        configs = data.pop("configs", None)
        if configs is not None and (not isinstance(configs, list)
                                    or not all(isinstance(c, str) for c in configs)):
            raise ConfigError(f"{prefix}configs must be a list of configuration names")
        schedule = data.pop("schedule", None)
        mission = data.pop("mission", None)
        if mission is not None and schedule is not None:
            raise ConfigError(f"{prefix}mission and schedule exclude each other: give one")
        if mission is not None and not isinstance(mission, MissionPlan):
            raise ConfigError(f"{prefix}mission must name a mission file (.plan or QGC WPL 110)")
        tables = data.pop("config", None)
        if tables is not None and (not isinstance(tables, dict)
                                   or not all(isinstance(t, dict) for t in tables.values())):
            raise ConfigError(f"{prefix}config must be tables of configurations: [config.NAME]")
        for name, table in (tables or {}).items():
            try:
                Config.from_dict(table)
            except ConfigError as exc:
                raise ConfigError(f"{prefix}config.{name}.{exc}") from None
        campaign = super().from_dict(data, prefix, base)
        changes: dict[str, Any] = {}
        if configs is not None:
            changes["configs"] = tuple(configs)
        if schedule is not None:
            changes["schedule"] = schedule_of(schedule)
        if tables is not None:
            changes["tables"] = (*campaign.tables, *((n, t) for n, t in tables.items()))
        if mission is not None:
            changes.update(mission=mission.items, mission_home=mission.home or DEFAULT_HOME[:3],
                           schedule=SCHEDULE)
        return campaign.replace(**changes) if changes else campaign


class MissionPlan(NamedTuple):
    """A mission file's contents, as the tools read it: its home (lat, lon deg, alt m AMSL; None
    when the file has none) and its items 1..n."""

    home: tuple[float, float, float] | None
    items: tuple[MissionItem, ...]


def check_mission(items: Sequence[MissionItem]) -> None:
    """ConfigError unless every item can be flown (as an upload is checked) and, when there are
    items, the first navigation item is a takeoff (the runs start on the ground)."""
    for item in items:
        try:
            check_item(item)
        except ItemRefused as exc:
            raise ConfigError(f"mission item {item.seq}: {exc}") from None
    nav = next((i.command for i in items if i.command in NAV_COMMANDS), None)
    if items and nav != M.MAV_CMD_NAV_TAKEOFF:
        raise ConfigError("mission: its first navigation item must be a takeoff (NAV_TAKEOFF)")


def schedule_of(rows: Any) -> tuple[tuple[float, float, float, float, float], ...]:
    """A schedule from its TOML rows; ConfigError names the row."""
    if not isinstance(rows, list) or not rows:
        raise ConfigError("schedule must be a list of [t_s, north_m, east_m, alt_m, yaw_deg] rows")
    out = []
    for i, row in enumerate(rows):
        if (not isinstance(row, list) or len(row) != 5
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            raise ConfigError(f"schedule[{i}] must be [t_s, north_m, east_m, alt_m, yaw_deg]")
        out.append(tuple(float(v) for v in row))
    return tuple(out)


def check_schedule(schedule: Any) -> None:
    """ConfigError unless the rows start at t = 0, go forward in time, and stay finite, within
    10 km of home and between 0.5 and 500 m up."""
    for i, (t, north, east, alt, yaw) in enumerate(schedule):
        if not all(math.isfinite(v) for v in (t, north, east, alt, yaw)):
            raise ConfigError(f"schedule[{i}]: every value must be finite")
        if (i == 0 and t != 0.0) or (i > 0 and t <= schedule[i - 1][0]):
            raise ConfigError(f"schedule[{i}]: the first row is at t = 0 s and the times increase")
        if abs(north) > 10_000.0 or abs(east) > 10_000.0 or not 0.5 <= alt <= 500.0:
            raise ConfigError(f"schedule[{i}]: north and east within 10 km, altitude 0.5 to 500 m")


class Draw(NamedTuple):
    """What run ``run`` of a campaign flies: the environment seed, the configuration's
    overrides (environment), the truth's scale factors, a rotor failure, and the values drawn
    (for its row)."""

    run: int
    env_seed: int
    environment: dict[str, Any]
    scales: dict[str, float]        # mass, inertia, drag, damping, motor_tau: true / assumed
    failure: tuple[int, float] | None  # (rotor index, time s) or None
    values: dict[str, float]
    cg_frd_m: tuple[float, float] = (0.0, 0.0)  # the true centre of gravity off the rotors' centre


def draw(campaign: Campaign, run: int, rotors: int = 6) -> Draw:
    """Run ``run``'s draw, from ``default_rng([seed, run])`` alone."""
    s, T = campaign.spread, campaign.seconds
    rng = np.random.default_rng([campaign.seed, run])
    u = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    wind, wind_from = u(0.0, s.wind_speed_m_s), u(0.0, 2.0 * math.pi)
    w20 = u(0.0, s.turbulence_w20_m_s)
    force = [u(-s.force_step_n, s.force_step_n) for _ in range(3)]
    moment = [u(-s.moment_step_nm, s.moment_step_nm) for _ in range(3)]
    t_force, t_moment, t_gust = u(0.1 * T, 0.9 * T), u(0.1 * T, 0.9 * T), u(0.1 * T, 0.9 * T - 2.0)
    gust_dir = u(0.0, 2.0 * math.pi)
    gust = u(0.0, s.gust_n)
    scales = {name: 1.0 + u(-pct, pct) / 100.0 for name, pct in (
        ("mass", s.mass_pct), ("inertia", s.inertia_pct), ("drag", s.drag_pct),
        ("damping", s.damping_pct), ("motor_tau", s.motor_tau_pct))}
    fails = rng.uniform() < s.rotor_failure_prob
    failure = (int(rng.integers(rotors)), u(0.1 * T, 0.9 * T)) if fails else None
    env_seed = int(rng.integers(2**63))
    cg = s.cg_offset_m * math.sqrt(rng.uniform()), u(0.0, 2.0 * math.pi)  # uniform over the disc
    environment = {
        "wind_speed_m_s": wind, "wind_from_rad": wind_from - 2.0 * math.pi if wind_from > math.pi else wind_from,
        "turbulence_w20_m_s": w20,
        "disturbances": [
            {"kind": "step", "target": "force", "vector_ned": force, "t0_s": t_force},
            {"kind": "step", "target": "moment", "vector_ned": moment, "t0_s": t_moment},
            {"kind": "gust", "target": "force", "t0_s": t_gust, "duration_s": 2.0,
             "vector_ned": [gust * math.cos(gust_dir), gust * math.sin(gust_dir), 0.0]},
        ]}
    values = {"wind_speed_m_s": wind, "wind_from_rad": wind_from, "turbulence_w20_m_s": w20,
              "force_step_n": float(np.linalg.norm(force)), "force_step_t_s": t_force,
              "moment_step_nm": float(np.linalg.norm(moment)), "moment_step_t_s": t_moment,
              "gust_n": gust, "gust_t_s": t_gust, **{f"{k}_scale": v for k, v in scales.items()},
              "cg_offset_m": cg[0], "cg_dir_rad": cg[1],
              "failed_rotor": -1 if failure is None else failure[0],
              "failure_t_s": math.nan if failure is None else failure[1]}
    cg_frd_m = (cg[0] * math.cos(cg[1]), cg[0] * math.sin(cg[1]))
    return Draw(run, env_seed, environment, scales, failure, values, cg_frd_m)


def merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged into it, table by table."""
    out = dict(base)
    for key, value in over.items():
        out[key] = merged(out[key], value) if isinstance(value, dict) and isinstance(
            out.get(key), dict) else value
    return out


def configs_of(table: dict[str, Any], d: Draw, overrides: dict[str, Any] | None = None
               ) -> tuple[Config, Config]:
    """(the controller's config, the truth it flies) from config tables ``table`` (with
    ``overrides`` merged in) and run ``d``'s environment and model error."""
    config = Config.from_dict({**merged(table, overrides or {}), "environment": d.environment})
    a, r = config.airframe, config.rotor
    sc = d.scales
    truth = config.replace(
        airframe=a.replace(mass_kg=a.mass_kg * sc["mass"], ixx_kg_m2=a.ixx_kg_m2 * sc["inertia"],
                           iyy_kg_m2=a.iyy_kg_m2 * sc["inertia"], izz_kg_m2=a.izz_kg_m2 * sc["inertia"],
                           drag_n_s_m=a.drag_n_s_m * sc["drag"],
                           damping_nm_s_rad=a.damping_nm_s_rad * sc["damping"],
                           cg_x_m=a.cg_x_m + d.cg_frd_m[0], cg_y_m=a.cg_y_m + d.cg_frd_m[1]),
        rotor=r.replace(time_constant_s=r.time_constant_s * sc["motor_tau"]))
    return config, truth
