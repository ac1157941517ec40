"""The report of one run: error statistics, cycle times, axis peaks against the limits
applied, and the ``[expect]`` verdicts; and its summary table as the command line prints it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from machine_sim.control.feasibility import KINDS
from machine_sim.errors import ScenarioError
from machine_sim.evaluate.cut_report import CUT_EXPECTATIONS, cut_figures, cut_lines
from machine_sim.evaluate.following_error import split_following_error
from machine_sim.evaluate.metrics import ErrorStats, error_stats
from machine_sim.evaluate.results import RunResult
from machine_sim.machine.kinematics import forward_kinematics, jacobian_condition
from machine_sim.machine.model import Machine

if TYPE_CHECKING:
    from machine_sim.scenario import ExpectSpec

__all__ = [
    "BINDING_RATIO",
    "EXPECTATIONS",
    "POLE_HINT_FACTOR",
    "BindingCounts",
    "axis_peaks",
    "axis_peaks_entry",
    "binding_counts",
    "binding_shares",
    "conditioning_entry",
    "cutting_rows",
    "error_entry",
    "error_summary",
    "expectations",
    "feed_entry",
    "feed_summary",
    "format_summary",
    "pole_held",
    "servo_entry",
    "servo_summary",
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
_CONDITION_STRIDE = 10
# A condition number above this is a singular Jacobian to float64 (its smallest singular value
# is rounding of the largest): the tool axis on the pole axis, where the pole angle is free.
_SINGULAR_CONDITION = 1e12

EXPECTATIONS = {
    "max_interpolation_error_mm": ("e_interp_mm", "max_abs", "<="),
    "max_jerk_error_mm": ("e_jerk_mm", "max_abs", "<="),
    "max_servo_error_mm": ("e_servo_mm", "max_abs", "<="),
    "max_total_error_mm": ("e_total_mm", "max_abs", "<="),
    "max_orientation_error_deg": ("e_orient_deg", "max_abs", "<="),
    "min_jerk_error_mm": ("e_jerk_mm", "max_abs", ">="),
    "min_interpolation_error_mm": ("e_interp_mm", "max_abs", ">="),
    "max_chord_error_mm": ("e_chord_mm", "max_abs", "<="),
    "min_chord_error_mm": ("e_chord_mm", "max_abs", ">="),
    "max_axis_deviation_deg": ("e_axis_dev_deg", "max_abs", "<="),
}
"""``[expect]`` key → (error series, statistic, comparison)."""

_LABELS = {
    "e_interp_mm": "interpolation",
    "e_jerk_mm": "jerk limit",
    "e_servo_mm": "servo",
    "e_total_mm": "total",
    "e_orient_deg": "orientation deg",
    "e_pole_deg": "pole dev. deg",
    "lag_mm": "tracking lag",
    "e_chord_mm": "chord (program)",
    "e_axis_dev_deg": "axis dev. deg",
}


def error_summary(result: RunResult) -> dict[str, dict[str, float] | None]:
    """Max −, max +, range, RMS and max |e| of each error over the cutting samples; ``None``
    where the error is not defined (a §4 motion has no design surface)."""
    out: dict[str, dict[str, float] | None] = {}
    for key, series in result.errors.items():
        values = series[result.cutting]
        if np.all(np.isnan(values)):
            out[key] = None
            continue
        out[key] = error_entry(error_stats(values))
    return out


def error_entry(st: ErrorStats) -> dict[str, float]:
    """One error's entry of the report: its statistics and max |e|."""
    return {**st.as_dict(), "max_abs": max(st.max_neg, st.max_pos)}


def axis_peaks(
    result: RunResult, machine: Machine, limits_scale: tuple[float, float, float]
) -> dict[str, dict[str, object]]:
    """Per machine axis: the references' peak velocity, acceleration and jerk beside the
    limits actually applied (the machine file's limits times ``[machine.limits]`` scales)."""
    ref = result.axes_ref
    peaks = np.stack([np.abs(ref.qd).max(axis=0), np.abs(ref.qdd).max(axis=0)])
    return axis_peaks_entry(np.vstack([peaks, np.abs(ref.jerk).max(axis=0)]), machine, limits_scale)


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


def binding_shares(
    ratio: np.ndarray, axis: np.ndarray, kind: np.ndarray, axis_names: Sequence[str]
) -> dict[str, float]:
    """What binds each sample, as shares of the samples ``(N,)``: ``"X velocity"`` where the
    sample's largest ratio to a limit (``ratio``, of ``axis`` and ``kind``) is at least
    `BINDING_RATIO`; ``"feed"`` where it moves with every axis below that (the programmed
    feed, or the planner's ramp to it, sets the pace); ``"none"`` at rest (every ratio 0) or
    unknown (NaN: a link move). The six commonest (axis, limit) labels, then feed and none."""
    return shares_of_counts(binding_counts(ratio, axis, kind), axis_names)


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


def _corner_blend_line(blends: dict[str, Any]) -> str:
    """The summary's line on corners: how many blended, what their deviations used and, for a
    program, how many kept their exact stop and why (the report's ``corner_blends``)."""
    line = f"blended corners: {blends['corners']}"
    if "tip_deviation_max_mm" in blends:
        line += (
            f", the largest tip deviation used {blends['tip_deviation_max_mm']:.4f} mm, tool "
            f"axis {blends['axis_deviation_max_deg']:.3f} deg, the narrowest blend "
            f"{blends['half_width_min']:.3f} of a piece each side"
        )
    kept = blends.get("kept")
    if kept is not None:
        why = ", ".join(f"{reason} {n}" for reason, n in kept.items())
        line += f"; kept as exact stops: {sum(kept.values())}" + (f" ({why})" if why else "")
    if blends.get("merged_moves"):
        line += f"; moves merged by G64 Q: {blends['merged_moves']}"
    return line


def feed_summary(
    result: RunResult, timed: Sequence[Any], planner: str, machine: Machine
) -> dict[str, Any]:
    """The schedule: its lower bound, stops and rounds, the command's largest ratio to a
    limit, which axis and limit bind for what share of the cutting time, and the pole's cost
    (time held back by C with the tool axis near the pole)."""
    cut = result.cutting
    sched = result.schedule
    binding: dict[str, float] = {}
    ratio_max = None
    pole_cycles = 0
    if sched:
        binding = binding_shares(
            sched["limit_ratio"][cut],
            sched["binding_axis"][cut],
            sched["binding_kind"][cut],
            machine.axis_names,
        )
        # None without a cutting sample (np.nanmax of nothing would raise).
        ratio_max = float(np.nanmax(sched["limit_ratio"][cut])) if cut.any() else None
        pole_cycles = int(
            np.count_nonzero(pole_held(result.tool_cmd.tool_axis, sched, cut, machine))
        )
    worst = worst_condition(result.axes_cmd.q[cutting_rows(cut, 0)], machine)
    return feed_entry(
        timed,
        planner,
        machine,
        binding=binding if sched else {},
        ratio_max=ratio_max,
        pole_s=pole_cycles * result.dt_s,
        conditioning=conditioning_entry(worst, machine),
    )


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
    held[rows] = _angle_from_pole_rad(tool_axis[rows], machine) < _NEAR_POLE_RAD
    return held


def _angle_from_pole_rad(tool_axis: np.ndarray, machine: Machine) -> np.ndarray:
    """Angle ``(...)`` between a tool axis ``(..., 3)`` and the pole axis (either sense): the
    pole axis is the chain's leftmost rotary factor, so its direction is fixed in the
    workpiece frame."""
    u = machine.chain.direction[machine.chain.rotary_factors[0]]
    sine = np.linalg.norm(np.cross(tool_axis, u), axis=-1)
    return np.arctan2(sine, np.abs(tool_axis @ u))


def cutting_rows(cut: np.ndarray, cutting_before: int) -> np.ndarray:
    """The samples of ``cut`` ``(N,)`` whose Jacobian the report conditions: every
    `_CONDITION_STRIDE`-th cutting sample of the run, counted from its first, when
    ``cutting_before`` cutting samples come before these."""
    return np.flatnonzero(cut)[(-cutting_before) % _CONDITION_STRIDE :: _CONDITION_STRIDE]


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
        "jacobian_condition_at_pole_deg": float(np.degrees(_angle_from_pole_rad(axis, machine))),
    }


def servo_summary(result: RunResult, machine: Machine, settings: Any) -> dict[str, Any]:
    """Per axis: the following error (largest |reference - simulated| while cutting), the peak
    drive effort against the drive's limit, the saturated cycles and the encoder's count; and
    the controller's settings (`machine_sim.control.sensing.ServoSettings`)."""
    cut = result.cutting
    error = np.abs(result.axes_ref.q - result.axes_sim.q)
    effort, saturated = result.drive_effort, result.saturated
    along, contour = split_following_error(
        result.tool_ref.tip_mm, result.tool_sim.tip_mm, result.dt_s
    )
    along, contour = along[cut], contour[cut]
    return servo_entry(
        machine,
        settings,
        following_max=error[cut].max(axis=0) if cut.any() else None,
        effort_peak=np.abs(effort).max(axis=0) if effort is not None else None,
        saturated_cycles=saturated.sum(axis=0) if saturated is not None else None,
        tip=tip_entry(
            len(along),
            along_max=np.abs(along).max(initial=-np.inf),
            along_sum_sq=np.sum(along**2),
            contour_max=contour.max(initial=-np.inf),
            contour_sum_sq=np.sum(contour**2),
        ),
    )


def tip_entry(
    count: int, *, along_max: float, along_sum_sq: float, contour_max: float, contour_sum_sq: float
) -> dict[str, float | None]:
    """The tip's following error while cutting, of ``count`` cutting samples: the largest
    |along-path| and contour errors and their rms (from their sums of squares)."""
    if count == 0:
        return dict.fromkeys(
            ("along_path_max_mm", "along_path_rms_mm", "contour_max_mm", "contour_rms_mm")
        )
    # sqrt(sum / count) is np.sqrt(np.mean(x**2)) to the bit (np.mean divides np.add's sum).
    return {
        "along_path_max_mm": float(along_max),
        "along_path_rms_mm": float(np.sqrt(along_sum_sq / count)),
        "contour_max_mm": float(contour_max),
        "contour_rms_mm": float(np.sqrt(contour_sum_sq / count)),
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
        **(_cascade_settings(settings, machine) if settings.cascade else {}),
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


def _cascade_settings(settings: Any, machine: Machine) -> dict[str, Any]:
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


def _servo_lines(servo: Mapping[str, Any] | None) -> list[str]:
    """Two lines: the drives' peak effort and saturation, and the following errors."""
    if not servo:
        return []
    axes = servo["axes"]
    effort = ", ".join(
        f"{n} {100 * a['peak_drive_effort']:.0f} %"
        for n, a in axes.items()
        if a["peak_drive_effort"] is not None
    )
    saturated = {n: a["saturated_cycles"] for n, a in axes.items() if a["saturated_cycles"]}
    said = ", ".join(f"{n} {c:,}" for n, c in saturated.items()) or "none"
    lines = [f"drives: peak effort {effort}; saturated cycles: {said}"]
    following = ", ".join(
        f"{n} {a['following_error_max']:.4f} {a['unit']}"
        for n, a in axes.items()
        if a["following_error_max"] is not None
    )
    if following:
        lines.append(f"following error (largest |ref - sim| while cutting): {following}")
    tip = servo.get("tip_following_error") or {}
    if tip.get("contour_max_mm") is not None:
        lines.append(
            f"tip following error while cutting: along the path {tip['along_path_max_mm']:.4f} mm"
            f" (rms {tip['along_path_rms_mm']:.4f}), contour {tip['contour_max_mm']:.4f} mm"
            f" (rms {tip['contour_rms_mm']:.4f})"
        )
    if servo.get("structure") == "cascade":
        kv = servo["position_gain_per_s"]
        lines.append(
            "servo: cascade, Kv "
            + ", ".join(f"{n} {v:g}" for n, v in kv.items())
            + " /s; velocity PI "
            + ", ".join(f"{n} {v:g}" for n, v in servo["velocity_bandwidth_hz"].items())
            + f" Hz; current loop {servo['current_bandwidth_hz']:g} Hz"
        )
    return lines


def _circular_lines(test: Mapping[str, Any] | None) -> list[str]:
    """The circular test's table: one row per direction, in µm and degrees."""
    if not test:
        return []
    lines = [
        f"circular test (ISO 230-4), R {test['radius_mm']:g} mm in {test['plane']}, in µm:",
        "direction   circular dev.   radius dev.   ellipse (at deg)   reversal spike (max)",
    ]
    for name in ("ccw", "cw"):
        if name in test:
            r = test[name]
            lines.append(
                f"{name:<9}{1e3 * r['circular_deviation_mm']:>16.2f}"
                f"{1e3 * r['radius_deviation_mm']:>14.2f}"
                f"{1e3 * r['ellipse_amplitude_mm']:>10.2f} ({r['ellipse_axis_deg']:+6.1f})"
                f"{1e3 * r['reversal_spike_max_mm']:>18.2f}"
            )
    return lines


def _cone_lines(cone: Mapping[str, Any] | None) -> list[str]:
    """The cone frustum's two rows (tip, top of the flank), in µm."""
    if not cone:
        return []
    lines = [
        f"cone frustum (NAS 979), {cone['half_angle_deg']:g} deg, flank deviation from the cone "
        "in µm:",
        "flank point    outside    inside     range",
    ]
    for name in ("tip", "top"):
        c = cone[name]
        lines.append(
            f"{name:<12}{1e3 * c['max_outside_mm']:>10.2f}{1e3 * c['max_inside_mm']:>10.2f}"
            f"{1e3 * c['range_mm']:>10.2f}"
        )
    return lines


def _r_test_lines(test: Mapping[str, Any] | None) -> list[str]:
    """The R-test's table: one row per sweep, deviations in µm."""
    if not test:
        return []
    lines = [
        f"R-test (ISO 10791-6), tip held at {test['point_mm']} mm, largest |deviation| in µm:",
        "sweep            speed deg/min        X        Y        Z",
    ]
    for s in test["sweeps"]:
        dx, dy, dz = (1e3 * v for v in s["max_dev_mm"])
        sweep = f"{s['axis']} {round(s['from_deg'])} to {round(s['to_deg'])}"
        lines.append(f"{sweep:<17}{s['speed_deg_min']:>13.0f}{dx:>9.2f}{dy:>9.2f}{dz:>9.2f}")
    return lines


def _verdict(name: str, value: float, op: str, threshold: float) -> dict[str, Any]:
    ok = value <= threshold if op == "<=" else value >= threshold
    return {"name": name, "threshold": threshold, "value": value, "op": op, "ok": ok}


def expectations(expect: ExpectSpec, report: Mapping[str, Any], where: str) -> list[dict[str, Any]]:
    """The verdict of every threshold the scenario's ``[expect]`` sets."""
    out = []
    errs = report["errors"]
    for key, (series, stat, op) in EXPECTATIONS.items():
        threshold = getattr(expect, key)
        if threshold is None:
            continue
        if errs.get(series) is None:
            raise ScenarioError(
                f"[expect] {key}: the {series} error is not defined for this scenario (a "
                "[motion] or a program alone has no design surface; only a [program] has "
                "a chord error)",
                context=(where,),
            )
        out.append(_verdict(key, float(errs[series][stat]), op, threshold))
    figures = _run_figures(report)
    tests = {
        "max_circular_deviation_mm": "[circular_test]",
        "max_radius_deviation_mm": "[circular_test]",
        "max_reversal_spike_mm": "[circular_test]",
        "max_r_test_deviation_mm": "[r_test]",
        "max_cone_deviation_mm": "[cone_frustum]",
        **dict.fromkeys(CUT_EXPECTATIONS, "cut ([tool] on a design surface, [stock] cut)"),
    }
    for key, section in tests.items():
        if getattr(expect, key) is not None and key not in figures:
            raise ScenarioError(
                f"[expect] {key}: the scenario has no {section} to measure it",
                context=(where,),
            )
    for key, value in figures.items():
        threshold = getattr(expect, key)
        if threshold is not None:
            out.append(_verdict(key, value, "<=", threshold))
    return out


def _circular_figures(report: Mapping[str, Any]) -> dict[str, float]:
    """The circular test's figures that ``[expect]`` bounds, the worse direction of each."""
    test = report.get("circular_test")
    if not test:
        return {}
    runs = [test[d] for d in ("ccw", "cw") if d in test]
    return {
        "max_circular_deviation_mm": max(r["circular_deviation_mm"] for r in runs),
        "max_radius_deviation_mm": max(abs(r["radius_deviation_mm"]) for r in runs),
        "max_reversal_spike_mm": max(r["reversal_spike_max_mm"] for r in runs),
    }


def _r_test_figures(report: Mapping[str, Any]) -> dict[str, float]:
    """The R-test's figure that ``[expect]`` bounds: the largest |deviation|, any axis."""
    test = report.get("r_test")
    return {"max_r_test_deviation_mm": max(test["max_dev_mm"])} if test else {}


def _cone_figures(report: Mapping[str, Any]) -> dict[str, float]:
    """The cone frustum's figure that ``[expect]`` bounds: the flank's largest |deviation|."""
    cone = report.get("cone_frustum")
    if not cone:
        return {}
    worst = max(max(cone[p]["max_outside_mm"], cone[p]["max_inside_mm"]) for p in ("tip", "top"))
    return {"max_cone_deviation_mm": worst}


def _run_figures(report: Mapping[str, Any]) -> dict[str, float]:
    """The figures of a whole run that ``[expect]`` can bound from above."""
    unscheduled = float(report["cutting_time_unscheduled_s"])
    ratio = (report.get("feed") or {}).get("command_limit_ratio_max")
    return {
        **_circular_figures(report),
        **_r_test_figures(report),
        **_cone_figures(report),
        **cut_figures(report.get("cut")),
        "max_cycle_time_s": float(report["cycle_time_s"]),
        "max_schedule_slowdown": float(report["cutting_time_s"]) / max(unscheduled, 1e-12),
        "max_command_limit_ratio": float("inf") if ratio is None else float(ratio),
    }


def format_summary(report: Mapping[str, Any]) -> str:
    """A short table: each error's max −, max +, range and RMS; cycle time; expectations."""
    lines = [
        f"{report['scenario']}: {report['method']}, "
        + (f"n = {report['n']}, " if report["n"] is not None else "")
        + (
            "feed from the program's F words, "
            if report.get("programmed_time_s") is not None
            else f"feed {report['feed_mm_min']:g} mm/min, "
        )
        + f"{report['passes']} pass{'es' if report['passes'] != 1 else ''}, "
        f"{report['samples']:,} servo cycles",
        f"{'error':<16}{'max -':>12}{'max +':>12}{'range':>12}{'rms':>12}",
    ]
    errs = report["errors"]
    for key, label in _LABELS.items():
        if key not in errs:
            continue  # a program's own errors, absent elsewhere
        e = errs[key]
        if e is None:
            lines.append(f"{label:<16}{'n/a (no design surface)':>48}")
            continue
        lines.append(
            f"{label:<16}{e['max_neg']:>12.6f}{e['max_pos']:>12.6f}{e['range']:>12.6f}{e['rms']:>12.6f}"
        )
    feed = report.get("feed") or {}
    bound = feed.get("cutting_time_lower_bound_s")
    lines.append(
        f"cycle time {report['cycle_time_s']:.3f} s (cutting {report['cutting_time_s']:.3f} s"
        + (f", lower bound {bound:.3f} s" if bound is not None else "")
        + f"; at the programmed feed alone {report['cutting_time_unscheduled_s']:.3f} s)"
    )
    if report.get("programmed_time_s") is not None:
        lines.append(f"programmed time (its F words) {report['programmed_time_s']:.3f} s")
    ratio = feed.get("command_limit_ratio_max")
    if ratio is not None:
        lines.append(
            f"command within the limits: largest ratio to a limit {ratio:.4f} "
            f"({feed['stops']} stops, {feed['planner']} planner)"
        )
    if feed.get("jacobian_condition_at_pole_deg") is not None:
        worst = (
            "the Jacobian is singular on the cut"
            if feed["jacobian_singular"]
            else f"Jacobian condition up to {feed['jacobian_condition_max']:.3g}"
        )
        lines.append(
            f"kinematics: {worst} (the tool axis {feed['jacobian_condition_at_pole_deg']:.2f} "
            f"deg from the {feed['pole_axis']} axis there)"
        )
    if feed.get("pole_hint"):
        lines.append(
            f"the pole costs {feed['pole_time_s']:.1f} s of {report['cutting_time_s']:.1f} s: "
            f"{feed.get('pole_axis', 'C')} is held back near the pole; try [toolpath] "
            "lead_deg / tilt_deg, [machine] "
            'part_rotation_deg or [machine] pole_tolerance_deg (see the README, "The pole")'
        )
    lines += _servo_lines(report.get("servo"))
    blends = report.get("corner_blends")
    if blends:
        lines.append(_corner_blend_line(blends))
    lines += _circular_lines(report.get("circular_test"))
    lines += _r_test_lines(report.get("r_test"))
    lines += _cone_lines(report.get("cone_frustum"))
    lines += cut_lines(report.get("cut"))
    for e in report["expectations"]:
        mark = "ok  " if e["ok"] else "FAIL"
        lines.append(
            f"{mark} {e['name']} = {e['value']:.6g} (expected {e['op']} {e['threshold']:.7g})"
        )
    return "\n".join(lines)
