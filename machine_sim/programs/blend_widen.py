"""Blends wider than half a move (modes tcp and axis): a corner's blend spread over its
neighbours.

Why. On a CAM program of short moves (a finishing raster of 0.2-1 mm moves along a curved
part, the tool axis turning move by move) nearly every corner turns by less than its
tolerance allows, so mode_blend's search stops at λ = ½: each move is half in one blend and
half in the next, and each corner's change of direction and of the rotary axes' rates is
made within one move. The path's acceleration is then concentrated at the corners and its
jerk, for a change δ of a rate per unit σ over a span 2λ, grows as δ / λ² (× σ̇³): on the
raster, C's jerk at the feed is several times its limit, and the planner slows the tip to a
half or less of F where the axes use a tenth of their acceleration. Real controllers smooth
such programs over several moves (LinuxCNC's G64 P with naive CAM, Fanuc's AI contour
control, Siemens' COMPCAD, Heidenhain's TOLERANCE cycle); here each such corner's span may
grow to `WIDE_HALF_WIDTH_MAX` moves, and the spans overlap (`blend_sum`: the blended path is
the polyline plus each corner's smooth ramp, C² whatever the overlap).

Which corners widen: blended in the tcp or q chart at λ = ½ (the cap, not a tolerance,
stopped them); the vector chart's base is each corner's own tool axis, so its ramps do not
add. A span may overlap only blends of the same chart and the same tolerance P; it never
reaches past the pass's ends, a corner that keeps its stop, or into a blend it may not
overlap (their λ are kept, and λ_i + λ_j ≤ |i − j| for such a pair).

The tolerances, measured on the summed path on a grid over each overlapping span (a corner
whose span meets no other keeps mode_blend's measure):

* the tip's nearest approach to the programmed corner ≤ P (mode_blend's G64 P), on the grid
  within half a move of it (an upper bound on the nearest, as mode_blend's search);
* the tip's distance to the programmed path (the moves within reach: the polyline in mode
  tcp, `REFERENCE_CHORDS` chords a move in mode axis, where the tip follows the axes' lines)
  ≤ `TIP_MARGIN` P at every grid point (the margin for what falls between them);
* the tool axis within the angle of the unblended path's at the same σ (`AXIS_MARGIN` of it,
  as mode_blend).

A corner over any of them narrows, with every wider span that overlaps its own, by
`_SHRINK`, never below its λ of mode_blend's search, until none is over; a corner whose span
then meets no other is back to mode_blend's blend, which its search accepted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from machine_sim.programs.blend_sum import chart_sum
from machine_sim.programs.chord import segment_distance

__all__ = ["REFERENCE_CHORDS", "TIP_MARGIN", "WIDE_HALF_WIDTH_MAX", "Chart", "widen"]

WIDE_HALF_WIDTH_MAX = 1.5
"""The widest blend, in moves either side of its corner: a rate's change is spread over three
moves, its jerk a ninth of that at λ = ½."""
TIP_MARGIN = 0.98
_SHRINK = 0.7
_GRID = 33  # points on a span, its ends excluded (as mode_blend's search, `W_SAMPLES`)
# Corners measured at a time: ~10 kB of temporaries a corner, so a block bounds them (40 MB)
# whatever the program's length; each corner's measure is its own.
_BLOCK = 4096
_NEAR = 0.5  # the corner's nearest approach is looked for within this of it (moves)
_FINE = 17  # points between the nearest grid point's neighbours
_ROUNDS = 40
_PAIR_REACH = int(np.ceil(2.0 * WIDE_HALF_WIDTH_MAX))  # corners this far apart never meet

Pose = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""Tip and tool axis ``(…, 3)`` of chart coordinates ``(…, 6)``."""
REFERENCE_CHORDS = 16  # chords a move of the tip path where it is not straight in the chart (axis)


@njit(cache=True, nogil=True)
def polyline_gap(tip: np.ndarray, line: np.ndarray) -> np.ndarray:
    """For each corner's points ``tip`` (n, G, 3), the largest of their distances to its
    polyline ``line`` (n, L, 3) (each point's nearest segment): `chord.segment_distance` fused."""
    n, g, segments = tip.shape[0], tip.shape[1], line.shape[1] - 1
    out = np.zeros(n)
    for c in range(n):
        for i in range(g):
            best = np.inf
            for j in range(segments):
                dd, tt = 0.0, 0.0
                for e in range(3):
                    de = line[c, j + 1, e] - line[c, j, e]
                    dd += de * de
                    tt += (tip[c, i, e] - line[c, j, e]) * de
                t = min(max(tt / max(dd, 1e-300), 0.0), 1.0)
                r2 = 0.0
                for e in range(3):
                    r = tip[c, i, e] - (line[c, j, e] + t * (line[c, j + 1, e] - line[c, j, e]))
                    r2 += r * r
                best = min(best, r2)
            out[c] = max(out[c], np.sqrt(best))
    return out


def _caps(lam: np.ndarray, wide: np.ndarray, compatible: Callable[[int], np.ndarray]) -> np.ndarray:
    """The widest λ each corner ``wide`` may take (module docstring), the others' ``lam``."""
    n = len(lam)
    point = np.arange(1, n + 1)
    cap = np.where(wide, np.minimum(WIDE_HALF_WIDTH_MAX, np.minimum(point, n + 1 - point)), lam)
    for d in range(1, _PAIR_REACH):
        i, j = np.arange(n - d), np.arange(d, n)
        apart = ~compatible(d)
        for me, other in ((i, j), (j, i)):
            # A pair that may not overlap: against a fixed λ, what it leaves; both wide, half.
            room = np.where(wide[other], 0.5 * d, d - lam[other])
            limit = np.where(apart & wide[me], room, np.inf)
            np.minimum.at(cap, me, limit)
    return np.maximum(cap, lam)


def _overlapping(lam: np.ndarray, compatible: Callable[[int], np.ndarray]) -> np.ndarray:
    """Which corners' spans meet another's."""
    hit = np.zeros(len(lam), dtype=bool)
    for d in range(1, _PAIR_REACH):
        meet = compatible(d) & (lam[:-d] + lam[d:] > d)
        hit[:-d] |= meet
        hit[d:] |= meet
    return hit


class Ramps(NamedTuple):
    """Every corner's blend as `blend_sum` sums them: λ ``(M − 1,)`` and the corners' ``x``,
    ``a``, ``b`` ``(M − 1, 6)`` in the chart."""

    half_width: np.ndarray
    x: np.ndarray
    a: np.ndarray
    b: np.ndarray

    def values(self, sigma: np.ndarray) -> np.ndarray:
        """Chart coordinates ``(N, 6)`` at move σ ``(N,)`` each inside a span."""
        rows, xs, _ = chart_sum(sigma, *self)
        assert len(rows) == len(sigma)  # every point is inside its own corner's span
        return xs


def _measured(
    corners: np.ndarray, ramps: Ramps, chart: Chart, pose: Pose
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`_measured_block` a block of `_BLOCK` corners at a time."""
    parts = [
        _measured_block(corners[i : i + _BLOCK], ramps, chart, pose)
        for i in range(0, len(corners), _BLOCK)
    ]
    near, gap, axis = (np.concatenate(v) for v in zip(*parts, strict=True))
    return near, gap, axis


def _measured_block(
    corners: np.ndarray, ramps: Ramps, chart: Chart, pose: Pose
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At ``corners`` (array indices): the tip's nearest approach to the corner (mm), its
    largest distance to the programmed polyline (mm) and the tool axis's largest angle from
    the unblended path's at the same σ (rad), on `_GRID` points of each span."""
    g = np.linspace(-1.0, 1.0, _GRID + 2)[1:-1]
    k = corners + 1
    s = ramps.half_width[corners, None] * g  # (n, G)
    sigma = (k[:, None] + s).ravel()
    tip, axis = pose(ramps.values(sigma).reshape(len(k), _GRID, 6))
    # The unblended path at the same σ: each point on its move's chord in the chart.
    n_moves = len(ramps.half_width) + 1
    axis_plain = pose(chart.unblended(sigma).reshape(len(k), _GRID, 6))[1]
    near = _nearest(k, s, tip, ramps, chart.tip_mm[k], pose)
    cos = np.clip(np.sum(axis * axis_plain, axis=-1), -1.0, 1.0)
    # The programmed path over the moves a span reaches (k − ⌈λ⌉ … k + ⌈λ⌉ − 1), as chords:
    # the points themselves in mode tcp (the tip is straight on each move), `REFERENCE_CHORDS`
    # chords a move where the tip follows the axes' straight lines (mode axis).
    reach = int(np.ceil(WIDE_HALF_WIDTH_MAX))
    per = chart.chords_a_move
    u = np.arange(2 * reach * per + 1) / per - reach  # σ − k
    at = np.clip(k[:, None] + u, 0.0, n_moves)
    line = (
        chart.tip_mm[np.rint(at).astype(np.int64)]
        if per == 1
        else pose(chart.unblended(at.ravel()).reshape(len(k), -1, 6))[0]
    )
    gap = polyline_gap(np.ascontiguousarray(tip), np.ascontiguousarray(line))
    return near, gap, np.arccos(cos).max(axis=1)


def _nearest(
    k: np.ndarray, s: np.ndarray, tip: np.ndarray, ramps: Ramps, corner_mm: np.ndarray, pose: Pose
) -> np.ndarray:
    """The tip's nearest approach (mm) to each corner ``corner_mm`` (n, 3) of points ``k``:
    the grid point ``s`` (n, G) within `_NEAR` nearest to it, then the chords of `_FINE`
    points between its grid neighbours (the span's curve is within its sagitta of them, under
    0.2 µm at the grid's spacing and a 0.02 mm radius)."""
    far = np.linalg.norm(tip - corner_mm[:, None], axis=-1)
    i = np.argmin(np.where(np.abs(s) <= _NEAR, far, np.inf), axis=1)
    rows = np.arange(len(k))
    lo = s[rows, np.maximum(i - 1, 0)]
    hi = s[rows, np.minimum(i + 1, s.shape[1] - 1)]
    u = np.linspace(0.0, 1.0, _FINE)
    fine = lo[:, None] + u * (hi - lo)[:, None]
    pts = pose(ramps.values((k[:, None] + fine).ravel()).reshape(len(k), _FINE, 6))[0]
    chords = segment_distance(corner_mm[:, None], pts[:, :-1], pts[:, 1:])
    return chords.min(axis=1)


@dataclass(frozen=True)
class Chart:
    """A chart's program points ``(M + 1, 6)`` and their tips ``(M + 1, 3)``: the unblended
    path is each move's chord between its points in the chart; ``chords_a_move`` how many
    chords of the tip path follow it within the tolerance's resolution (1 where the tip is
    straight in the chart, mode tcp)."""

    points: np.ndarray
    tip_mm: np.ndarray
    chords_a_move: int

    def unblended(self, sigma: np.ndarray) -> np.ndarray:
        """Chart coordinates ``(N, 6)`` of the unblended path at move σ ``(N,)``."""
        m = np.clip(np.floor(sigma).astype(np.int64), 0, len(self.points) - 2)
        return self.points[m] + (sigma - m)[:, None] * (self.points[m + 1] - self.points[m])


def widen(
    half_width: np.ndarray,
    mine: np.ndarray,
    tolerance_mm: np.ndarray,
    x: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    chart: Chart,
    axis_tolerance_rad: float,
    pose: Pose,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """λ of the ``M − 1`` corners with the blends of one chart widened (module docstring),
    from mode_blend's ``half_width``; ``mine`` the corners blended in ``chart``, ``x``, ``a``,
    ``b`` theirs in it, ``tolerance_mm`` their P, ``pose`` its tips and tool axes. Also which
    corners' spans overlap another and, for those, the tip's nearest approach (mm) and the
    axis's largest angle (rad)."""
    lam0 = np.asarray(half_width, dtype=float)
    blended = mine & (lam0 > 0.0)
    tol = np.where(blended, tolerance_mm, np.nan)

    def compatible(d: int) -> np.ndarray:
        return blended[:-d] & blended[d:] & (tol[:-d] == tol[d:])

    wide = blended & (lam0 >= 0.5)
    lam = _caps(lam0, wide, compatible)
    near = np.zeros(len(lam))
    axis = np.zeros(len(lam))
    check = _overlapping(lam, compatible)
    for round_ in range(_ROUNDS):
        todo = np.flatnonzero(check & _overlapping(lam, compatible))
        if not len(todo):
            break
        n_tip, gap, ang = _measured(todo, Ramps(lam, x, a, b), chart, pose)
        near[todo], axis[todo] = n_tip, ang
        p = tol[todo]
        over = todo[(n_tip > p) | (gap > TIP_MARGIN * p) | (ang > axis_tolerance_rad)]
        if not len(over):
            break
        # Narrow each corner over, and every span meeting its own (never below λ₀).
        hit = np.zeros(len(lam), dtype=bool)
        hit[over] = True
        narrow = hit.copy()
        for d in range(1, _PAIR_REACH):
            meet = compatible(d) & (lam[:-d] + lam[d:] > d)
            narrow[d:] |= meet & hit[:-d]
            narrow[:-d] |= meet & hit[d:]
        last = round_ == _ROUNDS - 1
        lam = np.where(narrow, lam0 if last else np.maximum(lam0, _SHRINK * lam), lam)
        # Measure again what changed and the spans that meet it.
        check = narrow.copy()
        for d in range(1, _PAIR_REACH):
            check[:-d] |= narrow[d:]
            check[d:] |= narrow[:-d]
    shared = _overlapping(lam, compatible)
    return lam, shared, near, axis
