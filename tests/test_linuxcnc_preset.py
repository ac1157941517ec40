"""The LinuxCNC-like limits preset (models/trunnion_ac_linuxcnc): trunnion_ac's machine under
20 mm/s, 300 mm/s^2 linear and 30 deg/s, 300 deg/s^2 rotary limits (jerk 100 /s x those)."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim._paths import MODEL_DIR
from machine_sim.control.feasibility import FEASIBLE_RTOL, limit_ratios
from machine_sim.control.feed import time_pass
from machine_sim.control.timing import Limits
from machine_sim.machine.model import load_machine
from machine_sim.programs import parse_ngc, program_path, program_poses
from machine_sim.run import model_path

DT_S = 1e-3
PRESET = "trunnion_ac_linuxcnc"

# 40 mm of X at F6000 (100 mm/s asked), then C turned 90 deg alone (F in deg/min: 100 deg/s
# asked) about the part's zero on the C axis, under TCP.
PROGRAM = """\
G21 G90 G94 G17
M428
G0 X0 Y0 Z20 A0 C0
G1 X40 F6000
G1 X0
G1 C90
M30
"""


@pytest.fixture(scope="module")
def preset():
    return load_machine(model_path(PRESET, "scenario.toml"))


def test_the_preset_has_the_stated_limits_and_trunnion_acs_machine(preset) -> None:
    base = load_machine()
    assert preset.name == PRESET
    assert preset.limits_path == MODEL_DIR / f"{PRESET}.toml"
    lin, rot = preset.is_linear, ~preset.is_linear
    np.testing.assert_array_equal(preset.velocity_max[lin], 20.0)  # mm/s
    np.testing.assert_array_equal(preset.acceleration_max[lin], 300.0)  # mm/s^2
    np.testing.assert_array_equal(preset.jerk_max[lin], 30_000.0)  # mm/s^3
    np.testing.assert_allclose(preset.velocity_max[rot], np.radians(30.0), rtol=1e-15)
    np.testing.assert_allclose(preset.acceleration_max[rot], np.radians(300.0), rtol=1e-15)
    np.testing.assert_allclose(preset.jerk_max[rot], np.radians(30_000.0), rtol=1e-15)
    # Only the limits differ: the same chain, travel and servo as trunnion_ac.
    assert preset.axis_names == base.axis_names
    np.testing.assert_array_equal(preset.chain.direction, base.chain.direction)
    np.testing.assert_array_equal(preset.chain.point, base.chain.point)
    np.testing.assert_array_equal(preset.travel_min, base.travel_min)
    np.testing.assert_array_equal(preset.travel_max, base.travel_max)
    np.testing.assert_array_equal(preset.kp, base.kp)
    assert preset.tool_length_mm == base.tool_length_mm


def test_a_program_at_the_preset_is_held_to_its_limits(preset) -> None:
    poses = program_poses(parse_ngc(PROGRAM, machine=preset), preset)
    path = program_path(poses, "tcp")
    tp = time_pass(
        lambda s: path.evaluate_line(0, s),
        path.lines.n,
        preset,
        path.feed_mm_min,
        DT_S,
        lower_bound=False,
        smooth_joints=path.smooth_joints(0, 32),
    )
    ratio = limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, Limits.of(preset, (1.0, 1.0, 1.0)).as_tuple())
    assert float(ratio.ratio.max()) <= 1.0 + FEASIBLE_RTOL
    # The X moves at 20 mm/s, not the 100 mm/s asked; the C turn at 30 deg/s: at least 4 s + 3 s
    # (ramps add to that), and the joints come near their velocity limits on the way (where
    # the planner overshot one, it lowers the plan there to 0.97 of it).
    assert tp.cycle_time_s >= 80.0 / 20.0 + 90.0 / 30.0
    assert 0.95 * 20.0 <= float(np.abs(tp.qd[:, 0]).max()) <= 20.0 * (1.0 + FEASIBLE_RTOL)
    c_peak = float(np.abs(tp.qd[:, 4]).max())
    assert 0.95 * np.radians(30.0) <= c_peak <= np.radians(30.0) * (1.0 + FEASIBLE_RTOL)


def test_the_preset_loads_by_its_bare_name_from_python() -> None:
    """``load_machine("trunnion_ac_linuxcnc")`` finds the packaged preset as scenarios and
    ``--machine`` do; its limits are the preset's, its chain trunnion_ac's."""
    preset = load_machine("trunnion_ac_linuxcnc")
    base = load_machine("trunnion_ac")
    np.testing.assert_allclose(preset.velocity_max[:3], 20.0, rtol=0, atol=1e-12)
    assert preset.chain.axis_names == base.chain.axis_names
