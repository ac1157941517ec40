"""The report's run statistics from their reductions: the few numbers a run's samples reduce
to (extremes, counts, sums of squares, the worst Jacobian condition), and the report's dicts
built from them. The whole-run report (`machine_sim.evaluate.report`) and the one summarised
window by window (`machine_sim.evaluate.online`) reduce the samples alike and build their
dicts here, so that the two agree by construction."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from machine_sim.control.feasibility import KINDS
from machine_sim.evaluate.metrics import ErrorStats
from machine_sim.machine.kinematics import forward_kinematics, jacobian_condition
from machine_sim.machine.model import Machine

__all__ = [
    "BINDING_RATIO",
    "CONDITION_STRIDE",
    "POLE_HINT_FACTOR",
    "BindingCounts",
    "Moments",
    "angle_from_pole_rad",
    "axis_peaks_entry",
    "binding_counts",
    "column_peaks",
    "conditioning_entry",
    "cutting_rows",
    "errors_entry",
    "feed_entry",
    "pole_held",
    "servo_entry",
    "shares_of_counts",
    "tip_entry",
    "worst_condition",
]

POLE_HINT_FACTOR = 2.0
"""When the samples that the pole axis's limits hold back near the pole make the cutting time
more than this many times what it would be without them, the summary says so and names the
remedies."""
BINDING_RATIO = 0.9
"""A sample binds on a joint limit only when its largest ratio to one reaches this (issue 23:
a sample at 3 % of X's velocity limit is not bound by it)."""
# Below this largest ratio to any limit a sample is at rest (rounding of a command at rest).
_AT_REST_RATIO = 1e-9
# The labels of a share: the six commonest (axis, limit) pairs, then "feed" and "none".
_BINDING_LABELS = 6
# Near the pole: the tool axis within this angle of the pole axis (|A| below it on an AC table).
_NEAR_POLE_RAD = np.radians(10.0)
# The Jacobian's condition number is evaluated on every this-many-th cutting sample (a 5x5 SVD
# each): the servo rate samples the path far more finely than the condition changes.
CONDITION_STRIDE = 10
# A condition number above this is a singular Jacobian to float64 (its smallest singular value
# is rounding of the largest): the tool axis on the pole axis, where the pole angle is free.
_SINGULAR_CONDITION = 1e12


@dataclass(frozen=True)
class Moments:
    """What the report keeps of one series over some samples: how many, how many NaN, the
    least, greatest and largest |value| (NaN if any is NaN, as `np.min` / `np.max`; ±inf
    without samples) and the sum of squares. ``a + b``: those of both's samples."""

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
        """`error_stats` of the samples; None where all of them are NaN (or none). The rms is
        sqrt(sum_sq / count): np.sqrt(np.mean(x**2)) to the bit for one reduction (np.mean
        divides np.add's sum)."""
        if self.nan == self.count:
            return None
        return ErrorStats.from_moments(self.low, self.high, self.sum_sq, self.count)

    def rms(self) -> float:
        """The root mean square (NaN without samples)."""
        return float(np.sqrt(self.sum_sq / self.count)) if self.count else float("nan")


def column_peaks(
    x: np.ndarray, rows: slice | np.ndarray, minus: np.ndarray | None = None
) -> np.ndarray:
    """The largest |x| (or |x - minus|) of each column of ``x`` ``(N, k)`` over ``rows``, NaN
    if one is NaN, -inf for none: column by column, which is ~10x faster than numpy's
    reduction over axis 0 of an (N, 5) array (a max is exact in any order)."""
    peaks = np.empty(x.shape[1])
    for i in range(x.shape[1]):
        column = x[rows, i] if minus is None else x[rows, i] - minus[rows, i]
        peaks[i] = np.abs(column).max(initial=-np.inf)
    return peaks


def errors_entry(moments: Mapping[str, Moments]) -> dict[str, dict[str, float] | None]:
    """The report's errors: each series's statistics over the cutting samples and max |e|;
    ``None`` where the error is not defined (a §4 motion has no design surface)."""
    out: dict[str, dict[str, float] | None] = {}
    for key, m in moments.items():
        st = m.stats()
        out[key] = None if st is None else {**st.as_dict(), "max_abs": max(st.max_neg, st.max_pos)}
    return out


def axis_peaks_entry(
    peaks: np.ndarray, machine: Machine, limits_scale: tuple[float, float, float]
) -> dict[str, dict[str, object]]:
    """`axis_peaks` of the references' peak |velocity|, |acceleration| and |jerk| ``(3, 5)``."""
    v_scale, a_scale, j_scale = limits_scale
    axes: dict[str, dict[str, object]] = {}
    for i, name in enumerate(machine.axis_names):
        axes[name] = {
            "unit": "mm" if machine.is_linear[i] else "rad",
            "peak_velocity_ref": float(peaks[0, i]),
            "velocity_limit": float(machine.velocity_max[i] * v_scale),
            "peak_acceleration_ref": float(peaks[1, i]),
            "acceleration_limit": float(machine.acceleration_max[i] * a_scale),
            "peak_jerk_ref": float(peaks[2, i]),
            "jerk_limit": float(machine.jerk_max[i] * j_scale),
        }
    return axes


@dataclass(frozen=True)
class BindingCounts:
    """What binds how many samples (`binding_counts`); ``a + b`` counts both's samples."""

    samples: int
    moving: int
    none: int
    bound: Mapping[int, int]  # (axis * 3 + kind) -> bound samples

    def __add__(self, other: BindingCounts) -> BindingCounts:
        bound = dict(self.bound)
        for code, n in other.bound.items():
            bound[code] = bound.get(code, 0) + n
        return BindingCounts(
            self.samples + other.samples, self.moving + other.moving, self.none + other.none, bound
        )


def binding_counts(ratio: np.ndarray, axis: np.ndarray, kind: np.ndarray) -> BindingCounts:
    """The counts `binding_shares` divides: samples, moving samples, samples at rest or
    unknown, and the bound samples of each (axis, limit) code ``axis * 3 + kind``."""
    ratio = np.asarray(ratio, dtype=float)
    bound = ratio >= BINDING_RATIO
    moving = ~bound & (ratio > _AT_REST_RATIO)  # NaN compares false: "none"
    # One code per (axis, kind), counted as integers; labelled only for the commonest.
    codes, counts = np.unique(axis[bound] * len(KINDS) + kind[bound], return_counts=True)
    return BindingCounts(
        samples=len(ratio),
        moving=int(np.count_nonzero(moving)),
        none=int(np.count_nonzero(~bound & ~moving)),
        bound=dict(zip(codes.tolist(), counts.tolist(), strict=True)),
    )


def shares_of_counts(counts: BindingCounts, axis_names: Sequence[str]) -> dict[str, float]:
    """`binding_shares` of its counts: the six commonest (axis, limit) labels (ties in code
    order), then feed and none; ``{}`` without samples."""
    n = counts.samples
    if n == 0:
        return {}
    codes = np.array(sorted(counts.bound), dtype=np.int64)
    bound = np.array([counts.bound[c] for c in codes.tolist()], dtype=np.int64)
    order = np.argsort(-bound, kind="stable")
    shares = {
        f"{axis_names[codes[i] // len(KINDS)]} {KINDS[codes[i] % len(KINDS)]}": float(bound[i] / n)
        for i in order[:_BINDING_LABELS]
    }
    shares["feed"] = float(counts.moving / n)
    shares["none"] = float(counts.none / n)
    return shares


def feed_entry(
    timed: Sequence[Any],
    planner: str,
    machine: Machine,
    *,
    binding: dict[str, float],
    ratio_max: float | None,
    pole_s: float,
    conditioning: dict[str, Any],
) -> dict[str, Any]:
    """`feed_summary` of the passes' scalars and the figures of their samples."""
    cutting_s = float(sum(tp.cycle_time_s for tp in timed))
    return {
        "planner": planner,
        "cutting_time_lower_bound_s": float(sum(tp.cycle_time_lower_bound_s for tp in timed)),
        "stops": int(sum(tp.stops for tp in timed)),
        "rounds_max": int(max((tp.rounds for tp in timed), default=0)),
        "command_limit_ratio_max": ratio_max,
        "binding_share": binding,
        "pole_time_s": float(pole_s),
        "pole_hint": cutting_s > POLE_HINT_FACTOR * max(cutting_s - pole_s, 1e-9),
        "pole_half_angle_deg": float(np.degrees(machine.pole_half_angle_rad)),
        "pole_axis": machine.axis_names[machine.pole_axis],
        **conditioning,
    }


def pole_held(
    tool_axis: np.ndarray, sched: Mapping[str, np.ndarray], cut: np.ndarray, machine: Machine
) -> np.ndarray:
    """The cutting samples ``(N,)`` held back by the pole axis: the tool axis near the pole
    and the command at 0.9 of one of the pole axis's limits."""
    held = cut & (sched["binding_axis"] == machine.pole_axis) & (sched["limit_ratio"] > 0.9)
    rows = np.flatnonzero(held)  # the angle only where it decides
    held[rows] = angle_from_pole_rad(tool_axis[rows], machine) < _NEAR_POLE_RAD
    return held


def angle_from_pole_rad(tool_axis: np.ndarray, machine: Machine) -> np.ndarray:
    """Angle ``(...)`` between a tool axis ``(..., 3)`` and the pole axis (either sense): the
    pole axis is the chain's leftmost rotary factor, so its direction is fixed in the
    workpiece frame."""
    u = machine.chain.direction[machine.chain.rotary_factors[0]]
    sine = np.linalg.norm(np.cross(tool_axis, u), axis=-1)
    return np.arctan2(sine, np.abs(tool_axis @ u))


def cutting_rows(cut: np.ndarray, cutting_before: int) -> np.ndarray:
    """The samples of ``cut`` ``(N,)`` whose Jacobian the report conditions: every
    `CONDITION_STRIDE`-th cutting sample of the run, counted from its first, when
    ``cutting_before`` cutting samples come before these."""
    return np.flatnonzero(cut)[(-cutting_before) % CONDITION_STRIDE :: CONDITION_STRIDE]


def worst_condition(q: np.ndarray, machine: Machine) -> tuple[float, np.ndarray] | None:
    """The largest Jacobian condition number over the axis values ``q`` ``(M, 5)`` (the
    first of equals; NaN counts as largest, as in `np.argmax`) and its axis values; None
    for ``M = 0``."""
    if len(q) == 0:
        return None
    condition = jacobian_condition(machine, q)
    worst = int(np.argmax(condition))
    return float(condition[worst]), np.array(q[worst])


def conditioning_entry(worst: tuple[float, np.ndarray] | None, machine: Machine) -> dict[str, Any]:
    """The Jacobian's condition number along the cut at the commanded axes (tool-axis rows
    scaled by the tool length): its largest value (`worst_condition`), and how close to the
    pole the tool axis of those axes was there (inside the pole cone it is off the path's by
    the pole rule)."""
    if worst is None:
        return {
            "jacobian_condition_max": None,
            "jacobian_singular": False,
            "jacobian_condition_at_pole_deg": None,
        }
    condition, q = worst
    axis = forward_kinematics(machine, q)[1]
    singular = not condition < _SINGULAR_CONDITION
    return {
        "jacobian_condition_max": None if singular else condition,
        "jacobian_singular": singular,
        "jacobian_condition_at_pole_deg": float(np.degrees(angle_from_pole_rad(axis, machine))),
    }


def tip_entry(along: Moments, contour: Moments) -> dict[str, float | None]:
    """The tip's following error while cutting (the moments of its along-path and contour
    parts over the cutting samples): the largest of each and their rms."""
    if along.count == 0:
        return dict.fromkeys(
            ("along_path_max_mm", "along_path_rms_mm", "contour_max_mm", "contour_rms_mm")
        )
    return {
        "along_path_max_mm": along.abs_max,
        "along_path_rms_mm": along.rms(),
        "contour_max_mm": contour.high,
        "contour_rms_mm": contour.rms(),
    }


def servo_entry(
    machine: Machine,
    settings: Any,
    *,
    following_max: np.ndarray | None,
    effort_peak: np.ndarray | None,
    saturated_cycles: np.ndarray | None,
    tip: dict[str, float | None],
) -> dict[str, Any]:
    """`servo_summary` of its per-axis figures ``(5,)``: the largest following error while
    cutting (None: no cutting sample), the peak |drive effort| and the saturated cycles
    (None: no drive model), and the tip's following error split."""
    axes: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(machine.axis_names):
        linear = bool(machine.is_linear[i])
        scale = 1.0 if linear else float(np.degrees(1.0))
        unit = "mm" if linear else "deg"
        axes[name] = {
            "unit": unit,
            "following_error_max": (
                float(following_max[i]) * scale if following_max is not None else None
            ),
            "peak_drive_effort": float(effort_peak[i]) if effort_peak is not None else None,
            "drive_limit": float(machine.force_max[i]),
            "drive_limit_unit": "N" if linear else "N m",
            "saturated_cycles": int(saturated_cycles[i]) if saturated_cycles is not None else 0,
            "encoder_count": float(settings.resolution[i]) * scale or None,
        }
    return {
        "ideal": bool(settings.ideal),
        "structure": settings.structure,
        **(cascade_settings(settings, machine) if settings.cascade else {}),
        "tip_following_error": tip,
        "delay_cycles": dict(
            zip(machine.axis_names, (int(d) for d in settings.delay_cycles), strict=True)
        ),
        "velocity_filter_hz": float(settings.velocity_filter_hz),
        "inertia_error": float(settings.inertia_error),
        "friction_error": float(settings.friction_error),
        "gravity_feed_forward": bool(settings.gravity_feed_forward),
        "axes": axes,
    }


def cascade_settings(settings: Any, machine: Machine) -> dict[str, Any]:
    """The cascade's tuning and drive mechanics as applied, per axis name."""

    def per_axis(values: Any, scale: Any = 1.0) -> dict[str, float]:
        scaled = np.asarray(values, dtype=float) * scale
        return {n: float(v) for n, v in zip(machine.axis_names, scaled, strict=True)}

    to_display = np.where(machine.is_linear, 1.0, np.degrees(1.0))  # mm, deg
    return {
        "position_gain_per_s": per_axis(settings.position_gain_per_s),
        "velocity_bandwidth_hz": per_axis(settings.velocity_bandwidth_hz),
        "velocity_integral_hz": per_axis(settings.velocity_integral_hz),
        "current_bandwidth_hz": float(settings.current_bandwidth_hz),
        "friction_feed_forward": float(settings.friction_feed_forward),
        "resonance_hz": per_axis(settings.resonance_hz),
        "backlash_mm_or_deg": per_axis(settings.backlash, to_display),
    }
