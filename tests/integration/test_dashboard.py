"""The running vehicle behind the dashboard: one parameter registry for the page and MAVLink."""

import asyncio
import json
import socket

from pymavlink import mavutil
from websockets.asyncio.client import connect

from tests.integration.conftest import SPEEDUP, timeout

M = mavutil.mavlink


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dashboard_frames_and_parameters_both_ways(vehicle, client):
    gcs = client()
    port = free_tcp_port()
    v = vehicle("--link", gcs.url, "--speedup", str(SPEEDUP), "--ws", f"127.0.0.1:{port}")
    gcs.heartbeat()

    async def main():
        ws = await connect(f"ws://127.0.0.1:{port}/ws", open_timeout=timeout(5))
        try:
            hello = json.loads(await ws.recv())
            assert hello["type"] == "hello" and hello["rotor_count"] == 6

            async def next_of(kind, cond=lambda m: True):
                while True:
                    m = json.loads(await asyncio.wait_for(ws.recv(), timeout(5)))
                    if m["type"] == kind and cond(m):
                        return m
            frame = await next_of("frame")
            assert frame["mode"] == "STABILIZE" and frame["armed"] is False and frame["battery_v"] > 16
            await ws.send(json.dumps({"type": "set_param", "name": "SIM_WIND_SPD", "value": 4.0, "id": 1}))
            ack = await next_of("ack")
            assert ack["id"] == 1 and ack["value"] == 4.0
            pv = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SIM_WIND_SPD")
            assert pv.param_value == 4.0  # the GCS hears of the page's change
            gcs.m.mav.param_set_send(1, 1, b"SIM_WIND_DIR", 90.0, M.MAV_PARAM_TYPE_REAL32)
            change = await next_of("param", lambda m: m["name"] == "SIM_WIND_DIR")
            assert change["value"] == 90.0  # and the page of the GCS's
            await ws.send(json.dumps({"type": "set_param", "name": "SIM_MASS", "value": 1e6, "id": 2}))
            err = await next_of("error")
            assert err["id"] == 2 and "SIM_MASS" in err["error"]
        finally:
            await ws.close()
    asyncio.run(main())
    rc, err = v.stop()
    assert rc == 0 and f"dashboard http://127.0.0.1:{port}/" in err
