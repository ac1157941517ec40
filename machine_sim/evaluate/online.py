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
  centrally: a window's first and last samples need their neighbours in the run, which the
  window's ``result`` carries as MARGIN samples it does not own (`SUMMARY_MARGIN_CYCLES`
  either side; none before the run's first sample or after its last).

Merging checks that the windows are neighbours and that no owned sample missed its margin:
a window summarised without its neighbour cannot join the run silently.
"""

from __future__ import annotations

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
"""Samples a window's result must carry either side of those it owns (the central difference
of the reference tip in `split_following_error`), except at the run's ends."""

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
class ServoFigures:
    """The servo's figures of some samples: the largest |ref - sim| of each axis while
    cutting (-inf: none), the largest |drive effort| and the saturated cycles of each axis
    (None: no drive model), and the moments of the tip's following error along the path and
    across it (`split_following_error`) over the cutting samples."""

    following_max: np.ndarray
    effort_peak: np.ndarray | None
    saturated: np.ndarray | None
    along: Moments
    contour: Moments

    @classmethod
    def of(cls, result: RunResult, own: slice) -> ServoFigures:
        """The figures of the samples ``own`` of ``result``; the tip's split reads one
        neighbour either side, the margin's where ``result`` has one."""
        start, stop = own.start, own.stop
        cut = np.asarray(result.cutting[own])
        rows = cut_rows(cut, start)
        lo, hi = max(start - SUMMARY_MARGIN_CYCLES, 0), stop + SUMMARY_MARGIN_CYCLES
        along, contour = split_following_error(
            result.tool_ref.tip_mm[lo:hi], result.tool_sim.tip_mm[lo:hi], result.dt_s
        )
        inner = slice(start - lo, stop - lo)
        effort, saturated = result.drive_effort, result.saturated
        return cls(
            following_max=readonly(column_peaks(result.axes_ref.q, rows, result.axes_sim.q)),
            effort_peak=None if effort is None else readonly(column_peaks(effort, own)),
            saturated=(
                None
                if saturated is None
                else readonly([np.count_nonzero(column) for column in saturated[own].T], None)
            ),
            along=Moments.of(along[inner][cut]),
            contour=Moments.of(contour[inner][cut]),
        )

    def __add__(self, other: ServoFigures) -> ServoFigures:
        return ServoFigures(
            following_max=readonly(np.maximum(self.following_max, other.following_max)),
            effort_peak=_joined(self.effort_peak, other.effort_peak, "drive efforts", np.maximum),
            saturated=_joined(self.saturated, other.saturated, "saturation counts", np.add),
            along=self.along + other.along,
            contour=self.contour + other.contour,
        )

    def entry(self, machine: Machine, settings: Any) -> dict[str, Any]:
        """The report's ``servo`` (`servo_summary`)."""
        return servo_entry(
            machine,
            settings,
            following_max=self.following_max if self.along.count else None,
            effort_peak=self.effort_peak,
            saturated_cycles=self.saturated,
            tip=tip_entry(self.along, self.contour),
        )


@dataclass(frozen=True, eq=False)
class RunSummary:
    """The mergeable summary of the samples ``[start, stop)`` of a run (`of_window`)."""

    start: int
    stop: int
    dt_s: float
    cutting_before: int  # cutting samples of the run before ``start``
    cutting: int  # cutting samples owned
    # The first owned sample lacked its left neighbour (and is not the run's first), or the
    # last its right one (only the run's last may).
    open_start: bool
    open_end: bool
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
    ) -> RunSummary:
        """The summary of the samples ``owned`` of ``result``, which are the run's samples
        ``offset + owned.start`` to ``offset + owned.stop`` (``result`` holds the run's
        samples from ``offset`` on; those outside ``owned`` are margin, read only as
        neighbours). ``cutting_before``: the run's cutting samples before the first owned one
        (may be left out only for a window at the run's start). ``settings`` is not read (the
        report takes its settings from `report_parts`)."""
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
            open_start=stop > start and start == 0 and first > 0,
            open_end=stop > start and stop == n,
            errors=error_moments(result.errors, cut_rows(cut, start)),
            ref_peaks=readonly(reference_peaks(result, own)),
            feed=FeedFigures.of(result, machine, own, cutting_before),
            servo=ServoFigures.of(result, own),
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
        empty_a, empty_b = self.start == self.stop, other.start == other.stop
        if (self.open_end and not empty_b) or (other.open_start and not empty_a):
            raise MachineSimError(
                f"merge: sample {self.stop - 1 if self.open_end else other.start} was summarised "
                f"without its neighbour: a window's result must carry {SUMMARY_MARGIN_CYCLES} "
                "margin sample(s) either side, except at the run's ends"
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
            open_start=self.open_start if not empty_a else other.open_start,
            open_end=other.open_end if not empty_b else self.open_end,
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
