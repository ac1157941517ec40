"""The planner's rounds and the program's path function, made cheaper for long programs (issue
25, item 2), with the same values as before:

* after the first round, a round verifies only the chunks that meet a stretch whose command
  the lowering changed (`feed._Planner.changed_ranges`), and once one passes, the rest of each
  segment timed again: the command returned is within the limits on every sample;
* a blended program's path function evaluates each move's kernel only outside the blends
  (their values there were overwritten by the blend's), and the tool axis alone where the
  tip is given (`interpolate.tool_axis`): bit for bit the values of before.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

import machine_sim.run as run_module
from machine_sim import run_timing
from machine_sim.control import feed
from machine_sim.control.feasibility import FEASIBLE_RTOL
from machine_sim.control.pass_command import PassCommand
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.programs import paths
from machine_sim.programs.interpolate import tool_axis
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
LONG = "programs/long_finish.toml"  # the 1-minute program: 75 044 samples, 2 rounds


def _path_and_machine(name: str):
    scenario = load_scenario(ROOT / "scenarios" / name)
    ms = scenario.machine
    machine = load_machine(
        run_module.model_path(ms.model, scenario.path), tool_length_mm=ms.tool_length_mm
    )
    path, _, _ = run_module.build_path(scenario, machine)
    return scenario, path, path.poses.machine


def test_the_tool_axis_alone_is_forward_kinematics_axis_bit_for_bit():
    _, _, machine = _path_and_machine(LONG)
    rng = np.random.default_rng(25)
    q = rng.uniform(-1.0, 1.0, (4096, 5)) * np.array([300.0, 300.0, 300.0, 2.0, 7.0])
    np.testing.assert_array_equal(tool_axis(machine, q), forward_kinematics(machine, q)[1])


def test_a_blended_program_is_evaluated_as_before_bit_for_bit():
    # Before: every row through its move's kernel, then the rows inside a blend overwritten
    # by the blend's pose. Now the kernels skip those rows.
    _, path, _ = _path_and_machine(LONG)
    assert path.mode == "tcp" and path.mode_blends is not None
    rng = np.random.default_rng(7)
    sigma = np.sort(rng.uniform(0.0, path.lines.n, 20_000))
    # The moves in mode tcp (not the rapids in and out, which have their own kernel).
    sigma = sigma[path.move_class[path.move_index(sigma)] == paths._MODE]
    tip, axis, q = path.evaluate_line(0, sigma)
    sig = path.move_sigma(sigma)
    move = path.move_index(sigma)
    t = np.clip(sig - move, 0.0, 1.0)
    tip0, axis0, q0 = (np.array(v) for v in path._mode(move, t))
    rows, tip_b, axis_b, q_b = path.mode_blends.evaluate(sig)
    assert 0 < len(rows) < len(sigma)
    tip0[rows], axis0[rows], q0[rows] = tip_b, axis_b, q_b
    np.testing.assert_array_equal(tip, tip0)
    np.testing.assert_array_equal(axis, axis0)
    np.testing.assert_array_equal(q, q0)


def test_later_rounds_verify_only_what_changed_and_the_command_is_within_limits(monkeypatch):
    scenario, path, machine = _path_and_machine(LONG)
    calls: list[int] = []
    evaluate = PassCommand.evaluate

    def counted(self, sigma, a, b):
        calls.append(b - a)
        return evaluate(self, sigma, a, b)

    monkeypatch.setattr(PassCommand, "evaluate", counted)
    chunk = 997
    timer = functools.partial(feed.time_pass, chunk_samples=chunk)
    monkeypatch.setattr(run_timing, "time_pass", timer)
    (tp,) = run_module.time_passes(scenario, path, machine, 1.0 / scenario.machine.servo_rate_hz)
    chunks = -(-tp.n_samples // chunk)
    assert tp.rounds >= 2
    # Every round whole would be rounds x chunks evaluations; the rounds after the first
    # take the chunks around what changed, then the rest of the segments timed again.
    assert len(calls) < tp.rounds * chunks, (len(calls), tp.rounds, chunks)
    assert tp.limit_ratio.max() <= 1.0 + FEASIBLE_RTOL


@pytest.mark.parametrize("chunk", [4096, 997])
def test_the_rounds_give_the_plan_of_whole_rounds(chunk, monkeypatch):
    # One chunk (every round verifies all of it) against small chunks (the rounds verify only
    # around the changes): the same plan, bit for bit.
    scenario, path, machine = _path_and_machine(LONG)
    dt_s = 1.0 / scenario.machine.servo_rate_hz
    whole = functools.partial(feed.time_pass, chunk_samples=10**9)
    monkeypatch.setattr(run_timing, "time_pass", whole)
    (a,) = run_module.time_passes(scenario, path, machine, dt_s)
    cut = functools.partial(feed.time_pass, chunk_samples=chunk)
    monkeypatch.setattr(run_timing, "time_pass", cut)
    (b,) = run_module.time_passes(scenario, path, machine, dt_s)
    assert (a.rounds, a.n_samples) == (b.rounds, b.n_samples)
    np.testing.assert_array_equal(a.sigma, b.sigma)
