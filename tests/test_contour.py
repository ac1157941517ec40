"""The contour error: the nearest point of the path polyline within a window of arc length.

Checked against a brute-force nearest point over every segment, written here in numpy, on
seeded paths that do not come back over themselves (crawls and dwells included); and, on paths
that do (a full circle and more, a zig-zag over one line), for the window's effect.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_contour_kernel

from machine_sim.errors import ScenarioError
from machine_sim.evaluate import contour_kernel
from machine_sim.evaluate.contour_kernel import run_ends, windowed_nearest
from machine_sim.evaluate.metrics import CONTOUR_WINDOW_MM, contour_error


def _brute_force(points: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to every segment of ``poly``, the smallest, and the arc length at its foot."""
    seg = np.diff(poly, axis=0)  # (M-1, 3)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(seg, axis=1))]
    rel = points[:, None, :] - poly[None, :-1, :]  # (N, M-1, 3)
    length2 = np.einsum("ij,ij->i", seg, seg)
    safe = np.where(length2 > 0.0, length2, 1.0)
    u = np.clip(np.einsum("nij,ij->ni", rel, seg) / safe, 0.0, 1.0) * (length2 > 0.0)
    d = np.linalg.norm(rel - u[..., None] * seg, axis=2)
    k = d.argmin(axis=1)
    rows = np.arange(len(points))
    return d[rows, k], arc[k] + u[rows, k] * (arc[k + 1] - arc[k])


def _random_path(rng: np.random.Generator, n: int) -> np.ndarray:
    """A seeded path that never comes back over itself: monotone in x at a feed that varies
    from a crawl (samples under 1 µm apart) to 0.1 mm a sample, with a dwell (exact repeats
    of one sample), wandering in y and z as functions of x."""
    step = rng.uniform(1e-4, 0.1, n) * (rng.uniform(size=n) > 0.05)
    step[n // 3 : n // 3 + 40] = 0.0  # a dwell: forty repeats of one sample
    step[n // 2 : n // 2 + 200] *= 1e-3  # a crawl at the start of a move
    x = np.cumsum(step)
    y = 2.0 * np.sin(x / 7.0) + 0.3 * np.sin(x * rng.uniform(0.5, 2.0) + rng.uniform(0, 6))
    z = 0.5 * np.cos(x / 3.0)
    return np.stack((x, y, z), axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_contour_error_is_the_brute_force_nearest_point(seed: int) -> None:
    """On seeded paths that do not come back over themselves, with points offset by up to
    50 µm and lagging by up to 0.3 mm along the path, distance and foot equal the brute-force
    nearest point over the whole polyline to 1e-9 mm."""
    rng = np.random.default_rng(seed)
    path = _random_path(rng, 1500)
    lag = rng.integers(0, 6, len(path))
    points = path[np.maximum(np.arange(len(path)) - lag, 0)]
    points = points + rng.normal(scale=2e-2, size=points.shape)
    dist, foot = contour_error(points, path)
    want_d, want_s = _brute_force(points, path)
    np.testing.assert_allclose(dist, want_d, rtol=0, atol=1e-9)
    # The foot is unique but where the distance ties (a dwell): there it may differ.
    unique = np.abs(dist - want_d) < 1e-12
    np.testing.assert_allclose(foot[unique], want_s[unique], rtol=0, atol=1e-6)


def test_groups_and_untimed_points_search_their_whole_group() -> None:
    """Per group, and for points on no timeline of the path (N != M), the brute force too."""
    rng = np.random.default_rng(7)
    path = _random_path(rng, 900)
    groups = np.repeat([0, 1, 2], 300)
    points = path + rng.normal(scale=1e-2, size=path.shape)
    dist, foot = contour_error(points, path, groups)
    for g in range(3):
        sel = groups == g
        want_d, want_s = _brute_force(points[sel], path[sel])
        np.testing.assert_allclose(dist[sel], want_d, rtol=0, atol=1e-9)
        np.testing.assert_allclose(foot[sel], want_s, rtol=0, atol=1e-6)
    few = points[::7]
    dist, _ = contour_error(few, path)
    np.testing.assert_allclose(dist, _brute_force(few, path)[0], rtol=0, atol=1e-9)


def test_a_full_circle_is_never_matched_a_lap_off() -> None:
    """A circle of 50 mm radius run one and a quarter laps, the points lagging 0.2 mm and off
    the circle by 3 µm radially: every foot is 0.2 mm behind the point's own sample, not a lap
    (314 mm) away, and the distance is the radial 3 µm (the chord error of 0.05 mm samples,
    6 nm, aside)."""
    r, lap = 50.0, 2.0 * np.pi * 50.0
    s = np.arange(0.0, 1.25 * lap, 0.05)
    path = np.stack((r * np.cos(s / r), r * np.sin(s / r), np.zeros_like(s)), axis=1)
    lagged = s - 0.2
    points = np.stack(
        ((r + 3e-3) * np.cos(lagged / r), (r + 3e-3) * np.sin(lagged / r), np.zeros_like(s)),
        axis=1,
    )
    dist, foot = contour_error(points, path)
    np.testing.assert_allclose(dist[4:], 3e-3, rtol=0, atol=1e-5)
    np.testing.assert_allclose(foot[4:], lagged[4:], rtol=0, atol=1e-4)  # from 0.2 mm on
    # The first four points lag behind the path's start: their foot is the start, where the
    # whole polyline's nearest point would be a lap on, 3 µm away.
    np.testing.assert_array_equal(foot[:4], 0.0)
    np.testing.assert_allclose(dist[:4], np.linalg.norm(points[:4] - path[0], axis=1), atol=1e-12)
    assert np.all(dist[:4] > 0.05)


def test_a_zig_zag_over_one_line_matches_its_own_leg() -> None:
    """A zig-zag of 100 mm legs 0.2 mm apart, the points 0.15 mm off their leg towards the
    next: in mid-leg the next leg (0.05 mm away, but 100 mm along the path) lies outside the
    window and the contour error is 0.15 mm; the whole polyline's nearest point would be
    0.05 mm. Within a window of the turn, where the next leg is near along the path too, the
    nearest point is the next leg's."""
    leg = np.arange(0.0, 100.0 + 1e-9, 0.05)
    xs = np.concatenate([leg if k % 2 == 0 else leg[::-1] for k in range(4)])
    ys = np.repeat(0.2 * np.arange(4), len(leg))
    path = np.stack((xs, ys, np.zeros_like(xs)), axis=1)
    points = path + np.array([0.0, 0.15, 0.0])
    dist, _ = contour_error(points, path)
    x_leg = np.tile(leg, 4)
    middle = (x_leg > CONTOUR_WINDOW_MM) & (x_leg < 100.0 - CONTOUR_WINDOW_MM)
    assert middle.sum() > 4000
    np.testing.assert_allclose(dist[middle], 0.15, rtol=0, atol=1e-12)
    below_a_leg = middle & (np.arange(len(path)) < 3 * len(leg))  # legs 0-2 have one above
    assert np.allclose(_brute_force(points[below_a_leg][::50], path)[0], 0.05, atol=1e-12)
    # At the turn between legs 0 and 1 the next leg is within the window: 0.05 mm.
    turn = len(leg) - 1
    np.testing.assert_allclose(dist[turn - 5 : turn], 0.05, rtol=0, atol=1e-12)


def test_a_window_that_is_not_a_length_is_refused() -> None:
    path = np.zeros((3, 3))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ScenarioError, match="window_mm"):
            contour_error(path, path, window_mm=bad)


def _path_with_runs(rng: np.random.Generator, n: int) -> np.ndarray:
    """A seeded path of ``n`` samples made of dwells (1 to 300 samples, over block edges, at
    both ends) joined by moves of 0.1 µm to 0.2 mm: exact repeats of one sample, or samples
    jittered by up to 1e-13 mm about it (as the R-test's reference, all within `_TIE_MM` of
    each other), coming back to an earlier dwell's point exactly (the same foot at another
    arc length) and to within 1e-13 mm of it (a tie that is no repeat)."""
    samples: list[np.ndarray] = []
    point = np.zeros(3)
    visited = [point]
    while len(samples) < n:
        kind = rng.uniform()
        if kind < 0.15:
            point = visited[rng.integers(len(visited))].copy()  # back to a dwell's point
        elif kind < 0.25:
            point = visited[rng.integers(len(visited))] + rng.choice([-1e-13, 1e-13], 3)
        else:
            point = point + rng.normal(size=3) * rng.choice([1e-7, 1e-4, 0.05, 0.2])
            visited.append(point)
        repeats = int(rng.choice([1, 2, 5, 31, 33, 64, 300]))
        jitter = rng.uniform(-1e-13, 1e-13, (repeats, 3)) * (rng.uniform() < 0.4)
        samples.extend(point + jitter)
    return np.array(samples[:n])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dwells_give_the_foot_of_the_search_over_every_segment(seed: int) -> None:
    """The kernel tries a run of repeated points once (`contour_kernel.run_ends`) and skips a
    block that holds only ties off the window's centre: on seeded paths of dwells, with
    points on the path's samples (distances that tie at 0), off them by up to 50 µm and
    lagging, in windows of arc length as `contour_error` sets them and over the whole path,
    distance and foot equal those of the search trying every segment of a block its sphere
    does not rule out (tests/reference_contour_kernel.py) bit for bit."""
    rng = np.random.default_rng(seed)
    path = _path_with_runs(rng, 6000)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    index = np.arange(len(path))
    lag = rng.integers(0, 40, len(path))
    points = path[np.maximum(index - lag, 0)]
    off = rng.uniform(size=len(path)) < 0.7
    points[off] += rng.normal(scale=2e-2, size=(int(off.sum()), 3))
    assert (run_ends(path, arc) > index[:-1]).sum() > 1000  # exact repeats
    assert (
        (np.linalg.norm(np.diff(path, axis=0), axis=1) < 1e-12)
        & (run_ends(path, arc) == index[:-1])
    ).sum() > 1000  # jitter
    for window_mm in (CONTOUR_WINDOW_MM, 0.3, np.inf):
        lo, hi = arc - window_mm, arc + window_mm
        got = windowed_nearest(points, path, arc, lo, hi, index)
        want = reference_contour_kernel.windowed_nearest(points, path, arc, lo, hi, index)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def test_the_r_test_contour_errors_are_those_of_the_search_over_every_segment(
    r_test_run, monkeypatch
) -> None:
    """On the R-test's tips (the commanded tip at rest for 24 003 of 25 022 steps, exactly;
    the reference's within 1e-13 mm: windows that hold the whole dwell), the three contour
    errors of the error split (reference against command, simulated against reference and
    against command) and their feet equal those of the search trying every segment, bit for
    bit, on every point moving and every 7th point at rest (the old search is quadratic
    there)."""
    run = r_test_run
    tips = {k: getattr(run, f"tool_{k}").tip_mm for k in ("cmd", "ref", "sim")}
    steps = np.linalg.norm(np.diff(tips["cmd"], axis=0), axis=1)
    assert (steps == 0.0).sum() == 24_003
    at_rest = np.r_[steps == 0.0, True]
    only = ~at_rest | (np.arange(len(at_rest)) % 7 == 0)
    pairs = (("ref", "cmd"), ("sim", "ref"), ("sim", "cmd"))

    def measured() -> list[tuple[np.ndarray, np.ndarray]]:
        return [contour_error(tips[a], tips[b], run.pass_index, only=only) for a, b in pairs]

    got = measured()
    monkeypatch.setattr(
        contour_kernel, "windowed_nearest", reference_contour_kernel.windowed_nearest
    )
    for (dist, foot), (want_dist, want_foot) in zip(got, measured(), strict=True):
        assert np.isfinite(dist[only]).all()
        np.testing.assert_array_equal(dist, want_dist)
        np.testing.assert_array_equal(foot, want_foot)
