"""The nearest point of a polyline within a window of arc length, compiled (numba).

For each point x the search covers the segments of the polyline whose arc-length span meets
``[lo, hi]`` (the window, one per point) and returns the distance to the nearest point of
those segments and the arc length there. The segments come in blocks of `BLOCK`, each bounded
by a sphere (its vertices' mean and their largest distance from it); a block whose sphere is
farther than the best distance found so far cannot hold a nearer point and is skipped. The
search starts from the segments at a guess index (the point's nearest sample), so the best
distance is small from the start and most blocks are skipped. The answer is that of trying
every segment in the window: only blocks that cannot win are skipped.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["BLOCK", "block_spheres", "windowed_nearest"]

BLOCK = 32
# Two feet whose distances differ by less than this (mm) are equally near: the one nearer the
# window's centre in arc length wins, so that the foot of a point over a dwell (samples a few
# nm apart) does not jump along it on rounding.
_TIE_MM = 1e-12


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
    window: tuple[float, float, int],
) -> tuple[float, float]:
    """Distance and foot arc length of ``x`` over the segments meeting ``window`` (lo, hi,
    guess)."""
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
    for b in range(first // BLOCK, last // BLOCK + 1):
        if _distance(x, centre[b]) - radius[b] > best + _TIE_MM:
            continue
        for j in range(max(b * BLOCK, first), min((b + 1) * BLOCK, last + 1)):
            d, s = _segment(x, poly, arc, j)
            if _better(d, s, best, foot, mid):
                best, foot = min(d, best), s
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
    n = pts.shape[0]
    dist = np.empty(n)
    foot = np.empty(n)
    for i in range(n):
        dist[i], foot[i] = _nearest_one(pts[i], poly, arc, spheres, (lo[i], hi[i], int(guess[i])))
    return dist, foot
