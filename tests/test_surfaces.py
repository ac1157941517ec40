"""Tests of `machine_sim.geometry.surfaces`: the paper's patches, normals, nearest points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from machine_sim.errors import SurfaceError
from machine_sim.geometry.surfaces import PAPER_SURFACES, BezierPatch, paper_surface

SURFACE_NAMES = sorted(PAPER_SURFACES)


def _random_patch(rng: np.random.Generator, nu: int, nv: int) -> BezierPatch:
    """A rational patch of degree (nu, nv) over a wavy grid, weights in [0.5, 2]."""
    i, j = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="xy")
    cartesian = np.stack([2.0 * i, 2.0 * j, rng.uniform(-1, 1, i.shape)], axis=-1)
    weights = rng.uniform(0.5, 2.0, i.shape)[..., None]
    return BezierPatch.from_homogeneous(np.concatenate([cartesian * weights, weights], axis=-1))


def _reference_position(patch: BezierPatch, u: float, v: float) -> np.ndarray:
    """r(u, v) by the textbook double sum, one point at a time."""
    P = patch.control_points_h
    nv, nu = patch.degree_v, patch.degree_u
    h = np.zeros(4)
    for j in range(nv + 1):
        for i in range(nu + 1):
            bu = math.comb(nu, i) * u**i * (1 - u) ** (nu - i)
            bv = math.comb(nv, j) * v**j * (1 - v) ** (nv - j)
            h += bu * bv * P[j, i]
    return h[:3] / h[3]


def _pushed_off(patch: BezierPatch, rng: np.random.Generator, lo: float, hi: float, d_max: float):
    """Points r(uv) + d n(uv), uv uniform in [lo, hi]², d uniform in [−d_max, d_max]."""
    uv = rng.uniform(lo, hi, (500, 2))
    d = rng.uniform(-d_max, d_max, 500)
    r = patch.position(uv[:, 0], uv[:, 1])
    n = patch.normal(uv[:, 0], uv[:, 1])
    return uv, d, r + d[:, None] * n


# -- the paper's patches as printed ---------------------------------------------------------


def test_paper_tables_as_printed():
    bi = PAPER_SURFACES["biquadratic"]
    assert bi.control_points_h.shape == (3, 3, 4)
    np.testing.assert_array_equal(bi.control_points_h[:2, 1], [[0, 0, 2, 0], [0, 0, 2, 0]])
    cub = PAPER_SURFACES["bicubic"]
    assert cub.control_points_h.shape == (4, 4, 4)
    np.testing.assert_array_equal(cub.control_points_h[..., 3], np.ones((4, 4)))
    np.testing.assert_array_equal(cub.control_points_h[3, 3], [6, 6, 0, 1])
    assert paper_surface("bicubic") is cub


def test_biquadratic_is_semicircle_blended_with_line():
    patch = PAPER_SURFACES["biquadratic"]
    u = np.linspace(0, 1, 101)
    circle = patch.position(u, 0.0)
    np.testing.assert_allclose(np.linalg.norm(circle - [2, 0, 0], axis=1), 2.0, atol=1e-14)
    np.testing.assert_allclose(circle[:, 1], 0.0, atol=1e-15)
    assert np.all(circle[:, 2] >= 0)
    np.testing.assert_allclose(circle[[0, 50, 100]], [[0, 0, 0], [2, 0, 2], [4, 0, 0]], atol=1e-14)
    # the angle about (2, 0, 0) runs monotonically from π to 0: the whole upper semicircle
    angle = np.arctan2(circle[:, 2], circle[:, 0] - 2)
    assert np.all(np.diff(angle) < 0)
    np.testing.assert_allclose(angle[[0, -1]], [np.pi, 0], atol=1e-14)
    line = patch.position(u, 1.0)
    np.testing.assert_allclose(line, np.stack([4 * u, 4 + 0 * u, 0 * u], axis=1), atol=1e-14)


def test_position_matches_textbook_sum():
    rng = np.random.default_rng(1)
    patches = [*PAPER_SURFACES.values(), _random_patch(rng, 4, 2), _random_patch(rng, 1, 3)]
    uv = rng.uniform(-0.1, 1.1, (20, 2))
    for patch in patches:
        ours = patch.position(uv[:, 0], uv[:, 1])
        ref = np.array([_reference_position(patch, u, v) for u, v in uv])
        np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_homogeneous_scaling_leaves_surface_unchanged():
    rng = np.random.default_rng(2)
    patch = _random_patch(rng, 3, 2)
    scaled = BezierPatch.from_homogeneous(3.7 * patch.control_points_h)
    uv = rng.uniform(0, 1, (50, 2))
    np.testing.assert_allclose(
        scaled.position(uv[:, 0], uv[:, 1]), patch.position(uv[:, 0], uv[:, 1]), atol=1e-12
    )


def test_broadcasting_shapes():
    patch = PAPER_SURFACES["bicubic"]
    u = np.linspace(0, 1, 4)[:, None]
    v = np.linspace(0, 1, 3)[None, :]
    assert patch.position(u, v).shape == (4, 3, 3)
    assert all(x.shape == (4, 3, 3) for x in patch.derivatives(u, v))
    assert patch.normal(0.5, 0.5).shape == (3,)
    result = patch.nearest(np.zeros((2, 5, 3)))
    assert result.uv.shape == (2, 5, 2)
    assert result.points_mm.shape == (2, 5, 3)
    assert patch.signed_distance(np.zeros((2, 5, 3))).shape == (2, 5)


def test_control_points_are_read_only():
    patch = PAPER_SURFACES["bicubic"]
    with pytest.raises(ValueError, match="read-only"):
        patch.control_points_h[0, 0, 0] = 1.0
    source = np.ones((2, 2, 3))
    copy = BezierPatch.from_cartesian(source)
    source[0, 0, 0] = 5.0  # the patch holds its own copy
    assert copy.control_points_h[0, 0, 0] == 1.0


# -- derivatives and normals -----------------------------------------------------------------


@pytest.mark.parametrize("name", SURFACE_NAMES)
def test_derivatives_against_central_differences(name):
    patch = PAPER_SURFACES[name]
    rng = np.random.default_rng(3)
    uv = rng.uniform(-0.1, 1.1, (200, 2))
    u, v = uv[:, 0], uv[:, 1]
    h = 1e-6  # central differences: truncation ~h²|r'''| ≈ 1e-11, rounding ~eps|r|/h ≈ 1e-9
    _, r_u, r_v, r_uu, r_uv, r_vv = patch.second_derivatives(u, v)
    np.testing.assert_allclose(patch.derivatives(u, v)[1], r_u, atol=0)
    fd_u = (patch.position(u + h, v) - patch.position(u - h, v)) / (2 * h)
    fd_v = (patch.position(u, v + h) - patch.position(u, v - h)) / (2 * h)
    np.testing.assert_allclose(r_u, fd_u, atol=1e-7)
    np.testing.assert_allclose(r_v, fd_v, atol=1e-7)

    def first(uu, vv):
        return patch.derivatives(uu, vv)

    fd_uu = (first(u + h, v)[1] - first(u - h, v)[1]) / (2 * h)
    fd_uv = (first(u, v + h)[1] - first(u, v - h)[1]) / (2 * h)
    fd_vu = (first(u + h, v)[2] - first(u - h, v)[2]) / (2 * h)
    fd_vv = (first(u, v + h)[2] - first(u, v - h)[2]) / (2 * h)
    np.testing.assert_allclose(r_uu, fd_uu, atol=1e-6)
    np.testing.assert_allclose(r_uv, fd_uv, atol=1e-6)
    np.testing.assert_allclose(r_uv, fd_vu, atol=1e-6)
    np.testing.assert_allclose(r_vv, fd_vv, atol=1e-6)


def test_rational_derivatives_against_central_differences():
    rng = np.random.default_rng(4)
    patch = _random_patch(rng, 3, 4)
    uv = rng.uniform(0, 1, (100, 2))
    u, v = uv[:, 0], uv[:, 1]
    h = 1e-6  # as above
    _, r_u, r_v, r_uu, _, _ = patch.second_derivatives(u, v)
    fd_u = (patch.position(u + h, v) - patch.position(u - h, v)) / (2 * h)
    fd_v = (patch.position(u, v + h) - patch.position(u, v - h)) / (2 * h)
    fd_uu = (patch.derivatives(u + h, v)[1] - patch.derivatives(u - h, v)[1]) / (2 * h)
    np.testing.assert_allclose(r_u, fd_u, atol=1e-7)
    np.testing.assert_allclose(r_v, fd_v, atol=1e-7)
    np.testing.assert_allclose(r_uu, fd_uu, atol=1e-5)


@pytest.mark.parametrize("name", SURFACE_NAMES)
def test_normals_are_unit_and_orthogonal(name):
    patch = PAPER_SURFACES[name]
    rng = np.random.default_rng(5)
    uv = rng.uniform(-0.05, 1.05, (300, 2))
    _, r_u, r_v = patch.derivatives(uv[:, 0], uv[:, 1])
    n = patch.normal(uv[:, 0], uv[:, 1])
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.einsum("nk,nk->n", n, r_u), 0.0, atol=1e-13)
    np.testing.assert_allclose(np.einsum("nk,nk->n", n, r_v), 0.0, atol=1e-13)
    # orientation is r_u × r_v
    assert np.all(np.einsum("nk,nk->n", n, np.cross(r_u, r_v)) > 0)


def test_biquadratic_normal_on_semicircle_is_radial():
    patch = PAPER_SURFACES["biquadratic"]
    u = np.linspace(0, 1, 11)
    radial = (patch.position(u, 0) - [2, 0, 0]) / 2
    np.testing.assert_allclose(patch.normal(u, 0), radial, atol=1e-14)


# -- nearest point and signed distance -------------------------------------------------------


@pytest.mark.parametrize("name", SURFACE_NAMES)
def test_pushed_off_points_come_back_inside(name):
    patch = PAPER_SURFACES[name]
    # |d| ≤ 0.3 mm stays well inside the smallest radius of curvature of either patch, so the
    # point's foot is the one it was pushed from
    uv, d, points = _pushed_off(patch, np.random.default_rng(6), 0.0, 1.0, 0.3)
    for clamp in (False, True):
        result = patch.nearest(points, clamp=clamp)
        np.testing.assert_allclose(result.uv, uv, atol=1e-12)
        np.testing.assert_allclose(patch.signed_distance(points, clamp=clamp), d, atol=1e-13)


@pytest.mark.parametrize("patch", [*PAPER_SURFACES.values(), "random"])
def test_a_start_from_nearby_feet_finds_the_same_feet(patch):
    """``start_uv`` (the feet of nearby points, as the error split gives the simulated tip the
    commanded tip's) finds the feet the grid start finds, on both patches and a seeded random
    rational one; a start of the wrong shape or not finite is refused."""
    rng = np.random.default_rng(61)
    if patch == "random":
        patch = _random_patch(rng, 3, 2)
    uv, d, points = _pushed_off(patch, rng, 0.05, 0.95, 0.2)
    near = points + rng.normal(scale=0.02e-3, size=points.shape)  # 20 µm away
    for clamp in (False, True):
        dist, feet = patch.signed_distance_and_uv(points, clamp=clamp)
        np.testing.assert_allclose(dist, d, atol=1e-12)
        np.testing.assert_allclose(feet, uv, atol=1e-12)
        warm = patch.signed_distance(near, clamp=clamp, start_uv=feet)
        np.testing.assert_allclose(warm, patch.signed_distance(near, clamp=clamp), atol=1e-13)
    with pytest.raises(SurfaceError, match="start_uv"):
        patch.nearest(points, start_uv=uv[:10])
    with pytest.raises(SurfaceError, match="start_uv"):
        patch.nearest(points[:1], start_uv=[[np.nan, 0.5]])


@pytest.mark.parametrize("name", SURFACE_NAMES)
def test_pushed_off_points_come_back_just_outside(name):
    patch = PAPER_SURFACES[name]
    rng = np.random.default_rng(7)
    uv, d, points = _pushed_off(patch, rng, -0.05, 1.05, 0.3)
    outside = np.any((uv < 0) | (uv > 1), axis=1)
    assert outside.sum() > 50  # the draw really tests the continued patch
    result = patch.nearest(points)  # clamp=False: the continued polynomials
    np.testing.assert_allclose(result.uv, uv, atol=1e-12)
    np.testing.assert_allclose(result.points_mm, points - d[:, None] * patch.normal(*uv.T), 1e-12)
    np.testing.assert_allclose(patch.signed_distance(points), d, atol=1e-13)


@pytest.mark.parametrize("name", SURFACE_NAMES)
def test_nearest_sweep_invariants(name):
    """Points in a box around the patch: foot is stationary, and no grid point is nearer."""
    patch = PAPER_SURFACES[name]
    rng = np.random.default_rng(8)
    lo = patch.control_points_h[..., :3].min(axis=(0, 1))
    points = rng.uniform(lo - 0.5, lo + np.array([4.5, 4.5, 2.5]), (2000, 3))
    for clamp in (False, True):
        uv, foot = patch.nearest(points, clamp=clamp)
        assert np.all(np.isfinite(uv))
        dist = np.linalg.norm(points - foot, axis=1)
        grid_uv = patch.start_guesses(points)
        grid_dist = np.linalg.norm(points - patch.position(*grid_uv.T), axis=1)
        assert np.all(dist <= grid_dist + 1e-12)
        _, r_u, r_v = patch.derivatives(*uv.T)
        grad = np.stack([np.einsum("nk,nk->n", foot - points, r) for r in (r_u, r_v)], axis=1)
        if clamp:
            assert np.all((uv >= 0) & (uv <= 1))
            inside = (uv > 0) & (uv < 1)
            # on a bound the gradient may only point outwards (KKT)
            assert np.all(grad[uv == 0] >= -1e-12)
            assert np.all(grad[uv == 1] <= 1e-12)
            np.testing.assert_allclose(grad[inside], 0.0, atol=1e-11)
        else:
            np.testing.assert_allclose(grad, 0.0, atol=1e-11)


def test_clamped_distance_beyond_semicircle_edge_is_exact():
    """Beyond y = 0 and outside the circle the trimmed patch is nearest along its v = 0 edge:
    a point (2 + ρ cos θ, −s, ρ sin θ) with ρ > 2 is at √(s² + (ρ − 2)²)."""
    patch = PAPER_SURFACES["biquadratic"]
    rng = np.random.default_rng(9)
    theta = rng.uniform(0.05, np.pi - 0.05, 200)
    rho = rng.uniform(2.05, 3.0, 200)
    s = rng.uniform(0.05, 1.0, 200)
    points = np.stack([2 + rho * np.cos(theta), -s, rho * np.sin(theta)], axis=1)
    uv, foot = patch.nearest(points, clamp=True)
    np.testing.assert_array_equal(uv[:, 1], 0.0)
    np.testing.assert_allclose(foot, np.stack([2 + 2 * np.cos(theta), 0 * s, 2 * np.sin(theta)], 1),
                               atol=1e-12)  # fmt: skip
    exact = np.hypot(s, rho - 2)
    np.testing.assert_allclose(np.abs(patch.signed_distance(points, clamp=True)), exact, atol=1e-13)
    # the continued patch instead finds a nearer point beyond the edge
    assert np.all(np.abs(patch.signed_distance(points)) < exact)


def test_clamped_distance_beyond_bicubic_edges_equals_edge_curve_distance():
    patch = PAPER_SURFACES["bicubic"]
    rng = np.random.default_rng(10)
    edges = {  # (fixed parameter index, value, outward parameter direction sign)
        "v=0": (1, 0.0, -1.0),
        "v=1": (1, 1.0, 1.0),
        "u=0": (0, 0.0, -1.0),
        "u=1": (0, 1.0, 1.0),
    }
    for axis, value, outward in edges.values():
        t = rng.uniform(0.1, 0.9, 20)
        uv = np.zeros((20, 2))
        uv[:, axis], uv[:, 1 - axis] = value, t
        r, *tangents = patch.derivatives(*uv.T)
        n = patch.normal(*uv.T)
        across = tangents[axis]  # the derivative that leaves the patch through this edge
        across = across - np.einsum("nk,nk->n", across, n)[:, None] * n
        across /= np.linalg.norm(across, axis=1)[:, None]
        points = r + outward * rng.uniform(0.2, 1.0, (20, 1)) * across
        points += rng.uniform(-0.3, 0.3, (20, 1)) * n
        dist = np.abs(patch.signed_distance(points, clamp=True))
        uv_found, _ = patch.nearest(points, clamp=True)
        np.testing.assert_array_equal(uv_found[:, axis], value)
        for p, dk in zip(points, dist, strict=True):

            def edge_distance(tt, p=p, axis=axis, value=value):
                point = [tt, value] if axis == 1 else [value, tt]
                return np.linalg.norm(patch.position(*point) - p)

            ts = np.linspace(0, 1, 201)
            t0 = ts[np.argmin([edge_distance(x) for x in ts])]
            best = minimize_scalar(
                edge_distance,
                bounds=(max(0.0, t0 - 0.01), min(1.0, t0 + 0.01)),
                method="bounded",
                options={"xatol": 1e-12},
            )
            np.testing.assert_allclose(dk, best.fun, atol=1e-10)


def test_signed_distance_sign_follows_normal():
    patch = PAPER_SURFACES["biquadratic"]
    # over and under the top of the semicircle, whose normal is +z
    points = [[2.0, 0.0, 2.5], [2.0, 0.0, 1.5]]
    np.testing.assert_allclose(patch.signed_distance(points), [0.5, -0.5], atol=1e-13)
    np.testing.assert_allclose(patch.nearest(points).uv, [[0.5, 0.0]] * 2, atol=1e-13)


# -- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "values", "match"),
    [
        ("homogeneous", np.zeros((3, 3, 3)), r"shape \(nv\+1, nu\+1, 4\).*found shape \(3, 3, 3\)"),
        ("homogeneous", np.zeros((9, 4)), r"found shape \(9, 4\)"),
        ("cartesian", np.zeros((4, 4, 4)), r"shape \(nv\+1, nu\+1, 3\).*found shape \(4, 4, 4\)"),
        ("cartesian", np.zeros((1, 4, 3)), r"1 row\(s\) and 4 column\(s\), at least 2"),
        ("cartesian", np.zeros((3, 1, 3)), r"3 row\(s\) and 1 column\(s\)"),
        ("cartesian", [[[0, 0, np.nan], [1, 0, 0]], [[0, 1, 0], [1, 1, 0]]], r"finite.*nan"),
        ("homogeneous", np.zeros((2, 2, 4)), r"at least one weight W != 0.*all 4 weights zero"),
    ],
)
def test_bad_control_points(make, values, match):
    constructor = {
        "homogeneous": BezierPatch.from_homogeneous,
        "cartesian": BezierPatch.from_cartesian,
    }
    with pytest.raises(SurfaceError, match=match):
        constructor[make](values)


def test_degenerate_normal_names_uv():
    # row v = 0 collapsed to one point: r_u = 0 all along it
    points = [[[0, 0, 0], [0, 0, 0], [0, 0, 0]], [[0, 1, 0], [1, 1, 0], [2, 1, 0]]]
    patch = BezierPatch.from_cartesian(points, name="cone")
    np.testing.assert_allclose(patch.normal(0.5, 0.5), [0, 0, 1], atol=1e-14)
    with pytest.raises(SurfaceError, match=r"cone: normal undefined at \(u, v\) = \(0\.25, 0\)"):
        patch.normal([0.5, 0.25], [0.5, 0.0])


def test_pole_of_rational_patch():
    weights = np.array([[1.0, -1.0], [1.0, 1.0]])[..., None]
    patch = BezierPatch.from_homogeneous(np.concatenate([np.ones((2, 2, 3)), weights], axis=-1))
    with pytest.raises(SurfaceError, match=r"weight H_W = 0 <= 0 at \(u, v\) = \(0\.5, 0\)"):
        patch.position(0.5, 0.0)


def test_bad_points_and_names():
    patch = PAPER_SURFACES["bicubic"]
    with pytest.raises(SurfaceError, match=r"points_mm: expected finite.*nan at index \(1, 2\)"):
        patch.nearest([[0, 0, 0], [0, 0, np.nan]])
    with pytest.raises(SurfaceError, match=r"expected shape \(\.\.\., 3\), found shape \(4, 2\)"):
        patch.signed_distance(np.zeros((4, 2)))
    with pytest.raises(SurfaceError, match=r"u: expected finite"):
        patch.position(np.inf, 0.0)
    with pytest.raises(SurfaceError, match=r"unknown surface 'torus'.*'biquadratic', 'bicubic'"):
        paper_surface("torus")
