"""Record a telemetry log (tlog) from any MAVLink link.

    python -m ground_tools.record --out flight.tlog [--connect URL] [--seconds S] [--rate HZ]

The tlog is the standard format (MAVProxy, QGroundControl, pymavlink): each message as an
8-byte big-endian microsecond timestamp (wall clock) followed by its raw frame.
Recording stops after ``--seconds`` of vehicle time, or on Ctrl-C; the file is flushed once a
second, so a killed recorder leaves everything up to the last second readable.
"""

from __future__ import annotations

import struct
import time

from pymavlink import mavutil

from ground_tools.common import Progress, connect, run_tool, tool_parser


def main(argv: list[str] | None = None) -> int:
    parser = tool_parser("record", "Record a tlog from any MAVLink link.")
    parser.add_argument("--out", required=True, help="the tlog file to write")
    parser.add_argument("--seconds", type=float, default=None,
                        help="stop after this much vehicle time (default: until Ctrl-C)")
    parser.add_argument("--rate", type=int, default=10,
                        help="ask for all streams at this rate, Hz (REQUEST_DATA_STREAM); 0 asks nothing")
    args = parser.parse_args(argv)
    conn = connect(args.connect, args.timeout)
    log = open(args.out, "wb")
    if args.rate > 0:
        conn.mav.request_data_stream_send(conn.target_system, conn.target_component,
                                          mavutil.mavlink.MAV_DATA_STREAM_ALL, args.rate, 1)
    progress = Progress(args.seconds or 0.0, "record")
    count, start, last_flush = 0, None, time.monotonic()
    try:
        while True:
            msg = conn.recv_match(blocking=True, timeout=0.5)
            if time.monotonic() - last_flush > 1.0:
                log.flush()
                last_flush = time.monotonic()
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            log.write(struct.pack(">Q", int(time.time() * 1e6)) + msg.get_msgbuf())
            count += 1
            boot_ms = getattr(msg, "time_boot_ms", None)
            if boot_ms is not None and msg.get_srcSystem() == conn.target_system:
                start = boot_ms if start is None else start
                progress.update(boot_ms / 1000.0)
                if args.seconds is not None and (boot_ms - start) / 1000.0 >= args.seconds:
                    break
    except KeyboardInterrupt:
        pass
    finally:
        progress.close()
        log.close()
    print(f"recorded {count} messages to {args.out}")
    return 0


if __name__ == "__main__":
    run_tool(main)
