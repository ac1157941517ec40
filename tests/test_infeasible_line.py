"""A schedule no feed can make feasible names the program's line (issue 23: every program ends
in a result or a clear exit 1 or 2 naming the line)."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim import run_timing
from machine_sim.control.feed import _infeasible
from machine_sim.control.pass_command import Violations
from machine_sim.control.timing import Limits
from machine_sim.errors import InfeasibleScheduleError
from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

PROGRAM = """\
G21 G90 G94 G17
G0 Z-300.
M428
G0 X0 Y0 Z10 A10 C0
G1 X5 F1000
G1 Y5
(a comment line)
G1 X0 C90
M429
M30
"""


def test_the_planner_error_carries_the_worst_samples_path_parameter() -> None:
    machine = load_machine()
    ratio = np.zeros((4, 5, 3))
    ratio[2, 4, 2] = 3.0  # sample 2: C's jerk at 3 times its limit
    sigma = np.array([0.0, 0.4, 1.7, 2.0])
    over = Violations(np.arange(4), ratio)  # the verification keeps (sample, ratios) rows
    err = _infeasible(over, machine, Limits.of(machine, (1.0, 1.0, 1.0)), sigma)
    assert (err.sample, err.axis, err.kind, err.sigma) == (2, "C", "jerk", 1.7)


@pytest.mark.parametrize(("move", "line"), [(2, 5), (4, 8)])  # moves from line 2, 4, 5, 6, 8
def test_a_programs_infeasible_schedule_names_the_line(tmp_path, monkeypatch, move, line) -> None:
    file = tmp_path / "p.ngc"
    file.write_text(PROGRAM)
    scenario = parse_scenario({"program": {"path": str(file), "mode": "tcp"}}, str(file))
    machine = load_machine()
    path, _, _ = build_path(scenario, machine)
    sub = path.sub  # type: ignore[union-attr]

    def infeasible(*args, **kwargs):
        # The planner giving up in the middle of ``move`` (σ runs ``sub`` pieces a move).
        raise InfeasibleScheduleError(
            7, "C", "jerk", 2.0, 349.066, "rad/s³", 0.0167, sigma=(move + 0.5) * sub
        )

    monkeypatch.setattr(run_timing, "time_pass", infeasible)
    with pytest.raises(InfeasibleScheduleError) as caught:
        time_passes(scenario, path, machine, 1e-3)
    text = str(caught.value)
    assert f": line {line} (move {move}): feed schedule: sample 7, axis C" in text, text
    assert text.startswith(str(file))
