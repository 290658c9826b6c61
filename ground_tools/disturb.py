"""Set wind, turbulence and disturbance forces on a simulated vehicle, or play a profile.

    python -m ground_tools.disturb [--connect URL] [--wind-speed M_S] [--wind-dir DEG]
        [--turbulence M_S] [--force N,E,D] [--moment N,E,D] [--set NAME=VALUE]...
    python -m ground_tools.disturb --profile gusts.toml

Everything goes through PARAM_SET, as on ArduPilot SITL, and each value is confirmed by the
vehicle's PARAM_VALUE. A profile is a TOML file of timed parameter sets, played by vehicle
time::

    [[at]]
    t_s = 5.0
    set = { SIM_WIND_SPD = 6.0, SIM_WIND_DIR = 270.0 }
    [[at]]
    t_s = 12.0
    set = { SIM_DIST_FE = 4.0 }
"""

from __future__ import annotations

import math
import tomllib

from pymavlink import mavutil

from ground_tools.common import Progress, connect, request, run_tool, tool_parser, wait_for

WIND = {"wind_speed": "SIM_WIND_SPD", "wind_dir": "SIM_WIND_DIR", "turbulence": "SIM_WIND_TURB"}
FORCE = ("SIM_DIST_FN", "SIM_DIST_FE", "SIM_DIST_FD")
MOMENT = ("SIM_DIST_MN", "SIM_DIST_ME", "SIM_DIST_MD")


def set_param(conn, name: str, value: float, timeout_s: float = 5.0) -> float:
    """PARAM_SET, then the vehicle's PARAM_VALUE; returns the value it now holds."""
    reply = request(conn, lambda: conn.mav.param_set_send(conn.target_system, conn.target_component,
                                                          name.encode(), float(value),
                                                          mavutil.mavlink.MAV_PARAM_TYPE_REAL32),
                    "PARAM_VALUE", lambda m: m.param_id == name,
                    f"{name} (does the vehicle have it?)", timeout_s)
    return reply.param_value


def vector3(text: str) -> tuple[float, float, float]:
    v = tuple(float(x) for x in text.split(","))
    if len(v) != 3 or not all(map(math.isfinite, v)):
        raise ValueError(f"{text!r}: expected three numbers N,E,D")
    return v  # type: ignore[return-value]


def assignment(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise ValueError(f"{text!r}: expected NAME=VALUE")
    return name.strip(), float(value)


def load_profile(path: str) -> list[tuple[float, dict[str, float]]]:
    """[(t_s, {name: value})] from a profile TOML, sorted by time."""
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    steps = []
    for i, row in enumerate(data.get("at", [])):
        if "t_s" not in row or not isinstance(row.get("set"), dict):
            raise ValueError(f"{path}: at[{i}] needs t_s and a set table")
        steps.append((float(row["t_s"]), {k: float(v) for k, v in row["set"].items()}))
    return sorted(steps, key=lambda s: s[0])


def apply(conn, values: dict[str, float]) -> None:
    for name, value in values.items():
        got = set_param(conn, name, value)
        note = "" if math.isclose(got, value, rel_tol=1e-6, abs_tol=1e-6) else "  (refused: kept)"
        print(f"{name} = {got:g}{note}")


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("disturb", "Set wind, turbulence and disturbances, or play a profile.")
    parser.add_argument("--wind-speed", type=float, metavar="M_S", help="mean wind speed, m/s")
    parser.add_argument("--wind-dir", type=float, metavar="DEG", help="direction the wind comes from, deg")
    parser.add_argument("--turbulence", type=float, metavar="M_S", help="Dryden W20 intensity, m/s (0: off)")
    parser.add_argument("--force", type=vector3, metavar="N,E,D", help="disturbance force, N (NED)")
    parser.add_argument("--moment", type=vector3, metavar="N,E,D", help="disturbance moment, N m (NED axes)")
    parser.add_argument("--set", type=assignment, action="append", default=[], metavar="NAME=VALUE",
                        help="any parameter (repeatable)")
    parser.add_argument("--profile", help="a TOML profile of timed parameter sets")
    args = parser.parse_args(argv)
    values = {WIND[k]: getattr(args, k) for k in WIND if getattr(args, k) is not None}
    for names, vec in ((FORCE, args.force), (MOMENT, args.moment)):
        if vec is not None:
            values.update(zip(names, vec))
    values.update(args.set)
    profile = load_profile(args.profile) if args.profile else []
    if not values and not profile:
        parser.error("nothing to set: give an option or --profile")
    conn = connect(args.connect, args.timeout)
    apply(conn, values)
    if profile:
        progress = Progress(profile[-1][0], "profile")
        t0 = None
        try:
            for t_s, step in profile:
                while True:
                    msg = wait_for(conn, ["ATTITUDE", "LOCAL_POSITION_NED"], timeout_s=10.0)
                    now = msg.time_boot_ms / 1000.0
                    t0 = now if t0 is None else t0
                    progress.update(now)
                    if now - t0 >= t_s:
                        break
                apply(conn, step)
        finally:
            progress.close()
    return 0


if __name__ == "__main__":
    run_tool(main)
