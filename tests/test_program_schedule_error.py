"""A program's planner error names the program, its line and move, and no pass (a program is
one pass: "pass 0 (line 0, level 0.000)" meant nothing there); a surface's still names its pass."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim import run_timing
from machine_sim.errors import InfeasibleScheduleError
from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
NGC = ROOT / "scenarios" / "programs" / "five_axis_demo.ngc"


def _refusing(sigma: float):
    def time_pass(*args, **kwargs):
        raise InfeasibleScheduleError(7, "C", "jerk", 1.8, 349.1, "rad/s³", 0.0167, sigma=sigma)

    return time_pass


def test_a_programs_schedule_error_names_its_line_and_move_not_a_pass(monkeypatch) -> None:
    scenario = parse_scenario({"program": {"path": str(NGC), "mode": "tcp"}}, "s.toml")
    machine = load_machine()
    path, _, _ = build_path(scenario, machine)
    move = 9
    monkeypatch.setattr(run_timing, "time_pass", _refusing((move + 0.5) * path.sub))  # pieces
    with pytest.raises(InfeasibleScheduleError) as err:
        time_passes(scenario, path, path.poses.machine, 1e-3)
    line = int(path.program.line[move])
    assert str(err.value).startswith(f"s.toml: line {line} (move {move}): feed schedule: sample 7")
    assert "pass 0" not in str(err.value)


def test_a_surfaces_schedule_error_still_names_its_pass(monkeypatch) -> None:
    scenario = load_scenario(ROOT / "scenarios" / "paper_bicubic.toml")
    machine = load_machine()
    path, _, _ = build_path(scenario, machine)
    monkeypatch.setattr(run_timing, "time_pass", _refusing(0.5))
    named = r"paper_bicubic.toml: pass 0 \(line u, level 0.000\): feed schedule"
    with pytest.raises(InfeasibleScheduleError, match=named):
        time_passes(scenario, path, machine, 1e-3)
