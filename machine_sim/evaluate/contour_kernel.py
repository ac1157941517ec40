"""The nearest point of a polyline within a window of arc length, compiled (numba).

For each point x the search covers the segments of the polyline whose arc-length span meets
``[lo, hi]`` (the window, one per point) and returns the distance to the nearest point of
those segments and the arc length there. The segments come in blocks of `BLOCK`, each bounded
by a sphere (its vertices' mean and their largest distance from it); a block whose sphere is
farther than the best distance found so far cannot hold a nearer point and is skipped. The
search starts from the segments at a guess index (the point's nearest sample), so the best
distance is small from the start and most blocks are skipped. The answer is that of trying
every segment in the window: only blocks that cannot win are skipped.

A run of segments of zero length at one point (a dwell, or the tool tip held while the axes
move: the R-test's 24 003 of 25 022 commanded steps) offers one foot, its start point, at one
arc length: trying it once is trying them all (the same distance and arc length again can
replace neither, by `_better`), so the search tries a run's first segment in the window and
goes on after the run (`run_ends`). A point held still but for rounding (the R-test's
reference tip, its samples within 1e-13 mm of each other: every foot as near as the best, to
`_TIE_MM`) is skipped by a second test on a block: no segment nearer by `_TIE_MM` and no foot's
arc length nearer the window's centre than the best's (`_only_ties_off_centre`), so none can
replace it. The answer is the same, bit for bit (tests/test_contour.py holds it to the search
trying every segment); the R-test's run takes 1.0 s of CPU where it took 16 s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["BLOCK", "block_spheres", "run_ends", "windowed_nearest"]

BLOCK = 32
# Two feet whose distances differ by less than this (mm) are equally near: the one nearer the
# window's centre in arc length wins, so that the foot of a point over a dwell (samples a few
# nm apart) does not jump along it on rounding.
_TIE_MM = 1e-12
# A bound on the rounding of a distance computed by `_segment` or from a block's sphere (mm),
# beside its part relative to the lengths computed with (1e-12 of them).
_DISTANCE_ROUNDING_MM = 1e-13


@njit(cache=True, nogil=True)
def block_spheres(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(B, 3)`` and radii ``(B,)`` of the blocks of `BLOCK` segments of ``poly``
    ``(M, 3)``: block b holds segments ``b BLOCK ... (b + 1) BLOCK - 1`` and their vertices."""
    n_seg = poly.shape[0] - 1
    n_blocks = (n_seg + BLOCK - 1) // BLOCK
    centre = np.zeros((n_blocks, 3))
    radius = np.zeros(n_blocks)
    for b in range(n_blocks):
        first, last = b * BLOCK, min((b + 1) * BLOCK, n_seg)  # vertices first ... last
        for j in range(first, last + 1):
            for c in range(3):
                centre[b, c] += poly[j, c]
        for c in range(3):
            centre[b, c] /= last + 1 - first
        for j in range(first, last + 1):
            radius[b] = max(radius[b], _distance(poly[j], centre[b]))
    return centre, radius


@njit(cache=True, nogil=True)
def run_ends(poly: np.ndarray, arc: np.ndarray) -> np.ndarray:
    """For each segment j of ``poly`` ``(M, 3)``: the last segment k >= j such that segments
    j ... k all offer the same foot for any point (each of zero length, ``poly[j] == ... ==
    poly[k + 1]``, at one arc length ``arc[j] == ... == arc[k]``); j itself where segment j is
    not of zero length or the next one offers another foot."""
    n_seg = poly.shape[0] - 1
    end = np.arange(n_seg)
    for j in range(n_seg - 2, -1, -1):
        same = arc[j + 1] == arc[j]
        for c in range(3):
            same = same and poly[j, c] == poly[j + 1, c] and poly[j + 1, c] == poly[j + 2, c]
        if same:
            end[j] = end[j + 1]
    return end


@njit(cache=True, nogil=True)
def _distance(a: np.ndarray, b: np.ndarray) -> float:
    return math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


@njit(cache=True, nogil=True)
def _better(d: float, s: float, best: float, foot: float, mid: float) -> bool:
    """Whether a foot at distance ``d``, arc ``s`` replaces the best so far: nearer, or as
    near (`_TIE_MM`) and nearer the window's centre ``mid``."""
    if d < best - _TIE_MM:
        return True
    return d <= best + _TIE_MM and abs(s - mid) < abs(foot - mid)


@njit(cache=True, nogil=True)
def _only_ties_off_centre(
    sphere: tuple[float, float], state: tuple[float, float, float], arc_span: tuple[float, float]
) -> bool:
    """Whether no segment of a block can replace the best so far (`_better`): none nearer by
    `_TIE_MM` (its sphere's nearest point, ``sphere[0]``, less the rounding of a distance,
    no nearer than that), and none as near and nearer the window's centre (its feet's arc
    lengths, within ``arc_span`` and a rounding above it, no nearer ``mid`` than ``foot``).
    The blocks of a point held still (the R-test's reference: samples within 1e-13 mm, all
    as near as each other) fail the sphere's test but pass this one."""
    near, radius = sphere
    best, foot, mid = state
    # A distance's rounding: a few ulps of the lengths it is computed from (the point's
    # offset from a vertex or the centre, a segment's length at most twice the radius).
    if near - (_DISTANCE_ROUNDING_MM + 1e-12 * (abs(near) + 2.0 * radius)) < best - _TIE_MM:
        return False
    off = abs(foot - mid)
    s_lo, s_hi = arc_span
    # A foot's arc length is at least its segment's start's, and at most its end's and a
    # rounding (the end's ulp, below 1e-15 of it): arc lengths off the centre by at least
    # `off` on either side.
    s_up = s_hi + 1e-15 * abs(s_hi)
    return off == 0.0 or s_lo - mid >= off or mid - s_up >= off


@njit(cache=True, nogil=True)
def _segment(x: np.ndarray, poly: np.ndarray, arc: np.ndarray, j: int) -> tuple[float, float]:
    """Distance from ``x`` to segment j and the arc length at its foot (the clipped
    projection; a segment of zero length is its start point)."""
    d0 = poly[j + 1, 0] - poly[j, 0]
    d1 = poly[j + 1, 1] - poly[j, 1]
    d2 = poly[j + 1, 2] - poly[j, 2]
    r0, r1, r2 = x[0] - poly[j, 0], x[1] - poly[j, 1], x[2] - poly[j, 2]
    length2 = d0 * d0 + d1 * d1 + d2 * d2
    u = 0.0
    if length2 > 0.0:
        u = min(max((r0 * d0 + r1 * d1 + r2 * d2) / length2, 0.0), 1.0)
    e0, e1, e2 = r0 - u * d0, r1 - u * d1, r2 - u * d2
    return math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), arc[j] + u * (arc[j + 1] - arc[j])


@njit(cache=True, nogil=True)
def _nearest_one(
    x: np.ndarray,
    poly: np.ndarray,
    arc: np.ndarray,
    spheres: tuple[np.ndarray, np.ndarray],
    run_end: np.ndarray,
    window: tuple[float, float, int],
) -> tuple[float, float]:
    """Distance and foot arc length of ``x`` over the segments meeting ``window`` (lo, hi,
    guess); ``run_end``: `run_ends` of the polyline."""
    lo, hi, guess = window
    centre, radius = spheres
    n_seg = poly.shape[0] - 1
    mid = 0.5 * (lo + hi)
    first = max(int(np.searchsorted(arc, lo, side="left")) - 1, 0)
    last = min(int(np.searchsorted(arc, hi, side="right")) - 1, n_seg - 1)
    best, foot = np.inf, 0.0
    for j in (guess - 1, guess):  # the two segments at the guess: a small best to start
        if first <= j <= last:
            d, s = _segment(x, poly, arc, j)
            if _better(d, s, best, foot, mid):
                best, foot = min(d, best), s
    # The blocks in order, as a loop over the segments: j, the next segment to try, moves on
    # to the next block where a block's sphere cannot win, and past the rest of a run of one
    # foot once its first segment is tried (the rest, and the blocks they fill, would change
    # neither `best` nor `foot`); the block it lands in is tested on entry, as before.
    j, tested = first, -1
    while j <= last:
        b = j // BLOCK
        block_end = min((b + 1) * BLOCK, last + 1)
        if b != tested:
            tested = b
            near = _distance(x, centre[b]) - radius[b]
            arc_span = (arc[b * BLOCK], arc[min((b + 1) * BLOCK, n_seg)])
            if near > best + _TIE_MM or _only_ties_off_centre(
                (near, radius[b]), (best, foot, mid), arc_span
            ):
                j = block_end
                continue
        d, s = _segment(x, poly, arc, j)
        if _better(d, s, best, foot, mid):
            best, foot = min(d, best), s
        j = run_end[j] + 1
    return best, foot


@njit(cache=True, nogil=True)
def windowed_nearest(
    pts: np.ndarray,
    poly: np.ndarray,
    arc: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    guess: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """For each point of ``pts`` ``(N, 3)``: the distance to the nearest point of ``poly``
    ``(M >= 2, 3)`` (arc lengths ``arc`` (M,)) on the segments meeting ``[lo_i, hi_i]``, and
    the arc length of that foot. ``guess`` (N,): a sample index to start from."""
    spheres = block_spheres(poly)
    run_end = run_ends(poly, arc)
    n = pts.shape[0]
    dist = np.empty(n)
    foot = np.empty(n)
    for i in range(n):
        dist[i], foot[i] = _nearest_one(
            pts[i], poly, arc, spheres, run_end, (lo[i], hi[i], int(guess[i]))
        )
    return dist, foot
