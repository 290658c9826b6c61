"""Hostile input in process, with Hypothesis: mutated MAVLink 1 and 2 frames of every handled
message, NaN and infinities in every float field, random datagrams; through the real codec
into a vehicle hovering at 10 m, interleaved with ticks. It must not raise, never go NaN, keep
sending heartbeats and answering commands, and count what it refused."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ground_tools.robustness import corpus
from ground_tools.robustness.fuzz import ALT_M, Hovering
from mavhexa.autopilot.autopilot import HANDLED_MESSAGES
from mavhexa.autopilot.rejects import REPORT_EVERY_S

M = mavlink
FRAMES = corpus.corpus()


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


DATAGRAM = st.one_of(
    st.builds(lambda frame, mutate, rng: mutate(frame, rng), st.sampled_from(FRAMES),
              st.sampled_from(corpus.MUTATORS), st.randoms(use_true_random=False)),
    st.sampled_from(FRAMES),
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
    target = list(ap.modes.target.pos)
    hovering.sim.mav.set_position_target_global_int_send(
        0, 1, 1, M.MAV_FRAME_GLOBAL_INT, 0b100111111000, -353632610, 1491652300, 10.0,
        0, 0, 0, 0, 0, 0, 0, 0)
    assert ap.modes.target.pos == target
    hovering.sim.step()
    assert any("below the ground" in t.text for t in hovering.sim.drain("STATUSTEXT"))
