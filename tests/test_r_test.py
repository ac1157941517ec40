"""The R-test of ISO 10791-6: the tip held at a point while the rotary axes sweep."""

from __future__ import annotations

import copy
import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.machine.kinematics import jacobian
from machine_sim.machine.model import Machine, load_machine
from machine_sim.run import run_scenario
from machine_sim.scenario import parse_scenario

ROOT = Path(__file__).parents[1]
R_TEST = ROOT / "scenarios" / "r_test.toml"


def _frictionless() -> Machine:
    machine = load_machine()
    model = copy.deepcopy(machine.model)
    model.dof_frictionloss[:] = 0.0
    return dataclasses.replace(machine, model=model)


def _run(servo: dict, machine: Machine):
    data = tomllib.loads(R_TEST.read_text())
    if servo:
        data["servo"] = servo
    return run_scenario(parse_scenario(data, str(R_TEST)), machine=machine)


@pytest.fixture(scope="module")
def ideal():
    return _run({}, _frictionless())


def test_the_ideal_servo_holds_the_tip_within_a_micrometre(ideal) -> None:
    figures = ideal.report["r_test"]
    assert [s["axis"] for s in figures["sweeps"]] == ["A", "C", "C", "C", "A"]
    speeds = [round(s["speed_deg_min"]) for s in figures["sweeps"]]
    assert speeds == [1800, 1800, 3600, 7200, 1800]
    assert max(figures["max_dev_mm"]) < 1e-3


@pytest.mark.parametrize("delay", [2, 4])
def test_a_delay_on_the_rotary_axes_moves_the_tip_by_their_lead(ideal, delay: int) -> None:
    """With the rotary axes sensed ``delay`` cycles late, the controller sees each behind
    where it is by its speed times the delay and drives it that far ahead: the tip moves by
    the Jacobian times that lead (first order)."""
    late = {"delay_cycles": delay}
    result = _run({"axes": {"A": late, "C": late}}, _frictionless())
    extra = result.tool_sim.tip_mm - ideal.tool_sim.tip_mm
    lead = ideal.axes_cmd.qd[:, 3:] * delay * ideal.dt_s
    rotary_columns = jacobian(load_machine(), ideal.axes_cmd.q)[:, :3, 3:]
    predicted = np.einsum("nij,nj->ni", rotary_columns, lead)
    cut = ideal.cutting
    np.testing.assert_allclose(
        extra[cut], predicted[cut], rtol=0, atol=0.05 * np.abs(predicted).max()
    )
    assert max(result.report["r_test"]["max_dev_mm"]) > max(ideal.report["r_test"]["max_dev_mm"])


def test_the_r_test_scenario_prints_its_table_and_writes_the_plot(tmp_path: Path, capsys) -> None:
    plot, report = tmp_path / "r.png", tmp_path / "r.json"
    code = main(["run", str(R_TEST), "--test-plot", str(plot), "--report", str(report)])
    out = capsys.readouterr().out
    assert code == 0 and "R-test (ISO 10791-6)" in out and "C 0 to 360" in out
    assert plot.stat().st_size > 10_000
    assert len(json.loads(report.read_text())["r_test"]["sweeps"]) == 5


def test_an_r_test_without_a_rotary_sweep_is_named(tmp_path: Path, capsys) -> None:
    text = (ROOT / "scenarios" / "ballbar_xy.toml").read_text()
    text = text.replace("programs/ballbar_xy.ngc", str(ROOT / "scenarios/programs/ballbar_xy.ngc"))
    scenario = tmp_path / "s.toml"
    scenario.write_text(text + "\n[r_test]\npoint_mm = [0.0, 0.0, 10.0]\n")
    code = main(["run", str(scenario)])
    err = capsys.readouterr().err
    assert code == 2 and "[r_test]: no rotary axis sweeps" in err
