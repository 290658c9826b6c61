"""docs/compatibility.md's MAVSDK, QGroundControl and MAVProxy tables stay true where a machine can
check them, without a vehicle process (an in-process Autopilot answers the few protocol checks).

The conventions the doc states in its comment above those sections:

- a row's status is "works", "works differently" or "not supported";
- in a "works" or "works differently" row, every ArduCopter mode named must be one the vehicle
  has (modes.SUPPORTED), every MAV_CMD one it handles (commands.supported_commands(); in a mission
  row, or a fence or rally row, a mission, fence or rally item it takes counts too), every message one
  it handles (HANDLED_MESSAGES) or sends (a ``MAVLink_<name>_message`` the vehicle's code builds);
- in any row, the names after "refused:" must be modes, commands or messages the vehicle refuses
  or does not handle, after "not sent:" messages it never sends, after "absent:" parameters it
  does not have (``PREFIX_*``: none with that prefix); a clause runs to the next ";" or "(";
- text in double quotes is what a program printed, and is not checked;
- the fence, rally, FTP and log rows of each client keep their status, and the vehicle still
  behaves so (MARKERS).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import all as every

from mavhexa.core.autopilot.autopilot import HANDLED_MESSAGES, Autopilot
from mavhexa.core.autopilot.commands import supported_commands
from mavhexa.core.autopilot.geofence import FENCE_COMMANDS
from mavhexa.core.autopilot.missions import COMMANDS as MISSION_ITEM_COMMANDS
from mavhexa.core.autopilot.modes import SUPPORTED
from mavhexa.core.autopilot.params import DEFINITIONS
from tests.autopilot.conftest import Gcs, tree

REPO = Path(__file__).resolve().parents[2]
DOC = (REPO / "docs" / "compatibility.md").read_text()
CLIENTS = ("MAVSDK", "QGroundControl", "MAVProxy")
STATUSES = ("works", "works differently", "not supported")
M = every

MODES = {e.name.removeprefix("COPTER_MODE_") for e in M.enums["COPTER_MODE"].values()} - {"ENUM_END"}
COMMANDS = {e.name.removeprefix("MAV_CMD_") for e in M.enums["MAV_CMD"].values()}
MESSAGES = {k.removeprefix("MAVLINK_MSG_ID_") for k in vars(M) if k.startswith("MAVLINK_MSG_ID_")}

HAS_MODES = {m.name for m in SUPPORTED}
HAS_COMMANDS = {n.removeprefix("MAV_CMD_") for n in supported_commands()}
HAS_ITEMS = {M.enums["MAV_CMD"][c].name.removeprefix("MAV_CMD_")
             for c in (*MISSION_ITEM_COMMANDS, *FENCE_COMMANDS, M.MAV_CMD_NAV_RALLY_POINT)}
HANDLED = set(HANDLED_MESSAGES)
SENT = {name.upper() for path in (REPO / "mavhexa").rglob("*.py")
        for name in re.findall(r"MAVLink_([a-z0-9_]+)_message\b", path.read_text())}
PARAMS = {d.name: d for d in DEFINITIONS}

NAME = re.compile(r"(?<![\w.@/])[A-Z][A-Z0-9_]+\*?(?![\w*])")
CLAUSE = re.compile(r"\b(refused|not sent|absent):([^;(]*)")


def section(client: str) -> str:
    heads = [h for h in re.split(r"\n(?=## )", DOC) if h.startswith(f"## {client}")]
    assert len(heads) == 1, f"one '## {client}' section"
    return heads[0]


def rows(client: str) -> list[tuple[str, str, str]]:
    """(feature, status, notes) of the section's table."""
    out = []
    for line in section(client).splitlines():
        if not line.startswith("| ") or line.startswith("| ---"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        assert len(cells) == 3, line
        out.append(tuple(cells))
    assert out[0][1] == "status", out[0]
    return out[1:]


ALL_ROWS = [(client, *row) for client in CLIENTS for row in rows(client)]
ROW_IDS = [f"{client}: {feature[:40]}" for client, feature, _, _ in ALL_ROWS]


QUOTED = re.compile(r'"[^"]*"')


def names(text: str) -> list[str]:
    return [n.removeprefix("MAV_CMD_") for n in NAME.findall(text)]


def test_the_sections_and_the_dronekit_one_are_there():
    assert "## DroneKit-Python" in DOC
    for client in CLIENTS:
        assert len(rows(client)) >= 10, client


@pytest.mark.parametrize("client, feature, status, notes", ALL_ROWS, ids=ROW_IDS)
def test_a_row_names_only_what_the_vehicle_has(client, feature, status, notes):
    assert status in STATUSES, f"status {status!r}"
    notes = QUOTED.sub('""', notes)
    if status in ("works", "works differently"):
        outside = CLAUSE.sub(";", notes)
        mission_row = bool(re.search(r"mission|\bwp\b|Plan view|fence|rally", feature))
        for name in names(outside):
            if name.endswith("*"):
                continue
            verdicts = []
            if name in MODES:
                verdicts.append(name in HAS_MODES)
            if name in COMMANDS:
                verdicts.append(name in HAS_COMMANDS or (mission_row and name in HAS_ITEMS))
            if name in MESSAGES:
                verdicts.append(name in HANDLED or name in SENT)
            assert not verdicts or any(verdicts), f"{name} is named as working, but the vehicle lacks it"
    for kind, text in CLAUSE.findall(notes):
        listed = names(text)
        assert listed, f"'{kind}:' names nothing"
        for name in listed:
            if kind == "absent":
                prefix = name.removesuffix("*")
                assert not any(p == name or (name.endswith("*") and p.startswith(prefix)) for p in PARAMS), \
                    f"{name} is a parameter now"
                continue
            assert "*" not in name, name
            if kind == "not sent":
                assert name in MESSAGES, f"{name} is no MAVLink message"
                assert name not in SENT, f"{name} is sent now"
                continue
            assert name in MODES | COMMANDS | MESSAGES, f"{name} is no mode, MAV_CMD or message"
            assert name not in HAS_MODES, f"mode {name} is supported now"
            assert name not in HAS_COMMANDS and name not in HAS_ITEMS, f"command {name} is handled now"
            assert name not in HANDLED, f"message {name} is handled now"


# --------------------------------------------------------------------------- the vehicle itself


@pytest.fixture(scope="module")
def ap() -> Autopilot:
    return Autopilot(tree())


@pytest.fixture
def gcs(ap) -> Gcs:
    return Gcs(ap, peer=object())


def capabilities(gcs: Gcs) -> int:
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION).result == 0
    return gcs.last("AUTOPILOT_VERSION").capabilities


def plan_upload_accepted(gcs: Gcs, mission_type: int, capability: int, items: list) -> None:
    """QGC plans it only with the capability; items in QGC's form upload, and come back."""
    assert capabilities(gcs) & capability
    replies = gcs.send(gcs.tx.mission_count_encode(1, 1, len(items), mission_type))
    for it in items:
        [request] = [m for m in replies if m.get_type() == "MISSION_REQUEST"]
        assert (request.seq, request.mission_type) == (it.seq, mission_type)
        replies = gcs.send(it)
    acks = [m for m in replies if m.get_type() == "MISSION_ACK"]
    assert [(a.type, a.mission_type) for a in acks] == [(M.MAV_MISSION_ACCEPTED, mission_type)]
    down = gcs.send(gcs.tx.mission_request_list_encode(1, 1, mission_type))
    assert [m.count for m in down if m.get_type() == "MISSION_COUNT"] == [len(items)]
    gcs.send(gcs.tx.mission_clear_all_encode(1, 1, mission_type))


def _qgc_item(gcs: Gcs, seq: int, mission_type: int, command: int, frame: int, p1: float,
              ne: tuple[float, float], z: float = 0.0):
    lat = int(-35.363261e7 + ne[0] * 90.0)  # about 1 cm per degE7, near enough here
    lon = int(149.165230e7 + ne[1] * 110.0)
    return gcs.tx.mission_item_int_encode(1, 1, seq, frame, command, 0, 0, p1, 0, 0, 0, lat, lon, z,
                                          mission_type)


def fence_accepted(gcs: Gcs) -> None:
    """QGC's GeoFenceManager: vertices and circles in MAV_FRAME_GLOBAL, param1 the vertex count
    or the radius, the breach return point in the relative frame."""
    f, g = M.MAV_MISSION_TYPE_FENCE, M.MAV_FRAME_GLOBAL_INT
    items = [_qgc_item(gcs, i, f, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, g, 3, ne)
             for i, ne in enumerate(((-50, -50), (50, 0), (-50, 50)))]
    items += [_qgc_item(gcs, 3, f, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, g, 10.0, (0, 20)),
              _qgc_item(gcs, 4, f, M.MAV_CMD_NAV_FENCE_RETURN_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                        0, (0, 0), 10.0)]
    plan_upload_accepted(gcs, f, M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE, items)


def rally_accepted(gcs: Gcs) -> None:
    r = M.MAV_MISSION_TYPE_RALLY
    items = [_qgc_item(gcs, 0, r, M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0,
                       (40, 0), 15.0)]
    plan_upload_accepted(gcs, r, M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY, items)


def ftp_refused(gcs: Gcs) -> None:
    assert not capabilities(gcs) & M.MAV_PROTOCOL_CAPABILITY_FTP
    for opcode in (3, 4):  # ListDirectory, OpenFileRO
        request = [0, 0, 0, opcode] + [0] * 247
        replies = gcs.send(gcs.tx.file_transfer_protocol_encode(0, 1, 1, request))
        assert [m.payload[3] for m in replies if m.get_type() == "FILE_TRANSFER_PROTOCOL"] == [129]  # NAK


def logs_empty(gcs: Gcs) -> None:
    replies = gcs.send(gcs.tx.log_request_list_encode(1, 1, 0, 0xFFFF))
    assert [m.num_logs for m in replies if m.get_type() == "LOG_ENTRY"] == [0]


#: per client, a row (by a piece of its first cell), the status it keeps, and what the vehicle does
MARKERS = [
    ("MAVSDK", "`geofence.", "works", fence_accepted),
    ("MAVSDK", "upload_rally_points", "works", rally_accepted),
    ("MAVSDK", "`ftp`", "not supported", ftp_refused),
    ("MAVSDK", "`log_files.", "works differently", logs_empty),
    ("QGroundControl", "GeoFence", "works", fence_accepted),
    ("QGroundControl", "Rally", "works", rally_accepted),
    ("QGroundControl", "Log Download", "works differently", logs_empty),
    ("MAVProxy", "`fence load", "works", fence_accepted),
    ("MAVProxy", "`rally list`, `rally load", "works", rally_accepted),
    ("MAVProxy", "`ftp", "not supported", ftp_refused),
    ("MAVProxy", "`log list", "works differently", logs_empty),
]


@pytest.mark.parametrize("client, marker, status, check", MARKERS,
                         ids=[f"{c}: {m}" for c, m, _, _ in MARKERS])
def test_the_fence_rally_ftp_and_log_rows_still_hold(client, marker, status, check, gcs):
    found = [row for row in rows(client) if marker in row[0]]
    assert len(found) == 1, f"one {client} row with {marker!r}"
    assert found[0][1] == status, found[0]
    check(gcs)


def test_numbers_the_tables_give(gcs):
    text = "\n".join(section(c) for c in CLIENTS)
    for n in re.findall(r"\b(\d+) modes\b", text):
        assert int(n) == len(SUPPORTED), f"{n} modes, the vehicle has {len(SUPPORTED)}"
    gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AVAILABLE_MODES, 1)
    assert gcs.last("AVAILABLE_MODES").number_modes == len(SUPPORTED)
    for total, ints, reals in re.findall(r"(\d+) parameters, (\d+) INT32 and (\d+) REAL32", text):
        assert int(total) == len(PARAMS)
        assert int(ints) == sum(d.integer for d in PARAMS.values())
        assert int(reals) == sum(not d.integer for d in PARAMS.values())
    for n in re.findall(r"Received (\d+) parameters|PARAM_REQUEST_LIST: (\d+) parameters", text):
        assert int("".join(n)) == len(PARAMS)
    for pair in re.findall(r"([A-Z_]+) and ([A-Z_]+) are REAL32 here", text):
        for name in pair:
            assert name in PARAMS and not PARAMS[name].integer, name
    assert "4.6.0" in text
    declared = capabilities(gcs)  # what the QGroundControl section says QGC finds
    for bit in (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2, M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                M.MAV_PROTOCOL_CAPABILITY_MISSION_INT, M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
                M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET):
        assert declared & bit, bit
    assert gcs.last("AUTOPILOT_VERSION").flight_sw_version >> 8 == 0x040600


def test_sticks_from_mavsdk_need_sysid_mygcs(ap):
    """MAVSDK's manual_control row: system 245 is ignored until SYSID_MYGCS is 245."""
    mavsdk = Gcs(ap, peer=object(), sysid=245)
    replies = mavsdk.send(mavsdk.tx.manual_control_encode(1, 0, 0, 500, 0, 0))
    assert any("not SYSID_MYGCS" in t for t in mavsdk.texts(replies))
    mavsdk.set_params(SYSID_MYGCS=245)
    try:
        replies = mavsdk.send(mavsdk.tx.manual_control_encode(1, 0, 0, 500, 0, 0))
        assert not any("SYSID_MYGCS" in t for t in mavsdk.texts(replies))
    finally:
        mavsdk.set_params(SYSID_MYGCS=255)


def test_streams_mavsdk_asks_for(gcs):
    """MAVSDK's imu / odometry / altitude and flight-information rows: SET_MESSAGE_INTERVAL of
    HIGHRES_IMU (``set_rate_imu``) streams it; the others are DENIED."""
    for msg_id in (M.MAVLINK_MSG_ID_ODOMETRY, M.MAVLINK_MSG_ID_ALTITUDE, M.MAVLINK_MSG_ID_FLIGHT_INFORMATION):
        assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 100000).result == M.MAV_RESULT_DENIED
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIGHRES_IMU, 20000).result == 0
    got = [m for m in gcs.run(1.0) if m.get_type() == "HIGHRES_IMU"]
    assert 45 <= len(got) <= 55, len(got)  # 50 Hz
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HIGHRES_IMU, 0).result == 0
    assert not [m for m in gcs.run(0.5) if m.get_type() == "HIGHRES_IMU"]  # the default: on request
