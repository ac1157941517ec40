"""The paper's notation: printing and reading elements back."""

from __future__ import annotations

import numpy as np
import pytest
from utils import random_elements, random_poses

import g4


def test_str_is_the_papers_notation() -> None:
    r = g4.rotation(np.deg2rad(150.0), [0.0, 4.0, 0.0], [0.0, 0.0, 1.0])
    assert str(r) == "0.2588 + 3.8637εe01 + 0.9659e12"
    assert f"{r:.2f}" == "0.26 + 3.86εe01 + 0.97e12"
    assert str(g4.Element.blade(15, -2.0, 1)) == "-2.0000εω"
    assert str(g4.Element.scalar(0.0)) == "0"


def test_exact_text_round_trips() -> None:
    rng = np.random.default_rng(3)
    for x in [random_poses(rng, 5)[i] for i in range(5)] + [random_elements(rng, 3)[0]]:
        back = g4.parse(x.to_text())
        np.testing.assert_array_equal(back.coeffs, x.coeffs)


def test_four_decimal_text_round_trips_to_its_precision() -> None:
    rng = np.random.default_rng(4)
    x = random_poses(rng, 1)[0]
    np.testing.assert_allclose(g4.parse(str(x)).coeffs, x.coeffs, atol=5e-5)


@pytest.mark.parametrize(
    ("text", "blade", "power", "value"),
    [
        ("0.9659e12", 8, 0, 0.9659),  # a blade, never scientific notation
        ("3.8637εe01", 5, 1, 3.8637),
        ("3.8637 eps e01", 5, 1, 3.8637),
        ("- 2εω", 15, 1, -2.0),
        ("-2 eps w", 15, 1, -2.0),
        ("1.5ε^-1", 0, -1, 1.5),
        ("e21", 8, 0, -1.0),  # e21 = −e12 (eq. 2)
        ("2e0123", 15, 0, 2.0),
    ],
)
def test_parse_terms(text: str, blade: int, power: int, value: float) -> None:
    assert g4.parse(text).coefficient(blade, power) == pytest.approx(value)


def test_parse_wrapped_sum() -> None:
    x = g4.parse("(1 + 2εe01 + 2εe02 + e12)/√2")
    assert x.coefficient(0) == pytest.approx(1 / np.sqrt(2))
    assert x.coefficient(6, 1) == pytest.approx(2 / np.sqrt(2))
    assert g4.parse("(2 + 4e12)/2").coefficient(8) == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("1 + + e12", "position"),
        ("1 2e12", "expected '\\+' or '-'"),
        ("0.5e11", "repeats an index"),
        ("2ε^3e01", "not stored"),
        ("", "no terms"),
        ("1 + x", "position"),
    ],
)
def test_parse_errors(text: str, match: str) -> None:
    with pytest.raises(g4.G4Error, match=match):
        g4.parse(text)
