"""Mission files as QGroundControl and MAVProxy write them, read into MISSION_ITEM_INT messages.

- ``.plan`` (QGroundControl JSON): ``mission.items`` of ``SimpleItem``s (command, frame,
  7 params, autoContinue); ``mission.plannedHomePosition`` is the home.
- ``QGC WPL 110`` text (MAVProxy ``wp save``, Mission Planner): read with pymavlink's
  ``mavwp.MAVWPLoader``; its line 0 is the home.

Either way the result is a :class:`Mission`: the home (lat, lon, alt) if the file has one and
the items to fly, numbered from 1, as the ArduPilot convention has item 0 = home.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from pymavlink import mavwp
from pymavlink.dialects.v20 import ardupilotmega as mavlink


class MissionFileError(ValueError):
    """The file is not a mission this reader understands; the message says where."""


@dataclass(frozen=True)
class Mission:
    home: tuple[float, float, float] | None  # lat_deg, lon_deg, alt_m (AMSL)
    items: tuple[mavlink.MAVLink_mission_item_int_message, ...]  # seq 1..n


def item_int(seq: int, frame: int, command: int, params, lat_deg: float, lon_deg: float,
             alt_m: float, autocontinue: bool = True) -> mavlink.MAVLink_mission_item_int_message:
    """A MISSION_ITEM_INT (target 0/0) with lat/lon as degE7, NaN params kept as NaN."""
    p = [math.nan if v is None else float(v) for v in params]
    return mavlink.MAVLink_mission_item_int_message(
        0, 0, seq, frame, command, 0, int(bool(autocontinue)), p[0], p[1], p[2], p[3],
        int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), float(alt_m),
        mavlink.MAV_MISSION_TYPE_MISSION)


def load_mission(path: str | Path) -> Mission:
    """Read a ``.plan`` or ``QGC WPL 110`` file; raises MissionFileError naming the problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise MissionFileError(f"cannot read {path}: {exc.strerror}") from None
    if text.lstrip().startswith("{"):
        return _load_plan(path, text)
    if text.startswith("QGC WPL"):
        return _load_wpl(path)
    raise MissionFileError(f"{path}: neither a QGC .plan (JSON) nor a QGC WPL 110 file")


def _load_plan(path: Path, text: str) -> Mission:
    try:
        plan = json.loads(text)
        mission = plan["mission"]
        raw_items = mission["items"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise MissionFileError(f"{path}: not a QGC plan ({exc})") from None
    home = mission.get("plannedHomePosition")
    items = []
    for i, it in enumerate(raw_items):
        if it.get("type") != "SimpleItem":
            raise MissionFileError(f"{path}: item {i} is a {it.get('type')!r}; only SimpleItem "
                                   "is supported (save complex items as waypoints)")
        try:
            params = it["params"]
            if len(params) != 7:
                raise ValueError("params must have 7 entries")
            items.append(item_int(len(items) + 1, int(it["frame"]), int(it["command"]), params[:4],
                                  params[4] or 0.0, params[5] or 0.0, params[6] or 0.0,
                                  it.get("autoContinue", True)))
        except (KeyError, TypeError, ValueError) as exc:
            raise MissionFileError(f"{path}: item {i}: {exc}") from None
    return Mission(tuple(home) if home else None, tuple(items))


def _load_wpl(path: Path) -> Mission:
    loader = mavwp.MAVWPLoader()
    try:
        loader.load(str(path))
    except (mavwp.MAVWPError, ValueError, IndexError) as exc:
        raise MissionFileError(f"{path}: {exc}") from None
    wps = [loader.wp(i) for i in range(loader.count())]
    if not wps:
        return Mission(None, ())
    home = (wps[0].x, wps[0].y, wps[0].z)
    items = tuple(item_int(i, w.frame, w.command, (w.param1, w.param2, w.param3, w.param4),
                           w.x, w.y, w.z, w.autocontinue) for i, w in enumerate(wps[1:], start=1))
    return Mission(home, items)
