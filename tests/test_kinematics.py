"""Tests of machine_sim.kinematics: FK against MuJoCo, round trips, continuity, limits, signs."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from machine_sim.errors import MachineSimError, UnreachablePoseError
from machine_sim.kinematics import (
    check_travel,
    forward_kinematics,
    forward_kinematics_matrix,
    inverse_kinematics,
    inverse_kinematics_path,
    travel_violations,
)
from machine_sim.machine import load_machine

MODEL_DIR = Path(__file__).resolve().parents[1] / "models"
POSITION_ATOL_MM = 1e-9
ANGLE_ATOL_RAD = 1e-9


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def _random_q(machine, rng, n, *, c_turns=3.0, a_min=0.0):
    """Seeded axis values inside travel; C over several turns; |A| >= a_min."""
    low = np.array(machine.travel_min)
    high = np.array(machine.travel_max)
    low[4], high[4] = -2 * np.pi * c_turns, 2 * np.pi * c_turns
    q = rng.uniform(low, high, size=(n, 5))
    tilt = rng.uniform(a_min, high[3], size=n)
    q[:, 3] = np.where(q[:, 3] < 0, -tilt, tilt)
    return q


def _mujoco_tool_in_workpiece(machine, q):
    """Tool frame in the workpiece frame (4x4, mm) from MuJoCo's site poses after mj_kinematics."""
    data = mujoco.MjData(machine.model)
    result = np.zeros((len(q), 4, 4))
    for i, q_i in enumerate(q):
        data.qpos[list(machine.qpos_adr)] = machine.q_to_si(q_i)
        mujoco.mj_kinematics(machine.model, data)
        r_work = data.site_xmat[machine.workpiece_site_id].reshape(3, 3)
        r_tool = data.site_xmat[machine.tool_site_id].reshape(3, 3)
        offset_m = data.site_xpos[machine.tool_site_id] - data.site_xpos[machine.workpiece_site_id]
        result[i, :3, :3] = r_work.T @ r_tool
        result[i, :3, 3] = r_work.T @ offset_m * 1e3
        result[i, 3, 3] = 1.0
    return result


def _angle_between(u, v):
    """Angle (rad) between unit vectors, accurate for tiny angles."""
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


def _assert_poses_close(tip, axis, tip_expected, axis_expected):
    np.testing.assert_allclose(tip, tip_expected, rtol=0, atol=POSITION_ATOL_MM)
    np.testing.assert_allclose(
        _angle_between(axis, axis_expected), 0.0, rtol=0, atol=ANGLE_ATOL_RAD
    )


def _reachable_poses(rng, n, max_tilt_rad=1.75):
    """Tool tips within 40 mm of the work offset, tool axes tilted up to max_tilt_rad (~100 deg)."""
    tip = rng.uniform(-40.0, 40.0, size=(n, 3))
    tilt = np.arccos(rng.uniform(np.cos(max_tilt_rad), 1.0, size=n))
    azimuth = rng.uniform(-np.pi, np.pi, size=n)
    axis = np.stack(
        (np.sin(tilt) * np.sin(azimuth), np.sin(tilt) * np.cos(azimuth), np.cos(tilt)), -1
    )
    return tip, axis


# --- forward kinematics against MuJoCo ------------------------------------------------------


def test_fk_matches_mujoco_sites(machine):
    q = _random_q(machine, np.random.default_rng(11), 300)
    expected = _mujoco_tool_in_workpiece(machine, q)
    tip, axis = forward_kinematics(machine, q)
    _assert_poses_close(tip, axis, expected[:, :3, 3], expected[:, :3, 2])
    matrix = forward_kinematics_matrix(machine, q)
    np.testing.assert_allclose(matrix, expected, rtol=0, atol=POSITION_ATOL_MM)


def test_fk_matches_mujoco_with_other_offsets(tmp_path):
    """Offsets come from the model: move the C axis off the A axis, the work offset and the tool."""
    xml = (MODEL_DIR / "trunnion_ac.xml").read_text()
    for old, new in (
        (
            '<body name="c_table" pos="0 0 -0.085">',
            '<body name="c_table" pos="0.004 0.0031 -0.07">',
        ),
        (
            '<site name="workpiece" pos="0.025 -0.015 0.08"',
            '<site name="workpiece" pos="-0.05 0.07 0.1"',
        ),
        ('<site name="tool_tip" pos="0 0 -0.38"', '<site name="tool_tip" pos="0 0 -0.41"'),
        ('<body name="a_cradle" pos="0 0 1.0">', '<body name="a_cradle" pos="0.01 -0.02 1.03">'),
    ):
        if xml.count(old) != 1:
            raise ValueError(f"model text changed: {old!r} not found once")
        xml = xml.replace(old, new)
    path = tmp_path / "moved.xml"
    path.write_text(xml)
    moved = load_machine(path, limits_path=MODEL_DIR / "trunnion_ac.toml")
    q = _random_q(moved, np.random.default_rng(12), 200)
    expected = _mujoco_tool_in_workpiece(moved, q)
    tip, axis = forward_kinematics(moved, q)
    _assert_poses_close(tip, axis, expected[:, :3, 3], expected[:, :3, 2])


def test_fk_pinned_home_pose(machine):
    """At q = 0 the tool tip sits 425 mm above the work offset, which is at (25, -15) mm."""
    tip, axis = forward_kinematics(machine, np.zeros(5))
    np.testing.assert_allclose(tip, [-25.0, 15.0, 425.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], rtol=0, atol=1e-15)


# --- round trips ----------------------------------------------------------------------------


@pytest.mark.parametrize("branch", [1, -1])
def test_ik_of_fk_recovers_axis_values(machine, branch):
    rng = np.random.default_rng(21 + branch)
    q = _random_q(machine, rng, 500, a_min=1e-3)
    q[:, 3] = branch * np.abs(q[:, 3])
    tip, axis = forward_kinematics(machine, q)
    q_back = inverse_kinematics(machine, tip, axis, branch=branch, c_near_rad=q[:, 4])
    np.testing.assert_allclose(q_back[:, :3], q[:, :3], rtol=0, atol=POSITION_ATOL_MM)
    np.testing.assert_allclose(q_back[:, 3:], q[:, 3:], rtol=0, atol=ANGLE_ATOL_RAD)


@pytest.mark.parametrize("branch", [1, -1])
def test_fk_of_ik_recovers_pose(machine, branch):
    tip, axis = _reachable_poses(np.random.default_rng(31 + branch), 1000)
    q = inverse_kinematics(machine, tip, axis, branch=branch)
    assert np.all(np.sign(q[:, 3]) == branch)
    assert np.all(np.abs(q[:, 4]) <= np.pi + 1e-12)
    tip_back, axis_back = forward_kinematics(machine, q)
    _assert_poses_close(tip_back, axis_back, tip, axis)


def test_both_branches_reach_the_same_pose(machine):
    tip, axis = _reachable_poses(np.random.default_rng(41), 200)
    q_plus = inverse_kinematics(machine, tip, axis, branch=1)
    q_minus = inverse_kinematics(machine, tip, axis, branch=-1)
    np.testing.assert_allclose(q_minus[:, 3], -q_plus[:, 3], rtol=0, atol=ANGLE_ATOL_RAD)
    c_difference = np.mod(q_minus[:, 4] - q_plus[:, 4], 2 * np.pi)
    np.testing.assert_allclose(c_difference, np.pi, rtol=0, atol=ANGLE_ATOL_RAD)
    _assert_poses_close(*forward_kinematics(machine, q_minus), *forward_kinematics(machine, q_plus))


def test_matrix_input_ignores_tool_spin(machine):
    rng = np.random.default_rng(51)
    q = _random_q(machine, rng, 100, a_min=1e-3)
    q[:, 3] = np.abs(q[:, 3])
    frames = forward_kinematics_matrix(machine, q)
    spin = rng.uniform(-np.pi, np.pi, size=100)
    about_z = np.zeros((100, 4, 4))
    about_z[:, 0, 0] = about_z[:, 1, 1] = np.cos(spin)
    about_z[:, 0, 1], about_z[:, 1, 0] = -np.sin(spin), np.sin(spin)
    about_z[:, 2, 2] = about_z[:, 3, 3] = 1.0
    spun = frames @ about_z
    q_from_spun = inverse_kinematics(machine, spun, c_near_rad=q[:, 4])
    np.testing.assert_allclose(q_from_spun, q, rtol=0, atol=POSITION_ATOL_MM)
    q_from_vectors = inverse_kinematics(
        machine, frames[:, :3, 3], frames[:, :3, 2], c_near_rad=q[:, 4]
    )
    np.testing.assert_allclose(q_from_spun, q_from_vectors, rtol=0, atol=1e-12)


def test_exact_pole_holds_c_near(machine):
    tip = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    q = inverse_kinematics(machine, tip, [0.0, 0.0, 1.0], c_near_rad=[0.7, -5.0])
    np.testing.assert_allclose(q[:, 3:], [[0.0, 0.7], [0.0, -5.0]], rtol=0, atol=1e-15)
    _assert_poses_close(*forward_kinematics(machine, q), tip, np.array([0.0, 0.0, 1.0]))


# --- paths: continuity through the pole and around C ----------------------------------------


def _sweep_past_pole(miss_rad, n=4001, tilt_rad=0.1):
    """Tool axis on a great circle from +tilt to -tilt about X, passing miss_rad from the pole."""
    t = np.linspace(tilt_rad, -tilt_rad, n)
    axis = np.stack(
        (np.full(n, np.sin(miss_rad)), np.cos(miss_rad) * np.sin(t), np.cos(miss_rad) * np.cos(t)),
        -1,
    )
    tip = np.stack((np.linspace(-20.0, 20.0, n), np.zeros(n), np.full(n, 5.0)), -1)
    return tip, axis


@pytest.mark.parametrize("miss_over_half_angle", [0.0, 0.3, 0.71, 0.99, 1.5, 4.0])
def test_path_past_the_pole_is_continuous_with_bounded_c_rate(machine, miss_over_half_angle):
    half_angle = machine.pole_half_angle_rad
    tip, axis = _sweep_past_pole(miss_over_half_angle * half_angle)
    q = inverse_kinematics_path(machine, tip, axis)
    turned = _angle_between(axis[1:], axis[:-1])  # tool-axis angle per sample
    # C turns at most pi / (2 sqrt 2) / sin(half-angle) times the tool axis (module docstring).
    c_gain = np.pi / (2 * np.sqrt(2)) / np.sin(half_angle)
    assert np.all(np.abs(np.diff(q[:, 4])) <= c_gain * turned + 1e-12)
    assert np.all(np.abs(np.diff(q[:, 3])) <= 2.0 * turned + 1e-12)
    tip_back, axis_back = forward_kinematics(machine, q)
    np.testing.assert_allclose(tip_back, tip, rtol=0, atol=POSITION_ATOL_MM)
    deviation = _angle_between(axis_back, axis)
    assert np.all(deviation <= half_angle + 1e-12)
    outside = np.arccos(axis[:, 2]) >= half_angle
    np.testing.assert_allclose(deviation[outside], 0.0, rtol=0, atol=ANGLE_ATOL_RAD)


def test_path_through_the_pole_switches_branch_instead_of_flipping_c(machine):
    tip, axis = _sweep_past_pole(0.0)
    q = inverse_kinematics_path(machine, tip, axis)
    np.testing.assert_allclose(q[:, 4], 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[[0, -1], 3], [0.1, -0.1], rtol=0, atol=1e-12)


@pytest.mark.parametrize(("direction", "branch", "c_start"), [(1, None, 0.0), (-1, -1, 10.0)])
def test_path_circling_c_unwinds_over_several_turns(machine, direction, branch, c_start):
    n, turns, tilt = 6000, 3, 0.4
    azimuth = direction * np.linspace(0.0, 2 * np.pi * turns, n)
    axis = np.stack(
        (np.sin(tilt) * np.sin(azimuth), np.sin(tilt) * np.cos(azimuth), np.full(n, np.cos(tilt))),
        -1,
    )
    tip = np.stack((30 * np.cos(azimuth), 30 * np.sin(azimuth), np.zeros(n)), -1)
    q = inverse_kinematics_path(machine, tip, axis, branch=branch, c_start_rad=c_start)
    step = 2 * np.pi * turns / (n - 1)
    np.testing.assert_allclose(np.abs(np.diff(q[:, 4])), step, rtol=0, atol=1e-9)
    np.testing.assert_allclose(q[-1, 4] - q[0, 4], direction * 2 * np.pi * turns, rtol=0, atol=1e-9)
    assert abs(q[0, 4] - c_start) <= np.pi
    np.testing.assert_allclose(q[:, 3], (branch or 1) * tilt, rtol=0, atol=1e-12)
    _assert_poses_close(*forward_kinematics(machine, q), tip, axis)


def test_path_starting_in_the_pole_holds_c_until_it_leaves(machine):
    n = 1000
    t = np.linspace(0.0, 0.2, n)
    axis = np.stack((np.sin(t) * np.sin(1.0), np.sin(t) * np.cos(1.0), np.cos(t)), -1)
    q = inverse_kinematics_path(machine, np.zeros((n, 3)), axis)
    np.testing.assert_allclose(q[:, 4], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[:, 3], t, rtol=0, atol=1e-12)


def test_path_entirely_in_the_pole_holds_c_start(machine):
    axis = np.tile([0.0, 0.0, 1.0], (50, 1))
    q = inverse_kinematics_path(machine, np.zeros((50, 3)), axis, c_start_rad=2.5)
    np.testing.assert_allclose(q[:, 3:], np.tile([0.0, 2.5], (50, 1)), rtol=0, atol=1e-15)


def test_batched_paths_equal_single_paths(machine):
    rng = np.random.default_rng(61)
    tip_a, axis_a = _sweep_past_pole(0.2 * machine.pole_half_angle_rad, n=500)
    tip_b, axis_b = _reachable_poses(rng, 500, max_tilt_rad=0.05)
    batched = inverse_kinematics_path(
        machine, np.stack((tip_a, tip_b)), np.stack((axis_a, axis_b)), c_start_rad=0.3
    )
    for path, tip, axis in ((0, tip_a, axis_a), (1, tip_b, axis_b)):
        single = inverse_kinematics_path(machine, tip, axis, c_start_rad=0.3)
        np.testing.assert_allclose(batched[path], single, rtol=0, atol=1e-12)


def test_path_accepts_matrices(machine):
    q = _random_q(machine, np.random.default_rng(71), 1, a_min=0.2)
    q = q + np.linspace(0.0, 0.01, 100)[:, None]
    q[:, 3] = np.abs(q[:, 3])
    q_back = inverse_kinematics_path(
        machine, forward_kinematics_matrix(machine, q), c_start_rad=q[0, 4]
    )
    np.testing.assert_allclose(q_back, q, rtol=0, atol=POSITION_ATOL_MM)


# --- travel limits and bad input ------------------------------------------------------------


def _tilted(angle_rad):
    return np.array([0.0, np.sin(angle_rad), np.cos(angle_rad)])


def test_unreachable_tilt_names_pose_axis_value_and_limit(machine):
    axis = np.stack([_tilted(np.radians(a)) for a in (0.0, 30.0, 60.0, 130.0, 140.0)])
    with pytest.raises(
        UnreachablePoseError,
        match=r"pose 3: axis A = \+2\.268928 rad \(\+130\.000 deg\) is above its travel limit "
        r"\+2\.094395 rad \(\+120\.000 deg\)",
    ):
        inverse_kinematics(machine, np.zeros(3), axis)
    with pytest.raises(UnreachablePoseError, match=r"pose 3: axis A = -2\.268928 rad .* below"):
        inverse_kinematics_path(machine, np.zeros(3), axis, branch=-1)


def test_unreachable_position_names_the_linear_axis(machine):
    tip = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 500.0]])
    with pytest.raises(
        UnreachablePoseError, match=r"pose 1: axis Z = \+75\.000000 mm is above .* \+0\.000000 mm"
    ):
        inverse_kinematics(machine, tip, [0.0, 0.0, 1.0])


def test_all_violations_are_reported_at_once(machine):
    tip = np.array([[0.0, 0.0, 500.0], [0.0, 0.0, 0.0], [400.0, 0.0, 0.0]])
    axis = np.stack((_tilted(0.0), _tilted(np.radians(125.0)), _tilted(0.0)))
    with pytest.raises(UnreachablePoseError, match=r"^3 axis values outside travel") as caught:
        inverse_kinematics(machine, tip, axis, all_violations=True)
    message = str(caught.value)
    for fragment in ("pose 0: axis Z", "pose 1: axis A", "pose 2: axis X"):
        assert fragment in message
    violations = caught.value.violations
    assert [(v.index, v.axis) for v in violations] == [((0,), "Z"), ((1,), "A"), ((2,), "X")]
    np.testing.assert_allclose(violations[1].limit, np.radians(120.0), rtol=0, atol=1e-12)
    q = inverse_kinematics(machine, tip, axis, check_limits=False)
    assert travel_violations(machine, q) == violations


def test_check_travel_accepts_values_at_the_limit(machine):
    q = np.array([machine.travel_max[0], 0.0, machine.travel_min[2], machine.travel_max[3], 1e6])
    check_travel(machine, q)


def test_nan_input_raises(machine):
    axis = np.tile([0.0, 0.0, 1.0], (4, 1))
    tip = np.zeros((4, 3))
    tip[2, 1] = np.nan
    with pytest.raises(MachineSimError, match=r"tool_in_workpiece: pose 2 contains NaN or inf"):
        inverse_kinematics(machine, tip, axis)
    with pytest.raises(MachineSimError, match=r"tool_axis: pose 2 contains NaN or inf"):
        inverse_kinematics_path(machine, np.zeros((4, 3)), np.where(np.isnan(tip), np.nan, axis))
    with pytest.raises(MachineSimError, match=r"q: pose 0 contains NaN or inf"):
        forward_kinematics(machine, [[0.0, 0.0, 0.0, np.nan, 0.0]])


def test_bad_shapes_and_values_raise(machine):
    with pytest.raises(
        MachineSimError, match=r"tool_axis: pose 0: length 2; expected a unit vector"
    ):
        inverse_kinematics(machine, np.zeros((1, 3)), [[0.0, 0.0, 2.0]])
    with pytest.raises(MachineSimError, match=r"expected \(\.\.\., 4, 4\) homogeneous matrices"):
        inverse_kinematics(machine, np.zeros((5, 3)))
    bad = np.tile(np.eye(4), (2, 1, 1))
    bad[1, 3, 0] = 1.0
    with pytest.raises(MachineSimError, match=r"pose 1: bottom row .* expected \[0, 0, 0, 1\]"):
        inverse_kinematics(machine, bad)
    with pytest.raises(MachineSimError, match=r"branch = 0: expected 1 or -1"):
        inverse_kinematics(machine, np.zeros(3), [0.0, 0.0, 1.0], branch=0)
    with pytest.raises(MachineSimError, match=r"q: shape \(4,\); expected \(\.\.\., 5\)"):
        forward_kinematics(machine, np.zeros(4))


# --- sign conventions -----------------------------------------------------------------------


def _table_point_in_machine(machine, q, point_on_table_m):
    """Where a point fixed to the C table (in c_table body coordinates, m) is in the machine."""
    data = mujoco.MjData(machine.model)
    data.qpos[list(machine.qpos_adr)] = machine.q_to_si(q)
    mujoco.mj_kinematics(machine.model, data)
    body = machine.model.body("c_table").id
    return data.xpos[body] + data.xmat[body].reshape(3, 3) @ point_on_table_m


def test_positive_a_raises_the_plus_y_side_of_the_table(machine):
    """+A is right-handed about +X: a table point at +Y of the A axis moves up (+Z)."""
    point = np.array([0.0, 0.1, 0.0])
    before = _table_point_in_machine(machine, np.zeros(5), point)
    after = _table_point_in_machine(machine, [0, 0, 0, np.radians(10.0), 0], point)
    assert after[2] - before[2] > 0.01
    np.testing.assert_allclose(after[0], before[0], rtol=0, atol=1e-15)
    # Seen from the workpiece the tool then leans towards +Y.
    _, axis = forward_kinematics(machine, [0, 0, 0, np.radians(10.0), 0])
    np.testing.assert_allclose(
        axis, [0.0, np.sin(np.radians(10.0)), np.cos(np.radians(10.0))], rtol=0, atol=1e-15
    )


def test_positive_c_turns_the_table_counter_clockwise_from_above(machine):
    """+C is right-handed about the table normal: a table point on +X moves towards +Y."""
    point = np.array([0.1, 0.0, 0.0])
    before = _table_point_in_machine(machine, np.zeros(5), point)
    after = _table_point_in_machine(machine, [0, 0, 0, 0, np.radians(10.0)], point)
    assert after[1] - before[1] > 0.01
    np.testing.assert_allclose(after[2], before[2], rtol=0, atol=1e-15)


def test_positive_linear_axes_move_the_tool_along_the_workpiece_axes(machine):
    home, _ = forward_kinematics(machine, np.zeros(5))
    moved, _ = forward_kinematics(machine, np.eye(5)[:3] * 10.0)
    np.testing.assert_allclose(moved - home, np.eye(3) * 10.0, rtol=0, atol=1e-12)
