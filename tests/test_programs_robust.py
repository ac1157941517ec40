"""Programs as CAM systems write them: every one reaches a timed result or a clear error.

The crash of issue 23: a program whose last move is a zero-length rapid (Hermle CAM output
ends ``G0 Z5`` then ``G0 X.. Y.. Z5`` to the same point) stopped the planner with an
IndexError on an empty σ, in every mode.
"""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.control.feasibility import FEASIBLE_RTOL, limit_ratios
from machine_sim.control.feed import time_pass
from machine_sim.control.timing import Limits
from machine_sim.machine.model import load_machine
from machine_sim.programs import MODES, parse_ngc, program_path, program_poses

DT_S = 1e-3

ENDS_IN_ZERO_RAPID = """\
G21 G90 G94 G17
G0 Z-300.
M428
G0 X-40. Y-30. Z20. A0 C0.
G1 Z2. F800
G1 X40. F1500
G1 X40 Y10 A10 C30
G0 Z5
G0 X40 Y10 Z5
M30
"""


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def plan(text: str, mode: str, machine):
    """The program read, interpolated in ``mode`` and timed by the planner."""
    poses = program_poses(parse_ngc(text, machine=machine), machine)
    path = program_path(poses, mode)
    return time_pass(
        lambda s: path.evaluate_line(0, s),
        path.lines.n,
        machine,
        path.feed_mm_min,
        DT_S,
        lower_bound=False,
        smooth_joints=path.smooth_joints(0, 32),
    )


def assert_within_limits(tp, machine) -> None:
    lim = Limits.of(machine, (1.0, 1.0, 1.0)).as_tuple()
    ratio = limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, lim).ratio
    assert float(ratio.max()) <= 1.0 + FEASIBLE_RTOL


@pytest.mark.parametrize("mode", MODES)
def test_a_program_ending_in_a_zero_length_rapid_runs(mode, machine) -> None:
    tp = plan(ENDS_IN_ZERO_RAPID, mode, machine)
    poses = program_poses(parse_ngc(ENDS_IN_ZERO_RAPID, machine=machine), machine)
    # It ends at rest where the program does, within every limit.
    np.testing.assert_allclose(tp.q[-1], poses.q[-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tp.qd[-1], 0.0, rtol=0, atol=1e-9)
    assert tp.sigma[-1] == pytest.approx(poses.n_moves, abs=1e-12)
    assert_within_limits(tp, machine)
