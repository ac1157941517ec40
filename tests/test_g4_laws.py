"""Algebraic laws of G4 over seeded random elements, and the peer cross-check."""

from __future__ import annotations

import numpy as np
import pytest
from utils import assert_poses_close, random_elements, random_matrices, random_poses

import g4

ATOL = 1e-10
# Finite elements: nothing at ε⁻¹ and e0-blades from ε¹ (non-negative powers of g0 = ε e0). On
# them the truncation drops an ideal, so the algebra's laws hold exactly in every kept term.
FINITE = np.ones((16, 3))
FINITE[:, 0] = 0.0
FINITE[[1, 5, 6, 7, 11, 12, 13, 15], 1] = 0.0


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20160505)


def test_product_is_associative_on_finite_elements(rng: np.random.Generator) -> None:
    a, b, c = (random_elements(rng, 50) for _ in range(3))
    finite = FINITE
    a, b, c = (g4.Element(x.coeffs * finite) for x in (a, b, c))
    np.testing.assert_allclose(((a * b) * c).coeffs, (a * (b * c)).coeffs, atol=ATOL)


def test_product_distributes(rng: np.random.Generator) -> None:
    a, b, c = (random_elements(rng, 20) for _ in range(3))
    finite = FINITE
    a, b, c = (g4.Element(x.coeffs * finite) for x in (a, b, c))
    np.testing.assert_allclose((a * (b + c)).coeffs, (a * b + a * c).coeffs, atol=ATOL)


def test_reverse_of_product(rng: np.random.Generator) -> None:
    finite = FINITE
    a, b = (g4.Element(random_elements(rng, 30).coeffs * finite) for _ in range(2))
    np.testing.assert_allclose((~(a * b)).coeffs, ((~b) * (~a)).coeffs, atol=ATOL)


def test_basis_squares() -> None:
    e0, e1 = g4.Element.blade(1), g4.Element.blade(2)
    assert g4.isclose(e0 * e0, g4.Element.blade(0, 1.0, power=-1), atol=0)  # eq. (4)
    assert g4.isclose(e1 * e1, g4.Element.scalar(1.0), atol=0)  # eq. (3)
    assert g4.isclose(e0 * e1, -(e1 * e0), atol=0)  # eq. (2)


def test_underflow_is_an_error() -> None:
    p = g4.point([1.0, 2.0, 3.0])
    pp = p | p  # ε⁻¹ + 14
    with pytest.raises(g4.G4Error, match="below ε"):
        pp * pp


def test_inner_and_outer_products_of_points_and_lines() -> None:
    p, q = g4.point([0.0, 0.0, 0.0]), g4.point([1.0, 2.0, 3.0])
    on = g4.point([2.0, 4.0, 6.0])
    off = g4.point([2.0, 4.0, 7.0])
    line = p ^ q
    # §2: r lies on the line p ∧ q iff (p ∧ q)·r = 0.
    assert g4.isclose(line | on, g4.Element.scalar(0.0) * 0, atol=1e-12)
    assert not g4.isclose(line | off, g4.Element.scalar(0.0) * 0, atol=1e-6)
    # The inner product of two points: W W' ε⁻¹ + x·x'.
    ip = q | on
    assert ip.coefficient(0, -1) == pytest.approx(1.0)
    assert ip.coefficient(0, 0) == pytest.approx(28.0)


def test_sbar_s_is_a_pseudoscalar(rng: np.random.Generator) -> None:
    s = random_poses(rng, 40).scale(rng.uniform(0.5, 2.0, 40))
    assert np.all((~s * s).is_pseudoscalar())
    assert not np.any(s.is_pseudoscalar())


def test_apply_preserves_distances_and_handedness(rng: np.random.Generator) -> None:
    s = random_poses(rng, 25)
    pts = rng.normal(size=(25, 4, 3))
    img = s[:, None].apply(pts)
    d0 = np.linalg.norm(pts[:, 1:] - pts[:, :1], axis=-1)
    d1 = np.linalg.norm(img[:, 1:] - img[:, :1], axis=-1)
    np.testing.assert_allclose(d1, d0, atol=ATOL)
    vol0 = np.linalg.det(pts[:, 1:] - pts[:, :1])
    vol1 = np.linalg.det(img[:, 1:] - img[:, :1])
    np.testing.assert_allclose(vol1, vol0, atol=ATOL)


def test_apply_equals_the_sandwich_of_eq8(rng: np.random.Generator) -> None:
    s = random_poses(rng, 10)
    pts = rng.normal(size=(10, 3))
    via_algebra = s.sandwich(g4.point(pts)).cartesian()
    np.testing.assert_allclose(s.apply(pts), via_algebra, atol=ATOL)


def test_composition_order(rng: np.random.Generator) -> None:
    q, r = random_poses(rng, 10), random_poses(rng, 10)
    pts = rng.normal(size=(10, 3))
    np.testing.assert_allclose((q * r).apply(pts), r.apply(q.apply(pts)), atol=ATOL)


def test_matrix_round_trip(rng: np.random.Generator) -> None:
    m = random_matrices(rng, 100)
    np.testing.assert_allclose(g4.from_matrix(m).as_matrix(), m, atol=1e-12)


def test_matrix_round_trip_near_half_turns() -> None:
    angles = np.pi - np.array([0.0, 1e-9, 1e-6, 1e-3])
    axes = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]]) / np.array(
        [[1], [1], [1], [np.sqrt(3)]]
    )
    s = g4.rotation(angles, [[1.0, 2.0, 3.0]], axes)
    np.testing.assert_allclose(g4.from_matrix(s.as_matrix()).as_matrix(), s.as_matrix(), atol=1e-12)


def test_exp_log_round_trip(rng: np.random.Generator) -> None:
    s = random_poses(rng, 200).scale(rng.uniform(0.5, 2.0, 200))
    back = s.log().exp()
    np.testing.assert_allclose(back.coeffs, s.leading().coeffs, atol=1e-12)


@pytest.mark.parametrize(
    "half_angle",
    [0.0, 1e-12, 1e-8, 1e-4, 0.05, 0.099, 0.101, 1.0, np.pi / 2, np.pi / 2 + 1e-9, 3.0],
)
def test_exp_log_accurate_everywhere(half_angle: float) -> None:
    rng = np.random.default_rng(7)
    axis = rng.normal(size=3)
    theta = 2 * half_angle
    s = g4.rotation(theta, rng.normal(size=3), axis) * g4.translation(1.7, rng.normal(size=3))
    # exp and log act on the motion, the leading part; the ε¹ corrections of the product R T
    # vanish as ε → 0 and are dropped.
    np.testing.assert_allclose(s.log().exp().coeffs, s.leading().coeffs, atol=1e-12)
    assert_poses_close(s.log().exp(), s, atol=1e-12)
    # Powers compose: U^a U^b = U^(a+b).
    assert_poses_close(s**0.3 * s**0.45, s**0.75, atol=1e-12)


def test_pure_translation_powers() -> None:
    t = g4.translation(10.0, [0.0, 3.0, 4.0])
    np.testing.assert_allclose((t**0.25).apply(np.zeros(3)), [0, 1.5, 2.0], atol=1e-13)


def test_slerp_hits_both_end_poses(rng: np.random.Generator) -> None:
    s0, s1 = random_poses(rng, 50), random_poses(rng, 50)
    assert_poses_close(g4.slerp(s0, s1, 0.0), s0, atol=1e-12)
    assert_poses_close(g4.slerp(s0, s1, 1.0), s1, atol=1e-11)


def test_slerp_is_a_screw_motion(rng: np.random.Generator) -> None:
    """Every point moves on a helix of constant pitch about the screw axis of U = S̄0 S1."""
    s0, s1 = random_poses(rng, 1)[0], random_poses(rng, 1)[0]
    t = np.linspace(0.0, 1.0, 17)
    rel = ~s0 * s1
    if rel.coefficient(0) < 0:  # the §5 sign check, as slerp makes it
        rel = -rel
    screw = rel.screw()
    x = rng.normal(size=3)
    # S(t) = S0 U^t applies S0 first, then U^t: the point S0(x) is carried along the screw.
    moving = g4.slerp(s0, s1, t).apply(x)
    np.testing.assert_allclose(moving, (rel**t).apply(s0.apply(x)), atol=1e-10)
    rel_x = moving - screw.point
    along = rel_x @ screw.direction
    radial = np.linalg.norm(rel_x - np.outer(along, screw.direction), axis=1)
    np.testing.assert_allclose(radial, radial[0], atol=1e-10)
    np.testing.assert_allclose(along - along[0], t * float(screw.translation), atol=1e-10)
    turned = np.unwrap(np.arctan2(*_angles_about(rel_x, screw.direction)))
    np.testing.assert_allclose(turned - turned[0], t * float(screw.angle), atol=1e-10)


def _angles_about(v: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sin, cos) components of vectors ``v`` about ``axis`` in a fixed perpendicular frame."""
    a = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    return v @ b, v @ a


def test_batched_equals_single(rng: np.random.Generator) -> None:
    s0, s1 = random_poses(rng, 8), random_poses(rng, 8)
    t = rng.uniform(size=8)
    batch = g4.slerp(s0, s1, t)
    for i in range(8):
        np.testing.assert_allclose(batch[i].coeffs, g4.slerp(s0[i], s1[i], t[i]).coeffs, atol=1e-14)
    prod = s0 * s1
    for i in range(8):
        np.testing.assert_allclose(prod[i].coeffs, (s0[i] * s1[i]).coeffs, atol=1e-14)


def test_slerp_equals_pytransform3d_sclerp(rng: np.random.Generator) -> None:
    ptr = pytest.importorskip("pytransform3d.trajectories")
    m0, m1 = random_matrices(rng, 200), random_matrices(rng, 200)
    t = rng.uniform(size=200)
    dq = ptr.dual_quaternions_sclerp(
        ptr.dual_quaternions_from_transforms(m0), ptr.dual_quaternions_from_transforms(m1), t
    )
    theirs = ptr.transforms_from_dual_quaternions(dq)
    ours = g4.slerp(g4.from_matrix(m0), g4.from_matrix(m1), t)
    pts = rng.normal(size=(200, 3))
    np.testing.assert_allclose(
        ours.apply(pts),
        np.einsum("nij,nj->ni", theirs[:, :3, :3], pts) + theirs[:, :3, 3],
        atol=1e-9,
    )


def test_de_casteljau_of_two_controls_is_slerp(rng: np.random.Generator) -> None:
    s0, s1 = random_poses(rng, 10), random_poses(rng, 10)
    t = rng.uniform(size=10)
    assert_poses_close(g4.de_casteljau([s0, s1], t), g4.slerp(s0, s1, t), atol=1e-12)


def test_quadratic_control_solves_eq20(rng: np.random.Generator) -> None:
    base = random_poses(rng, 6)
    step = g4.rotation(0.3, [0.0, 0.0, 0.0], [0.2, 1.0, 0.1]) * g4.translation(1.0, [1.0, 0.2, 0.0])
    s0, s1, s2 = base, base * step, base * step * step * g4.rotation(0.05, [1, 0, 0], [0, 0, 1])
    sol = g4.quadratic_control(s0, s1, s2)
    assert np.all(sol.residual_angle < 1e-12)
    assert np.all(sol.residual_distance < 1e-11)
    mid = g4.de_casteljau([s0, sol.control, s2], 0.5)
    assert_poses_close(mid, s1, atol=1e-11)


def test_bezier_additive_eq19_interpolates_three_poses(rng: np.random.Generator) -> None:
    s0 = random_poses(rng, 1)[0]
    s1 = s0 * g4.rotation(0.2, [0, 0, 0], [0, 0, 1])
    s2 = s1 * g4.rotation(0.2, [0, 0, 0], [0, 0, 1])
    q0 = s0.scale(-0.5) + s1.scale(2.0) + s2.scale(-0.5)  # eq. (19)
    curve = g4.bezier_additive([s0, q0, s2], np.array([0.0, 0.5, 1.0]))
    assert_poses_close(curve[0], s0, 1e-12)
    assert_poses_close(curve[1], s1, 1e-12)
    assert_poses_close(curve[2], s2, 1e-12)


def test_elements_are_immutable(rng: np.random.Generator) -> None:
    s = random_poses(rng, 3)
    with pytest.raises(ValueError, match="read-only"):
        s.coeffs[0, 0, 0] = 2.0
    arr = np.zeros((16, 3))
    e = g4.Element(arr)
    arr[0, 1] = 5.0
    assert e.coefficient(0) == 0.0


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_interpolating_controls_pass_through_every_pose(k: int, rng: np.random.Generator) -> None:
    base = random_poses(rng, 4)
    step = g4.rotation(0.25, [0.0, 1.0, 0.0], [0.3, 1.0, 0.1]) * g4.translation(1.0, [1, 0.2, 0])
    poses = [base]
    for m in range(1, k):
        poses.append(poses[-1] * step * g4.rotation(0.02 * m, [0, 0, 0], [0, 0, 1]))
    sol = g4.interpolating_controls(poses)
    assert np.all(sol.residual_angle < 1e-12)
    assert np.all(sol.residual_distance < 1e-11)
    at = g4.de_casteljau(sol.controls, np.arange(k)[:, None] / (k - 1))
    for m in range(k):
        assert_poses_close(at[m], poses[m], atol=1e-11)


def test_additive_start_is_eq19() -> None:
    s0 = g4.identity()
    s1 = g4.rotation(0.3, [0, 0, 0], [0, 0, 1]) * g4.translation(1.0, [1, 0, 0])
    s2 = s1 * s1
    q0 = s0.scale(-0.5) + s1.scale(2.0) + s2.scale(-0.5)
    got = g4.quadratic_control(s0, s1, s2, solve=False).control
    assert_poses_close(got, q0, atol=1e-12)


def test_closed_form_matrix_equals_the_algebra(rng: np.random.Generator) -> None:
    """Every element gets its matrix in closed form from its leading part; it must equal
    eq. (8) through the algebra's products, also for elements that are not in leading form
    (products of rotations and translations carry ε¹ terms; a pseudo-scalar factor)."""
    s = random_poses(rng, 50)
    factor = g4.Element.scalar(1.3) + g4.Element.blade(15, 0.7, 1)
    scaled = (s * factor).leading()
    moved = g4.slerp(s, scaled[::-1], rng.uniform(size=50))
    built = g4.rotation(
        rng.uniform(-3.0, 3.0, 50), rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    ) * g4.translation(rng.uniform(-50.0, 50.0, 50), rng.normal(size=(50, 3)))
    for e in (s, scaled, moved, built, built * built[::-1], s * g4.identity(), factor * built):
        np.testing.assert_allclose(e.as_matrix(), e._as_matrix_algebra(), rtol=0, atol=1e-12)


def test_composed_motion_takes_the_short_way_like_slerp() -> None:
    r = g4.rotation(np.pi / 6, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    t = np.linspace(0.0, 1.0, 5)
    tilt = np.degrees(np.arctan2(*g4.compose_motions(-r, t=t).as_matrix()[:, 1:3, 2].T[::-1]))
    short = np.degrees(np.arctan2(*g4.compose_motions(r, t=t).as_matrix()[:, 1:3, 2].T[::-1]))
    np.testing.assert_allclose(tilt, short, atol=1e-9)
    long_way = g4.compose_motions(-r, t=0.5, shortest=False).as_matrix()[1:3, 2]
    assert abs(np.degrees(np.arctan2(long_way[0], long_way[1]))) > 90.0


def test_motion_product_is_the_leading_form_of_the_product() -> None:
    """g4.motion_product composes motions in the dual-quaternion kernel: the same transform as
    the geometric product, in leading form, on products of rotations and translations (seeded)."""
    rng = np.random.default_rng(15)
    for _ in range(20):
        a = g4.rotation(
            rng.uniform(-3, 3), rng.normal(size=3), rng.normal(size=3)
        ) * g4.translation(rng.uniform(0, 5), rng.normal(size=3))
        b = g4.rotation(rng.uniform(-3, 3), rng.normal(size=3), rng.normal(size=3))
        fast, full = g4.motion_product(a, b), (a * b).leading()
        np.testing.assert_allclose(fast.coeffs, full.coeffs, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.as_matrix(), (a * b).as_matrix(), rtol=0, atol=1e-12)


def test_every_operation_is_the_same_for_every_form_of_the_same_poses() -> None:
    """The same poses from matrices (leading form), as rotation x translation products
    (carrying ε¹ terms), as products with the identity and wrapped anew from the products' raw
    coefficients (reduced on first use): slerp, de Casteljau, power, log and apply agree, on
    the first operation of each element and on the next."""
    from g4.bench import _random_matrices, _rotation_built

    rng = np.random.default_rng(16)
    m0, m1 = _random_matrices(rng, 200), _random_matrices(rng, 200)
    t = rng.uniform(size=200)
    rot = (_rotation_built(m0), _rotation_built(m1))
    forms = {
        "matrix": (g4.from_matrix(m0), g4.from_matrix(m1)),
        "rotation * translation": rot,
        "identity": (g4.from_matrix(m0) * g4.identity(), g4.from_matrix(m1) * g4.identity()),
        "raw": (g4.Element(rot[0].coeffs), g4.Element(rot[1].coeffs)),
    }
    points = rng.normal(size=(200, 3))

    def results(a: g4.Element, b: g4.Element) -> list[np.ndarray]:
        return [
            g4.slerp(a, b, t).as_matrix(),
            g4.de_casteljau([a, b, a], t).as_matrix(),
            a.power(t).as_matrix(),
            a.log().coeffs,
            a.apply(points),
        ]

    want = results(*forms["matrix"])
    for name, (a, b) in forms.items():
        for _ in range(2):  # the first operation on the element, then again
            for got, ref in zip(results(a, b), want, strict=True):
                np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10, err_msg=name)


def test_kept_leading_parts_are_those_of_the_coefficients(rng: np.random.Generator) -> None:
    """What the constructors, the product, the reverse, −S, indexing and reshape keep of an
    element's leading part equals the reduction of its coefficients, and a kept part is what
    the next operation reads (it stays after a slerp, untouched)."""
    a = g4.rotation(
        rng.uniform(-3, 3, 30), rng.normal(size=(30, 3)), rng.normal(size=(30, 3))
    ) * g4.translation(rng.uniform(0, 5, 30), rng.normal(size=(30, 3)))
    b = g4.rotation(rng.uniform(-3, 3, 30), rng.normal(size=(30, 3)), rng.normal(size=(30, 3)))
    picked = a[np.array([1, 1, 4])]
    for e in (a, b, a * b, ~a, -b, (a * b)[3:9], picked, a.reshape(5, 6), g4.identity() * a):
        kept = e.__dict__.get("_qp")
        assert kept is not None
        fresh = g4.Element(e.coeffs)._leading("test")
        for x, y in zip(kept, fresh, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
            assert not x.flags.writeable
    before = a.__dict__["_qp"]
    g4.slerp(a, b, 0.5)
    assert a.__dict__["_qp"] is before
    # Wrapped anew from coefficients, a rigid transform is found so in the constructor's
    # pass over them; a point (odd) or a multiple of ω is not, and its operations still fail.
    raw = g4.Element(np.array((a * b).coeffs))
    for x, y in zip(raw.__dict__["_qp"], g4.motion_product(a, b)._leading("test"), strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
    for odd in (g4.point([1.0, 2.0, 3.0]), g4.Element.blade(15, 2.0, 1)):
        plain = g4.Element(np.array(odd.coeffs))
        assert "_qp" not in plain.__dict__
        with pytest.raises(g4.G4Error, match=r"not a rigid transform|even element"):
            plain.log()
    # A product whose rotation part vanishes (a log of the identity has none) keeps nothing,
    # so the check still refuses it, naming what it is.
    zero = g4.identity().log() * b[0]
    assert "_qp" not in zero.__dict__
    with pytest.raises(g4.G4Error, match="not a rigid transform"):
        zero.log()
