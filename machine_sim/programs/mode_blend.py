"""Path-tolerance blending of a program's corners in the modes that interpolate in coordinates:
``axis`` (all five joints), ``tcp`` (the tip and A, C as joints) and ``vector`` (the tip, and
the tool vector on the sphere); mode ``mi`` blends its slerps in G4
(`machine_sim.geometry.corner_blend`). One construction and one search serve all four.

A chart where both legs are straight
------------------------------------
At the corner k between moves k − 1 and k, each mode's path is, near the corner, a curve
``x(σ)`` in coordinates in which both moves are straight lines run at constant rate in σ:

======== ==================================== ==========================================
chart    coordinates x                        the pose of x
======== ==================================== ==========================================
q        X, Y, Z, A, C (mode axis; TCP off)   forward kinematics
tcp      tip (mm), A, C (rad)                 X, Y, Z solved for the tip at A, C
vector   tip (mm), log_{k_c}(tool axis)       tool axis exp_{k_c}(v) = cos|v| k_c +
                                              sin|v| v / |v|
======== ==================================== ==========================================

The vector chart is the sphere's exponential chart at the corner's tool axis ``k_c``: a great
circle through ``k_c`` at constant angular rate is a straight line through 0 at constant
rate there, so both legs of the great-circle interpolation are straight in it, and the blend
stays on the sphere. In such a chart, with ``a = x_k − x_{k−1}`` and ``b = x_{k+1} − x_k``
the legs' velocities per unit σ, the blend over σ in [k − λ, k + λ] is the quintic Bézier
(`machine_sim.geometry.corner_blend`'s construction, its legs straight)

    x(w) = x_k + λ (−α(w) a + β(w) b),  α = B0 + 0.6 B1 + 0.2 B2,  β = 0.2 B3 + 0.6 B4 + B5,

``w = (σ − k + λ) / 2λ``, B_i the quintic Bernstein polynomials: control points at
``x_k − (1, 0.6, 0.2) λ a`` and ``x_k + (0.2, 0.6, 1) λ b``. At w = 0 it takes the incoming
leg's value, velocity ``a`` and zero second derivative (three equally spaced control points
on a straight leg); at w = 1 the outgoing leg's. So x(σ) is C² across both junctions and the
pose, a smooth function of x, is too: the axis values in modes axis and tcp, and the tip and
tool axis that inverse kinematics turns into axis values in mode vector.

The tolerances, as in mode mi: the tip's deviation is its nearest distance to the programmed
corner's tip (LinuxCNC's G64 P: "no more than P away from the programmed endpoint"), the
tool axis's the largest angle between the blended and the unblended path's at the same σ;
λ ≤ ½ (blends of neighbouring corners never overlap) is found by `scaled_search` with this
module's `_measure`, and the nearest tip refined by `refine_tip`.

Which corners blend (`corner_reasons`): a corner between two straight feed moves of one kind
whose first move blends (a path tolerance in force, not an exact stop). Kept, and why: a
rapid either side, an exact stop (G61 / G61.1, or no tolerance), an arc either side, a TCP
switch, a zero-length move either side, or moves of uneven length (`_UNEVEN`). A G93 / G94
switch blends, as LinuxCNC's does (its task queues the feed mode's change to motion without
waiting for the moves before it to end: `emcTaskCheckPreconditions` in emctaskmain.cc has
EMC_TRAJ_SET_SPINDLESYNC wait for I/O alone, as the moves themselves do). A corner kept for
an arc blends after all where the path's derivatives are known in one chart on both sides
(``curved``: `machine_sim.programs.curved_blend`'s correction of the programmed path,
within the same tolerances and checks).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.geometry.corner_blend import (
    AXIS_MARGIN,
    LAMBDA_MAX,
    RESOLVED_STEPS,
    W_SAMPLES,
    Measure,
    refine_tip,
    scaled_search,
)
from machine_sim.machine.model import Machine
from machine_sim.programs.blend_chart import (
    CHARTS,
    chart_points,
    chart_pose,
    chart_rows,
    chart_tip_axis,
    q_pose,
    tcp_pose,
)
from machine_sim.programs.blend_cost import slower_than_stop
from machine_sim.programs.blend_sum import chart_sum, legs, ramps
from machine_sim.programs.blend_widen import REFERENCE_CHORDS, Chart, widen
from machine_sim.programs.curved_blend import CurvedCorners, Unblended, blend_curved

__all__ = [
    "BEST_SPEED_TOLERANCE_MM",
    "CHARTS",
    "KEPT_REASONS",
    "ModeBlends",
    "blend_mode_corners",
    "corner_reasons",
]

BEST_SPEED_TOLERANCE_MM = 0.05
"""G64 without P ("best speed" in LinuxCNC, which then blends as far as half a segment with no
bound on the deviation) blends within this, unless ``[program] path_tolerance_mm`` says
otherwise: a bound every blended corner keeps and a test can check, the size of a roughing
tolerance in CAM (finishing is 0.005-0.02 mm)."""
_NONE, _Q, _TCP, _VECTOR = 0, 1, 2, 3
KEPT_REASONS = (
    "",  # blended
    "rapid",
    "exact stop",
    "dwell",
    "arc",
    "tcp switch",
    "zero-length move",
    "narrow",
    "uneven moves",
    "sharp turn",
    "slower than a stop",
)
"""Why a corner keeps its exact stop ("" where it blends; "dwell" where the program holds the
machine at rest there, `Program.stop_at`: G4, M0 / M1, APT DELAY / STOP; "narrow" where the
fine grid of the feed planner could not resolve the blend that fits, `ModeBlends.resolved`;
"uneven moves" where one move's rate is more than `_UNEVEN` times the other's, in the chart
or in the length the feed planner averages along: the tip's mm and the rotary axes' degrees;
"sharp turn" where a corner beside an arc turns the tip by more than
`curved_blend.SHARP_DEG`; "slower than a stop" where the blend that fits is so short and
tightly curved that the planner would run it slower than the stop, `blend_cost`)."""
# A corner between moves whose rates in the chart (per unit σ, one move a unit) differ by more
# than this keeps its stop: the blend spans λ of each move, so the short move's side is a
# sliver of the long one's, and the rate changes by that factor within it. On a finishing
# raster's plunge (9.4 mm at F600 into 0.4 mm moves) such a blend crawled for 3-5 s where the
# stop takes 0.15 s; 8 kept the raster's own corners (0.2-1 mm moves) blended and sped the
# 200-move program from 25.8 s to 17.0 s (2, 4: 23.6, 17.7 s).
_UNEVEN = 8.0
_STILL = 1e-9  # a leg shorter than this in its chart (mm or rad per σ) is a zero-length move


def _uneven(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Which corners' two moves' rates ``(K,)`` differ by more than `_UNEVEN` times."""
    return np.maximum(before, after) > _UNEVEN * np.maximum(np.minimum(before, after), 1e-300)


class _Corners(NamedTuple):
    """The corners searched, flat ``(K, …)``: chart, the corner in it and the legs'
    velocities per σ ``(K, 6)``, the vector chart's base ``(K, 3)``, the programmed corner's
    tip ``(K, 3)`` and the turn of tip and tool axis across the corner ``(K, 2)``."""

    chart: np.ndarray
    x: np.ndarray
    a: np.ndarray
    b: np.ndarray
    k_c: np.ndarray
    tip: np.ndarray
    turn: np.ndarray

    def subset(self, mask: np.ndarray) -> _Corners:
        return _Corners(*(v[mask] for v in self))

    def blend(self, lam: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Chart coordinates ``(S, K, 6)`` of the blends at ``w`` ``(S, K)``."""
        alpha, beta = legs(w)
        return self.x + lam[..., None] * (-alpha[..., None] * self.a + beta[..., None] * self.b)

    def unblended(self, lam: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Chart coordinates ``(S, K, 6)`` of the legs at the blends' σ."""
        offset = ((2.0 * w - 1.0) * lam)[..., None]  # σ − k
        return self.x + offset * np.where(offset < 0.0, self.a, self.b)


def _measure_with(machine: Machine) -> Callable[[_Corners, np.ndarray], Measure]:
    def measure(corners: _Corners, lam: np.ndarray) -> Measure:
        """`corner_blend._measure` in the chart: on `W_SAMPLES` values of w, the tip's nearest
        distance to the corner's and the tool axis's largest angle from the legs'."""
        grid = np.broadcast_to(np.linspace(0.0, 1.0, W_SAMPLES)[:, None], (W_SAMPLES, len(lam)))
        tip, axis = chart_tip_axis(machine, corners.chart, corners.blend(lam, grid), corners.k_c)
        legs_x = corners.unblended(lam, grid)
        leg_axis = chart_tip_axis(machine, corners.chart, legs_x, corners.k_c)[1]
        distance = np.linalg.norm(tip - corners.tip, axis=-1)
        cos = np.clip(np.sum(axis * leg_axis, axis=-1), -1.0, 1.0)
        nearest = np.argmin(distance, axis=0)
        return Measure(distance.min(axis=0), np.arccos(cos).max(axis=0), grid[nearest, 0])

    return measure


@dataclass(frozen=True, eq=False)
class ModeBlends:
    """The blended corners of a program of ``M`` moves in mode axis, tcp or vector (module
    docstring); arrays over the ``M − 1`` corners (corner k − 1 between moves k − 1 and k),
    read-only. ``half_width`` is λ in moves, 0 at a corner kept; ``tip_deviation_mm`` and
    ``axis_deviation_deg`` what each blend used of its tolerances (0 where kept);
    ``reason`` why each kept corner is kept (`KEPT_REASONS`, "" where blended)."""

    machine: Machine
    half_width: np.ndarray
    chart: np.ndarray
    x: np.ndarray
    a: np.ndarray
    b: np.ndarray
    k_c: np.ndarray
    tip_deviation_mm: np.ndarray
    axis_deviation_deg: np.ndarray
    reason: np.ndarray
    # (M − 1,) the corners beside an arc, blended as corrections of the programmed path
    # (`curved_blend`), with the jumps of the chart's first and second derivatives per σ
    # across each ``(M − 1, 6)`` (0 elsewhere); None: no such corner.
    curved: np.ndarray | None = None
    d1: np.ndarray | None = None
    d2: np.ndarray | None = None

    def __post_init__(self) -> None:
        freeze_fields(self, ("half_width", "x", "a", "b", "k_c"))
        freeze_fields(self, ("tip_deviation_mm", "axis_deviation_deg"))
        freeze_fields(self, ("chart",), np.int64)
        freeze_fields(self, ("reason",), None)
        if self.curved is not None:
            freeze_fields(self, ("curved",), bool)
            freeze_fields(self, ("d1", "d2"))

    @property
    def n_moves(self) -> int:
        return len(self.half_width) + 1

    @functools.cached_property
    def _straight_half_width(self) -> np.ndarray:
        """λ of the corners `chart_sum` evaluates: 0 beside an arc (`curved_pose`'s). Once,
        not at each of the planner's evaluations."""
        if self.curved is None:
            return self.half_width
        return np.where(self.curved, 0.0, self.half_width)

    def evaluate(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The rows of ``sigma`` (N,) inside a blend and their tip, tool axis and axis values
        (NaN in the vector chart)."""
        rows, x, c = chart_sum(sigma, self._straight_half_width, self.x, self.a, self.b)
        return (rows, *chart_pose(self.machine, self.chart[c], x, self.k_c[c]))

    def curved_rows(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows of ``sigma`` (N,) inside a blend beside an arc, its corner (array index)
        and σ − k for each (spans of at most half a move: the nearest corner's)."""
        if self.curved is None:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, np.zeros(0)
        k = np.clip(np.rint(sigma).astype(np.int64), 1, self.n_moves - 1)
        s = sigma - k
        rows = np.flatnonzero(self.curved[k - 1] & (np.abs(s) < self.half_width[k - 1]))
        return rows, k[rows] - 1, s[rows]

    def curved_pose(
        self,
        corner: np.ndarray,
        s: np.ndarray,
        tip: np.ndarray,
        tool_axis: np.ndarray,
        q: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip, tool axis and axis values of the blends beside arcs (`curved_rows`) at σ − k
        ``s`` (n,), from the unblended path's there (`curved_blend`'s correction)."""
        assert self.d1 is not None and self.d2 is not None  # with `curved`
        chart, k_c = self.chart[corner], self.k_c[corner]
        r1, r2 = ramps(s, self.half_width[corner])
        x = chart_rows(chart, tip, tool_axis, q, k_c)
        x = x + r1[:, None] * self.d1[corner] + r2[:, None] * self.d2[corner]
        return chart_pose(self.machine, chart, x, k_c)

    def _resolvable(self, per_piece: int) -> np.ndarray:
        return self.half_width >= RESOLVED_STEPS / per_piece

    def smooth_joints(self, line: int, per_piece: int) -> np.ndarray:
        """Which corners ``(M − 1,)`` a schedule sampled ``per_piece`` times a move passes as
        C² (`CornerBlends.smooth_joints`: blended over `RESOLVED_STEPS` samples each side)."""
        del line  # a program is one pass
        return self._resolvable(per_piece)

    def resolved(self, per_piece: int) -> ModeBlends:
        """These blends with each one too narrow for a schedule of ``per_piece`` samples a
        move given back its corner, reason "narrow" (`CornerBlends.resolved`)."""
        narrow = ~self._resolvable(per_piece) & (self.half_width > 0.0)
        if not narrow.any():
            return self
        keep = ~narrow
        return dataclasses.replace(
            self,
            half_width=np.where(keep, self.half_width, 0.0),
            tip_deviation_mm=np.where(keep, self.tip_deviation_mm, 0.0),
            axis_deviation_deg=np.where(keep, self.axis_deviation_deg, 0.0),
            reason=np.where(keep, self.reason, "narrow"),
        )


def corner_reasons(
    *,
    rapid: np.ndarray,
    arc: np.ndarray,
    tcp: np.ndarray,
    tolerance_mm: np.ndarray,
) -> np.ndarray:
    """Why each of the ``M − 1`` corners keeps its exact stop ("" where it may blend), from
    the moves' ``(M,)`` kind, TCP state, G93 state and path tolerance (NaN: the move ends in
    an exact stop). Checked in the order of `KEPT_REASONS`."""
    before, after = slice(None, -1), slice(1, None)
    checks = [
        # A rapid either side. LinuxCNC blends two traverses (tpCheckCanonType stops only
        # between a traverse and a feed move); here a run of blended rapids would leave the
        # rapids' time-optimal profile (`control.rapid`) for the feed planner's S-curve, which
        # took 8.09 s against 7.66 s with the stops on three retract-traverse-plunge links
        # at P0.5.
        ("rapid", rapid[before] | rapid[after]),
        ("exact stop", ~np.isfinite(tolerance_mm[before])),
        ("arc", arc[before] | arc[after]),
        ("tcp switch", tcp[before] != tcp[after]),
    ]
    reason = np.full(max(len(rapid) - 1, 0), "", dtype=object)
    for name, hit in reversed(checks):
        reason[hit] = name
    return reason


# Corners searched at a time (`_searched`): the search's temporaries are ~12 kB a corner, so a
# block bounds them (25 MB) whatever the program's length; each corner's search is its own, so
# the blocks give the same values as one search of all of them.
_SEARCH_BLOCK = 2048


def _blend_tips(machine: Machine, c: _Corners, lam: np.ndarray, ws: np.ndarray) -> np.ndarray:
    """The tips of blends ``c`` of half-widths ``lam`` at parameters ``ws``."""
    return chart_tip_axis(machine, c.chart, c.blend(lam, ws), c.k_c)[0]


def _searched(
    machine: Machine, corners: _Corners, tip_tol: np.ndarray, axis_tolerance_deg: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each corner's λ (`corner_blend.scaled_search`), the tip's nearest distance to the
    corner (`refine_tip`) and the tool axis's largest angle (rad), a block at a time."""
    axis_tol = AXIS_MARGIN * np.radians(axis_tolerance_deg)
    measure = _measure_with(machine)
    parts = []
    for first in range(0, len(corners.tip), _SEARCH_BLOCK):
        block = slice(first, first + _SEARCH_BLOCK)
        c = _Corners(*(v[block] for v in corners))
        found, measured = scaled_search(c, tip_tol[block], axis_tol, measure)
        lam = np.minimum(found, LAMBDA_MAX)
        tips = refine_tip(c.tip, functools.partial(_blend_tips, machine, c, lam), measured)
        parts.append((lam, tips, measured.axis))
    lam, tips, axis_rad = (np.concatenate(v) for v in zip(*parts, strict=True))
    return lam, tips, axis_rad


def blend_mode_corners(
    machine: Machine,
    tip_mm: np.ndarray,
    tool_axis: np.ndarray,
    q: np.ndarray,
    chart: np.ndarray,
    reason: np.ndarray,
    tip_tolerance_mm: np.ndarray,
    axis_tolerance_deg: float,
    curved: CurvedCorners | None = None,
    unblended: Unblended | None = None,
    move_time_s: np.ndarray | None = None,
) -> tuple[ModeBlends | None, np.ndarray]:
    """The blended corners of a program's path through ``P = M + 1`` points (``tip_mm``,
    ``tool_axis`` ``(P, 3)``, ``q`` ``(P, 5)``, all filled): corner k − 1 blends in
    ``chart[k − 1]`` (`CHARTS`) within ``tip_tolerance_mm[k − 1]`` and ``axis_tolerance_deg``
    where ``reason[k − 1]`` is "" (`corner_reasons`), and is kept otherwise; with why each
    corner is kept (``reason`` with this function's own reasons: "zero-length move", "uneven
    moves", "narrow", "exact stop" where no chart blends). ``curved``: the corners beside an
    arc that may blend (`curved_blend`, their reason "arc" until they do), ``unblended`` the
    path's values between its points. ``move_time_s`` ``(M,)``: each move's programmed time;
    with it, a straight corner whose blend the planner would run slower than its stop keeps
    the stop ("slower than a stop", `blend_cost`). None where no corner blends: the path is
    then the unblended one, bit for bit."""
    reason = np.array(reason, dtype=object)
    k = np.arange(1, len(tip_mm) - 1)
    x, a, b = (np.zeros((len(k), 6)) for _ in range(3))
    chart = np.array(chart, dtype=np.int64)
    ahead = np.zeros(len(k), dtype=bool)  # the corners beside an arc that may blend
    if curved is not None:
        ahead[curved.corner] = True
        chart[curved.corner] = curved.chart
    for code in (_Q, _TCP, _VECTOR):
        # The corners beside arcs too: their chords are the polyline of a straight move
        # beside them, which a wide span of the corner at its other end sums along.
        rows = k[(chart == code) & ((reason == "") | ahead)]
        if len(rows):
            around = rows[:, None] + np.arange(-1, 2)
            p = chart_points(
                code, tip_mm[around], tool_axis[around], q[around], tool_axis[rows][:, None]
            )
            x[rows - 1], a[rows - 1], b[rows - 1] = p[:, 1], p[:, 1] - p[:, 0], p[:, 2] - p[:, 1]
    still = (np.linalg.norm(a, axis=1) < _STILL) | (np.linalg.norm(b, axis=1) < _STILL)
    reason[(reason == "") & still] = "zero-length move"
    uneven = _uneven(np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1))
    # ... or in the length the feed planner averages along (the tip's mm and the rotary axes'
    # degrees, `control.feed._smoothing_length`), whatever the chart's units
    rate = np.hypot(
        np.linalg.norm(np.diff(tip_mm, axis=0), axis=1),
        np.degrees(np.linalg.norm(np.diff(q[:, 3:], axis=0), axis=1)),
    )
    uneven |= _uneven(rate[:-1], rate[1:])
    reason[(reason == "") & uneven] = "uneven moves"
    blend = (reason == "") & (chart != _NONE) & ~ahead
    reason[(reason == "") & ~blend & ~ahead] = "exact stop"
    half_width, tip_dev, axis_dev = (np.zeros(len(k)) for _ in range(3))
    if blend.any():
        turn = np.stack(
            [np.linalg.norm(np.diff(v, n=2, axis=0), axis=-1) for v in (tip_mm, tool_axis)],
            axis=-1,
        )
        corners = _Corners(chart, x, a, b, tool_axis[1:-1], tip_mm[1:-1], turn).subset(blend)
        lam, tips, axis_rad = _searched(
            machine, corners, tip_tolerance_mm[blend], axis_tolerance_deg
        )
        half_width[blend], tip_dev[blend] = lam, np.where(lam > 0.0, tips, 0.0)
        axis_dev[blend] = np.where(lam > 0.0, np.degrees(axis_rad), 0.0)
        reason[blend & (half_width <= 0.0)] = "narrow"
        measured = (half_width, tip_dev, axis_dev, reason)
        _keep_slower(machine, blend, (chart, a, b), move_time_s, measured)
    d1 = d2 = None
    if curved is not None:
        assert unblended is not None  # with `curved`
        d1, d2 = np.zeros((len(k), 6)), np.zeros((len(k), 6))
        c = curved.corner
        x[c], d1[c], d2[c] = curved.x, curved.d1, curved.d2
        measured = (half_width, tip_dev, axis_dev, reason)
        _blend_curved(machine, curved, tip_tolerance_mm, axis_tolerance_deg, unblended, measured)
    if not blend.any() and not (ahead & (half_width > 0.0)).any():
        return None, reason
    for code, per, pose in (
        (_TCP, 1, functools.partial(tcp_pose, machine)),
        (_Q, REFERENCE_CHORDS, functools.partial(q_pose, machine)),
    ):
        mine = blend & (chart == code)
        if not mine.any():
            continue
        points = chart_points(code, tip_mm, tool_axis, q, tool_axis)
        tolerance = np.where(mine, tip_tolerance_mm, 0.0)
        # The corners beside arcs are not `mine`: a wide span stops short of theirs.
        half_width, shared, near, axis_shared = widen(
            half_width,
            mine,
            tolerance,
            x,
            a,
            b,
            Chart(points, tip_mm, per),
            AXIS_MARGIN * np.radians(axis_tolerance_deg),
            pose,
        )
        tip_dev[shared], axis_dev[shared] = near[shared], np.degrees(axis_shared[shared])
    blends = ModeBlends(
        machine,
        half_width,
        chart,
        x,
        a,
        b,
        tool_axis[1:-1],
        tip_dev,
        axis_dev,
        reason,
        curved=None if curved is None else ahead & (half_width > 0.0),
        d1=d1,
        d2=d2,
    )
    return blends, blends.reason


def _keep_slower(
    machine: Machine,
    blend: np.ndarray,
    legs: tuple[np.ndarray, np.ndarray, np.ndarray],
    move_time_s: np.ndarray | None,
    measured: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """The corners of ``blend`` whose blend the planner would run slower than their stop
    (`blend_cost.slower_than_stop`; corner k − 1 between moves k − 1 and k of programmed
    times ``move_time_s``, none without them) given back their stop, in place in
    ``measured``: half-width, tip and axis deviations zero, reason "slower than a stop".
    ``legs``: the corners' charts and legs' velocities per σ ``a``, ``b``."""
    if move_time_s is None or not blend.any():
        return
    half_width, tip_dev, axis_dev, reason = measured
    chart, a, b = legs
    slow = np.zeros(len(blend), dtype=bool)
    slow[blend] = slower_than_stop(
        machine,
        chart[blend],
        a[blend],
        b[blend],
        half_width[blend],
        move_time_s[:-1][blend],
        move_time_s[1:][blend],
    )
    half_width[slow], tip_dev[slow], axis_dev[slow] = 0.0, 0.0, 0.0
    reason[slow] = "slower than a stop"


def _blend_curved(
    machine: Machine,
    curved: CurvedCorners,
    tip_tolerance_mm: np.ndarray,
    axis_tolerance_deg: float,
    unblended: Unblended,
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """The corners beside arcs searched (`curved_blend.blend_curved`) into ``out``: λ, the
    tip's and the tool axis's deviations (deg) and the reasons, over the ``M − 1`` corners."""
    half_width, tip_dev, axis_dev, reason = out
    c = curved.corner
    reason[c] = _curved_reasons(curved)
    search = reason[c] == ""
    if not search.any():
        return
    found = c[search]
    half_width[found], tips, axis_rad = blend_curved(
        machine, curved.subset(search), tip_tolerance_mm[found], axis_tolerance_deg, unblended
    )
    tip_dev[found], axis_dev[found] = tips, np.degrees(axis_rad)
    reason[found[half_width[found] <= 0.0]] = "narrow"


def _curved_reasons(curved: CurvedCorners) -> np.ndarray:
    """Why each corner beside an arc keeps its stop before it is searched: "zero-length
    move", "uneven moves" (as the straight corners', by its legs' rates), "sharp turn"
    (`curved_blend.SHARP_DEG`), "" otherwise."""
    reason = np.full(len(curved.corner), "", dtype=object)
    before, after = curved.rates.T
    reason[np.minimum(before, after) < _STILL] = "zero-length move"
    uneven = _uneven(before, after) | _uneven(*curved.planner_rates.T)
    reason[(reason == "") & uneven] = "uneven moves"
    reason[(reason == "") & curved.sharp] = "sharp turn"
    return reason
