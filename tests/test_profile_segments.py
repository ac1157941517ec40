"""A blended program's move between two stops runs as one jerk-limited rest-to-rest profile
(`control.feed._profiles`, step 7): its time is the time-optimal profile's under its F and the
axes' limits, not the phase plane's averaged over a fixed S-curve width; the tip keeps within
F and every joint within its limits; and five_axis_demo.ngc in mode tcp meets the issue's
target of 1.10x its programmed time (each rapid at its joint-limited optimum)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import ruckig

from machine_sim.bench.program_blending import DEMO, plan_program
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, model_path, time_passes
from machine_sim.scenario import parse_scenario

DT_S = 1e-3
LIMIT_RTOL = 1e-6  # the bound: the tip within F, every joint within its limits
FEED_MM_S = 50.0  # F3000
# The profile's time over ruckig's continuous optimum, as a rapid's (`control.rapid`): planned
# at 0.999 of each bound (and the speed at the feed less the planner's 1e-4 margin), its
# velocity averaged over 6 cycles (5 more), its end rounded up to a whole cycle, and the move's
# samples counted with both of its stops (one more).
OPTIMUM_RTOL = 1.5e-3
OPTIMUM_SLACK_S = 8 * DT_S

# A blended program (two moves of it blend at a 10 deg turn) with, between rapids, a 100 mm
# move in X alone at F3000: from rest to rest, the tip (A 0, C 0) is the X axis.
PROGRAM = """G21 G90 G94 G64 P0.01
G0 X-50 Y0 Z-100 A0 C0
G1 X0 F3000
G1 X20 Y3.5265
G0 Z-90
G0 X-50 Y30 Z-100
G1 X50 F3000
G0 Z-90
M2
"""
STRAIGHT_MOVE = 5  # G1 X50: the moves counted from 0, the first G0 is move 0


def _optimum_s(distance_mm: float, v: float, a: float, j: float) -> float:
    """ruckig's time-optimal rest-to-rest time over ``distance_mm`` (continuous time)."""
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [distance_mm]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    result = ruckig.Ruckig(1).calculate(inp, traj)
    assert result in (ruckig.Result.Working, ruckig.Result.Finished)
    return float(traj.duration)


def _timed(file: Path, model: str):
    data = {"program": {"path": str(file), "mode": "tcp"}, "machine": {"model": model}}
    scenario = parse_scenario(data, str(file))
    path, _, _ = build_path(scenario, load_machine(model_path(model, str(file))))
    machine = path.poses.machine
    return path, machine, time_passes(scenario, path, machine, DT_S, lower_bound=False)[0]


def _within_limits(path, machine, tp) -> None:
    tip = forward_kinematics(machine, tp.q)[0]
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / DT_S
    feed = np.maximum(path.feed_mm_min(tp.sigma[1:]), path.feed_mm_min(tp.sigma[:-1])) / 60.0
    cut = ~path.rapid(tp.sigma[1:])
    assert (speed[cut] / feed[cut]).max() <= 1.0 + LIMIT_RTOL
    for k, lim in ((1, machine.velocity_max), (2, machine.acceleration_max), (3, machine.jerk_max)):
        ratio = np.abs(np.diff(tp.q, n=k, axis=0)) / DT_S**k / lim
        assert float(ratio.max()) <= 1.0 + LIMIT_RTOL, k


def test_a_move_between_two_stops_takes_its_jerk_limited_optimum(tmp_path: Path) -> None:
    file = tmp_path / "straight.ngc"
    file.write_text(PROGRAM, encoding="utf-8")
    path, machine, tp = _timed(file, "trunnion_ac")
    assert path.corner_reason is not None and "" in list(path.corner_reason)  # it blends
    move = path.move_index(tp.sigma)
    # The samples within the move: its first at the stop before it, its last at the one after.
    in_move = np.flatnonzero(move == STRAIGHT_MOVE)
    took_s = (in_move[-1] - in_move[0] + 1) * DT_S
    x = 0  # the X axis
    v = min(FEED_MM_S, float(machine.velocity_max[x]))
    best_s = _optimum_s(100.0, v, float(machine.acceleration_max[x]), float(machine.jerk_max[x]))
    # Before step 7 the phase plane's plan took 2.103 s here against ruckig's 2.063 s.
    assert best_s <= took_s <= best_s * (1.0 + OPTIMUM_RTOL) + OPTIMUM_SLACK_S, (took_s, best_s)
    _within_limits(path, machine, tp)


def test_the_demo_is_within_the_target_of_its_programmed_time() -> None:
    planned = plan_program(DEMO, "trunnion_ac", exact_stops=False)
    # The target for a program whose limits allow its F words (the demo's bound, the
    # velocity-and-acceleration optimum, is within 1 % of prog*): at most 1.10x.
    assert planned["cycle_s"] <= 1.10 * planned["programmed_rapid_optimum_s"]
    assert planned["max_ratio"] <= 1.0 + LIMIT_RTOL
    path, machine, tp = _timed(DEMO, "trunnion_ac")
    _within_limits(path, machine, tp)
