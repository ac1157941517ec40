"""The cutter value type (`machine_sim.geometry.cutter`): its checks, its profile and the CL
offset of a contact point, checked on seeded random parts at seeded lead and tilt angles
against the cutter's surface computed here from (R, r) alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

import g4
from machine_sim.errors import PoseInputError, ScenarioError
from machine_sim.geometry.cutter import SHAPES, Cutter
from machine_sim.geometry.random_parts import random_part
from machine_sim.geometry.raster import raster_lines
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.geometry.toolpath import (
    build_pieces,
    contact_poses,
    grid_lines,
    inclined_axis,
    precision_poses,
)

# -- sizes and their checks ------------------------------------------------------------------


def test_shapes_and_implied_corner_radius() -> None:
    assert Cutter.of("ball", 6.0).corner_radius_mm == 3.0
    assert Cutter.of("flat", 8.0).corner_radius_mm == 0.0
    bull = Cutter.of("bull", 10.0, 2.0, 25.0)
    assert (bull.radius_mm, bull.corner_radius_mm, bull.flute_length_mm) == (5.0, 2.0, 25.0)
    assert bull.kernel_args() == (5.0, 2.0, 25.0)
    assert Cutter.of("flat", 8.0).flute_length_mm == 24.0  # 3 D by default
    assert [Cutter.of(s, 6.0, 1.0 if s == "bull" else None).label for s in SHAPES] == [
        "ball D6",
        "flat D6",
        "bull D6 r1",
    ]


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("cone", 6.0), r"shape = 'cone': expected one of ball, flat, bull"),
        (("ball", 0.0), r"diameter_mm = 0\.0: expected a size > 0 mm"),
        (("flat", -2.0), r"diameter_mm = -2\.0: expected a size > 0 mm"),
        (("bull", math.nan, 1.0), r"diameter_mm = nan: expected a finite size"),
        (("ball", "six"), r"diameter_mm = 'six': expected a number in mm"),
        (("bull", 10.0), r"corner_radius_mm: a bull-nose cutter needs its corner radius"),
        (("bull", 10.0, 6.0), r"corner_radius_mm = 6\.0: expected 0 < r < D/2 = 5 mm"),
        (("bull", 10.0, 5.0), r"corner_radius_mm = 5\.0: expected 0 < r < D/2 = 5 mm"),
        (("bull", 10.0, 0.0), r"corner_radius_mm = 0\.0: expected 0 < r < D/2"),
        (("bull", 10.0, -1.0), r"corner_radius_mm = -1\.0: expected 0 < r < D/2"),
        (("bull", 10.0, math.inf), r"corner_radius_mm = inf: expected a finite size"),
        (("ball", 6.0, 2.0), r"corner_radius_mm = 2\.0: a ball cutter's corner radius is 3 mm"),
        (("flat", 6.0, 1.0), r"corner_radius_mm = 1\.0: a flat cutter's corner radius is 0 mm"),
        (("flat", 6.0, None, 0.0), r"flute_length_mm = 0\.0: expected a size > 0 mm"),
        (("flat", 6.0, None, math.nan), r"flute_length_mm = nan: expected a finite size"),
        (("ball", 6.0, None, 2.0), r"flute_length_mm = 2\.0: expected at least the corner"),
    ],
)
def test_bad_sizes_are_named(args: tuple, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        Cutter.of(*args)


def test_matching_corner_radius_is_accepted() -> None:
    assert Cutter.of("ball", 6.0, 3.0) == Cutter.of("ball", 6.0)
    assert Cutter.of("flat", 6.0, 0.0) == Cutter.of("flat", 6.0)


# -- the profile -----------------------------------------------------------------------------


@pytest.mark.parametrize(("shape", "r"), [("ball", None), ("flat", None), ("bull", 1.5)])
def test_profile_radius(shape: str, r: float | None) -> None:
    cutter = Cutter.of(shape, 8.0, r, 20.0)
    big_r, rc = cutter.radius_mm, cutter.corner_radius_mm
    h = np.linspace(0.0, 20.0, 401)
    rho = cutter.profile_radius(h)
    # Independently: the corner is a circle of radius r centred at (R - r, r) in (ρ, h).
    in_corner = h < rc
    expected = np.where(in_corner, (big_r - rc) + np.sqrt(np.abs(rc**2 - (h - rc) ** 2)), big_r)
    np.testing.assert_allclose(rho, expected, rtol=0, atol=1e-12)
    assert rho[0] == pytest.approx(big_r - rc, abs=1e-12)  # the flat of the bottom
    assert np.all(np.diff(rho) >= -1e-12)  # never narrower higher up
    assert np.all(np.isnan(cutter.profile_radius(np.array([-1e-6, 20.0 + 1e-6]))))


# -- the CL offset ---------------------------------------------------------------------------

# Sizes small against the random parts' curvature, so that a correctly placed cutter touches
# without the curvature interference a large cutter has (a true gouge, not a CL error). A
# cutter whose axis makes θ with the normal cuts across its lean with the ellipse of its
# corner circle: effective radius r + (R - r) / sin θ, the flat end's R / sin θ. So a flat
# bottom nearly normal to a valley gouges it (at θ = 2° and R = 1 mm, any valley tighter
# than 29 mm): the lead is drawn at 8° to 12° either way (effective radius at most
# 1 / sin 8° = 7.2 mm), the tilt within ±12°; the parts' valleys are wider than 11 mm
# (`test_parts_are_gentle_enough`).
CUTTERS = [Cutter.of("ball", 2.0), Cutter.of("flat", 2.0), Cutter.of("bull", 2.0, 0.4)]
KINDS = ("flat", "tilted", "wavy")
SEEDS = (3, 11)
MIN_LEAD_DEG, MAX_ANGLE_DEG = 8.0, 12.0
EFFECTIVE_RADIUS_MM = max(
    c.corner_radius_mm + (c.radius_mm - c.corner_radius_mm) / np.sin(np.radians(MIN_LEAD_DEG))
    for c in CUTTERS
)
CONTACT_ATOL_MM = 1e-9
# The nearest-point search converges to ~1e-13 mm; sampled points of a cutter that does not
# penetrate are at signed distance >= 0, so -1e-9 mm only absorbs rounding.
PENETRATION_ATOL_MM = 1e-9


def _contacts(kind: str, seed: int, count: int = 40) -> tuple:
    """CC points, unit normals and tool axes at seeded (u, v), lead and tilt on a part."""
    rng = np.random.default_rng(seed)
    part = random_part(seed, kind)  # type: ignore[arg-type]
    uv = rng.uniform(0.1, 0.9, size=(count, 2))
    cc, r_u, _ = part.derivatives(uv[:, 0], uv[:, 1])
    n = part.normal(uv[:, 0], uv[:, 1])
    sign = rng.choice([-1.0, 1.0], count)
    lead = np.radians(sign * rng.uniform(MIN_LEAD_DEG, MAX_ANGLE_DEG, count))[:, None]
    tilt = np.radians(rng.uniform(-MAX_ANGLE_DEG, MAX_ANGLE_DEG, count))[:, None]
    axis = inclined_axis(n, r_u, lead, tilt)
    return part, cc, n, axis


def _cutter_coordinates(p: np.ndarray, tip: np.ndarray, axis: np.ndarray) -> tuple:
    """Height h along the axis above the tip and radius ρ from the axis of points p."""
    d = p - tip
    h = np.sum(d * axis, axis=-1)
    rho = np.linalg.norm(d - h[..., None] * axis, axis=-1)
    return h, rho


def _lower_surface_distance(h: np.ndarray, rho: np.ndarray, cutter: Cutter) -> np.ndarray:
    """Signed distance (+ outside) of points below the corner's top (h <= r) to the cutter's
    lower surface: the torus corner about (R - r, r) in (ρ, h), or the flat bottom h = 0."""
    big_r, r = cutter.radius_mm, cutter.corner_radius_mm
    corner = np.hypot(rho - (big_r - r), h - r) - r
    return np.where(rho > big_r - r, corner, -h)


def _sample_cutter(cutter: Cutter, tip: np.ndarray, axis: np.ndarray, k: int = 48) -> np.ndarray:
    """Points ``(P, k·…, 3)`` on the cutter's surface up to the corner's top + R: the flat
    bottom, the corner and the side, around the axis at k angles."""
    big_r, r = cutter.radius_mm, cutter.corner_radius_mm
    profile = [np.stack((np.linspace(0.0, big_r - r, 12), np.zeros(12)), axis=-1)]
    phi = np.linspace(0.0, np.pi / 2, 25)  # the corner: (R - r + r sin φ, r - r cos φ)
    profile.append(np.stack(((big_r - r) + r * np.sin(phi), r - r * np.cos(phi)), axis=-1))
    side = np.linspace(r, r + big_r, 8)
    profile.append(np.stack((np.full(8, big_r), side), axis=-1))
    rho_h = np.concatenate(profile)  # (S, 2)
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(axis, e1)
    theta = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    radial = np.cos(theta)[None, :, None] * e1[:, None] + np.sin(theta)[None, :, None] * e2[:, None]
    pts = (
        tip[:, None, None]
        + rho_h[None, None, :, 0, None] * radial[:, :, None]
        + rho_h[None, None, :, 1, None] * axis[:, None, None]
    )
    return pts.reshape(len(tip), -1, 3)


@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_cutter_touches_at_the_contact_point(cutter: Cutter, kind: str, seed: int) -> None:
    """The CC point is on the cutter's surface, and there the cutter's outward normal is -n
    (for r > 0; a flat end touches with its edge, where -n lies between the bottom's -a and
    the side's outward radial)."""
    _, cc, n, axis = _contacts(kind, seed)
    tip = cutter.tip_from_contact(cc, n, axis)
    h, rho = _cutter_coordinates(cc, tip, axis)
    np.testing.assert_allclose(_lower_surface_distance(h, rho, cutter), 0.0, atol=CONTACT_ATOL_MM)
    radial = cc - tip - h[:, None] * axis
    radial /= np.linalg.norm(radial, axis=-1, keepdims=True)
    big_r, r = cutter.radius_mm, cutter.corner_radius_mm
    if r > 0.0:  # the torus's outward normal at CC, from its centre circle
        centre = tip + r * axis + (big_r - r) * radial
        outward = (cc - centre) / r
        np.testing.assert_allclose(outward, -n, rtol=0, atol=1e-9)
    else:  # the edge: n = (n·a) a - |n⊥| ρ̂ with both weights >= 0
        np.testing.assert_allclose(rho, big_r, rtol=0, atol=CONTACT_ATOL_MM)
        along = np.sum(n * axis, axis=-1)
        across = -np.sum(n * radial, axis=-1)
        assert np.all(along > 0) and np.all(across > -1e-12)
        np.testing.assert_allclose(
            along[:, None] * axis - across[:, None] * radial, n, rtol=0, atol=1e-9
        )


@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_cutter_does_not_penetrate_nearby(cutter: Cutter, kind: str, seed: int) -> None:
    """Every sampled point of the cutter's bottom, corner and side (3 × 48 × 45 points a
    pose) is on or above the design surface by the patch's own nearest-point search, and
    the closest of them is the contact (within the sampling's reach of CC)."""
    part, cc, n, axis = _contacts(kind, seed)
    tip = cutter.tip_from_contact(cc, n, axis)
    pts = _sample_cutter(cutter, tip, axis)
    d = part.signed_distance(pts)
    assert d.min() >= -PENETRATION_ATOL_MM, f"penetrates by {-d.min():.3g} mm"
    # The tip placed on the surface instead (today's contact = "tip") gouges a ball or bull
    # cutter at every inclined pose (a ball by about r (1 - cos θ) >= 10 µm at θ >= 8° on a
    # plane): the check above can fail.
    naive = part.signed_distance(_sample_cutter(cutter, cc, axis)).min(axis=1)
    if cutter.corner_radius_mm > 0:
        assert np.all(naive < -1e-3)


def test_parts_are_gentle_enough() -> None:
    """The premise of the penetration test: on every part used, the design surface's concave
    normal curvature radius (any direction) exceeds the cutters' effective radius across
    their lean, r + (R - r) / sin 8° <= 7.2 mm for these cutters."""
    for kind in KINDS:
        for seed in SEEDS:
            part = random_part(seed, kind)  # type: ignore[arg-type]
            g = np.linspace(0.05, 0.95, 31)
            u, v = (a.ravel() for a in np.meshgrid(g, g))
            _, r_u, r_v = part.derivatives(u, v)
            _, _, _, r_uu, r_uv, r_vv = part.second_derivatives(u, v)
            n = part.normal(u, v)
            first = np.stack(
                [np.sum(r_u * r_u, -1), np.sum(r_u * r_v, -1), np.sum(r_v * r_v, -1)], -1
            )
            second = np.stack([np.sum(x * n, -1) for x in (r_uu, r_uv, r_vv)], -1)
            big_i = np.stack([first[:, [0, 1]], first[:, [1, 2]]], -2)
            big_ii = np.stack([second[:, [0, 1]], second[:, [1, 2]]], -2)
            kappa = np.linalg.eigvals(np.linalg.solve(big_i, big_ii)).real
            # n points out of the material: a concave (valley) direction has κ > 0 here.
            concave = kappa.max(initial=0.0)
            assert concave * EFFECTIVE_RADIUS_MM < 1.0, f"{kind} {seed}: {1 / concave:.3g} mm"


def test_ball_offset_is_the_centre_minus_r_along_the_axis() -> None:
    """Ball: tip = CC + r (n - a), whatever the axis (the corner circle is one point)."""
    rng = np.random.default_rng(5)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    a = n + 0.6 * rng.normal(size=(50, 3))
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    keep = np.sum(n * a, -1) > 0.05
    cc = rng.uniform(-10, 10, size=(50, 3))
    ball = Cutter.of("ball", 5.0)
    tip = ball.tip_from_contact(cc[keep], n[keep], a[keep])
    np.testing.assert_allclose(tip, cc[keep] + 2.5 * (n[keep] - a[keep]), rtol=0, atol=1e-12)


def test_normal_along_the_axis_puts_the_tip_on_the_contact() -> None:
    """n ∥ a: the flat of the bottom touches; f is 0 and the tip is the CC point (any shape)."""
    cc = np.array([[1.0, 2.0, 3.0]])
    a = np.array([[0.0, 0.0, 1.0]])
    for cutter in CUTTERS:
        np.testing.assert_allclose(cutter.tip_from_contact(cc, a, a), cc, rtol=0, atol=1e-15)


def test_plane_at_lead_offsets() -> None:
    """On the plane z = 0 with a lead λ about y: the flat end's tip is R sin λ above the
    plane and the bull's (R - r) sin λ + r (1 - cos λ) (its lowest point is its contact)."""
    lam = np.radians(10.0)
    n = np.array([[0.0, 0.0, 1.0]])
    a = np.array([[np.sin(lam), 0.0, np.cos(lam)]])
    cc = np.zeros((1, 3))
    flat = Cutter.of("flat", 8.0).tip_from_contact(cc, n, a)
    bull = Cutter.of("bull", 8.0, 1.0).tip_from_contact(cc, n, a)
    assert flat[0, 2] == pytest.approx(4.0 * np.sin(lam), abs=1e-12)
    assert bull[0, 2] == pytest.approx(3.0 * np.sin(lam) + 1.0 * (1 - np.cos(lam)), abs=1e-12)


def test_axis_past_the_tangent_plane_is_refused() -> None:
    cc = np.zeros((3, 3))
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    a = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    with pytest.raises(PoseInputError, match=r"pose 2: the tool axis makes 90 deg"):
        Cutter.of("bull", 6.0, 1.0).tip_from_contact(cc, n, a)


# -- CL poses: precision_poses(..., cutter=) on grids and rasters -------------------------------


def _line_poses(kind: str, seed: int, cutter: Cutter | None, raster: bool) -> tuple:
    """Precision poses of the 5-grid (or a 4 mm raster) of a seeded part at a seeded lead and
    tilt: the part, the CC points, design normals, tips and tool axes (P, 3), and the frames."""
    rng = np.random.default_rng(100 + seed)
    part = random_part(seed, kind)  # type: ignore[arg-type]
    lead = np.radians(rng.choice([-1.0, 1.0]) * rng.uniform(MIN_LEAD_DEG, MAX_ANGLE_DEG))
    tilt = np.radians(rng.uniform(-MAX_ANGLE_DEG, MAX_ANGLE_DEG))
    lines = raster_lines(part, 4.0, pose_spacing_mm=3.0) if raster else grid_lines(5)
    s = np.broadcast_to(np.linspace(0.0, 1.0, lines.n + 1), (len(lines.along), lines.n + 1))
    c = contact_poses(part, lines, s, lead_rad=lead, tilt_rad=tilt, cutter=cutter)
    tip, axis, poses = precision_poses(part, lines, s, lead_rad=lead, tilt_rad=tilt, cutter=cutter)
    np.testing.assert_array_equal(tip, c.tip_mm)
    np.testing.assert_array_equal(axis, c.axis)
    frames = poses.as_matrix().reshape(-1, 4, 4)
    flat = [x.reshape(-1, 3) for x in (c.contact_mm, c.normal, c.tip_mm, c.axis)]
    return part, *flat, frames


@pytest.mark.parametrize("raster", [False, True], ids=["grid", "raster"])
@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
@pytest.mark.parametrize("kind", KINDS)
def test_cl_poses_touch_at_their_contact_points(cutter: Cutter, kind: str, raster: bool) -> None:
    """Precision poses made with a cutter (grid and raster, seeded lead and tilt): each pose's
    origin is its tip, its z the tool axis; the CC point lies on the design surface and on the
    cutter's lower surface to 1e-9 mm, and 2160 sampled cutter points a pose are on or above
    the patch (-1e-9 mm)."""
    for seed in SEEDS:
        part, cc, n, tip, axis, frames = _line_poses(kind, seed, cutter, raster)
        np.testing.assert_allclose(frames[:, :3, 3], tip, rtol=0, atol=1e-12)
        np.testing.assert_allclose(frames[:, :3, 2], axis, rtol=0, atol=1e-12)
        np.testing.assert_allclose(part.signed_distance(cc), 0.0, atol=CONTACT_ATOL_MM)
        np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
        h, rho = _cutter_coordinates(cc, tip, axis)
        lower = _lower_surface_distance(h, rho, cutter)
        np.testing.assert_allclose(lower, 0.0, atol=CONTACT_ATOL_MM)
        d = part.signed_distance(_sample_cutter(cutter, tip, axis))
        assert d.min() >= -PENETRATION_ATOL_MM, f"seed {seed}: penetrates by {-d.min():.3g} mm"


@pytest.mark.parametrize("raster", [False, True], ids=["grid", "raster"])
def test_tip_contact_is_the_surface_point_bit_for_bit(raster: bool) -> None:
    """Without a cutter the poses are today's: origin the surface point, z the (inclined)
    normal, x the motion, recomputed here from the patch alone."""
    part, cc, n, tip, _, frames = _line_poses("wavy", 3, None, raster)
    np.testing.assert_array_equal(tip, cc)
    lines = raster_lines(part, 4.0, pose_spacing_mm=3.0) if raster else grid_lines(5)
    s = np.broadcast_to(np.linspace(0.0, 1.0, lines.n + 1), (len(lines.along), lines.n + 1))
    uv = lines.uv(s)
    r, r_u, r_v = part.derivatives(uv[..., 0], uv[..., 1])
    np.testing.assert_array_equal(cc, r.reshape(-1, 3))
    np.testing.assert_array_equal(n, part.normal(uv[..., 0], uv[..., 1]).reshape(-1, 3))
    if not raster:  # the grid's motion is r_u on lines along u, r_v on lines along v
        x = np.where((lines.along == "u")[:, None, None], r_u, r_v)
        rng = np.random.default_rng(103)
        lead = np.radians(rng.choice([-1.0, 1.0]) * rng.uniform(MIN_LEAD_DEG, MAX_ANGLE_DEG))
        tilt = np.radians(rng.uniform(-MAX_ANGLE_DEG, MAX_ANGLE_DEG))
        z = inclined_axis(part.normal(uv[..., 0], uv[..., 1]), x, lead, tilt)
        np.testing.assert_array_equal(frames, g4.from_frame(r, x, z).as_matrix().reshape(-1, 4, 4))


@pytest.mark.parametrize("method", [("ci", 2), ("ci", 3), ("mi", 2), ("mi", 3), ("mi", 5),
                                    ("spline", 4), ("blend", 2)])  # fmt: skip
def test_pieces_carry_the_contact_points(method: tuple[str, int]) -> None:
    """build_pieces with a cutter: the precision points are the CL tips, the contact points
    and normals the CC points and design normals; each piece meets its precision poses (MI of
    order 3 with solved controls, eq. 20: the additive ones of eq. 19 miss the middle one)."""
    part = random_part(11, "wavy")
    bull = Cutter.of("bull", 2.0, 0.4)
    kw = {"lead_rad": np.radians(10.0), "control": "solved"}
    pieces = build_pieces(part, 4, *method, cutter=bull, **kw)  # type: ignore[arg-type]
    tip_pieces = build_pieces(part, 4, *method, **kw)  # type: ignore[arg-type]
    assert pieces.cutter == bull and tip_pieces.cutter is None
    assert pieces.contact_points is not None and pieces.contact_normals is not None
    np.testing.assert_array_equal(pieces.contact_points, tip_pieces.precision_points)
    np.testing.assert_array_equal(tip_pieces.contact_points, tip_pieces.precision_points)
    np.testing.assert_allclose(
        pieces.precision_points,
        bull.tip_from_contact(
            pieces.contact_points, pieces.contact_normals, pieces.precision_normals
        ),
        rtol=0,
        atol=1e-12,
    )
    if method[0] != "blend":  # a blend leaves its corner poses by its tolerance
        k = pieces.order if method[0] in ("ci", "mi") else 2
        t = np.arange(k) / (k - 1)
        pts, _ = pieces.evaluate(t)
        np.testing.assert_allclose(pts, pieces.precision_points, rtol=0, atol=1e-9)


# -- point errors with a cutter: its clearance, not the tip's distance ----------------------


def test_clearance_is_zero_at_cl_poses_and_the_offset_on_a_plane() -> None:
    """Clearance of CL poses: 0 (1e-9 mm) on curved parts for every shape; a cutter moved by
    δ along the normal of a tilted plane clears it by δ exactly; a ball by δ on any part."""
    for cutter in CUTTERS:
        for kind in KINDS:
            part, cc, n, tip, axis, _ = _line_poses(kind, 3, cutter, False)
            gap, uv = cutter.clearance_mm(part, tip, axis)
            np.testing.assert_allclose(gap, 0.0, atol=CONTACT_ATOL_MM)
            np.testing.assert_allclose(part.position(uv[:, 0], uv[:, 1]), cc, atol=1e-6)
    grid = np.linspace(0, 1, 4)
    xy = np.stack(np.meshgrid(grid * 40.0, grid * 30.0, indexing="ij"), -1)
    plane = BezierPatch.from_cartesian(np.concatenate((xy, 0.3 * xy[..., :1]), axis=-1))
    rng = np.random.default_rng(7)
    uv = rng.uniform(0.2, 0.8, (30, 2))
    cc, r_u, _ = plane.derivatives(uv[:, 0], uv[:, 1])
    n = plane.normal(uv[:, 0], uv[:, 1])
    axis = inclined_axis(n, r_u, np.radians(rng.uniform(5, 30, (30, 1))), 0.2)
    delta = rng.uniform(-0.2, 0.2, (30, 1))
    for cutter in CUTTERS:
        tip = cutter.tip_from_contact(cc, n, axis) + delta * n
        np.testing.assert_allclose(cutter.clearance_mm(plane, tip, axis)[0], delta[:, 0], atol=1e-9)
    ball = CUTTERS[0]
    part, cc, n, tip, axis, _ = _line_poses("wavy", 11, ball, False)
    gap = ball.clearance_mm(part, tip + 0.05 * n, axis)[0]
    np.testing.assert_allclose(gap, 0.05, atol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
def test_clearance_is_the_cutters_least_distance(kind: str) -> None:
    """Perturbed CL poses (tips moved by up to 0.05 mm, seed 5) of a D2 and a D10 flat end and
    bull nose at leads of 1, 3 and 10 deg (where the fixed point n -> f -> c diverges for
    the D10): the clearance is the least signed distance of the tip and of 1440 sampled
    points of the corner circle, minus r, to 1e-9 mm above and the sampling's bound
    (R - r) dθ² / 8 below ((R - r) dθ at the patch's edge). Circle points over no part of
    the patch (feet beyond its uv square: the D10 reaches past the edges) do not count,
    here as in the clearance."""
    rng = np.random.default_rng(5)
    part = random_part(3, kind)  # type: ignore[arg-type]
    lines = grid_lines(5)
    s = np.broadcast_to(np.linspace(0.0, 1.0, 6), (len(lines.along), 6))
    theta = np.linspace(0.0, 2.0 * np.pi, 1440, endpoint=False)
    for cutter in (Cutter.of("flat", 2.0), Cutter.of("bull", 2.0, 0.4),
                   Cutter.of("flat", 10.0), Cutter.of("bull", 10.0, 1.0)):  # fmt: skip
        big_r, r = cutter.radius_mm, cutter.corner_radius_mm
        for lead_deg in (1.0, 3.0, 10.0):
            c = contact_poses(part, lines, s, lead_rad=np.radians(lead_deg), tilt_rad=0.05,
                              cutter=cutter)  # fmt: skip
            tip, axis = c.tip_mm.reshape(-1, 3), c.axis.reshape(-1, 3)
            tip = tip + rng.uniform(-0.05, 0.05, tip.shape)
            # the middle poses: the D10's circle stays where the patch's extension is defined
            inner = np.all(np.abs(lines.uv(s).reshape(-1, 2) - 0.5) <= 0.3, axis=-1)
            tip, axis = tip[inner], axis[inner]
            gap, _ = cutter.clearance_mm(part, tip, axis)
            helper = np.where(np.abs(axis[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
            e1 = np.cross(helper, axis)
            e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
            e2 = np.cross(axis, e1)
            ring = (tip + r * axis)[:, None] + (big_r - r) * (
                np.cos(theta)[None, :, None] * e1[:, None]
                + np.sin(theta)[None, :, None] * e2[:, None]
            )
            d_ring, uv_ring = part.signed_distance_and_uv(ring)
            over = np.all((uv_ring >= -1e-3) & (uv_ring <= 1 + 1e-3), axis=-1)
            ring_min = np.where(over, d_ring, np.inf).min(axis=1)
            brute = np.minimum(ring_min - r, part.signed_distance(tip))
            label = f"{cutter.label} lead {lead_deg}"
            assert np.all(gap <= brute + 1e-9), f"{label}: {np.max(gap - brute):.3g} mm above"
            # between samples h is off by (R - r) dθ² / 8 at most, and where the circle
            # leaves the patch its last sample over it by up to |h'| dθ <= (R - r) dθ
            dtheta = 2.0 * np.pi / len(theta)
            bound = (big_r - r) * np.where(over.all(axis=1), dtheta**2 / 8, dtheta)
            assert np.all(gap >= brute - bound), f"{label}: {np.max(brute - gap):.3g} mm below"


def test_clearance_reports_the_angle_of_its_least_point() -> None:
    """`Cutter.clearance`'s angle: the corner circle's point at it is at the reported distance
    (+ r) from the patch, its foot the reported uv; a ball has none (NaN)."""
    for cutter in CUTTERS:
        part, _, _, tip, axis, _ = _line_poses("wavy", 11, cutter, True)
        c = cutter.clearance(part, tip + 1e-3 * axis, axis)
        if cutter.shape == "ball":
            assert np.isnan(c.theta_rad).all()
            continue
        on = np.isfinite(c.theta_rad)
        assert on.mean() > 0.9  # the corner, not the tip, is nearly always the lowest
        helper = np.where(np.abs(axis[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        e1 = np.cross(helper, axis)
        e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
        e2 = np.cross(axis, e1)
        t = c.theta_rad[on, None]
        ring = (tip + 1e-3 * axis + cutter.corner_radius_mm * axis)[on] + (
            cutter.radius_mm - cutter.corner_radius_mm
        ) * (np.cos(t) * e1[on] + np.sin(t) * e2[on])
        d, uv = part.signed_distance_and_uv(ring, start_uv=c.uv[on])
        np.testing.assert_allclose(d - cutter.corner_radius_mm, c.gap_mm[on], atol=1e-12)
        np.testing.assert_allclose(uv, c.uv[on], atol=1e-9)


def test_a_wide_cutter_beyond_the_patch_is_measured_not_refused() -> None:
    """A D10 flat end and a D20 r2 bull rastered over a seeded wavy part (40 x 30 mm) at 3 deg
    lead reach far past its edges, where the nearest-point search need not converge (strict:
    SurfaceError: the clearance raised it for both, tips 1 um off CL, before). Those are left out:
    every pose gets a finite clearance, <= 1e-9 mm at the CL poses of the middle of the part
    (a wide cutter gouges the waves beside its contact there, by up to 0.12 mm).
    (At a few edge and corner poses the search over the short arc left over the patch can
    miss the contact and over-state the clearance: docs/cutter_contact.md.)"""
    part = random_part(3, "wavy")
    raster = raster_lines(part, 2.0, pose_spacing_mm=1.0)
    s = np.broadcast_to(np.linspace(0, 1, raster.n + 1), (len(raster.along), raster.n + 1))
    inner = np.all(np.abs(raster.uv(s).reshape(-1, 2) - 0.5) <= 0.25, axis=-1)
    for cutter in (Cutter.of("flat", 10.0), Cutter.of("bull", 20.0, 2.0)):
        c = contact_poses(part, raster, s, lead_rad=np.radians(3.0), cutter=cutter)
        gap = cutter.clearance_mm(part, c.tip_mm.reshape(-1, 3), c.axis.reshape(-1, 3))[0]
        assert np.isfinite(gap).all()
        # a CL pose touches: never clear of the part (it may gouge beside the contact)
        assert gap[inner].max() <= CONTACT_ATOL_MM, gap[inner].max()
