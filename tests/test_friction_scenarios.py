"""The packaged scenarios under the feed drives' LuGre friction (`machine_sim.control.lugre`),
each run once: the ideal servo is the limit again (max e_S <= 1 um on every machine and
program scenario), weak gains raise e_S tenfold and leave e_I and e_J alone, and the realistic
cascade's ballbar shows the quadrant glitches of friction, which friction feed-forward
reduces."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from machine_sim.machine.model import Machine, load_machine
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).parents[1]
SCENARIOS = ROOT / "scenarios"
# The scenarios that drive a machine with the ideal servo along a surface path or a program:
# scenarios/machine_*.toml and five_machines.toml, and every program scenario. (The
# `_realistic` one runs the cascade; its bound is the realistic ballbar's test below.)
IDEAL_SCENARIOS = sorted(
    [p for p in SCENARIOS.glob("machine_*.toml") if "realistic" not in p.stem]
    + [SCENARIOS / "five_machines.toml"]
    + list((SCENARIOS / "programs").glob("*.toml")),
    key=lambda p: p.stem,
)
MAIN = SCENARIOS / "machine_bicubic_mi.toml"
BALLBAR_REALISTIC = SCENARIOS / "ballbar_xy_realistic.toml"


def _run(whole_runs, path: Path):  # type: ignore[no-untyped-def]
    """The scenario at ``path`` run as it stands: the session's run of it (`whole_runs`,
    tests/conftest.py), which tests/test_window.py compares with its run in windows."""
    return whole_runs(str(path.relative_to(SCENARIOS)))


def _max_servo_error_mm(result) -> float:
    return float(result.report["errors"]["e_servo_mm"]["max_abs"])


def test_the_scenarios_listed_are_the_packaged_ones() -> None:
    names = {p.stem for p in IDEAL_SCENARIOS}
    assert {"machine_bicubic_mi", "machine_biquadratic_ci", "five_machines"} <= names
    assert {"five_axis_demo_mi", "five_axis_demo_tcp", "bicubic_posted_mi"} <= names
    assert len(names) >= 14


@pytest.mark.parametrize("path", IDEAL_SCENARIOS, ids=lambda p: p.stem)
def test_the_ideal_servo_is_the_limit_on_every_machine_and_program_scenario(
    path: Path, whole_runs
) -> None:
    """The ideal law feeds the plant's own friction forward, bristles included, and compares
    the plant with the velocity its integrator holds: max e_S <= 1 um (under MuJoCo's
    frictionloss the main job's was 20.2 um, the soft constraint's)."""
    result = _run(whole_runs, path)
    assert load_machine().friction_model == "lugre"  # the packaged plant
    assert _max_servo_error_mm(result) <= 1e-3


@pytest.mark.parametrize(
    "model", ["trunnion_bc", "nutating_b45", "head_table_bc", "head_head"]
)  # trunnion_ac is five_machines' own, above
def test_the_ideal_servo_is_the_limit_on_every_machine(model: str) -> None:
    """five_machines on each packaged machine: the inertia feed-forward is the axes' full
    joint-space block (`servo.inertia_addresses`), so an axis carried by another (nutating_b45's
    B and C, a head's A on Y) is fed the coupling too: max e_S <= 1 um (before, 12.9 um on
    nutating_b45 and 55-58 um on the heads, whose rotary errors reach the tip on a 260 mm
    arm)."""
    scenario = load_scenario(SCENARIOS / "five_machines.toml")
    result = run_scenario(scenario, machine=load_machine(model))
    assert _max_servo_error_mm(result) <= 1e-3


def test_weak_gains_raise_the_servo_error_tenfold_and_leave_e_i_e_j_bit_for_bit(
    whole_runs,
) -> None:
    """25 Hz -> 5 Hz at the same damping ratio (kp / 25, kd / 5): the servo error is the
    controller's again, at least 10x the ideal's; interpolation and jerk-limit errors are
    upstream of the servo and do not move by a bit."""
    machine = load_machine()
    weak_machine = dataclasses.replace(machine, kp=machine.kp / 25.0, kd=machine.kd / 5.0)
    ideal = _run(whole_runs, MAIN)
    weak = run_scenario(load_scenario(MAIN), machine=weak_machine)
    assert _max_servo_error_mm(weak) >= 10.0 * _max_servo_error_mm(ideal)
    for key in ("e_interp_mm", "e_jerk_mm"):
        np.testing.assert_array_equal(weak.errors[key], ideal.errors[key], err_msg=key)


def _ballbar(machine: Machine, tmp_path: Path, servo_lines: str = "") -> dict:
    """The realistic ballbar's circular test on ``machine``, its ``[servo]`` with
    ``servo_lines`` added."""
    text = BALLBAR_REALISTIC.read_text().replace(
        'path = "programs/', f'path = "{SCENARIOS}/programs/'
    )
    text = text.replace('preset = "realistic"\n', f'preset = "realistic"\n{servo_lines}')
    path = tmp_path / f"ballbar_{abs(hash(servo_lines))}.toml"
    path.write_text(text)
    return run_scenario(load_scenario(path), machine=machine).report["circular_test"]


def _spikes(test: dict) -> dict[tuple[str, str], float]:
    return {
        (direction, crossing): spike
        for direction in ("ccw", "cw")
        for crossing, spike in test[direction]["reversal_spikes_mm"].items()
    }


def test_the_realistic_ballbar_shows_quadrant_glitches_that_friction_feed_forward_reduces(
    tmp_path: Path, whole_runs
) -> None:
    """The realistic cascade (its nominal friction 20 % short) on the ballbar circle: a spike
    at each of the four quadrant crossings, both ways round, where an axis reverses against
    its friction. First-order reasoning (the velocity loop takes up the friction step 2 Fc
    that the feed-forward misses, the glitch about that step over the loop's stiffness): twice
    the friction gives a larger spike at every crossing, a stiffer velocity loop (150 Hz
    instead of the preset's 100 Hz) a smaller one, and the full nominal feed-forward a smaller
    one than none (measured without feed-forward 2.0-7.5 um, at 150 Hz 1.2-6.1 um). (The
    scenario as it stands, with the preset's feed-forward, is the session's run of it,
    `whole_runs`, which tests/test_window.py compares with its run in windows: the same
    scenario on the same default machine.)"""
    machine = load_machine()
    fed = _spikes(_run(whole_runs, BALLBAR_REALISTIC).report["circular_test"])
    bare = _spikes(_ballbar(machine, tmp_path, "friction_feed_forward = 0.0\n"))
    assert machine.friction is not None
    doubled_machine = dataclasses.replace(machine, friction=machine.friction.scaled(2.0))
    doubled = _spikes(_ballbar(doubled_machine, tmp_path, "friction_feed_forward = 0.0\n"))
    stiffer = _spikes(
        _ballbar(machine, tmp_path, "friction_feed_forward = 0.0\nvelocity_bandwidth_hz = 150.0\n")
    )
    assert len(bare) == 8  # 4 crossings x 2 directions
    for key, spike in bare.items():
        assert spike > 0.5e-3, key  # a glitch, not noise (mm)
        assert fed[key] < spike, key
        assert doubled[key] > 1.3 * spike, key
        assert stiffer[key] < spike, key


def test_friction_model_mujoco_keeps_the_frictionloss_constraint() -> None:
    """``friction_model = "mujoco"``: the joints' frictionloss soft constraint as before the
    LuGre model, and the ideal law as it was (diagonal inertia, no integrator terms): the main
    job's max e_S is the 20.18 um it was (README, commit 1e22f69), Z's overshoot at the passes'
    starts."""
    machine = dataclasses.replace(load_machine(), friction_model="mujoco")
    result = run_scenario(load_scenario(MAIN), machine=machine)
    assert _max_servo_error_mm(result) == pytest.approx(0.020183, abs=5e-7)
