"""The frame table: ArduPilot's numbers and names, balanced geometry, alternating spins."""

import math
import re
from pathlib import Path

import pytest

from mavhexa.core.model.motors import CCW, CW, DEFAULT_FRAME, FRAMES, HEXA_PLUS, MAX_ROTORS, frame_motors, frame_name
from mavhexa.core.params import Airframe

DOC = Path(__file__).resolve().parents[2] / "docs" / "model.md"

#: (FRAME_CLASS, FRAME_TYPE) -> ArduPilot's name and its motors 1..n as (angle deg, yaw factor),
#: from AP_MotorsMatrix.cpp (setup_quad_matrix, setup_hexa_matrix, setup_octa_matrix)
ARDUPILOT = {
    (1, 0): ("QUAD/PLUS", [(90, 1), (-90, 1), (0, -1), (180, -1)]),
    (1, 1): ("QUAD/X", [(45, 1), (-135, 1), (-45, -1), (135, -1)]),
    (2, 1): ("HEXA/X", [(90, -1), (-90, 1), (-30, -1), (150, 1), (30, 1), (-150, -1)]),
    (3, 0): ("OCTA/PLUS", [(0, -1), (180, -1), (45, 1), (135, 1), (-45, 1), (-135, 1), (-90, -1),
                           (90, -1)]),
    (3, 1): ("OCTA/X", [(22.5, -1), (-157.5, -1), (67.5, 1), (157.5, 1), (-22.5, 1), (-112.5, 1),
                        (-67.5, -1), (112.5, -1)]),
}
#: the paper's hexacopter (docs/model.md): motor number -> (azimuth deg, spin)
PAPER = {1: (0, CCW), 2: (180, CW), 3: (300, CW), 4: (120, CCW), 5: (60, CW), 6: (240, CCW)}


def angle_deg(m) -> float:
    return math.degrees(m.azimuth_rad)


def same_angle(a: float, b: float) -> bool:
    return abs((a - b + 180.0) % 360.0 - 180.0) < 1e-9


def test_the_table_has_ardupilots_frame_numbers_and_names():
    assert set(FRAMES) == {(1, 0), (1, 1), (2, 0), (2, 1), (3, 0), (3, 1)}
    for (c, t), f in FRAMES.items():
        assert (f.frame_class, f.frame_type) == (c, t)
        assert f.class_name == {1: "QUAD", 2: "HEXA", 3: "OCTA"}[c]
        assert f.type_name == {0: "PLUS", 1: "X"}[t]
        assert frame_name(c, t) == f.name == f"{f.class_name}/{f.type_name}"
        assert len(frame_motors(c, t)) == {1: 4, 2: 6, 3: 8}[c]
    assert DEFAULT_FRAME == (2, 0) and frame_name(*DEFAULT_FRAME) == "HEXA/PLUS" and MAX_ROTORS == 8


@pytest.mark.parametrize("key", sorted(ARDUPILOT))
def test_ardupilot_frames_are_ardupilots_motors(key):
    name, motors = ARDUPILOT[key]
    assert frame_name(*key) == name
    got = frame_motors(*key)
    assert [m.number for m in got] == list(range(1, len(motors) + 1))
    for m, (angle, yaw_factor) in zip(got, motors, strict=True):
        assert same_angle(angle_deg(m), angle), (name, m.number)
        assert m.spin == yaw_factor, (name, m.number)  # ArduPilot's yaw factor is this spin


def test_hexa_plus_is_the_papers_table():
    motors = frame_motors(2, 0)
    assert motors is HEXA_PLUS
    assert [m.number for m in motors] == [1, 2, 3, 4, 5, 6]
    assert {m.number: (round(angle_deg(m), 9), m.spin) for m in motors} == PAPER
    ring = sorted(motors, key=lambda m: m.azimuth_rad % (2 * math.pi))
    assert [m.number for m in ring] == [1, 5, 4, 2, 6, 3]


@pytest.mark.parametrize("key", sorted(FRAMES))
def test_each_frame_is_balanced(key):
    motors = frame_motors(*key)
    assert sum(m.spin for m in motors) == 0  # yaw factors: no yaw at equal speeds
    x, y = (sum(m.position_frd_m(1.0)[i] for m in motors) for i in (0, 1))
    assert abs(x) < 1e-12 and abs(y) < 1e-12  # no roll or pitch moment at equal speeds
    angles = [angle_deg(m) for m in motors]
    assert len({round(a % 360.0, 9) for a in angles}) == len(motors)  # one rotor per arm


@pytest.mark.parametrize("key", sorted(FRAMES))
def test_spins_alternate_around_the_frame(key):
    ring = sorted(frame_motors(*key), key=lambda m: m.azimuth_rad % (2 * math.pi))
    for a, b in zip(ring, ring[1:] + ring[:1]):
        assert a.spin == -b.spin, (frame_name(*key), a.number, b.number)
    step = 360.0 / len(ring)
    for i, m in enumerate(ring):  # evenly spaced
        assert same_angle(angle_deg(m) - angle_deg(ring[0]), i * step)


@pytest.mark.parametrize("key", sorted(FRAMES))
def test_airframe_motors_come_from_the_table(key):
    a = Airframe(frame_class=key[0], frame_type=key[1])
    assert a.motors == frame_motors(*key)
    assert Airframe().motors == HEXA_PLUS


def test_docs_frame_table_is_the_table():
    text = DOC.read_text(encoding="utf-8").split("## Other frames", 1)[1]
    rows = re.findall(r"^\| (\d+) \| (\d+) \| ([A-Z]+/[A-Z]+)[^|]* \| ([^|]+) \|$", text, re.M)
    assert {(int(c), int(t)) for c, t, _, _ in rows} == set(FRAMES)
    for c, t, name, motors in rows:
        key = (int(c), int(t))
        assert name == frame_name(*key)
        cells = [re.fullmatch(r"(−?[\d.]+)° (CCW|CW)", m.strip()) for m in motors.split(",")]
        got = [(float(g[1].replace("−", "-")), CCW if g[2] == "CCW" else CW) for g in cells]
        want = frame_motors(*key)
        assert len(got) == len(want)
        for (angle, spin), m in zip(got, want):
            assert same_angle(angle, angle_deg(m)) and spin == m.spin
