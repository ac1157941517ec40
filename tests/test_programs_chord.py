"""Tests of the chord error, the tool-axis deviation and the frames of a program's points."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.machine.model import load_machine
from machine_sim.programs import (
    e_axis_dev_deg,
    e_chord_mm,
    motion_x_axes,
    parse_ngc,
    program_poses,
    tool_axis_of_ac,
    tool_frames,
)

ATOL_MM = 1e-9

PROGRAM = """\
M428
G0 X0 Y0 Z10 A10 C0
G1 X40 F1000
G3 X40 Y20 I0 J10
G1 X0 A30 C90
"""


@pytest.fixture(scope="module")
def poses():
    machine = load_machine()
    return program_poses(parse_ngc(PROGRAM, machine=machine), machine)


def test_chord_error_is_zero_on_the_programmed_path_and_the_offset_off_it(poses) -> None:
    rng = np.random.default_rng(42)
    t = rng.uniform(0, 1, 50)
    on_line = np.stack((40 * t, np.zeros(50), np.full(50, 10.0)), axis=1)
    phi = np.radians(-90 + 180 * t)
    on_arc = np.stack((40 + 10 * np.cos(phi), 10 + 10 * np.sin(phi), np.full(50, 10.0)), axis=1)
    np.testing.assert_allclose(e_chord_mm(poses, on_line, 1 + t), 0.0, atol=ATOL_MM)
    np.testing.assert_allclose(e_chord_mm(poses, on_arc, 2 + t), 0.0, atol=ATOL_MM)
    np.testing.assert_allclose(e_chord_mm(poses, on_arc), 0.0, atol=ATOL_MM)  # without σ
    up = on_line + np.array([0.0, 0.0, 0.25])
    np.testing.assert_allclose(e_chord_mm(poses, up, 1 + t), 0.25, atol=ATOL_MM)
    outward = np.stack((40 + 11 * np.cos(phi), 10 + 11 * np.sin(phi), np.full(50, 10.0)), axis=1)
    np.testing.assert_allclose(e_chord_mm(poses, outward, 2 + t), 1.0, atol=ATOL_MM)


def test_axis_deviation_is_zero_on_the_great_circle_and_the_angle_off_it(poses) -> None:
    k0, k1 = poses.tool_axis[3], poses.tool_axis[4]
    omega = np.arccos(k0 @ k1)
    t = np.linspace(0, 1, 11)
    on = (np.sin((1 - t) * omega)[:, None] * k0 + np.sin(t * omega)[:, None] * k1) / np.sin(omega)
    np.testing.assert_allclose(e_axis_dev_deg(poses, on, 3 + t), 0.0, atol=1e-6)
    n = np.cross(k0, k1) / np.linalg.norm(np.cross(k0, k1))
    tilted = np.cos(np.radians(2.0)) * on + np.sin(np.radians(2.0)) * n
    np.testing.assert_allclose(e_axis_dev_deg(poses, tilted, 3 + t), 2.0, atol=1e-6)
    # The linear A, C of tcp leave the great circle between the points, not at them.
    ac = (1 - t[:, None]) * poses.q[3, 3:] + t[:, None] * poses.q[4, 3:]
    tcp_axis = tool_axis_of_ac(ac[:, 0], ac[:, 1])
    deviation = e_axis_dev_deg(poses, tcp_axis, 3 + t)
    np.testing.assert_allclose(deviation[[0, -1]], 0.0, atol=1e-6)
    assert deviation[5] > 0.1


def test_frames_x_along_the_motion_and_normal_to_the_tool_axis(poses) -> None:
    f = poses.frames
    x, z = f[:, :3, 0], f[:, :3, 2]
    np.testing.assert_allclose(np.sum(x * z, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(f[:, :3, :3]), 1.0, atol=1e-12)
    np.testing.assert_allclose(x[1], [1, 0, 0], atol=1e-12)  # the cut's direction, not the rapid's
    # At the end of the half circle the motion is -x: x lies along it, its sign kept from the
    # point before (the frame turns by less than 90° from one point to the next).
    np.testing.assert_allclose(abs(x[3] @ [-1.0, 0, 0]), 1.0, atol=1e-9)
    assert x[3] @ x[2] >= 0.0


def test_frames_keep_their_x_for_a_reorientation_and_their_sign_on_a_reversal() -> None:
    tip = np.array([[0.0, 0, 0], [10, 0, 0], [10, 0, 0], [0, 0, 0], [0, 5, 0]])
    axis = np.array([[0.0, 0, 1], [0, 0, 1], [0, np.sin(0.3), np.cos(0.3)], [0, 0, 1], [0, 0, 1]])
    x = motion_x_axes(tip, axis)
    # Out along +x, a turn of the tool on the spot (x kept), back along -x (the sign kept, so
    # the frame does not turn half a turn), then +y: the corner's bisector, sign kept.
    np.testing.assert_allclose(x[:3], np.tile([1.0, 0, 0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(x[3], [np.sqrt(0.5), -np.sqrt(0.5), 0], atol=1e-12)
    np.testing.assert_allclose(x[4], [0, -1, 0], atol=1e-12)
    frames = tool_frames(tip, axis)
    np.testing.assert_allclose(frames[:, :3, 3], tip, atol=0)
    none = motion_x_axes(np.zeros((3, 3)), np.tile([1.0, 0, 0], (3, 1)))
    np.testing.assert_allclose(none, np.tile([0.0, 1, 0], (3, 1)), atol=1e-12)


def test_the_tip_feed_gives_every_move_its_programmed_time() -> None:
    machine = load_machine()
    text = "M428\nG0 X0 Y0 Z10 A10 C0\nG1 X40 F1000\nG93 G3 X40 Y20 I0 J10 F2\nG94 G1 A20 F600\n"
    poses = program_poses(parse_ngc(text, machine=machine), machine)
    from machine_sim.programs import program_path, programmed_time

    time = programmed_time(poses)
    feed = time.tip_feed_mm_min
    np.testing.assert_allclose(feed[1], 1000.0, rtol=1e-12)
    np.testing.assert_allclose(feed[2], np.pi * 10.0 * 2.0, rtol=1e-12)  # half circle in 1/2 min
    # The reorientation about the tip: its rotary speed, deg/min (the planner reads it so).
    np.testing.assert_allclose(feed[3], 600.0, rtol=1e-12)
    path = program_path(poses, "tcp")
    np.testing.assert_allclose(path.feed_mm_min(np.array([1.5, 2.5])), feed[1:3], rtol=0)
