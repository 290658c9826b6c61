"""Arm, take off and hold an altitude and heading, then land.

    python -m ground_tools.hover [--connect URL] [--alt 10] [--yaw 0] [--seconds 30] [--stay]
"""

from __future__ import annotations

from ground_tools.common import arm_and_takeoff, connect, fly_schedule, land_and_disarm, run_tool, tool_parser


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("hover", "Arm, take off, hold an altitude and yaw, land.")
    parser.add_argument("--alt", type=float, default=10.0, help="altitude above home, m (default 10)")
    parser.add_argument("--yaw", type=float, default=0.0, help="heading, deg (default 0)")
    parser.add_argument("--seconds", type=float, default=30.0, help="hold time, vehicle s (default 30)")
    parser.add_argument("--stay", action="store_true", help="stay in the air at the end")
    args = parser.parse_args(argv)
    conn = connect(args.connect, args.timeout)
    arm_and_takeoff(conn, args.alt)
    track = fly_schedule(conn, [(0.0, 0.0, 0.0, args.alt, args.yaw)], args.seconds, "hover")
    last = track[-1]
    print(f"held: altitude {-last.z:.2f} m (set {args.alt:.2f}), position N {last.x:.2f} E {last.y:.2f} m")
    if not args.stay:
        land_and_disarm(conn)
        print("landed and disarmed")
    return 0


if __name__ == "__main__":
    run_tool(main)
