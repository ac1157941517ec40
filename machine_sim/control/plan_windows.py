"""A long pass planned in windows of bounded look-ahead, so that the planner's memory is the
window's, not the pass's.

`machine_sim.control.feed.time_pass` holds the fine geometry of a whole pass while it plans
(~120 B a fine node, 32 nodes a piece): a 2-hour program is ~10⁷ nodes. A real controller
plans with a bounded look-ahead, able to stop at the end of what it has read. Here a pass of
more than `WINDOW_PIECES` pieces is planned as overlapping windows of pieces, each by
`time_pass` on its own, from rest to rest, and the plans are joined inside the overlaps:

* window k covers pieces [a_k, e_k); the next starts `OVERLAP_PIECES` before e_k, so both
  plan the overlap, each far enough (`_GUARD_PIECES`) from its own artificial stop there;
* the join: where the two plans share a stop inside the overlap (a rapid, an exact stop), at
  that stop: both are at rest there and a segment's plan does not reach past its stops.
  Otherwise at the sample of the earlier plan, among those in the guarded overlap, where the
  later plan's speed and acceleration at the same σ agree with it best; the later plan is
  taken there at the fractional sample of that σ (a cubic in its sample index) and eased back
  onto its own samples within half a second, only ever slower (`_Joiner._resampled`): past
  that its samples are the ones its own planner verified (samples of the same motion at
  another phase can take one in a short blend over a jerk limit);
* each join is verified against every limit on the joined command (finite differences, the
  same test as the planner's, `feasibility`) over the easing and 256 samples either side: a
  join that exceeds one moves to the next best candidate; when none holds, the pass is planned
  whole (`machine_sim.run`).

The plan is then not the whole-pass plan bit for bit (the lowering rounds lower what each
window's own verification finds), but one that a controller with that look-ahead could run,
within every limit. The pass's scalars are exact sums by inclusion and exclusion: a window's
length, stops, lower bound and time at the programmed feed count the overlap twice, so each
overlap's own (timed alone, without scheduling) is taken off once.

Windows are used for paths whose function gives axis values (program modes tcp and axis):
their inverse kinematics has no branch or turn to carry from one window to the next.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from machine_sim.control.feed import TimedPass, time_pass
from machine_sim.control.pass_command import PLAN_CHUNK_SAMPLES, PassCommand
from machine_sim.control.timing import SPLINE_MARGIN_SAMPLES, Limits
from machine_sim.errors import InfeasibleScheduleError, MachineSimError
from machine_sim.machine.model import Machine

__all__ = [
    "OVERLAP_PIECES",
    "WINDOW_PIECES",
    "Mapper",
    "Span",
    "WindowJoinError",
    "WindowPlan",
    "WindowTask",
    "plan_here",
    "time_pass_in_windows",
    "windows_of",
]

WINDOW_PIECES = 4096
"""Pieces (a program's moves, or their parts) a window plans at most: ~130 000 fine nodes,
~16 MB of planner state."""
OVERLAP_PIECES = 256
"""Pieces two consecutive windows both plan (module docstring)."""
_GUARD_PIECES = 64  # the join keeps this far from either plan's artificial stop
_CANDIDATES = 16  # joins tried, best first, before giving up
_CHECK_SAMPLES = 256  # samples either side of a join whose limits are verified
# Samples over which a join's later plan eases from its fractional sample back onto its own
# grid (`_Joiner._resampled`): 0.5 s at 1 kHz, several S-curve widths.
_WARP_SAMPLES = 500
_TINY = 1e-300


class WindowJoinError(InfeasibleScheduleError):
    """No join of two windows' plans keeps every limit (the run exits 1, as for a schedule
    that cannot be made feasible); ``sigma`` is the overlap's start."""

    def __init__(self, lo: float, hi: float) -> None:
        MachineSimError.__init__(
            self,
            f"feed schedule: no join of two plan windows keeps every axis within its limits "
            f"between σ = {lo:g} and {hi:g} ({_CANDIDATES} candidates tried)",
        )
        self.sample, self.axis, self.kind, self.ratio = 0, "-", "join", float("inf")
        self.limit, self.unit, self.floor_mm_s = float("nan"), "", float("nan")
        self.sigma, self.grew = float(lo), None


@dataclass(frozen=True)
class _Shifted:
    """A function of a window's σ: the pass's at σ + ``offset``."""

    function: Callable[[np.ndarray], Any]
    offset: float

    def __call__(self, sigma: np.ndarray) -> Any:
        return self.function(np.asarray(sigma, dtype=float) + self.offset)


def windows_of(
    n_pieces: int, size: int = WINDOW_PIECES, overlap: int = OVERLAP_PIECES
) -> list[tuple[int, int]]:
    """The windows ``[(a, e), ...]`` of a pass of ``n_pieces`` pieces."""
    if size <= overlap:
        raise ValueError(f"window of {size} pieces: expected more than the overlap {overlap}")
    out: list[tuple[int, int]] = []
    a = 0
    while True:
        e = min(a + size, n_pieces)
        out.append((a, e))
        if e == n_pieces:
            return out
        a = e - overlap


@dataclass
class _Plan:
    """One window's plan in the pass's σ: its samples, the first sample of each segment."""

    sigma: np.ndarray
    starts: np.ndarray  # segment starts, sample indices (with the last sample: the stops)


def _plan_of(plan: WindowPlan, offset: float) -> _Plan:
    sigma = np.asarray(plan.sigma, dtype=float) + offset
    stops = np.append(np.asarray(plan.segment_starts), len(sigma) - 1)
    return _Plan(sigma, np.unique(stops))


def _rates(sigma: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """σ̇ and σ̈ at each sample by central differences (one-sided at the ends)."""
    v = np.gradient(sigma, dt_s)
    a = np.gradient(v, dt_s)
    return v, a


class _Joiner:
    """Joins the windows' plans one after the other (module docstring)."""

    def __init__(self, command: PassCommand, dt_s: float) -> None:
        self.command, self.dt_s = command, dt_s
        # The joined σ, written as each window's share is settled into one buffer that grows
        # in place (`ndarray.resize`): no list of the windows' arrays and no second copy of
        # the pass's samples when they are joined.
        self.buffer = np.empty(0)
        self.starts: list[np.ndarray] = []
        self.emitted = 0

    def reserve(self, samples: int) -> None:
        """Room for about ``samples`` joined samples (an estimate: the buffer grows past it)."""
        if samples > len(self.buffer):
            self.buffer.resize((samples,), refcheck=False)

    def _emit(self, sigma: np.ndarray, starts: np.ndarray) -> None:
        self.starts.append(starts + self.emitted)
        end = self.emitted + len(sigma)
        if end > len(self.buffer):
            self.buffer.resize((max(end, len(self.buffer) * 5 // 4),), refcheck=False)
        self.buffer[self.emitted : end] = sigma
        self.emitted = end

    def join(self, cur: _Plan, nxt: _Plan, lo: float, hi: float) -> _Plan:
        """Emit ``cur`` up to its join with ``nxt`` inside σ ∈ [lo, hi]; the rest of ``nxt``
        from the join (eased onto its own samples) is the plan to go on with."""
        common = np.intersect1d(cur.sigma[cur.starts], nxt.sigma[nxt.starts])
        common = common[(common >= lo) & (common <= hi)]
        if len(common):
            i = int(np.searchsorted(cur.sigma, common[0]))
            j = int(np.searchsorted(nxt.sigma, common[0]))
            return self._at_stop(cur, nxt, i, j)
        for i in self._candidates(cur, nxt, lo, hi):
            resampled = self._resampled(cur, nxt, i)
            if resampled is None:
                continue
            joined, n_head = resampled
            if self._holds(cur, i, joined, n_head):
                return self._commit(cur, i, joined)
        raise WindowJoinError(lo, hi)

    def _at_stop(self, cur: _Plan, nxt: _Plan, i: int, j: int) -> _Plan:
        self._emit(cur.sigma[:i], cur.starts[cur.starts < i])
        rest = nxt.sigma[j:]
        return _Plan(rest, nxt.starts[nxt.starts >= j] - j)

    def _candidates(self, cur: _Plan, nxt: _Plan, lo: float, hi: float) -> list[int]:
        """Samples of ``cur`` in [lo, hi], best match of ``nxt`` first, spread apart."""
        idx = np.flatnonzero((cur.sigma >= lo) & (cur.sigma <= hi))
        idx = idx[(idx > 2) & (idx < len(cur.sigma) - 3)]
        if len(idx) == 0:
            return []
        v_c, a_c = _rates(cur.sigma[idx[0] - 2 : idx[-1] + 3], self.dt_s)
        v_c, a_c = v_c[2:-2], a_c[2:-2]
        v_n, a_n = _rates(nxt.sigma, self.dt_s)
        tau = np.interp(cur.sigma[idx], nxt.sigma, np.arange(len(nxt.sigma), dtype=float))
        grid = np.arange(len(nxt.sigma), dtype=float)
        dv = np.abs(np.interp(tau, grid, v_n) - v_c)
        da = np.abs(np.interp(tau, grid, a_n) - a_c) * self.dt_s
        moving = v_c > 0.0
        score = np.where(moving, (dv + da) / np.maximum(v_c, _TINY), np.inf)
        order = np.argsort(score, kind="stable")
        chosen: list[int] = []
        for k in order:
            if len(chosen) >= _CANDIDATES or not np.isfinite(score[k]):
                break
            if all(abs(int(idx[k]) - c) > 4 * _CHECK_SAMPLES for c in chosen):
                chosen.append(int(idx[k]))
        return chosen

    def _resampled(self, cur: _Plan, nxt: _Plan, i: int) -> tuple[_Plan, int] | None:
        """``nxt`` from the σ of ``cur``'s sample ``i`` on, one cycle a sample: at the join
        its fractional sample τ = j + φ, then over `_WARP_SAMPLES` samples eased back onto
        its own sample grid (u_k = j + k + φ (1 − e(k / W)), e the C³ smoothstep), so that
        from there on its samples are its own, as it verified them. du/dk ≤ 1: the easing
        only slows the motion, by at most φ · max e′ / W (0.44 %), and scales velocity,
        acceleration and jerk down with it; what it adds through e″ and e‴ is verified
        (`_holds`). None where ``nxt`` stops within the easing (another candidate serves)."""
        s_join = float(cur.sigma[i])
        grid = np.arange(len(nxt.sigma), dtype=float)
        tau = float(np.interp(s_join, nxt.sigma, grid))
        j = int(np.floor(tau))
        phi = tau - j
        after = nxt.starts[nxt.starts > tau]
        stop = int(after[0]) if len(after) else len(nxt.sigma) - 1
        own = j + _WARP_SAMPLES
        if stop <= own + 4:
            return None
        k = np.arange(1, _WARP_SAMPLES, dtype=float)
        x = k / _WARP_SAMPLES
        ease = x**4 * (35.0 - 84.0 * x + 70.0 * x**2 - 20.0 * x**3)
        first = max(j - 3, 0)
        spline = CubicSpline(grid[first : own + 4], nxt.sigma[first : own + 4])
        # τ on the spline itself, not the chord between samples: where σ̈ is large (a speed
        # that changes move by move) the chord's τ is off by ~σ̈ dt² / 8 in σ, a step at the
        # join that a rotary axis turning fast per σ takes as a jerk far over its limit.
        for _ in range(3):
            tau -= float((spline(tau) - s_join) / spline(tau, 1))
        phi = tau - j
        head = spline(j + k + phi * (1.0 - ease))
        increasing = head[0] > s_join and head[-1] < nxt.sigma[own]
        if not increasing or np.any(np.diff(head) <= 0.0):
            return None
        sigma = np.concatenate((head, nxt.sigma[own:]))
        starts = nxt.starts[nxt.starts >= own] - own + len(head)
        return _Plan(sigma, starts), len(head)

    def _holds(self, cur: _Plan, i: int, joined: _Plan, resampled: int) -> bool:
        """Every limit holds on the joined command from ``_CHECK_SAMPLES`` before the join to
        as far after it as ``nxt`` was resampled (its samples there are its motion a fraction
        of a cycle later than it verified them, which can take a sample in a short blend over
        a limit), chunk by chunk (module docstring)."""
        guard = SPLINE_MARGIN_SAMPLES + 4  # the spline's end conditions reach no further
        lo = max(i + 1 - _CHECK_SAMPLES - guard, 0)
        before = cur.sigma[lo : i + 1]
        after = joined.sigma[: resampled + _CHECK_SAMPLES + guard]
        sigma = np.concatenate((before, after))
        a = min(guard, len(before) - 1) if lo > 0 else 0
        b = len(sigma) - (guard if len(after) > resampled + _CHECK_SAMPLES else 0)
        if b <= a:
            return True
        over, _, _ = self.command.violations(sigma, [(a, b)])
        inside = (over.samples >= a) & (over.samples < b)
        return not bool(np.any(inside))

    def _commit(self, cur: _Plan, i: int, joined: _Plan) -> _Plan:
        self._emit(cur.sigma[: i + 1], cur.starts[cur.starts <= i])
        return joined

    def finish(self, last: _Plan) -> tuple[np.ndarray, np.ndarray]:
        self._emit(last.sigma, last.starts[last.starts < len(last.sigma) - 1])
        sigma, self.buffer = self.buffer, np.empty(0)
        sigma.resize((self.emitted,), refcheck=False)
        starts = np.unique(np.concatenate(self.starts)).astype(np.int64)
        return sigma, starts[starts < len(sigma) - 1]


@dataclass(frozen=True)
class WindowPlan:
    """What the join reads of one window's plan (`time_pass` of its pieces): σ at its servo
    samples from the window's start, its segments' first samples and its scalars. Small: a
    worker returns it, not the `TimedPass` (whose command holds the whole path)."""

    sigma: np.ndarray
    segment_starts: np.ndarray
    length_mm: float
    cycle_time_unscheduled_s: float
    cycle_time_lower_bound_s: float
    stops: int
    rounds: int


@dataclass(frozen=True)
class WindowTask:
    """Everything a window's plan needs, the same for every window of one pass (a worker
    receives it once): `plan` times pieces [a, e)."""

    path: Callable[[np.ndarray], Any]
    machine: Machine
    feed_mm_min: Any
    dt_s: float
    smooth_joints: np.ndarray | None
    stop_joints: np.ndarray | None
    rapid: Callable[[np.ndarray], np.ndarray] | None
    limits_scale: tuple[float, float, float]
    lower_bound: bool
    pole_start_rad: float
    options: dict[str, Any]

    def plan(self, a: int, e: int, scheduling: bool) -> WindowPlan:
        """Pieces [a, e) timed on their own, from rest to rest (``scheduling`` false: the
        figures of an overlap only, `time_pass` without its rounds)."""
        feed = self.feed_mm_min
        try:
            timed = self._timed(a, e, scheduling, feed)
        except InfeasibleScheduleError as exc:
            if exc.sigma is not None:
                exc.sigma += a  # the pass's σ, from which the run names the move and line
            raise
        return WindowPlan(
            np.asarray(timed.sigma) if scheduling else np.zeros(0),
            np.asarray(timed.segment_starts),
            timed.length_mm,
            timed.cycle_time_unscheduled_s,
            timed.cycle_time_lower_bound_s,
            timed.stops,
            timed.rounds,
        )

    def _timed(self, a: int, e: int, scheduling: bool, feed: Any) -> TimedPass:
        def piece(values: np.ndarray | None) -> np.ndarray | None:
            return None if values is None else values[a : e - 1]

        return time_pass(
            _Shifted(self.path, a), e - a, self.machine,
            _Shifted(feed, a) if callable(feed) else feed, self.dt_s,
            scheduling=scheduling, pole_start_rad=self.pole_start_rad,
            limits_scale=self.limits_scale, lower_bound=self.lower_bound,
            smooth_joints=piece(self.smooth_joints), stop_joints=piece(self.stop_joints),
            rapid=None if self.rapid is None else _Shifted(self.rapid, a), **self.options,
        )  # fmt: skip


Span = tuple[int, int, bool]  # pieces [a, e), planned (True) or the overlap's figures only
Mapper = Callable[[WindowTask, list[Span]], Iterator[WindowPlan]]


def plan_here(task: WindowTask, spans: list[Span]) -> Iterator[WindowPlan]:
    """The windows planned one after the other in this process."""
    return (task.plan(a, e, scheduling) for a, e, scheduling in spans)


def time_pass_in_windows(
    path: Callable[[np.ndarray], Any],
    n_pieces: int,
    machine: Machine,
    feed_mm_min: Any,
    dt_s: float,
    *,
    window_pieces: int = WINDOW_PIECES,
    overlap_pieces: int = OVERLAP_PIECES,
    smooth_joints: np.ndarray | None = None,
    stop_joints: np.ndarray | None = None,
    rapid: Callable[[np.ndarray], np.ndarray] | None = None,
    limits_scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
    lower_bound: bool = True,
    pole_start_rad: float = 0.0,
    mapper: Mapper = plan_here,
    **options: Any,
) -> TimedPass:
    """`time_pass` of a pass whose path function gives axis values, in windows (module
    docstring); the same arguments. ``mapper`` plans the windows (in order: `plan_here`, or
    on a process pool or a Dask cluster, `machine_sim.split.plan_on`) while they are
    joined here as they arrive."""
    spans = windows_of(n_pieces, window_pieces, overlap_pieces)
    task = WindowTask(
        path, machine, feed_mm_min, dt_s, smooth_joints, stop_joints, rapid,
        limits_scale, lower_bound, float(pole_start_rad), options,
    )  # fmt: skip
    # Each window, then the overlap it shares with the one before (its figures to take off).
    todo: list[Span] = [(*spans[0], True)]
    for k in range(1, len(spans)):
        todo += [(*spans[k], True), (spans[k][0], spans[k - 1][1], False)]
    plans = mapper(task, todo)
    command = PassCommand(
        path, machine, Limits.of(machine, limits_scale), dt_s, task.pole_start_rad, None,
        PLAN_CHUNK_SAMPLES,
    )  # fmt: skip
    joiner = _Joiner(command, dt_s)
    first = next(plans)
    # The pass's samples as the first window's rate a piece gives them, with some room.
    joiner.reserve(int(1.05 * len(first.sigma) * n_pieces / max(spans[0][1], 1)) + 1)
    cur = _plan_of(first, 0.0)
    totals = _Totals.of(first)
    for k in range(1, len(spans)):
        a = spans[k][0]
        plan = next(plans)
        totals.add(plan)
        totals.remove(next(plans))
        nxt = _plan_of(plan, float(a))
        lo, hi = a + _GUARD_PIECES, spans[k - 1][1] - _GUARD_PIECES
        cur = joiner.join(cur, nxt, float(lo), float(hi))
    sigma, starts = joiner.finish(cur)
    return TimedPass(
        sigma=sigma,
        segment_starts=starts,
        length_mm=totals.length_mm,
        cycle_time_s=float((len(sigma) - 1) * dt_s),
        cycle_time_unscheduled_s=totals.unscheduled_s,
        cycle_time_lower_bound_s=totals.bound_s,
        stops=totals.stops,
        rounds=totals.rounds,
        command=command,
    )


@dataclass
class _Totals:
    """The pass's scalars by inclusion and exclusion (module docstring)."""

    length_mm: float
    unscheduled_s: float
    bound_s: float
    stops: int
    rounds: int

    @classmethod
    def of(cls, t: WindowPlan) -> _Totals:
        return cls(
            t.length_mm, t.cycle_time_unscheduled_s, t.cycle_time_lower_bound_s, t.stops, t.rounds
        )

    def add(self, t: WindowPlan) -> None:
        self.length_mm += t.length_mm
        self.unscheduled_s += t.cycle_time_unscheduled_s
        self.bound_s += t.cycle_time_lower_bound_s
        self.stops += t.stops
        self.rounds = max(self.rounds, t.rounds)

    def remove(self, t: WindowPlan) -> None:
        self.length_mm -= t.length_mm
        self.unscheduled_s -= t.cycle_time_unscheduled_s
        self.bound_s -= t.cycle_time_lower_bound_s
        self.stops -= t.stops
