"""The report's statistics online: a run summarised window by window (issue 25).

A window is a stretch of consecutive servo samples. `RunSummary.of_window` reduces a
`RunResult` of one window's samples to the few numbers the report needs (extremes, counts,
sums of squares, the worst Jacobian condition and where it was); `merge` joins the summaries
of two neighbouring windows into that of both; `RunSummary.report_parts` turns the summary of
the whole run into the dicts that `error_summary`, `axis_peaks`, `feed_summary` and
`servo_summary` give for the whole-run result:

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
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from machine_sim._arrays import readonly
from machine_sim.errors import MachineSimError
from machine_sim.evaluate.following_error import split_following_error
from machine_sim.evaluate.metrics import ErrorStats
from machine_sim.evaluate.report import (
    BindingCounts,
    axis_peaks_entry,
    binding_counts,
    conditioning_entry,
    cutting_rows,
    error_entry,
    feed_entry,
    pole_held,
    servo_entry,
    shares_of_counts,
    tip_entry,
    worst_condition,
)
from machine_sim.evaluate.results import RunResult
from machine_sim.machine.model import Machine

__all__ = ["SUMMARY_MARGIN_CYCLES", "Moments", "RunSummary", "merge"]

SUMMARY_MARGIN_CYCLES = 1
"""Samples a window's result must carry either side of those it owns (the central difference
of the reference tip in `split_following_error`), except at the run's ends."""


@dataclass(frozen=True)
class Moments:
    """What a summary keeps of one series over some samples: how many, how many NaN, the
    least, greatest and largest |value| (NaN if any is NaN, as `np.min` / `np.max`; ±inf
    without samples) and the sum of squares."""

    count: int = 0
    nan: int = 0
    low: float = np.inf
    high: float = -np.inf
    abs_max: float = -np.inf
    sum_sq: float = 0.0

    @classmethod
    def of(cls, values: np.ndarray) -> Moments:
        """The moments of ``values`` ``(M,)``."""
        if len(values) == 0:
            return cls()
        return cls(
            count=len(values),
            nan=int(np.count_nonzero(np.isnan(values))),
            low=float(values.min()),
            high=float(values.max()),
            abs_max=float(np.abs(values).max()),
            sum_sq=float(np.sum(values**2)),
        )

    def __add__(self, other: Moments) -> Moments:
        return Moments(
            count=self.count + other.count,
            nan=self.nan + other.nan,
            low=float(np.minimum(self.low, other.low)),  # NaN wins, as in np.min
            high=float(np.maximum(self.high, other.high)),
            abs_max=float(np.maximum(self.abs_max, other.abs_max)),
            sum_sq=self.sum_sq + other.sum_sq,
        )

    def stats(self) -> ErrorStats | None:
        """`error_stats` of the samples; None where all of them are NaN (or none)."""
        if self.nan == self.count:
            return None
        return ErrorStats.from_moments(self.low, self.high, self.sum_sq, self.count)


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


def _peak(a: np.ndarray | None, b: np.ndarray | None, what: str) -> np.ndarray | None:
    """Element-wise max (NaN wins) of two per-axis peaks, both None or neither."""
    if a is None or b is None:
        if (a is None) != (b is None):
            raise MachineSimError(f"merge: one window has {what} and the other none")
        return None
    return readonly(np.maximum(a, b), None)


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
    errors: Mapping[str, Moments]  # each error series over the cutting samples
    ref_peaks: np.ndarray  # (3, 5) the references' largest |qd|, |qdd|, |jerk|
    scheduled: bool  # the result has a feed schedule
    binding: BindingCounts  # over the cutting samples
    ratio_max: float  # np.nanmax of the cutting samples' limit ratio (NaN: none)
    pole_cycles: int  # cutting samples held back by the pole axis (`pole_held`)
    condition: tuple[float, np.ndarray] | None  # worst Jacobian condition and its q
    following_max: np.ndarray  # (5,) largest |ref - sim| while cutting (-inf: none)
    effort_peak: np.ndarray | None  # (5,) largest |drive effort|
    saturated: np.ndarray | None  # (5,) saturated cycles
    along: Moments = field(default_factory=Moments)  # tip error along the path, cutting
    contour: Moments = field(default_factory=Moments)  # and across it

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
        return cls._reduce(result, machine, start, stop, first, cutting_before)

    @classmethod
    def _reduce(
        cls,
        result: RunResult,
        machine: Machine,
        start: int,
        stop: int,
        first: int,
        cutting_before: int,
    ) -> RunSummary:
        own = slice(start, stop)
        cut = np.asarray(result.cutting[own])
        # The owned cutting samples: a slice where all cut (no copies), else their indices.
        rows: slice | np.ndarray = own if cut.all() else start + np.flatnonzero(cut)
        sched = {k: v[own] for k, v in result.schedule.items()}
        ref, sim = result.axes_ref, result.axes_sim
        # The split reads one neighbour either side: the margin's, where the window has one.
        lo, hi = max(start - SUMMARY_MARGIN_CYCLES, 0), stop + SUMMARY_MARGIN_CYCLES
        along, contour = split_following_error(
            result.tool_ref.tip_mm[lo:hi], result.tool_sim.tip_mm[lo:hi], result.dt_s
        )
        inner = slice(start - lo, start - lo + stop - start)
        effort, saturated = result.drive_effort, result.saturated
        return cls(
            start=first,
            stop=first + stop - start,
            dt_s=result.dt_s,
            cutting_before=cutting_before,
            cutting=int(np.count_nonzero(cut)),
            open_start=stop > start and start == 0 and first > 0,
            open_end=stop > start and stop == len(result.t_s),
            errors=MappingProxyType({k: Moments.of(v[rows]) for k, v in result.errors.items()}),
            ref_peaks=readonly(np.stack([_column_peaks(getattr(ref, k), own) for k in _PEAKS])),
            scheduled=bool(sched),
            binding=_binding(sched, cut),
            ratio_max=_nanmax(sched["limit_ratio"][cut]) if sched else np.nan,
            pole_cycles=_pole_cycles(result.tool_cmd.tool_axis[own], sched, cut, machine),
            condition=worst_condition(
                result.axes_cmd.q[own][cutting_rows(cut, cutting_before)], machine
            ),
            following_max=readonly(_column_peaks(ref.q, rows, sim.q)),
            effort_peak=None if effort is None else readonly(_column_peaks(effort, own)),
            saturated=(
                None
                if saturated is None
                else readonly([np.count_nonzero(saturated[own, i]) for i in range(5)], None)
            ),
            along=Moments.of(along[inner][cut]),
            contour=Moments.of(contour[inner][cut]),
        )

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
        if list(self.errors) != list(other.errors) or self.scheduled != other.scheduled:
            raise MachineSimError(
                f"merge: the windows' error series {list(self.errors)} and {list(other.errors)} "
                "(or their feed schedules) differ: expected two windows of one run"
            )
        if self.dt_s != other.dt_s:
            raise MachineSimError(f"merge: servo periods {self.dt_s} and {other.dt_s} s differ")
        return RunSummary(
            start=self.start,
            stop=other.stop,
            dt_s=self.dt_s,
            cutting_before=self.cutting_before,
            cutting=self.cutting + other.cutting,
            open_start=self.open_start if not empty_a else other.open_start,
            open_end=other.open_end if not empty_b else self.open_end,
            errors=MappingProxyType({k: m + other.errors[k] for k, m in self.errors.items()}),
            ref_peaks=readonly(np.maximum(self.ref_peaks, other.ref_peaks)),
            scheduled=self.scheduled,
            binding=self.binding + other.binding,
            ratio_max=float(np.fmax(self.ratio_max, other.ratio_max)),  # as np.nanmax
            pole_cycles=self.pole_cycles + other.pole_cycles,
            condition=_later_if_worse(self.condition, other.condition),
            following_max=readonly(np.maximum(self.following_max, other.following_max)),
            effort_peak=_peak(self.effort_peak, other.effort_peak, "drive efforts"),
            saturated=_peak_sum(self.saturated, other.saturated),
            along=self.along + other.along,
            contour=self.contour + other.contour,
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
        what `error_summary`, `axis_peaks`, `feed_summary` and `servo_summary` give."""
        errors: dict[str, dict[str, float] | None] = {}
        for key, moments in self.errors.items():
            st = moments.stats()
            errors[key] = None if st is None else error_entry(st)
        binding = shares_of_counts(self.binding, machine.axis_names) if self.scheduled else {}
        has_cut = self.cutting > 0
        feed = feed_entry(
            timed,
            planner,
            machine,
            binding=binding,
            ratio_max=float(self.ratio_max) if self.scheduled and has_cut else None,
            pole_s=self.pole_cycles * self.dt_s,
            conditioning=conditioning_entry(self.condition, machine),
        )
        servo = servo_entry(
            machine,
            settings,
            following_max=self.following_max if has_cut else None,
            effort_peak=self.effort_peak,
            saturated_cycles=self.saturated,
            tip=tip_entry(
                self.along.count,
                along_max=self.along.abs_max,
                along_sum_sq=self.along.sum_sq,
                contour_max=self.contour.high,
                contour_sum_sq=self.contour.sum_sq,
            ),
        )
        return {
            "errors": errors,
            "axes": axis_peaks_entry(self.ref_peaks, machine, limits_scale),
            "feed": feed,
            "servo": servo,
        }


def merge(a: RunSummary, b: RunSummary) -> RunSummary:
    """The summary of window ``a``'s samples and the next window's (``b``)."""
    return a.merge(b)


_PEAKS = ("qd", "qdd", "jerk")  # the references' fields whose peaks the report gives


def _column_peaks(
    x: np.ndarray, rows: slice | np.ndarray, minus: np.ndarray | None = None
) -> np.ndarray:
    """The largest |x| (or |x - minus|) of each column of ``x`` ``(N, 5)`` over ``rows``, NaN
    if one is NaN, -inf for none: column by column, which is ~10x faster than numpy's
    reduction over axis 0 of an (N, 5) array (a max is exact in any order)."""
    peaks = np.empty(x.shape[1])
    for i in range(x.shape[1]):
        column = x[rows, i] if minus is None else x[rows, i] - minus[rows, i]
        peaks[i] = np.abs(column).max(initial=-np.inf)
    return peaks


def _pole_cycles(
    tool_axis: np.ndarray, sched: Mapping[str, np.ndarray], cut: np.ndarray, machine: Machine
) -> int:
    """The cutting samples held back by the pole axis (`pole_held`; none without a schedule)."""
    return int(np.count_nonzero(pole_held(tool_axis, sched, cut, machine))) if sched else 0


def _binding(sched: Mapping[str, np.ndarray], cut: np.ndarray) -> BindingCounts:
    """What binds the cutting samples of a window (nothing without a schedule)."""
    if not sched:
        return BindingCounts(0, 0, 0, {})
    return binding_counts(
        sched["limit_ratio"][cut], sched["binding_axis"][cut], sched["binding_kind"][cut]
    )


def _nanmax(values: np.ndarray) -> float:
    """`np.nanmax` of ``values``, NaN for none or all NaN (without its warning)."""
    known = values[~np.isnan(values)]
    return float(known.max()) if known.size else float("nan")


def _peak_sum(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
    """The sum of two per-axis counts, both None or neither."""
    if a is None or b is None:
        if (a is None) != (b is None):
            raise MachineSimError("merge: one window has saturation counts and the other none")
        return None
    return readonly(a + b, None)
