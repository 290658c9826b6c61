"""Upload a mission (QGC .plan or WPL 110) and fly it in AUTO.

    python -m ground_tools.mission FILE [--connect URL] [--no-fly] [--timeout-flight S]

Uses the MAVLink mission protocol (MISSION_COUNT, MISSION_REQUEST_INT / MISSION_REQUEST,
MISSION_ITEM_INT, MISSION_ACK) as QGroundControl does, with item 0 as the home, the
ArduPilot convention; an upload the vehicle cancels (it timed out waiting for us) is started
again. Then, as QGroundControl starts an ArduPilot mission: GUIDED, arm, AUTO, MISSION_START,
and progress by MISSION_ITEM_REACHED until the vehicle has landed and disarmed (or the last
item is reached).
"""

from __future__ import annotations

import sys
import time

from pymavlink import mavutil

from ground_tools.common import command, connect, run_tool, set_mode, tool_parser
from ground_tools.missionfile import Mission, MissionFileError, item_int, load_mission

M = mavutil.mavlink


def upload(conn, mission: Mission, timeout_s: float = 5.0, attempts: int = 3) -> int:
    """Send the mission; returns the number of items sent (home included). Raises on a NACK
    (after ``attempts`` tries if the vehicle keeps cancelling for lack of answers)."""
    home = mission.home or (0.0, 0.0, 0.0)
    items = [item_int(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, (0, 0, 0, 0), *home),
             *mission.items]
    conn.mav.mission_count_send(conn.target_system, conn.target_component, len(items),
                                M.MAV_MISSION_TYPE_MISSION)
    deadline = time.monotonic() + timeout_s + 0.5 * len(items)
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                              blocking=True, timeout=0.5)
        if msg is None or msg.get_srcSystem() != conn.target_system:
            continue
        if msg.get_type() == "MISSION_ACK":
            if msg.type == M.MAV_MISSION_OPERATION_CANCELLED and attempts > 1:
                return upload(conn, mission, timeout_s, attempts - 1)
            if msg.type != M.MAV_MISSION_ACCEPTED:
                name = M.enums["MAV_MISSION_RESULT"][msg.type].name
                raise RuntimeError(f"the vehicle refused the mission: {name}")
            return len(items)
        if not 0 <= msg.seq < len(items):
            raise RuntimeError(f"the vehicle asked for item {msg.seq} of {len(items)}")
        it = items[msg.seq]
        it.target_system, it.target_component, it.seq = conn.target_system, conn.target_component, msg.seq
        conn.mav.send(it)
    raise TimeoutError("the mission upload did not complete")


def fly(conn, n_items: int, timeout_s: float) -> None:
    """GUIDED, arm, AUTO, MISSION_START (ArduCopter arms in GUIDED, not AUTO); print progress
    until landed and disarmed or done."""
    set_mode(conn, "GUIDED")
    if command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
        raise RuntimeError("arming refused")
    set_mode(conn, "AUTO")
    if command(conn, M.MAV_CMD_MISSION_START, 0, 0) != M.MAV_RESULT_ACCEPTED:
        raise RuntimeError("MISSION_START refused")
    armed_seen, ended, deadline = False, False, time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=["MISSION_ITEM_REACHED", "HEARTBEAT", "STATUSTEXT"],
                              blocking=True, timeout=0.5)
        if msg is None or msg.get_srcSystem() != conn.target_system:
            continue
        kind = msg.get_type()
        if kind == "MISSION_ITEM_REACHED":
            print(f"reached item {msg.seq} of {n_items - 1}")
            if msg.seq == n_items - 1:  # the end: the next HEARTBEAT says if it landed (LAND, RTL)
                ended, deadline = True, min(deadline, time.monotonic() + 2.0)
        elif kind == "STATUSTEXT":
            print(f"vehicle: {msg.text}")
        else:
            armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            if armed_seen and not armed:
                print("landed and disarmed")
                return
            if ended:
                return
            armed_seen |= armed
    if not ended:
        raise TimeoutError(f"the mission did not finish within {timeout_s:g} s")


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("mission", "Upload a .plan or WPL 110 mission and fly it in AUTO.")
    parser.add_argument("file", help="a QGC .plan or QGC WPL 110 file")
    parser.add_argument("--no-fly", action="store_true", help="upload only")
    parser.add_argument("--timeout-flight", type=float, default=600.0, metavar="S",
                        help="wall seconds to wait for the mission to finish (default 600)")
    args = parser.parse_args(argv)
    try:
        mission = load_mission(args.file)
    except MissionFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    conn = connect(args.connect, args.timeout)
    n = upload(conn, mission)
    print(f"uploaded {n - 1} items (plus home)")
    if not args.no_fly:
        fly(conn, n, args.timeout_flight)
    return 0


if __name__ == "__main__":
    run_tool(main)
