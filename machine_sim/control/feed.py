"""Feed timing: a pass timed at tool-tip feed F, sampled at the servo period, with the axis
commands the jerk limiter then follows; with scheduling, a command that keeps every axis
within its velocity, acceleration and jerk limits on every sample.

The planner (``feed_planner = "optimal"``, the default), in the pass's path parameter σ:

1. `sample_pass`: the pass finely sampled, inverse kinematics, the axis path's derivatives
   q', q'', q''' in σ, the tip's rate |r'|, and the joints where it must stop (a C0 or C1
   joint in axis space cannot be passed at any useful speed within the jerk limits).
2. Between stops, the time-optimal σ̇ in the phase plane (`topp`) under the feed
   (|r'| σ̇ ≤ F), 0.999 of the velocity limits, a share η of each axis's acceleration limit
   and a cap from the jerk of the path's own shape, |q'''_k| σ̇³ ≤ γ J_k.
3. The S-curve in time (`timing.smooth_in_time`, width w = max_k A_k / J_k): a rest-to-rest
   profile of bounded tangential jerk. For a program (`smooth_by_feed`) it averages the speed
   along the length of what the feed bounds, summed from the fine samples' chords, and the
   feed's cap in step 2 is the smallest within the average's reach (`_eroded`), so that the
   average keeps the tip within F where F or the rotary axes' share of that length changes.
4. The pass evaluated exactly at the servo samples' σ; the commands are the cubic spline
   through the axis values (`timing.spline_commands`), chunk by chunk with a margin either
   side (`pass_command`: the same values as one spline through the whole pass).
5. Verification (`feasibility.limit_ratios`): finite differences and spline state against
   every limit, chunk by chunk, keeping only the samples over a limit. Where a sample exceeds
   one, the plan is lowered around it (its cap on σ̇ and its η) and steps 2–5 run again, for
   the segments whose plan changed, until none does. A round after the first verifies only
   the stretches whose command changed in shape (each evaluated on its own with the spline's
   margin, not the chunks they meet: what a round finds does not depend on the chunks'
   length); once one finds nothing,
   the chunks of that command not verified yet in the segments timed again are (past a
   stretch the samples follow the same motion a fraction of a cycle later, which can take a
   sample in a short blend over a jerk limit). A path that still exceeds a limit at
   the floor feed is an `InfeasibleScheduleError` naming the sample, axis and limit; so is one
   whose worst excess a round leaves in place or makes worse (`_diverged`: no feed follows it).
6. For a program (`smooth_by_feed`), steps 2–5 once more for its segments at another share η
   of the acceleration limits and S-curve width (`_other_share`: a shorter average where A / J
   is long, with the rotary axes weighted 0.01 mm/deg in the averaged length, the whole
   acceleration limit where it is short), each segment keeping the faster of its two
   feasible plans. The first plan is verified whole only for the segments that
   keep it (its time before that is a lower bound on its time verified).
7. For a program, each feed segment (between two stops) whose one time-optimal
   jerk-limited rest-to-rest profile in σ, within bounds on σ̇, σ̈, σ⃛ from its caps and its
   largest |q'| and |q''| (`_Planner.profile_bounds`), is shorter than its plan is timed as
   that profile, as a rapid is (ruckig, `control.rapid`), verified by steps 4–5 and kept
   where it is faster (`_profiles`): on a move that only starts and stops, the S-curve's
   fixed width ramps for the whole width however small the change of speed.

The plan is σ at the servo samples (8 B a sample): a `TimedPass` evaluates its per-sample
fields on demand, a window at a time (`TimedPass.window`), so that the planner's memory does
not grow with the pass's servo samples beyond that.

The velocity-and-acceleration optimum (η = 1, no jerk) between the same stops is a lower
bound on any feasible timing; it is reported beside the cycle time.

``feed_scheduling = false`` times the pass at F alone, and ``feed_planner = "heuristic"`` by
the first release's schedule (`feed_heuristic`); neither promises a feasible command.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import minimum_filter1d

from machine_sim._arrays import freeze_fields
from machine_sim.control.feasibility import DIFFERENCE_SPAN, FEASIBLE_RTOL, KINDS
from machine_sim.control.feed_heuristic import heuristic_arc_length, unscheduled_time_s
from machine_sim.control.pass_command import (
    PLAN_CHUNK_SAMPLES,
    FirstChunk,
    PassCommand,
    TimedWindow,
    Violations,
)
from machine_sim.control.pass_geometry import PassFunction, PassGeometry, fine_sigma, sample_pass
from machine_sim.control.rapid import RAPID_LIMIT_FRACTION, joint_straight, rapid_sigma
from machine_sim.control.spilled import SpilledSamples
from machine_sim.control.timing import SPLINE_MARGIN_SAMPLES, Limits, smooth_in_time
from machine_sim.control.topp import phase_plane_profile, traversal_time
from machine_sim.errors import InfeasibleScheduleError, ScenarioError, SimulationError
from machine_sim.machine.model import Machine

__all__ = [
    "FEED_FLOOR_MM_S",
    "PLAN_CHUNK_SAMPLES",
    "FeedFunction",
    "PassFunction",
    "Planner",
    "TimedPass",
    "TimedWindow",
    "lower_bound_s",
    "time_pass",
]

Planner = Literal["optimal", "heuristic"]
_TINY = 1e-12  # a derivative below this (per unit σ^k) puts no bound on the rate
# The tip stands still where it moves less than this per unit σ (mm): a piece is one move or
# one interpolation span, so 1e-6 mm a piece is rounding of a point held in place.
_STILL_TIP_MM = 1e-6
# Step 2: the share of each axis's acceleration limit the phase-plane profile may use, and of
# its jerk limit the path's own third derivative may take; the rest is left to the S-curve's
# tangential jerk (about 2 η A / w = 2 η J with w = A / J) and the cross term 3 q'' σ̇ σ̈.
_ETA = 0.5
_GAMMA = 0.3
# Step 5: a sample over a limit by the ratio r lowers its neighbourhood to TARGET / r of it,
# a little below the limit so that the next round does not land just above it again.
_TARGET = 0.97
_MAX_ROUNDS = 60
_RATE_FLOOR = 1e-6  # of a segment's largest feed rate, added where the tip stands still (step 3)
_ETA_FLOOR = 0.02  # below 2 % of its acceleration limit an axis is at rest for all purposes
_NODE_BLOCK = 1 << 16  # fine nodes a block, where a pass-long (M, 5) temporary is not needed
FEED_FLOOR_MM_S = 1.0 / 60.0
"""The slowest feed the planner goes down to, 1 mm/min (the smallest F a controller takes):
a path that exceeds a limit even there cannot be run, and the run says where."""


@dataclass(frozen=True, eq=False)
class TimedPass:
    """One pass sampled at the servo period, in compact form: the plan, σ at the servo samples
    ``(N,)`` and the first sample of each stop-to-stop segment ``(S,)``, with the per-pass
    scalars; the per-sample fields are evaluated on demand from the plan
    (`machine_sim.control.pass_command`), a window at a time (`window`) or, on first access of
    an attribute, for the whole pass.

    Per sample (times from 0, all read-only): ``q``, ``qd``, ``qdd`` are the commanded axis
    positions, velocities and accelerations (mm, rad, per s, per s²), consistent with constant
    jerk in each cycle. ``limit_ratio`` is each sample's largest ratio to a limit, and
    ``binding_axis`` / ``binding_kind`` say which (an index into `Machine.axis_names` and into
    velocity, acceleration, jerk)."""

    sigma: np.ndarray
    segment_starts: np.ndarray
    length_mm: float
    cycle_time_s: float
    cycle_time_unscheduled_s: float
    cycle_time_lower_bound_s: float
    stops: int
    rounds: int
    command: PassCommand = field(repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.sigma, SpilledSamples):  # read-only already, on file
            freeze_fields(self, ("sigma",))
        freeze_fields(self, ("segment_starts",), np.int64)

    @property
    def n_samples(self) -> int:
        return len(self.sigma)

    @property
    def stop_samples(self) -> np.ndarray:
        """``(S + 1,)``: the samples where the pass is at rest (its segments' ends)."""
        return np.append(self.segment_starts, self.n_samples - 1)

    @property
    def chunk_samples(self) -> int:
        """The length of the chunks the command is evaluated in (the whole pass: its length);
        windows on this grid cost no evaluation twice."""
        return self.command.chunk or self.n_samples

    def window(self, i0: int, i1: int) -> TimedWindow:
        """The per-sample fields of samples ``[i0, i1)``, evaluated as the verification did,
        chunk by chunk: the same values as the whole-pass attributes there."""
        n = self.n_samples
        if not (0 <= i0 < i1 <= n):
            raise ValueError(
                f"window [{i0}, {i1}) of a pass of {n} samples: expected 0 <= i0 < i1 <= {n}"
            )
        return self._across_chunks(i0, i1, lambda a, b, i, j: self._chunk(a, b).cut(i, j))

    def span(self, i0: int, i1: int) -> TimedWindow:
        """`window`'s fields evaluated over ``[i0, i1)`` alone (with the spline's margin), not
        over the whole chunks that hold it: equal to `window`'s to rounding, at a fraction of
        its cost on a short span (a split run's choice of its split points reads these)."""
        n = self.n_samples
        if self.command.chunk == 0 or n <= self.command.chunk:
            return self.window(i0, i1)  # one chunk, the pass: evaluated once, held
        return self._across_chunks(
            i0, i1, lambda a, b, i, j: self.command.evaluate(self.sigma, i, j)[0]
        )

    def _across_chunks(
        self, i0: int, i1: int, piece: Callable[[int, int, int, int], TimedWindow]
    ) -> TimedWindow:
        """``piece(a, b, i, j)`` of samples ``[i, j)`` within each chunk ``[a, b)`` that
        ``[i0, i1)`` meets, joined."""
        parts = []
        i = i0
        while i < i1:
            a, b = self.command.chunk_of(self.n_samples, i)
            j = min(b, i1)
            parts.append(piece(a, b, i, j))
            i = j
        return TimedWindow.cat(parts)

    def _chunk(self, a: int, b: int) -> TimedWindow:
        cache = self.__dict__.setdefault("_last_chunk", {})
        if (a, b) not in cache:
            cache.clear()  # one chunk held: windows read in order evaluate each chunk once
            cache[(a, b)] = self.command.evaluate(self.sigma, a, b)[0]
        return cache[(a, b)]

    def seed(self, a: int, b: int, chunk: TimedWindow) -> None:
        """Hold chunk ``[a, b)`` as evaluated already (by the verification's last round)."""
        self.__dict__["_last_chunk"] = {(a, b): chunk}

    @cached_property
    def _whole(self) -> TimedWindow:
        return self.window(0, self.n_samples)

    @property
    def q_start(self) -> np.ndarray:
        """``(5,)``: the axis values at the pass's first sample."""
        return self.window(0, 1).q[0]

    @property
    def q_end(self) -> np.ndarray:
        """``(5,)``: the axis values at the pass's last sample."""
        n = self.n_samples
        return self.window(n - 1, n).q[0]

    @property
    def t_s(self) -> np.ndarray:
        """(N,) s, from 0 (whole pass, evaluated on first access)."""
        return self._whole.t_s

    @property
    def tip_mm(self) -> np.ndarray:
        """(N, 3) mm, workpiece frame (whole pass, evaluated on first access)."""
        return self._whole.tip_mm

    @property
    def tool_axis(self) -> np.ndarray:
        """(N, 3) unit (whole pass, evaluated on first access)."""
        return self._whole.tool_axis

    @property
    def q(self) -> np.ndarray:
        """(N, 5) mm, rad (whole pass, evaluated on first access)."""
        return self._whole.q

    @property
    def qd(self) -> np.ndarray:
        """(N, 5) per s (whole pass, evaluated on first access)."""
        return self._whole.qd

    @property
    def qdd(self) -> np.ndarray:
        """(N, 5) per s² (whole pass, evaluated on first access)."""
        return self._whole.qdd

    @property
    def feed_mm_s(self) -> np.ndarray:
        """(N,) the tip's speed, 0 at the first sample (whole pass, evaluated on first access)."""
        return self._whole.feed_mm_s

    @property
    def limit_ratio(self) -> np.ndarray:
        """(N,) each sample's largest ratio to a limit (whole pass, evaluated on first access)."""
        return self._whole.limit_ratio

    @property
    def binding_axis(self) -> np.ndarray:
        """(N,) the axis of it (whole pass, evaluated on first access)."""
        return self._whole.binding_axis

    @property
    def binding_kind(self) -> np.ndarray:
        """(N,) its kind (velocity, acceleration, jerk) (whole pass, evaluated on first access)."""
        return self._whole.binding_kind


def _empty() -> np.ndarray:
    return np.zeros(0)


@dataclass
class _Segment:
    """The plan of one stop-to-stop segment: its nodes, caps and acceleration shares."""

    nodes: slice
    s: np.ndarray  # path parameter σ from the segment's start
    q1: np.ndarray
    q2: np.ndarray
    x_cap: np.ndarray  # cap on σ̇² (1/s²)
    eta: np.ndarray  # share of each axis's acceleration limit
    x: np.ndarray = field(default_factory=_empty)  # the planned σ̇²
    rapid: bool = False  # a rapid straight in joint space: timed by `rapid_sigma`
    # The share of the velocity, acceleration and jerk limits a rapid is planned at.
    rapid_scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    # σ at its servo samples from the last round (None: to be timed again) and the offset
    # (the σ of the segment's start) it was timed at.
    sigma: np.ndarray | None = None
    offset: float = 0.0
    # The nodes whose σ̇² the last lowering changed (None: the whole segment is new), the
    # S-curve width it was timed at, and from its last timing the stretches ``(R, 2)`` of its
    # servo samples, from its first, whose shape that changed (None: all of them).
    changed_nodes: np.ndarray | None = None
    width: int = 0
    changed_samples: np.ndarray | None = None
    travel: np.ndarray = field(default_factory=_empty)  # a rapid's axis travel ``(5,)``
    # A feed segment timed as one rest-to-rest profile in σ (step 7, `_profiles`): its bounds
    # on σ̇, σ̈ and σ⃛ (`_Planner.profile_bounds`), timed as a rapid is (``rapid`` true).
    profile: tuple[float, float, float] | None = None
    # With `_Planner.smooth_by_feed`: the caps before the feed's erosion and any lowering, and
    # the speed in the averaged length at which each node runs at its feed
    # (`_Planner._feed_within_average`).
    cap0: np.ndarray = field(default_factory=_empty)
    feed_u: np.ndarray = field(default_factory=_empty)
    width_max: int = 1  # the S-curve's widest average for this segment (samples)
    # Which of `_Planner.lengths` the S-curve averages (0: the first plan's, 1: the other
    # share's), and `feed_u` in the other one (swapped with `feed_u` when it is used).
    length_kind: int = 0
    feed_u_other: np.ndarray = field(default_factory=_empty)


@dataclass(frozen=True, eq=False)
class _NodeRates:
    """What the rounds read of a pass's fine samples once the planner has started
    (`_Planner.__init__`): dq/dσ ``(M, 5)`` and |d tip/dσ| ``(M,)`` at each node (and the
    planner's `_Planner.length`). The rest of `PassGeometry` (σ, the axis values, the arc
    length, the jerk cap: 8 values a node) is not held through the rounds."""

    q1: np.ndarray
    tip_rate_mm: np.ndarray


def _feed_rate(geo: PassGeometry | _NodeRates) -> np.ndarray:
    """What the feed bounds at each node, per unit σ: the tip's speed, or where the tip stands
    still (a reorientation about it, as in an R-test) the rotary axes' speed in degrees, so
    that F is then in deg/min, as LinuxCNC reads a move of the rotary axes alone."""
    still = geo.tip_rate_mm < _STILL_TIP_MM
    if not still.any():
        return geo.tip_rate_mm
    rotary_deg = np.degrees(np.linalg.norm(geo.q1[:, 3:], axis=1))  # axes X Y Z, then rotary
    return np.where(still, rotary_deg, geo.tip_rate_mm)


def _smoothing_length(geo: PassGeometry, mm_per_deg: float = 1.0) -> np.ndarray:
    """``(M,)``: the length the S-curve averages with `_Planner.smooth_by_feed`, from the pass's
    start: hypot(tip mm, rotary axes deg · ``mm_per_deg``) of each chord between neighbouring
    fine samples, summed. So the tip's length where the rotary axes barely turn, their degrees
    where the tip stands still (as F reads them then, `_feed_rate`), and smooth through a blend
    from one to the other."""
    rotary_deg = np.degrees(np.linalg.norm(np.diff(geo.q[:, 3:], axis=0), axis=1))
    step = np.hypot(np.diff(geo.s_mm), rotary_deg * mm_per_deg)
    return np.concatenate(([0.0], np.cumsum(step)))


def _trapezoid_length(geo: PassGeometry) -> np.ndarray:
    """``(M,)``: `_smoothing_length` by the trapezoid rule on the fine samples' derivatives
    (hypot of the tip's rate and the rotary axes' in degrees), the last interval before each
    stop at the rate of the node before it (a stop node holds the next piece's rates)."""
    rate = np.hypot(geo.tip_rate_mm, np.degrees(np.linalg.norm(geo.q1[:, 3:], axis=1)))
    step = 0.5 * (rate[1:] + rate[:-1]) * np.diff(geo.sigma)
    last = geo.stop_nodes[1:] - 1  # the interval ending at each stop after the first
    step[last] = rate[last] * np.diff(geo.sigma)[last]
    return np.concatenate(([0.0], np.cumsum(step)))


def _segment_length(
    total: np.ndarray, nodes: slice, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The averaged length ``(K,)`` at the nodes of one segment, from its start, and its rate
    per unit σ ``(K,)`` (its differences on the segment's own nodes ``s``), from the pass's
    `_smoothing_length` ``total``. The rate is the length's own, not the fine samples'
    derivatives: the speed the S-curve averages then covers the length it is scaled to (on a
    raster the derivatives' trapezoid fell 2e-5 short of the chords, and the tip ran that much
    over F). A zero-length move has no rate: `_RATE_FLOOR` of the segment's largest, added to
    both, keeps the length strictly increasing in σ."""
    length = total[nodes] - total[nodes.start]
    rate = np.gradient(length, s) if len(s) > 2 else np.full(len(s), length[-1] / s[-1])
    floor = _RATE_FLOOR * max(float(rate.max()), _TINY)
    return length + floor * s, np.maximum(rate, 0.0) + floor


# `_monotone`: node intervals either side of one where the spline overshot that are made
# linear with it, and the rounds of widening before the whole segment is.
_OVERSHOT_REACH = 1
_OVERSHOT_ROUNDS = 4


def _monotone(sigma: np.ndarray, u_t: np.ndarray, length: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``sigma``, the cubic spline from the averaged length to σ at the samples' lengths
    ``u_t``, made strictly increasing: where the spline overshot between two nodes (the
    length's rate jumps by a large factor within a few fine nodes, as at a narrow blend
    between a move that turns C by 1 000° and one that does not), σ on those node intervals,
    and `_OVERSHOT_REACH` either side, is linear in the length. Linear and cubic agree at the
    nodes, so σ stays increasing across each junction; σ̇ steps there, a local excess the
    rounds lower locally. (The whole segment made linear put such a step at every node: every
    round found new excesses, and a 9-move program's plan grew from 106 s to hours.)"""
    rising = sigma[1:] > sigma[:-1]  # increasing strictly (no temporary of diffs)
    if rising.all():
        return sigma
    last = len(length) - 2  # the last node interval
    marked = np.zeros(last + 1, dtype=bool)
    for _ in range(_OVERSHOT_ROUNDS):
        bad = np.flatnonzero(~rising)
        hit = np.searchsorted(length, np.concatenate((u_t[bad], u_t[bad + 1])), side="right") - 1
        before = marked.copy()
        for offset in range(-_OVERSHOT_REACH, _OVERSHOT_REACH + 1):
            marked[np.clip(hit + offset, 0, last)] = True
        for j in np.flatnonzero(marked & ~before):  # those linear already stay as they are
            i0, i1 = np.searchsorted(u_t, length[j : j + 2])
            sigma[i0:i1] = np.interp(u_t[i0:i1], length, s)
        rising = sigma[1:] > sigma[:-1]
        if rising.all():
            return sigma
    return np.interp(u_t, length, s)  # piecewise linear throughout


# With `_Planner.smooth_by_feed`, the share of F the averaged speed is planned below it: the
# S-curve's discretization, the rescaling of its samples to the exact length (5e-6 measured)
# and the cubic spline from that length to σ, put the tip up to 2.3e-5 over the plan where
# the rotary axes' share of the length changes fast (tests/test_feed_blend_speed.py); 1e-4
# keeps it within F (the 1e-6) at 0.01 % of the cycle.
_FEED_MARGIN = 1e-4
_EROSION_BINS = 16  # bins of the length a reach spans, in `_eroded`


def _eroded(values: np.ndarray, length: np.ndarray, reach: float) -> np.ndarray:
    """``(K,)``: each of ``values`` ``(K,)`` lowered to the smallest within ``reach`` of it along
    ``length`` ``(K,)`` (non-decreasing), or less: the nodes are binned along it by a sixteenth
    of the reach, and each takes the smallest of the bins that reach, one more either side, can
    touch (no node-by-node table of neighbours)."""
    if not np.isfinite(reach) or reach <= 0.0 or len(values) < 2:
        return values
    step = reach / _EROSION_BINS
    bins = np.floor((length - length[0]) / step).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
    low = np.full(int(bins[-1]) + 1, np.inf)
    low[bins[starts]] = np.minimum.reduceat(values, starts)
    low = minimum_filter1d(low, size=2 * _EROSION_BINS + 3, mode="nearest")
    return np.minimum(values, low[bins])


def _rate_caps(
    geo: PassGeometry, lim: Limits, feed_mm_s: float | np.ndarray, jerk: bool
) -> np.ndarray:
    """The cap on σ̇² at every node from the feed, the velocity limits and, with ``jerk``, the
    path's own jerk (step 2; `PassGeometry.jerk_cap`: of d³q/dσ³, or for a program of the
    motion at a constant tip speed, free of the parameter's own changes of rate). With
    ``jerk`` (the plan, not the bound) the velocity limits are planned at
    `RAPID_LIMIT_FRACTION` of themselves, as a rapid's are: a plan at the limit itself left
    the command spline 2-4e-6 over it where the S-curve meets the plateau, and each round's
    lowering moved that sample 34 cycles on, until the rounds ran out (a 62 mm G1 at F1500
    against X's 20 mm/s, contour seed 0 at the LinuxCNC-like limits)."""
    rate = _feed_rate(geo)
    v = lim.v * (RAPID_LIMIT_FRACTION if jerk else 1.0)
    with np.errstate(divide="ignore"):
        cap = ((v / np.maximum(np.abs(geo.q1), _TINY)) ** 2).min(axis=1)
        cap = np.minimum(cap, (feed_mm_s / np.maximum(rate, _TINY)) ** 2)
        if jerk:
            cap = np.minimum(cap, geo.jerk_cap)
    return cap


def lower_bound_s(geo: PassGeometry, lim: Limits, feed_mm_s: float | np.ndarray) -> float:
    """The velocity-and-acceleration optimum between the pass's stops (module docstring);
    a rapid's nodes take feed ∞ (only the joints bound them)."""
    cap = _rate_caps(geo, lim, feed_mm_s, jerk=False)
    total = 0.0
    for sl in geo.segments():
        s = geo.sigma[sl] - geo.sigma[sl.start]
        a = np.broadcast_to(lim.a, (len(s), len(lim.a)))
        x = phase_plane_profile(s, geo.q1[sl], geo.q2[sl], a, cap[sl])
        total += float(traversal_time(s, x)[-1])
    return total


def _s_curve_width(lim: Limits, dt_s: float) -> int:
    """The S-curve's widest average in servo cycles, w = max_k A_k / J_k (step 3)."""
    return max(1, round(float(np.max(lim.a / lim.j)) / dt_s))


class _Planner:
    """Steps 2–5 for one pass (module docstring)."""

    def __init__(
        self,
        path: PassFunction,
        geo: PassGeometry,
        machine: Machine,
        lim: Limits,
        feed_mm_s: float | np.ndarray,
        dt_s: float,
        rapid_nodes: np.ndarray | None = None,
        smooth_by_feed: bool = False,
        chunk_samples: int = PLAN_CHUNK_SAMPLES,
        *,
        chord_length: bool = True,
    ) -> None:
        self.path, self.machine, self.lim, self.dt_s = path, machine, lim, dt_s
        fine = (geo.sigma, geo.q, geo.pole_clearance_rad)
        self.evaluator = PassCommand.of(path, machine, lim, dt_s, fine, chunk_samples)
        self.retimed: list[int] = []  # the segments the last `command` timed again
        self.smooth_by_feed = smooth_by_feed
        # The lengths the S-curve may average (one value a fine node), with `smooth_by_feed`:
        # the first plan's, and the other share's (`_other_share`, `_OTHER_MM_PER_DEG`).
        self.lengths: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))
        if smooth_by_feed:
            first = _smoothing_length(geo) if chord_length else _trapezoid_length(geo)
            other = _smoothing_length(geo, _OTHER_MM_PER_DEG) if chord_length else first
            self.lengths = (first, other)
        self.width = _s_curve_width(lim, dt_s)
        cap = _rate_caps(geo, lim, feed_mm_s, jerk=True)
        self.segments = []
        for sl in geo.segments():
            s = geo.sigma[sl] - geo.sigma[sl.start]
            eta = np.full(len(s), _ETA)
            seg = _Segment(sl, s, geo.q1[sl], geo.q2[sl], cap[sl].copy(), eta)
            seg.width_max = self.width
            # A segment of rapids alone (its end node belongs to the move after), straight in
            # joint space: the joints' own time-optimal profile (`machine_sim.control.rapid`).
            if rapid_nodes is not None and bool(np.all(rapid_nodes[sl][:-1])):
                seg.rapid = joint_straight(geo.q[sl])
                seg.travel = geo.q[sl.stop - 1] - geo.q[sl.start]
            elif smooth_by_feed:
                seg.cap0 = seg.x_cap.copy()
                seg.feed_u = self._feed_speed(seg, geo, feed_mm_s, self.lengths[0])
                seg.feed_u_other = self._feed_speed(seg, geo, feed_mm_s, self.lengths[1])
                self._feed_within_average(seg)
            self.segments.append(seg)
        self.geo: PassGeometry | _NodeRates = _NodeRates(geo.q1, geo.tip_rate_mm)

    def _feed_speed(
        self,
        seg: _Segment,
        geo: PassGeometry,
        feed_mm_s: float | np.ndarray,
        total: np.ndarray,
    ) -> np.ndarray:
        """``(K,)``: the speed in the averaged length ``total`` (`_smoothing_length`) at which
        each node of a segment runs at its feed, `_FEED_MARGIN` below it."""
        _, rate = _segment_length(total, seg.nodes, seg.s)
        feed = np.array(
            np.broadcast_to(np.asarray(feed_mm_s, dtype=float), geo.sigma.shape)[seg.nodes]
        )
        # The end node, a stop, holds the next move's F, which bounds no interval of this
        # segment: its own is the last interval's. (Taken as it was, a next move's F of 0.14
        # mm/min ran the last interval of a move at F307 at it: 200 s became 39 000 s.)
        if len(feed) > 1:
            feed[-1] = feed[-2]
        # A node bounds the intervals either side of it: where F changes, both moves' F.
        feed = np.minimum(feed, np.minimum(np.r_[feed[:1], feed[:-1]], np.r_[feed[1:], feed[-1:]]))
        # What the feed bounds (`_feed_rate`), as the chords measure it, like the length.
        sl = seg.nodes
        tip = geo.s_mm[sl] - geo.s_mm[sl.start]
        bounded = _segment_length(tip, slice(0, len(tip)), seg.s)[1]
        if np.any(geo.tip_rate_mm[sl] < _STILL_TIP_MM):
            rotary_deg = np.degrees(np.linalg.norm(np.diff(geo.q[sl, 3:], axis=0), axis=1))
            rotary = np.concatenate(([0.0], np.cumsum(rotary_deg)))
            turn = _segment_length(rotary, slice(0, len(rotary)), seg.s)[1]
            bounded = np.where(geo.tip_rate_mm[sl] < _STILL_TIP_MM, turn, bounded)
        with np.errstate(divide="ignore", invalid="ignore"):
            at_feed = feed * (1.0 - _FEED_MARGIN) * rate / np.maximum(bounded, _TINY)
        at_feed[-1] = at_feed[-2]  # the end node holds the next piece's rates and F: a stop
        return at_feed

    def _feed_within_average(self, seg: _Segment) -> None:
        """With `smooth_by_feed`, the segment's caps (`_Segment.cap0`) with the feed's lowered so
        that the S-curve's average keeps the tip within the feed: each node's speed in the
        averaged length capped by the smallest speed at which any node within the average's
        reach in time runs at its feed (`_Segment.feed_u`). The S-curve's sample at t averages
        the speeds of [t − w, t], which the plan reaches within w of each other: an average of
        speeds each within the cap of every place it reaches is within the cap there too.
        Without it, where the rotary axes' share of the averaged length or F changes along the
        path, the average would carry a neighbour's higher speed into a place that allows less.

        The reach in time is the plan's before the lowering (its phase-plane profile at the
        segment's η, under the caps before the erosion), with the segment's widest average
        (`_Segment.width_max`): the lowered plan is nowhere faster, so it reaches no farther."""
        seg.x_cap = seg.cap0.copy()
        self._plan(seg)
        t = traversal_time(seg.s, seg.x)
        seg.x = _empty()  # planned again under the caps eroded
        if not np.isfinite(t[-1]):
            return  # a stall: `_segment_sigma` names it
        _, rate = self._averaged_length(seg)
        reach = (seg.width_max + _CHANGE_SLACK_SAMPLES) * self.dt_s
        eroded = _eroded(seg.feed_u, t, reach)
        seg.x_cap = np.minimum(seg.cap0, (eroded / rate) ** 2)

    def _plan(self, seg: _Segment) -> None:
        a_lim = seg.eta[:, None] * self.lim.a
        seg.x = phase_plane_profile(seg.s, seg.q1, seg.q2, a_lim, seg.x_cap)

    def _width(self, seg: _Segment) -> int:
        """The S-curve's width in cycles for one segment: an axis whose acceleration steps by
        at most Δ_k across the average gets a jerk of about Δ_k / w, so w = max_k Δ_k / J_k
        with Δ_k twice the segment's peak |q̈_k| (a full reversal) keeps it within J_k."""
        u = np.diff(seg.x) / (2.0 * np.diff(seg.s))  # σ̈ on each interval
        # The peak over the nodes a block at a time: (M, 5) temporaries of a long segment
        # are not made whole (a largest value is the same however the nodes are grouped).
        peak = np.zeros(len(self.lim.a))
        for a in range(0, len(u), _NODE_BLOCK):
            b = min(a + _NODE_BLOCK, len(u))
            acc = np.abs(seg.q1[a:b] * u[a:b, None] + seg.q2[a:b] * seg.x[a:b, None])
            peak = np.maximum(peak, acc.max(axis=0))
        cycles = float(np.max(2.0 * peak / self.lim.j)) / self.dt_s
        return int(np.clip(np.ceil(cycles), 1, seg.width_max))

    def _servo_sigma(self) -> tuple[np.ndarray, np.ndarray]:
        """σ at the servo samples, and the first sample of each segment (the stop it shares
        with the segment before). A segment's samples are kept from the round before unless
        its plan changed (``seg.sigma`` None)."""
        parts: list[np.ndarray] = []
        starts: list[int] = []
        lengths: list[int] = []
        offset, n = 0.0, 0
        self.retimed = []
        for k, seg in enumerate(self.segments):
            if seg.sigma is None or seg.offset != offset:
                if seg.offset != offset:
                    seg.changed_nodes = None
                seg.sigma = self._segment_sigma(seg)
                seg.sigma += offset
                seg.offset = offset
                seg.changed_nodes = None
                self.retimed.append(k)
            sigma = seg.sigma[1:] if parts else seg.sigma
            lengths.append(len(seg.sigma))
            starts.append(max(n - 1, 0))
            parts.append(sigma)
            n += len(sigma)
            offset = float(sigma[-1])
        whole = np.concatenate(parts)
        del parts
        # Each segment's samples held as a view of the pass's (the same values: a segment's
        # first is the stop it shares with the one before), not a second copy of them.
        for seg, first, count in zip(self.segments, starts, lengths, strict=True):
            seg.sigma = whole[first : first + count]
        return whole, np.array(starts)

    def changed_ranges(self, starts: np.ndarray, n: int) -> list[tuple[int, int]]:
        """The sample ranges of the pass (``n`` samples, segments from ``starts``) whose command
        the last `command` changed in shape, with the reach of the verification either side
        (`_REVERIFY_REACH`): a retimed segment's `_Segment.changed_samples`, or all of it.

        Past such a stretch a segment's samples follow the same motion as the round before,
        shifted in time by what the stretch gained or lost and scaled by the round-off of its
        length (`timing.smooth_in_time`): the rounds verify only the stretches, and
        `_feasible_command` the rest of the segments timed again once they pass."""
        ends = [*starts[1:].tolist(), n - 1]
        out: list[tuple[int, int]] = []
        for k in self.retimed:
            first, last = int(starts[k]), ends[k]
            runs = self.segments[k].changed_samples
            if runs is None:
                runs = np.array([[0, last - first + 1]])
            for lo, hi in (runs + first).tolist():
                out.append((max(lo - _REVERIFY_REACH, 0), min(hi + _REVERIFY_REACH, n)))
        return out

    def _changed_samples(self, seg: _Segment, t: np.ndarray, width: int) -> np.ndarray | None:
        """The stretches ``(R, 2)`` of a segment's servo samples (from its first) whose shape
        the last lowering (`_Segment.changed_nodes`, at the node times ``t``) changes, timed at
        the S-curve ``width``; None where all of them may (a new segment, another width, a
        rapid, or no node changed at all).

        σ̇ between nodes is interpolated from the two either side, the S-curve averages it over
        ``width`` samples after each, and the arc length sums it: the samples from the one
        before the first changed interval to ``width`` after the last take the change, and
        those after, the same motion shifted (`changed_ranges`)."""
        nodes = seg.changed_nodes
        if nodes is None or len(nodes) == 0 or width != seg.width:
            return None
        m = len(t)
        t_lo = t[np.maximum(nodes - 1, 0)]
        t_hi = t[np.minimum(nodes + 1, m - 1)]
        lo = np.floor(t_lo / self.dt_s).astype(np.int64) - _CHANGE_SLACK_SAMPLES
        hi = np.ceil(t_hi / self.dt_s).astype(np.int64) + width + _CHANGE_SLACK_SAMPLES
        # Merge the overlapping stretches (the nodes are sorted, so are lo and hi).
        reach = np.maximum.accumulate(hi)
        new = np.ones(len(lo), dtype=bool)
        new[1:] = lo[1:] > reach[:-1]
        first = np.flatnonzero(new)
        last = np.append(first[1:] - 1, len(lo) - 1)
        return np.stack((np.maximum(lo[first], 0), reach[last]), axis=1)

    def _segment_sigma(self, seg: _Segment) -> np.ndarray:
        """σ at the servo samples of one segment, from its start (steps 2–3)."""
        if seg.rapid:
            return self._rapid_sigma(seg)
        if not len(seg.x):
            self._plan(seg)  # planned on first use: the heuristic never needs it
        averaged = self._averaged_length(seg) if self.smooth_by_feed else None
        t = self._node_times(seg, averaged)
        if not np.isfinite(t[-1]):
            raise ScenarioError("feed timing: the speed profile stalls (zero speed inside a pass)")
        width = self._width(seg)
        seg.changed_samples = self._changed_samples(seg, t, width)
        seg.width = width
        return self._smoothed(seg, t, width, averaged)

    def _averaged_length(self, seg: _Segment) -> tuple[np.ndarray, np.ndarray]:
        """With `smooth_by_feed`: the length the S-curve averages at the segment's nodes and
        its rate per σ (`_segment_length` of the segment's `lengths` kind)."""
        return _segment_length(self.lengths[seg.length_kind], seg.nodes, seg.s)

    def _node_times(
        self, seg: _Segment, averaged: tuple[np.ndarray, np.ndarray] | None
    ) -> np.ndarray:
        """The time at each node of the segment's profile ``seg.x``: in σ (speed linear in time
        between nodes, `traversal_time`), or with `smooth_by_feed` in the averaged length that
        the S-curve integrates (`_smoothed`), so that the speed interpolated between the node
        times covers each node interval's length exactly. Timed in σ, the speed in the length
        (its rate times σ̇) interpolated over σ's times covered less than the length where the
        rate changes between nodes, and the S-curve's scaling to the segment's length
        (`smooth_in_time`) made that up by running the whole segment faster: a contour of G1
        sides and tangent arcs (`generate.contour_program`) ran its sides 0.11 % and up to
        0.29 % over F. ``averaged``: `_averaged_length` with `smooth_by_feed`, else None."""
        if averaged is None:
            return traversal_time(seg.s, seg.x)
        length, rate = averaged
        return traversal_time(length, rate**2 * seg.x)

    def _smoothed(
        self,
        seg: _Segment,
        t: np.ndarray,
        width: int,
        averaged: tuple[np.ndarray, np.ndarray] | None,
    ) -> np.ndarray:
        """Step 3 for one segment: σ at the servo samples of its profile ``seg.x`` at times
        ``t``, the S-curve averaging σ̇ in time, or with `smooth_by_feed` the speed of what the
        feed bounds (`_feed_rate`: the tip's, in mm) and σ of that length by a cubic spline.

        A program's σ runs one move a unit: moves of different lengths give the tip different
        rates r' per σ, which change across each blend within a few milliseconds at the feed.
        Averaged in σ over the S-curve's width (up to 0.1 s, several such moves), σ̇ no longer
        follows r': the tip speed r' σ̇ then swings above and below the feed, and the axes'
        jerk with it. Averaged in the feed's own length, the speed stays within the feed and
        the axes' motion is the path's geometry at that speed. ``averaged``: as
        `_node_times`."""
        if averaged is None:
            return smooth_in_time(t, np.sqrt(seg.x), self.dt_s, width, float(seg.s[-1]))
        # The length from the fine samples' chords (`_smoothing_length`), not the trapezoid
        # rule on their derivatives: where two blends meet inside a short move the rates'
        # second derivative jumps, and the trapezoid's error there put single-sample spikes of
        # up to 6x the jerk limit into the command (a 273-move raster, trunnion_ac).
        length, rate = averaged
        u_t = smooth_in_time(t, rate * np.sqrt(seg.x), self.dt_s, width, float(length[-1]))
        sigma = CubicSpline(length, seg.s)(u_t)
        sigma[0], sigma[-1] = 0.0, float(seg.s[-1])
        return _monotone(sigma, u_t, length, seg.s)

    def _rapid_sigma(self, seg: _Segment) -> np.ndarray:
        seg.changed_samples = None
        span = float(seg.s[-1])
        if seg.profile is not None:
            return _profile_sigma(span, seg.profile, self.dt_s, seg.rapid_scale)
        return rapid_sigma(span, seg.travel, self.lim.as_tuple(), self.dt_s, seg.rapid_scale)

    def profile_bounds(self, seg: _Segment) -> tuple[float, float, float] | None:
        """Step 7: the bounds on σ̇, σ̈ and σ⃛ of one rest-to-rest profile through a feed
        segment, or None where it has none: σ̇ within the smallest of its caps (`_Segment.cap0`:
        the feed, the velocity limits and the path's own jerk) and within each axis's
        acceleration limit as q″ σ̇²; σ̈ and σ⃛ within each axis's acceleration and jerk
        limits as q′ σ̈ and q′ σ⃛, at the largest |q′| and |q″| of the segment. The two nodes at
        either end (a stop's one-sided derivatives) are left out; what the cross terms add, the
        rounds lower (`lower_around`, as for a rapid)."""
        if len(seg.s) < 2 * _PROFILE_END_NODES + 2 or not len(seg.cap0):
            return None
        inner = slice(_PROFILE_END_NODES, len(seg.s) - _PROFILE_END_NODES)
        q1 = np.abs(seg.q1[inner]).max(axis=0)
        q2 = np.abs(seg.q2[inner]).max(axis=0)
        with np.errstate(divide="ignore"):
            x_max = min(
                float(np.min(seg.cap0[inner])),
                float(np.min(self.lim.a / np.maximum(q2, _TINY))),
            )
            acc = float(np.min(self.lim.a / np.maximum(q1, _TINY)))
            jerk = float(np.min(self.lim.j / np.maximum(q1, _TINY)))
        if not (0.0 < x_max < np.inf and 0.0 < acc < np.inf and 0.0 < jerk < np.inf):
            return None
        speed = float(np.sqrt(x_max)) * (1.0 - _FEED_MARGIN)
        # No profile sampled every cycle uses more than its speed within a cycle, or that
        # acceleration within a cycle: a segment that hardly moves an axis (q′ ~ 1e-10) had
        # bounds of 1e13 and more, which ruckig's solver cannot take (property seed 1036).
        acc = min(acc, speed / self.dt_s)
        return speed, acc, min(jerk, acc / self.dt_s)

    def command(self) -> tuple[np.ndarray, np.ndarray]:
        """Step 3: σ at the servo samples and each segment's first sample; the pass is
        evaluated there by `evaluator` (step 4)."""
        return self._servo_sigma()

    def lower_around(self, sigma: np.ndarray, starts: np.ndarray, over: Violations) -> bool:
        """Step 5: lower the plan around every sample over a limit (``over``, of the servo
        samples ``sigma`` whose segments start at ``starts``). False when nothing could be
        lowered any more (every cap there at the floor)."""
        worst_of = over.worst_by_kind  # (V, 3): the worst axis of each kind
        bad = over.samples
        ends = [*starts[1:].tolist(), len(sigma) - 1]
        lowered_any = False
        for k, seg in enumerate(self.segments):
            # A third difference at sample i spans i − 3 … i: a sample up to three cycles
            # past a stop may be the segment before's doing, so both segments take it.
            first, last = int(starts[k]), ends[k] + DIFFERENCE_SPAN
            in_seg = (bad >= first) & (bad <= last)
            mine = bad[in_seg]
            if len(mine) == 0:
                continue
            worst = worst_of[in_seg]
            seg.sigma = None  # its plan changes: its samples are timed again
            if seg.rapid:
                # Each of the rapid's limits lowered by what its worst sample asks of it.
                r = worst.max(axis=0)
                exceeded = r > 1.0 + FEASIBLE_RTOL
                new_scale = np.where(exceeded, seg.rapid_scale * _TARGET / r, seg.rapid_scale)
                new_scale = np.maximum(new_scale, _ETA_FLOOR)
                lowered_any |= bool(np.any(new_scale < seg.rapid_scale * (1.0 - 1e-9)))
                seg.rapid_scale = new_scale
                continue
            s_bad = np.clip(sigma[mine] - sigma[first], 0.0, float(seg.s[-1]))
            fx, fe = self._factors(seg, s_bad, worst)
            # The floor in what the feed bounds: 1 mm/min of the tip, or 1 deg/min of the
            # rotary axes where the tip stands still (a TCP move of the rotary axes alone).
            # (Also holding the rotary axes to 1 deg/min everywhere turned property seed
            # 2061's error in mode vector into a result, but let seed 2126 in mode axis
            # lower its first plan to 500 s before the planner's fallback: 26 s against 8 s
            # of planning, for the same cycle.)
            floor = (FEED_FLOOR_MM_S / np.maximum(_feed_rate(self.geo)[seg.nodes], _TINY)) ** 2
            new_cap = np.maximum(np.minimum(seg.x_cap, seg.x * fx), np.minimum(floor, seg.x_cap))
            new_eta = np.maximum(seg.eta * fe, _ETA_FLOOR)
            lowered_any |= bool(np.any(new_cap < seg.x_cap * (1.0 - 1e-9)))
            lowered_any |= bool(np.any(new_eta < seg.eta * (1.0 - 1e-9)))
            seg.x_cap, seg.eta = new_cap, new_eta
            x_before = seg.x
            self._plan(seg)
            seg.changed_nodes = np.flatnonzero(seg.x != x_before)
        return lowered_any

    def _factors(
        self, seg: _Segment, s_bad: np.ndarray, r: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per node: the factor on σ̇² and on η that the samples over a limit ask for.

        A ratio r of velocity scales with σ̇, of acceleration with σ̇² (and η), of jerk with
        σ̇³ (and η σ̇): each asks for TARGET / r of its own measure."""
        r = np.maximum(r, _TINY)  # a ratio of 0 (an axis at rest) asks for nothing
        want_x = np.minimum((_TARGET / r[:, 0]) ** 2, _TARGET / r[:, 1])
        want_x = np.minimum(np.minimum(want_x, (_TARGET / r[:, 2]) ** (2.0 / 3.0)), 1.0)
        want_e = np.minimum(1.0, np.minimum(_TARGET / r[:, 1], _TARGET / r[:, 2]))
        # The nodes within reach of each sample, as (node, sample) pairs: the nodes are sorted,
        # so each sample's are one run of them, not a (nodes × samples) table.
        reach = None
        if self.smooth_by_feed:
            lo, count = self._reach(seg, s_bad)
        else:
            # A sample's plan reaches as far as the S-curve averages: what σ covers in w
            # cycles at the segment's fastest σ̇ (found with a margin, then held to the exact
            # test |s − s_bad| ≤ reach).
            spacing = float(seg.s[1] - seg.s[0])
            reach = float(np.sqrt(seg.x.max())) * seg.width_max * self.dt_s + spacing
            margin = reach + 4.0 * np.spacing(max(float(seg.s[-1]), 1.0))
            lo = np.searchsorted(seg.s, s_bad - margin, side="left")
            count = np.searchsorted(seg.s, s_bad + margin, side="right") - lo
        sample = np.repeat(np.arange(len(s_bad)), count)
        node = np.repeat(lo - np.cumsum(count) + count, count) + np.arange(int(count.sum()))
        if reach is not None:
            within = np.abs(seg.s[node] - s_bad[sample]) <= reach
            node, sample = node[within], sample[within]
        fx, fe = np.ones(len(seg.s)), np.ones(len(seg.s))
        np.minimum.at(fx, node, want_x[sample])
        np.minimum.at(fe, node, want_e[sample])
        return fx, fe

    def _reach(self, seg: _Segment, s_bad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """With `smooth_by_feed`: the first node within reach of each of the samples at
        ``s_bad`` (σ in the segment) and how many there are. The reach is along the length the
        S-curve averages (`_segment_length`, mm: the tip's at the feed), what its widest
        average (w cycles) spans at the segment's fastest speed in it, and one node more
        either side: a lowered plan is nowhere faster, so it reaches no farther.

        (It was in σ, what the fastest σ̇ covers in w cycles. But a program's σ runs one move
        a unit, and a short move's σ̇ is many times a long one's at the same feed: one excess
        at a blend between the two lowered 40 mm of the long move to half its feed for 3.4 s,
        at each of the contour's 12 mm links into its 58 mm sides, and the blended contour ran
        slower than its exact stops: 446.5 s against 438.4 s, now 411.4 s.)"""
        along, rate = self._averaged_length(seg)
        reach = float(np.max(rate * np.sqrt(seg.x))) * seg.width_max * self.dt_s
        at = np.interp(s_bad, seg.s, along)
        lo = np.maximum(np.searchsorted(along, at - reach, side="left") - 1, 0)
        hi = np.minimum(np.searchsorted(along, at + reach, side="right") + 1, len(along))
        return lo, hi - lo


# A round whose worst sample is within this of the last round's (σ), over its limit at least
# this share of the last round's ratio, and past `_DIVERGED_RATIO`, ends the rounds
# (`_diverged`): a lowering cuts an excess of 100 at least 100-fold where the plan governs it.
_DIVERGED_SIGMA = 1.0
_DIVERGED_SHARE = 0.5
_DIVERGED_RATIO = 100.0


def _diverged(
    worst: tuple[int, int, int, float],
    at: float,
    last: tuple[tuple[int, int, int, float], float],
) -> bool:
    """Whether lowering the plan left its worst excess where it was, or made it worse: the
    axis and kind of the last round's worst, within `_DIVERGED_SIGMA` of it, at least
    `_DIVERGED_SHARE` of its ratio and over `_DIVERGED_RATIO`. Such a path cannot be followed
    at any feed. Lowered, a C that turns by 180° where mode mi's tool axis crosses the pole
    went from 1e4 to 7e5 times its jerk limit in two rounds while the plan grew from 6 s to an
    hour (property seed 2116), and a jump of C stayed at 7 414 times its limit while the plan
    grew from 58 s to 2 100 s (seed 2092); both would have gone on for hours."""
    (_, axis, kind, ratio), last_at = last
    return (
        worst[1] == axis
        and worst[2] == kind
        and abs(at - last_at) <= _DIVERGED_SIGMA
        and worst[3] > _DIVERGED_RATIO
        and worst[3] >= _DIVERGED_SHARE * ratio
    )


def _infeasible(
    over: Violations,
    machine: Machine,
    lim: Limits,
    sigma: np.ndarray,
    *,
    grew: float | None = None,
) -> InfeasibleScheduleError:
    """The error at the worst sample, with its path parameter (``sigma``: the samples' σ), so
    that a program's run can name the move and line (`run.time_passes`); ``grew``: how many
    times the excess grew when the plan was lowered (`_diverged`)."""
    i, k, d, ratio = over.worst()
    unit = ("mm" if machine.is_linear[k] else "rad") + ("/s", "/s²", "/s³")[d]
    limit = float(lim.as_tuple()[d][k])
    return InfeasibleScheduleError(
        i,
        machine.axis_names[k],
        KINDS[d],
        ratio,
        limit,
        unit,
        FEED_FLOOR_MM_S,
        sigma=float(sigma[i]),
        grew=grew,
    )


# Around a stretch whose command changed, the samples whose verification may change: the
# spline's margin and the reach of a third difference.
_REVERIFY_REACH = SPLINE_MARGIN_SAMPLES + DIFFERENCE_SPAN
# Servo samples added either side of a stretch of a segment whose shape a lowering changed
# (`_Planner._changed_samples`), beyond the interpolation and the S-curve's width: the rounding
# of a node's time to a sample and the samples the S-curve's padding drops.
_CHANGE_SLACK_SAMPLES = 4


_Feasible = tuple[np.ndarray, np.ndarray, int, FirstChunk | None]


def _feasible_command(
    planner: _Planner,
    *,
    resume: bool = False,
    pending: frozenset[int] = frozenset(),
    provisional: bool = False,
) -> tuple[_Feasible, frozenset[int]]:
    """Steps 3–5 until no sample exceeds a limit: the servo samples' σ, the segments' first
    samples, the rounds, and the first chunk's evaluation from the last verification; and the
    segments not verified whole yet (none unless ``provisional``).

    The first round verifies the whole command chunk by chunk, keeping only the violations;
    each round after it only the stretches whose command the lowering changed
    (`_Planner.changed_ranges`; in a pass of several chunks evaluated as stretches,
    `_stretch_violations`, not the chunks they meet). Once such a round finds nothing, the
    chunks of the same command not verified yet are verified in each segment timed again
    since its samples were last verified all (past a stretch the samples move in time by a
    fraction of a cycle, which can take a sample in a short blend over a limit); the other
    segments' samples are the same σ, verified within the limits before. Any sample found
    over a limit there starts the rounds again from it. So the command returned is verified
    whole, chunk by chunk.

    ``resume``: the planner's command was feasible, and the segments whose σ it has dropped
    (`_Segment.sigma` None) were planned anew since: the first round verifies those whole,
    and the segments in ``pending`` (left unverified by a provisional plan) with them.

    ``provisional``: return once the rounds' stretches find nothing, before the rest of the
    segments timed again is verified, with those segments: a plan whose time `_other_share`
    compares first, and verifies (``pending``) only if it keeps it."""
    lim = planner.lim
    rounds = 1
    sigma, starts = planner.command()
    last: tuple[tuple[int, int, int, float], float] | None = None  # the last round's worst
    ranges: list[tuple[int, int]] | None = None  # the first round: all of it
    rest = True  # this verification completes the command's (the first round's does)
    unverified: set[int] = set()  # segments timed again since all their samples were verified
    if resume:
        unverified.update(planner.retimed)
        unverified.update(pending)
        ranges, rest = _segment_ranges(sorted(unverified), starts, len(sigma)), False
    verified: set[int] = set()  # the chunks of this command verified within the limits
    first = None
    stretches = False  # this round verifies the stretches a lowering changed, not chunks
    while True:
        if stretches:
            assert ranges is not None
            over, first_now, evaluated = _stretch_violations(planner.evaluator, sigma, ranges)
        else:
            over, first_now, evaluated = planner.evaluator.violations(
                sigma, ranges, frozenset(verified)
            )
        first = first_now if first_now is not None else first
        covered = verified | set(evaluated)
        unverified -= _verified_segments(planner, unverified, starts, sigma, covered, over)
        if not len(over):
            if rest or not unverified:
                return (sigma, starts, rounds, first), frozenset()
            if provisional and not rest:
                return (sigma, starts, rounds, first), frozenset(unverified)
            verified = covered
            ranges = _segment_ranges(sorted(unverified), starts, len(sigma))
            rest, stretches = True, False  # the same command, the rest of the segments retimed
            continue
        worst = over.worst()
        if last is not None and _diverged(worst, float(sigma[worst[0]]), last):
            raise _infeasible(over, planner.machine, lim, sigma, grew=worst[3] / last[0][3])
        last = (worst, float(sigma[worst[0]]))
        if rounds == _MAX_ROUNDS or not planner.lower_around(sigma, starts, over):
            break
        sigma, starts = planner.command()
        rounds += 1
        unverified.update(planner.retimed)
        ranges = planner.changed_ranges(starts, len(sigma))
        rest, verified, first, stretches = False, set(), None, True
    raise _infeasible(over, planner.machine, lim, sigma)


# `_other_share`: a program's segments planned again at another share η of the acceleration
# limits and S-curve width, where the S-curve averages over more than `_LIGHT_FROM_S` ...
_ETA_LIGHT = 0.1
# ... (the corners' slowdowns last a few milliseconds: a 0.2-1 mm move at 25 mm/s), and
# otherwise at the whole of them, the average up to `_FULL_WIDTHS` times A / J.
_LIGHT_FROM_S = 0.02
_ETA_FULL = 1.0
_FULL_WIDTHS = 3
# ... and with the rotary axes weighted this much in the averaged length (mm/deg; the first
# plan's 1 mm/deg): the tip's own length where the tip moves. Where the tip's share of the
# length changes along a move (a joint-straight move in mode axis, the rotary axes' turn
# from move to move of a TCP raster), the feed's erosion (`_eroded`) caps each node at the
# smallest feed speed within the average's reach, and at 1 mm/deg that held a raster's rows
# 3-5 % below F (long_finishing_program(2, seed=1), trunnion_ac: 140.43 -> 138.67 s); where
# the rotary axes turn fast while the tip moves little (five_axis_demo's reorientations) the
# first plan's weight smooths them better (the demo in mode tcp 25.26 s, 25.77 s at 0.01
# alone), so each segment keeps the faster of the two (bench programs' 5 054-move G94 raster
# 229.0 -> 230.9 s: there the second plan at 1 mm/deg was faster). Where A / J is long
# only: where it is short (trunnion_ac_linuxcnc) it gained 0.4 % of the 15-minute program's
# cycle (1064.5 -> 1059.9 s) for 1.7x the samples verified (9.3 M -> 15.7 M).
_OTHER_MM_PER_DEG = 0.01


def _other_share(
    planner: _Planner, feasible: _Feasible, pending: frozenset[int] = frozenset()
) -> _Feasible:
    """A program's segments planned again at another share η of the acceleration limits, each
    kept where it is faster so; the command stays feasible (`_feasible_command` verifies what
    changed, and a plan infeasible at the other share keeps the first).

    The S-curve averages the speed over about w = 2 η A / J, the time of a full ramp at η A
    (`_Planner._width`), and its tangential jerk, about 2 η A / w, shares the jerk limit with
    the path's own. Where A / J is long (0.1 s on trunnion_ac) the average erases the
    few-millisecond slowdowns the path's jerk asks for at the corners of short moves, and
    the rounds then lower each one's neighbourhood: at η = `_ETA_LIGHT` the ramps are slower,
    the average shorter and the slowdowns kept (tried on the segments the rounds lowered).
    Where it is short (10 ms on trunnion_ac_linuxcnc) the average costs little and the share
    of the acceleration limit the most: η = `_ETA_FULL`, the average up to `_FULL_WIDTHS`
    A / J so that the tangential jerk keeps within the limit (tried on every segment).

    ``pending``: the segments ``feasible`` (a provisional plan, `_feasible_command`) has not
    verified whole. Its time is a lower bound on theirs once verified (a lowering only slows
    a plan), so a segment faster at the other share than that keeps it without the first
    plan's verification ever completed; a segment that keeps the first plan has it
    completed (on a long raster, 2 of the 3 verifications of the whole first plan saved)."""
    sigma, starts, rounds, first = feasible
    segments = planner.segments
    light = planner.width * planner.dt_s > _LIGHT_FROM_S
    eta, width = (_ETA_LIGHT, planner.width) if light else (_ETA_FULL, _FULL_WIDTHS * planner.width)
    tried = [
        k
        for k, seg in enumerate(segments)
        if not seg.rapid
        and len(seg.cap0)
        and (not light or np.any(seg.x_cap < seg.cap0) or np.any(seg.eta < _ETA))
    ]
    if not tried:
        return _completed(planner, feasible, pending)
    before = {
        k: (segments[k].x_cap, segments[k].eta, segments[k].x, segments[k].width_max) for k in tried
    }
    samples = np.diff(np.append(starts, len(sigma) - 1))
    for k in tried:
        seg = segments[k]
        seg.eta, seg.width_max = np.full(len(seg.s), eta), width
        if light:
            _swap_length(seg)  # and the other share's averaged length (`_OTHER_MM_PER_DEG`)
        planner._feed_within_average(seg)
        seg.sigma, seg.changed_nodes = None, None  # all of it timed and verified again
    left = pending - set(tried)  # not planned again: verified with the segments that are
    try:
        (sigma, starts, more, first), _ = _feasible_command(planner, resume=True, pending=left)
    except InfeasibleScheduleError:
        more, slower = 0, tried  # not at the other share: the plan before, for all of them
    else:
        other = np.diff(np.append(starts, len(sigma) - 1))
        slower = [k for k in tried if other[k] >= samples[k]]
        left = frozenset()
    rounds += more
    if not slower:
        return sigma, starts, rounds, first
    for k in slower:
        seg = segments[k]
        seg.x_cap, seg.eta, seg.x, seg.width_max = before[k]
        if light:
            _swap_length(seg)
        seg.sigma, seg.changed_nodes = None, None
    (sigma, starts, more, first), _ = _feasible_command(planner, resume=True, pending=left)
    return sigma, starts, rounds + more, first


def _swap_length(seg: _Segment) -> None:
    """The segment's averaged length swapped with the other one (`_Planner.lengths`)."""
    seg.length_kind = 1 - seg.length_kind
    seg.feed_u, seg.feed_u_other = seg.feed_u_other, seg.feed_u


def _feasible_plan(planner: _Planner, smooth_by_feed: bool, *, provisional: bool) -> _Feasible:
    """Steps 2–5, and for a program (``smooth_by_feed``) step 6: the feasible command; with
    ``provisional``, the first plan verified whole only where step 6 keeps it."""
    feasible, pending = _feasible_command(planner, provisional=provisional)
    if not smooth_by_feed:
        return feasible
    return _profiles(planner, _other_share(planner, feasible, pending))


_PROFILE_END_NODES = 2  # the nodes at either end of a segment `profile_bounds` leaves out


def _profile_sigma(
    span: float, bounds: tuple[float, float, float], dt_s: float, scale: np.ndarray
) -> np.ndarray:
    """σ at the servo samples of the time-optimal rest-to-rest profile over ``span`` within
    ``bounds`` on σ̇, σ̈, σ⃛ (lowered by ``scale``): a rapid's, of one axis moving σ itself."""
    limits = tuple(np.array([b]) for b in bounds)
    return rapid_sigma(span, np.array([span]), limits, dt_s, scale)  # type: ignore[arg-type]


def _profiles(planner: _Planner, feasible: _Feasible) -> _Feasible:
    """Step 7, for a program: each feed segment timed again as one time-optimal rest-to-rest
    profile in σ (`_Planner.profile_bounds`, ruckig's as for a rapid, `rapid_sigma`), where
    that profile alone is shorter than the segment's plan; verified, lowered by the rounds as
    a rapid is (each kind of limit by what its worst sample asks), and kept where faster.

    Between two stops the phase plane's profile, averaged over a fixed S-curve width, ramps
    for its whole width however small the change of speed (`_Planner._width`): on a move that
    only starts and stops (a plunge, a reorientation, five_axis_demo's N100, which turns C by
    90° at its 300°/s) a jerk-limited profile is the optimum. A segment with slowdowns inside
    it (a blended corner, a change of F) mostly keeps its plan: one profile runs it at its
    slowest place throughout, and is tried only where that is still shorter. Where ruckig
    finds no profile, or the rounds cannot bring the profiles (or the plans again) within
    the limits, or lower a neighbour so that the whole is no faster, the command verified
    before is returned (the evaluator holds no σ of its own)."""
    sigma, starts, rounds, first = feasible
    samples = np.diff(np.append(starts, len(sigma) - 1))
    tried = []
    for k, seg in enumerate(planner.segments):
        bounds = None if seg.rapid else planner.profile_bounds(seg)
        if bounds is None:
            continue
        try:
            n = len(_profile_sigma(float(seg.s[-1]), bounds, planner.dt_s, np.ones(3))) - 1
        except SimulationError:  # ruckig found no profile: the segment keeps its plan
            continue
        if n >= samples[k]:
            continue
        seg.rapid, seg.profile, seg.rapid_scale, seg.sigma = True, bounds, np.ones(3), None
        tried.append(k)
    if not tried:
        return feasible
    # Where the profiles or the first plans again cannot be brought within the limits: the
    # command verified before (`feasible`; the evaluator holds no σ of its own).
    try:
        (sigma, starts, more, first), _ = _feasible_command(planner, resume=True)
    except (InfeasibleScheduleError, SimulationError):
        return feasible
    other = np.diff(np.append(starts, len(sigma) - 1))
    slower = [k for k in tried if other[k] >= samples[k]]
    rounds += more
    if not slower:
        return (sigma, starts, rounds, first) if len(sigma) < len(feasible[0]) else feasible
    for k in slower:  # their first plans again
        seg = planner.segments[k]
        seg.rapid, seg.profile, seg.rapid_scale = False, None, np.ones(3)
        seg.sigma, seg.changed_nodes = None, None
    try:
        (sigma, starts, more, first), _ = _feasible_command(planner, resume=True)
    except (InfeasibleScheduleError, SimulationError):
        return feasible
    if len(sigma) >= len(feasible[0]):  # the rounds lowered a neighbour: no faster in all
        return feasible
    return sigma, starts, rounds + more, first


def _completed(planner: _Planner, feasible: _Feasible, pending: frozenset[int]) -> _Feasible:
    """A provisional plan's verification completed for the segments ``pending``."""
    if not pending:
        return feasible
    rounds = feasible[2]
    (sigma, starts, more, first), _ = _feasible_command(planner, resume=True, pending=pending)
    return sigma, starts, rounds + more, first


# `_stretch_violations`: stretches closer than this (servo samples) are evaluated as one, so
# that a round of many small lowerings costs few evaluations (each one's fixed cost, a spline
# and the path function's set-up, is about that of this many samples).
_STRETCH_JOIN_SAMPLES = 2048


def _stretch_violations(
    evaluator: PassCommand, sigma: np.ndarray, ranges: list[tuple[int, int]]
) -> tuple[Violations, FirstChunk | None, list[int]]:
    """The samples over a limit within ``ranges`` alone (a round's changed stretches,
    `_Planner.changed_ranges`), as `PassCommand.violations` returns them, with no chunk counted
    verified whole. Each stretch is evaluated on its own with the spline's margin either side
    (`PassCommand.evaluate` of a cut pass: the values of the chunk or of the whole pass there,
    bit for bit), so that what a round finds does not depend on the chunks' length. A pass
    that cannot be cut (`PassCommand.chunk` 0) is evaluated whole."""
    n = len(sigma)
    if evaluator.chunk == 0 or n < 2:
        return evaluator.violations(sigma, ranges)
    cut = dataclasses.replace(evaluator, chunk=1)  # any stretch evaluated with its margins
    longest = min(evaluator.chunk, PLAN_CHUNK_SAMPLES)  # a stretch's memory: a chunk's at most
    merged: list[list[int]] = []
    for r0, r1 in sorted(ranges):
        lo, hi = max(r0, 0), min(r1, n)
        if merged and lo <= merged[-1][1] + _STRETCH_JOIN_SAMPLES:
            merged[-1][1] = max(merged[-1][1], hi)
        elif lo < hi:
            merged.append([lo, hi])
    found = []
    for lo, hi in merged:
        for i0 in range(lo, hi, longest):
            i1 = min(i0 + longest, hi)
            window, ratios = cut.evaluate(sigma, i0, i1)
            bad = np.flatnonzero(window.limit_ratio > 1.0 + FEASIBLE_RTOL)
            if len(bad):
                found.append(Violations(bad + i0, ratios.ratio[bad]))
    return Violations.cat(found), None, []


def _verified_segments(
    planner: _Planner,
    segments: set[int],
    starts: np.ndarray,
    sigma: np.ndarray,
    covered: set[int],
    over: Violations,
) -> set[int]:
    """Those of ``segments`` whose samples (with the verification's reach either side) lie in
    chunks of the grid all ``covered`` (verified for this command) and hold no sample of
    ``over``."""
    n = len(sigma)
    out = set()
    order = sorted(segments)
    for k, (lo, hi) in zip(order, _segment_ranges(order, starts, n), strict=True):
        chunks = [a for a, b in planner.evaluator.chunks(n) if a < hi and b > lo]
        clean = not np.any((over.samples >= lo) & (over.samples < hi))
        if clean and all(a in covered for a in chunks):
            out.add(k)
    return out


def _segment_ranges(segments: list[int], starts: np.ndarray, n: int) -> list[tuple[int, int]]:
    """The sample ranges of whole ``segments`` with the verification's reach either side."""
    ends = [*starts[1:].tolist(), n - 1]
    return [
        (max(int(starts[k]) - _REVERIFY_REACH, 0), min(ends[k] + 1 + _REVERIFY_REACH, n))
        for k in segments
    ]


FeedFunction = Callable[[np.ndarray], np.ndarray]


def _feed_at_nodes(feed_mm_min: float | FeedFunction, n_pieces: int) -> float | np.ndarray:
    """The feed in mm/s: one, or one per fine node where a function of σ gives it."""
    if callable(feed_mm_min):
        feed = np.asarray(feed_mm_min(fine_sigma(n_pieces)), dtype=float)
        bad = ~(np.isfinite(feed) & (feed > 0))
        if np.any(bad):
            sigma = float(fine_sigma(n_pieces)[np.argmax(bad)])
            raise ScenarioError(
                f"feed at σ = {sigma:.6g} (move {int(sigma)}) is {feed[np.argmax(bad)]!r} "
                "mm/min: expected a positive number"
            )
        return feed / 60.0
    if not np.isfinite(feed_mm_min) or feed_mm_min <= 0:
        raise ScenarioError(f"[machine] feed_mm_min = {feed_mm_min!r}: expected a positive number")
    return feed_mm_min / 60.0


def time_pass(
    path: PassFunction,
    n_pieces: int,
    machine: Machine,
    feed_mm_min: float | FeedFunction,
    dt_s: float,
    *,
    scheduling: bool = True,
    planner: Planner = "optimal",
    corner_tolerance_mm: float = 0.02,
    pole_start_rad: float = 0.0,
    limits_scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
    lower_bound: bool = True,
    smooth_joints: np.ndarray | None = None,
    rapid: Callable[[np.ndarray], np.ndarray] | None = None,
    smooth_by_feed: bool = False,
    stop_joints: np.ndarray | None = None,
    chunk_samples: int = PLAN_CHUNK_SAMPLES,
) -> TimedPass:
    """Time one pass (see the module docstring). Returns its servo-rate samples.

    ``feed_mm_min`` is one feed or a function of σ (a program's F, move by move). With
    ``lower_bound`` false the lower bound is NaN (benchmarks time the planning alone).
    ``smooth_joints`` (n − 1,), optional: the joints across which the path is C²
    (`machine_sim.control.pass_geometry`), which need no stop. ``rapid``, optional: which
    path parameters lie in a rapid (a program's G0): the optimal planner times those by the
    joints' limits alone, not by ``feed_mm_min`` (`machine_sim.control.rapid`).
    ``smooth_by_feed``: the S-curve averages the tip's speed, not σ̇ (`_Planner._smoothed`),
    and the path's jerk caps the rate at a constant tip speed (`_rate_caps`): for a program,
    whose σ runs one move a unit. ``stop_joints`` (n − 1,), optional: joints the pass stops at
    whatever its shape (a program's moves ending under G61.1). ``chunk_samples``: the length
    of the chunks the command is verified and evaluated in (`pass_command`); a pass of at most
    that many samples is evaluated whole."""
    feed = _feed_at_nodes(feed_mm_min, n_pieces)
    rapid_nodes = None
    if rapid is not None:
        rapid_nodes = np.asarray(rapid(fine_sigma(n_pieces)), dtype=bool)
    joint_feed = feed if rapid_nodes is None else np.where(rapid_nodes, np.inf, feed)
    lim = Limits.of(machine, limits_scale)
    sample = functools.partial(
        sample_pass,
        path,
        n_pieces,
        machine,
        pole_start_rad=pole_start_rad,
        feed_mm_s=feed,
        j_max=lim.j,
        dt_s=dt_s,
        smooth_joints=smooth_joints,
        stop_joints=stop_joints,
        # Step 2's cap from the path's jerk; for a program (``smooth_by_feed``) of the motion
        # at a constant tip speed (`pass_geometry._jerk_at_feed`).
        jerk_cap=(_GAMMA, smooth_by_feed),
    )
    geo = sample()
    # The pass's figures from its fine samples first: the rounds then hold only what they read
    # of them (`_NodeRates`).
    length_mm, stops = geo.length_mm, len(geo.stop_nodes)
    unscheduled_s = unscheduled_time_s(machine, geo, feed, lim, _s_curve_width(lim, dt_s), dt_s)
    bound_s = lower_bound_s(geo, lim, joint_feed) if lower_bound else np.nan
    plan = _Planner(
        path, geo, machine, lim, joint_feed, dt_s, rapid_nodes, smooth_by_feed, chunk_samples
    )
    rounds, first = 0, None
    if scheduling and planner == "optimal":
        del geo, feed
        try:
            feasible = _feasible_plan(plan, smooth_by_feed, provisional=smooth_by_feed)
        except InfeasibleScheduleError:
            if not smooth_by_feed:
                raise
            # A provisional first plan that `_other_share` cannot complete: the first plan
            # verified whole before the other share is tried (as before the provisional plan),
            # and if that fails too, the length by the trapezoid rule: the fine samples' chords
            # can resolve a swing of C by the pole, next to moves of micrometres, as a kink of
            # the averaged length that no feed passes within the jerk limits; the trapezoid on
            # their derivatives did not (3 of 1 000 generated programs, `bench programs`).
            for chord_length in (True, False):
                plan = _Planner(
                    path, sample(), machine, lim, joint_feed, dt_s, rapid_nodes, True,
                    chunk_samples, chord_length=chord_length,
                )  # fmt: skip
                try:
                    feasible = _feasible_plan(plan, True, provisional=False)
                    break
                except InfeasibleScheduleError:
                    if not chord_length:
                        raise
        del joint_feed, rapid_nodes
        sigma, starts, rounds, first = feasible
    else:
        s_t = heuristic_arc_length(
            machine,
            geo,
            n_pieces,
            float(np.max(feed)),
            lim,
            dt_s,
            scheduling=scheduling,
            corner_tolerance_mm=corner_tolerance_mm,
        )
        sigma, starts = np.interp(s_t, geo.s_mm, geo.sigma), np.zeros(1, dtype=int)
    timed = TimedPass(
        sigma=sigma,
        segment_starts=starts,
        length_mm=length_mm,
        cycle_time_s=float((len(sigma) - 1) * dt_s),
        cycle_time_unscheduled_s=unscheduled_s,
        cycle_time_lower_bound_s=bound_s,
        stops=stops,
        rounds=rounds,
        command=plan.evaluator,
    )
    if first is not None:
        timed.seed(*first)
    return timed
