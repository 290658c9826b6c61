"""The vehicle in-process and in lockstep: no sockets, no clock, deterministic.

:class:`LockstepSim` drives the same :class:`~mavhexa.core.autopilot.autopilot.Autopilot` the
``mavhexa`` process runs, through the same :class:`~mavhexa.core.link.session.PeerSession`, so what a test sends and receives are real
MAVLink frames. Time moves only when the test asks: :meth:`advance` steps whole ticks, and
:meth:`recv_match` steps until a message arrives. Use it like a pymavlink connection::

    sim = LockstepSim()
    sim.mav.command_long_send(1, 0, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, ...)
    ack = sim.recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)  # 2 s of sim time
"""

from __future__ import annotations

import math
import os
import struct
from collections import deque
from collections.abc import Iterable
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.autopilot import DEFAULT_HOME, Autopilot
from mavhexa.core.autopilot.params import ParamRegistry, Tree, vehicle_config
from mavhexa.core.fleet import Fleet, grid_homes
from mavhexa.core.link.session import PeerSession
from mavhexa.core.params import Config

PEER = "lockstep"  # the one peer: the test
GCS_SYSID, GCS_COMPID = 255, mavlink.MAV_COMP_ID_MISSIONPLANNER


class _ToVehicle:
    """The file pymavlink writes frames to: each write is one datagram to the vehicle."""

    def __init__(self, sim: LockstepSim) -> None:
        self.sim = sim

    def write(self, buf: bytes) -> None:
        self.sim.deliver(bytes(buf))


class LockstepSim:
    """A mavhexa vehicle stepped by the test, speaking MAVLink through real frames.

    ``config``: Config tables as in a TOML file (dict); ``params``: MAVLink parameter values
    by name, applied before the first tick; ``seed``: the environment's random seed; ``tlog``:
    a file to log what the vehicle sends, in the tlog format, stamped in simulation time;
    ``trusted``: the test's link is a trusted one (``--link URL,trusted``: it may set up
    signing, and is obeyed unsigned).
    """

    def __init__(self, config: dict | None = None, params: dict[str, float] | None = None,
                 seed: int = 0, home: tuple[float, ...] = DEFAULT_HOME, sysid: int = 1,
                 keep: int = 100_000, tlog: str | os.PathLike | None = None,
                 trusted: bool = False, phase: int = 0) -> None:
        tree = Tree(Config.from_dict(config or {}, base=vehicle_config()))
        registry = ParamRegistry()
        for name, value in (params or {}).items():
            tree = registry.set(tree, name, value)
        self.autopilot = Autopilot(tree, home=home, sysid=sysid, seed=seed, phase=phase)
        self.dt_s = 1.0 / tree.config.sim.rate_hz
        self._session = PeerSession(self.autopilot)
        self._rx = mavlink.MAVLink(None, GCS_SYSID, GCS_COMPID)  # parses what the vehicle sends
        self._rx.robust_parsing = True
        self.mav = mavlink.MAVLink(_ToVehicle(self), GCS_SYSID, GCS_COMPID)
        self.target_system, self.target_component = sysid, 1
        self.inbox: deque[Any] = deque(maxlen=keep)
        self._tlog = open(tlog, "wb") if tlog is not None else None  # stamped in simulation time
        self._session.connect(PEER, trusted=trusted)
        self._swarm: LockstepSwarm | None = None  # one of a swarm: a step steps them all

    @property
    def time_s(self) -> float:
        """Simulation time (s)."""
        return self.autopilot.time_s

    @property
    def vehicle(self):
        """The flight core, for reading the truth (``vehicle.signals()``)."""
        return self.autopilot.vehicle

    def mode_mapping(self) -> dict[str, int]:
        """Mode names to ArduCopter numbers, as pymavlink's ``mode_mapping()`` gives them."""
        return mavutil.mode_mapping_byname(mavlink.MAV_TYPE_HEXAROTOR)

    def deliver(self, datagram: bytes) -> None:
        """One datagram from the test to the vehicle; its replies land in the inbox. Frames the
        codec refuses are told to the autopilot, as the runtime does."""
        self._session.receive_data(PEER, datagram)
        self._receive()

    def send(self, msg: Any) -> None:
        """Send a pymavlink message object (e.g. from ``sim.mav.*_encode(...)``)."""
        self.deliver(bytes(msg.pack(self.mav)))

    def step(self) -> None:
        """One control tick (of the whole swarm, for one of a :class:`LockstepSwarm`)."""
        if self._swarm is not None:
            self._swarm.step()
            return
        self._session.tick(self.dt_s)
        self._receive()

    def advance(self, seconds: float) -> None:
        """Step whole ticks for ``seconds`` of simulation time."""
        for _ in range(max(0, int(round(seconds / self.dt_s)))):
            self.step()

    def recv_match(self, type: str | Iterable[str] | None = None, condition: Any = None,
                   blocking: bool = False, timeout: float | None = None) -> Any:
        """pymavlink's recv_match, with ``timeout`` in simulation seconds (stepping as needed)."""
        wanted = None if type is None else ({type} if isinstance(type, str) else set(type))
        deadline = self.time_s + (timeout if timeout is not None else (math.inf if blocking else 0.0))
        while True:
            while self.inbox:
                msg = self.inbox.popleft()
                if wanted is None or msg.get_type() in wanted:
                    return msg
            if not blocking or self.time_s >= deadline:
                return None
            self.step()

    def drain(self, type: str | None = None) -> list[Any]:
        """Everything received and not yet read (of ``type``), emptying the inbox."""
        out = [m for m in self.inbox if type is None or m.get_type() == type]
        self.inbox.clear()
        return out

    def close(self) -> None:
        """Close the tlog, if any."""
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    def _receive(self) -> None:
        """The frames the vehicle sent: logged, parsed into the inbox."""
        for frame in self._session.data_to_send(PEER):
            if self._tlog is not None:
                self._tlog.write(struct.pack(">Q", int(self.time_s * 1e6)) + frame)
            for m in self._rx.parse_buffer(frame) or []:
                self.inbox.append(m)


class LockstepSwarm:
    """``count`` vehicles in-process and in lockstep, their flight cores stepped together (one
    :class:`~mavhexa.core.fleet.Fleet` call a tick), as ``mavhexa --count`` runs them.

    ``swarm[k]`` is vehicle k, a :class:`LockstepSim` (system id ``sysid + k``, seed
    ``seed + k``, homes on a grid ``spacing_m`` apart); stepping any of them (``advance``,
    ``recv_match``) steps the whole swarm, so every vehicle sees the same time::

        swarm = LockstepSwarm(3)
        swarm[1].mav.command_long_send(2, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, ...)
        ack = swarm[1].recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)
    """

    def __init__(self, count: int, config: dict | None = None,
                 params: dict[str, float] | None = None, seed: int = 0, sysid: int = 1,
                 home: tuple[float, ...] = DEFAULT_HOME, spacing_m: float = 5.0) -> None:
        if not 1 <= count <= 255 - sysid + 1:
            raise ValueError("count: 1 up to the system ids left from sysid to 255")
        homes = grid_homes(home, count, spacing_m)
        self.sims = [LockstepSim(config, params, seed + k, homes[k], sysid + k, phase=k)
                     for k in range(count)]
        self.fleet = Fleet([s.autopilot for s in self.sims])
        self.dt_s = self.sims[0].dt_s
        for sim in self.sims:
            sim._swarm = self

    def __len__(self) -> int:
        return len(self.sims)

    def __getitem__(self, k: int) -> LockstepSim:
        return self.sims[k]

    @property
    def time_s(self) -> float:
        """Simulation time (s), the same for every vehicle."""
        return self.sims[0].time_s

    def step(self) -> None:
        """One control tick of every vehicle."""
        for sim, out in zip(self.sims, self.fleet.tick(self.dt_s)):
            sim._session.ticked(self.dt_s, out)
            sim._receive()

    def advance(self, seconds: float) -> None:
        """Step whole ticks of every vehicle for ``seconds`` of simulation time."""
        self.sims[0].advance(seconds)  # one of them steps them all
