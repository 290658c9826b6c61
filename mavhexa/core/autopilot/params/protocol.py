"""The PARAM_* protocol (vehicle side) over a :class:`~mavhexa.core.autopilot.params.table.ParamRegistry`."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavhexa.core.autopilot.params.table import ParamError, ParamRegistry
from mavhexa.core.autopilot.params.tree import Tree

PARAMS_PER_TICK = 10   # PARAM_VALUEs sent per tick while answering PARAM_REQUEST_LIST
NUMERIC_TYPES = frozenset(range(mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_REAL64 + 1))

Peer = Any
Out = tuple[Any, Any]


class ParamService:
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET over a registry.

    ``get_tree`` and ``apply`` read and replace the live tree; ``notify(severity, text)``
    reports refusals; ``persist(tree, name)`` (optional) is called with the new tree and the
    parameter's name after every accepted change (it must not block: the shell saves off the
    loop). ``get_stored`` (optional) reads the storage a reboot loads: a reboot-only parameter
    (:attr:`ParamDef.reboot`) is then validated against it and handed to ``persist`` without
    being applied, and is read back (PARAM_VALUE) from it; a STATUSTEXT says a reboot applies
    it. Without ``get_stored`` every parameter is applied live.
    """

    def __init__(self, registry: ParamRegistry, get_tree: Callable[[], Tree],
                 apply: Callable[[Tree], None], notify: Callable[[int, str], None],
                 persist: Callable[[Tree, str], None] | None = None,
                 get_stored: Callable[[], Tree] | None = None) -> None:
        self.registry, self._get, self._apply, self._notify = registry, get_tree, apply, notify
        self.persist = persist
        self._stored = get_stored
        self._queues: dict[Peer, deque[int]] = {}

    def _deferred(self, index: int) -> bool:
        """True if parameter ``index`` is stored for the next reboot rather than applied."""
        return self._stored is not None and self.registry.defs[index].reboot

    def _message(self, index: int, live: Tree | None = None) -> Any:
        """PARAM_VALUE of ``index``: the stored value of a reboot-only parameter, else the live one."""
        if self._deferred(index):
            tree = self._stored()  # type: ignore[misc]
        else:
            tree = live if live is not None else self._get()
        return self.registry.value_message(tree, index)

    def value(self, name: str) -> float:
        """The value a GCS reads for ``name`` (KeyError if unknown): the stored one for a
        reboot-only parameter, else the live one."""
        index = self.registry.index[name]
        tree = self._stored() if self._deferred(index) else self._get()  # type: ignore[misc]
        return self.registry.get(tree, name)

    def request_list(self, peer: Peer) -> None:
        """Queue every parameter for ``peer`` (sent PARAMS_PER_TICK at a time by :meth:`drain`)."""
        self._queues[peer] = deque(range(len(self.registry)))

    @property
    def sending(self) -> bool:
        """Parameters are queued for :meth:`drain` to send."""
        return bool(self._queues)

    def drain(self) -> list[Out]:
        out: list[Out] = []
        if not self._queues:
            return out
        tree = self._get()
        for peer in list(self._queues):
            q = self._queues[peer]
            for _ in range(min(PARAMS_PER_TICK, len(q))):
                out.append((peer, self._message(q.popleft(), tree)))
            if not q:
                del self._queues[peer]
        return out

    def forget(self, peer: Peer) -> None:
        self._queues.pop(peer, None)

    def request_read(self, msg, peer: Peer) -> list[Out]:
        reg = self.registry
        if msg.param_index >= 0:
            index = msg.param_index if msg.param_index < len(reg) else None
        else:
            index = reg.index.get(_name(msg.param_id))
        if index is None:
            return []
        return [(peer, self._message(index))]

    def set(self, msg, peer: Peer) -> list[Out]:
        """Apply a PARAM_SET (store it, for a reboot-only parameter); answer with PARAM_VALUE
        (the new value to all, or the old one to the sender when refused, plus a STATUSTEXT)."""
        reg, name = self.registry, _name(msg.param_id)
        if name not in reg.index:
            self._notify(mavlink.MAV_SEVERITY_WARNING, f"PARAM_SET: unknown parameter {name}")
            return []
        index = reg.index[name]
        try:
            if msg.param_type not in NUMERIC_TYPES:
                raise ParamError(f"{name} refused: param_type {msg.param_type} is not numeric")
            if self._deferred(index):
                new = self.store_for_reboot(name, msg.param_value)
            else:
                new = reg.set(self._get(), name, msg.param_value)
                self._apply(new)
        except (ParamError, ValueError) as exc:
            self._notify(mavlink.MAV_SEVERITY_WARNING, str(exc))
            return [(peer, self._message(index))]
        if self.persist is not None and not self._deferred(index):
            self.persist(new, name)
        return [(None, reg.value_message(new, index))]

    def store_for_reboot(self, name: str, value: float) -> Tree:
        """Set reboot-only parameter ``name`` in the storage (validated against it; ParamError
        if refused), hand it to ``persist``, and say so when it differs from the live value;
        the new stored tree."""
        reg = self.registry
        if self._stored is None or not reg.reboot_required(name):
            raise ParamError(f"{name} is not stored for a reboot")
        new = reg.set(self._stored(), name, value)
        if self.persist is not None:
            self.persist(new, name)
        stored = reg.get(new, name)
        if stored != reg.get(self._get(), name):
            self._notify(mavlink.MAV_SEVERITY_NOTICE, f"{name} = {stored:g} stored: reboot to apply")
        return new


def _name(param_id: Any) -> str:
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", "replace")
    return str(param_id).split("\0", 1)[0].strip()
