"""The worked examples of §4 and §5 of the paper, pinned.

Where the printed paper is inconsistent the comment shows the algebra and the test pins the
correct value:
* eq. (12) prints 0.9659εe12; the e12 term carries no ε (the general form above eq. (12) has
  sin ½θ e12, and a rotation part must be O(1) for R to be a rotation at all).
* §4.5 prints 3.5706εe01 for S1 = QR; the product gives cos(π/8)·4 sin 75° = 3.5696.
* §4.6 prints U = [1 + εe01 + εe02 − e13 + εω] without the 1/√2 that R carries.
* §4.6 says TR = RT; they differ by 2·(1/√2)εe12, a term that vanishes as ε → 0.
"""

from __future__ import annotations

import numpy as np
import pytest
from utils import assert_poses_close

import g4

C75, S75 = np.cos(np.deg2rad(75)), np.sin(np.deg2rad(75))
ATOL = 1e-12


def test_eq11_translation_maps_origin_to_e0_plus_du() -> None:
    d, u = 3.0, np.array([2.0, -1.0, 2.0]) / 3.0
    t = g4.translation(d, u)
    image = t.sandwich(g4.point([0.0, 0.0, 0.0]))
    # T̄ e0 T = (1 − ¼ ε d² u²) e0 + d u: the ε¹ term is kept exactly.
    expected = g4.Element.blade(1) + g4.Element.blade(1, -0.25 * d * d, power=1)
    for m in range(3):
        expected = expected + g4.Element.blade(2 + m, d * u[m])
    assert g4.isclose(image, expected, atol=ATOL)
    np.testing.assert_allclose(image.cartesian(), d * u, atol=ATOL)


def test_fig2_linear_mi_is_a_straight_line() -> None:
    s1 = g4.parse("1 + ε(4e01)".replace("ε(4e01)", "4εe01") + " + 2εe02 + 3εe03")
    path = g4.slerp(g4.identity(), s1, np.linspace(0, 1, 11)).apply(np.zeros(3))
    np.testing.assert_allclose(path, np.outer(np.linspace(0, 1, 11), [8.0, 4.0, 6.0]), atol=ATOL)


def test_eq12_circular_interpolation() -> None:
    r = g4.rotation(np.deg2rad(150.0), [0.0, 4.0, 0.0], [0.0, 0.0, 1.0])
    expected = g4.Element.scalar(C75) + g4.Element.blade(5, 4 * S75, 1) + g4.Element.blade(8, S75)
    assert g4.isclose(r, expected, atol=ATOL)
    assert str(r) == "0.2588 + 3.8637εe01 + 0.9659e12"
    # Every point of the tool stays on its circle about (0, 4) during R^t.
    arc = (r ** np.linspace(0, 1, 7)).apply(np.zeros(3))
    np.testing.assert_allclose(np.linalg.norm(arc - [0, 4, 0], axis=1), 4.0, atol=ATOL)
    np.testing.assert_allclose(
        arc[-1], [4 * np.sin(np.deg2rad(150)), 4 - 4 * np.cos(np.deg2rad(150)), 0], atol=ATOL
    )


def test_table2_control_poses() -> None:
    s0 = g4.rotation(np.pi / 2, [0, 0, 0], [0, 0, 1])
    q0 = s0 * g4.translation(4.0, [0, 1, 0])
    q1 = g4.translation(4.0, [1, 0, 0])
    s1 = g4.translation(8.0, [1, 0, 0])
    printed = [
        "(1 + e12)/√2",
        "(1 + 2εe01 + 2εe02 + e12)/√2",
        "1 + 2εe01",
        "1 + 4εe01",
    ]
    # Q0 is S0 composed with a translation of 4 in y: with our composition order the
    # rotation acts first, so Q0 = S0 T, and S0 T = (1 + e12)(1 + 2εe02)/√2
    #   = (1 + 2εe02 + e12 + 2ε e12 e02)/√2, e12 e02 = e0 e12 e2 = e01: matches the table.
    for built, text in zip([s0, q0, q1, s1], printed, strict=True):
        assert g4.isclose(built, g4.parse(text), atol=ATOL), text
    motion = g4.de_casteljau([s0, q0, q1, s1], np.array([0.0, 1.0]))
    assert_poses_close(motion[0], s0, ATOL)
    assert_poses_close(motion[1], s1, ATOL)


def test_linear_twist_rt_equals_tr() -> None:
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    r = g4.rotation(-np.pi / 3, [0, 0, 0], [1, 0, 0])
    t = g4.translation(8.0, [1, 0, 0])
    expected = g4.parse(f"{c} + {4 * c}εe01 - {s}e23 - {4 * s}εω")
    assert g4.isclose(r * t, expected, atol=ATOL)
    assert g4.isclose(t * r, expected, atol=ATOL)  # same axis: they commute exactly
    assert str(r * t) == "0.8660 + 3.4641εe01 - 0.5000e23 - 2.0000εω"


def test_circular_twist_qr() -> None:
    r = g4.rotation(np.deg2rad(150.0), [0.0, 4.0, 0.0], [0.0, 0.0, 1.0])
    q = g4.rotation(np.pi / 4, [0, 0, 0], [1, 0, 0])
    assert g4.isclose(q, g4.parse(f"{np.cos(np.pi / 8)} + {np.sin(np.pi / 8)}e23"), atol=ATOL)
    qr = q * r
    # The paper prints 3.5706 for e01; the product is cos(π/8)·4 sin 75° = 3.5696.
    assert qr.coefficient(5, 1) == pytest.approx(np.cos(np.pi / 8) * 4 * S75, abs=ATOL)
    assert qr.coefficient(5, 1) == pytest.approx(3.5696, abs=5e-5)
    paper = {0: 0.239, 8: 0.892, 9: -0.370, 10: 0.099}
    for blade, value in paper.items():
        assert qr.coefficient(blade, 0) == pytest.approx(value, abs=5e-4)
    assert qr.coefficient(15, 1) == pytest.approx(1.479, abs=5e-4)
    # [Q^t][R^t] (§4.5): the tool tip stays on the arc in the xy-plane while the tool rolls.
    t = np.linspace(0, 1, 9)
    tip = g4.compose_motions(q, r, t=t).apply(np.zeros(3))
    np.testing.assert_allclose(tip[:, 2], 0.0, atol=ATOL)
    np.testing.assert_allclose(np.linalg.norm(tip - [0, 4, 0], axis=1), 4.0, atol=ATOL)
    assert_poses_close(g4.compose_motions(q, r, t=1.0), qr, ATOL)


def test_section_4_6_screw() -> None:
    r = g4.rotation(np.pi / 2, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])
    t = g4.translation(2.0, [0.0, 1.0, 0.0])
    assert g4.isclose(r, g4.parse("(1 + εe01 - e13)/√2"), atol=ATOL)
    assert g4.isclose(t, g4.parse("1 + εe02"), atol=ATOL)
    # The printed U lacks the 1/√2 of R.
    u_leading = g4.parse("(1 + εe01 + εe02 - e13 + εω)/√2")
    rt, tr = r * t, t * r
    # RT and TR differ only in ∓(1/√2)εe12, which vanishes as ε → 0.
    assert g4.isclose(rt - tr, g4.Element.blade(8, -np.sqrt(2), 1), atol=ATOL)
    assert g4.isclose(rt + g4.Element.blade(8, 1 / np.sqrt(2), 1), u_leading, atol=ATOL)
    assert_poses_close(rt, tr, ATOL)
    screw = rt.screw()
    np.testing.assert_allclose(screw.point, [0, 0, -1], atol=ATOL)
    np.testing.assert_allclose(screw.direction, [0, 1, 0], atol=ATOL)
    assert float(screw.angle) == pytest.approx(np.pi / 2, abs=ATOL)
    assert float(screw.translation) == pytest.approx(2.0, abs=ATOL)
    # Eq. (18): the path of the origin under U^t is a helix about the axis x = 0, z = −1.
    path = (u_leading ** np.linspace(0, 1, 21)).apply(np.zeros(3))
    np.testing.assert_allclose(np.hypot(path[:, 0], path[:, 2] + 1), 1.0, atol=ATOL)
    np.testing.assert_allclose(path[:, 1], np.linspace(0, 2, 21), atol=ATOL)


def test_section_5_r_against_minus_r() -> None:
    theta = np.deg2rad(90.0)
    r = g4.rotation(theta, [0, 0, 0], [0, 0, 1])
    # −R is the same rotation ...
    assert_poses_close(r, -r, ATOL)
    # ... but (−R)^t turns through t(2π − θ) the other way.
    long_way = ((-r) ** 0.5).apply([1.0, 0.0, 0.0])
    short_way = (r**0.5).apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(short_way, [np.cos(theta / 2), np.sin(theta / 2), 0], atol=ATOL)
    back = np.pi - theta / 2  # half of 2π − θ, turning clockwise
    np.testing.assert_allclose(long_way, [np.cos(-back), np.sin(-back), 0], atol=ATOL)
    # The §5 sign check makes slerp take the short way; shortest=False shows Figure 9.
    mid = g4.slerp(g4.identity(), -r, 0.5).apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(mid, short_way, atol=ATOL)
    mid_long = g4.slerp(g4.identity(), -r, 0.5, shortest=False).apply([1.0, 0.0, 0.0])
    np.testing.assert_allclose(mid_long, long_way, atol=ATOL)
