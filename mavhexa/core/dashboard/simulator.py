"""What the dashboard needs from the simulator: the :class:`Simulator` protocol.

The vehicle runtime implements it; the dashboard only ever talks to the simulator through
it. Everything is synchronous and called from the event loop's thread.

A simulator may run several vehicles (a swarm): ``vehicles()`` lists their MAVLink system
ids, ``view(sysid)`` is the same interface for one of them, and the simulator itself is the
view of the first. One vehicle is the case ``vehicles() == [sysid]``, ``view(sysid) is sim``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

from mavhexa.core.vehicle import Signals

STATUS_KEYS = ("sysid", "mode", "armed", "landed", "battery_v", "battery_pct", "gcs_connected",
               "paused", "tick_overruns", "ticks", "rtf")
"""The keys of :meth:`Simulator.status`, in the order the frames carry them."""


@runtime_checkable
class Simulator(Protocol):
    """The simulator as the dashboard sees it.

    - ``signals()``: :class:`mavhexa.core.vehicle.Signals` of the latest tick.
    - ``status()``: ``{"sysid": int, "mode": str, "armed": bool, "landed": bool, "battery_v": float,
      "battery_pct": float, "gcs_connected": bool, "paused": bool, "tick_overruns": int,
      "ticks": int, "rtf": float}`` (see :data:`STATUS_KEYS`).
    - ``get_param(name)``: the value of a registry parameter (``KeyError`` if unknown).
    - ``set_param(name, value)``: ``None`` if accepted, else the refusal reason. It goes
      through the same parameter registry as MAVLink PARAM_SET, so a GCS sees PARAM_VALUE.
    - ``command(action, **kwargs)``: ``None`` if done, else the refusal reason. Actions:
      ``"pause"``, ``"resume"``, ``"reset"``, ``"gust"`` (``vector_ned_n``: 3 floats, N;
      ``duration_s``), ``"fail_rotor"`` (``index``: 0..rotor_count() - 1, or -1 for none).
    - ``rotor_count()``: the rotors of the configured frame (``len(config.airframe.motors)``).
    - ``add_param_listener(callback)``: ``callback(name, value)`` on every accepted
      change, from any source (MAVLink, the dashboard, a TOML reload).

    Those are about one vehicle (this view's); these are about all of them, in one order:

    - ``vehicles()``: every vehicle's system id (fixed for a run); the simulator is the first's view.
    - ``view(sysid)``: the simulator as seen for vehicle ``sysid`` (``KeyError`` if none).
      Pause and resume act on every vehicle, from any view.
    - ``positions_ned_m()``: every vehicle's position (m, NED) relative to one common
      origin (the first vehicle's), in the order of ``vehicles()``.
    """

    def signals(self) -> Signals: ...

    def status(self) -> dict: ...

    def get_param(self, name: str) -> float: ...

    def set_param(self, name: str, value: float) -> str | None: ...

    def command(self, action: str, **kwargs) -> str | None: ...

    def rotor_count(self) -> int: ...

    def add_param_listener(self, callback: Callable[[str, float], None]) -> None: ...

    def vehicles(self) -> list[int]: ...

    def view(self, sysid: int) -> Simulator: ...

    def positions_ned_m(self) -> list[tuple[float, float, float]]: ...
