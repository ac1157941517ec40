"""Path-tolerance blends of the corners beside an arc (G2 / G3), in modes axis, tcp and vector.

`machine_sim.programs.mode_blend` blends a corner between two moves that are straight in its
chart. Beside an arc one leg or both are curved there, so the blend is written as a
correction of the programmed path instead: with s = σ − k (one move a unit of σ), ``Δ1`` and
``Δ2`` the jumps across point k of the chart's first and second derivatives per σ (the
outgoing move's at its start minus the incoming one's at its end),

    x(σ) = x_p(σ) + Δ1 (R1(s) − s₊) + Δ2 (R2(s) − s₊² / 2)   on [k − λ, k + λ],

    R1 = λ β(w),  β = 0.2 B3 + 0.6 B4 + B5 = w³ (2 v² + 3 w v + w²)   (mode_blend's ramp),
    R2 = λ² γ(w), γ = −0.1 B3 + 0.1 B4 + 0.5 B5 = w³ (w / 2 − v²),

w = (s + λ) / 2λ, v = 1 − w, B_i the quintic Bernstein polynomials. R1 and R2 vanish with two
derivatives at w = 0 and meet s₊ and s₊² / 2 with two derivatives at w = 1 (γ's controls from
s² / 2's value λ² / 2, slope 2λ² and curvature 4λ² in w there; β's likewise from s). The
programmed path less its jumps, x_p − Δ1 s₊ − Δ2 s₊² / 2, is C² at k, and R1, R2 are
polynomials, so the blended path is C² across the corner and meets the programmed one with
two derivatives at k ± λ, whatever the legs' shapes. With straight legs (Δ2 = 0) it is
mode_blend's quintic, since x_p + Δ1 (R1 − s₊) = x_k + λ (−α a + β b) there.

The legs' derivatives are exact: a straight move's is its chord in the chart, an arc's tip
(or X, Y, Z with TCP off) `arcs.arc_derivatives`, A and C linear in σ, and the vector chart's
tool axis a great circle through the chart's base, a straight line in it.

Which corners (`curved_charts`): beside an arc, between moves of one chart whose derivatives
are known in it: TCP off (X, Y, Z and A, C as joints: the q chart); mode tcp (the tcp
chart: the tip, A and C); mode vector (the vector chart); mode axis only between two arcs
(its straight moves are joint-linear, curved in the tcp chart where its arcs are).

The tolerances (`blend_curved`): the blended tip within P of the programmed one at the same σ
(a bound on the distance to the programmed path and on the nearest approach to the
programmed corner), and the tool axis within the angle of the programmed one, on
`_SAMPLES` values of w with `blend_widen.TIP_MARGIN` and `corner_blend.AXIS_MARGIN` of the
tolerances kept for what falls between them; λ ≤ ½ by the same search as every other blend
(`corner_blend.scaled_search`), so that a blend never meets its neighbours' (a wide blend of
the straight corners beside it stops short of it, `blend_widen`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from machine_sim.geometry.corner_blend import AXIS_MARGIN, LAMBDA_MAX, Measure
from machine_sim.machine.model import Machine
from machine_sim.programs.arcs import arc_derivatives, arc_length_mm
from machine_sim.programs.blend_chart import TCP, VECTOR, Q, chart_rows, chart_tip_axis, sphere_log
from machine_sim.programs.blend_sum import ramps
from machine_sim.programs.blend_widen import TIP_MARGIN, polyline_gap
from machine_sim.programs.chord import segment_distance

__all__ = ["SHARP_DEG", "CurvedCorners", "Unblended", "blend_curved", "curved_corners"]

SHARP_DEG = 90.0
"""A corner beside an arc whose tip's direction turns by more than this keeps its stop
("sharp turn"): blended, the reversal of contour seed 0's arc into a link (173°, λ 0.005) took
the planner 20.6 s for an arc of 0.37 s (its blend's acceleration set the S-curve of the
moves about it, and the lowering rounds crept), and on an arc into a 3 mm line the blend
was 2-4 % slower than the stop from 150° on (0.5-1.5 % at 60-120°)."""
_SHARP_SLACK = 1e-9  # a corner of exactly SHARP_DEG (an arc of G18 into a G1) is not sharp
_SAMPLES = 65  # values of w a blend is measured on, its ends included (odd: w = ½ among them)
_REFERENCE = 257  # points of the programmed path a blend's distance to it is measured on
_REACH = 3.0  # ... over σ − k in ±_REACH λ: a blended point is within ~1.7 λ of its own there
_SEARCH_ROUNDS = 12
_AIM, _GOOD = 0.99, 0.95  # of the tighter tolerance: what a step aims at, and enough
_CLOSE = 1.02  # a λ within this factor of one measured outside the tolerances: settled
_LAMBDA_MIN = 1e-6  # narrower than this a blend is narrower than any fine grid resolves
_BLOCK = 1024  # corners searched at a time
# Unblended values of a move between these: A Path's evaluation of σ (N,) (tip, tool axis, q).
Unblended = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class CurvedCorners(NamedTuple):
    """Corners beside an arc, flat ``(K, …)``: the corner's index (between moves c and c + 1,
    at point c + 1), its chart, the corner in it ``(K, 6)``, the jumps of the chart's first
    and second derivatives per σ ``(K, 6)``, the vector chart's base ``(K, 3)``; the rates
    ``(K, 2)`` of the moves before and after, in the chart (per σ) and in the length the feed
    planner averages along (the tip's mm and the rotary axes' degrees, a move), for
    mode_blend's "zero-length move" and "uneven moves"; which turn the tip's direction by more
    than `SHARP_DEG` (mode_blend's "sharp turn")."""

    corner: np.ndarray
    chart: np.ndarray
    x: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    k_c: np.ndarray
    rates: np.ndarray
    planner_rates: np.ndarray
    sharp: np.ndarray

    def subset(self, rows: np.ndarray | slice) -> CurvedCorners:
        return CurvedCorners(*(v[rows] for v in self))

    def correction(self, s: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """What the blends add to the programmed chart ``(…, K, 6)`` at ``s`` ``(…, K)``."""
        r1, r2 = ramps(s, lam)
        return r1[..., None] * self.d1 + r2[..., None] * self.d2


def _leg_derivatives(
    chart: int,
    move: np.ndarray,
    t: float,
    arc: np.ndarray,
    points: tuple[np.ndarray, np.ndarray, np.ndarray],
    arcs: tuple[np.ndarray, np.ndarray, np.ndarray],
    k_c: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The chart's first and second derivatives per σ ``(n, 6)`` of moves ``move`` at ``t``
    (0 or 1); ``arc`` (n,) which of them are arcs, ``points`` the path's tip, tool axis and q
    at its points, ``arcs`` the program's arc centre, normal and sweep a move."""
    tip, axis, q = points
    d1, d2 = np.zeros((len(move), 6)), np.zeros((len(move), 6))
    if chart == Q:
        d1[:, :5] = q[move + 1] - q[move]
        ends = q[:, :3]
    else:
        d1[:, :3] = tip[move + 1] - tip[move]
        ends = tip
        if chart == TCP:
            d1[:, 3:5] = q[move + 1, 3:] - q[move, 3:]
        else:
            d1[:, 3:] = sphere_log(k_c, axis[move + 1]) - sphere_log(k_c, axis[move])
    if arc.any():
        m = move[arc]
        center, normal, angle = (v[m] for v in arcs)
        first, second = arc_derivatives(
            ends[m], ends[m + 1], center, normal, angle, np.full(len(m), t)
        )
        d1[arc, :3], d2[arc, :3] = first, second
    return d1, d2


def curved_corners(
    chart: np.ndarray,
    arc: np.ndarray,
    points: tuple[np.ndarray, np.ndarray, np.ndarray],
    arcs: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> CurvedCorners:
    """The corners ``chart != 0`` of the ``M − 1`` (``chart`` their chart code); ``arc``
    ``(M,)`` which moves are arcs, ``points`` and ``arcs`` as `_leg_derivatives`."""
    tip, axis, q = points
    corner = np.flatnonzero(chart)
    codes = chart[corner]
    k_c = axis[corner + 1]
    x = chart_rows(codes, tip[corner + 1], axis[corner + 1], q[corner + 1], k_c)
    d_in1, d_in2, d_out1, d_out2 = (np.zeros((len(corner), 6)) for _ in range(4))
    for code in (Q, TCP, VECTOR):
        rows = codes == code
        if not rows.any():
            continue
        before, after = corner[rows], corner[rows] + 1
        d_in1[rows], d_in2[rows] = _leg_derivatives(
            code, before, 1.0, arc[before], points, arcs, k_c[rows]
        )
        d_out1[rows], d_out2[rows] = _leg_derivatives(
            code, after, 0.0, arc[after], points, arcs, k_c[rows]
        )
    d1, d2 = d_out1 - d_in1, d_out2 - d_in2
    rates = np.stack([np.linalg.norm(d_in1, axis=1), np.linalg.norm(d_out1, axis=1)], axis=1)
    length = _planner_length(arc, points, arcs)
    planner = np.stack([length[corner], length[corner + 1]], axis=1)
    # The turn of the tip's direction (of X, Y, Z in the q chart) across the corner.
    dot = np.sum(d_in1[:, :3] * d_out1[:, :3], axis=1)
    norms = np.linalg.norm(d_in1[:, :3], axis=1) * np.linalg.norm(d_out1[:, :3], axis=1)
    sharp = dot < (np.cos(np.radians(SHARP_DEG)) - _SHARP_SLACK) * norms
    return CurvedCorners(corner, codes, x, d1, d2, k_c, rates, planner, sharp)


def _planner_length(
    arc: np.ndarray,
    points: tuple[np.ndarray, np.ndarray, np.ndarray],
    arcs: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> np.ndarray:
    """Each move's ``(M,)`` length in the tip's mm (an arc's along it) and the rotary axes'
    degrees."""
    tip, _, q = points
    tip_mm = np.linalg.norm(np.diff(tip, axis=0), axis=1)
    m = np.flatnonzero(arc)
    if len(m):
        tip_mm[m] = arc_length_mm(tip[m], tip[m + 1], *(v[m] for v in arcs))
    return np.hypot(tip_mm, np.degrees(np.linalg.norm(np.diff(q[:, 3:], axis=0), axis=1)))


def _measure_with(machine: Machine, unblended: Unblended) -> Callable[..., Measure]:
    def measure(corners: CurvedCorners, lam: np.ndarray) -> Measure:
        """On `_SAMPLES` values of w: the blended tip's largest distance from the programmed
        path (its chords on `_REFERENCE` points of σ − k in ±`_REACH` λ, within the two
        moves) or its nearest approach to the programmed corner, whichever is larger; and
        the tool axis's largest angle from the programmed one at the same σ."""
        grid = np.linspace(0.0, 1.0, _SAMPLES)[:, None]
        s = (2.0 * grid - 1.0) * lam
        k = corners.corner + 1.0
        tip_p, axis_p, q_p = (v.reshape(*s.shape, -1) for v in unblended((k + s).ravel()))
        x = chart_rows(corners.chart, tip_p, axis_p, q_p, corners.k_c)
        tip, axis = chart_tip_axis(
            machine, corners.chart, x + corners.correction(s, lam), corners.k_c
        )
        # The programmed path about the corner: a blended point runs ahead of or behind the
        # programmed one at its σ where the legs' rates differ, not off the path.
        u = np.linspace(-1.0, 1.0, _REFERENCE)[:, None] * np.minimum(_REACH * lam, 1.0)
        line = unblended((k + u).ravel())[0].reshape(*u.shape, 3)
        gap = polyline_gap(
            np.ascontiguousarray(tip.transpose(1, 0, 2)),
            np.ascontiguousarray(line.transpose(1, 0, 2)),
        )
        # The nearest approach to the corner, on the blend's chords (within their sagitta of
        # it: a blend that nearly passes through the corner is far from its samples).
        near = segment_distance(tip_p[_SAMPLES // 2], tip[:-1], tip[1:])  # w = ½: σ = k
        nearest = np.argmin(near, axis=0)
        cos = np.clip(np.sum(axis * axis_p, axis=-1), -1.0, 1.0)
        return Measure(
            np.maximum(gap, near.min(axis=0)), np.arccos(cos).max(axis=0), grid[nearest, 0]
        )

    return measure


def _power_search(
    corners: CurvedCorners,
    tip_tol: np.ndarray,
    axis_tol: float,
    measure: Callable[[CurvedCorners, np.ndarray], Measure],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The widest λ ≤ ½ measured within both tolerances (0 where none is), with its tip and
    axis measures. What a blend uses of a tolerance grows as λ where the legs' velocities
    jump and as λ² where only their curvature does (a tangent corner), so each round steps
    along the power law through its last two measures (power 2 at first, clipped to
    [1, 3]), aiming at `_AIM` of the tighter tolerance, never back over a λ measured."""
    n = len(corners.corner)
    lam = np.full(n, LAMBDA_MAX)
    best, failed = np.zeros(n), np.full(n, np.inf)
    tip_at, axis_at = np.zeros(n), np.zeros(n)
    prev_lam, prev_used = np.full(n, np.nan), np.full(n, np.nan)
    todo = np.arange(n)
    for _ in range(_SEARCH_ROUNDS):
        got = measure(corners.subset(todo), lam[todo])
        used = np.maximum(got.tip / tip_tol[todo], got.axis / axis_tol)
        at = lam[todo]
        ok = used <= 1.0
        wider = ok & (at > best[todo])
        best[todo[wider]], tip_at[todo[wider]] = at[wider], got.tip[wider]
        axis_at[todo[wider]] = got.axis[wider]
        failed[todo[~ok]] = np.minimum(failed[todo[~ok]], at[~ok])
        with np.errstate(divide="ignore", invalid="ignore"):
            power = np.log(used / prev_used[todo]) / np.log(at / prev_lam[todo])
            power = np.where(np.isfinite(power), np.clip(power, 1.0, 3.0), 2.0)
            step = at * (_AIM / np.maximum(used, 1e-300)) ** (1.0 / power)
        lo, hi = best[todo], np.minimum(failed[todo], LAMBDA_MAX)
        inside = (step > lo) & (step < hi)
        step = np.where(inside, step, np.where(lo > 0.0, np.sqrt(lo * hi), 0.25 * hi))
        settled = (ok & ((used >= _GOOD) | (at >= LAMBDA_MAX))) | (hi <= _CLOSE * lo)
        prev_lam[todo], prev_used[todo] = at, used
        lam[todo] = step
        todo = todo[~settled & (step > _LAMBDA_MIN)]
        if not len(todo):
            break
    return best, tip_at, axis_at


def blend_curved(
    machine: Machine,
    corners: CurvedCorners,
    tip_tolerance_mm: np.ndarray,
    axis_tolerance_deg: float,
    unblended: Unblended,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each corner's λ (≤ ½; 0 where none fits), the tip's largest deviation (mm) and the
    tool axis's (rad) that it measured (module docstring)."""
    tip_tol = TIP_MARGIN * np.asarray(tip_tolerance_mm, dtype=float)
    axis_tol = AXIS_MARGIN * np.radians(axis_tolerance_deg)
    measure = _measure_with(machine, unblended)
    parts = [np.zeros((3, 0))]
    # A block of corners at a time: a round's temporaries are ~25 kB a corner, so a block
    # bounds them whatever the program's length (each corner's search is its own).
    for first in range(0, len(corners.corner), _BLOCK):
        block = slice(first, first + _BLOCK)
        found = _power_search(corners.subset(block), tip_tol[block], axis_tol, measure)
        parts.append(np.stack(found))
    lam, tip, axis = np.concatenate(parts, axis=1)
    return lam, tip, axis
