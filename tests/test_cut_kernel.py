"""Point-vector material removal (`machine_sim.evaluate.cut_kernel`): the exact ray–cutter
entry against brute-force sampling of the cutter solid, and the machined surface of hand-made
cutter paths against the analytic cross-sections and scallops, each computed here.

The needles stand on planes and cylinders built as rational Bézier patches; the sweeps are
driven with tip/axis arrays made in the test, so no machine run is needed. Every tolerance
is explicit: the kernel's heights are exact to the root solve (1e-9 mm here), and what is
left is the sampling the method admits, the cusps between cutter instances along the path
(`sub_step_rule`), bounded in each test by its own chordal formula.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial import cKDTree

from machine_sim.errors import SurfaceError
from machine_sim.evaluate.cut_kernel import (
    HEIGHT_TOL_MM,
    Needles,
    entry_heights,
    needles_on_patch,
    sub_step_rule,
    sweep_needles,
)
from machine_sim.evaluate.cut_stats import surface_deviation
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import BezierPatch

UP = np.array([0.0, 0.0, 1.0])
ROOT_TOL_MM = 1e-9  # the kernel's entry is a closed form or a converged Newton root


def plane(x0: float, x1: float, y0: float, y1: float) -> BezierPatch:
    """The plane z = 0 over [x0, x1] x [y0, y1]; u runs along x, v along y, normal +z."""
    corners = [[[x0, y0, 0.0], [x1, y0, 0.0]], [[x0, y1, 0.0], [x1, y1, 0.0]]]
    return BezierPatch.from_cartesian(np.array(corners))


def cylinder(rho_mm: float, x1_mm: float, convex: bool) -> BezierPatch:
    """A quarter of the cylinder y² + z² = rho² (angles 45..135 deg, the exact rational
    quadratic arc, weights 1, sqrt(1/2), 1) along x in [0, x1]. Convex: the material is inside
    and the normal points away from the axis; concave: the material is outside, the normal
    points to the axis."""
    w = math.sqrt(0.5)
    arc = [(rho_mm * w, rho_mm * w, 1.0), (0.0, rho_mm / w, w), (-rho_mm * w, rho_mm * w, 1.0)]
    p = np.array([[[x * wt, y * wt, z * wt, wt] for (y, z, wt) in arc] for x in (0.0, x1_mm)])
    return BezierPatch.from_homogeneous(p if convex else p.transpose(1, 0, 2))


def line(start: np.ndarray, end: np.ndarray, count: int) -> np.ndarray:
    return start + np.linspace(0.0, 1.0, count)[:, None] * (end - start)


def inside_cutter(
    points: np.ndarray, tip: np.ndarray, axis: np.ndarray, cutter: Cutter
) -> np.ndarray:
    """Membership of ``points`` in the cutter solid from its profile alone: 0 <= h <= L and
    the distance from the axis at most `Cutter.profile_radius` (h)."""
    d = points - tip
    h = d @ axis
    rho = np.linalg.norm(d - h[..., None] * axis, axis=-1)
    with np.errstate(invalid="ignore"):
        return rho <= np.nan_to_num(cutter.profile_radius(h), nan=-1.0)


# -- the ray–cutter entry ----------------------------------------------------------------------

CUTTERS = [Cutter.of("ball", 6.0), Cutter.of("flat", 8.0), Cutter.of("bull", 10.0, 2.0)]


@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
def test_entry_matches_brute_force_sampling(cutter: Cutter) -> None:
    """Seeded random needles near a random cutter pose: the kernel's entry s is the first
    inside sample of the needle segment sampled every 1e-3 mm (to that step), the point just
    above it is inside and just below it outside; a needle the kernel says misses has no
    inside sample."""
    rng = np.random.default_rng(22)
    count, above, below, step = 200, 3.0, 3.0, 1e-3
    tip = rng.normal(size=3)
    axis = np.array([0.3, -0.2, 1.0]) + 0.2 * rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    base = tip + rng.uniform(-1.2, 1.2, (count, 3)) * [cutter.radius_mm, cutter.radius_mm, 2.0]
    normal = rng.normal(size=(count, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    needles = Needles(base, normal, np.ones(count), above, below)
    entry = entry_heights(needles, tip, axis, cutter)
    s = np.arange(-below, above, step)
    hits = inside_cutter(
        base[:, None, :] + s[None, :, None] * normal[:, None, :], tip, axis, cutter
    )
    first = np.where(hits.any(axis=1), s[np.argmax(hits, axis=1)], np.inf)
    met = np.isfinite(entry)
    assert met.sum() > count // 4 and (~met).sum() > count // 10  # both kinds drawn
    np.testing.assert_array_equal(met, np.isfinite(first))
    assert np.all(np.abs(entry[met] - first[met]) <= step + ROOT_TOL_MM)
    interior = met & (entry > -below + 1e-6)
    e = entry[interior][:, None]
    b, n = base[interior], normal[interior]
    just_in = inside_cutter(b + (e[:, 0] + 1e-6)[:, None] * n, tip, axis, cutter)
    just_out = inside_cutter(b + (e[:, 0] - 1e-6)[:, None] * n, tip, axis, cutter)
    # a needle that only grazes the solid may leave it again within 1e-6 mm: count those out
    assert just_in.mean() > 0.97 and not just_out.any()


def test_entry_on_a_torus_near_tangent_rays() -> None:
    """Needles parallel to the axis, just inside and outside the outer equator radius R of a
    bull cutter, and tangent-ish to its corner: the entry is the profile's closed form."""
    cutter = Cutter.of("bull", 10.0, 2.0)
    big_r, r = cutter.radius_mm, cutter.corner_radius_mm
    rho = np.array([0.0, 1.5, 3.0, 3.5, 4.0, 4.5, 4.9, 4.99, 4.999999, 5.0 - 1e-12, 5.0 + 1e-9])
    base = np.stack([rho, np.zeros_like(rho), np.full_like(rho, -1.0)], axis=1)
    needles = Needles(base, np.tile(UP, (len(rho), 1)), np.ones(len(rho)), 8.0, 2.0)
    entry = entry_heights(needles, np.zeros(3), UP, cutter)
    c = big_r - r
    # the profile inverted: the height where the cutter's radius reaches rho
    expect = np.where(rho <= c, 0.0, r - np.sqrt(np.clip(r * r - (rho - c) ** 2, 0.0, None)))
    expect = np.where(rho <= big_r, expect + 1.0, np.inf)
    met = np.isfinite(expect)
    np.testing.assert_array_equal(np.isfinite(entry), met)
    # near the equator the root is double (the needle grazes the tube): sqrt(tol) accuracy
    np.testing.assert_allclose(entry[met][:-2], expect[met][:-2], rtol=0.0, atol=ROOT_TOL_MM)
    np.testing.assert_allclose(entry[met][-2:], expect[met][-2:], rtol=0.0, atol=1e-5)


# -- the swept cutter -----------------------------------------------------------------------


def test_ball_slot_cross_section_and_volume() -> None:
    """A straight ball-end slot in flat stock: every needle in the slot's straight part lies on
    the circle of radius D/2 about the ball's centre line, to the chordal cusp of the
    instances (R - sqrt(R² - δ²/4), δ <= the resolution), and the removed volume is the
    analytic one (the circle's segment under the stock's top times the length, plus the
    ball's cap under it at the two ends) within 1 %."""
    res, big_r, top, zc = 0.1, 2.0, 2.0, 1.5  # zc: the ball centre's height
    needles = needles_on_patch(plane(0.0, 20.0, 0.0, 10.0), res, top, 3.0)
    tip = line(np.array([5.0, 5.0, zc - big_r]), np.array([15.0, 5.0, zc - big_r]), 11)
    sweep = sweep_needles(needles, tip, np.tile(UP, (11, 1)), Cutter.of("ball", 2 * big_r), res)
    s, base = sweep.height_mm, needles.base_mm
    assert sweep.instances >= 10.0 / res  # sub-stepped to the resolution
    straight = (base[:, 0] > 6.0) & (base[:, 0] < 14.0) & (s < top)
    radial = np.hypot(base[straight, 1] - 5.0, s[straight] - zc)
    cusp = big_r - math.sqrt(big_r**2 - (res / 2) ** 2)
    assert straight.sum() > 1000
    assert np.max(np.abs(radial - big_r)) <= cusp + ROOT_TOL_MM
    h = top - (zc - big_r)  # the depth under the top
    segment = big_r**2 * math.acos((big_r - h) / big_r) - (big_r - h) * math.sqrt(
        2 * big_r * h - h * h
    )
    cap = math.pi * h * h * (3 * big_r - h) / 3.0
    volume = segment * 10.0 + cap
    removed = surface_deviation(needles, s).removed_volume_mm3
    assert abs(removed / volume - 1.0) <= 0.01
    # the deepest point is the ball's bottom, a gouge of R - zc below the design plane, seen
    # to one resolution step (the nearest needle is at most half a step off the centre line,
    # the nearest instance at most half a step along it)
    step = big_r - math.sqrt(big_r**2 - res**2)
    assert surface_deviation(needles, s).max_gouge_mm == pytest.approx(big_r - zc, abs=step)


def grid_coordinate(needles: Needles, axis: int) -> np.ndarray:
    """The needles' distinct base coordinates along x (0) or y (1)."""
    return np.unique(np.round(needles.base_mm[:, axis], 12))


def test_ball_scallop_on_a_plane_through_the_deviation_figures() -> None:
    """Parallel ball-end passes at step-over s on a plane: `surface_deviation`'s scallop_max
    (the rim of one cutter radius left out) is r - sqrt(r² - s²/4) within 5 % or one
    resolution step's change of the scallop profile, whichever is larger. The passes are
    placed so that the cusps fall on needle centres."""
    res, r = 0.05, 3.0
    needles = needles_on_patch(plane(0.0, 7.0, 0.0, 9.99), res, 0.5, 0.5)
    ys = grid_coordinate(needles, 1)
    pitch = ys[1] - ys[0]
    s = 20 * pitch  # ~1 mm: a multiple of the needle pitch
    passes = ys[10] + s * (np.arange(10) - 0.5)  # cusps at ys[10 + 20 k]
    cutter = Cutter.of("ball", 2 * r)
    height = None
    for k, y in enumerate(passes):  # one-way passes, one window each: heights carry over
        x = (-3.5, 10.5) if k % 2 == 0 else (10.5, -3.5)
        tip = line(np.array([x[0], y, 0.0]), np.array([x[1], y, 0.0]), 5)
        height = sweep_needles(
            needles, tip, np.tile(UP, (5, 1)), cutter, res, height_mm=height
        ).height_mm
    assert height is not None
    analytic = r - math.sqrt(r * r - s * s / 4.0)
    step = analytic - (r - math.sqrt(r * r - (s / 2.0 - res) ** 2))
    dev = surface_deviation(needles, height, edge_margin_mm=r)
    assert abs(dev.scallop_max_mm - analytic) <= max(0.05 * analytic, step)
    assert dev.max_gouge_mm <= ROOT_TOL_MM  # a ball on its contact line does not gouge
    assert dev.cut_fraction == pytest.approx(1.0)


def cylinder_scallop(rho: float, r: float, phi: float, convex: bool) -> float:
    """The scallop between two ball passes on a cylinder of radius rho, the ball centres on
    the offset cylinder rho ± r at angles ±phi/2 (Vickers & Quan 1989's curved-surface
    scallop; here from the law of cosines): the cusp lies on the bisector at the distance d
    from the axis where both balls' circles meet, r² = d² + R_c² - 2 d R_c cos(phi/2)."""
    centre = rho + r if convex else rho - r
    root = math.sqrt(r * r - (centre * math.sin(phi / 2.0)) ** 2)
    d = centre * math.cos(phi / 2.0) + (-root if convex else root)
    return d - rho if convex else rho - d


@pytest.mark.parametrize("convex", [True, False], ids=["convex", "concave"])
def test_ball_scallop_on_a_cylinder(convex: bool) -> None:
    """Two ball passes along a cylinder of radius 20 mm, one needle column on the bisector:
    the scallop there is the curvature-corrected height (`cylinder_scallop`) within 5 % (the
    flat formula is 5 % off at this radius, so the test tells them apart)."""
    res, r, rho = 0.05, 3.0, 20.0
    arc = (0.35, 0.65)  # the middle of the quarter, about 9 mm of arc
    box = (*arc, 0.0, 1.0) if convex else (0.0, 1.0, *arc)  # the arc is u when convex
    needles = needles_on_patch(cylinder(rho, 6.0, convex), res, 0.5, 0.5, box)
    angle = np.arctan2(needles.base_mm[:, 2], needles.base_mm[:, 1])
    middle = float(angle[np.argmin(np.abs(angle - math.pi / 2))])
    s = 1.2
    phi = s / rho  # the step-over as an arc length on the surface
    cutter = Cutter.of("ball", 2 * r)
    centre = rho + r if convex else rho - r
    height = needles.stock_height()
    for theta in (middle - phi / 2, middle + phi / 2):
        radial = np.array([0.0, math.cos(theta), math.sin(theta)])
        c = centre * radial
        a = radial if convex else -radial  # the axis along the normal, out to the open side
        tip = line(c - r * a + [-4.0, 0, 0], c - r * a + [10.0, 0, 0], 8)
        height = sweep_needles(
            needles, tip, np.tile(a, (8, 1)), cutter, res, height_mm=height
        ).height_mm
    ridge = (
        (np.abs(angle - middle) < 1e-12)
        & (needles.base_mm[:, 0] > 1.0)
        & (needles.base_mm[:, 0] < 5.0)
    )
    analytic = cylinder_scallop(rho, r, phi, convex)
    flat = r - math.sqrt(r * r - s * s / 4.0)
    assert abs(analytic / flat - 1.0) > 0.05
    assert ridge.sum() > 50
    assert np.max(np.abs(height[ridge] - analytic)) <= 0.05 * analytic


def lower_silhouette(cutter: Cutter, lead_rad: float, y: float) -> float:
    """The lowest point, at lateral offset ``y``, of a cutter with its axis leant by
    ``lead_rad`` in the feed direction x, its tip at the origin: the cross-section of its
    sweep along x. On the corner torus (centre circle radius c = R - r at height r, tube r)
    the point of the tube circle at angle theta whose normal m = cos(phi) w + sin(phi) a is
    normal to x lies on the silhouette: tan(phi) = -(w·x) / (a·x). For a flat end (r = 0)
    this is the rim's ellipse z = -R sin(lead) sqrt(1 - y²/R²)."""
    a = np.array([math.sin(lead_rad), 0.0, math.cos(lead_rad)])
    e1 = np.array([math.cos(lead_rad), 0.0, -math.sin(lead_rad)])
    e2 = np.array([0.0, 1.0, 0.0])
    big_r, r = cutter.radius_mm, cutter.corner_radius_mm
    c = big_r - r

    def point(theta: float) -> np.ndarray:
        w = math.cos(theta) * e1 + math.sin(theta) * e2
        phi = -math.atan2(w[0], a[0])
        return r * a + c * w + r * (math.cos(phi) * w + math.sin(phi) * a)

    theta = brentq(lambda t: point(t)[1] - y, -math.pi / 2, math.pi / 2, xtol=1e-15)
    return float(point(theta)[2])


@pytest.mark.parametrize(
    ("cutter", "lead_deg", "stepover"),
    [(Cutter.of("flat", 8.0, flute_length_mm=4.0), 30.0, 3.0),
     (Cutter.of("bull", 10.0, 2.0, 6.0), 10.0, 4.0)],
    ids=["flat", "bull"],
)  # fmt: skip
def test_inclined_cutter_profile_and_scallop_on_a_plane(
    cutter: Cutter, lead_deg: float, stepover: float
) -> None:
    """A flat end (and a bull cutter) at a lead angle on a plane: one pass's cross-section is
    the effective profile, the ellipse of semi-axes R and R sin(lead) for the flat end
    (`lower_silhouette` for the torus), to the cusps of the sub-steps, and two passes s apart
    leave that profile's scallop z(s/2) - z(0) on the ridge within 5 %."""
    res, lead = 0.1, math.radians(lead_deg)
    a = np.array([math.sin(lead), 0.0, math.cos(lead)])
    drop = -lower_silhouette(cutter, lead, 0.0)  # the tip's height when the front touches z = 0
    needles = needles_on_patch(plane(0.0, 1.0, -5.95, 5.95), res, 1.0, 1.0)
    ys = grid_coordinate(needles, 1)
    assert np.min(np.abs(ys)) < 1e-9  # a needle column at y = 0: the ridge
    big_r = cutter.radius_mm
    ellipse = big_r * math.sin(lead) * (1.0 - math.sqrt(1.0 - (stepover / 2) ** 2 / big_r**2))
    if cutter.shape == "flat":
        assert drop == pytest.approx(big_r * math.sin(lead), abs=1e-12)
    tol = sub_step_rule(cutter, res)[1] / math.cos(lead)  # a needle's height, tol along a

    def sweep(y: float, height: np.ndarray | None) -> np.ndarray:
        tip = line(np.array([-7.0, y, drop]), np.array([8.0, y, drop]), 4)
        return sweep_needles(
            needles, tip, np.tile(a, (4, 1)), cutter, res, height_mm=height
        ).height_mm

    one = sweep(0.0, None)
    y = needles.base_mm[:, 1]
    inside = np.abs(y) < big_r - 0.2
    profile = np.array(
        [lower_silhouette(cutter, lead, v) if abs(v) < big_r - 0.2 else 0.0 for v in ys]
    )
    profile_at = profile[np.searchsorted(ys, np.round(y, 12))] + drop
    expect = np.minimum(profile_at, needles.above_mm)  # the stock's top where the cutter is higher
    chord = res**2 / (8 * cutter.corner_radius_mm) if cutter.corner_radius_mm else 0.0
    assert np.max(np.abs(one[inside] - expect[inside])) <= tol + chord + ROOT_TOL_MM
    if cutter.shape == "flat":
        ellipse_at = big_r * math.sin(lead) * (1.0 - np.sqrt(np.clip(1.0 - (y / big_r) ** 2, 0, 1)))
        assert np.max(np.abs(profile_at[inside] - ellipse_at[inside])) <= 1e-9
    two = sweep(-stepover / 2, None)
    two = sweep(stepover / 2, two)
    ridge = np.abs(y) < 1e-9
    scallop = lower_silhouette(cutter, lead, stepover / 2) - lower_silhouette(cutter, lead, 0.0)
    if cutter.shape == "flat":
        assert scallop == pytest.approx(ellipse, rel=1e-12)
    assert np.max(np.abs(two[ridge] - scallop)) <= 0.05 * scallop


def test_known_gouge_depth_is_reported() -> None:
    """A ball pass on its contact line whose middle third dips 0.03 mm into the plane: the
    reported max_gouge_mm is 0.03 within one resolution step of the ball (the depth a needle
    one step off the deepest point misses, r - sqrt(r² - res²): the needles are at most half
    a step off the pass's line, the instances at most a step apart along it), and the gouge's
    area is the strip where the dip reaches deeper than the tolerance."""
    res, r, dip = 0.05, 3.0, 0.03
    needles = needles_on_patch(plane(0.0, 12.0, -2.0, 2.0), res, 0.5, 0.5)
    x = np.linspace(-4.0, 16.0, 201)
    z = np.where((x > 4.0) & (x < 8.0), -dip, 0.0)
    tip = np.stack([x, np.zeros_like(x), z], axis=1)
    height = sweep_needles(
        needles, tip, np.tile(UP, (len(x), 1)), Cutter.of("ball", 2 * r), res
    ).height_mm
    dev = surface_deviation(needles, height, gouge_tol_mm=1e-4)
    step = r - math.sqrt(r * r - res**2)
    assert abs(dev.max_gouge_mm - dip) <= step
    assert dev.max_gouge_mm <= dip + ROOT_TOL_MM
    half_width = math.sqrt(r * r - (r - dip + 1e-4) ** 2)  # where the dip cuts deeper than tol
    strip = 4.0 * 2.0 * half_width
    assert dev.gouge_area_mm2 == pytest.approx(strip, rel=0.1)


def test_windows_carry_heights_over() -> None:
    """Sweeping a path in two windows (the second starts at the first's last pose, from its
    heights) leaves the same heights as one sweep, bit for bit; the input heights are not
    changed."""
    rng = np.random.default_rng(5)
    needles = needles_on_patch(plane(0.0, 10.0, 0.0, 10.0), 0.1, 0.5, 0.5)
    tip = np.cumsum(rng.normal(scale=0.3, size=(60, 3)), axis=0) * [1, 1, 0.02] + [5, 5, 0]
    axis = UP + rng.normal(scale=0.05, size=(60, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    cutter = Cutter.of("bull", 6.0, 1.0)
    whole = sweep_needles(needles, tip, axis, cutter, 0.1).height_mm
    first = sweep_needles(needles, tip[:31], axis[:31], cutter, 0.1).height_mm
    kept = first.copy()
    second = sweep_needles(needles, tip[30:], axis[30:], cutter, 0.1, height_mm=first).height_mm
    np.testing.assert_array_equal(first, kept)
    np.testing.assert_array_equal(second, whole)
    assert np.sum(whole < 0.5) > 1000


def test_sub_steps_make_far_poses_a_continuous_sweep() -> None:
    """Two poses 10 mm apart cut the same slot as 1001 poses on the same line: the sub-step
    rule places the instances between them. Turning the axis between two poses sub-steps
    it too: no cutter point moves more than the resolution."""
    needles = needles_on_patch(plane(0.0, 12.0, 0.0, 4.0), 0.05, 0.5, 0.5)
    cutter = Cutter.of("ball", 3.0)
    ends = np.array([[1.0, 2.0, -0.2], [11.0, 2.0, -0.2]])
    sparse = sweep_needles(needles, ends, np.tile(UP, (2, 1)), cutter, 0.05)
    dense = sweep_needles(
        needles, line(ends[0], ends[1], 1001), np.tile(UP, (1001, 1)), cutter, 0.05
    )
    assert sparse.instances >= 200
    np.testing.assert_allclose(sparse.height_mm, dense.height_mm, rtol=0.0, atol=1e-3)
    tilted = np.array([UP, [math.sin(0.3), 0.0, math.cos(0.3)]])
    turn = sweep_needles(needles, ends[:1].repeat(2, 0), tilted, cutter, 0.05)
    arm = math.hypot(cutter.flute_length_mm, cutter.radius_mm)
    assert turn.instances >= arm * np.linalg.norm(tilted[1] - tilted[0]) / 0.05


def test_sub_step_rule_and_bad_input() -> None:
    flat, ball = Cutter.of("flat", 8.0), Cutter.of("ball", 6.0)
    np.testing.assert_allclose(
        sub_step_rule(ball, 0.05), [0.05, HEIGHT_TOL_MM, math.sqrt(24e-3), math.sqrt(24e-3)]
    )
    assert sub_step_rule(flat, 0.05)[2] == 0.0
    needles = needles_on_patch(plane(0.0, 1.0, 0.0, 1.0), 0.1, 0.5, 0.5)
    with pytest.raises(SurfaceError, match=r"resolution_mm = 0: expected a length > 0 mm"):
        sweep_needles(needles, np.zeros((2, 3)), np.tile(UP, (2, 1)), ball, 0)
    with pytest.raises(SurfaceError, match=r"pose 1: expected a finite tip and axis"):
        sweep_needles(needles, [[0, 0, 0], [0, np.nan, 0]], np.tile(UP, (2, 1)), ball, 0.1)
    with pytest.raises(SurfaceError, match=r"pose 0: axis of length 2: expected a unit"):
        sweep_needles(needles, np.zeros((1, 3)), [[0, 0, 2.0]], ball, 0.1)
    with pytest.raises(SurfaceError, match=r"height_mm: expected shape \(100,\)"):
        sweep_needles(needles, np.zeros((1, 3)), [UP], ball, 0.1, height_mm=np.zeros(3))


# -- the screen (`_cut_ray._clearance`) and the sleeping needles ------------------------------


def profile_distance(h: np.ndarray, rho: np.ndarray, cutter: Cutter) -> np.ndarray:
    """The distance from meridian points (h, rho) to the cutter's profile region, by brute
    force: 0 inside, else the nearest of 4001 points along the region's boundary (bottom,
    corner arc, flank, top), so within about the boundary's sampling step (~L / 1000)."""
    big_r, r, top = cutter.radius_mm, cutter.corner_radius_mm, cutter.flute_length_mm
    c = big_r - r
    t = np.linspace(0.0, 1.0, 1000)
    arc = np.linspace(-math.pi / 2, 0.0, 1000)
    boundary = np.concatenate([
        np.stack([np.zeros_like(t), c * t], axis=1),  # the flat bottom
        np.stack([r + r * np.sin(arc), c + r * np.cos(arc)], axis=1),  # the corner
        np.stack([r + (top - r) * t, np.full_like(t, big_r)], axis=1),  # the flank
        np.stack([np.full_like(t, top), big_r * t], axis=1),  # the top face
        [[top, 0.0]],
    ])  # fmt: skip
    # The nearest boundary point by a k-d tree: the same nearest of the 4001 as comparing every
    # pair (exact nearest-neighbour search), without the (N, 4001) table.
    gap = cKDTree(boundary).query(np.stack([h, rho], axis=1), k=1)[0]
    with np.errstate(invalid="ignore"):
        inside = (h >= 0) & (h <= top) & (rho <= np.nan_to_num(cutter.profile_radius(h), nan=-1))
    return np.where(inside, 0.0, gap)


@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
def test_clearance_is_a_lower_bound_on_the_distance(cutter: Cutter) -> None:
    """Seeded random needle segments near a cutter: wherever the screen's clearance b is
    positive, every point of the segment (sampled every 2e-3 mm) is at least b from the
    cutter, less the brute force's own sampling error; and the screen passes on every needle
    the exact entry says meets the segment. It also screens out a good share."""
    from machine_sim.evaluate._cut_ray import _clearance

    rng = np.random.default_rng(7)
    count, lo = 400, -1.0
    big_r, r, top = cutter.kernel_args()
    axis = np.array([0.2, -0.1, 1.0])
    axis /= np.linalg.norm(axis)
    base = rng.uniform(-1.3, 1.3, (count, 3)) * [big_r, big_r, 2.5] + [0.0, 0.0, 1.5]
    normal = rng.normal(size=(count, 3)) + np.array([0.0, 0.0, -1.5])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    hi = rng.uniform(-0.5, 1.0, count)
    bound = np.array([
        _clearance(*base[k], *normal[k], *axis, big_r, r, top, lo, hi[k]) for k in range(count)
    ])  # fmt: skip
    entry = np.array([
        entry_heights(Needles(base[k:k + 1], normal[k:k + 1], [1.0], hi[k] + 2.0, -lo),
                      np.zeros(3), axis, cutter)[0]
        for k in range(count)
    ])  # fmt: skip
    meets = entry < hi
    assert meets.sum() > 20 and np.all(bound[meets] <= 0.0)
    clear = bound > 0.0
    assert clear.sum() > count // 4
    s = np.linspace(0.0, 1.0, 801)
    sampling = 2.0 * top / 999  # the brute force's boundary step, generously
    for k in np.flatnonzero(clear):
        p = base[k] + (lo + s[:, None] * (hi[k] - lo)) * normal[k]
        h = p @ axis
        rho = np.linalg.norm(p - h[:, None] * axis, axis=1)
        assert profile_distance(h, rho, cutter).min() >= bound[k] - sampling


@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
def test_support_below_is_the_cutter_s_reach(cutter: Cutter) -> None:
    """The cells' separating planes rest on `_support_below`, the cutter's support function:
    for 300 seeded directions m and a tilted axis it is the largest -m·(y - tip) over the
    cutter's boundary (its profile sampled every ~1e-3 mm and 720 azimuths): never below a
    sample, and above the best one by at most the sampling's second-order error."""
    from machine_sim.evaluate._cut_ray import _support_below

    rng = np.random.default_rng(5)
    big_r, r, top = cutter.kernel_args()
    c = big_r - r
    axis = np.array([0.3, -0.2, 1.0])
    axis /= np.linalg.norm(axis)
    side = np.cross(axis, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    other = np.cross(axis, side)
    arc = np.linspace(-math.pi / 2, 0.0, 4000)
    t = np.linspace(0.0, 1.0, 4000)
    profile = np.concatenate([
        np.stack([np.zeros_like(t), c * t], axis=1),  # the bottom
        np.stack([r + r * np.sin(arc), c + r * np.cos(arc)], axis=1),  # the corner
        np.stack([r + (top - r) * t, np.full_like(t, big_r)], axis=1),  # the flank
        np.stack([np.full_like(t, top), big_r * t], axis=1),  # the top face
    ])  # fmt: skip
    phi = np.linspace(0.0, 2.0 * math.pi, 720, endpoint=False)
    directions = rng.normal(size=(300, 3))
    for m in directions / np.linalg.norm(directions, axis=1, keepdims=True):
        mh, m_side, m_other = m @ axis, m @ side, m @ other  # y - tip = h a + rho (cos, sin)
        # The best sample over (profile point i, azimuth k) of -mh h_i - rho_i w_k: with
        # rho_i >= 0 each rounded step is monotone in w_k, so the azimuth of the least w_k
        # gives each profile point's best, bit for bit (no 16 000 x 720 table a direction).
        w_least = np.min(m_side * np.cos(phi) + m_other * np.sin(phi))
        assert profile[:, 1].min() >= 0.0
        best = np.max(-mh * profile[:, 0] - profile[:, 1] * w_least)
        support = _support_below(*m, *axis, big_r, r, top)
        assert support >= best - 1e-12
        assert support <= best + big_r * (2.0 * math.pi / 720) ** 2 + top * 1e-6


@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
def test_screened_sweep_is_the_unscreened_one_bit_for_bit(cutter: Cutter) -> None:
    """A seeded wandering path with a turning axis over a convex cylinder: the screened
    sweep (sleeping needles, `_clearance`) leaves the heights of ray-testing every needle
    near every instance, bit for bit, with far fewer ray tests."""
    rng = np.random.default_rng(11)
    needles = needles_on_patch(cylinder(20.0, 10.0, convex=True), 0.1, 0.5, 1.0)
    count = 400
    angle = math.pi / 2 + np.cumsum(rng.normal(scale=0.004, size=count))
    x = 2.0 + np.cumsum(np.abs(rng.normal(scale=0.03, size=count)))
    radial = np.stack([np.zeros(count), np.cos(angle), np.sin(angle)], axis=1)
    axis = radial + rng.normal(scale=0.05, size=(count, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    dip = 0.05 * np.sin(np.linspace(0.0, 6.0, count))  # into the surface and out of it
    tip = radial * (20.0 - dip)[:, None] + np.stack([x, 0 * x, 0 * x], axis=1)
    screened = sweep_needles(needles, tip, axis, cutter, 0.1)
    every = sweep_needles(needles, tip, axis, cutter, 0.1, screen=False)
    np.testing.assert_array_equal(screened.height_mm, every.height_mm)
    assert np.sum(every.height_mm < 0.5) > 500
    assert screened.ray_tests * 3 < every.ray_tests and every.screened == 0


@pytest.mark.parametrize("cutter", CUTTERS, ids=lambda c: c.label)
def test_parallel_sweep_is_the_serial_one_bit_for_bit(cutter: Cutter) -> None:
    """The needles swept in 2, 3 and 7 partitions at once (`sweep_needles` ``threads``: the
    index's column stripes dealt out in turn) leave the serial sweep's heights bit for bit,
    and the same ray tests and screens: each needle's and each cell's bookkeeping is its
    own. The same seeded wandering path as above, over a plane this time, with a dip that
    gouges, so that heights below the surface are compared too."""
    rng = np.random.default_rng(23)
    needles = needles_on_patch(plane(0.0, 24.0, 0.0, 12.0), 0.1, 0.5, 1.0)
    count = 600
    x = 2.0 + np.cumsum(np.abs(rng.normal(scale=0.035, size=count)))
    y = 6.0 + np.cumsum(rng.normal(scale=0.03, size=count))
    axis = UP + rng.normal(scale=0.05, size=(count, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    dip = 0.05 * np.sin(np.linspace(0.0, 9.0, count))  # into the plane and out of it
    tip = np.stack([x, y, -dip], axis=1)
    serial = sweep_needles(needles, tip, axis, cutter, 0.1, threads=1)
    assert np.sum(serial.height_mm < 0.0) > 100 and np.sum(serial.height_mm < 0.5) > 2000
    for threads in (2, 3, 7):
        parallel = sweep_needles(needles, tip, axis, cutter, 0.1, threads=threads)
        np.testing.assert_array_equal(parallel.height_mm, serial.height_mm)
        assert parallel[1:] == serial[1:]
    with pytest.raises(SurfaceError, match="threads = 0"):
        sweep_needles(needles, tip, axis, cutter, 0.1, threads=0)


def test_needle_normals_are_the_patch_normals_bit_for_bit() -> None:
    """`needles_on_patch` takes the unit normals from the derivatives it already has: they
    are `BezierPatch.normal`'s, bit for bit, on a rational patch (the convex cylinder)."""
    patch = cylinder(20.0, 6.0, convex=True)
    needles = needles_on_patch(patch, 0.2, 0.5, 0.5)
    assert needles.uv is not None
    np.testing.assert_array_equal(needles.normal, patch.normal(needles.uv[:, 0], needles.uv[:, 1]))


def test_standing_still_is_one_instance() -> None:
    """A pass that stops for 500 servo samples (the same pose, then creeping by 1e-5 mm a
    sample) places the stop's instances once, the stop's creep within the height
    tolerance; the heights are those of the pass without the stop to that tolerance."""
    needles = needles_on_patch(plane(0.0, 10.0, 0.0, 4.0), 0.1, 0.5, 0.5)
    cutter = Cutter.of("bull", 4.0, 1.0)
    moving = line(np.array([1.0, 2.0, -0.05]), np.array([9.0, 2.0, -0.05]), 161)  # 0.05 mm
    stop = np.repeat(moving[80:81], 500, axis=0) + np.arange(500)[:, None] * [1e-5, 0, 0]
    after = moving[81:] + np.array([5e-3, 0.0, 0.0])
    with_stop = np.concatenate([moving[:80], stop, after])
    without = np.concatenate([moving[:80], stop[[0, -1]], after])
    a = sweep_needles(needles, with_stop, np.tile(UP, (len(with_stop), 1)), cutter, 0.1)
    b = sweep_needles(needles, without, np.tile(UP, (len(without), 1)), cutter, 0.1)
    # the creep of 5e-3 mm over the stop is placed once a height tolerance (1e-3 mm)
    assert a.instances <= b.instances + 5e-3 / HEIGHT_TOL_MM + 1
    np.testing.assert_allclose(a.height_mm, b.height_mm, rtol=0.0, atol=HEIGHT_TOL_MM)
    assert np.sum(a.height_mm < 0.5) > 1000
