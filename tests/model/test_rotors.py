import itertools

import numpy as np
import pytest

from mavhexa.model.rotors import (CCW, CW, HEXA_PLUS, Mixer, allocation_matrix, hover_speed_rad_s,
                                  paper_allocation_matrix)
from mavhexa.params import Airframe, Rotor

A, R = Airframe(), Rotor()
W = A.mass_kg * A.gravity_m_s2


def test_motor_table_alternates_spin_around_the_frame():
    ring = sorted(HEXA_PLUS, key=lambda m: m.azimuth_rad)
    assert [m.number for m in ring] == [1, 5, 4, 2, 6, 3]
    for a, b in zip(ring, ring[1:] + ring[:1]):
        assert a.spin == -b.spin
    assert {m.number for m in HEXA_PLUS if m.spin == CCW} == {1, 4, 6}
    assert {m.number for m in HEXA_PLUS if m.spin == CW} == {2, 3, 5}


def test_allocation_matrix_equals_the_papers():
    b = allocation_matrix(A)
    scaled = np.diag([1 / A.ixx_kg_m2, 1 / A.iyy_kg_m2, 1 / A.izz_kg_m2, 1 / A.mass_kg]) @ b[[1, 2, 3, 0]]
    paper = paper_allocation_matrix(A)
    assert np.allclose(scaled, paper, rtol=1e-12, atol=1e-12 * np.abs(paper).max())


def test_hover_trim_and_round_trip():
    mixer = Mixer(A, R)
    res = mixer.mix(W, 0.0, 0.0, 0.0)
    assert np.allclose(res.omega_cmd_rad_s, hover_speed_rad_s(A), rtol=1e-12)
    rng = np.random.default_rng(3)
    b = allocation_matrix(A)
    for _ in range(100):
        w = (W * rng.uniform(0.6, 1.4), *rng.uniform(-0.5, 0.5, 2), rng.uniform(-0.05, 0.05))
        res = mixer.mix(*w)
        assert not res.saturated
        assert np.allclose(b @ np.square(res.omega_cmd_rad_s), w, rtol=1e-9, atol=1e-9)


def test_saturation_gives_up_yaw_first():
    res = Mixer(A, R).mix(W, 1.0, 0.5, 5.0)  # far more yaw than the rotors have
    assert res.wrench[0] == pytest.approx(W) and res.wrench[1:3] == pytest.approx((1.0, 0.5))
    assert 0.0 < res.wrench[3] < 5.0 and res.yaw_scale < 1.0
    assert all(0.0 <= w <= R.omega_max_rad_s + 1e-9 for w in res.omega_cmd_rad_s)


def test_saturation_keeps_roll_pitch_over_thrust():
    res = Mixer(A, R).mix(2.5 * W, 2.0, 0.0, 0.0)  # more thrust than the rotors have
    assert res.wrench[1] == pytest.approx(2.0, rel=1e-6)
    assert res.wrench[0] < 2.5 * W and res.thrust_scale < 1.0
    res = Mixer(A, R).mix(W, 40.0, 0.0, 0.0)  # an impossible roll moment: scaled, sign kept
    assert 0 < res.wrench[1] < 40.0 and res.attitude_scale < 1.0


@pytest.mark.parametrize("failed", range(6))
def test_one_rotor_out_still_carries_the_weight_level(failed):
    mixer = Mixer(A, R)
    mixer.set_failed([failed])
    b = allocation_matrix(A)
    for roll, pitch in itertools.product((-0.3, 0.0, 0.3), repeat=2):
        res = mixer.mix(W, roll, pitch, 0.0)
        assert res.omega_cmd_rad_s[failed] == 0.0
        got = b @ np.square(res.omega_cmd_rad_s)
        assert got[0] == pytest.approx(W, rel=1e-6)
        assert got[1:3] == pytest.approx((roll, pitch), abs=1e-6)  # roll/pitch kept, yaw may give


def test_two_opposite_rotors_out_can_still_hover():
    mixer = Mixer(A, R)
    mixer.set_failed([0, 1])
    res = mixer.mix(W, 0.0, 0.0, 0.0)
    assert not res.saturated
    assert res.omega_cmd_rad_s[0] == res.omega_cmd_rad_s[1] == 0.0
