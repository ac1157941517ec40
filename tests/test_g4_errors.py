"""Every misuse of the algebra is a G4Error that says what it found."""

from __future__ import annotations

import numpy as np
import pytest

import g4


def test_log_of_zero() -> None:
    with pytest.raises(g4.G4Error, match="zero element"):
        g4.Element.scalar(0.0).log()


def test_log_of_pseudoscalar_multiple() -> None:
    with pytest.raises(g4.G4Error, match="pseudo-scalar"):
        g4.Element.blade(15, 2.0, 1).log()


def test_log_of_odd_element() -> None:
    with pytest.raises(g4.G4Error, match="odd-grade"):
        g4.point([1.0, 2.0, 3.0]).log()


def test_log_of_diverging_element() -> None:
    with pytest.raises(g4.G4Error, match="diverges"):
        (g4.Element.scalar(1.0) + g4.Element.blade(5, 1.0, 0)).log()


def test_log_of_full_turn() -> None:
    with pytest.raises(g4.G4Error, match="full turn"):
        g4.Element.scalar(-1.0).log()


def test_nan_input() -> None:
    with pytest.raises(g4.G4Error, match="NaN"):
        g4.point([np.nan, 0.0, 0.0])
    with pytest.raises(g4.G4Error, match="NaN or infinity"):
        g4.Element(np.full((16, 3), np.inf))
    with pytest.raises(g4.G4Error, match="NaN"):
        g4.slerp(g4.identity(), g4.identity(), np.nan)


def test_zero_directions() -> None:
    with pytest.raises(g4.G4Error, match="zero direction"):
        g4.translation(1.0, [0.0, 0.0, 0.0])
    with pytest.raises(g4.G4Error, match=r"zero direction.*index \(1,\)"):
        g4.rotation(1.0, [0.0, 0.0, 0.0], [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    with pytest.raises(g4.G4Error, match="parallel to z"):
        g4.from_frame([0, 0, 0], [0, 0, 2.0], [0, 0, 1.0])


def test_from_matrix_reports_what_it_measured() -> None:
    reflect = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(g4.G4Error, match=r"determinant is -1, a reflection"):
        g4.from_matrix(reflect)
    sheared = np.eye(4)
    sheared[0, 1] = 0.1
    with pytest.raises(g4.G4Error, match=r"not orthonormal, max \|RᵀR − I\| = 0.1"):
        g4.from_matrix(sheared)
    projective = np.eye(4)
    projective[3, 0] = 1.0
    with pytest.raises(g4.G4Error, match="bottom row"):
        g4.from_matrix(projective)
    with pytest.raises(g4.G4Error, match="shape"):
        g4.from_matrix(np.eye(3))


def test_bad_shapes_and_grades() -> None:
    with pytest.raises(g4.G4Error, match="shape"):
        g4.Element(np.zeros((16, 2)))
    with pytest.raises(g4.G4Error, match="grade must be"):
        g4.identity().grade(5)
    with pytest.raises(g4.G4Error, match="at least 2"):
        g4.de_casteljau([g4.identity()], 0.5)
    with pytest.raises(g4.G4Error, match="point at infinity"):
        g4.point([1.0, 0.0, 0.0], w=0.0).cartesian()
