"""The report of one run: error statistics, cycle times, axis peaks against the limits
applied, and the ``[expect]`` verdicts; and its summary table as the command line prints it.

The statistics of a whole-run result (`error_summary`, `axis_peaks`, `feed_summary`,
`servo_summary`) are those of `machine_sim.evaluate.online` over one window: a run summarised
window by window gives the same report (`RunSummary.report_parts`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from machine_sim.errors import ScenarioError
from machine_sim.evaluate.cut_report import CUT_EXPECTATIONS, cut_figures, cut_lines
from machine_sim.evaluate.online import (
    FeedFigures,
    ServoFigures,
    cut_rows,
    error_moments,
    reference_peaks,
)
from machine_sim.evaluate.report_stats import (
    BINDING_RATIO,
    POLE_HINT_FACTOR,
    axis_peaks_entry,
    binding_counts,
    errors_entry,
    shares_of_counts,
)
from machine_sim.evaluate.results import RunResult
from machine_sim.machine.model import Machine

if TYPE_CHECKING:
    from machine_sim.scenario import ExpectSpec

__all__ = [
    "BINDING_RATIO",
    "EXPECTATIONS",
    "POLE_HINT_FACTOR",
    "axis_peaks",
    "binding_shares",
    "error_summary",
    "expectations",
    "feed_summary",
    "format_summary",
    "servo_summary",
]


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
    return errors_entry(error_moments(result.errors, cut_rows(np.asarray(result.cutting), 0)))


def axis_peaks(
    result: RunResult, machine: Machine, limits_scale: tuple[float, float, float]
) -> dict[str, dict[str, object]]:
    """Per machine axis: the references' peak velocity, acceleration and jerk beside the
    limits actually applied (the machine file's limits times ``[machine.limits]`` scales)."""
    return axis_peaks_entry(reference_peaks(result, slice(None)), machine, limits_scale)


def binding_shares(
    ratio: np.ndarray, axis: np.ndarray, kind: np.ndarray, axis_names: Sequence[str]
) -> dict[str, float]:
    """What binds each sample, as shares of the samples ``(N,)``: ``"X velocity"`` where the
    sample's largest ratio to a limit (``ratio``, of ``axis`` and ``kind``) is at least
    `BINDING_RATIO`; ``"feed"`` where it moves with every axis below that (the programmed
    feed, or the planner's ramp to it, sets the pace); ``"none"`` at rest (every ratio 0) or
    unknown (NaN: a link move). The six commonest (axis, limit) labels, then feed and none."""
    return shares_of_counts(binding_counts(ratio, axis, kind), axis_names)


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
        if blends.get("wider_than_half_a_move"):
            line += (
                f", {blends['wider_than_half_a_move']} wider than half a move (up to "
                f"{blends['half_width_max']:.2f})"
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
    (time held back by C with the tool axis near the pole); the Jacobian's conditioning on
    the cut (`FeedFigures`)."""
    figures = FeedFigures.of(result, machine, slice(0, len(result.t_s)), cutting_before=0)
    return figures.entry(timed, planner, machine, result.dt_s)


def servo_summary(result: RunResult, machine: Machine, settings: Any) -> dict[str, Any]:
    """Per axis: the following error (largest |reference - simulated| while cutting), the peak
    drive effort against the drive's limit, the saturated cycles and the encoder's count; the
    tip's following error along the path and across it; and the controller's settings
    (`machine_sim.control.sensing.ServoSettings`)."""
    figures = ServoFigures.of(result, slice(0, len(result.t_s)), 0, at_run_end=True)
    return figures.entry(machine, settings)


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
    if report.get("program_stops"):  # held 0 s: docs/programs.md, "Program stops"
        lines.append(
            f"program stops (M0 / M1 / M60, APT STOP / OPSTOP): {report['program_stops']}, held "
            "0 s: the cycle time counts no operator time there (LinuxCNC waits for cycle start)"
        )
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
