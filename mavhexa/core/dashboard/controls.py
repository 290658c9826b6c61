"""Control messages from the page: validation (pure) and their effect on a Simulator.

:func:`parse_control` turns one websocket text message into a typed request or raises
:class:`ControlError` with the reason to send back. :func:`apply_control` carries a valid
request out on a :class:`~mavhexa.core.dashboard.simulator.Simulator` and returns the reply. No
sockets and no clock here; docs/dashboard.md lists the messages.

With several vehicles a request acts on the client's selected vehicle (the ``sim`` it is
given is that vehicle's view), but ``select`` changes the selection and ``set_fleet_param``
sets one parameter on every vehicle, all or none.

Parameter values are checked for type and finiteness here; each parameter's own range is
the parameter registry's business (``set_param`` returns its refusal, which becomes an
error frame), so ranges are defined once. JSON bounds neither digits nor exponents: an
integer too large for a float and ``1e400`` (which parses as inf) are refused as not
finite, and integer ids are bounded too.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavhexa.core.dashboard.simulator import Simulator
from mavhexa.core.model.motors import MAX_ROTORS

MAX_MESSAGE_BYTES = 2048         # larger text messages get an error frame (the link goes on)
MAX_PARAM_NAMES = 64             # names in one get_params request
PARAM_NAME = re.compile(r"[A-Za-z0-9_]{1,16}")  # a MAVLink param id: at most 16 characters
PARAM_VALUE_MAX = 1e9            # |value| sanity bound before the registry sees it
RATE_MIN_HZ, RATE_MAX_HZ = 1.0, 200.0    # frame rate, simulation time
GUST_FORCE_MAX_N = 1000.0        # per axis, as a scripted force disturbance allows
GUST_DURATION_S = (0.05, 60.0)
ROTOR_INDEX_MAX = MAX_ROTORS - 1  # fail_rotor's bound here; the simulator's frame has the final say
ID_MAX_CHARS = 64
ID_INT_MAX = 2**53 - 1           # |integer id|: the largest the page's JavaScript holds exactly
SYSID_MAX = 255                  # MAVLink system ids are 1..255


class ControlError(ValueError):
    """A control message that is refused; the text is the reason sent to the client."""


@dataclass(frozen=True, slots=True)
class SetParam:
    """Change one registry parameter (the same path as MAVLink PARAM_SET)."""

    name: str
    value: float


@dataclass(frozen=True, slots=True)
class SetFleetParam:
    """Change one registry parameter on every vehicle (all or none)."""

    name: str
    value: float


@dataclass(frozen=True, slots=True)
class Select:
    """Watch and control vehicle ``sysid`` from now on (this client only)."""

    sysid: int


@dataclass(frozen=True, slots=True)
class GetParams:
    """Read parameters by name (the page asks for its table on connect)."""

    names: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Command:
    """A simulator command: pause, resume, reset, gust or fail_rotor, with its arguments."""

    action: str
    args: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True, slots=True)
class SetRate:
    """Change the frame rate (Hz of simulation time), for every client."""

    rate_hz: float


Request = SetParam | SetFleetParam | Select | GetParams | Command | SetRate


# --------------------------------------------------------------------------- field checks


def _number(lo: float, hi: float) -> Callable[[Any, str], float]:
    def check(value: Any, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ControlError(f"{key} must be a number in [{lo:g}, {hi:g}]")
        try:
            number = float(value)
        except OverflowError:  # an integer of more than about 308 digits
            raise ControlError(f"{key} is not a finite number (too large for a float)") from None
        if not math.isfinite(number):
            raise ControlError(f"{key} is not a finite number")
        if not lo <= number <= hi:
            raise ControlError(f"{key} = {number!r} is out of range [{lo:g}, {hi:g}]")
        return number
    return check


check_rate_hz = _number(RATE_MIN_HZ, RATE_MAX_HZ)


def _integer(lo: int, hi: int) -> Callable[[Any, str], int]:
    def check(value: Any, key: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise ControlError(f"{key} must be an integer in [{lo}, {hi}]")
        return value
    return check


def _vector3(limit: float) -> Callable[[Any, str], tuple[float, float, float]]:
    component = _number(-limit, limit)

    def check(value: Any, key: str) -> tuple[float, float, float]:
        if not isinstance(value, list) or len(value) != 3:
            raise ControlError(f"{key} must be a list of 3 numbers (N, E, D)")
        return tuple(component(v, f"{key}[{i}]") for i, v in enumerate(value))  # type: ignore
    return check


def _param_name(value: Any, key: str) -> str:
    if not isinstance(value, str) or not PARAM_NAME.fullmatch(value):
        raise ControlError(f"{key} must be a parameter name of 1 to 16 letters, digits or _")
    return value


def _param_names(value: Any, key: str) -> tuple[str, ...]:
    if not isinstance(value, list) or len(value) > MAX_PARAM_NAMES:
        raise ControlError(f"{key} must be a list of at most {MAX_PARAM_NAMES} names")
    return tuple(_param_name(v, f"{key}[{i}]") for i, v in enumerate(value))


def _action(value: Any, key: str) -> str:
    if value not in ACTIONS:
        raise ControlError(f"{key} must be one of " + ", ".join(ACTIONS))
    return value


# what each message type and each command action must carry (all fields required)
_SET_PARAM = {"name": _param_name, "value": _number(-PARAM_VALUE_MAX, PARAM_VALUE_MAX)}
MESSAGES: dict[str, dict[str, Callable[[Any, str], Any]]] = {
    "set_param": _SET_PARAM,
    "set_fleet_param": _SET_PARAM,
    "select": {"sysid": _integer(1, SYSID_MAX)},
    "get_params": {"names": _param_names},
    "set_rate": {"rate_hz": check_rate_hz},
    "command": {"action": _action},
}
ACTIONS: dict[str, dict[str, Callable[[Any, str], Any]]] = {
    "pause": {},
    "resume": {},
    "reset": {},
    "gust": {"vector_ned_n": _vector3(GUST_FORCE_MAX_N), "duration_s": _number(*GUST_DURATION_S)},
    "fail_rotor": {"index": _integer(-1, ROTOR_INDEX_MAX)},
}


def _fields(msg: dict, schema: dict[str, Callable[[Any, str], Any]], known: set[str],
            where: str) -> dict[str, Any]:
    """Check that ``msg`` has exactly ``schema``'s fields (besides ``known``), convert them."""
    extra = sorted(set(msg) - known - set(schema))
    if extra:
        raise ControlError(f"{where}: unknown field(s) " + ", ".join(extra))
    missing = [k for k in schema if k not in msg]
    if missing:
        raise ControlError(f"{where}: missing field(s) " + ", ".join(missing))
    return {k: check(msg[k], k) for k, check in schema.items()}


# --------------------------------------------------------------------------- parsing


def _reject_constant(name: str) -> None:
    raise ControlError(f"{name} is not a JSON number")


def decode_json(data: str | bytes) -> dict:
    """The JSON object in one text message, within :data:`MAX_MESSAGE_BYTES`."""
    if isinstance(data, bytes):
        raise ControlError("control messages are JSON text, not binary")
    if len(data) > MAX_MESSAGE_BYTES or len(data.encode()) > MAX_MESSAGE_BYTES:
        raise ControlError(f"message longer than {MAX_MESSAGE_BYTES} bytes")
    try:
        msg = json.loads(data, parse_constant=_reject_constant)
    except ControlError:
        raise
    except (ValueError, RecursionError):
        raise ControlError("not valid JSON") from None
    if not isinstance(msg, dict):
        raise ControlError("a control message is a JSON object")
    return msg


def message_id(msg: dict) -> int | str | None:
    """The optional ``id`` a client tags a request with; replies echo it."""
    mid = msg.get("id")
    if mid is None or (isinstance(mid, int) and not isinstance(mid, bool)
                       and -ID_INT_MAX <= mid <= ID_INT_MAX) or (
            isinstance(mid, str) and len(mid) <= ID_MAX_CHARS):
        return mid
    return None


def parse_control(data: str | bytes) -> Request:
    """One control message as a typed request; :class:`ControlError` says what is wrong."""
    return parse_request(decode_json(data))


def parse_request(msg: dict) -> Request:
    """A decoded control message as a typed request; :class:`ControlError` if it is not one."""
    kind = msg.get("type")
    if not isinstance(kind, str) or kind not in MESSAGES:
        raise ControlError("type must be one of " + ", ".join(MESSAGES))
    if "id" in msg and message_id(msg) is None:
        raise ControlError(f"id must be an integer in [-{ID_INT_MAX}, {ID_INT_MAX}] or a string "
                           f"of at most {ID_MAX_CHARS} chars")
    if kind == "command":
        action = _action(msg.get("action"), "action")
        args = _fields(msg, ACTIONS[action], {"type", "id", "action"}, action)
        return Command(action, tuple(args.items()))
    f = _fields(msg, MESSAGES[kind], {"type", "id"}, kind)
    return _REQUESTS[kind](*f.values())


def error_message(reason: str, request_type: str | None = None, mid: int | str | None = None) -> dict:
    """The error frame for a refused message."""
    return {"type": "error", "id": mid, "request": request_type, "error": reason}


# --------------------------------------------------------------------------- effects


_REQUESTS: dict[str, type] = {"set_param": SetParam, "set_fleet_param": SetFleetParam,
                              "select": Select, "get_params": GetParams, "set_rate": SetRate}
_TYPES = {cls: kind for kind, cls in _REQUESTS.items()} | {Command: "command"}


def request_type(request: Request) -> str:
    """The wire ``type`` of a request (``command`` actions are named in the reply)."""
    return _TYPES[type(request)]


def _set_everywhere(request: SetFleetParam, sim: Simulator, mid: int | str | None) -> dict:
    """``request``'s parameter on every vehicle; at the first refusal, the vehicles already
    changed get their old value back."""
    kind, name = "set_fleet_param", request.name
    views = [sim.view(sysid) for sysid in sim.vehicles()]
    try:
        before = [view.get_param(name) for view in views]
    except KeyError:
        return error_message(f"{name}: unknown parameter", kind, mid)
    for k, view in enumerate(views):
        refusal = view.set_param(name, request.value)
        if refusal is not None:
            for done, old in zip(views[:k], before):
                done.set_param(name, old)
            return error_message(f"{name}: {refusal} (vehicle {sim.vehicles()[k]}; no vehicle "
                                 "changed)", kind, mid)
    return {"type": "ack", "id": mid, "request": kind, "name": name,
            "value": float(sim.get_param(name)), "vehicles": len(views)}


def apply_control(request: Request, sim: Simulator, set_rate: Callable[[float], None],
                  mid: int | str | None = None,
                  select: Callable[[int, Simulator], None] | None = None) -> dict:
    """Carry out ``request`` on ``sim`` (``set_rate`` changes the frame rate, ``select(sysid,
    view)`` makes a vehicle's view the client's; without it, ``select`` is refused); the reply."""
    kind = request_type(request)
    if isinstance(request, Select):
        try:
            view = sim.view(request.sysid)
        except KeyError:
            return error_message(f"select: no vehicle has system id {request.sysid}", kind, mid)
        if select is None:
            return error_message("select: not available here", kind, mid)
        select(request.sysid, view)
        return {"type": "ack", "id": mid, "request": kind, "sysid": request.sysid,
                "rotor_count": view.rotor_count()}
    if isinstance(request, SetFleetParam):
        return _set_everywhere(request, sim, mid)
    if isinstance(request, GetParams):
        values, unknown = {}, []
        for name in request.names:
            try:
                values[name] = float(sim.get_param(name))
            except KeyError:
                unknown.append(name)
        return {"type": "params", "id": mid, "values": values, "unknown": unknown}
    if isinstance(request, SetParam):
        refusal = sim.set_param(request.name, request.value)
        if refusal is not None:
            return error_message(f"{request.name}: {refusal}", kind, mid)
        return {"type": "ack", "id": mid, "request": kind, "name": request.name,
                "value": float(sim.get_param(request.name))}
    if isinstance(request, SetRate):
        set_rate(request.rate_hz)
        return {"type": "ack", "id": mid, "request": kind, "rate_hz": request.rate_hz}
    args = dict(request.args)
    if request.action == "fail_rotor" and args["index"] >= sim.rotor_count():
        return error_message(f"fail_rotor: index must be an integer in [-1, {sim.rotor_count() - 1}]",
                             kind, mid)
    refusal = sim.command(request.action, **args)
    if refusal is not None:
        return error_message(f"{request.action}: {refusal}", kind, mid)
    return {"type": "ack", "id": mid, "request": kind, "action": request.action}


def handle_text(data: str | bytes, sim: Simulator, set_rate: Callable[[float], None],
                select: Callable[[int, Simulator], None] | None = None) -> dict:
    """Validate and carry out one incoming message; the reply to send (ack, params or error)."""
    mid, kind = None, None
    try:
        msg = decode_json(data)
        mid = message_id(msg)
        kind = msg.get("type")
        request = parse_request(msg)
    except ControlError as exc:
        return error_message(str(exc), kind if isinstance(kind, str) and kind in MESSAGES else None,
                             mid)
    return apply_control(request, sim, set_rate, mid, select)
