"""The contour kernel as it was before runs of one foot were tried once (this repository's
own earlier `machine_sim.evaluate.contour_kernel`, commit dec9a13), kept here only to hold the
kernel to it: every segment of a block whose sphere may win is tried, a run of repeated points
segment by segment (quadratic in a run's length when the window holds the run).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# The block spheres, the tie rule and the segment's foot are the kernel's own: what is held to
# the old search is the search.
from machine_sim.evaluate.contour_kernel import (
    _TIE_MM,
    BLOCK,
    _better,
    _distance,
    _segment,
    block_spheres,
)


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
