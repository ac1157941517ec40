"""The report's statistics online: a run summarised window by window (issue 25).

A window is a stretch of consecutive servo samples. `RunSummary.of_window` reduces a
`RunResult` of one window's samples to the few numbers the report needs (`report_stats`:
extremes, counts, sums of squares, the worst Jacobian condition and where it was); `merge`
joins the summaries of two neighbouring windows into that of both; `RunSummary.report_parts`
turns the summary of the whole run into the report's ``errors``, ``axes``, ``feed`` and
``servo`` dicts. The whole-run functions of `machine_sim.evaluate.report` are this with one
window, so:

* maxima, minima, counts and shares, and the figures at an argmax, are those of the whole run
  to the bit (a max is exact in any order; ties go to the earlier window, as `np.argmax`);
* rms values come from sums of squares added window by window: they agree with the whole
  run's to rounding (relative 1e-15 a window; within 1e-12 for any run);
* the Jacobian's condition is evaluated on every 10th cutting sample of the RUN, counted from
  its first: a window says how many cutting samples come before it (``cutting_before``);
* the tip's following error split (`split_following_error`) differentiates the reference tip
  centrally: a window's first and last samples need their neighbours in the run. A window's
  ``result`` may carry them as MARGIN samples it does not own (`SUMMARY_MARGIN_CYCLES` either
  side); without them those edge samples wait in the summary for the neighbour window's
  reference tip, which `merge` brings (or for the run's end: `report_parts`). Only the
  margin's reference tip is read.

Merging checks that the windows are neighbours (the second starts where the first stops,
after its cutting samples): a window cannot join the run in the wrong place silently.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from machine_sim._arrays import readonly
from machine_sim.errors import MachineSimError
from machine_sim.evaluate.following_error import split_following_error
from machine_sim.evaluate.report_stats import (
    BindingCounts,
    Moments,
    axis_peaks_entry,
    binding_counts,
    column_peaks,
    conditioning_entry,
    cutting_rows,
    errors_entry,
    feed_entry,
    pole_held,
    servo_entry,
    shares_of_counts,
    tip_entry,
    worst_condition,
)
from machine_sim.evaluate.results import RunResult
from machine_sim.machine.model import Machine

__all__ = [
    "SUMMARY_MARGIN_CYCLES",
    "FeedFigures",
    "RunSummary",
    "ServoFigures",
    "cut_rows",
    "error_moments",
    "merge",
    "reference_peaks",
]

SUMMARY_MARGIN_CYCLES = 1
"""Samples either side of those it owns that a window's result may carry (the central
difference of the reference tip in `split_following_error`); none is needed (the edge samples
then wait for the neighbour windows, `ServoFigures`)."""

_PEAKS = ("qd", "qdd", "jerk")  # the references' fields whose peaks the report gives


def cut_rows(cut: np.ndarray, start: int) -> slice | np.ndarray:
    """The cutting samples of ``cut`` (samples ``start`` on of a result): a slice where all
    of them cut (a view, no copies), else their indices."""
    return slice(start, start + len(cut)) if cut.all() else start + np.flatnonzero(cut)


def error_moments(errors: Mapping[str, np.ndarray], rows: slice | np.ndarray) -> dict[str, Moments]:
    """Each error series's moments over the samples ``rows`` (the cutting ones)."""
    return {key: Moments.of(series[rows]) for key, series in errors.items()}


def reference_peaks(result: RunResult, own: slice) -> np.ndarray:
    """The references' largest |velocity|, |acceleration| and |jerk| ``(3, 5)`` over ``own``."""
    return np.stack([column_peaks(getattr(result.axes_ref, k), own) for k in _PEAKS])


def _later_if_worse(
    a: tuple[float, np.ndarray] | None, b: tuple[float, np.ndarray] | None
) -> tuple[float, np.ndarray] | None:
    """The worse of two (condition, q), ``a`` first: `np.argmax` over a then b (the first
    NaN, else the first of the largest)."""
    if a is None or np.isnan(a[0]):
        return b if a is None else a
    if b is not None and (np.isnan(b[0]) or b[0] > a[0]):
        return b
    return a


def _joined(a: np.ndarray | None, b: np.ndarray | None, what: str, op: Any) -> np.ndarray | None:
    """``op(a, b)`` of two windows' per-axis figures, both None or neither (one alone is two
    windows of different runs)."""
    if a is None or b is None:
        if (a is None) != (b is None):
            raise MachineSimError(f"merge: one window has {what} and the other none")
        return None
    return readonly(op(a, b), None)


@dataclass(frozen=True, eq=False)
class FeedFigures:
    """The feed schedule's figures of some samples: what binds the cutting ones, their
    largest limit ratio (`np.nanmax`; NaN for none), the samples the pole holds back, and
    the worst Jacobian condition on the run's every 10th cutting sample and its axes."""

    scheduled: bool
    binding: BindingCounts
    ratio_max: float
    pole_cycles: int
    condition: tuple[float, np.ndarray] | None

    @classmethod
    def of(
        cls, result: RunResult, machine: Machine, own: slice, cutting_before: int
    ) -> FeedFigures:
        """The figures of the samples ``own`` of ``result``, after ``cutting_before`` cutting
        samples of the run."""
        cut = np.asarray(result.cutting[own])
        worst = worst_condition(result.axes_cmd.q[own][cutting_rows(cut, cutting_before)], machine)
        sched = {k: v[own] for k, v in result.schedule.items()}
        if not sched:
            return cls(False, BindingCounts(0, 0, 0, {}), np.nan, 0, worst)
        ratio = sched["limit_ratio"][cut]
        known = ratio[~np.isnan(ratio)]
        held = pole_held(result.tool_cmd.tool_axis[own], sched, cut, machine)
        return cls(
            scheduled=True,
            binding=binding_counts(ratio, sched["binding_axis"][cut], sched["binding_kind"][cut]),
            ratio_max=float(known.max()) if known.size else np.nan,
            pole_cycles=int(np.count_nonzero(held)),
            condition=worst,
        )

    def __add__(self, other: FeedFigures) -> FeedFigures:
        if self.scheduled != other.scheduled:
            raise MachineSimError("merge: one window has a feed schedule and the other none")
        return FeedFigures(
            scheduled=self.scheduled,
            binding=self.binding + other.binding,
            ratio_max=float(np.fmax(self.ratio_max, other.ratio_max)),  # as np.nanmax
            pole_cycles=self.pole_cycles + other.pole_cycles,
            condition=_later_if_worse(self.condition, other.condition),
        )

    def entry(
        self, timed: Sequence[Any], planner: str, machine: Machine, dt_s: float
    ) -> dict[str, Any]:
        """The report's ``feed`` (`feed_summary`)."""
        cutting = self.binding.samples > 0
        return feed_entry(
            timed,
            planner,
            machine,
            binding=shares_of_counts(self.binding, machine.axis_names) if self.scheduled else {},
            # None without a cutting sample (np.nanmax of nothing would raise).
            ratio_max=self.ratio_max if self.scheduled and cutting else None,
            pole_s=self.pole_cycles * dt_s,
            conditioning=conditioning_entry(self.condition, machine),
        )


@dataclass(frozen=True, eq=False)
class _Open:
    """An owned sample whose tip split waits for a neighbour: the reference tip of sample
    ``index - 1`` (``before``) or ``index + 1`` (``after``) was not in its window's result.
    None: not known yet (or none: the run's first or last sample)."""

    index: int  # in the run
    last: bool  # the run's last sample: nothing comes after it
    cut: bool
    tip_ref: np.ndarray  # (3,) mm
    tip_sim: np.ndarray
    before: np.ndarray | None
    after: np.ndarray | None

    def met(self, before: np.ndarray | None, after: np.ndarray | None) -> _Open:
        """This sample with the neighbours now known (None: keep what it had)."""
        return dataclasses.replace(
            self,
            before=self.before if before is None else before,
            after=self.after if after is None else after,
        )

    def ready(self) -> bool:
        """Whether both neighbours are known, or there is none (the run's first, last)."""
        return (self.before is not None or self.index == 0) and (
            self.after is not None or self.last
        )

    def split(self, dt_s: float) -> tuple[Moments, Moments]:
        """The moments of its along-path and contour errors (none if it does not cut), from
        its neighbours' reference tips; a neighbour still unknown is none (the run's end)."""
        if not self.cut:
            return Moments(), Moments()
        rows = [r for r in (self.before, self.tip_ref, self.after) if r is not None]
        k = 0 if self.before is None else 1
        tip_ref = np.array(rows)
        tip_sim = tip_ref.copy()
        tip_sim[k] = self.tip_sim  # the neighbours' errors are not read
        along, contour = split_following_error(tip_ref, tip_sim, dt_s)
        return Moments.of(along[k : k + 1]), Moments.of(contour[k : k + 1])


@dataclass(frozen=True, eq=False)
class ServoFigures:
    """The servo's figures of the samples ``span`` of a run: the largest |ref - sim| of each
    axis while cutting (-inf: none), the largest |drive effort| and the saturated cycles of
    each axis (None: no drive model), and the moments of the tip's following error along the
    path and across it (`split_following_error`) over the cutting samples.

    The split differentiates the reference tip centrally. A window's edge sample whose
    neighbour is not in its result (no margin) waits in ``open`` for the neighbour window's
    tip (``+``), or for the run's end (`entry`)."""

    span: tuple[int, int]
    cutting: int
    following_max: np.ndarray
    effort_peak: np.ndarray | None
    saturated: np.ndarray | None
    along: Moments
    contour: Moments
    dt_s: float
    first_tip: np.ndarray | None  # the reference tips of the first and last samples
    last_tip: np.ndarray | None
    open: tuple[_Open, ...] = ()

    @classmethod
    def of(
        cls, result: RunResult, own: slice, first: int = 0, *, at_run_end: bool = False
    ) -> ServoFigures:
        """The figures of the samples ``own`` of ``result``, the run's samples from ``first``
        on; the tip's split reads one neighbour either side, the margin's where ``result`` has
        one. ``at_run_end``: the last owned sample is the run's last (else, without a margin
        after it, it waits for the next window's first)."""
        start, stop = own.start, own.stop
        n = len(result.t_s)
        cut = np.asarray(result.cutting[own])
        rows = cut_rows(cut, start)
        tip_ref, tip_sim = result.tool_ref.tip_mm, result.tool_sim.tip_mm
        lo, hi = max(start - SUMMARY_MARGIN_CYCLES, 0), stop + SUMMARY_MARGIN_CYCLES
        along, contour = split_following_error(tip_ref[lo:hi], tip_sim[lo:hi], result.dt_s)
        inner = slice(start - lo, stop - lo)
        # Edge samples without their neighbour: the first unless it is the run's first, the
        # last unless it is the run's last.
        edges = set()
        if start < stop and start == 0 and first > 0:
            edges.add(start)
        if start < stop and stop == n and not at_run_end:
            edges.add(stop - 1)
        counted = cut.copy()
        counted[[i - start for i in edges]] = False
        effort, saturated = result.drive_effort, result.saturated
        return cls(
            span=(first, first + stop - start),
            cutting=int(np.count_nonzero(cut)),
            following_max=readonly(column_peaks(result.axes_ref.q, rows, result.axes_sim.q)),
            effort_peak=None if effort is None else readonly(column_peaks(effort, own)),
            saturated=(
                None
                if saturated is None
                else readonly([np.count_nonzero(column) for column in saturated[own].T], None)
            ),
            along=Moments.of(along[inner][counted]),
            contour=Moments.of(contour[inner][counted]),
            dt_s=result.dt_s,
            first_tip=np.array(tip_ref[start]) if start < stop else None,
            last_tip=np.array(tip_ref[stop - 1]) if start < stop else None,
            open=tuple(
                _Open(
                    first + i - start,
                    at_run_end and i == stop - 1,
                    bool(result.cutting[i]),
                    np.array(tip_ref[i]),
                    np.array(tip_sim[i]),
                    np.array(tip_ref[i - 1]) if i > 0 else None,
                    np.array(tip_ref[i + 1]) if i + 1 < n else None,
                )
                for i in sorted(edges)
            ),
        )

    def __add__(self, other: ServoFigures) -> ServoFigures:
        along, contour = self.along + other.along, self.contour + other.contour
        still_open = []
        for waiting in self.open + other.open:
            # The samples either side of the join meet their neighbours.
            rec = waiting.met(
                self.last_tip if waiting.index == other.span[0] else None,
                other.first_tip if waiting.index == self.span[1] - 1 else None,
            )
            if rec.ready():
                a, c = rec.split(self.dt_s)
                along, contour = along + a, contour + c
            else:
                still_open.append(rec)
        return ServoFigures(
            span=(self.span[0], other.span[1]),
            cutting=self.cutting + other.cutting,
            following_max=readonly(np.maximum(self.following_max, other.following_max)),
            effort_peak=_joined(self.effort_peak, other.effort_peak, "drive efforts", np.maximum),
            saturated=_joined(self.saturated, other.saturated, "saturation counts", np.add),
            along=along,
            contour=contour,
            dt_s=self.dt_s,
            first_tip=self.first_tip if self.first_tip is not None else other.first_tip,
            last_tip=other.last_tip if other.last_tip is not None else self.last_tip,
            open=tuple(still_open),
        )

    def entry(self, machine: Machine, settings: Any) -> dict[str, Any]:
        """The report's ``servo`` (`servo_summary`) of the run these figures end: a sample
        still waiting for its right neighbour is the run's last."""
        along, contour = self.along, self.contour
        for rec in self.open:
            if rec.before is None and rec.index != 0:
                raise MachineSimError(
                    f"RunSummary: sample {rec.index} has no left neighbour: the summary covers "
                    f"samples [{self.span[0]}, {self.span[1]}), expected the run from sample 0"
                )
            a, c = rec.split(self.dt_s)
            along, contour = along + a, contour + c
        return servo_entry(
            machine,
            settings,
            following_max=self.following_max if self.cutting else None,
            effort_peak=self.effort_peak,
            saturated_cycles=self.saturated,
            tip=tip_entry(along, contour),
        )


@dataclass(frozen=True, eq=False)
class RunSummary:
    """The mergeable summary of the samples ``[start, stop)`` of a run (`of_window`)."""

    start: int
    stop: int
    dt_s: float
    cutting_before: int  # cutting samples of the run before ``start``
    cutting: int  # cutting samples owned
    # Each error series over the cutting samples (a plain dict: a summary pickles, for the
    # windows run on workers).
    errors: Mapping[str, Moments]
    ref_peaks: np.ndarray  # (3, 5) the references' largest |qd|, |qdd|, |jerk|
    feed: FeedFigures
    servo: ServoFigures

    @classmethod
    def of_window(
        cls,
        result: RunResult,
        machine: Machine,
        settings: Any = None,
        *,
        offset: int,
        owned: slice,
        cutting_before: int | None = None,
        at_run_end: bool = False,
    ) -> RunSummary:
        """The summary of the samples ``owned`` of ``result``, which are the run's samples
        ``offset + owned.start`` to ``offset + owned.stop`` (``result`` holds the run's
        samples from ``offset`` on; those outside ``owned`` are margin, read only as
        neighbours). ``cutting_before``: the run's cutting samples before the first owned one
        (may be left out only for a window at the run's start). ``at_run_end``: the last
        owned sample is the run's last (it then needs no neighbour; left False, it waits for
        one until `report_parts`, which gives the same figures but for the rms's last bits).
        ``settings`` is not read (the report takes its settings from `report_parts`)."""
        del settings
        n = result.check_shapes()
        start, stop = owned.start, owned.stop
        if (
            owned.step not in (None, 1)
            or not isinstance(start, int)
            or not isinstance(stop, int)
            or not 0 <= start <= stop <= n
            or offset < 0
        ):
            raise MachineSimError(
                f"RunSummary.of_window: owned = {owned!r} at offset {offset}: expected "
                f"slice(i0, i1) with 0 <= i0 <= i1 <= {n} (the window's samples) and offset >= 0"
            )
        first = offset + start
        if cutting_before is None:
            if first != 0:
                raise MachineSimError(
                    f"RunSummary.of_window: the window starts at sample {first}: pass "
                    "cutting_before (the run's cutting samples before it)"
                )
            cutting_before = 0
        if cutting_before < 0:
            raise MachineSimError(
                f"RunSummary.of_window: cutting_before = {cutting_before}: expected >= 0"
            )
        own = slice(start, stop)
        cut = np.asarray(result.cutting[own])
        return cls(
            start=first,
            stop=first + stop - start,
            dt_s=result.dt_s,
            cutting_before=cutting_before,
            cutting=int(np.count_nonzero(cut)),
            errors=error_moments(result.errors, cut_rows(cut, start)),
            ref_peaks=readonly(reference_peaks(result, own)),
            feed=FeedFigures.of(result, machine, own, cutting_before),
            servo=ServoFigures.of(result, own, first, at_run_end=at_run_end),
        )

    def with_window(
        self, result: RunResult, machine: Machine, *, offset: int, owned: slice
    ) -> RunSummary:
        """This summary merged with that of the next window (`of_window`; its
        ``cutting_before`` is this summary's): the windows one after the other."""
        after = self.cutting_before + self.cutting
        part = RunSummary.of_window(
            result, machine, offset=offset, owned=owned, cutting_before=after
        )
        return self.merge(part)

    def merge(self, other: RunSummary) -> RunSummary:
        """The summary of this window's samples and the next window's (``other``)."""
        if other.start != self.stop or other.cutting_before != self.cutting_before + self.cutting:
            raise MachineSimError(
                f"merge: the windows [{self.start}, {self.stop}) and [{other.start}, "
                f"{other.stop}) with {self.cutting_before} and {other.cutting_before} cutting "
                "samples before them are not neighbours: expected the second to start at "
                f"sample {self.stop} after {self.cutting_before + self.cutting} cutting samples"
            )
        if list(self.errors) != list(other.errors) or self.dt_s != other.dt_s:
            raise MachineSimError(
                f"merge: the windows' error series {list(self.errors)} and {list(other.errors)} "
                f"or servo periods {self.dt_s} and {other.dt_s} s differ: expected two windows "
                "of one run"
            )
        return RunSummary(
            start=self.start,
            stop=other.stop,
            dt_s=self.dt_s,
            cutting_before=self.cutting_before,
            cutting=self.cutting + other.cutting,
            errors={k: m + other.errors[k] for k, m in self.errors.items()},
            ref_peaks=readonly(np.maximum(self.ref_peaks, other.ref_peaks)),
            feed=self.feed + other.feed,
            servo=self.servo + other.servo,
        )

    def report_parts(
        self,
        timed: Sequence[Any],
        planner: str,
        machine: Machine,
        limits_scale: tuple[float, float, float],
        settings: Any,
    ) -> dict[str, Any]:
        """The report's ``errors``, ``axes``, ``feed`` and ``servo`` of the summarised run:
        what `error_summary`, `axis_peaks`, `feed_summary` and `servo_summary` give.
        ``timed``: the passes (`TimedPass`), of which only the scalars are read."""
        return {
            "errors": errors_entry(self.errors),
            "axes": axis_peaks_entry(self.ref_peaks, machine, limits_scale),
            "feed": self.feed.entry(timed, planner, machine, self.dt_s),
            "servo": self.servo.entry(machine, settings),
        }


def merge(a: RunSummary, b: RunSummary) -> RunSummary:
    """The summary of window ``a``'s samples and the next window's (``b``)."""
    return a.merge(b)
