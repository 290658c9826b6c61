"""Parameters, message rates, REQUEST_MESSAGE, MAVLink 1, bad input and two instances,
each against a real vehicle process."""

import math
import socket
import time

from pymavlink import mavutil
from pymavlink.dialects.v10 import ardupilotmega as mavlink1

from tests.integration.conftest import SPEEDUP, Client, free_udp_port, timeout

M = mavutil.mavlink


def test_parameter_round_trip_and_persistence(vehicle, client, tmp_path):
    parm = tmp_path / "vehicle.parm"
    gcs = client()
    v = vehicle("--link", gcs.url, "--speedup", str(SPEEDUP), "--params", str(parm))
    gcs.heartbeat()
    gcs.m.mav.param_request_list_send(1, 1)
    values = {}
    end = time.monotonic() + timeout(10)
    while time.monotonic() < end:
        m = gcs.m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if m is not None:
            values[m.param_index] = m
            if len(values) == m.param_count:
                break
    count = next(iter(values.values())).param_count
    assert sorted(values) == list(range(count)) and count > 100
    names = {m.param_id for m in values.values()}
    assert {"SIM_WIND_SPD", "SMC_Z_K", "FS_GCS_ENABLE", "RTL_ALT", "ARMING_CHECK"} <= names

    gcs.m.mav.param_set_send(1, 1, b"SIM_WIND_SPD", 6.5, M.MAV_PARAM_TYPE_REAL32)
    pv = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SIM_WIND_SPD")
    assert pv.param_value == 6.5 and pv.param_count == count
    gcs.m.mav.param_set_send(1, 1, b"SIM_WIND_SPD", math.nan, M.MAV_PARAM_TYPE_REAL32)
    pv = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SIM_WIND_SPD")
    assert pv.param_value == 6.5
    gcs.recv("STATUSTEXT", cond=lambda m: "SIM_WIND_SPD" in m.text)
    gcs.m.mav.param_request_read_send(1, 1, b"SIM_WIND_SPD", -1)
    assert gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SIM_WIND_SPD").param_value == 6.5
    v.stop()
    assert "SIM_WIND_SPD 6.5" in parm.read_text()

    gcs2 = client()
    vehicle("--link", gcs2.url, "--speedup", str(SPEEDUP), "--params", str(parm))
    gcs2.heartbeat()
    gcs2.m.mav.param_request_read_send(1, 1, b"SIM_WIND_SPD", -1)
    assert gcs2.recv("PARAM_VALUE", cond=lambda m: m.param_id == "SIM_WIND_SPD").param_value == 6.5


def sim_period_ms(gcs, mtype, n=15):
    """The median spacing of ``mtype`` in simulation time (time_boot_ms)."""
    stamps = [gcs.recv(mtype).time_boot_ms for _ in range(n)]
    gaps = sorted(b - a for a, b in zip(stamps, stamps[1:]))
    return gaps[len(gaps) // 2]


def test_set_message_interval_and_request_message(vehicle, client):
    gcs = client()
    vehicle("--link", gcs.url, "--speedup", "2")
    gcs.heartbeat()
    assert sim_period_ms(gcs, "LOCAL_POSITION_NED") == 100
    ack = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20000)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    gcs.recv("LOCAL_POSITION_NED")
    assert sim_period_ms(gcs, "LOCAL_POSITION_NED", 30) == 20
    gcs.m.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_ALL, 4, 1)  # as MAVProxy does
    time.sleep(0.2)
    assert sim_period_ms(gcs, "LOCAL_POSITION_NED", 30) == 20        # explicit rate kept
    assert sim_period_ms(gcs, "GLOBAL_POSITION_INT", 8) == 250       # the group follows

    ack = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    ver = gcs.recv("AUTOPILOT_VERSION")
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
    home = gcs.recv("HOME_POSITION")
    assert home.latitude == round(-35.363261e7) and home.altitude == 584000


def test_bad_input_leaves_the_vehicle_up_and_answering(vehicle):
    port = free_udp_port()
    v = vehicle("--link", f"udpin:127.0.0.1:{port}", "--speedup", str(SPEEDUP))
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        hb_sent = gcs.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        end = time.monotonic() + timeout(15)
        hb = None
        while hb is None and time.monotonic() < end:  # udpin: it answers once it hears us
            gcs.mav.send(hb_sent)
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        assert hb is not None
        good = gcs.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        frame = bytes(good.pack(gcs.mav))
        garbage = [b"", b"\x00" * 300, b"\xfd" * 280, frame[:-3], frame[:7] + b"\xff" * 40,
                   bytes(range(256)), frame[:5] + bytes([frame[5] ^ 0x55]) + frame[6:]]
        for _ in range(20):
            for g in garbage:
                raw.sendto(g, ("127.0.0.1", port))
        # wrong target system: ignored, no ACK, not armed
        gcs.mav.command_long_send(42, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        # NaN set points: refused
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
        for _ in range(50):
            gcs.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                       math.nan, 0, math.inf, 0, 0, 0, 0, 0, 0, 0, 0)
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, math.nan)
        acks = []
        end = time.monotonic() + timeout(5)
        while time.monotonic() < end and len(acks) < 2:
            m = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
            if m is not None:
                acks.append(m)
        assert [(a.command, a.result) for a in acks] == [(M.MAV_CMD_DO_SET_MODE, 0),
                                                          (M.MAV_CMD_NAV_TAKEOFF, M.MAV_RESULT_DENIED)]
        # still alive, still answering, position finite, not armed by the wrong-target command
        gcs.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_HOME_POSITION,
                                  0, 0, 0, 0, 0, 0)
        assert gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=timeout(5)).result == 0
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=timeout(5))
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        pos = gcs.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=timeout(5))
        assert all(math.isfinite(x) for x in (pos.x, pos.y, pos.z))
    finally:
        raw.close()
        gcs.close()
    rc, err = v.stop()
    assert rc == 0 and " 0 malformed" not in err and "malformed" in err, err


def test_mavlink1_client_is_answered_in_mavlink1(vehicle):
    port = free_udp_port()
    vehicle("--link", f"udpin:127.0.0.1:{port}", "--speedup", str(SPEEDUP))
    mav = mavlink1.MAVLink(None, 255, 190)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(0.5)
        cmd = mav.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_HOME_POSITION,
                                      0, 0, 0, 0, 0, 0).pack(mav)
        assert cmd[0] == 0xFE
        end = time.monotonic() + timeout(15)
        while time.monotonic() < end:
            s.sendto(cmd, ("127.0.0.1", port))
            try:
                data = s.recv(2048)
            except TimeoutError:
                continue
            msgs = mavlink1.MAVLink(None, 255, 190).parse_buffer(data) or []
            if any(m.get_type() == "COMMAND_ACK" for m in msgs):
                assert data[0] == 0xFE
                return
        raise AssertionError("no MAVLink 1 COMMAND_ACK")


def test_two_vehicles_side_by_side_with_instance(vehicle):
    """--instance N sends to 14550+10N and 14540+10N with sysid N+1. (So instance N+1's API
    port is instance N's GCS port: a client there sees both, told apart by sysid, as QGC on
    14550 sees every PX4 instance.)"""
    for n in range(37, 90, 3):  # instances whose GCS ports are free on this machine
        try:
            clients = [Client(14550 + 10 * n), Client(14550 + 10 * (n + 1))]
            break
        except OSError:
            continue
    try:
        for i in (n, n + 1):
            vehicle("--instance", str(i), "--speedup", str(SPEEDUP))
        for i, c in zip((n, n + 1), clients):
            hb = c.recv("HEARTBEAT", 15, cond=lambda h, sysid=i + 1: h.get_srcSystem() == sysid)
            assert hb.type == M.MAV_TYPE_HEXAROTOR
            c.m.mav.command_long_send(i + 1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = c.recv("COMMAND_ACK", cond=lambda a, sysid=i + 1: a.get_srcSystem() == sysid)
            assert ack.result == 0
            c.recv("HEARTBEAT", cond=lambda h, sysid=i + 1: h.get_srcSystem() == sysid
                   and h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        # instance n+1's API port is instance n's GCS port: both are heard there
        seen = {clients[0].recv("HEARTBEAT").get_srcSystem() for _ in range(8)}
        assert seen == {n + 1, n + 2}
    finally:
        for c in clients:
            c.close()
