"""Fly the paper's scenario in six configurations; write Figures 6-9 and metrics.json.

    python -m ground_tools.paper_scenario --out DIR [--seconds 70] [--only smc,pid]

The scenario ("hovering flight at altitude 10 m, multiple set points, disturbances"):
take off from the ground at t = 0 to hover at 10 m, then step the set points while wind,
Dryden turbulence and disturbance forces and moments act (schedule in ``SCHEDULE`` and
``DISTURBANCES``, also in docs/results.md). The configurations:

- ``paper``: the paper's reduced model, RK2 at 0.05 s, sign(), oracle feed-forward;
- ``smc``: the full model, RK4 at 400 Hz, boundary layer, observer feed-forward;
- ``smc_oracle``: as ``smc`` with the true disturbance fed forward;
- ``smc_est``: as ``smc``, flying on the state estimate from noisy, lagged sensors;
- ``pid``: the full model under the cascaded PID baseline;
- ``sta``: as ``smc``, with the super-twisting law on all six axes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ground_tools.figures import response_axes, save
from mavhexa.core.model.environment import Environment
from mavhexa.core.model.rotors import hover_speed_rad_s
from mavhexa.core.params import Config
from mavhexa.core.vehicle import Setpoint, Vehicle

#: (time s, north m, east m, altitude m, yaw deg): the set point from that time on.
SCHEDULE = (
    (0.0, 0.0, 0.0, 10.0, 0.0),
    (15.0, 0.0, 0.0, 10.0, 45.0),
    (25.0, 0.0, 0.0, 12.0, 45.0),
    (32.0, 3.0, 0.0, 12.0, 45.0),
    (40.0, 3.0, 3.0, 12.0, 45.0),
    (50.0, 3.0, 3.0, 10.0, 0.0),
)

#: The environment: a 4 m/s wind from the north-east with light Dryden turbulence from t = 0,
#: a 3 N payload-like step down plus a side force at 10 s, a 1 - cos gust at 45 s, a yaw
#: moment oscillation from 20 s and a roll/pitch moment step at 35 s.
DISTURBANCES = {
    "wind_speed_m_s": 4.0,
    "wind_from_rad": math.pi / 4,
    "turbulence_w20_m_s": 3.0,
    "disturbances": [
        {"kind": "step", "target": "force", "vector_ned": [2.0, -1.5, 3.0], "t0_s": 10.0},
        {"kind": "gust", "target": "force", "vector_ned": [0.0, 6.0, -2.0], "t0_s": 45.0,
         "duration_s": 2.0},
        {"kind": "sine", "target": "moment", "vector_ned": [0.0, 0.0, 0.01], "t0_s": 20.0,
         "freq_hz": 0.2},
        {"kind": "step", "target": "moment", "vector_ned": [0.02, -0.02, 0.0], "t0_s": 35.0},
    ],
}

#: Each configuration as overrides of the defaults (the same TOML tree a user would write).
CONFIGS: dict[str, dict] = {
    # sign() at 20 Hz needs its own tuning (the paper: "after multiple attempts"): smaller
    # reaching gains, since each step moves the rate by k dt; see docs/results.md
    "paper": {"sim": {"model": "paper", "integrator": "rk2", "rate_hz": 20.0},
              "smc": {"switching": "sign", "feedforward": "oracle",
                      "x": {"k": 0.5}, "y": {"k": 0.5}, "z": {"k": 0.5},
                      "roll": {"lam": 10.0, "k": 20.0}, "pitch": {"lam": 10.0, "k": 20.0},
                      "yaw": {"k": 1.0}}},
    "smc": {"smc": {"switching": "sat", "feedforward": "estimated"}},
    "smc_oracle": {"smc": {"switching": "sat", "feedforward": "oracle"}},
    # the same law on the estimate from the default sensors (docs/sensors.md)
    "smc_est": {"smc": {"switching": "sat", "feedforward": "estimated"},
                "sensors": {"navigation": "estimate"}},
    "pid": {"sim": {"controller": "pid"}},
    # the super-twisting law on every axis, with its default gains (docs/results.md)
    "sta": {"smc": {"feedforward": "estimated",
                    **{axis: {"law": "sta"} for axis in ("x", "y", "z", "roll", "pitch", "yaw")}}},
}

SETTLE_WINDOW_S = 5.0  # hold windows: the last 5 s before each set point change


@dataclass
class Run:
    """Time series of one flight (arrays over ticks)."""

    name: str
    t: np.ndarray
    pos: np.ndarray  # (n, 3) NED m
    sp_pos: np.ndarray  # (n, 3) the raw set point, NED m
    euler: np.ndarray  # (n, 3) rad
    euler_sp: np.ndarray  # (n, 3) rad: filtered roll/pitch set points, yaw reference
    yaw_sp: np.ndarray  # (n,) rad: the raw yaw set point
    u_thrust: np.ndarray  # (n, 3) U_x, U_y, U_z NED m/s^2
    u_ang: np.ndarray  # (n, 3) U_p, U_q, U_r rad/s^2
    omega_cmd: np.ndarray  # (n, 6) rad/s
    surfaces: np.ndarray  # (n, 6)
    saturated: np.ndarray  # (n,) bool
    dist_true: np.ndarray  # (n, 6): lumped acc NED, ang
    dist_est: np.ndarray  # (n, 6)
    hover_omega: float
    wall_s: float
    nan_rejects: int


def setpoint_at(t_s: float, schedule=SCHEDULE) -> Setpoint:
    """The set point of ``schedule`` at time ``t_s``."""
    row = [r for r in schedule if r[0] <= t_s][-1]
    return Setpoint((row[1], row[2], -row[3]), math.radians(row[4]))


def build_config(name: str) -> Config:
    return Config.from_dict({**CONFIGS[name], "environment": DISTURBANCES})


def fly(name: str, seconds: float = 65.0, seed: int = 7, config: Config | None = None,
        truth: Config | None = None, failure: tuple[int, float] | None = None,
        schedule=SCHEDULE) -> Run:
    """Fly the scenario in configuration ``name`` (or ``config``, flying ``truth``: a model
    error; ``failure``: rotor ``failure[0]`` fails at ``failure[1]`` s, as a campaign's draw
    says; ``schedule``: other set points); returns every tick's signals."""
    config = build_config(name) if config is None else config
    vehicle = Vehicle(config, truth=truth)
    env = Environment(config.environment, np.random.default_rng(seed))
    dt = 1.0 / config.sim.rate_hz
    n = int(round(seconds / dt))
    cols: dict[str, list] = {k: [] for k in ("t", "pos", "sp", "eul", "eul_sp", "yaw_sp", "ut", "ua",
                                             "w", "s", "sat", "dt", "de")}
    fail_at = None if failure is None else int(round(failure[1] / dt))
    wall0 = time.perf_counter()
    for i in range(n):
        if i == fail_at:
            vehicle.fail_rotors([failure[0]])
        sp = setpoint_at(vehicle.time_s, schedule)
        vehicle.step(dt, sp, env)
        sig = vehicle.signals()
        c = sig.control
        cols["t"].append(sig.time_s)
        cols["pos"].append(sig.kin.pos_ned_m)
        cols["sp"].append(sp.pos_ned_m)
        cols["eul"].append(sig.kin.euler_rad)
        cols["eul_sp"].append(c.attitude_sp_rad)
        cols["yaw_sp"].append(sp.yaw_rad)
        cols["ut"].append(c.u_thrust_ned_m_s2)
        cols["ua"].append(c.u_ang_rad_s2)
        cols["w"].append(sig.omega_cmd_rad_s)
        cols["s"].append(c.surfaces)
        cols["sat"].append(sig.mix.saturated)
        cols["dt"].append(sig.truth.acc_ned_m_s2 + sig.truth.ang_rad_s2)
        cols["de"].append(c.dist_acc_est_ned_m_s2 + c.dist_ang_est_rad_s2)
    wall = time.perf_counter() - wall0
    a = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    return Run(name, a["t"], a["pos"], a["sp"], a["eul"], a["eul_sp"], a["yaw_sp"], a["ut"], a["ua"],
               a["w"], a["s"], a["sat"].astype(bool), a["dt"], a["de"],
               hover_speed_rad_s((truth or config).airframe), wall, vehicle.nan_rejects)


# ---------------------------------------------------------------------------- metrics


def hold_mask(t: np.ndarray, schedule=SCHEDULE) -> np.ndarray:
    """Ticks in the last SETTLE_WINDOW_S seconds before each set point change of ``schedule``
    (and the end)."""
    changes = [r[0] for r in schedule[1:] if r[0] <= t[-1]] + [float(t[-1])]
    mask = np.zeros(t.shape, dtype=bool)
    for c in changes:
        mask |= (t > c - SETTLE_WINDOW_S) & (t <= c)
    return mask


def step_metrics(t, y, t0: float, t1: float, y0: float, y1: float) -> dict[str, float | None]:
    """Rise (10-90 %), 2 % settling and overshoot of a step from y0 to y1 at t0 (window to t1).

    A figure the window cannot show (the flight ends first, or the level is never reached)
    is None.
    """
    sel = (t >= t0) & (t < t1)
    tt, yy = t[sel] - t0, (y[sel] - y0) / (y1 - y0)
    if tt.size == 0:
        return {"rise_s": None, "settling_s": None, "overshoot_pct": None}

    def first(cond):
        idx = np.flatnonzero(cond)
        return float(tt[idx[0]]) if idx.size else None

    t10, t90 = first(yy >= 0.1), first(yy >= 0.9)
    outside = np.flatnonzero(np.abs(yy - 1.0) > 0.02)
    if not outside.size:
        settling: float | None = 0.0
    elif outside[-1] + 1 < tt.size:
        settling = float(tt[outside[-1] + 1])
    else:
        settling = None
    return {"rise_s": None if t10 is None or t90 is None else t90 - t10, "settling_s": settling,
            "overshoot_pct": float(max(0.0, yy.max() - 1.0) * 100)}


def metrics(run: Run) -> dict[str, float | dict]:
    """The scenario's figures of merit (see docs/results.md)."""
    t = run.t
    alt, alt_sp = -run.pos[:, 2], -run.sp_pos[:, 2]
    takeoff = step_metrics(t, alt, 0.0, SCHEDULE[1][0], 0.0, 10.0)
    step = step_metrics(t, alt, SCHEDULE[2][0], SCHEDULE[3][0], 10.0, 12.0)
    hold = hold_mask(t)
    yaw_err = np.degrees(np.angle(np.exp(1j * (run.euler[:, 2] - run.yaw_sp))))
    tilt = np.degrees(np.arccos(np.clip(np.cos(run.euler[:, 0]) * np.cos(run.euler[:, 1]), -1, 1)))
    horiz_err = np.hypot(*(run.pos[:, :2] - run.sp_pos[:, :2]).T)
    dw = np.abs(np.diff(run.omega_cmd, axis=0)).sum(axis=0) / (t[-1] - t[0]) / run.hover_omega
    flying = t >= SCHEDULE[1][0]
    names = ("x", "y", "z", "roll", "pitch", "yaw")
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    return {
        "alt_rise_s": takeoff["rise_s"],
        "alt_settling_s": takeoff["settling_s"],
        "alt_overshoot_pct": takeoff["overshoot_pct"],
        "alt_step_rise_s": step["rise_s"],
        "alt_step_settling_s": step["settling_s"],
        "alt_step_overshoot_pct": step["overshoot_pct"],
        "alt_rms_m": rms((alt - alt_sp)[hold]),
        "yaw_rms_deg": rms(yaw_err[hold]),
        "horiz_rms_m": rms(horiz_err[hold]),
        "tilt_rms_deg": rms(tilt[hold]),
        "chattering": float(dw.mean()),
        "saturation_frac": float(run.saturated.mean()),
        "max_abs_S": {n: float(np.abs(run.surfaces[flying, i]).max()) for i, n in enumerate(names)},
        "dist_est_rms_err": rms((run.dist_est - run.dist_true)[hold][:, :3]),
        "nan_rejects": run.nan_rejects,
        "wall_s": run.wall_s,
        "rtf": float(t[-1] / run.wall_s),
    }


# ---------------------------------------------------------------------------- figures

FIGURES = (  # file, title, response (label, fn run -> (y, y_sp)), control (label, fn run -> u)
    ("fig6_altitude.png", "Altitude", "altitude (m)",
     lambda r: (-r.pos[:, 2], -r.sp_pos[:, 2]), "U_z, up (m/s²)", lambda r: -r.u_thrust[:, 2]),
    ("fig7_pitch.png", "Pitch", "pitch (deg)",
     lambda r: (np.degrees(r.euler[:, 1]), np.degrees(r.euler_sp[:, 1])), "U_q (rad/s²)",
     lambda r: r.u_ang[:, 1]),
    ("fig8_roll.png", "Roll", "roll (deg)",
     lambda r: (np.degrees(r.euler[:, 0]), np.degrees(r.euler_sp[:, 0])), "U_p (rad/s²)",
     lambda r: r.u_ang[:, 0]),
    ("fig9_yaw.png", "Yaw", "yaw (deg)",
     lambda r: (np.degrees(r.euler[:, 2]), np.degrees(r.yaw_sp)), "U_r (rad/s²)",
     lambda r: r.u_ang[:, 2]),
)
COLOURS = {"paper": "tab:red", "smc": "tab:blue", "smc_oracle": "tab:green", "pid": "tab:orange",
           "sta": "tab:purple", "smc_est": "tab:cyan"}


def plot(runs: list[Run], out: Path) -> list[Path]:
    """Figures 6-9: each response against its set point, over its control signal."""
    paths = []
    for fname, title, ylabel, response, ulabel, control in FIGURES:
        fig, ax, au = response_axes(f"{title} response under disturbance, with its control signal",
                                    ylabel, ulabel, "time (s)")
        for r in runs:  # each configuration's own set point (roll/pitch ones come from its outer loop)
            y, y_sp = response(r)
            ax.plot(r.t, y_sp, "--", color=COLOURS.get(r.name), lw=0.8, alpha=0.7,
                    label=f"{r.name} set point")
            ax.plot(r.t, y, color=COLOURS.get(r.name), lw=1.2, label=r.name)
            au.plot(r.t, control(r), color=COLOURS.get(r.name), lw=0.6, label=r.name)
        paths.append(save(fig, ax, au, out / fname))
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ground_tools.paper_scenario",
                                     description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument("--seconds", type=float, default=65.0, help="flight length (s)")
    parser.add_argument("--only", default=",".join(CONFIGS), help="comma-separated configurations")
    parser.add_argument("--seed", type=int, default=7, help="turbulence seed")
    parser.add_argument("--no-plots", action="store_true", help="metrics only")
    args = parser.parse_args(argv)
    names = [n for n in args.only.split(",") if n]
    unknown = set(names) - set(CONFIGS)
    if unknown:
        parser.error(f"unknown configuration(s) {sorted(unknown)}; known: {', '.join(CONFIGS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    runs = []
    for name in names:
        print(f"flying {name} ...", file=sys.stderr, flush=True)
        runs.append(fly(name, args.seconds, args.seed))
    result = {r.name: metrics(r) for r in runs}
    (args.out / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    if not args.no_plots:
        plot(runs, args.out)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
