"""Hostile input in process, with Hypothesis: random-valued and mutated MAVLink 1 and 2 frames
of every message of the dialect (not only the handled ones), NaN and infinities in every float
field, SETUP_SIGNING with hostile fields, random datagrams; through the real codec into a
vehicle hovering at 10 m, interleaved with ticks. It must not raise, never go NaN, keep sending
heartbeats and answering commands, and count what it refused."""

from __future__ import annotations

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness import corpus, fuzz
from ground_tools.robustness.fuzz import ALT_M, Hovering
from mavhexa.core.autopilot.autopilot import HANDLED_MESSAGES
from mavhexa.core.autopilot.rejects import REPORT_EVERY_S

M = mavlink
FRAMES = corpus.corpus()
SWEEP = corpus.sweep()
SPECIALS = [f for _what, frames in corpus.setup_signing_specials() for f in frames]


@pytest.fixture(scope="module")
def hovering() -> Hovering:
    return Hovering()


def test_the_corpus_covers_every_handled_message_in_both_versions():
    ids = {corpus.layout(f)[2]: f[0] for f in FRAMES}
    names = {corpus.message_class(n).id: n for n in HANDLED_MESSAGES}
    assert set(names) <= set(ids)
    v1 = {corpus.layout(f)[2] for f in FRAMES if f[0] == M.PROTOCOL_MARKER_V1}
    assert v1 == {i for i in names if i <= corpus.V1_MAX_ID}
    parser = M.MAVLink(None, 1, 1)
    assert all(parser.decode(bytearray(f)).get_msgId() == corpus.layout(f)[2] for f in FRAMES)


def test_patched_frames_keep_framing_and_carry_the_value():
    frame = corpus.pack(M.MAVLink(None, 255, 190).command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    msg = M.MAVLink(None, 1, 1).decode(bytearray(corpus.patched(frame, "param3", math.inf)))
    assert msg.param3 == math.inf and msg.param1 == 1.0 and msg.command == 400
    short = M.MAVLink(None, 1, 1).decode(bytearray(corpus.with_payload(frame, frame[10:14])))
    assert short.param1 == 1.0 and short.command == 0  # zero-filled, as MAVLink 2 allows


def _decode(frame: bytes):
    return M.MAVLink(None, 1, 1).decode(bytearray(frame))


def test_the_sweep_has_every_dialect_message_in_both_versions_and_passes_framing():
    assert len(corpus.DIALECT_IDS) == len(M.mavlink_map) > 250
    by_version = {M.PROTOCOL_MARKER_V1: set(), M.PROTOCOL_MARKER_V2: set()}
    targets: dict[int, set[int]] = {}
    for frame in SWEEP:
        msg = _decode(frame)  # raises on a bad CRC, length or payload
        assert msg.get_msgId() == corpus.layout(frame)[2]
        by_version[frame[0]].add(msg.get_msgId())
        system = getattr(msg, "target_system", getattr(msg, "target", None))
        if system is not None:
            targets.setdefault(msg.get_msgId(), set()).add(system)
    assert by_version[M.PROTOCOL_MARKER_V2] == set(corpus.DIALECT_IDS)
    assert by_version[M.PROTOCOL_MARKER_V1] == set(corpus.V1_IDS) == {i for i in M.mavlink_map if i < 256}
    assert targets and all(t == {corpus.TARGET, corpus.BROADCAST} for t in targets.values())


@settings(max_examples=200, deadline=None)
@given(msg_id=st.sampled_from(corpus.DIALECT_IDS), rng=st.randoms(use_true_random=False),
       target=st.sampled_from((corpus.TARGET, corpus.BROADCAST, 2)), v1=st.booleans())
def test_random_frames_of_any_message_pass_framing_with_their_target(msg_id, rng, target, v1):
    frame = corpus.random_frame(msg_id, rng, target, v1)
    msg = _decode(frame)
    assert msg.get_msgId() == msg_id and (frame[0] == M.PROTOCOL_MARKER_V1) == (v1 and msg_id < 256)
    if corpus.has_target(msg_id):
        assert getattr(msg, "target_system", getattr(msg, "target", None)) == target


def test_random_field_values_reach_nan_inf_denormals_and_integer_limits():
    rng, seen = random.Random(1), {"nan": 0, "inf": 0, "denormal": 0, "int_max": 0}
    cls = corpus.message_class("HIL_STATE")  # floats and int32/int16 fields
    for _ in range(300):
        msg = _decode(corpus.random_frame(cls.id, rng))
        floats = [msg.roll, msg.pitch, msg.yaw, msg.rollspeed]
        seen["nan"] += any(math.isnan(v) for v in floats)
        seen["inf"] += any(math.isinf(v) for v in floats)
        seen["denormal"] += any(v != 0 and abs(v) < 1.2e-38 for v in floats)
        seen["int_max"] += msg.lat in (2**31 - 1, -2**31)
    assert all(seen.values()), seen


def test_setup_signing_specials_have_the_hostile_fields():
    msgs = [_decode(f) for f in SPECIALS]
    assert {m.initial_timestamp for m in msgs} >= {0, 2**48 - 1, 2**48, 2**64 - 1}
    assert {m.target_system for m in msgs} >= {0, 1, 2, 255}
    assert bytes(32) in {bytes(m.secret_key) for m in msgs}
    assert any(f[2] & M.MAVLINK_IFLAG_SIGNED for f in SPECIALS)  # signed key rotations too


ANY_FRAME = st.builds(corpus.random_frame, st.sampled_from(corpus.DIALECT_IDS),
                      st.randoms(use_true_random=False),
                      st.sampled_from((corpus.TARGET, corpus.TARGET, corpus.BROADCAST, 2)), st.booleans())
BASE = st.one_of(st.sampled_from(FRAMES), ANY_FRAME, st.sampled_from(SPECIALS))
DATAGRAM = st.one_of(
    st.builds(lambda frame, mutate, rng: mutate(frame, rng), BASE,
              st.sampled_from(corpus.MUTATORS), st.randoms(use_true_random=False)),
    BASE,
    st.binary(max_size=300),
)


@settings(max_examples=300, deadline=None)
@given(batch=st.lists(st.tuples(DATAGRAM, st.integers(0, 3)), min_size=5, max_size=40))
def test_hostile_datagrams_never_crash_or_silence_the_vehicle(hovering, batch):
    for data, ticks in batch:
        hovering.feed(data, ticks)
    assert hovering.finite()
    assert hovering.problems() == []
    hovering.restore()


def test_every_dialect_message_reaches_the_autopilot_and_none_stops_it(hovering):
    coverage = fuzz.Coverage()
    handle = hovering.sim.autopilot.handle
    coverage.watch(hovering.sim)
    try:
        for i, frame in enumerate(SWEEP + SPECIALS):
            hovering.feed(frame, i % 3)
            assert hovering.finite()
    finally:
        hovering.sim.autopilot.handle = handle
    assert set(coverage.handled) >= set(corpus.DIALECT_IDS)
    assert hovering.problems() == []
    hovering.restore()


def test_setup_signing_with_hostile_fields_never_crashes_a_vehicle_on_the_ground():
    """SETUP_SIGNING on fresh, disarmed vehicles (armed, it is refused anyway): initial
    timestamps 0, 2**48-1, 2**48, 2**64-2, 2**64-1; target 0, ours, others; zero and random
    keys; unsigned and as a signed rotation. 2**64-1 once made the next signed frame raise
    struct.error in pymavlink, and the vehicle never sent again."""
    result = fuzz.signing_specials()
    assert result["tried"] >= 50
    assert result["crashed"] == 0, [c for c in result["cases"] if "crash" in c]
    assert result["problems"] == []
    assert all(not c["signing_on"] for c in result["cases"] if not c["signed"] and c["target_system"] != 1)


def test_nan_and_inf_in_every_float_field_are_refused(hovering):
    variants = list(corpus.not_finite_variants())
    assert len(variants) > 500
    ap = hovering.sim.autopilot
    nan_trips = (ap.counters["nan_setpoints"], ap.vehicle.nan_rejects)
    for i, frame in enumerate(variants):
        hovering.feed(frame, i % 3)
        assert hovering.finite()
    assert hovering.problems() == []
    assert (ap.counters["nan_setpoints"], ap.vehicle.nan_rejects) == nan_trips  # never reached the core
    assert ap.modes.flying


def test_after_the_campaign_it_still_hovers_and_every_refusal_was_counted(hovering):
    ap = hovering.sim.autopilot
    assert hovering.datagrams > 2000
    hovering.restore()  # valid frames may have moved it; it can always be brought back
    hovering.sim.advance(10.0)
    assert abs(-ap.position_ned_m()[2] - ALT_M) < 1.0 and ap.modes.flying
    before = ap.rejects.totals["malformed"]
    for frame in FRAMES[:20]:
        hovering.feed(frame[:-1])  # truncated: malformed
    assert ap.rejects.totals["malformed"] == before + 20
    hovering.sim.drain()  # (the campaign may have stopped the stream: ask for it)
    hovering.sim.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_SYS_STATUS,
                                       0, 0, 0, 0, 0, 0)
    status = hovering.sim.recv_match(type="SYS_STATUS", blocking=True, timeout=2.0)
    framing = ap.rejects.totals["malformed"] + ap.rejects.totals["unknown"]
    assert status.errors_count1 == min(framing, 65535) and status.errors_comm >= status.errors_count1
    hovering.sim.advance(REPORT_EVERY_S + 0.1)  # so the next refusal is reported at once
    hovering.sim.drain()
    hovering.feed(b"\xfd\x01", ticks=1)
    refused = [t.text for t in hovering.sim.drain("STATUSTEXT") if t.text.startswith("Refused")]
    assert len(refused) == 1 and "malformed" in refused[0], refused


def test_a_position_target_below_the_ground_is_refused(hovering):
    """A finding of the campaign: a short GLOBAL_INT set point (frame 0, AMSL) read "alt 10 m"
    as 574 m under the ground, and the vehicle took it."""
    ap = hovering.sim.autopilot
    target = list(ap.modes.target.pos_ned_m)
    hovering.sim.mav.set_position_target_global_int_send(
        0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0b100111111000, -353632610, 1491652300, 10.0,
        0, 0, 0, 0, 0, 0, 0, 0)
    assert ap.modes.target.pos_ned_m == target
    hovering.sim.step()
    assert any("below the ground" in t.text for t in hovering.sim.drain("STATUSTEXT"))
