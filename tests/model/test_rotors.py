import numpy as np

from mavhexa.core.model.rotors import CCW, CW, HEXA_PLUS, allocation_matrix, paper_allocation_matrix
from mavhexa.core.params import Airframe

A = Airframe()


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
