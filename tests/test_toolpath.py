"""Tool paths: closed forms, convergence, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.errors import ScenarioError, SurfaceError
from machine_sim.evaluate.metrics import interpolation_error
from machine_sim.geometry.random_parts import random_part
from machine_sim.geometry.surfaces import BezierPatch, paper_surface
from machine_sim.geometry.toolpath import build_pieces, method_label, parse_method_label

RADIUS, LENGTH = 3.0, 2.0


def _cylinder() -> BezierPatch:
    """A quarter cylinder of radius 3 about the z axis: rational quadratic in u, linear in v."""
    w = np.sqrt(0.5)
    row = [[RADIUS, 0, 0, 1], [w * RADIUS, w * RADIUS, 0, w], [0, RADIUS, 0, 1]]
    top = [[x, y, LENGTH * ww, ww] for x, y, _, ww in row]
    return BezierPatch.from_homogeneous(np.array([row, top]))


def _plane() -> BezierPatch:
    return BezierPatch.from_cartesian(
        np.array([[[0, 0, 0], [2, 0.5, 0], [4, 0, 0]], [[0, 3, 0], [2, 3.5, 0], [4.5, 3, 0]]])
    )


@pytest.mark.parametrize(("method", "order"), [("ci", 2), ("ci", 3), ("mi", 2), ("mi", 3)])
def test_interpolation_on_a_plane_is_exact(method: str, order: int) -> None:
    err = interpolation_error(build_pieces(_plane(), 4, method, order))
    assert err.stats.range < 1e-12


def test_linear_mi_around_a_cylinder_is_exact() -> None:
    """A screw about the cylinder's axis follows the circle exactly (§4.6)."""
    pieces = build_pieces(_cylinder(), 5, "mi", 2, direction="u")
    err = interpolation_error(pieces, samples="dense")
    assert err.stats.range < 1e-12


def test_linear_ci_around_a_cylinder_is_the_chord_sagitta() -> None:
    pieces = build_pieces(_cylinder(), 5, "ci", 2, direction="u")
    err = interpolation_error(pieces, samples="dense")
    p = pieces.precision_points[0, :, :, :2]  # (n, 2, xy) on the bottom circle
    chord_angle = np.abs(np.arctan2(p[:, 1, 1], p[:, 1, 0]) - np.arctan2(p[:, 0, 1], p[:, 0, 0]))
    sagitta = RADIUS * (1 - np.cos(chord_angle / 2))
    assert err.stats.range == pytest.approx(sagitta.max(), abs=1e-10)
    # Per piece, the refined extreme equals that piece's sagitta (the chord lies inside).
    np.testing.assert_allclose(-err.extremes_mm[0, :, 1], sagitta, atol=1e-10)


@pytest.mark.parametrize("surface", ["biquadratic", "bicubic"])
@pytest.mark.parametrize(
    ("method", "order"), [("ci", 2), ("ci", 3), ("mi", 2), ("mi", 3), ("mi", 4), ("mi", 5)]
)
def test_every_method_converges_from_5_to_10(surface: str, method: str, order: int) -> None:
    patch = paper_surface(surface)
    e5 = interpolation_error(build_pieces(patch, 5, method, order)).stats.range
    e10 = interpolation_error(build_pieces(patch, 10, method, order)).stats.range
    assert e10 < e5


@pytest.mark.parametrize("surface", ["biquadratic", "bicubic"])
@pytest.mark.parametrize("n", [5, 10])
def test_linear_mi_beats_linear_ci_by_more_than_10x(surface: str, n: int) -> None:
    patch = paper_surface(surface)
    ci = interpolation_error(build_pieces(patch, n, "ci", 2)).stats.range
    mi = interpolation_error(build_pieces(patch, n, "mi", 2)).stats.range
    assert ci > 10 * mi


def test_higher_order_mi_passes_through_its_precision_poses() -> None:
    pieces = build_pieces(paper_surface("bicubic"), 5, "mi", 4)
    assert pieces.control_residual_mm < 1e-11
    pts, _ = pieces.evaluate(np.arange(4) / 3)
    np.testing.assert_allclose(pts, pieces.precision_points, atol=1e-11)


def test_dense_sampling_finds_at_least_the_paper_extremes() -> None:
    pieces = build_pieces(paper_surface("bicubic"), 5, "mi", 2)
    paper = interpolation_error(pieces).stats
    dense = interpolation_error(pieces, samples="dense").stats
    assert dense.max_neg >= paper.max_neg - 1e-15
    assert dense.max_pos >= paper.max_pos - 1e-15


@pytest.mark.parametrize("clamp", [False, True])
@pytest.mark.parametrize(
    ("part", "method", "order"),
    [
        ("bicubic", "ci", 2),
        ("bicubic", "mi", 2),
        ("biquadratic", "mi", 3),
        ("wavy", "mi", 2),
        ("wavy", "ci", 3),
        ("tilted", "mi", 4),
        ("flat", "ci", 2),
    ],
)
def test_dense_extremes_are_those_of_a_fine_sampling(
    part: str, method: str, order: int, clamp: bool
) -> None:
    """Each piece's refined extremes (golden-section search from the extreme of 64 samples,
    each search warm-started from its neighbour's foot) against 2049 samples a piece, every
    one searched from the grid start. Between samples Δt apart, the fine sampling can fall
    short of a smooth extreme by at most |d''| Δt² / 8; the tolerance is twice that, with
    |d''| the piece's largest second difference, plus rounding."""
    patch = paper_surface(part) if part in ("bicubic", "biquadratic") else random_part(11, part)
    pieces = build_pieces(patch, 4, method, order)
    ext = interpolation_error(pieces, samples="dense", clamp=clamp).extremes_mm  # (L, n, 2)
    assert ext is not None
    t = np.linspace(0.0, 1.0, 2049)
    pts, _ = pieces.evaluate(t)
    fine = patch.signed_distance(pts, clamp=clamp)  # (L, n, 2049)
    dt = t[1] - t[0]
    d2 = np.abs(np.diff(fine, 2, axis=-1)).max(axis=-1) / dt**2
    tol = 2.0 * d2 * dt**2 / 8 + 1e-13
    assert np.all(np.abs(ext[..., 0] - fine.max(axis=-1)) <= tol)
    assert np.all(np.abs(ext[..., 1] - fine.min(axis=-1)) <= tol)
    assert np.ptp(fine) > 1e-4  # not a comparison of zeros


def test_method_labels_round_trip() -> None:
    for m, k in [("ci", 2), ("ci", 3), ("mi", 2), ("mi", 5)]:
        assert parse_method_label(method_label(m, k)) == (m, k)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 0}, r"\[toolpath\] n = 0: expected a whole number ≥ 1"),
        ({"method": "nurbs"}, r"method = 'nurbs': expected one of"),
        ({"method": "spline", "n": 2}, r"n = 2: the C² spline MI needs n >= 3"),
        ({"method": "ci", "order": 5}, r"order = 5 for method 'ci': expected one of \(2, 3\)"),
        ({"direction": "w"}, r"direction = 'w'"),
        ({"control": "guess"}, r"quadratic_control = 'guess'"),
    ],
)
def test_bad_input(kwargs: dict, match: str) -> None:
    args = {"n": 5, "method": "mi", "order": 2} | kwargs
    control = args.pop("control", "additive")
    direction = args.pop("direction", "both")
    with pytest.raises(ScenarioError, match=match):
        build_pieces(paper_surface("bicubic"), direction=direction, control=control, **args)


def test_degenerate_normal_is_named() -> None:
    # Collapse the v = 0 row to a point: r_u vanishes there and the normal is undefined.
    pts = np.array([[[0, 0, 0], [0, 0, 0]], [[0, 1, 0], [1, 1, 0]]], dtype=float)
    with pytest.raises(SurfaceError, match="normal"):
        build_pieces(BezierPatch.from_cartesian(pts), 2, "mi", 2)


@pytest.mark.parametrize(("lead_deg", "tilt_deg"), [(10.0, 0.0), (0.0, -7.0), (15.0, 5.0)])
def test_lead_and_tilt_incline_the_tool_axis_by_the_stated_angles(lead_deg, tilt_deg) -> None:
    """The tool axis k in the frame (motion x̂, ŷ = n × x̂, normal n) has atan2(k·x̂, k·n) =
    lead and asin(k·ŷ) = tilt, at every precision pose of a seeded random part."""
    from machine_sim.geometry.random_parts import random_part
    from machine_sim.geometry.toolpath import grid_lines, precision_poses

    part = random_part(7, "wavy")
    lines = grid_lines(4, "both")
    s = np.broadcast_to(np.linspace(0, 1, 5), (len(lines.along), 5))
    lead, tilt = np.radians(lead_deg), np.radians(tilt_deg)
    _, normal, flat = precision_poses(part, lines, s)
    _, axis, poses = precision_poses(part, lines, s, lead_rad=lead, tilt_rad=tilt)
    m0, m = flat.as_matrix(), poses.as_matrix()
    x_hat = m0[..., :3, 0]  # the motion, made orthogonal to the normal
    y_hat = np.cross(normal, x_hat)
    k = m[..., :3, 2]
    np.testing.assert_allclose(k, axis, rtol=0, atol=1e-12)
    got_lead = np.arctan2(np.sum(k * x_hat, -1), np.sum(k * normal, -1))
    got_tilt = np.arcsin(np.sum(k * y_hat, -1))
    np.testing.assert_allclose(got_lead, lead, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_tilt, tilt, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m[..., :3, 3], m0[..., :3, 3], rtol=0, atol=1e-12)  # same tip
    # Local x stays along the motion: in the plane of x̂ and k.
    x_new = m[..., :3, 0]
    assert np.abs(np.sum(x_new * np.cross(x_hat, k), -1)).max() < 1e-12


def test_zero_lead_and_tilt_are_the_papers_poses_to_the_bit() -> None:
    from machine_sim.geometry.toolpath import grid_lines, precision_poses

    lines = grid_lines(5, "both")
    s = np.broadcast_to(np.linspace(0, 1, 6), (len(lines.along), 6))
    bicubic = paper_surface("bicubic")
    a = precision_poses(bicubic, lines, s)[2].coeffs
    b = precision_poses(bicubic, lines, s, lead_rad=0.0, tilt_rad=0.0)[2].coeffs
    assert np.array_equal(a, b)
