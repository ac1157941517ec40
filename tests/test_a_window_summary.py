"""The report's statistics online (`machine_sim.evaluate.online`, issue 25): a run summarised
window by window and merged gives the report of the whole run. Maxima, minima, counts, shares
and the figures at an argmax to the bit; rms values within 1e-12 relative (sums of squares
added window by window).

The whole-run functions of `machine_sim.evaluate.report` are now the online form with one
window; they are held here to the code they replaced (`today_*` at the end of this file: this
repository's own whole-run functions before issue 25), to the bit."""

from __future__ import annotations

import dataclasses
import functools
import itertools
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import machine_sim.run as run_module
from machine_sim.control.feasibility import KINDS
from machine_sim.control.sensing import IDEAL
from machine_sim.errors import MachineSimError
from machine_sim.evaluate import report as rp
from machine_sim.evaluate import report_stats as rs
from machine_sim.evaluate.following_error import STILL_MM_S
from machine_sim.evaluate.metrics import error_stats
from machine_sim.evaluate.online import SUMMARY_MARGIN_CYCLES, RunSummary, merge
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.machine.kinematics import forward_kinematics, jacobian_condition
from machine_sim.machine.model import Machine, load_machine
from machine_sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
RMS_RTOL = 1e-12  # sums of squares added window by window: rounding only
_RMS_KEYS = ("rms", "along_path_rms_mm", "contour_rms_mm")
PARTS = ("errors", "axes", "feed", "servo")


def window_of(result: RunResult, lo: int, hi: int) -> RunResult:
    """The samples ``[lo, hi)`` of ``result`` as a result of their own."""
    s = slice(lo, hi)

    def tool(t: ToolSignal) -> ToolSignal:
        return ToolSignal(t.tip_mm[s], t.tool_axis[s])

    def axes(a: AxisSignal) -> AxisSignal:
        return AxisSignal(a.q[s], a.qd[s], a.qdd[s], a.jerk[s])

    def rows(a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else a[s]

    return dataclasses.replace(
        result,
        t_s=result.t_s[s],
        cutting=result.cutting[s],
        pass_index=result.pass_index[s],
        tool_cmd=tool(result.tool_cmd),
        tool_ref=tool(result.tool_ref),
        tool_sim=tool(result.tool_sim),
        axes_cmd=axes(result.axes_cmd),
        axes_ref=axes(result.axes_ref),
        axes_sim=axes(result.axes_sim),
        errors={k: v[s] for k, v in result.errors.items()},
        schedule={k: v[s] for k, v in result.schedule.items()},
        drive_effort=rows(result.drive_effort),
        saturated=rows(result.saturated),
        velocity_sensed=rows(result.velocity_sensed),
        report={},
    )


def summarise(
    result: RunResult,
    machine: Machine,
    bounds: list[int],
    margin: int = SUMMARY_MARGIN_CYCLES,
    *,
    say_end: bool = True,
) -> RunSummary:
    """The run's summary, merged from its windows ``[bounds[k], bounds[k + 1])``, each given
    with ``margin`` samples either side (fewer at the run's ends); ``say_end``: the last
    window says it ends the run."""
    n = len(result.t_s)
    cut_before = np.concatenate(([0], np.cumsum(result.cutting)))
    parts = []
    for a, b in itertools.pairwise(bounds):
        lo, hi = max(a - margin, 0), min(b + margin, n)
        parts.append(
            RunSummary.of_window(
                window_of(result, lo, hi),
                machine,
                IDEAL,
                offset=lo,
                owned=slice(a - lo, b - lo),
                cutting_before=int(cut_before[a]),
                at_run_end=say_end and b == n,
            )
        )
    return functools.reduce(merge, parts)


def assert_report_equal(
    online: Any, whole: Any, where: str = "", rms_rtol: float = RMS_RTOL
) -> None:
    """Equal to the bit (NaN as NaN, and of the same type), except the rms values: within
    ``rms_rtol`` relative (0: to the bit too)."""
    if isinstance(whole, dict):
        assert isinstance(online, dict) and list(online) == list(whole), where
        for key in whole:
            value = whole[key]
            if key in _RMS_KEYS and rms_rtol > 0 and value is not None and not np.isnan(value):
                assert online[key] == pytest.approx(value, rel=rms_rtol, abs=0.0), where + key
            else:
                assert_report_equal(online[key], value, f"{where}.{key}", rms_rtol)
    elif isinstance(whole, float) and np.isnan(whole):
        assert isinstance(online, float) and np.isnan(online), where
    else:
        assert type(online) is type(whole) and online == whole, (where, online, whole)


def whole_run_parts(
    result: RunResult, timed: Any, planner: str, machine: Machine, scale: Any, settings: Any
) -> dict[str, Any]:
    """The report's four parts by today's whole-run functions, after checking that they are
    those of the code they replaced, to the bit."""
    parts = {
        "errors": rp.error_summary(result),
        "axes": rp.axis_peaks(result, machine, scale),
        "feed": rp.feed_summary(result, timed, planner, machine),
        "servo": rp.servo_summary(result, machine, settings),
    }
    before = {
        "errors": today_error_summary(result),
        "axes": today_axis_peaks(result, machine, scale),
        "feed": today_feed_summary(result, timed, planner, machine),
        "servo": today_servo_summary(result, machine, settings),
    }
    assert_report_equal(parts, before, "whole run", rms_rtol=0.0)
    return parts


# -- real scenarios ---------------------------------------------------------------------------


@functools.cache
def _real_run(name: str) -> tuple[RunResult, dict[str, Any]]:
    """A scenario's result and what its report was made of (machine, passes, settings)."""
    seen: dict[str, Any] = {}
    parts = run_module._whole_parts
    scenario = load_scenario(SCENARIOS / f"{name}.toml")

    def spy(result, timed, planner, machine, limits_scale, settings):  # type: ignore[no-untyped-def]
        seen.update(scenario=scenario, machine=machine, timed=timed, settings=settings)
        return parts(result, timed, planner, machine, limits_scale, settings)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run_module, "_whole_parts", spy)
        result = run_module.run_scenario(scenario)
    return result, seen


def _split_points(result: RunResult, seed: int) -> list[int]:
    """Window bounds: seeded random ones; a window of one sample at each end and one in the
    middle; and, where the run has some, a window of samples none of which cut."""
    n = len(result.t_s)
    rng = np.random.default_rng(seed)
    points = {0, 1, n - 1, n, n // 2, n // 2 + 1, *rng.integers(2, n - 1, 8).tolist()}
    idle = np.flatnonzero(~result.cutting)
    if idle.size >= 3:
        gaps = np.flatnonzero(np.diff(idle) != 1)  # the first run of idle samples
        last = idle[gaps[0]] if gaps.size else idle[-1]
        first = idle[0]
        if last - first >= 2:
            points |= {int(first) + 1, int(last)}  # [first + 1, last): idle only
    return sorted(points)


@pytest.mark.parametrize(
    "name", ["pole_pass", "programs/five_axis_demo_tcp", "machine_bicubic_mi_realistic"]
)
def test_a_real_runs_windows_merge_into_its_report(name: str) -> None:
    result, seen = _real_run(name)
    machine, scenario = seen["machine"], seen["scenario"]
    args = (
        seen["timed"],
        scenario.machine.feed_planner,
        machine,
        run_module.limits_scale(scenario),
        seen["settings"],
    )
    whole = {k: result.report[k] for k in PARTS}
    assert_report_equal(whole, whole_run_parts(result, *args), name, rms_rtol=0.0)
    one = summarise(result, machine, [0, len(result.t_s)]).report_parts(*args)
    assert_report_equal(one, whole, rms_rtol=0.0)  # one window: the report to the bit
    bounds = _split_points(result, seed=25)
    if not result.cutting.all():
        idle = [(a, b) for a, b in itertools.pairwise(bounds) if not result.cutting[a:b].any()]
        assert idle, "the split has a window without a cutting sample"
    for margin in (0, SUMMARY_MARGIN_CYCLES, 40):
        online = summarise(result, machine, bounds, margin).report_parts(*args)
        assert_report_equal(online, whole, name)


# -- seeded random results ---------------------------------------------------------------------


@functools.cache
def _machine() -> Machine:
    return load_machine("trunnion_ac")


def random_result(seed: int, n: int, *, cutting: str = "runs") -> RunResult:
    """A result of ``n`` samples with random signals: cutting runs between link moves (NaN
    errors there), some NaN inside the cut, limit ratios at rest, moving and bound (on every
    axis and limit, the pole axis's too), tool axes near the pole, saturated drives."""
    rng = np.random.default_rng(seed)
    if cutting == "runs":
        cut = np.repeat(rng.random(n // 7 + 1) < 0.7, 7)[:n]
    else:
        cut = np.full(n, cutting == "all")
    machine = _machine()
    lo, hi = np.maximum(machine.travel_min, -np.pi), np.minimum(machine.travel_max, np.pi)
    q_cmd = lo + (hi - lo) * rng.random((n, 5))
    q_cmd[rng.random(n) < 0.2, 3] = rng.normal(0.0, 1e-3, 1).item()  # A near 0: the pole
    if seed % 2 == 0:
        q_cmd[n // 2 : n // 2 + 40, 3] = 0.0  # on the pole: a singular Jacobian (every C alike)

    def axes(scale: float, q: np.ndarray | None = None) -> AxisSignal:
        a = [rng.normal(0.0, scale, (n, 5)) for _ in range(4)]
        return AxisSignal(q if q is not None else a[0], a[1], a[2], a[3])

    ref = axes(1.0, q_cmd + rng.normal(0, 1e-3, (n, 5)))
    sim = axes(1.0, np.asarray(ref.q) + rng.normal(0, 1e-4, (n, 5)))
    tip_ref = np.cumsum(rng.normal(0, 0.1, (n, 3)), axis=0)
    tip_ref[n // 3 : n // 3 + 20] = tip_ref[n // 3]  # still: no direction of motion
    axis_cmd = rng.normal(0, 1, (n, 3))
    axis_cmd[rng.random(n) < 0.3] = [0.0, 0.01, 1.0]  # near the pole axis (Z)
    axis_cmd /= np.linalg.norm(axis_cmd, axis=1, keepdims=True)

    def tool(tip: np.ndarray) -> ToolSignal:
        return ToolSignal(tip, axis_cmd)

    errors = {}
    for key in ("e_interp_mm", "e_jerk_mm", "e_orient_deg", "e_pole_deg", "lag_mm"):
        e = np.where(cut, rng.normal(0.0, 1e-3, n), np.nan)
        errors[key] = e
    errors["e_pole_deg"] = np.full(n, np.nan)  # undefined: None in the report
    errors["e_jerk_mm"][rng.integers(0, n, 2)] = np.nan  # a NaN inside the cut
    errors["lag_mm"] = np.where(cut, rng.random(n), np.nan)  # one-signed
    ratio = rng.choice([0.0, 0.3, 0.89, 0.9, 0.95, 1.0, np.nan], n)
    axis = rng.integers(0, 5, n)
    axis[rng.random(n) < 0.2] = machine.pole_axis
    schedule = {
        "feed_mm_s": rng.random(n),
        "limit_ratio": ratio,
        "binding_axis": np.where(cut, axis, -1),
        "binding_kind": np.where(cut, rng.integers(0, 3, n), -1),
    }
    return RunResult(
        scenario="random",
        method="random",
        dt_s=1e-3,
        t_s=np.arange(n) * 1e-3,
        cutting=cut,
        pass_index=np.where(cut, 0, -1),
        surface=None,
        precision_poses=np.tile(np.eye(4), (2, 1, 1)),
        tool_cmd=tool(tip_ref + rng.normal(0, 1e-3, (n, 3))),
        tool_ref=tool(tip_ref),
        tool_sim=tool(tip_ref + rng.normal(0, 1e-3, (n, 3))),
        axes_cmd=axes(1.0, q_cmd),
        axes_ref=ref,
        axes_sim=sim,
        errors=errors,
        schedule=schedule,
        drive_effort=rng.uniform(-1.0, 1.0, (n, 5)),
        saturated=rng.random((n, 5)) < 0.05,
    )


# The passes' scalars that the feed summary adds up (a `TimedPass`'s).
_TIMED = [
    SimpleNamespace(cycle_time_s=2.0, cycle_time_lower_bound_s=1.5, stops=3, rounds=2),
    SimpleNamespace(cycle_time_s=0.5, cycle_time_lower_bound_s=0.4, stops=1, rounds=4),
]
_SCALE = (1.0, 0.8, 0.5)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("cutting", ["runs", "all", "none"])
def test_random_results_windows_merge_into_the_whole_run_functions(seed: int, cutting: str) -> None:
    n = 997
    result = random_result(seed, n, cutting=cutting)
    machine = _machine()
    whole = whole_run_parts(result, _TIMED, "optimal", machine, _SCALE, IDEAL)
    args = (_TIMED, "optimal", machine, _SCALE, IDEAL)
    one = summarise(result, machine, [0, n]).report_parts(*args)
    assert_report_equal(one, whole, rms_rtol=0.0)  # one window: to the bit, rms included
    rng = np.random.default_rng(100 + seed)
    for _ in range(3):
        inner = rng.choice(np.arange(1, n), size=rng.integers(1, 30), replace=False).tolist()
        bounds = sorted({0, 1, 2, n - 1, n, *inner})  # windows of one sample included
        assert_report_equal(summarise(result, machine, bounds).report_parts(*args), whole)
    if cutting == "none":  # no cutting sample: no figure of the cut, and no failure
        assert whole["feed"]["command_limit_ratio_max"] is None
        assert whole["errors"]["e_jerk_mm"] is None


def test_a_summary_pickles_and_grows_window_by_window() -> None:
    # Windows summarised on workers come back pickled; a sequential run adds its windows one
    # after the other (with_window counts the cutting samples before each).
    import pickle

    n = 300
    result = random_result(5, n)
    machine = _machine()
    whole = whole_run_parts(result, _TIMED, "optimal", machine, _SCALE, IDEAL)
    summary = RunSummary.of_window(
        window_of(result, 0, 101), machine, offset=0, owned=slice(0, 100)
    )
    for a, b in ((100, 173), (173, 174), (174, n)):
        lo, hi = a - 1, min(b + 1, n)
        summary = pickle.loads(pickle.dumps(summary))
        summary = summary.with_window(
            window_of(result, lo, hi), machine, offset=lo, owned=slice(a - lo, b - lo)
        )
    online = summary.report_parts(_TIMED, "optimal", machine, _SCALE, IDEAL)
    assert_report_equal(online, whole)


def test_every_sample_its_own_window() -> None:
    n = 60
    result = random_result(7, n)
    machine = _machine()
    whole = whole_run_parts(result, _TIMED, "optimal", machine, _SCALE, IDEAL)
    online = summarise(result, machine, list(range(n + 1)))
    assert_report_equal(online.report_parts(_TIMED, "optimal", machine, _SCALE, IDEAL), whole)


def test_the_worst_condition_is_the_first_largest_as_argmax() -> None:
    # The merge of the windows' worst (condition, q) is np.argmax over the run: the first
    # NaN, else the first of the largest.
    from machine_sim.evaluate.online import _later_if_worse

    rng = np.random.default_rng(3)
    for _ in range(200):
        values = rng.choice([1.0, 2.0, 3.0, np.inf, np.nan], rng.integers(1, 12))
        bounds = sorted({0, len(values), *rng.integers(0, len(values), 3).tolist()})
        worst: tuple[float, np.ndarray] | None = None
        for a, b in itertools.pairwise(bounds):
            part = values[a:b]
            if part.size:
                k = int(np.argmax(part))
                worst = _later_if_worse(worst, (float(part[k]), np.array([a + k])))
        assert worst is not None
        assert int(worst[1][0]) == int(np.argmax(values))


# -- bad use: named, never silently wrong ------------------------------------------------------


def test_windows_that_are_not_neighbours_do_not_merge() -> None:
    result = random_result(0, 100)
    machine = _machine()
    before = np.concatenate(([0], np.cumsum(result.cutting)))

    def part(a: int, b: int, cutting_before: int | None = None) -> RunSummary:
        lo, hi = max(a - 1, 0), min(b + 1, 100)
        return RunSummary.of_window(
            window_of(result, lo, hi),
            machine,
            IDEAL,
            offset=lo,
            owned=slice(a - lo, b - lo),
            cutting_before=int(before[a]) if cutting_before is None else cutting_before,
        )

    with pytest.raises(MachineSimError, match=r"\[0, 40\) and \[50, 100\).*start at sample 40"):
        merge(part(0, 40), part(50, 100))
    with pytest.raises(MachineSimError, match="not neighbours"):
        merge(part(0, 40), part(40, 100, cutting_before=int(before[40]) + 1))
    with pytest.raises(MachineSimError, match="pass cutting_before"):
        RunSummary.of_window(
            window_of(result, 40, 60), machine, IDEAL, offset=40, owned=slice(1, 19)
        )
    with pytest.raises(MachineSimError, match=r"owned = slice\(5, 30, None\).*<= 20"):
        RunSummary.of_window(
            window_of(result, 40, 60),
            machine,
            IDEAL,
            offset=40,
            owned=slice(5, 30),
            cutting_before=0,
        )
    # A summary that does not start at the run's first sample is not a run's.
    with pytest.raises(MachineSimError, match=r"sample 40 has no left neighbour.*\[40, 100\)"):
        RunSummary.of_window(
            window_of(result, 40, 100),
            machine,
            offset=40,
            owned=slice(0, 60),
            cutting_before=int(before[40]),
        ).report_parts(_TIMED, "optimal", machine, _SCALE, IDEAL)


def test_windows_without_margins_wait_for_their_neighbours() -> None:
    # No margin at all: each window's edge samples take their neighbours' reference tips at
    # the merge (and the last one the run's end at report_parts); a merge tree in any shape.
    n = 500
    result = random_result(6, n)
    machine = _machine()
    whole = whole_run_parts(result, _TIMED, "optimal", machine, _SCALE, IDEAL)
    args = (_TIMED, "optimal", machine, _SCALE, IDEAL)
    bounds = [0, 1, 2, 3, 50, 51, 51, 200, 499, 500]
    for say_end in (True, False):
        online = summarise(result, machine, bounds, margin=0, say_end=say_end)
        assert not online.servo.open or not say_end
        assert_report_equal(online.report_parts(*args), whole)
    cut_before = np.concatenate(([0], np.cumsum(result.cutting)))
    parts = [
        RunSummary.of_window(
            window_of(result, a, b),
            machine,
            offset=a,
            owned=slice(0, b - a),
            cutting_before=int(cut_before[a]),
        )
        for a, b in itertools.pairwise(bounds)
    ]
    tree = merge(merge(parts[0], merge(parts[1], parts[2])), functools.reduce(merge, parts[3:]))
    assert_report_equal(tree.report_parts(*args), whole)


def test_an_empty_window_changes_nothing() -> None:
    result = random_result(4, 120)
    machine = _machine()
    args = (_TIMED, "optimal", machine, _SCALE, IDEAL)
    whole = whole_run_parts(result, *args[:2], machine, _SCALE, IDEAL)
    assert_report_equal(summarise(result, machine, [0, 50, 50, 120]).report_parts(*args), whole)


# -- the whole-run functions before issue 25 (this repository's own), the reference -----------
# Verbatim but for their names, the constants read from report_stats, the cascade's settings
# dict (settings only, no samples) and command_limit_ratio_max without a cutting sample (None;
# np.nanmax of nothing raised).


def today_error_summary(result: RunResult) -> dict[str, dict[str, float] | None]:
    """Max −, max +, range, RMS and max |e| of each error over the cutting samples; ``None``
    where the error is not defined (a §4 motion has no design surface)."""
    out: dict[str, dict[str, float] | None] = {}
    for key, series in result.errors.items():
        values = series[result.cutting]
        if np.all(np.isnan(values)):
            out[key] = None
            continue
        st = error_stats(values)
        out[key] = {**st.as_dict(), "max_abs": max(st.max_neg, st.max_pos)}
    return out


def today_axis_peaks(
    result: RunResult, machine: Machine, limits_scale: tuple[float, float, float]
) -> dict[str, dict[str, object]]:
    """Per machine axis: the references' peak velocity, acceleration and jerk beside the
    limits actually applied (the machine file's limits times ``[machine.limits]`` scales)."""
    v_scale, a_scale, j_scale = limits_scale
    axes: dict[str, dict[str, object]] = {}
    for i, name in enumerate(machine.axis_names):
        axes[name] = {
            "unit": "mm" if machine.is_linear[i] else "rad",
            "peak_velocity_ref": float(np.abs(result.axes_ref.qd[:, i]).max()),
            "velocity_limit": float(machine.velocity_max[i] * v_scale),
            "peak_acceleration_ref": float(np.abs(result.axes_ref.qdd[:, i]).max()),
            "acceleration_limit": float(machine.acceleration_max[i] * a_scale),
            "peak_jerk_ref": float(np.abs(result.axes_ref.jerk[:, i]).max()),
            "jerk_limit": float(machine.jerk_max[i] * j_scale),
        }
    return axes


def today_binding_shares(
    ratio: np.ndarray, axis: np.ndarray, kind: np.ndarray, axis_names: Sequence[str]
) -> dict[str, float]:
    """What binds each sample, as shares of the samples ``(N,)``: ``"X velocity"`` where the
    sample's largest ratio to a limit (``ratio``, of ``axis`` and ``kind``) is at least
    `rs.BINDING_RATIO`; ``"feed"`` where it moves with every axis below that (the programmed
    feed, or the planner's ramp to it, sets the pace); ``"none"`` at rest (every ratio 0) or
    unknown (NaN: a link move). The six commonest (axis, limit) labels, then feed and none."""
    ratio = np.asarray(ratio, dtype=float)
    n = len(ratio)
    if n == 0:
        return {}
    bound = ratio >= rs.BINDING_RATIO
    moving = ~bound & (ratio > rs._AT_REST_RATIO)  # NaN compares false: "none"
    # One code per (axis, kind), counted as integers; labelled only for the commonest.
    codes, counts = np.unique(axis[bound] * len(KINDS) + kind[bound], return_counts=True)
    order = np.argsort(-counts, kind="stable")
    shares = {
        f"{axis_names[codes[i] // len(KINDS)]} {KINDS[codes[i] % len(KINDS)]}": float(counts[i] / n)
        for i in order[: rs._BINDING_LABELS]
    }
    shares["feed"] = float(np.count_nonzero(moving) / n)
    shares["none"] = float(np.count_nonzero(~bound & ~moving) / n)
    return shares


def today_feed_summary(
    result: RunResult, timed: Sequence[Any], planner: str, machine: Machine
) -> dict[str, Any]:
    """The schedule: its lower bound, stops and rounds, the command's largest ratio to a
    limit, which axis and limit bind for what share of the cutting time, and the pole's cost
    (time held back by C with the tool axis near the pole)."""
    cut = result.cutting
    sched = result.schedule
    binding: dict[str, float] = {}
    if sched:
        binding = today_binding_shares(
            sched["limit_ratio"][cut],
            sched["binding_axis"][cut],
            sched["binding_kind"][cut],
            machine.axis_names,
        )
    cutting_s = float(sum(tp.cycle_time_s for tp in timed))
    pole_s = 0.0
    from_pole = _today_angle_from_pole_rad(result, machine)
    if sched:
        near = from_pole < rs._NEAR_POLE_RAD
        held = cut & near & (sched["binding_axis"] == machine.pole_axis)
        pole_s = float((held & (sched["limit_ratio"] > 0.9)).sum() * result.dt_s)
    return {
        "planner": planner,
        "cutting_time_lower_bound_s": float(sum(tp.cycle_time_lower_bound_s for tp in timed)),
        "stops": int(sum(tp.stops for tp in timed)),
        "rounds_max": int(max((tp.rounds for tp in timed), default=0)),
        "command_limit_ratio_max": float(np.nanmax(sched["limit_ratio"][cut]))
        if sched and cut.any()
        else None,
        "binding_share": binding,
        "pole_time_s": pole_s,
        "pole_hint": cutting_s > rs.POLE_HINT_FACTOR * max(cutting_s - pole_s, 1e-9),
        "pole_half_angle_deg": float(np.degrees(machine.pole_half_angle_rad)),
        "pole_axis": machine.axis_names[machine.pole_axis],
        **_today_conditioning(result, machine),
    }


def _today_angle_from_pole_rad(
    result: RunResult, machine: Machine, tool_axis: np.ndarray | None = None
) -> np.ndarray:
    """Angle ``(...)`` between a tool axis (default the commanded one of every sample) and the
    pole axis (either sense): the pole axis is the chain's leftmost rotary factor, so its
    direction is fixed in the workpiece frame."""
    u = machine.chain.direction[machine.chain.rotary_factors[0]]
    k = result.tool_cmd.tool_axis if tool_axis is None else tool_axis
    sine = np.linalg.norm(np.cross(k, u), axis=-1)
    return np.arctan2(sine, np.abs(k @ u))


def _today_conditioning(result: RunResult, machine: Machine) -> dict[str, Any]:
    """The Jacobian's condition number along the cut at the commanded axes (tool-axis rows
    scaled by the tool length): its largest value, and how close to the pole the tool axis of
    those axes was there (inside the pole cone it is off the path's by the pole rule)."""
    rows = np.flatnonzero(result.cutting)[:: rs.CONDITION_STRIDE]
    if rows.size == 0:
        return {
            "jacobian_condition_max": None,
            "jacobian_singular": False,
            "jacobian_condition_at_pole_deg": None,
        }
    q = result.axes_cmd.q[rows]
    condition = jacobian_condition(machine, q)
    worst = int(np.argmax(condition))
    axis = forward_kinematics(machine, q[worst])[1]
    singular = not condition[worst] < rs._SINGULAR_CONDITION
    return {
        "jacobian_condition_max": None if singular else float(condition[worst]),
        "jacobian_singular": singular,
        "jacobian_condition_at_pole_deg": float(
            np.degrees(_today_angle_from_pole_rad(result, machine, axis))
        ),
    }


def today_servo_summary(result: RunResult, machine: Machine, settings: Any) -> dict[str, Any]:
    """Per axis: the following error (largest |reference - simulated| while cutting), the peak
    drive effort against the drive's limit, the saturated cycles and the encoder's count; and
    the controller's settings (`machine_sim.control.sensing.ServoSettings`)."""
    cut = result.cutting
    error = np.abs(result.axes_ref.q - result.axes_sim.q)
    axes: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(machine.axis_names):
        linear = bool(machine.is_linear[i])
        scale = 1.0 if linear else float(np.degrees(1.0))
        unit = "mm" if linear else "deg"
        effort = result.drive_effort
        saturated = result.saturated
        axes[name] = {
            "unit": unit,
            "following_error_max": float(error[cut, i].max()) * scale if cut.any() else None,
            "peak_drive_effort": float(np.abs(effort[:, i]).max()) if effort is not None else None,
            "drive_limit": float(machine.force_max[i]),
            "drive_limit_unit": "N" if linear else "N m",
            "saturated_cycles": int(saturated[:, i].sum()) if saturated is not None else 0,
            "encoder_count": float(settings.resolution[i]) * scale or None,
        }
    along, contour = today_split_following_error(
        result.tool_ref.tip_mm, result.tool_sim.tip_mm, result.dt_s
    )
    tip = {
        "along_path_max_mm": float(np.abs(along[cut]).max()) if cut.any() else None,
        "along_path_rms_mm": float(np.sqrt(np.mean(along[cut] ** 2))) if cut.any() else None,
        "contour_max_mm": float(contour[cut].max()) if cut.any() else None,
        "contour_rms_mm": float(np.sqrt(np.mean(contour[cut] ** 2))) if cut.any() else None,
    }
    return {
        "ideal": bool(settings.ideal),
        "structure": settings.structure,
        **(rs.cascade_settings(settings, machine) if settings.cascade else {}),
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


def today_split_following_error(
    tip_ref_mm: np.ndarray, tip_sim_mm: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(along_mm, contour_mm)``, each shape ``(N,)``, of tips of shape ``(N, 3)``."""
    tip_ref = np.asarray(tip_ref_mm, dtype=float)
    error = tip_ref - np.asarray(tip_sim_mm, dtype=float)
    if len(tip_ref) < 2:
        return np.zeros(len(tip_ref)), np.linalg.norm(error, axis=-1)
    velocity = np.gradient(tip_ref, dt_s, axis=0)
    speed = np.linalg.norm(velocity, axis=-1)
    moving = speed > STILL_MM_S
    tangent = np.where(moving[:, None], velocity / np.where(moving, speed, 1.0)[:, None], 0.0)
    along = np.einsum("ni,ni->n", error, tangent)
    contour = np.linalg.norm(error - along[:, None] * tangent, axis=-1)
    return along, contour
