"""Fly a schedule of altitude, position and yaw steps; the paper's scenario by default.

    python -m ground_tools.steps [--connect URL] [--step T,ALT,YAW[,N,E]]... [--seconds S] [--stay]

Each ``--step`` is in force from T vehicle seconds after take-off. Without ``--step`` the
schedule is the paper scenario's (``ground_tools.paper_scenario.SCHEDULE``).
"""

from __future__ import annotations

import argparse

from ground_tools.common import arm_and_takeoff, connect, fly_schedule, land_and_disarm, run_tool, tool_parser
from ground_tools.paper_scenario import SCHEDULE


def parse_step(text: str) -> tuple[float, float, float, float, float]:
    """'T,ALT,YAW[,N,E]' -> (t_s, north_m, east_m, alt_m, yaw_deg)."""
    try:
        v = [float(x) for x in text.split(",")]
        if len(v) not in (3, 5):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected T,ALT,YAW or T,ALT,YAW,N,E") from None
    t, alt, yaw, *ne = v
    north, east = ne or (0.0, 0.0)
    return (t, north, east, alt, yaw)


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("steps", "Fly altitude/yaw steps (default: the paper's).")
    parser.add_argument("--step", type=parse_step, action="append", metavar="T,ALT,YAW[,N,E]",
                        help="a set point from T s on (repeatable)")
    parser.add_argument("--seconds", type=float, default=None,
                        help="flight length after take-off, vehicle s (default: last step + 15)")
    parser.add_argument("--stay", action="store_true", help="stay in the air at the end")
    args = parser.parse_args(argv)
    schedule = sorted(args.step) if args.step else list(SCHEDULE)
    if schedule[0][0] > 0.0:
        schedule.insert(0, (0.0, 0.0, 0.0, schedule[0][3], 0.0))
    duration = args.seconds if args.seconds is not None else schedule[-1][0] + 15.0
    conn = connect(args.connect, args.timeout)
    arm_and_takeoff(conn, schedule[0][3])
    track = fly_schedule(conn, schedule, duration, "steps")
    last = track[-1]
    print(f"end: N {last.x:.2f} E {last.y:.2f} altitude {-last.z:.2f} m")
    if not args.stay:
        land_and_disarm(conn)
    return 0


if __name__ == "__main__":
    run_tool(main)
