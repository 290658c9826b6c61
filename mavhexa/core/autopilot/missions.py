"""Missions, pure: the MAVLink mission protocol (vehicle side) and AUTO's mission runner.

:class:`Missions` speaks the protocol for MAV_MISSION_TYPE_MISSION. Item 0 is home, as in
ArduPilot: an uploaded item 0 is accepted unchecked and ignored, a downloaded one is the
current home (MAV_FRAME_GLOBAL, AMSL). The stored items are 1..n.

- Upload: MISSION_COUNT, then the vehicle asks for items 0..count-1 with MISSION_REQUEST, as
  ArduPilot does (``MissionItemProtocol::queued_request_send``), and takes MISSION_ITEM_INT or
  MISSION_ITEM in reply, then MISSION_ACK: DroneKit answers MISSION_REQUEST only; QGC, MAVSDK
  (with an ArduPilot vehicle) and MAVProxy answer it with MISSION_ITEM_INT. Each item is
  checked when it arrives for what can never be flown (:func:`check_item`: the command, the
  frame, parameters, latitude and longitude); the first bad one ends the upload with its
  MAV_MISSION_* error. Altitudes and distances are judged when the item is flown
  (:func:`check_flight`), as ArduPilot stores what it is sent. The new mission replaces the stored one only when complete,
  so a failed upload leaves the old one as it was. An item out of sequence is dropped (after
  a later one the expected item is asked for again at once; an earlier one is a repeat). An
  item not sent within ITEM_TIMEOUT_S is asked for again, RETRIES times; then the upload is
  cancelled with MAV_MISSION_OPERATION_CANCELLED (the MAVLink mission protocol's timeouts).
  While one peer uploads, another's MISSION_COUNT or items get MAV_MISSION_DENIED; the
  uploader's own MISSION_COUNT restarts it, its MISSION_ACK cancels it.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT (n + 1); MISSION_REQUEST_INT -> MISSION_ITEM_INT,
  MISSION_REQUEST -> MISSION_ITEM, for any item at any time (no state: the ground station
  times out and repeats).
- MISSION_CLEAR_ALL, or an upload of 0 items (or of home alone), leaves only home.
- A MISSION_ITEM(_INT) with ``current`` 2 is a GUIDED go-to (DroneKit's ``simple_goto``), with
  ``current`` 3 a GUIDED altitude change, as in ArduPilot: answered with MISSION_ACK
  (MAV_MISSION_ACCEPTED, or MAV_MISSION_ERROR outside GUIDED or for a target refused), at any
  time, whether an upload is under way or not; neither touches the stored mission.
- The fence (MAV_MISSION_TYPE_FENCE) and the rally points (MAV_MISSION_TYPE_RALLY) go the same
  way, each with its own upload, and without a home item: their items are 0..n-1. A fence item
  is an inclusion or exclusion polygon vertex or circle, or a return point
  (:func:`geofence.item_error` checks it: a circle of radius <= 0 is MAV_MISSION_INVALID_PARAM1);
  the upload as a whole is checked at its end (a polygon's vertices together and as many as
  its param1 says: else MAV_MISSION_ERROR), and then the geofence flies with it. A rally point
  is NAV_RALLY_POINT in a global frame; RTL uses the nearest (``Autopilot.rtl_destination``).
  MISSION_CLEAR_ALL with MAV_MISSION_TYPE_ALL clears all three.

:class:`MissionRunner` flies the mission in AUTO (it is the ModeMachine's navigator), one item
after another, and broadcasts MISSION_ITEM_REACHED as each completes and MISSION_CURRENT when
the current item changes (queued; :meth:`Missions.poll` and :meth:`Missions.handle` send
them). Time is simulation time (the guidance steps' dt).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot import commands, geofence
from mavhexa.core.autopilot.modes import TAKEOFF_DONE_M, TAKEOFF_MAX_M, TAKEOFF_MIN_M, GuidedRequest, Mode
from mavhexa.core.autopilot.setpoints import AMSL_FRAMES, GLOBAL_FRAMES, RELATIVE_FRAMES, global_position_ned
from mavhexa.core.autopilot.telemetry import (
    MISSION_MODE_ACTIVE,
    MISSION_MODE_SUSPENDED,
    UINT16_MAX,
    MissionStatus,
    mission_current_message,
)
from mavhexa.core.frames import wrap_pi

if TYPE_CHECKING:
    from mavhexa.core.autopilot.modes import ModeMachine
    from mavhexa.core.autopilot.params import AutopilotSettings

M = mavlink
Out = tuple[Any, Any]  # (peer, message)
Vec3 = tuple[float, float, float]

ITEM_TIMEOUT_S = 0.25   # an item not sent within this is asked for again (MAVLink: 250 ms)
GUIDED_GOTO, GUIDED_ALTITUDE = 2, 3  # MISSION_ITEM.current: a GUIDED target, not a mission item
RETRIES = 5             # asked for again this many times, then the upload is cancelled
MAX_ITEMS = 1000        # items in a mission, home included
WP_RADIUS_M = 2.0       # acceptance radius when an item gives 0 (ArduCopter's WPNAV_RADIUS)
YAW_DONE_RAD = math.radians(2.0)  # CONDITION_YAW is done within this of the heading
INT32_MAX = 2**31 - 1
LAT_MAX_E7, LON_MAX_E7 = 900_000_000, 1_800_000_000

MISSION, FENCE, RALLY, ALL_TYPES = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE,
                                    M.MAV_MISSION_TYPE_RALLY, M.MAV_MISSION_TYPE_ALL)
POSITION_FRAMES = AMSL_FRAMES | RELATIVE_FRAMES
ANY_FRAMES = POSITION_FRAMES | {M.MAV_FRAME_MISSION}  # for items without a position
NAV_COMMANDS = frozenset((M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME, M.MAV_CMD_NAV_TAKEOFF,
                          M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH))
ENDED_BY_LANDING = frozenset((M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH))


# --------------------------------------------------------------------------- items


def _int32(value: float) -> int:
    """A legacy float coordinate as an int32 (INT32_MAX, which no check accepts, if it is not one)."""
    return int(round(value)) if math.isfinite(value) and abs(value) < INT32_MAX else INT32_MAX


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One item (of a mission, fence or rally list) as MISSION_ITEM_INT carries it: ``x``, ``y`` latitude and longitude in degE7 in
    global frames; ``z`` metres (altitude in the frame); ``p1..p4`` as sent."""

    seq: int
    frame: int
    command: int
    autocontinue: int
    p1: float
    p2: float
    p3: float
    p4: float
    x: int
    y: int
    z: float

    @classmethod
    def from_message(cls, msg: Any) -> MissionItem:
        """MISSION_ITEM_INT as it is; a legacy MISSION_ITEM's degrees scaled to degE7."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1.0
            x, y = _int32(x * scale), _int32(y * scale)
        return cls(msg.seq, msg.frame, msg.command, msg.autocontinue, msg.param1, msg.param2,
                   msg.param3, msg.param4, x, y, msg.z)

    def message(self, target: tuple[int, int], legacy: bool, current: bool, mission_type: int = MISSION) -> Any:
        """This item of list ``mission_type`` as MISSION_ITEM_INT, or as MISSION_ITEM (degrees)
        when ``legacy``."""
        x: float = self.x
        y: float = self.y
        kind = M.MAVLink_mission_item_int_message
        if legacy:
            scale = 1e-7 if self.frame in GLOBAL_FRAMES else 1.0
            x, y, kind = x * scale, y * scale, M.MAVLink_mission_item_message
        return kind(target[0], target[1], self.seq, self.frame, self.command, int(current),
                    self.autocontinue, self.p1, self.p2, self.p3, self.p4, x, y, self.z, mission_type)


def home_item(home: tuple[float, float, float]) -> MissionItem:
    """Item 0: home (lat, lon deg, alt m AMSL) as a waypoint in MAV_FRAME_GLOBAL."""
    return MissionItem(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 1, 0.0, 0.0, 0.0, 0.0,
                       int(round(home[0] * 1e7)), int(round(home[1] * 1e7)), home[2])


def item_position_ned(item: MissionItem, default_ned_m: Vec3, origin, home) -> Vec3:
    """The NED target (m) of a positional item: latitude and longitude both 0 keep
    ``default_ned_m``'s north and east, altitude 0 its down (ArduCopter's rule)."""
    keep_xy, keep_z = item.x == 0 and item.y == 0, item.z == 0.0
    lat, lon = (home[0], home[1]) if keep_xy else (item.x * 1e-7, item.y * 1e-7)
    ned = global_position_ned(item.frame, lat, lon, 0.0 if keep_z else item.z, origin, home)
    return (default_ned_m[0] if keep_xy else ned[0], default_ned_m[1] if keep_xy else ned[1],
            default_ned_m[2] if keep_z else ned[2])


class MissionHost(Protocol):
    """What the mission protocol and the runner use of the vehicle (the Autopilot is one):
    the time, where home and the origin are (geodetic (lat, lon deg, alt m AMSL); home also in
    NED, m), the settings, the modes to fly, the fence to give its zones, a GUIDED target, a
    command run as COMMAND_LONG would run it, and a STATUSTEXT."""

    time_s: float
    origin: tuple[float, float, float]
    home: tuple[float, float, float]
    home_ned_m: Vec3
    modes: ModeMachine
    geofence: geofence.Geofence

    @property
    def settings(self) -> AutopilotSettings: ...

    def guided(self, req: GuidedRequest) -> tuple[int, str]: ...

    def run_command(self, cmd: commands.Command) -> commands.Reply: ...

    def notify(self, severity: int, text: str) -> None: ...


class ItemRefused(ValueError):
    """An item the vehicle will not fly: ``result`` is the MAV_MISSION_* error, the message why."""

    def __init__(self, result: int, text: str) -> None:
        super().__init__(text)
        self.result = result


def _nonneg(v: float) -> bool:
    return math.isfinite(v) and v >= 0.0


def _finite_or_nan(v: float) -> bool:
    return not math.isinf(v)


def _one_of(*values: float):
    return lambda v: v in values


def _angle(v: float) -> bool:
    return math.isfinite(v) and 0.0 <= v <= 360.0


#: the commands a mission may hold: (takes a position, checks of param1..4: (test, what) or None)
COMMANDS: dict[int, tuple[bool, tuple[Any, Any, Any, Any]]] = {
    M.MAV_CMD_NAV_WAYPOINT: (True, ((_nonneg, "hold time must be >= 0 s"),
                                    (_nonneg, "acceptance radius must be >= 0 m"), None,
                                    (_finite_or_nan, "yaw must be finite, or NaN to keep it"))),
    M.MAV_CMD_NAV_LOITER_TIME: (True, ((_nonneg, "loiter time must be >= 0 s"), None, None, None)),
    M.MAV_CMD_NAV_TAKEOFF: (True, (None, None, None, None)),
    M.MAV_CMD_NAV_LAND: (True, (None, None, None, None)),
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: (False, (None, None, None, None)),
    M.MAV_CMD_DO_CHANGE_SPEED: (False, ((_one_of(0, 1, 2, 3), "speed type must be 0..3"),
                                        (math.isfinite, "speed must be finite"), None, None)),
    M.MAV_CMD_CONDITION_YAW: (False, ((_angle, "angle must be 0..360 deg"), None,
                                      (_one_of(-1, 0, 1), "direction must be -1, 0 or 1"),
                                      (math.isfinite, "relative must be finite (0 absolute, else relative)"))),
    M.MAV_CMD_CONDITION_CHANGE_ALT: (True, ((_finite_or_nan, "climb rate must be finite"), None, None, None)),
    M.MAV_CMD_DO_FENCE_ENABLE: (False, ((_one_of(0, 1, 2), "must be 0 disable, 1 enable, 2 disable the floor"),
                                        None, None, None)),
    M.MAV_CMD_CONDITION_DELAY: (False, ((_nonneg, "delay must be >= 0 s"), None, None, None)),
    M.MAV_CMD_DO_SET_ROI: (True, ((_one_of(0, M.MAV_ROI_LOCATION), "ROI mode must be 0 or 3 (location)"),
                                  None, None, None)),
    M.MAV_CMD_DO_SET_ROI_LOCATION: (True, (None, None, None, None)),
    M.MAV_CMD_DO_SET_ROI_NONE: (False, (None, None, None, None)),
}
PARAM_ERRORS = (M.MAV_MISSION_INVALID_PARAM1, M.MAV_MISSION_INVALID_PARAM2,
                M.MAV_MISSION_INVALID_PARAM3, M.MAV_MISSION_INVALID_PARAM4)


def command_name(command: int) -> str:
    entry = M.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(command)


def check_item(item: MissionItem) -> None:
    """Raise ItemRefused if ``item`` (seq >= 1) can never be flown: an unknown command or frame,
    a bad parameter, a latitude or longitude out of range, a non-finite altitude. What depends
    on where home is waits for :func:`check_flight`."""
    spec = COMMANDS.get(item.command)
    if spec is None:
        raise ItemRefused(M.MAV_MISSION_UNSUPPORTED, f"command {command_name(item.command)} is not supported")
    positional, checks = spec
    if item.frame not in (POSITION_FRAMES if positional else ANY_FRAMES):
        also = "" if positional else ", or MISSION"
        raise ItemRefused(M.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame} is not supported "
                          f"(GLOBAL or GLOBAL_RELATIVE_ALT, and their _INT forms{also})")
    for value, check, error in zip((item.p1, item.p2, item.p3, item.p4), checks, PARAM_ERRORS):
        if check is not None and not check[0](value):
            raise ItemRefused(error, check[1])
    if positional:
        check_latlon(item)
        if not math.isfinite(item.z):
            raise ItemRefused(M.MAV_MISSION_INVALID_PARAM7, "altitude must be finite")


def check_latlon(item: MissionItem) -> None:
    """Raise ItemRefused if the item's latitude or longitude (degE7) is out of range."""
    if not abs(item.x) <= LAT_MAX_E7:
        raise ItemRefused(M.MAV_MISSION_INVALID_PARAM5_X, "latitude out of range")
    if not abs(item.y) <= LON_MAX_E7:
        raise ItemRefused(M.MAV_MISSION_INVALID_PARAM6_Y, "longitude out of range")


def check_flight(item: MissionItem, host: MissionHost) -> None:
    """Raise ItemRefused if a positional ``item`` cannot be flown from here: a takeoff altitude
    outside TAKEOFF_MIN_M..TAKEOFF_MAX_M above home, a target under the ground or beyond
    GUID_DIST_MAX from home (judged when the item starts: home may move)."""
    if not COMMANDS[item.command][0]:
        return
    home_ned = host.home_ned_m
    ned = item_position_ned(item, home_ned, host.origin, host.home)
    if item.command == M.MAV_CMD_NAV_TAKEOFF:
        height = home_ned[2] - ned[2]
        if not TAKEOFF_MIN_M <= height <= TAKEOFF_MAX_M:
            raise ItemRefused(M.MAV_MISSION_INVALID_PARAM7, f"takeoff altitude {height:.1f} m is "
                              f"not {TAKEOFF_MIN_M:g}..{TAKEOFF_MAX_M:g} m above home")
        ned = (home_ned[0], home_ned[1], ned[2])  # a takeoff goes straight up
    elif item.command == M.MAV_CMD_NAV_LAND:
        ned = (ned[0], ned[1], home_ned[2])       # a landing's altitude is the ground's
    elif ned[2] > 0.0:
        raise ItemRefused(M.MAV_MISSION_INVALID_PARAM7, "altitude below the ground")
    dist = math.dist(ned, home_ned)
    limit = host.settings.nav.max_dist_m
    if dist > limit:
        raise ItemRefused(M.MAV_MISSION_INVALID, f"{dist:.0f} m from home is beyond GUID_DIST_MAX "
                          f"{limit:.0f} m")


# --------------------------------------------------------------------------- the protocol


def _mission_type(msg: Any) -> int:
    return getattr(msg, "mission_type", MISSION)  # MAVLink 1: missions only


def _source(msg: Any) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()


def _ack(target: tuple[int, int], result: int, mission_type: int = MISSION) -> Any:
    return M.MAVLink_mission_ack_message(target[0], target[1], result, mission_type)


def check_rally_item(item: MissionItem) -> None:
    """Raise ItemRefused unless ``item`` is a rally point ArduPilot would store: NAV_RALLY_POINT
    in a global frame, latitude and longitude in range, an altitude that fits its int16 metres."""
    if item.command != M.MAV_CMD_NAV_RALLY_POINT:
        raise ItemRefused(M.MAV_MISSION_UNSUPPORTED, f"command {command_name(item.command)} is not a rally point")
    if item.frame not in POSITION_FRAMES:
        raise ItemRefused(M.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {item.frame} is not supported "
                          "(GLOBAL or GLOBAL_RELATIVE_ALT, and their _INT forms)")
    check_latlon(item)
    if not -32768.0 <= item.z <= 32767.0:
        raise ItemRefused(M.MAV_MISSION_INVALID_PARAM7, "altitude out of range")


def check_fence_item(item: MissionItem) -> None:
    """Raise ItemRefused for a fence item :func:`geofence.item_error` refuses, or whose
    latitude or longitude is out of range."""
    error = geofence.item_error(item)
    if error is not None:
        raise ItemRefused(*error)
    check_latlon(item)


def check_fence(items: tuple[MissionItem, ...]) -> None:
    """Raise ItemRefused (MAV_MISSION_ERROR) for a fence :func:`geofence.sequence_error` refuses."""
    error = geofence.sequence_error(items)
    if error is not None:
        raise ItemRefused(M.MAV_MISSION_ERROR, error)


@dataclass(frozen=True)
class ListKind:
    """One of the three lists the protocol carries: how its items are named and checked.
    ``home``: item 0 is home, sent on download and skipped on upload (missions only)."""

    name: str
    home: bool
    check_item: Callable[[MissionItem], None]
    check_all: Callable[[tuple[MissionItem, ...]], None] = lambda items: None


KINDS = {MISSION: ListKind("Mission", True, check_item), FENCE: ListKind("Fence", False, check_fence_item,
                                                                          check_fence),
         RALLY: ListKind("Rally", False, check_rally_item)}


@dataclass
class _Upload:
    peer: Any
    source: tuple[int, int]  # the uploader's system and component
    kind: int                # MAV_MISSION_TYPE_*
    count: int
    requested_s: float
    items: list[MissionItem] = field(default_factory=list)
    retries: int = 0


class Missions:
    """The mission protocol for the mission, the fence and the rally points; ``runner`` flies
    the mission. Each list has its own upload, so a fence may follow a mission at once."""

    def __init__(self, host: MissionHost) -> None:
        self.host = host
        self.lists: dict[int, tuple[MissionItem, ...]] = {kind: () for kind in KINDS}
        self.runner = MissionRunner(host)
        self.counters = {"uploads": 0, "refused": 0, "cancelled": 0, "re_requests": 0}
        self._uploads: dict[int, _Upload] = {}
        self._done: dict[int, tuple[Any, tuple[int, int], int]] = {}  # last upload: peer, source, seq
        self._rally_ned: tuple[Vec3, ...] | None = None  # the rally points in NED, cached
        self._handlers = {
            "MISSION_COUNT": self._on_count, "MISSION_ITEM": self._on_item,
            "MISSION_ITEM_INT": self._on_item, "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST": self._on_request, "MISSION_REQUEST_INT": self._on_request,
            "MISSION_ACK": self._on_ack, "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
        }

    @property
    def items(self) -> tuple[MissionItem, ...]:
        """The mission (items 1..n)."""
        return self.lists[MISSION]

    @property
    def uploading(self) -> bool:
        return bool(self._uploads)

    @property
    def idle(self) -> bool:
        """Nothing for :meth:`poll` to do: no news from the runner, no upload under way."""
        return not self._uploads and not self.runner.has_news

    def rally_points_ned_m(self) -> tuple[Vec3, ...]:
        """The rally points (NED, m; their altitudes in their frames)."""
        if self._rally_ned is None:
            host = self.host
            self._rally_ned = tuple(item_position_ned(item, host.home_ned_m, host.origin, host.home)
                                    for item in self.lists[RALLY])
        return self._rally_ned

    def handle(self, msg: Any, peer: Any) -> list[Out]:
        """One mission-protocol message from ``peer``; the replies (and the runner's news)."""
        return self._handlers[msg.get_type()](msg, peer) + self.runner.drain()

    def poll(self) -> list[Out]:
        """Per tick unless :attr:`idle`, before the telemetry: the runner's news (so
        MISSION_ITEM_REACHED of a LAND comes before the disarmed HEARTBEAT), then an item asked
        for again or an upload given up."""
        out = self.runner.drain()
        now = self.host.time_s
        for kind, up in list(self._uploads.items()):
            if now < up.requested_s:  # time went back (a simulation reset)
                up.requested_s = now
            if now - up.requested_s < ITEM_TIMEOUT_S - 1e-9:
                continue
            if up.retries >= RETRIES:
                del self._uploads[kind]
                self.counters["cancelled"] += 1
                self.host.notify(M.MAV_SEVERITY_WARNING, f"{KINDS[kind].name} upload cancelled: no item "
                                 f"{len(up.items)} after {RETRIES} requests")
                out.append((up.peer, _ack(up.source, M.MAV_MISSION_OPERATION_CANCELLED, kind)))
                continue
            up.retries += 1
            self.counters["re_requests"] += 1
            out.append(self._request(up))
        return out

    def commit(self, items: tuple[MissionItem, ...], kind: int = MISSION) -> None:
        """Make ``items`` (the mission's 1..n) the list of ``kind``."""
        self.lists[kind] = items
        if kind == MISSION:
            self.runner.load(items)
        elif kind == FENCE:
            host = self.host
            self.host.geofence.zones = geofence.zones_from_items(
                items, lambda x, y: global_position_ned(M.MAV_FRAME_GLOBAL, x * 1e-7, y * 1e-7,
                                                        host.origin[2], host.origin, host.home)[:2])
        else:
            self._rally_ned = None

    def home_moved(self) -> None:
        """Home moved: rally points in the relative frame move with it."""
        self._rally_ned = None

    # ------------------------------------------------------------------ handlers

    def _unsupported(self, src: tuple[int, int], kind: int, peer: Any) -> list[Out]:
        self.host.notify(M.MAV_SEVERITY_WARNING, f"Mission type {kind} is not supported")
        return [(peer, _ack(src, M.MAV_MISSION_UNSUPPORTED, kind))]

    def _busy(self, kind: int, peer: Any, src: tuple[int, int]) -> bool:
        """Another peer is uploading this list."""
        up = self._uploads.get(kind)
        return up is not None and (up.peer, up.source) != (peer, src)

    def _on_count(self, msg: Any, peer: Any) -> list[Out]:
        src, kind = _source(msg), _mission_type(msg)
        if kind not in KINDS:
            return self._unsupported(src, kind, peer)
        if self._busy(kind, peer, src):
            return [(peer, _ack(src, M.MAV_MISSION_DENIED, kind))]
        self._uploads.pop(kind, None)
        name = KINDS[kind].name
        if msg.count > MAX_ITEMS:
            self.host.notify(M.MAV_SEVERITY_WARNING, f"{name} refused: at most {MAX_ITEMS} items")
            return [(peer, _ack(src, M.MAV_MISSION_NO_SPACE, kind))]
        if msg.count == 0:
            self.commit((), kind)
            return [(peer, _ack(src, M.MAV_MISSION_ACCEPTED, kind))]
        self._uploads[kind] = up = _Upload(peer, src, kind, msg.count, self.host.time_s)
        return [self._request(up)]

    def _on_item(self, msg: Any, peer: Any) -> list[Out]:
        src, kind = _source(msg), _mission_type(msg)
        if kind not in KINDS:
            return self._unsupported(src, kind, peer)
        if kind == MISSION and msg.current in (GUIDED_GOTO, GUIDED_ALTITUDE):
            return [(peer, _ack(src, self._guided_item(MissionItem.from_message(msg), msg.current)))]
        up = self._uploads.get(kind)
        if up is None:  # our ACK was lost and the last item comes again: ACK it again
            repeat = self._done.get(kind) == (peer, src, msg.seq)
            return [(peer, _ack(src, M.MAV_MISSION_ACCEPTED if repeat else M.MAV_MISSION_ERROR, kind))]
        if (up.peer, up.source) != (peer, src):
            return [(peer, _ack(src, M.MAV_MISSION_DENIED, kind))]
        expected = len(up.items)
        if msg.seq != expected:  # dropped; a later one: ask for the expected one now
            return [self._request(up)] if msg.seq > expected else []
        item = MissionItem.from_message(msg)
        spec = KINDS[kind]
        try:
            if item.seq > 0 or not spec.home:
                spec.check_item(item)
        except ItemRefused as exc:
            return self._refuse(up, exc, f"{spec.name} item {item.seq} refused: {exc}")
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            return [self._request(up)]
        items = tuple(up.items[1:] if spec.home else up.items)
        try:
            spec.check_all(items)
        except ItemRefused as exc:
            return self._refuse(up, exc, f"{spec.name} refused: {exc}")
        del self._uploads[kind]
        self._done[kind] = (peer, src, item.seq)
        self.counters["uploads"] += 1
        self.commit(items, kind)
        self.host.notify(M.MAV_SEVERITY_INFO, f"{spec.name} received: {len(items)} items")
        return [(peer, _ack(src, M.MAV_MISSION_ACCEPTED, kind))]

    def _refuse(self, up: _Upload, exc: ItemRefused, text: str) -> list[Out]:
        """End ``up`` with the refusal's MAV_MISSION_* error and a STATUSTEXT; the stored list stays."""
        del self._uploads[up.kind]
        self.counters["refused"] += 1
        self.host.notify(M.MAV_SEVERITY_WARNING, text)
        return [(up.peer, _ack(up.source, exc.result, up.kind))]

    def _on_request_list(self, msg: Any, peer: Any) -> list[Out]:
        src, kind = _source(msg), _mission_type(msg)
        if kind not in KINDS:
            return self._unsupported(src, kind, peer)
        count = len(self.lists[kind]) + KINDS[kind].home
        return [(peer, M.MAVLink_mission_count_message(*src, count, kind))]

    def _on_request(self, msg: Any, peer: Any) -> list[Out]:
        src, kind = _source(msg), _mission_type(msg)
        if kind not in KINDS:
            return self._unsupported(src, kind, peer)
        home, items = KINDS[kind].home, self.lists[kind]
        if not 0 <= msg.seq < len(items) + home:
            return [(peer, _ack(src, M.MAV_MISSION_INVALID_SEQUENCE, kind))]
        if home and msg.seq == 0:
            item = home_item(self.host.home)
        else:
            item = items[msg.seq - home]
        legacy = msg.get_type() == "MISSION_REQUEST"
        current = kind == MISSION and 0 < msg.seq == self.runner.seq
        return [(peer, item.message(src, legacy, current, kind))]

    def _on_ack(self, msg: Any, peer: Any) -> list[Out]:
        kind = _mission_type(msg)  # the end of a download needs nothing; from the uploader it cancels
        up = self._uploads.get(kind)
        if up is not None and (up.peer, up.source) == (peer, _source(msg)):
            del self._uploads[kind]
            self.counters["cancelled"] += 1
            self.host.notify(M.MAV_SEVERITY_WARNING, f"{KINDS[kind].name} upload cancelled by the sender")
        return []

    def _on_clear_all(self, msg: Any, peer: Any) -> list[Out]:
        src, kind = _source(msg), _mission_type(msg)
        kinds = tuple(KINDS) if kind == ALL_TYPES else (kind,)
        if kind != ALL_TYPES and kind not in KINDS:
            return self._unsupported(src, kind, peer)
        if any(self._busy(k, peer, src) for k in kinds):
            return [(peer, _ack(src, M.MAV_MISSION_DENIED, kind))]
        for k in kinds:
            self._uploads.pop(k, None)
            self.commit((), k)
        return [(peer, _ack(src, M.MAV_MISSION_ACCEPTED, kind))]

    def _on_set_current(self, msg: Any, peer: Any) -> list[Out]:
        ok, text = self.runner.set_current(self.host.modes, msg.seq)
        if not ok:
            self.host.notify(M.MAV_SEVERITY_WARNING, text)
        return []

    def _guided_item(self, item: MissionItem, current: int) -> int:
        """A GUIDED target from an item (``current`` 2: go there; 3: only its altitude); the
        MAV_MISSION result, with a STATUSTEXT when it is refused."""
        host = self.host
        try:
            check_item(replace(item, command=M.MAV_CMD_NAV_WAYPOINT))  # a go-to is a waypoint
            t = host.modes.target.pos_ned_m
            n, e, d = item_position_ned(item, (t[0], t[1], t[2]), host.origin, host.home)
        except ValueError as exc:
            host.notify(M.MAV_SEVERITY_WARNING, f"Guided item refused: {exc}")
            return M.MAV_MISSION_ERROR
        req = GuidedRequest((None, None, d) if current == GUIDED_ALTITUDE else (n, e, d))
        result, text = host.guided(req)
        if result != M.MAV_RESULT_ACCEPTED:
            host.notify(M.MAV_SEVERITY_WARNING, f"Guided item refused: {text}")
            return M.MAV_MISSION_ERROR
        return M.MAV_MISSION_ACCEPTED

    def _request(self, up: _Upload) -> Out:
        up.requested_s = self.host.time_s
        return up.peer, M.MAVLink_mission_request_message(up.source[0], up.source[1], len(up.items),
                                                          up.kind)


# --------------------------------------------------------------------------- the runner


@dataclass
class _Run:
    """The current item's progress."""

    item: MissionItem
    target: Vec3 | None = None   # where it flies (NED, m)
    radius_m: float = WP_RADIUS_M
    hold_s: float = 0.0
    yaw_rad: float = 0.0
    arrived: bool = False
    timer_s: float = 0.0         # time since arriving (or since the start, for a delay)


class MissionRunner:
    """AUTO: fly the mission's items in order (the ModeMachine's :class:`~modes.Navigator`).

    ``seq`` is the current item (0 before a start); ``state`` a MISSION_STATE_*. On the ground
    the mission waits for MISSION_START; in the air, entering AUTO resumes it at ``seq`` (from
    item 1 after it completed). Every item completes before the next starts.
    """

    def __init__(self, host: MissionHost) -> None:
        self.host = host
        self.items: tuple[MissionItem, ...] = ()
        self.seq = 0
        self.state = M.MISSION_STATE_NO_MISSION
        self._run: _Run | None = None
        self._news: list[Any] = []  # MISSION_ITEM_REACHED, MISSION_CURRENT for every peer

    # ------------------------------------------------------------------ state

    @property
    def has_news(self) -> bool:
        """Broadcasts are queued for :meth:`drain`."""
        return bool(self._news)

    def drain(self) -> list[Out]:
        """The queued broadcasts, as (None, message): for every peer."""
        news, self._news = self._news, []
        return [(None, m) for m in news]

    def status(self) -> MissionStatus:
        mode = MISSION_MODE_ACTIVE if self.host.modes.mode == Mode.AUTO else MISSION_MODE_SUSPENDED
        return MissionStatus(self.seq, len(self.items) if self.items else UINT16_MAX, self.state, mode)

    def restart(self) -> None:
        """A new flight (simulation reset): the mission is kept, not started."""
        self.seq, self._run = 0, None
        self.state = M.MISSION_STATE_NOT_STARTED if self.items else M.MISSION_STATE_NO_MISSION

    def load(self, items: tuple[MissionItem, ...]) -> None:
        """A new mission. Flying one, the vehicle goes on at the same item of the new one."""
        self.items, self._run = items, None
        if not items:
            self.seq, self.state = 0, M.MISSION_STATE_NO_MISSION
        elif self.state == M.MISSION_STATE_ACTIVE:
            if self.seq > len(items):
                self._finish()
        else:
            self.seq, self.state = 0, M.MISSION_STATE_NOT_STARTED
        self._announce()

    def _resume_seq(self) -> int:
        return 1 if self.seq == 0 or self.state == M.MISSION_STATE_COMPLETE else self.seq

    def _takeoff_first(self, seq: int) -> bool:
        """Whether the first navigation item from ``seq`` on is a takeoff."""
        nav = next((i.command for i in self.items[seq - 1:] if i.command in NAV_COMMANDS), None)
        return nav == M.MAV_CMD_NAV_TAKEOFF

    # ------------------------------------------------------------------ commands

    def start(self, modes: ModeMachine, first: int) -> tuple[int, str]:
        """MISSION_START: fly from ``first`` (0: resume); (MAV_RESULT, reason)."""
        if not modes.armed:
            return M.MAV_RESULT_FAILED, "MISSION_START: disarmed"
        if not self.items:
            return M.MAV_RESULT_FAILED, "MISSION_START: no mission"
        if not 0 <= first <= len(self.items):
            return M.MAV_RESULT_DENIED, f"MISSION_START: the mission has no item {first}"
        if first == 0 and self.state == M.MISSION_STATE_ACTIVE and modes.mode == Mode.AUTO:
            return M.MAV_RESULT_ACCEPTED, ""  # flying it already: a repeat changes nothing
        seq = first or self._resume_seq()
        if not modes.flying and not self._takeoff_first(seq):
            return M.MAV_RESULT_FAILED, "MISSION_START: on the ground the mission must start with a takeoff"
        if modes.mode != Mode.AUTO:
            result, text = modes.set_mode(Mode.AUTO)
            if result != M.MAV_RESULT_ACCEPTED:
                return result, text
        self._activate(modes, seq)
        return M.MAV_RESULT_ACCEPTED, ""

    def set_current(self, modes: ModeMachine, seq: int) -> tuple[bool, str]:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT (0 means 1: item 0 is home). Flying
        in AUTO, the vehicle goes to that item at once (a completed mission starts again)."""
        if not self.items:
            return False, "Set current item: no mission"
        if seq > len(self.items):
            return False, f"Set current item: the mission has no item {seq}"
        self.seq = max(seq, 1)
        if modes.mode == Mode.AUTO and modes.armed and modes.flying:
            self.state = M.MISSION_STATE_ACTIVE
            self._begin(modes)
        elif self.state == M.MISSION_STATE_COMPLETE:
            self.state = M.MISSION_STATE_PAUSED
        self._announce()
        return True, ""

    def reset_completed(self) -> None:
        """DO_SET_MISSION_CURRENT param2 = 1: a completed mission can be flown again."""
        if self.state == M.MISSION_STATE_COMPLETE:
            self.state = M.MISSION_STATE_PAUSED

    # ------------------------------------------------------------------ the Navigator

    def can_enter(self, modes: ModeMachine) -> str:
        if not self.items:
            return "AUTO refused: no mission"
        if modes.armed and not modes.flying and not self._takeoff_first(self._resume_seq()):
            return "AUTO refused: on the ground the mission must start with a takeoff"
        return ""

    def enter(self, modes: ModeMachine) -> None:
        if modes.flying:
            self._activate(modes, self._resume_seq())
        else:
            self._announce()

    def exit(self, modes: ModeMachine) -> None:
        if self.state == M.MISSION_STATE_ACTIVE:
            self.state, self._run = M.MISSION_STATE_PAUSED, None
        self._announce()

    def step(self, modes: ModeMachine, dt_s: float) -> None:
        if self.state != M.MISSION_STATE_ACTIVE:
            return
        for _ in range(len(self.items) + 1):  # items done at once (DO_*) take no extra step
            if self._run is None:
                self._begin(modes)
            run = self._run
            if run is None or not ACTIONS[run.item.command][1](modes, run, dt_s):
                return
            dt_s = 0.0
            self._complete()
            if self.state != M.MISSION_STATE_ACTIVE:
                return

    def landed(self, modes: ModeMachine) -> None:
        run = self._run
        if self.state == M.MISSION_STATE_ACTIVE and run is not None and run.item.command in ENDED_BY_LANDING:
            self._complete()

    # ------------------------------------------------------------------ internals

    def _activate(self, modes: ModeMachine, seq: int) -> None:
        if self.state == M.MISSION_STATE_ACTIVE and self.seq == seq and self._run is not None:
            return
        self.seq, self.state = seq, M.MISSION_STATE_ACTIVE
        self._begin(modes)
        self._announce()

    def _begin(self, modes: ModeMachine) -> None:
        item = self.items[self.seq - 1]
        self._run = _Run(item)
        try:
            check_flight(item, self.host)
            ACTIONS[item.command][0](self, modes, self._run)
        except (ValueError, ArithmeticError) as exc:  # judged now: home may have moved since upload
            self.host.notify(M.MAV_SEVERITY_WARNING, f"Mission item {item.seq}: {exc}; holding")
            modes.hold_here()
            self._finish()

    def _complete(self) -> None:
        self._news.append(M.MAVLink_mission_item_reached_message(self.seq))
        self._run = None
        if self.seq >= len(self.items):
            self._finish()
        else:
            self.seq += 1
            self._announce()

    def _finish(self) -> None:
        """The mission is over: hold where the last item left the vehicle (or stay landed)."""
        self.state, self._run = M.MISSION_STATE_COMPLETE, None
        self.host.notify(M.MAV_SEVERITY_INFO, "Mission complete")
        self._announce()

    def _announce(self) -> None:
        self._news.append(mission_current_message(self.status()))

    def target_of(self, modes: ModeMachine, item: MissionItem) -> Vec3:
        """An item's NED target; what it leaves out stays as the current target."""
        t = modes.target.pos_ned_m
        return item_position_ned(item, (t[0], t[1], t[2]), self.host.origin, self.host.home)


# --------------------------------------------------------------------------- what each item does


def _start_goto(modes: ModeMachine, run: _Run, target: Vec3, hold_s: float, radius_m: float) -> None:
    """Fly there, the nose as WP_YAW_BEHAVIOR says (ArduCopter: a waypoint has no heading)."""
    run.target, run.hold_s, run.radius_m = target, hold_s, radius_m
    modes.fly_to(target)


def _start_waypoint(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """param1 hold (s), param2 acceptance radius (m, 0: WP_RADIUS_M); param4 (yaw) is ignored,
    as ArduCopter ignores it: WP_YAW_BEHAVIOR, CONDITION_YAW and DO_SET_ROI set the heading."""
    it = run.item
    _start_goto(modes, run, runner.target_of(modes, it), it.p1, it.p2 or WP_RADIUS_M)


def _start_loiter_time(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """param1 time (s) at the position."""
    _start_goto(modes, run, runner.target_of(modes, run.item), run.item.p1, WP_RADIUS_M)


def _verify_arrival(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    """Within the radius (3-D), then the hold time."""
    if run.arrived:
        run.timer_s += dt_s
    elif run.target is not None and math.dist(modes.pos_ned_m, run.target) <= run.radius_m:
        run.arrived = True
    return run.arrived and run.timer_s >= run.hold_s - 1e-9


def _start_takeoff(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """Straight up to the item's altitude (its latitude and longitude are ignored, as ArduCopter)."""
    run.target = runner.target_of(modes, run.item)
    modes.climb_to(run.target[2])


def _verify_takeoff(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    return run.target is not None and modes.pos_ned_m[2] <= run.target[2] + TAKEOFF_DONE_M


def _start_land(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """Land here, or (latitude and longitude given) fly there at this altitude first."""
    it = run.item
    if it.x == 0 and it.y == 0:
        modes.start_landing()
        return
    n, e, _ = runner.target_of(modes, it)
    _start_goto(modes, run, (n, e, modes.target.pos_ned_m[2]), 0.0, WP_RADIUS_M)


def _verify_land(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    """Done when landed (MissionRunner.landed); on the way, the descent starts over the spot."""
    if run.target is not None and math.dist(modes.pos_ned_m[:2], run.target[:2]) <= run.radius_m:
        run.target = None
        modes.start_landing()
    return False


def _start_rtl(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    modes.start_rtl()


def _start_as_command(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """DO_CHANGE_SPEED and DO_FENCE_ENABLE run as the commands do (they set GDN_SPD_*,
    FENCE_ENABLE)."""
    it = run.item
    cmd = commands.Command(it.command, it.p1, it.p2, it.p3, it.p4, 0.0, 0.0, 0.0, None)
    reply = runner.host.run_command(cmd)
    if reply.result != M.MAV_RESULT_ACCEPTED:
        runner.host.notify(M.MAV_SEVERITY_WARNING, f"Mission item {it.seq}: {reply.text}")


def _start_condition_yaw(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """param1 angle (deg), param3 direction, param4 relative (to the target heading)."""
    it = run.item
    run.yaw_rad = commands.yaw_target_rad(it.p1, it.p3, it.p4, modes.target.yaw_rad)
    modes.face(run.yaw_rad)


def _verify_condition_yaw(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    """Within YAW_DONE_RAD of the heading (at once on the ground: nothing turns there)."""
    return not modes.flying or abs(wrap_pi(modes.yaw_rad - run.yaw_rad)) <= YAW_DONE_RAD


def _verify_delay(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    run.timer_s += dt_s
    return run.timer_s >= run.item.p1 - 1e-9


def _start_change_alt(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """Climb or descend to the item's altitude where the vehicle is held (param1, the climb
    rate, is not used: GDN_SPD_UP and GDN_SPD_DN apply)."""
    run.target = runner.target_of(modes, replace(run.item, x=0, y=0))
    modes.change_altitude(run.target[2])


def _verify_altitude(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    return run.target is not None and abs(modes.pos_ned_m[2] - run.target[2]) <= TAKEOFF_DONE_M


def _start_roi(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """Point the nose at the item's location from now on (latitude and longitude 0: no ROI)."""
    it = run.item
    if it.command == M.MAV_CMD_DO_SET_ROI_NONE or (it.x == 0 and it.y == 0):
        modes.set_roi(None)
    else:
        modes.set_roi(runner.target_of(modes, it))


def _nothing(runner: MissionRunner, modes: ModeMachine, run: _Run) -> None:
    """Nothing to start: the item only waits."""


def _done(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    return True


def _never(modes: ModeMachine, run: _Run, dt_s: float) -> bool:
    """Done only by landing (MissionRunner.landed)."""
    return False


#: per command: what starting it does, and when it is done
ACTIONS = {
    M.MAV_CMD_NAV_WAYPOINT: (_start_waypoint, _verify_arrival),
    M.MAV_CMD_NAV_LOITER_TIME: (_start_loiter_time, _verify_arrival),
    M.MAV_CMD_NAV_TAKEOFF: (_start_takeoff, _verify_takeoff),
    M.MAV_CMD_NAV_LAND: (_start_land, _verify_land),
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: (_start_rtl, _never),
    M.MAV_CMD_DO_CHANGE_SPEED: (_start_as_command, _done),
    M.MAV_CMD_DO_FENCE_ENABLE: (_start_as_command, _done),
    M.MAV_CMD_CONDITION_YAW: (_start_condition_yaw, _verify_condition_yaw),
    M.MAV_CMD_CONDITION_DELAY: (_nothing, _verify_delay),
    M.MAV_CMD_CONDITION_CHANGE_ALT: (_start_change_alt, _verify_altitude),
    M.MAV_CMD_DO_SET_ROI: (_start_roi, _done),
    M.MAV_CMD_DO_SET_ROI_LOCATION: (_start_roi, _done),
    M.MAV_CMD_DO_SET_ROI_NONE: (_start_roi, _done),
}
assert set(ACTIONS) == set(COMMANDS)
