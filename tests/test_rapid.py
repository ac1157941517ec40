"""Rapids at the machine's rapid rate: a G0's time is the joint-limited optimum.

The reference is the closed-form time of the rest-to-rest jerk-limited motion along a line in
joint space (velocity, acceleration and jerk each bounded by the tightest axis), written here
independently of the planner and of ruckig.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from machine_sim.control.feasibility import FEASIBLE_RTOL, limit_ratios
from machine_sim.control.feed import time_pass
from machine_sim.control.rapid import RAPID_LIMIT_FRACTION, rapid_sigma
from machine_sim.control.timing import Limits
from machine_sim.machine.model import load_machine
from machine_sim.programs import parse_ngc, program_path, program_poses
from machine_sim.run import build_path, model_path, time_passes
from machine_sim.scenario import parse_scenario

DT_S = 1e-3
WITHIN = 0.02  # the target: a rapid's time within 2 % of the joint-limited optimum


def optimal_time_s(d: float, v: float, a: float, j: float) -> float:
    """Rest-to-rest time over distance ``d`` with |velocity| ≤ v, |acceleration| ≤ a and
    |jerk| ≤ j: the classic seven-phase profile, its cruise and constant-acceleration phases
    dropped where the distance is too short for them."""
    a = min(a, math.sqrt(v * j))  # a peak acceleration above √(v j) would overshoot v
    if d >= v * (v / a + a / j):  # cruise at v
        return d / v + v / a + a / j
    if d >= 2.0 * a**3 / j**2:  # reaches a, not v: v_p² / a + v_p a / j = d
        vp = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * d / a))
        return 2.0 * (vp / a + a / j)
    return 4.0 * (d / (2.0 * j)) ** (1.0 / 3.0)  # four jerk phases only: d = 2 j t³


def joint_line_optimum_s(machine, dq: np.ndarray) -> float:
    lim = Limits.of(machine, (1.0, 1.0, 1.0))
    moving = np.abs(dq) > 0
    per = np.abs(dq[moving])
    v, a, j = (float(np.min(x[moving] / per)) for x in lim.as_tuple())
    return optimal_time_s(1.0, v, a, j)


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def test_the_closed_form_matches_its_cases() -> None:
    # Cruise: 100 mm at 500 mm/s, 5000 mm/s², 50 000 mm/s³: 0.2 + 0.1 + 0.1 s.
    assert optimal_time_s(100.0, 500.0, 5000.0, 50_000.0) == pytest.approx(0.4, abs=1e-12)
    # Jerk only: d = 2 j t³ with t = 0.01 s.
    assert optimal_time_s(2e-6 * 1e3, 1e9, 1e9, 1e3) == pytest.approx(0.04, abs=1e-12)


def test_rapid_sigma_meets_the_optimum_and_the_limits(machine) -> None:
    rng = np.random.default_rng(23)
    lim = Limits.of(machine, (1.0, 1.0, 1.0))
    for _ in range(20):
        dq = rng.normal(size=5) * np.array([100.0, 100.0, 50.0, 0.5, 5.0])
        sigma = rapid_sigma(1.0, dq, lim.as_tuple(), DT_S)
        t = (len(sigma) - 1) * DT_S
        best = joint_line_optimum_s(machine, dq)
        assert best <= t + 1e-12
        assert t <= best * (1.0 + WITHIN) + DT_S
        q = sigma[:, None] * dq
        # Finite differences of the samples, as `limit_ratios` takes them.
        zero = np.zeros_like(q)
        ratio = limit_ratios(q, zero, zero, DT_S, lim.as_tuple()).ratio
        assert float(ratio.max()) <= 1.0 + FEASIBLE_RTOL


RAPIDS = """\
G21 G90 G94
G0 X0 Y0 Z-300 A0 C0
G0 X-40 Y-30 Z-280 A10 C301.5
G1 X-30 F1000
M428
G0 X10 Y-5 Z20 A20 C0
G1 X20 F1000
G0 X20 Y10 Z30 A0 C120
G1 X30 F1000
"""


@pytest.mark.parametrize("mode", ["tcp", "axis"])
def test_every_rapid_of_a_program_takes_the_joint_limited_optimum(mode, machine) -> None:
    poses = program_poses(parse_ngc(RAPIDS, machine=machine), machine)
    path = program_path(poses, mode)
    tp = time_pass(
        lambda s: path.evaluate_line(0, s),
        path.lines.n,
        machine,
        path.feed_mm_min,
        DT_S,
        lower_bound=False,
        rapid=lambda s: poses.program.is_rapid[path.move_index(s)],
    )
    lim = Limits.of(machine, (1.0, 1.0, 1.0))
    ratio = limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, lim.as_tuple()).ratio
    assert float(ratio.max()) <= 1.0 + FEASIBLE_RTOL
    rapids = np.flatnonzero(poses.program.is_rapid)
    assert len(rapids) == 4
    for j in rapids:
        dq = poses.q[j + 1] - poses.q[j]
        first = int(np.searchsorted(tp.sigma, j, side="left"))
        last = int(np.searchsorted(tp.sigma, j + 1, side="left"))
        took = (last - first) * DT_S
        best = joint_line_optimum_s(machine, dq)
        assert best - DT_S <= took <= best * (1.0 + WITHIN) + DT_S, (j, took, best)


def test_a_short_rapid_takes_the_optimum_plus_the_averaging_cycles(machine) -> None:
    # 0.5 mm in X: jerk-limited only (4 (d / 2J)^(1/3) = 68 ms); the averaging adds its cycles.
    lim = Limits.of(machine, (1.0, 1.0, 1.0))
    dq = np.array([0.5, 0.0, 0.0, 0.0, 0.0])
    sigma = rapid_sigma(1.0, dq, lim.as_tuple(), DT_S)
    t = (len(sigma) - 1) * DT_S
    best = joint_line_optimum_s(machine, dq)
    assert best == pytest.approx(4.0 * (0.5 / (2.0 * 50_000.0)) ** (1.0 / 3.0), rel=1e-12)
    assert best <= t <= best / RAPID_LIMIT_FRACTION ** (1.0 / 3.0) + 6 * DT_S
    zero = np.zeros((len(sigma), 5))
    ratio = limit_ratios(sigma[:, None] * dq, zero, zero, DT_S, lim.as_tuple()).ratio
    assert float(ratio.max()) <= 1.0 + FEASIBLE_RTOL


@pytest.mark.parametrize("model", ["trunnion_ac", "trunnion_ac_linuxcnc"])
def test_a_runs_rapids_take_the_optimum_among_blended_moves(tmp_path, model) -> None:
    """The whole path a run takes (`run.build_path`, `run.time_passes`: the program's rapids
    flagged by `ProgramPath.rapid`, its G1 corners blended within G64 P0.05), on the AC
    trunnion and at the LinuxCNC-like limits: each G0 within 2 % + 1 cycle of its optimum."""
    file = tmp_path / "rapids.ngc"
    # A 30° corner after the last G1: blended at both limits (a 90° one at P0.05 keeps its
    # stop at the LinuxCNC-like limits, slower blended: `programs.blend_cost`).
    more = "G1 X30 F1000\nG1 X40 Y15.7735\n"
    file.write_text("G64 P0.05\n" + RAPIDS.replace("G1 X30 F1000\n", more))
    machine = load_machine(model_path(model, str(file)))
    scenario = parse_scenario({"program": {"path": str(file)}, "machine": {"model": model}}, "x")
    path, _, _ = build_path(scenario, machine)
    tp = time_passes(scenario, path, machine, DT_S, lower_bound=False)[0]
    lim = Limits.of(machine, (1.0, 1.0, 1.0))
    assert float(limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, lim.as_tuple()).ratio.max()) <= (
        1.0 + FEASIBLE_RTOL
    )
    move = path.move_index(tp.sigma)  # type: ignore[union-attr]
    poses = path.poses  # type: ignore[union-attr]
    rapids = np.flatnonzero(poses.program.is_rapid)
    assert len(rapids) == 4
    reason = path.corner_reason  # type: ignore[union-attr]
    assert np.count_nonzero(reason == "") >= 1 and np.count_nonzero(reason == "rapid") >= 4
    for j in rapids:
        took = np.count_nonzero(move == j) * DT_S
        best = joint_line_optimum_s(machine, poses.q[j + 1] - poses.q[j])
        assert best - DT_S <= took <= best * (1.0 + WITHIN) + DT_S, (model, j, took, best)
