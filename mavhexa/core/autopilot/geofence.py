"""The geofence, pure, as ArduCopter's AC_Fence and AC_PolyFence_loader.

FENCE_TYPE selects the fences, in ArduPilot's bits: 1 the ceiling FENCE_ALT_MAX, 2 a circle of
FENCE_RADIUS about home, 4 the zones uploaded with the mission protocol (MAV_MISSION_TYPE_FENCE),
8 the floor FENCE_ALT_MIN; all of them act only with FENCE_ENABLE 1 (or DO_FENCE_ENABLE).
Altitudes are above home, distances horizontal.

The zones are inclusion and exclusion polygons (MAV_CMD_NAV_FENCE_POLYGON_VERTEX_*, param1 the
vertex count, one item per vertex) and circles (MAV_CMD_NAV_FENCE_CIRCLE_*, param1 the radius,
m), and at most one return point (MAV_CMD_NAV_FENCE_RETURN_POINT, kept but not flown: Copter's
RTL goes home or to a rally point). The vehicle must be outside every exclusion zone, and inside
every inclusion zone, or with FENCE_OPTIONS bit 2 inside at least one.

:meth:`Geofence.check` returns the fences freshly breached. The ceiling, floor and home circle
are breached anew 20 m further on (ArduPilot's backup fences), so that an action that did not
bring the vehicle back is asked for again; a zone breach is asked for once. A breach clears as
soon as the vehicle is back inside.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.modes import Mode

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

ALT_MAX, CIRCLE, POLYGON, ALT_MIN = 1, 2, 4, 8  # FENCE_TYPE bits
FENCE_NAMES = {ALT_MAX: "Max Alt", CIRCLE: "Circle", POLYGON: "Polygon", ALT_MIN: "Min Alt"}
OPTION_UNION = 4      # FENCE_OPTIONS bit 2: the union of the inclusion zones, not their intersection
BACKUP_M = 20.0       # a breached ceiling, floor or circle is breached again this much further on
GIVE_UP_M = 100.0     # further than this outside the fence, the action is LAND (AC_FENCE_GIVE_UP_DISTANCE)
#: FENCE_ACTION -> mode (0 report only, 1 RTL or LAND, 2 LAND, 3 SmartRTL or RTL, 4 BRAKE, 5 SmartRTL or LAND)
FENCE_ACTIONS = {1: Mode.RTL, 2: Mode.LAND, 3: Mode.RTL, 4: Mode.BRAKE, 5: Mode.LAND}

RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT
POLYGON_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
POLYGON_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_INCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
FENCE_COMMANDS = frozenset((RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION, CIRCLE_INCLUSION,
                            CIRCLE_EXCLUSION))
VERTICES_MAX = 255    # ArduPilot stores a polygon's vertex count in a byte


def fence_names(kinds: int) -> str:
    """ArduPilot's words for FENCE_TYPE bits: "Polygon fence", "Max Alt and Polygon fences"."""
    names = [FENCE_NAMES[k] for k in sorted(FENCE_NAMES) if kinds & k]
    text = names[-1] if len(names) < 2 else ", ".join(names[:-1]) + " and " + names[-1]
    return text + (" fences" if len(names) > 1 else " fence")


class Zone(NamedTuple):
    """An inclusion or exclusion zone in NE metres from the origin: a polygon (``vertices``) or
    a circle (``centre``, ``radius_m``)."""

    inclusion: bool
    vertices: tuple[Vec2, ...] = ()
    centre: Vec2 = (0.0, 0.0)
    radius_m: float = 0.0

    def contains(self, ne: Vec2) -> bool:
        """Whether ``ne`` is inside the zone (its boundary included for a circle)."""
        if not self.vertices:
            return math.dist(ne, self.centre) <= self.radius_m
        return inside_polygon(ne, self.vertices)

    def outside_m(self, ne: Vec2) -> float:
        """Signed distance (m) of ``ne`` outside the zone's boundary: > 0 outside, <= 0 inside."""
        if not self.vertices:
            return math.dist(ne, self.centre) - self.radius_m
        edge = min(_segment_distance(ne, a, b) for a, b in zip(self.vertices, self.vertices[1:] + self.vertices[:1]))
        return -edge if inside_polygon(ne, self.vertices) else edge


def inside_polygon(ne: Vec2, vertices: Sequence[Vec2]) -> bool:
    """Whether ``ne`` is inside the polygon (even-odd rule; a point on an edge may go either way)."""
    n, e = ne
    inside = False
    for (n1, e1), (n2, e2) in zip(vertices, (*vertices[1:], vertices[0])):
        if (e1 > e) != (e2 > e) and n < n1 + (e - e1) * (n2 - n1) / (e2 - e1):
            inside = not inside
    return inside


def _segment_distance(p: Vec2, a: Vec2, b: Vec2) -> float:
    """Distance (m) from ``p`` to the segment a-b."""
    dn, de = b[0] - a[0], b[1] - a[1]
    length2 = dn * dn + de * de
    t = 0.0 if length2 == 0.0 else min(max(((p[0] - a[0]) * dn + (p[1] - a[1]) * de) / length2, 0.0), 1.0)
    return math.dist(p, (a[0] + t * dn, a[1] + t * de))


# --------------------------------------------------------------------------- items


def item_error(item: Any) -> tuple[int, str] | None:
    """Why one fence item (MISSION_ITEM_INT fields: ``command``, ``p1``) is refused: (MAV_MISSION_*
    result, text), or None. Its latitude and longitude are the mission protocol's to check
    (``missions.check_latlon``), the order of the items :func:`sequence_error`'s."""
    if item.command not in FENCE_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED, f"command {item.command} is not a fence item"
    if item.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
        if not (math.isfinite(item.p1) and item.p1 == int(item.p1) and 3 <= item.p1 <= VERTICES_MAX):
            return mavlink.MAV_MISSION_INVALID_PARAM1, f"vertex count {item.p1:g} is not 3..{VERTICES_MAX}"
    elif item.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
        if not (math.isfinite(item.p1) and item.p1 > 0.0):
            return mavlink.MAV_MISSION_INVALID_PARAM1, f"circle radius {item.p1:g} m is not positive"
    return None


def _groups(items: Sequence[Any]):
    """The upload as groups, in order: (index of the first item, the items of one polygon, as
    many as its first says, or one other item)."""
    i = 0
    while i < len(items):
        head = items[i]
        n = max(int(head.p1), 1) if head.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION) else 1
        yield i, items[i:i + n]
        i += n


def sequence_error(items: Sequence[Any]) -> str | None:
    """Why a whole fence upload is refused (a polygon's vertices not together, or not as many
    as it says; two return points), or None."""
    returns = 0
    for i, run in _groups(items):
        head = run[0]
        if head.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION) and (
                len(run) < int(head.p1) or any(v.command != head.command or v.p1 != head.p1
                                               for v in run)):
            return f"polygon at item {i}: expected {int(head.p1)} vertices of the same kind"
        returns += head.command == RETURN_POINT
        if returns > 1:
            return "more than one return point"
    return None


def zones_from_items(items: Sequence[Any], to_ne: Callable[[int, int], Vec2]) -> tuple[Zone, ...]:
    """The zones of a valid fence upload; ``to_ne`` maps (lat, lon degE7) to NE metres."""
    zones = []
    for _, run in _groups(items):
        head = run[0]
        if head.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            zones.append(Zone(head.command == POLYGON_INCLUSION, tuple(to_ne(v.x, v.y) for v in run)))
        elif head.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            zones.append(Zone(head.command == CIRCLE_INCLUSION, centre=to_ne(head.x, head.y),
                              radius_m=float(head.p1)))
    return tuple(zones)


# --------------------------------------------------------------------------- the fence


@dataclass(frozen=True, slots=True)
class FenceStatus:
    """FENCE_STATUS's content: whether a fence is breached now, the breaches so far, the kinds
    breached (FENCE_TYPE bits), and when the breach started (s, simulation time)."""

    breached: bool
    count: int
    kinds: int
    time_s: float


class Geofence:
    """The enabled fences (``params``: FailsafeParams' FENCE_* fields) and the breaches."""

    def __init__(self, params: Any) -> None:
        self.params = params
        self.zones: tuple[Zone, ...] = ()
        self.floor_disabled = False   # DO_FENCE_ENABLE 2: all but the floor
        self.breached = 0             # FENCE_TYPE bits breached now
        self.count = 0
        self.time_s = 0.0
        self._backup: dict[int, float] = {}  # kind -> how far out (m) it is breached anew
        self._floor_on = False

    @property
    def enabled(self) -> int:
        """The FENCE_TYPE bits in force (0 with FENCE_ENABLE 0)."""
        p = self.params
        if not p.fence_enable:
            return 0
        return p.fence_type & ~(ALT_MIN if self.floor_disabled else 0)

    def status(self) -> FenceStatus:
        return FenceStatus(bool(self.breached), self.count, self.breached, self.time_s)

    def safe_alt_max_m(self) -> float:
        """The ceiling less FENCE_MARGIN (what RTL stays below), or inf without a ceiling."""
        p = self.params
        return p.fence_alt_max_m - p.fence_margin_m if self.enabled & ALT_MAX else math.inf

    def outside(self, pos_ned_m: Vec3, home_ned_m: Vec3) -> dict[int, float]:
        """The enabled fences that ``pos_ned_m`` is outside, and how far (m) beyond each."""
        p, on = self.params, self.enabled
        alt = home_ned_m[2] - pos_ned_m[2]
        ne = (pos_ned_m[0], pos_ned_m[1])
        out = {}
        if on & ALT_MAX and alt >= p.fence_alt_max_m:
            out[ALT_MAX] = alt - p.fence_alt_max_m
        if on & ALT_MIN and alt <= p.fence_alt_min_m:
            out[ALT_MIN] = p.fence_alt_min_m - alt
        if on & CIRCLE:
            d = math.dist(ne, (home_ned_m[0], home_ned_m[1]))
            if d >= p.fence_radius_m:
                out[CIRCLE] = d - p.fence_radius_m
        if on & POLYGON:
            zone_out = self._zones_outside_m(ne)
            if zone_out is not None:
                out[POLYGON] = zone_out
        return out

    def _zones_outside_m(self, ne: Vec2) -> float | None:
        """How far (m) ``ne`` is out of the zones (None: not out of them). Only a breach pays
        for the distances to the edges."""
        for z in self.zones:
            if not z.inclusion and z.contains(ne):
                return -z.outside_m(ne)
        inclusions = [z for z in self.zones if z.inclusion]
        if not inclusions:
            return None
        union = self.params.fence_options & OPTION_UNION
        inside = [z.contains(ne) for z in inclusions]
        if any(inside) if union else all(inside):
            return None
        out = [z.outside_m(ne) for z, i in zip(inclusions, inside) if not i]
        return max(min(out) if union else max(out), 0.0)

    def check(self, now_s: float, pos_ned_m: Vec3, home_ned_m: Vec3, landing: bool) -> tuple[int, float]:
        """The fences freshly breached now (FENCE_TYPE bits; 0: none), and how far beyond
        them (m). The floor counts only once the vehicle has climbed FENCE_MARGIN above it,
        and not while ``landing``, as ArduCopter enables and disables it by itself."""
        out = self.outside(pos_ned_m, home_ned_m)
        p = self.params
        if landing:
            self._floor_on = False
        elif home_ned_m[2] - pos_ned_m[2] >= p.fence_alt_min_m + p.fence_margin_m:
            self._floor_on = True
        if not self._floor_on:
            out.pop(ALT_MIN, None)
        fresh, beyond = 0, 0.0
        for kind in (ALT_MAX, ALT_MIN, CIRCLE, POLYGON):
            if kind not in out:
                self.breached &= ~kind
                self._backup.pop(kind, None)
                continue
            again = kind != POLYGON and out[kind] >= self._backup.get(kind, math.inf)
            if not self.breached & kind or again:
                if not self.breached:
                    self.time_s = now_s
                self.breached |= kind
                self.count += 1
                fresh |= kind
                beyond = max(beyond, out[kind])
                if kind != POLYGON:
                    self._backup[kind] = out[kind] + BACKUP_M
        return fresh, beyond

    def reset(self) -> None:
        """A new flight: no breach (the zones are kept)."""
        self.breached, self.count, self.time_s, self._backup, self._floor_on = 0, 0, 0.0, {}, False

    def prearm(self, pos_ned_m: Vec3, home_ned_m: Vec3) -> list[str]:
        """Why the fence stops arming (ArduCopter's AC_Fence::pre_arm_check)."""
        p = self.params
        if not p.fence_enable:
            return []
        if not p.fence_type:
            return ["Fences enabled, but none selected"]
        out = []
        if p.fence_type & CIRCLE and p.fence_radius_m < p.fence_margin_m:
            out.append("Circle FENCE_MARGIN is greater than FENCE_RADIUS")
        if p.fence_type & (ALT_MAX | ALT_MIN) == ALT_MAX | ALT_MIN:
            if p.fence_alt_max_m - p.fence_alt_min_m <= 2.0 * p.fence_margin_m:
                out.append("FENCE_MARGIN too big")
        breaching = self.outside(pos_ned_m, home_ned_m)
        breaching.pop(ALT_MIN, None)  # on the ground, below the floor: the floor waits for the climb
        if breaching:
            out.append("Vehicle breaching " + fence_names(sum(breaching)))
        return out

    def allows(self, pos_ned_m: Vec3, home_ned_m: Vec3) -> bool:
        """Whether a destination is inside the enabled fences (ArduCopter refuses GUIDED
        targets and rally points outside them)."""
        return not self.outside(pos_ned_m, home_ned_m)
