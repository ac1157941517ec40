"""Tests of the interpolation modes for program moves: axis, tcp, vector, mi of order 2 to 5."""

from __future__ import annotations

import numpy as np
import pytest

import g4
from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import forward_kinematics, inverse_kinematics_path
from machine_sim.machine.model import load_machine
from machine_sim.programs import (
    e_axis_dev_deg,
    e_chord_mm,
    parse_apt,
    parse_ngc,
    program_path,
    program_poses,
)

THROUGH_MM = 1e-9  # the tcp mode's tip through the programmed points and on the chords
THROUGH_RAD = 1e-9
CIRCLE_ATOL = 1e-12  # the vector mode's tool axis off the great circle's plane

TILTING = """\
M428
G0 X-20 Y0 Z40 A0 C0
G1 X20 A30 F1000
"""
MIXED = """\
G0 X0 Y0 Z-300
M428
G0 X-30 Y-20 Z10 A5 C0
G1 Z2 F800
G1 X30 A25 C40 F1500
G1 Y20 A10 C100
G3 X10 Y20 I-10 J0
G1 X-30 Y0 A15 C200
G1 A30 C250
M429
G0 Z-250
"""


@pytest.fixture(scope="module")
def machine():
    return load_machine()


@pytest.fixture(scope="module")
def mixed(machine):
    return program_poses(parse_ngc(MIXED, machine=machine), machine)


def _sigma(n_moves: int, per_move: int = 50) -> np.ndarray:
    return np.linspace(0.0, n_moves, per_move * n_moves + 1)


def _moves(sigma: np.ndarray, n_moves: int) -> tuple[np.ndarray, np.ndarray]:
    j = np.clip(np.floor(sigma).astype(int), 0, n_moves - 1)
    return j, sigma - j


def test_tcp_passes_through_every_point_and_is_straight_between(mixed, machine) -> None:
    path = program_path(mixed, "tcp")
    prog = mixed.program
    sigma = _sigma(prog.n_moves)
    tip, axis, q = path.evaluate_line(0, sigma)
    assert q is not None
    j, t = _moves(sigma, prog.n_moves)
    mode = prog.tcp[1:][j] & (prog.kind[j] == "feed")
    straight = (1 - t[:, None]) * mixed.tip_mm[j] + t[:, None] * mixed.tip_mm[j + 1]
    np.testing.assert_allclose(tip[mode], straight[mode], rtol=0, atol=THROUGH_MM)
    fk_tip, fk_axis = forward_kinematics(machine, q)
    np.testing.assert_allclose(fk_tip, tip, rtol=0, atol=THROUGH_MM)
    np.testing.assert_allclose(fk_axis, axis, rtol=0, atol=THROUGH_RAD)
    at_points = path.evaluate_line(0, np.arange(prog.n_moves + 1.0))
    np.testing.assert_allclose(at_points[0], mixed.tip_mm, rtol=0, atol=THROUGH_MM)
    # A and C are linear in each move.
    ac = (1 - t[:, None]) * mixed.q[j, 3:] + t[:, None] * mixed.q[j + 1, 3:]
    np.testing.assert_allclose(q[mode, 3:], ac[mode], rtol=0, atol=THROUGH_RAD)


def test_vector_keeps_the_tool_axis_on_the_great_circle(mixed) -> None:
    path = program_path(mixed, "vector")
    prog = mixed.program
    sigma = _sigma(prog.n_moves)
    _, axis, q = path.evaluate_line(0, sigma)
    assert q is None
    j, t = _moves(sigma, prog.n_moves)
    mode = prog.tcp[1:][j] & (prog.kind[j] != "rapid")
    k0, k1 = mixed.tool_axis[j], mixed.tool_axis[j + 1]
    n = np.cross(k0, k1)
    turning = mode & (np.linalg.norm(n, axis=1) > 1e-6)
    n_hat = n[turning] / np.linalg.norm(n[turning], axis=1, keepdims=True)
    np.testing.assert_allclose(np.sum(axis[turning] * n_hat, axis=1), 0.0, atol=CIRCLE_ATOL)
    omega = np.arccos(np.clip(np.sum(k0 * k1, axis=1), -1, 1))
    from_start = np.arccos(np.clip(np.sum(axis * k0, axis=1), -1, 1))
    np.testing.assert_allclose(from_start[turning], (omega * t)[turning], atol=1e-7)
    assert np.max(e_axis_dev_deg(mixed, axis[mode], sigma[mode])) < 1e-6


def test_axis_on_a_tilting_move_shows_the_nonlinearity_error_that_the_others_avoid(machine):
    poses = program_poses(parse_ngc(TILTING, machine=machine), machine)
    sigma = np.linspace(1.0, 2.0, 201)  # the tilting G1
    chord = {}
    for mode in ("axis", "tcp", "vector", "mi"):
        tip = program_path(poses, mode).evaluate_line(0, sigma)[0]
        chord[mode] = float(np.max(e_chord_mm(poses, tip, sigma)))
    assert chord["axis"] > 1.0, chord
    for mode in ("tcp", "vector", "mi"):
        assert chord[mode] < THROUGH_MM, chord


def test_mi_is_the_slerp_of_the_two_poses(mixed) -> None:
    path = program_path(mixed, "mi")
    prog = mixed.program
    sigma = _sigma(prog.n_moves, 20)
    tip, axis, q = path.evaluate_line(0, sigma)
    assert q is None and path.label == "linear MI"
    j, t = _moves(sigma, prog.n_moves)
    mode = prog.tcp[1:][j] & (prog.kind[j] == "feed")
    s = g4.from_matrix(mixed.frames)
    expected = g4.slerp(s[j[mode]], s[j[mode] + 1], t[mode]).as_matrix()
    np.testing.assert_allclose(tip[mode], expected[:, :3, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis[mode], expected[:, :3, 2], rtol=0, atol=1e-12)
    # A slerp is one screw at a constant rate: the first half's motion equals the second's.
    moves = np.flatnonzero(prog.tcp[1:] & (prog.kind == "feed"))
    f0, f1 = mixed.frames[moves], mixed.frames[moves + 1]
    half = g4.slerp(s[moves], s[moves + 1], 0.5).as_matrix()
    np.testing.assert_allclose(
        np.linalg.inv(f0) @ half, np.linalg.inv(half) @ f1, rtol=0, atol=1e-9
    )


@pytest.mark.parametrize("order", [3, 4, 5])
def test_mi_of_higher_order_passes_through_every_pose(mixed, order) -> None:
    path = program_path(mixed, "mi", order=order)
    prog = mixed.program
    at = np.arange(prog.n_moves + 1.0)
    tip, axis, _ = path.evaluate_line(0, at)
    np.testing.assert_allclose(tip, mixed.tip_mm, rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis, mixed.tool_axis, rtol=0, atol=1e-9)
    assert path.mi is not None and path.mi.residual_mm < 1e-9
    # Continuous: no step between samples far above the straight moves' (tcp's) steps.
    sigma = _sigma(prog.n_moves, 200)
    step = np.linalg.norm(np.diff(path.evaluate_line(0, sigma)[0], axis=0), axis=1)
    straight = np.linalg.norm(
        np.diff(program_path(mixed, "tcp").evaluate_line(0, sigma)[0], axis=0), axis=1
    )
    assert np.max(step) < 5.0 * np.max(straight)


@pytest.mark.parametrize(
    ("mode", "order"), [("axis", 2), ("tcp", 2), ("vector", 2), ("mi", 2), ("mi", 4)]
)
def test_rapids_and_tcp_off_moves_are_straight_in_joint_space(mixed, machine, mode, order) -> None:
    path = program_path(mixed, mode, order=order)
    prog = mixed.program
    sigma = _sigma(prog.n_moves)
    tip, axis, q = path.evaluate_line(0, sigma)
    j, t = _moves(sigma, prog.n_moves)
    joint = (prog.kind[j] == "rapid") | ~prog.tcp[1:][j]
    q_line = (1 - t[:, None]) * mixed.q[j] + t[:, None] * mixed.q[j + 1]
    fk_tip, fk_axis = forward_kinematics(machine, q_line[joint])
    np.testing.assert_allclose(tip[joint], fk_tip, rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis[joint], fk_axis, rtol=0, atol=1e-12)
    if q is not None:
        np.testing.assert_allclose(q[joint], q_line[joint], rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode", ["axis", "tcp", "vector", "mi"])
def test_arcs_follow_the_circle_in_every_mode(mixed, mode) -> None:
    prog = mixed.program
    move = int(np.flatnonzero(prog.is_arc)[0])
    sigma = move + np.linspace(0, 1, 51)
    tip = program_path(mixed, mode).evaluate_line(0, sigma)[0]
    np.testing.assert_allclose(
        np.linalg.norm(tip - prog.arc_center_mm[move], axis=1), 10.0, atol=1e-9
    )
    assert np.max(e_chord_mm(mixed, tip, sigma)) < 1e-9


def _turning_ngc(turns: float, step_deg: float = 45.0) -> str:
    lines = ["M428", "G0 X20 Y0 Z5 A30 C0", "G1 Z0 F1000"]
    for c in np.arange(step_deg, 360.0 * turns + 1e-9, step_deg):
        phi = np.radians(90.0 - c)  # the tool leans away from the centre: C = 90° - φ
        lines.append(f"G1 X{20 * np.cos(phi):.6f} Y{20 * np.sin(phi):.6f} C{c:.6f}")
    return "\n".join(lines) + "\n"


def _turning_apt(turns: float, step_deg: float = 45.0) -> str:
    lines = ["MULTAX/ON", "FEDRAT/1000"]
    a = np.radians(30.0)
    for c in np.r_[0.0, np.arange(step_deg, 360.0 * turns + 1e-9, step_deg)]:
        phi, cr = np.radians(90.0 - c), np.radians(c)
        k = (np.sin(a) * np.sin(cr), np.sin(a) * np.cos(cr), np.cos(a))
        lines.append(
            f"GOTO/{20 * np.cos(phi):.6f},{20 * np.sin(phi):.6f},0,{k[0]:.9f},{k[1]:.9f},{k[2]:.9f}"
        )
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("source", ["ngc", "apt"])
@pytest.mark.parametrize("mode", ["axis", "tcp"])
def test_c_turning_one_and_a_half_turns_runs_without_a_jump(machine, source, mode) -> None:
    program = parse_ngc(_turning_ngc(1.5)) if source == "ngc" else parse_apt(_turning_apt(1.5))
    poses = program_poses(program, machine)
    path = program_path(poses, mode)
    sigma = _sigma(program.n_moves, 100)
    q = path.evaluate_line(0, sigma)[2]
    assert q is not None
    step = np.diff(q[:, 4])
    assert np.max(np.abs(step)) < np.radians(45.0) / 100 * 1.01
    assert np.all(step * np.sign(step.sum()) >= -1e-12)  # C turns one way only
    np.testing.assert_allclose(abs(q[-1, 4] - q[0, 4]), 3 * np.pi, atol=1e-6)


@pytest.mark.parametrize("mode", ["vector", "mi"])
def test_c_turning_one_and_a_half_turns_through_the_pipeline_ik(machine, mode) -> None:
    poses = program_poses(parse_apt(_turning_apt(1.5)), machine)
    sigma = _sigma(poses.n_moves, 100)
    tip, axis, q = program_path(poses, mode).evaluate_line(0, sigma)
    assert q is None
    q = inverse_kinematics_path(machine, tip, axis, path_parameter=sigma)
    assert np.max(np.abs(np.diff(q[:, 4]))) < np.radians(1.0)
    np.testing.assert_allclose(abs(q[-1, 4] - q[0, 4]), 3 * np.pi, atol=1e-6)


def test_path_is_one_pass_with_a_piece_per_move(mixed) -> None:
    path = program_path(mixed, "tcp")
    assert path.lines.n == mixed.n_moves and len(path.lines.along) == 1
    assert path.label == "tcp (tip straight, A C linear)"
    tip = path.evaluate_line(0, np.array([float(mixed.n_moves)]))[0]
    np.testing.assert_allclose(tip[0], mixed.tip_mm[-1], atol=1e-9)
    labels = {m: program_path(mixed, m).label for m in ("axis", "vector")}
    assert labels == {
        "axis": "axis (joint space)",
        "vector": "vector (tool axis on the great circle)",
    }
    assert program_path(mixed, "mi", order=3).label == "quadratic MI"


def test_bad_modes_and_orders_are_named(mixed, machine) -> None:
    with pytest.raises(
        ScenarioError, match=r"mode = 'spline': expected one of axis, tcp, vector, mi"
    ):
        program_path(mixed, "spline")
    with pytest.raises(ScenarioError, match=r"order = 3 for mode 'tcp': expected one of \(2,\)"):
        program_path(mixed, "tcp", order=3)
    with pytest.raises(ScenarioError, match=r"a Program needs a machine"):
        program_path(mixed.program, "tcp")
    with pytest.raises(ScenarioError, match=r"the program has no moves"):
        program_path(parse_apt("GOTO/0,0,0\n"), "tcp", machine)


def test_seeded_random_programs_keep_the_invariants(machine) -> None:
    rng = np.random.default_rng(20261216)
    for _ in range(5):
        n = 12
        tips = rng.uniform([-40, -40, 0], [40, 40, 20], size=(n, 3))
        a = rng.uniform(5, 40, size=n)
        c = np.cumsum(rng.uniform(-60, 60, size=n))
        text = "M428\n" + "".join(
            f"G1 X{x:.4f} Y{y:.4f} Z{z:.4f} A{ai:.4f} C{ci:.4f} F1000\n"
            for (x, y, z), ai, ci in zip(tips, a, c, strict=True)
        )
        poses = program_poses(parse_ngc(text, machine=machine), machine)
        sigma = _sigma(poses.n_moves, 40)
        for mode, order in (("axis", 2), ("tcp", 2), ("vector", 2), ("mi", 2), ("mi", 3)):
            tip, axis, q = program_path(poses, mode, order=order).evaluate_line(0, sigma)
            assert np.all(np.isfinite(tip)) and np.all(np.isfinite(axis))
            np.testing.assert_allclose(np.linalg.norm(axis, axis=1), 1.0, atol=1e-12)
            through = program_path(poses, mode, order=order).evaluate_line(
                0, np.arange(poses.n_moves + 1.0)
            )[0]
            np.testing.assert_allclose(through[1:], poses.tip_mm[1:], atol=1e-9)
            if q is not None:
                assert np.max(np.abs(np.diff(q[:, 3:], axis=0))) < np.radians(5.0)


def test_cutting_samples_exclude_rapids_and_tcp_off_moves(mixed) -> None:
    path = program_path(mixed, "tcp")
    prog = mixed.program
    sigma = np.arange(prog.n_moves) + 0.5
    assert path.cutting(sigma).tolist() == [
        k != "rapid" and bool(on) for k, on in zip(prog.kind, prog.tcp[1:], strict=True)
    ]
    assert path.move_index(np.array([0.0, 2.5, float(prog.n_moves)])).tolist() == [
        0,
        2,
        prog.n_moves - 1,
    ]
