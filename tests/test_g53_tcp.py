"""G53 as LinuxCNC reads it (G-code reference, "G53 Move in Machine Coordinates"): the words
are coordinates of the active kinematics without the work offset and the tool length offset.

TCP off (identity kinematics): the machine's axis values. TCP on: world coordinates, the
point the machine's own tool (the model's, without the G43 length L) would reach, in the
workpiece frame without the work offset; the longer tool of the table then stands L back along
the tool axis k at the line's rotary values: tip = p − L k. Expected values are worked by hand
below from k = (sin A sin C, sin A cos C, cos A) (the AC trunnion's tool axis, README)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.programs import parse_ngc, program_poses

ATOL_MM = 1e-9
OFFSETS = {"G54": [100.0, 200.0, 300.0]}
L_MM = 25.0
TOOLS = {1: L_MM}


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def test_tcp_off_g53_words_are_axis_values_without_work_or_tool_offset(machine) -> None:
    p = parse_ngc(
        "G21 G90 G43 H1\nG0 X1 Y2 Z3 A10 C20\nG53 G0 X-7 Z-5 A30\nG0 X4\n",
        work_offsets_mm=OFFSETS,
        tool_table_mm=TOOLS,
        machine=machine,
    )
    # Line 2: X Y Z plus G54 and the tool length on Z: (101, 202, 3 + 300 + 25).
    # Line 3: X and Z as written, Y kept; line 4: X back in G54.
    np.testing.assert_allclose(
        p.q[1:, :3], [[101, 202, 328], [-7, 202, -5], [104, 202, -5]], atol=ATOL_MM
    )
    np.testing.assert_allclose(np.degrees(p.q[1:, 3]), [10, 30, 30], atol=1e-9)


@pytest.mark.parametrize(
    ("a_deg", "c_deg", "expected_tip"),
    [
        # A = 0: k = (0, 0, 1); tip = (10, 20, 30 - 25).
        (0.0, 0.0, (10.0, 20.0, 5.0)),
        # A = 90, C = 0: k = (0, 1, 0); tip = (10, 20 - 25, 30).
        (90.0, 0.0, (10.0, -5.0, 30.0)),
        # A = 30, C = 90: k = (1/2, 0, √3/2); tip = (10 - 12.5, 20, 30 - 12.5 √3).
        (30.0, 90.0, (-2.5, 20.0, 30.0 - 12.5 * math.sqrt(3.0))),
    ],
)
def test_tcp_on_g53_words_are_world_coordinates(machine, a_deg, c_deg, expected_tip) -> None:
    text = (
        "G21 G90\nG43.4 H1\n"
        "G0 X1 Y2 Z3 A0 C0\n"  # in G54: tip (6, 12, 18)
        f"G53 G0 X10 Y20 Z30 A{a_deg:g} C{c_deg:g}\n"
        "G0 Z20\n"  # back in G54: tip Z = 35, X Y kept
    )
    small = {"G54": [5.0, 10.0, 15.0]}  # within the travel at A = 90
    p = parse_ngc(text, work_offsets_mm=small, tool_table_mm=TOOLS, machine=machine)
    np.testing.assert_allclose(p.tip_mm[1], [6.0, 12.0, 18.0], atol=ATOL_MM)
    np.testing.assert_allclose(p.tip_mm[2], expected_tip, atol=ATOL_MM)
    np.testing.assert_allclose(p.tip_mm[3], [*expected_tip[:2], 35.0], atol=ATOL_MM)
    np.testing.assert_allclose(np.degrees(p.q[2, 3:]), [a_deg, c_deg], atol=1e-9)
    # Through the machine: at the joints the move ends in, the model's own tool reaches the
    # G53 words (10, 20, 30) and the tool of the table its tip L further down the tool axis
    # (the run holds the program's tool: `Program.tool_offset_mm`, as run.py applies it).
    long_tool = machine.with_tool_length(machine.model_tool_length_mm + p.tool_offset_mm)
    q_end = program_poses(p, long_tool).q[2]
    np.testing.assert_allclose(forward_kinematics(machine, q_end)[0], [10, 20, 30], atol=1e-6)
    np.testing.assert_allclose(forward_kinematics(long_tool, q_end)[0], expected_tip, atol=1e-6)


def test_tcp_on_g53_without_tool_length_is_the_tip_without_work_offset(machine) -> None:
    p = parse_ngc(
        "G21 G90 M428\nG0 X1 Y2 Z3 A20 C40\nG53 G0 X10 Y20\n",
        work_offsets_mm=OFFSETS,
        machine=machine,
    )
    # No G43: the tip itself; Z left out keeps the tip's Z (303), A and C kept.
    np.testing.assert_allclose(p.tip_mm[2], [10.0, 20.0, 303.0], atol=ATOL_MM)
    np.testing.assert_allclose(np.degrees(p.q[2, 3:]), [20.0, 40.0], atol=1e-9)
