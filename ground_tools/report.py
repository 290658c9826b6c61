"""A flight's response report from a tlog: Figures 6-9 like the paper's, and a metrics table.

    python -m ground_tools.report FLIGHT.tlog --out DIR [--json]

Reads the standard tlog (the vehicle's ``--log``, ``ground_tools.record``, MAVProxy, QGC) with
pymavlink, on the vehicle's own clock (``time_boot_ms``). What it uses:

- LOCAL_POSITION_NED and ATTITUDE: the response;
- POSITION_TARGET_LOCAL_NED: the position and yaw set points;
- NAV_CONTROLLER_OUTPUT: the roll and pitch set points (ArduPilot and mavhexa send it);
- DEBUG_FLOAT_ARRAY "mavhexa" (or NAMED_VALUE_FLOAT U_z, U_p, ...): the control signals and
  sliding surfaces, when the vehicle is mavhexa; other vehicles get response-only figures.

Metrics, per altitude step found in the set point: rise (10-90 %), 2 % settling, overshoot,
steady-state error; and over the hold windows (the last 5 s before each set point change):
altitude, yaw and horizontal RMS error, and chattering of the control signals (mean |dU| per
second at the logged rate, which the table states).
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from ground_tools.common import tool_parser
from ground_tools.figures import response_axes, save
from ground_tools.paper_scenario import SETTLE_WINDOW_S, step_metrics

SIGNALS = ("S_x", "S_y", "S_z", "S_roll", "S_pitch", "S_yaw", "U_x", "U_y", "U_z", "U_p", "U_q", "U_r")
MIN_STEP_M = 0.5  # an altitude set point change at least this big counts as a step
GUARD_S = 0.5  # set points are logged at a few Hz: a change is seen up to this late


@dataclass
class Series:
    """One message field over vehicle time."""

    t: list[float] = field(default_factory=list)
    v: list[tuple[float, ...]] = field(default_factory=list)

    def add(self, t: float, *values: float) -> None:
        self.t.append(t)
        self.v.append(values)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.t), np.asarray(self.v, dtype=float).reshape(len(self.t), -1)


@dataclass
class Flight:
    """What a tlog says about one vehicle's flight."""

    pos: Series = field(default_factory=Series)  # north, east, down (m)
    att: Series = field(default_factory=Series)  # roll, pitch, yaw (rad)
    sp: Series = field(default_factory=Series)  # north, east, down (m), yaw (rad)
    nav: Series = field(default_factory=Series)  # roll, pitch set points (rad)
    ctl: Series = field(default_factory=Series)  # SIGNALS
    modes: Series = field(default_factory=Series)  # custom_mode, armed: at each change
    sysid: int | None = None


def read_tlog(path: str | Path) -> Flight:
    """Parse a tlog into time series of the first vehicle in it."""
    if not Path(path).is_file():  # pymavlink would take any other name for a serial port
        raise ValueError(f"{path}: no such log file")
    conn = mavutil.mavlink_connection(str(path))
    f = Flight()
    named: dict[str, float] = {}
    while (m := conn.recv_match()) is not None:
        kind = m.get_type()
        if kind == "HEARTBEAT" and f.sysid is None and m.autopilot != mavutil.mavlink.MAV_AUTOPILOT_INVALID:
            f.sysid = m.get_srcSystem()
        if f.sysid is None or m.get_srcSystem() != f.sysid:
            continue
        if kind == "HEARTBEAT" and f.pos.t:
            state = (m.custom_mode, bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
            if not f.modes.v or f.modes.v[-1] != state:
                f.modes.add(f.pos.t[-1], *state)
        elif kind == "LOCAL_POSITION_NED":
            f.pos.add(m.time_boot_ms / 1e3, m.x, m.y, m.z)
        elif kind == "ATTITUDE":
            f.att.add(m.time_boot_ms / 1e3, m.roll, m.pitch, m.yaw)
        elif kind == "POSITION_TARGET_LOCAL_NED":
            f.sp.add(m.time_boot_ms / 1e3, m.x, m.y, m.z, m.yaw)
        elif kind == "NAV_CONTROLLER_OUTPUT" and f.att.t:
            f.nav.add(f.att.t[-1], math.radians(m.nav_roll), math.radians(m.nav_pitch))
        elif kind == "DEBUG_FLOAT_ARRAY" and m.name == "mavhexa":
            f.ctl.add(m.time_usec / 1e6, *m.data[:len(SIGNALS)])
        elif kind == "NAMED_VALUE_FLOAT" and m.name in SIGNALS:
            named[m.name] = m.value
            if len(named) == len(SIGNALS) and m.name == SIGNALS[-1]:
                f.ctl.add(m.time_boot_ms / 1e3, *(named[n] for n in SIGNALS))
    conn.close()
    if f.sysid is None or not f.pos.t:
        raise ValueError(f"{path}: no vehicle position in this log")
    return f


def _on(t_src: np.ndarray, v_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    """v_src sampled and held (last value) at times t."""
    idx = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 1)
    return v_src[idx]


def metrics(f: Flight) -> dict:
    """The report's figures of merit; None where the log cannot show one."""
    t, pos = f.pos.arrays()
    out: dict = {"duration_s": float(t[-1] - t[0]), "steps": []}
    if not f.sp.t:
        return out
    ts, sp = f.sp.arrays()
    sp_on = _on(ts, sp, t)
    alt, alt_sp = -pos[:, 2], -sp_on[:, 2]
    # windows end at the next set point change, mode change or disarm
    mode_t = np.asarray(f.modes.t[1:])
    sp_change_t = ts[np.flatnonzero(np.any(np.abs(np.diff(sp, axis=0)) > 1e-6, axis=1)) + 1]
    ends = np.unique(np.concatenate([sp_change_t, mode_t, [t[-1]]]))
    steps = np.flatnonzero(np.abs(np.diff(alt_sp)) >= MIN_STEP_M) + 1
    for start in steps:
        end_t = (ends[ends > t[start]][0] if np.any(ends > t[start]) else t[-1]) - GUARD_S
        end = int(np.searchsorted(t, end_t, side="right"))
        y0, y1 = alt_sp[start - 1], alt_sp[start]
        m = step_metrics(t, alt, float(t[start]), float(t[end - 1]) + 1e-9, float(alt[start]), float(y1))
        tail = (t >= t[end - 1] - 2.0) & (t <= t[end - 1])
        m.update(t_s=float(t[start]), from_m=float(y0), to_m=float(y1),
                 steady_error_m=float(np.mean(alt[tail] - y1)))
        out["steps"].append(m)
    modes = np.asarray(f.modes.v) if f.modes.t else None
    main_mode = np.bincount(modes[:, 0].astype(int)).argmax() if modes is not None else None

    def in_hold(times: np.ndarray) -> np.ndarray:
        """Samples in the last SETTLE_WINDOW_S before each end, armed, in the main mode."""
        hold = np.zeros(times.shape, bool)
        for c in ends:
            hold |= (times > c - SETTLE_WINDOW_S) & (times < c - GUARD_S)
        if modes is not None:
            state = _on(np.asarray(f.modes.t), modes, times)
            hold &= state[:, 1].astype(bool) & (state[:, 0] == main_mode)
        return hold

    hold = in_hold(t)
    rms = lambda v: float(np.sqrt(np.mean(np.square(v)))) if v.size else None  # noqa: E731
    out["alt_rms_m"] = rms((alt - alt_sp)[hold])
    out["horiz_rms_m"] = rms(np.hypot(*(pos[:, :2] - sp_on[:, :2]).T)[hold])
    if f.att.t:
        ta, att = f.att.arrays()
        yaw_sp = _on(ts, sp[:, 3], ta)
        out["yaw_rms_deg"] = rms(np.degrees(np.angle(np.exp(1j * (att[:, 2] - yaw_sp))))[in_hold(ta)])
    if f.ctl.t:
        tc, ctl = f.ctl.arrays()
        du = np.abs(np.diff(ctl[:, 6:12], axis=0)).sum(axis=0) / max(tc[-1] - tc[0], 1e-9)
        out["chattering"] = {n: float(v) for n, v in zip(SIGNALS[6:], du)}
        out["control_rate_hz"] = float((len(tc) - 1) / max(tc[-1] - tc[0], 1e-9))
        out["max_abs_S"] = {n[2:]: float(np.abs(ctl[:, i]).max()) for i, n in enumerate(SIGNALS[:6])}
    return out


def plot(f: Flight, out: Path) -> list[Path]:
    """Figures 6-9: response vs set point over the control signal."""
    t, pos = f.pos.arrays()
    ts, sp = f.sp.arrays() if f.sp.t else (np.array([]), np.zeros((0, 4)))
    ta, att = f.att.arrays() if f.att.t else (np.array([]), np.zeros((0, 3)))
    tn, nav = f.nav.arrays() if f.nav.t else (np.array([]), np.zeros((0, 2)))
    tc, ctl = f.ctl.arrays() if f.ctl.t else (np.array([]), np.zeros((0, len(SIGNALS))))
    panels = (
        ("fig6_altitude.png", "Altitude", "altitude (m)", (t, -pos[:, 2]), (ts, -sp[:, 2]),
         "U_z, up (m/s²)", (tc, -ctl[:, 8])),
        ("fig7_pitch.png", "Pitch", "pitch (deg)", (ta, np.degrees(att[:, 1])), (tn, np.degrees(nav[:, 1])),
         "U_q (rad/s²)", (tc, ctl[:, 10])),
        ("fig8_roll.png", "Roll", "roll (deg)", (ta, np.degrees(att[:, 0])), (tn, np.degrees(nav[:, 0])),
         "U_p (rad/s²)", (tc, ctl[:, 9])),
        ("fig9_yaw.png", "Yaw", "yaw (deg)", (ta, np.degrees(att[:, 2])), (ts, np.degrees(sp[:, 3])),
         "U_r (rad/s²)", (tc, ctl[:, 11])),
    )
    paths = []
    for fname, title, ylabel, resp, setp, ulabel, ctrl in panels:
        fig, ax, au = response_axes(f"{title} response and its control signal", ylabel, ulabel,
                                    "vehicle time (s)")
        if setp[0].size:
            ax.step(setp[0], setp[1], "k--", where="post", lw=1.0, label="set point")
        ax.plot(resp[0], resp[1], lw=1.2, label="response")
        if ctrl[0].size:
            au.plot(ctrl[0], ctrl[1], lw=0.8, color="tab:red")
        else:
            au.text(0.5, 0.5, "no control signals in this log", ha="center", transform=au.transAxes)
        paths.append(save(fig, ax, au, out / fname))
    return paths


def table(m: dict) -> str:
    """The metrics as a plain-text table."""
    lines = [f"flight: {m['duration_s']:.1f} s"]
    for s in m["steps"]:
        fmt = lambda v, u: "n/a" if v is None else f"{v:.2f}{u}"  # noqa: E731
        lines.append(f"step {s['from_m']:.1f} -> {s['to_m']:.1f} m at {s['t_s']:.1f} s: "
                     f"rise {fmt(s['rise_s'], ' s')}, settling {fmt(s['settling_s'], ' s')}, "
                     f"overshoot {fmt(s['overshoot_pct'], ' %')}, steady error {s['steady_error_m']:+.3f} m")
    for key, label in (("alt_rms_m", "altitude RMS in hold (m)"), ("yaw_rms_deg", "yaw RMS in hold (deg)"),
                       ("horiz_rms_m", "horizontal RMS in hold (m)")):
        if m.get(key) is not None:
            lines.append(f"{label}: {m[key]:.4f}")
    if "chattering" in m:
        lines.append(f"chattering, mean |dU| per s at {m['control_rate_hz']:.1f} Hz: "
                     + ", ".join(f"{k} {v:.3g}" for k, v in m["chattering"].items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("report", "Figures 6-9 and response metrics from a tlog.", connection=False)
    parser.add_argument("tlog", help="the telemetry log")
    parser.add_argument("--out", type=Path, required=True, help="output directory for the figures")
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON")
    args = parser.parse_args(argv)
    try:
        flight = read_tlog(args.tlog)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    m = metrics(flight)
    (args.out / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    plot(flight, args.out)
    print(json.dumps(m, indent=2) if args.json else table(m))
    return 0


if __name__ == "__main__":
    sys.exit(main())
