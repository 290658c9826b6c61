"""The hostile-input campaign, in process: datagrams through the real codec into a hovering vehicle.

:class:`Hovering` is a :class:`~mavhexa.testing.LockstepSim` flying GUIDED at 10 m. Datagrams
go in between ticks; :func:`invariant_problems` checks the invariants: a finite state, a
COMMAND_ACK for a valid command, a HEARTBEAT within 1.5 s of simulation time. :func:`campaign`
feeds it the sweep (one random-valued frame of every message of the dialect, both versions,
to us and broadcast), SETUP_SIGNING with hostile fields, the systematic NaN/inf set and
:func:`~ground_tools.robustness.corpus.datagrams`; and runs every SETUP_SIGNING special on a
fresh vehicle on the ground (:func:`signing_specials`), where it is not refused for being armed.
It reports what was tried, which message ids reached the autopilot, what was refused (by
reason and by message), the autopilot's internal faults, and every crash -- an exception
escaping ``LockstepSim.deliver`` or ``step`` -- with the message and a hex dump of the datagram;
a crash never stops the campaign (a vehicle left broken is replaced and counted).
"""

from __future__ import annotations

import inspect
import math
import random
import resource
import time
import traceback
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness import corpus
from mavhexa.testing import LockstepSim, lockstep

ALT_M = 10.0
HEARTBEAT_WITHIN_S = 1.5  # simulation time; HEARTBEAT is sent at 1 Hz
CHECK_EVERY = 250         # datagrams between invariant checks in the campaign
CI_COUNT, FULL_COUNT = 5_000, 1_000_000  # random datagrams after the systematic part
FULL_TICK_EVERY = 4       # the full run ticks once every this many datagrams (CI: 0-3 after each)
CRASHES_KEPT = 5          # distinct crashes recorded with their datagram
#: where the autopilot counts the exceptions its guard caught (an int, a Counter by cause, or
#: an object with ``total``); the first attribute found is read. SYS_STATUS errors_count4 too.
FAULT_COUNTERS = ("faults", "fault_count", "internal_faults")
m = mavlink


class Hovering:
    """A vehicle in GUIDED at ALT_M, fed datagrams between ticks. ``params``: MAVLink
    parameters set before the flight."""

    def __init__(self, seed: int = 0, params: dict[str, float] | None = None) -> None:
        self.sim = sim = LockstepSim(params=params, seed=seed, keep=10_000)
        self.signing_resets = 0
        self.watch = HeartbeatWatch()
        _takeoff(sim.mav)
        sim.advance(8.0)
        sim.drain()
        self.watch.since_s = sim.time_s
        self.datagrams = 0

    @property
    def rejected(self) -> int:
        """Frames the codec refused so far (what SYS_STATUS errors_comm counts)."""
        return self.sim.autopilot.rejects.total

    def feed(self, datagram: bytes, ticks: int = 0) -> None:
        """One datagram, then ``ticks`` control ticks."""
        self.datagrams += 1
        self.sim.deliver(datagram)
        for _ in range(ticks):
            self.sim.step()

    def finite(self) -> bool:
        return finite(self.sim)

    def restore(self) -> None:
        """Back to the hover at ALT_M: valid frames may legitimately move it (a zero-filled
        short set point, say, is a landing at home). A key the fuzz managed to set (only
        possible on the ground) is cleared as a reboot without a key file would, so the
        campaign's unsigned frames count again."""
        sim = self.sim
        signing = sim.autopilot.signing
        if signing.active or signing.timestamp:
            signing.set_key(None)
            signing.timestamp = 0
            self.signing_resets += 1
        mav = sim.mav
        _takeoff(mav)
        mav.set_position_target_local_ned_send(0, 1, 1, m.MAV_FRAME_LOCAL_NED, 0b100111111000,
                                               0, 0, -ALT_M, 0, 0, 0, 0, 0, 0, 0, 0)
        sim.drain()

    def problems(self) -> list[str]:
        """What is wrong now (empty: finite, answering commands, sending heartbeats)."""
        return invariant_problems(self.sim, watch=self.watch)


def _takeoff(mav: Any) -> None:
    mav.command_long_send(1, 1, m.MAV_CMD_DO_SET_MODE, 0, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4,
                          0, 0, 0, 0, 0)
    mav.command_long_send(1, 1, m.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    mav.command_long_send(1, 1, m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, ALT_M)


def finite(sim: LockstepSim) -> bool:
    k = sim.vehicle.signals().kin
    return all(math.isfinite(v) for v in (*k.pos_ned_m, *k.vel_ned_m_s, *k.euler_rad,
                                         *k.rate_frd_rad_s, *k.omega_rad_s))


class HeartbeatWatch:
    """What the checks of one vehicle know of its heartbeats, so a check need not step the
    vehicle to the next one: ``since_s``, the previous check (everything in the inbox came
    after it); ``seen_s``, a lower bound on when the latest HEARTBEAT seen was sent."""

    def __init__(self) -> None:
        self.since_s: float | None = None
        self.seen_s: float | None = None


def invariant_problems(sim: LockstepSim, crashes: Crashes | None = None,
                       watch: HeartbeatWatch | None = None) -> list[str]:
    """What is wrong with ``sim`` now (empty: finite, answers a COMMAND_LONG with a
    COMMAND_ACK, sent a HEARTBEAT within the last HEARTBEAT_WITHIN_S or sends one within
    that). Never raises: an exception is a problem (and, given ``crashes``, a crash of phase
    "check"). ``watch``: the heartbeats in the inbox since the previous check count (a
    HEARTBEAT there was sent after that check), so a check waits only when none is recent."""
    out = []

    def attempt(what: str, fn: Any) -> Any:
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - a check that raises is a finding
            out.append(f"{what} raised {_exc_name(exc)}")
            if crashes is not None:
                crashes.record(b"", exc, f"check: {what}")
            return None

    now = sim.time_s
    if attempt("finite", lambda: finite(sim)) is False:
        out.append("state not finite")
    inbox = attempt("drain", sim.drain) or []
    if watch is not None and watch.since_s is not None and any(
            msg.get_type() == "HEARTBEAT" for msg in inbox):
        watch.seen_s = watch.since_s
    sent = attempt("REQUEST_MESSAGE", lambda: sim.mav.command_long_send(
        1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, m.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0) or True)
    acks = attempt("drain", lambda: sim.drain("COMMAND_ACK")) or []
    if sent and not any(a.command == m.MAV_CMD_REQUEST_MESSAGE for a in acks):
        out.append("no COMMAND_ACK")
    if watch is None or watch.seen_s is None or now - watch.seen_s > HEARTBEAT_WITHIN_S:
        beat = attempt("HEARTBEAT", lambda: sim.recv_match(type="HEARTBEAT", blocking=True,
                                                           timeout=HEARTBEAT_WITHIN_S) or False)
        if beat is False:
            out.append("no HEARTBEAT")
        elif beat is not None and watch is not None:
            watch.seen_s = sim.time_s - sim.dt_s
    attempt("drain", sim.drain)
    if watch is not None:
        watch.since_s = sim.time_s
    return out


# --------------------------------------------------------------------------- records


def message_types(datagram: bytes) -> list[str]:
    """The messages a datagram carries, as a fresh parser reads them (for crash records)."""
    parser = m.MAVLink(None, 1, 1)
    parser.robust_parsing = True
    try:
        msgs = parser.parse_buffer(datagram) or []
    except Exception:  # noqa: BLE001
        msgs = []
    names = [msg.get_type() for msg in msgs]
    if names:
        return names
    if len(datagram) >= 6 and datagram[0] in (m.PROTOCOL_MARKER_V1, m.PROTOCOL_MARKER_V2):
        return [f"{corpus.message_name(corpus.layout(datagram)[2])}?"] if len(datagram) >= 10 or \
            datagram[0] == m.PROTOCOL_MARKER_V1 else ["(short frame)"]
    return ["(no frame)"]


class Crashes:
    """Exceptions that escaped the vehicle: counted by kind (type, innermost frame, phase);
    the first CRASHES_KEPT kinds with the message types, the datagram in hex and the
    traceback's last frames."""

    def __init__(self) -> None:
        self.count = 0
        self.kinds: Counter[str] = Counter()
        self.records: list[dict] = []

    def record(self, datagram: bytes, exc: BaseException, phase: str) -> None:
        self.count += 1
        tb = traceback.extract_tb(exc.__traceback__)
        where = f"{tb[-1].filename.rsplit('/', 2)[-1]}:{tb[-1].lineno} in {tb[-1].name}" if tb else "?"
        name = _exc_name(exc)
        kind = f"{name} at {where} ({phase.split(':')[0]})"
        self.kinds[kind] += 1
        if self.kinds[kind] == 1 and len(self.records) < CRASHES_KEPT:
            self.records.append({
                "kind": kind, "phase": phase, "error": f"{name}: {exc}"[:300],
                "messages": message_types(datagram) if datagram else [], "datagram_hex": datagram.hex(),
                "traceback": "".join(traceback.format_exception(exc, limit=-4))[-2000:]})

    def report(self) -> dict:
        return {"crashes": self.count, "crash_kinds": dict(self.kinds), "crash_records": self.records,
                "first_crash": self.records[0]["traceback"] if self.records else None}


def _exc_name(exc: BaseException) -> str:
    """``struct.error`` rather than ``error``; builtins bare."""
    cls = type(exc)
    return cls.__qualname__ if cls.__module__ == "builtins" else f"{cls.__module__}.{cls.__qualname__}"


class Coverage:
    """Which message ids reached ``Autopilot.handle`` (passed framing and signing), counted
    by wrapping it on each vehicle the campaign uses."""

    def __init__(self) -> None:
        self.handled: Counter[int] = Counter()
        self.on = True  # off: not counted (the campaign's own checks)

    def watch(self, sim: LockstepSim) -> LockstepSim:
        ap = sim.autopilot
        handle, handled = ap.handle, self.handled

        def counting(msg: Any, peer: Any, *args: Any, **kwargs: Any) -> Any:
            if self.on:
                handled[msg.get_msgId()] += 1
            return handle(msg, peer, *args, **kwargs)
        ap.handle = counting
        return sim


class Faults:
    """The autopilot's internal-fault counts (exceptions its guard caught), summed over the
    vehicles the campaign used; None if this autopilot has no such counter."""

    def __init__(self) -> None:
        self.by_cause: Counter[str] = Counter()
        self.total: int | None = None
        self.traces: list[str] = []
        self.source: str | None = None

    def add(self, ap: Any) -> None:
        count = internal_faults(ap)
        if count is None:
            return
        self.source = count[0]
        self.total = (self.total or 0) + count[1]
        self.by_cause.update(count[2])
        for trace in getattr(ap, "fault_traces", None) or []:
            if len(self.traces) < CRASHES_KEPT and trace not in self.traces:
                self.traces.append(str(trace)[-2000:])

    def report(self) -> dict:
        return {"internal_faults": self.total, "internal_faults_by_cause": dict(self.by_cause),
                "internal_fault_traces": self.traces,
                "internal_faults_source": self.source or f"none found (looked for Autopilot."
                                                         f"{'/'.join(FAULT_COUNTERS)})"}


def internal_faults(ap: Any) -> tuple[str, int, dict[str, int]] | None:
    """(where it was read, total, by cause) from the autopilot's fault counter, or None."""
    for name in FAULT_COUNTERS:
        value = getattr(ap, name, None)
        if value is None or callable(value):
            continue
        if isinstance(value, bool):
            continue
        if isinstance(value, int):
            return f"Autopilot.{name}", value, {}
        if isinstance(value, Mapping):
            causes = {str(k): int(v) for k, v in value.items()}
            return f"Autopilot.{name}", sum(causes.values()), causes
        total = getattr(value, "total", None)
        if isinstance(total, int):
            return f"Autopilot.{name}.total", total, {}
    return None


def errors_count4(ap: Any) -> int | None:
    """SYS_STATUS errors_count4 as the autopilot would send it now (None if unreadable)."""
    try:
        view = ap.view()
        return int(view.rx_errors[4])
    except Exception:  # noqa: BLE001 - an older View without rx_errors
        return None


# --------------------------------------------------------------------------- SETUP_SIGNING


def _trusted_connect(sim: LockstepSim) -> bool:
    """Make the test peer a trusted link (an autopilot that knows trusted links); whether it could."""
    try:
        if "trusted" not in inspect.signature(sim.autopilot.connect).parameters:
            return False
        sim.autopilot.connect(lockstep.PEER, trusted=True)
        return True
    except Exception:  # noqa: BLE001
        return False


def _signed_commands(sim: LockstepSim, key: bytes, clock: int, n: int = 2) -> list[str]:
    """``n`` state-changing COMMAND_LONGs signed with ``key`` by a pymavlink client whose
    clock is at ``clock`` (it packs ``clock + k``, truncating to 48 bits as pymavlink does);
    the outcome of each: "accepted", "result N", "no ACK", or "client cannot sign"."""
    mav = m.MAVLink(None, lockstep.GCS_SYSID, lockstep.GCS_COMPID)
    mav.signing.secret_key, mav.signing.sign_outgoing = key, True
    mav.signing.link_id, mav.signing.timestamp = 0, clock + 1
    out = []
    for _ in range(n):
        msg = mav.command_long_encode(1, 1, m.MAV_CMD_SET_MESSAGE_INTERVAL, 0, m.MAVLINK_MSG_ID_ATTITUDE,
                                      100000, 0, 0, 0, 0, 0)
        try:
            data = bytes(msg.pack(mav))
        except Exception:  # noqa: BLE001 - struct.error beyond 2**64
            out.append("client cannot sign")
            continue
        sim.drain()
        sim.deliver(data)
        ack = next((a for a in sim.drain("COMMAND_ACK") if a.command == m.MAV_CMD_SET_MESSAGE_INTERVAL), None)
        out.append("no ACK" if ack is None else "accepted" if ack.result == m.MAV_RESULT_ACCEPTED
                   else f"result {ack.result}")
    return out


def _verified(sim: LockstepSim, key: bytes, seconds: float = 1.0) -> str:
    """How many of the vehicle's frames over ``seconds`` a pymavlink client with ``key`` (clock
    at 0) accepts: "k/n" (a saturated or wrapped timestamp shows as replays)."""
    sim.drain()
    sim.advance(seconds)
    rx = m.MAVLink(None, lockstep.GCS_SYSID, lockstep.GCS_COMPID)
    rx.signing.secret_key = key
    ok = n = 0
    for msg in sim.drain():
        n += 1
        try:
            rx.decode(bytearray(msg.get_msgbuf()))
            ok += 1
        except Exception:  # noqa: BLE001 - "Invalid signature": bad, old or stale
            pass
    return f"{ok}/{n}"


def _key_in(frame_: bytes) -> bytes | None:
    try:
        return bytes(m.MAVLink(None, 1, 1).decode(bytearray(frame_)).secret_key)
    except Exception:  # noqa: BLE001
        return None


def signing_specials(seed: int = 0, crashes: Crashes | None = None, coverage: Coverage | None = None,
                     faults: Faults | None = None) -> dict:
    """Every :func:`corpus.setup_signing_specials` case on a fresh vehicle on the ground, over
    the ordinary link and (if the autopilot has them) a trusted one. Each: the frames, 0.25 s
    of ticks (signed telemetry goes out), the invariants, and -- if a key is now set -- what
    its owner sees: how many of the vehicle's frames over 1 s a keyed pymavlink accepts, and
    whether two signed COMMAND_LONGs from a pymavlink clock at the timestamp it asked for get
    through (``owner_locked_out`` lists the cases where the last did not). A rotation whose
    first key the link refuses gets it the operator's way (``signing.set_key``), so the signed
    rotation is still tried."""
    crashes = crashes if crashes is not None else Crashes()
    cases, problems, lockouts = [], set(), []
    for what, frames in corpus.setup_signing_specials(seed):
        for trusted in (False, True):
            if trusted and what["signed"]:
                continue  # the rotation is signed: the link does not matter
            sim = LockstepSim(seed=seed)
            if coverage is not None:
                coverage.watch(sim)
            if trusted and not _trusted_connect(sim):
                continue
            case = dict(what, trusted=trusted)
            ap = sim.autopilot
            for i, data in enumerate(frames):
                phase = "signing special"
                try:
                    sim.deliver(data)
                    if i == 0 and what["signed"] and not ap.signing.active:
                        ap.signing.set_key(bytes.fromhex(what["first_key"]), 1)  # the operator's key
                        case["first_key_set_by"] = "operator"
                    phase = "signing special: ticks"
                    sim.advance(0.25)
                except Exception as exc:  # noqa: BLE001 - a crash is what this campaign counts
                    crashes.record(data, exc, phase)
                    case["crash"] = f"{_exc_name(exc)}: {exc}"[:200]
            case["texts"] = sorted({t.text for t in _safe(sim.drain, "STATUSTEXT")
                                    if "SETUP_SIGNING" in t.text or "igning" in t.text})
            case["signing_on"] = ap.signing.active
            case["local_timestamp"] = ap.signing.timestamp
            case["problems"] = invariant_problems(sim, crashes)
            problems.update(case["problems"])
            if ap.signing.active:
                key = ap.signing.key
                new_key = key == _key_in(frames[-1])
                clock = what["initial_timestamp"] if new_key else 1000 + len(frames)
                try:
                    case["vehicle_frames_verified"] = _verified(sim, key)
                    case["signed_commands"] = _signed_commands(sim, key, clock)
                except Exception as exc:  # noqa: BLE001
                    crashes.record(b"", exc, "signing special: owner probe")
                    case["signed_commands"] = [f"raised {_exc_name(exc)}"]
                if case["signed_commands"][-1] != "accepted":
                    lockouts.append({k: case[k] for k in ("initial_timestamp", "target_system", "key",
                                                          "signed", "trusted", "local_timestamp",
                                                          "signed_commands", "vehicle_frames_verified")
                                     if k in case})
            if faults is not None:
                faults.add(ap)
            cases.append(case)
    return {"tried": len(cases), "keyed": sum(c["signing_on"] for c in cases),
            "refused": sum(not c["signing_on"] for c in cases),
            "crashed": sum("crash" in c for c in cases), "problems": sorted(problems),
            "owner_locked_out": lockouts, "cases": cases}


def _safe(fn: Any, *args: Any) -> list:
    try:
        return fn(*args)
    except Exception:  # noqa: BLE001
        return []


# --------------------------------------------------------------------------- the campaign


def _head_id(datagram: bytes) -> int | None:
    """The message id in the first frame header of a datagram (None: no header)."""
    if len(datagram) >= 10 and datagram[0] == m.PROTOCOL_MARKER_V2:
        return datagram[7] | datagram[8] << 8 | datagram[9] << 16
    if len(datagram) >= 6 and datagram[0] == m.PROTOCOL_MARKER_V1:
        return datagram[5]
    return None


def systematic(full: bool = False, seed: int = 0) -> tuple[list[bytes], int]:
    """The deterministic part, and how many of it are NaN/inf variants: the sweep of every
    dialect message, the SETUP_SIGNING specials (to the hovering, armed vehicle: refused), the
    handled samples, and NaN/+inf/-inf in each float field of each handled sample (with
    ``full``, of each sweep frame as well)."""
    sweep = corpus.sweep(seed)
    specials = [f for _what, frames in corpus.setup_signing_specials(seed) for f in frames]
    samples = corpus.corpus()
    nan = list(corpus.not_finite_variants(samples + (sweep if full else [])))
    return [*sweep, *specials, *samples, *nan], len(nan)


class _Target:
    """The hovering vehicle the campaign feeds, replaced by a fresh one if a crash leaves it
    broken; the figures of the replaced ones are kept."""

    def __init__(self, seed: int, coverage: Coverage, faults: Faults) -> None:
        self.coverage, self.faults, self.seed = coverage, faults, seed
        self.rejected: Counter[str] = Counter()
        self.restarts = self.signing_resets = 0
        self.hovering = self._fresh()

    def _fresh(self) -> Hovering:
        hovering = Hovering(self.seed + self.restarts)
        self.coverage.watch(hovering.sim)
        return hovering

    def retire(self) -> None:
        """Take the figures of the current vehicle (at a replacement, and at the end)."""
        h = self.hovering
        self.rejected.update(h.sim.autopilot.rejects.totals)
        self.faults.add(h.sim.autopilot)
        self.signing_resets += h.signing_resets

    def replace(self) -> None:
        self.retire()
        self.restarts += 1
        self.hovering = self._fresh()


def campaign(full: bool = False, seed: int = 0, count: int | None = None) -> dict:
    """The systematic part and random hostile datagrams (5,000, or 1,000,000 with ``full``;
    or ``count``) into a hovering vehicle, then the SETUP_SIGNING specials on fresh ones on
    the ground; the figures. ``rss_growth_kib``: the peak resident size's growth from the
    middle of the stream to its end (a leak would show there); ``datagrams_per_s``: over the
    stream, ticks and checks included."""
    count = (FULL_COUNT if full else CI_COUNT) if count is None else count
    t0 = time.monotonic()
    rng = random.Random(seed)
    crashes, coverage, faults = Crashes(), Coverage(), Faults()
    target = _Target(seed, coverage, faults)
    problems: set[str] = set()
    sent: Counter[int] = Counter()
    refused: Counter[str] = Counter()
    prefix, n_nan = systematic(full, seed)
    half, total = len(prefix) + count // 2, len(prefix) + count
    datagrams = ticks = 0
    rss0 = _peak_rss_kib()

    def check() -> list[str]:
        coverage.on = False  # the checks' own frames are not coverage
        try:
            return invariant_problems(target.hovering.sim, crashes, target.hovering.watch)
        finally:
            coverage.on = True

    for i, data in enumerate(_chain(prefix, corpus.datagrams(count, seed))):
        if i == half:  # from here on, with the inbox drained, memory should stay flat
            problems.update(check())
            rss0 = _peak_rss_kib()
        sim = target.hovering.sim
        n = (1 if i % FULL_TICK_EVERY == 0 else 0) if full else rng.randrange(4)
        before = sim.autopilot.rejects.total
        head = _head_id(data)
        known = head in m.mavlink_map
        if known:
            sent[head] += 1
        datagrams += 1
        ticks += n
        phase = "deliver"
        try:
            sim.deliver(data)
            phase = "tick"
            for _ in range(n):
                sim.step()
        except Exception as exc:  # noqa: BLE001 - a crash is what this campaign counts
            crashes.record(data, exc, phase)
            if check():  # left broken: go on with a fresh vehicle
                problems.add(f"broken after a crash ({_exc_name(exc)})")
                target.replace()
                continue
        delta = sim.autopilot.rejects.total - before
        if delta:
            refused[corpus.message_name(head) if known
                    else "(unknown id)" if head is not None else "(no frame)"] += delta
        if i % CHECK_EVERY == CHECK_EVERY - 1 or i == total - 1:
            found = check()
            problems.update(found)
            coverage.on = False
            try:
                target.hovering.restore()
            except Exception as exc:  # noqa: BLE001
                crashes.record(b"", exc, "check: restore")
                found = found or ["restore raised"]
            coverage.on = True
            if found and check():
                target.replace()
    stream_s = time.monotonic() - t0
    rss_growth = _peak_rss_kib() - rss0
    ap = target.hovering.sim.autopilot
    k = target.hovering.sim.vehicle.signals().kin
    fault_count4 = errors_count4(ap)
    still_flying, altitude = ap.modes.flying, -k.pos_ned_m[2]
    counters = dict(getattr(ap, "counters", {}))
    target.retire()
    specials = signing_specials(seed, crashes, faults=faults)
    covered = set(coverage.handled) & set(corpus.DIALECT_IDS)
    return {
        "datagrams": datagrams, "systematic": len(prefix), "not_finite_variants": n_nan,
        "rejected": sum(target.rejected.values()), "rejected_by_reason": dict(target.rejected),
        "refused_by_message": dict(refused.most_common()),
        **crashes.report(),
        "problems": sorted(problems | set(specials["problems"])),
        "still_flying": still_flying, "altitude_m": altitude, "rss_growth_kib": rss_growth,
        "ids_in_dialect": len(corpus.DIALECT_IDS), "ids_sent": len(set(sent) & set(corpus.DIALECT_IDS)),
        "ids_covered": len(covered),
        "ids_not_covered": sorted(corpus.message_name(i) for i in set(corpus.DIALECT_IDS) - covered),
        "messages_handled": sum(coverage.handled.values()),
        **faults.report(), "errors_count4": fault_count4, "autopilot_counters": counters,
        "restarts": target.restarts, "signing_resets": target.signing_resets,
        "signing_specials": specials, "ticks": ticks, "check_every": CHECK_EVERY,
        "seconds": round(time.monotonic() - t0, 1), "stream_seconds": round(stream_s, 1),
        "datagrams_per_s": round(datagrams / stream_s) if stream_s else None,
    }


def _chain(*parts: Iterable[bytes]) -> Iterator[bytes]:
    for part in parts:
        yield from part


def _peak_rss_kib() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
