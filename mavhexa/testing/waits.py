"""Waiting on a vehicle's messages, with timeouts in the vehicle's (simulation) time.

Every helper takes a *source*: anything with pymavlink's ``recv_match(type=..., blocking=...,
timeout=...)``, i.e. a ``mavutil`` connection or a :class:`~mavhexa.testing.LockstepSim`.
Time is read from the messages themselves (``time_boot_ms``, ``time_usec``), so a vehicle at
50x real time gives a 30 s timeout in 0.6 wall seconds, and a lockstep one in less.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

#: wall-clock backstop per call, so a vehicle that stops talking cannot hang a test
WALL_LIMIT_S = 120.0


def vehicle_time_s(msg) -> float | None:
    """The vehicle's clock in a message (s), if it carries one."""
    ms = getattr(msg, "time_boot_ms", None)
    if ms is not None:
        return ms / 1000.0
    us = getattr(msg, "time_usec", None)
    return us / 1e6 if us else None


def messages(source, types: str | Iterable[str] | None, timeout_s: float):
    """Messages of ``types`` from ``source`` until ``timeout_s`` of vehicle time has passed."""
    wanted = None if types is None else ({types} if isinstance(types, str) else set(types))
    start = None
    wall_deadline = time.monotonic() + WALL_LIMIT_S
    while True:
        msg = source.recv_match(blocking=True, timeout=0.5)
        if msg is None:
            if time.monotonic() > wall_deadline:
                raise TimeoutError(f"the vehicle sent nothing for {WALL_LIMIT_S:g} wall seconds")
            continue
        t = vehicle_time_s(msg)
        if t is not None:
            start = t if start is None else start
            if t - start > timeout_s:
                return
        if wanted is None or msg.get_type() in wanted:
            yield msg


def wait_message(source, types: str | Iterable[str], condition: Callable | None = None,
                 timeout_s: float = 30.0):
    """The first message of ``types`` meeting ``condition`` within ``timeout_s`` vehicle seconds."""
    for msg in messages(source, types, timeout_s):
        if condition is None or condition(msg):
            return msg
    raise TimeoutError(f"no {types}{' meeting the condition' if condition else ''} within "
                       f"{timeout_s:g} s of vehicle time")


def assert_holds(source, types: str | Iterable[str], predicate: Callable, duration_s: float,
                 timeout_s: float = 60.0, what: str = "the condition", enter: Callable | None = None):
    """Wait (up to ``timeout_s``) until ``predicate(msg)`` holds (or the stricter ``enter``,
    so that noise at the edge does not end the hold at once), then require ``predicate`` for
    ``duration_s``.

    Both in vehicle time. Fails with the first message that broke it; returns the last message.
    """
    first = wait_message(source, types, predicate if enter is None else enter, timeout_s)
    start = vehicle_time_s(first)
    last = first
    for msg in messages(source, types, duration_s + 5.0):
        t = vehicle_time_s(msg)
        if not predicate(msg):
            raise AssertionError(f"{what} broke after {t - start:.2f} s of the {duration_s:g} s "
                                 f"required: {msg}")
        last = msg
        if t is not None and t - start >= duration_s:
            return last
    raise AssertionError(f"{what}: the vehicle stopped sending {types}")


def altitude_within(source, target_m: float, tol_m: float, duration_s: float,
                    timeout_s: float = 60.0):
    """Assert the altitude (-LOCAL_POSITION_NED.z: the vehicle's estimate, with its noise)
    stays within +-tol_m of target_m for duration_s, from when it is first within half that."""
    return assert_holds(source, "LOCAL_POSITION_NED", lambda m: abs(-m.z - target_m) <= tol_m,
                        duration_s, timeout_s, what=f"altitude {target_m:g} +- {tol_m:g} m",
                        enter=lambda m: abs(-m.z - target_m) <= 0.5 * tol_m)
