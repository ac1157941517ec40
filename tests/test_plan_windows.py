"""A long pass planned in windows of bounded look-ahead (`machine_sim.control.plan_windows`):
the joined command within every limit and the feed by finite differences of the path at its
samples (independent of the planner's own verification), its scalars those of the whole
pass, its cycle close to the whole-pass plan's; joins at a shared stop are exact."""

from __future__ import annotations

import concurrent.futures as cf
import functools
import itertools

import numpy as np
import pytest

from machine_sim import run as run_module
from machine_sim import run_timing
from machine_sim.control import plan_windows
from machine_sim.control.feed import time_pass
from machine_sim.control.plan_windows import plan_here, time_pass_in_windows, windows_of
from machine_sim.control.timing import Limits
from machine_sim.machine.model import load_machine
from machine_sim.programs.standard import long_finishing_program
from machine_sim.scenario import parse_scenario
from machine_sim.split import plan_on

DT_S = 1e-3
RTOL = 1e-6  # the planner's own tolerance on a limit (feasibility.FEASIBLE_RTOL)
WINDOW, OVERLAP = 500, 200


def test_windows_cover_the_pass_with_the_overlap() -> None:
    spans = windows_of(1300, WINDOW, OVERLAP)
    assert spans[0][0] == 0 and spans[-1][1] == 1300
    for (a0, e0), (a1, e1) in itertools.pairwise(spans):
        assert e0 - a1 == OVERLAP and e1 > e0 and e0 - a0 <= WINDOW
    assert windows_of(400, WINDOW, OVERLAP) == [(0, 400)]
    with pytest.raises(ValueError, match="more than the overlap"):
        windows_of(1000, 100, 100)


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    """A 1-minute finishing raster (~1 300 moves, TCP, G93, G64 P0.01) as the run reads it,
    with every corner the tolerance allows blended: its row ends too, which the run keeps as
    stops (`programs.blend_cost`: slower blended). So no stop falls in most overlaps and the
    windows join by their candidates (at a stop both share, a join is exact)."""
    path = tmp_path_factory.mktemp("windows") / "raster.ngc"
    path.write_text(long_finishing_program(1.0, seed=3))
    program = {"path": str(path), "mode": "tcp", "stop_slow_blends": False}
    scenario = parse_scenario({"program": program}, str(path))
    machine = load_machine(run_module.model_path(scenario.machine.model, scenario.path))
    program_path, _, _ = run_module.build_path(scenario, machine)
    assert "slower than a stop" not in set(program_path.corner_reason)
    return scenario, program_path, program_path.poses.machine


def _options(path):
    return {
        "smooth_joints": run_timing._smooth_joints(path, 0),
        "stop_joints": path.stop_joints(),
        "rapid": path.rapid,
        "smooth_by_feed": True,
    }


@pytest.fixture(scope="module")
def plans(program):
    """The pass planned whole and in windows of 500 pieces (4 windows)."""
    scenario, path, machine = program
    whole = run_module.time_passes(scenario, path, machine, DT_S)[0]
    function = lambda s: path.evaluate_line(0, s)  # noqa: E731
    windowed = time_pass_in_windows(
        function, path.lines.n, machine, path.feed_mm_min, DT_S,
        window_pieces=WINDOW, overlap_pieces=OVERLAP, **_options(path),
    )  # fmt: skip
    return whole, windowed


def _feed_ratio(path, sigma: np.ndarray) -> np.ndarray:
    """The tip's speed over the program's feed at each step between samples (feed moves)."""
    tip = path.evaluate_line(0, sigma)[0]
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / DT_S
    mid = 0.5 * (sigma[1:] + sigma[:-1])
    return np.where(path.rapid(mid), 0.0, speed / (path.feed_mm_min(mid) / 60.0))


def test_the_joined_command_keeps_every_limit_and_the_feed(program, plans) -> None:
    _, path, machine = program
    whole, windowed = plans
    assert len(windows_of(path.lines.n, WINDOW, OVERLAP)) >= 3
    sigma = np.asarray(windowed.sigma)
    assert sigma[0] == 0.0 and sigma[-1] == path.lines.n
    assert np.all(np.diff(sigma) > 0.0)
    q = path.evaluate_line(0, sigma)[2]
    lim = Limits.of(machine, (1.0, 1.0, 1.0))
    d = q
    for k, limit in enumerate((lim.v, lim.a, lim.j)):
        d = np.diff(d, axis=0) / DT_S
        worst = float(np.max(np.abs(d) / limit))
        assert worst <= 1.0 + RTOL, f"{('velocity', 'acceleration', 'jerk')[k]} ratio {worst}"
    # The tip's speed within F (the joins' easing only slows): where the planner's own plan
    # of the whole pass exceeds F somewhere, the windows' may by no more than it does.
    worst_whole = float(np.max(_feed_ratio(path, np.asarray(whole.sigma))))
    bound = max(1.0, worst_whole) * (1.0 + RTOL)
    assert float(np.max(_feed_ratio(path, sigma))) <= bound


def test_its_scalars_are_the_whole_pass_ones_and_its_cycle_close(plans) -> None:
    whole, windowed = plans
    assert windowed.length_mm == pytest.approx(whole.length_mm, rel=1e-9)
    assert windowed.cycle_time_lower_bound_s == pytest.approx(
        whole.cycle_time_lower_bound_s, rel=1e-9
    )
    assert windowed.cycle_time_unscheduled_s == pytest.approx(
        whole.cycle_time_unscheduled_s, rel=1e-9
    )
    assert windowed.stops == whole.stops
    # Another plan (each window's rounds lower what its own verification finds), not a slower
    # one by more than the rounds' own spread: within 3 % of the whole pass's cycle.
    assert windowed.cycle_time_s == pytest.approx(whole.cycle_time_s, rel=0.03)


def test_a_shared_stop_in_the_overlap_is_the_join_exactly(program) -> None:
    """With an exact stop (G61.1) at every 8th piece each overlap holds stops both plans share:
    the joined samples are each window's own, at their σ, none resampled or eased; and as a
    segment's plan reaches no further than its stops, the cycle is the whole pass's within 1 %
    (not exactly: the rounds' factors TARGET / r take r at the rounding level of a window
    evaluated as one spline against the whole pass in chunks, and a segment's choice between
    its two plans can turn on it: 35 samples of 20 000 on this program)."""
    _, path, machine = program
    n = 700  # the first 700 pieces, in windows of 300 with 150 in common
    smooth = _options(path)["smooth_joints"]
    options = {
        **_options(path),
        "smooth_joints": None if smooth is None else smooth[: n - 1],
        "stop_joints": np.arange(1, n) % 8 == 0,
    }
    function = lambda s: path.evaluate_line(0, s)  # noqa: E731
    seen = []

    def recording(task, spans):
        for (a, _, scheduling), plan in zip(spans, plan_here(task, spans), strict=True):
            if scheduling:
                seen.append(np.asarray(plan.sigma) + a)
            yield plan

    whole = time_pass(function, n, machine, path.feed_mm_min, DT_S, **options)
    windowed = time_pass_in_windows(
        function, n, machine, path.feed_mm_min, DT_S,
        window_pieces=300, overlap_pieces=150, mapper=recording, **options,
    )  # fmt: skip
    assert len(seen) == len(windows_of(n, 300, 150)) == 4
    assert np.all(np.isin(np.asarray(windowed.sigma), np.concatenate(seen)))
    assert len(windowed.sigma) == pytest.approx(len(whole.sigma), rel=0.01)
    assert windowed.stops == whole.stops


def test_the_run_plans_a_long_program_in_windows_and_falls_back_whole(
    program, plans, monkeypatch
) -> None:
    scenario, path, machine = program
    whole, _ = plans
    monkeypatch.setattr(run_timing, "WINDOW_PIECES", WINDOW)
    monkeypatch.setattr(run_timing, "OVERLAP_PIECES", OVERLAP)
    monkeypatch.setattr(plan_windows, "WINDOW_PIECES", WINDOW)
    monkeypatch.setattr(plan_windows, "OVERLAP_PIECES", OVERLAP)
    spans = []

    def recording(task, windows):
        spans.extend(windows)
        return plan_here(task, windows)

    timed = run_module.time_passes(scenario, path, machine, DT_S, mapper=recording)[0]
    # Planned in windows: the pass's pieces over windows of WINDOW with OVERLAP in common.
    # (and the overlaps' own spans unscheduled, `scheduling` false, for the pass's figures).
    scheduled = [(a, e) for a, e, scheduling in spans if scheduling]
    assert scheduled == windows_of(path.lines.n, WINDOW, OVERLAP)
    assert len(scheduled) > 1
    assert timed.cycle_time_s != whole.cycle_time_s  # windows: another plan
    # No candidate join that holds: the whole pass at once, as without windows.
    monkeypatch.setattr(plan_windows, "_CANDIDATES", 0)
    fallback = run_module.time_passes(scenario, path, machine, DT_S)[0]
    np.testing.assert_array_equal(fallback.sigma, whole.sigma)


def test_windows_planned_on_an_executor_are_those_planned_here(program, plans) -> None:
    """`split.plan_on`: the windows of a run split over workers are planned through the
    executor, the task pickled to a file each worker reads once (here two threads read it, as
    a pool's processes would; the pool itself is `tests/test_split.py`'s): the same plan, bit
    for bit."""
    _, path, machine = program
    _, here = plans
    function = functools.partial(path.evaluate_line, 0)  # pickles, as the run's does
    with cf.ThreadPoolExecutor(2) as executor:
        pooled = time_pass_in_windows(
            function, path.lines.n, machine, path.feed_mm_min, DT_S,
            window_pieces=WINDOW, overlap_pieces=OVERLAP, mapper=plan_on(executor),
            **_options(path),
        )  # fmt: skip
    np.testing.assert_array_equal(pooled.sigma, here.sigma)
    np.testing.assert_array_equal(pooled.segment_starts, here.segment_starts)
    assert pooled.cycle_time_lower_bound_s == here.cycle_time_lower_bound_s
