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
switch, a G93 / G94 switch, a zero-length move either side, or moves of uneven length
(`_UNEVEN`).
"""

from __future__ import annotations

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
from machine_sim.machine.kinematics import forward_kinematics, linear_axes_mm
from machine_sim.machine.model import Machine
from machine_sim.programs.blend_sum import chart_sum, legs
from machine_sim.programs.blend_widen import REFERENCE_CHORDS, Chart, widen
from machine_sim.programs.interpolate import tool_axis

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
CHARTS = ("none", "q", "tcp", "vector")
_NONE, _Q, _TCP, _VECTOR = 0, 1, 2, 3
KEPT_REASONS = (
    "",  # blended
    "rapid",
    "exact stop",
    "dwell",
    "arc",
    "tcp switch",
    "feed mode switch",
    "zero-length move",
    "narrow",
    "uneven moves",
)
"""Why a corner keeps its exact stop ("" where it blends; "dwell" where the program holds the
machine at rest there, `Program.stop_at`: G4, M0 / M1, APT DELAY / STOP; "narrow" where the
fine grid of the feed planner could not resolve the blend that fits, `ModeBlends.resolved`;
"uneven moves" where one move's rate is more than `_UNEVEN` times the other's, in the chart
or in the length the feed planner averages along: the tip's mm and the rotary axes' degrees)."""
# A corner between moves whose rates in the chart (per unit σ, one move a unit) differ by more
# than this keeps its stop: the blend spans λ of each move, so the short move's side is a
# sliver of the long one's, and the rate changes by that factor within it. On a finishing
# raster's plunge (9.4 mm at F600 into 0.4 mm moves) such a blend crawled for 3-5 s where the
# stop takes 0.15 s; 8 kept the raster's own corners (0.2-1 mm moves) blended and sped the
# 200-move program from 25.8 s to 17.0 s (2, 4: 23.6, 17.7 s).
_UNEVEN = 8.0
_STILL = 1e-9  # a leg shorter than this in its chart (mm or rad per σ) is a zero-length move
_SMALL_ANGLE = 1e-8  # below it, sin θ / θ and θ / sin θ are 1 to within 1e-17


def _uneven(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Which corners' two moves' rates ``(K,)`` differ by more than `_UNEVEN` times."""
    return np.maximum(before, after) > _UNEVEN * np.maximum(np.minimum(before, after), 1e-300)


def _sphere_exp(k_c: np.ndarray, v: np.ndarray) -> np.ndarray:
    """exp_{k_c}(v): the unit vector at angle |v| from ``k_c`` towards the tangent ``v``."""
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    small = theta < _SMALL_ANGLE
    sinc = np.where(small, 1.0, np.sin(theta) / np.where(small, 1.0, theta))
    k = np.cos(theta) * k_c + sinc * v
    return k / np.linalg.norm(k, axis=-1, keepdims=True)


def _sphere_log(k_c: np.ndarray, p: np.ndarray) -> np.ndarray:
    """log_{k_c}(p): the tangent at ``k_c`` of length the angle to ``p``, towards it."""
    dot = np.sum(k_c * p, axis=-1, keepdims=True)
    u = p - dot * k_c
    sin = np.linalg.norm(u, axis=-1, keepdims=True)
    theta = np.arctan2(sin, dot)
    small = sin < _SMALL_ANGLE
    return np.where(small, 1.0, theta / np.where(small, 1.0, sin)) * u


def _pose(
    machine: Machine, chart: np.ndarray, x: np.ndarray, k_c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tip, tool axis ``(..., 3)`` and axis values ``(..., 5)`` (NaN in the vector chart) of
    chart coordinates ``x`` ``(..., 6)``; ``chart`` and ``k_c`` broadcast against x's rows."""
    shape = x.shape[:-1]
    chart = np.broadcast_to(chart, shape).ravel()
    x, k_c = x.reshape(-1, 6), np.broadcast_to(k_c, (*shape, 3)).reshape(-1, 3)
    if len(chart) and np.all(chart == _TCP):
        # One chart, TCP (a program in mode tcp): the same values as the rows picked below.
        tip, ac = x[:, :3], x[:, 3:5]
        q = np.concatenate((linear_axes_mm(machine, tip, ac), ac), axis=1)
        axis = tool_axis(machine, q)
        return tip.reshape(*shape, 3), axis.reshape(*shape, 3), q.reshape(*shape, 5)
    tip, axis = np.empty((len(x), 3)), np.empty((len(x), 3))
    q = np.full((len(x), 5), np.nan)
    rows = chart == _Q
    if rows.any():
        q[rows] = x[rows, :5]
        tip[rows], axis[rows] = forward_kinematics(machine, q[rows])
    rows = chart == _TCP
    if rows.any():
        tip[rows], ac = x[rows, :3], x[rows, 3:5]
        q[rows] = np.concatenate((linear_axes_mm(machine, tip[rows], ac), ac), axis=1)
        axis[rows] = tool_axis(machine, q[rows])
    rows = chart == _VECTOR
    if rows.any():
        tip[rows] = x[rows, :3]
        axis[rows] = _sphere_exp(k_c[rows], x[rows, 3:])
    return tip.reshape(*shape, 3), axis.reshape(*shape, 3), q.reshape(*shape, 5)


def _tip_axis(
    machine: Machine, chart: np.ndarray, x: np.ndarray, k_c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """`_pose`'s tip and tool axis alone: in the tcp chart without solving for X, Y, Z (the
    same values, `_tcp_pose`), which a search measuring blends does not need."""
    if np.all(np.asarray(chart) == _TCP):
        return _tcp_pose(machine, x)
    tip, axis, _ = _pose(machine, chart, x, k_c)
    return tip, axis


def _tcp_pose(machine: Machine, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip and tool axis of tcp chart coordinates ``x`` (…, 6): `_pose`'s, without solving
    for X, Y, Z (the tool axis turns with A and C alone)."""
    q = np.zeros((*x.shape[:-1], 5))
    q[..., 3:5] = x[..., 3:5]
    return x[..., :3], tool_axis(machine, q)


def _q_pose(machine: Machine, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip and tool axis of q chart coordinates ``x`` (…, 6): forward kinematics."""
    shape = x.shape[:-1]
    tip, axis = forward_kinematics(machine, x.reshape(-1, 6)[:, :5])
    return tip.reshape(*shape, 3), axis.reshape(*shape, 3)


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
        tip, axis = _tip_axis(machine, corners.chart, corners.blend(lam, grid), corners.k_c)
        leg_axis = _tip_axis(machine, corners.chart, corners.unblended(lam, grid), corners.k_c)[1]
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

    def __post_init__(self) -> None:
        freeze_fields(self, ("half_width", "x", "a", "b", "k_c"))
        freeze_fields(self, ("tip_deviation_mm", "axis_deviation_deg"))
        freeze_fields(self, ("chart",), np.int64)
        freeze_fields(self, ("reason",), None)

    @property
    def n_moves(self) -> int:
        return len(self.half_width) + 1

    def evaluate(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The rows of ``sigma`` (N,) inside a blend and their tip, tool axis and axis values
        (NaN in the vector chart)."""
        rows, x, c = chart_sum(sigma, self.half_width, self.x, self.a, self.b)
        return (rows, *_pose(self.machine, self.chart[c], x, self.k_c[c]))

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
        return ModeBlends(
            self.machine,
            np.where(keep, self.half_width, 0.0),
            self.chart,
            self.x,
            self.a,
            self.b,
            self.k_c,
            np.where(keep, self.tip_deviation_mm, 0.0),
            np.where(keep, self.axis_deviation_deg, 0.0),
            np.where(keep, self.reason, "narrow"),
        )


def corner_reasons(
    *,
    rapid: np.ndarray,
    arc: np.ndarray,
    tcp: np.ndarray,
    inverse_time: np.ndarray,
    tolerance_mm: np.ndarray,
) -> np.ndarray:
    """Why each of the ``M − 1`` corners keeps its exact stop ("" where it may blend), from
    the moves' ``(M,)`` kind, TCP state, G93 state and path tolerance (NaN: the move ends in
    an exact stop). Checked in the order of `KEPT_REASONS`."""
    before, after = slice(None, -1), slice(1, None)
    checks = [
        ("rapid", rapid[before] | rapid[after]),
        ("exact stop", ~np.isfinite(tolerance_mm[before])),
        ("arc", arc[before] | arc[after]),
        ("tcp switch", tcp[before] != tcp[after]),
        ("feed mode switch", inverse_time[before] != inverse_time[after]),
    ]
    reason = np.full(max(len(rapid) - 1, 0), "", dtype=object)
    for name, hit in reversed(checks):
        reason[hit] = name
    return reason


def _chart_points(
    chart: int, tip: np.ndarray, tool_axis: np.ndarray, q: np.ndarray, k_c: np.ndarray
) -> np.ndarray:
    """Points ``(…, 6)`` in ``chart`` (the vector chart at bases ``k_c``)."""
    out = np.zeros((*tip.shape[:-1], 6))
    if chart == _Q:
        out[..., :5] = q
    elif chart == _TCP:
        out[..., :3], out[..., 3:5] = tip, q[..., 3:]
    else:
        out[..., :3], out[..., 3:] = tip, _sphere_log(k_c, tool_axis)
    return out


# Corners searched at a time (`_searched`): the search's temporaries are ~12 kB a corner, so a
# block bounds them (25 MB) whatever the program's length; each corner's search is its own, so
# the blocks give the same values as one search of all of them.
_SEARCH_BLOCK = 2048


def _blend_tips(machine: Machine, c: _Corners, lam: np.ndarray, ws: np.ndarray) -> np.ndarray:
    """The tips of blends ``c`` of half-widths ``lam`` at parameters ``ws``."""
    return _tip_axis(machine, c.chart, c.blend(lam, ws), c.k_c)[0]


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
) -> tuple[ModeBlends | None, np.ndarray]:
    """The blended corners of a program's path through ``P = M + 1`` points (``tip_mm``,
    ``tool_axis`` ``(P, 3)``, ``q`` ``(P, 5)``, all filled): corner k − 1 blends in
    ``chart[k − 1]`` (`CHARTS`) within ``tip_tolerance_mm[k − 1]`` and ``axis_tolerance_deg``
    where ``reason[k − 1]`` is "" (`corner_reasons`), and is kept otherwise; with why each
    corner is kept (``reason`` with this function's own reasons: "zero-length move", "uneven
    moves", "narrow", "exact stop" where no chart blends). None where no corner blends: the
    path is then the unblended one, bit for bit."""
    reason = np.array(reason, dtype=object)
    k = np.arange(1, len(tip_mm) - 1)
    x, a, b = (np.zeros((len(k), 6)) for _ in range(3))
    for code in (_Q, _TCP, _VECTOR):
        rows = k[(chart == code) & (reason == "")]
        if len(rows):
            around = rows[:, None] + np.arange(-1, 2)
            p = _chart_points(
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
    blend = (reason == "") & (chart != _NONE)
    reason[(reason == "") & ~blend] = "exact stop"
    if not blend.any():
        return None, reason
    turn = np.stack(
        [np.linalg.norm(np.diff(v, n=2, axis=0), axis=-1) for v in (tip_mm, tool_axis)], axis=-1
    )
    corners = _Corners(chart, x, a, b, tool_axis[1:-1], tip_mm[1:-1], turn).subset(blend)
    lam, tips, axis_rad = _searched(machine, corners, tip_tolerance_mm[blend], axis_tolerance_deg)
    half_width, tip_dev, axis_dev = (np.zeros(len(k)) for _ in range(3))
    half_width[blend], tip_dev[blend] = lam, np.where(lam > 0.0, tips, 0.0)
    axis_dev[blend] = np.where(lam > 0.0, np.degrees(axis_rad), 0.0)
    reason[blend & (half_width <= 0.0)] = "narrow"
    for code, per, pose in (
        (_TCP, 1, functools.partial(_tcp_pose, machine)),
        (_Q, REFERENCE_CHORDS, functools.partial(_q_pose, machine)),
    ):
        mine = blend & (chart == code)
        if not mine.any():
            continue
        points = _chart_points(code, tip_mm, tool_axis, q, tool_axis)
        tolerance = np.where(mine, tip_tolerance_mm, 0.0)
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
        machine, half_width, chart, x, a, b, tool_axis[1:-1], tip_dev, axis_dev, reason
    )
    return blends, blends.reason
