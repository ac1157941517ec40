"""Tests of machine_sim.machine.kinematics: FK against MuJoCo, round trips, continuity, signs."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from machine_sim.errors import MachineSimError, UnreachablePoseError
from machine_sim.machine.kinematics import (
    check_travel,
    forward_kinematics,
    forward_kinematics_matrix,
    inverse_kinematics,
    inverse_kinematics_path,
    travel_violations,
)
from machine_sim.machine.model import load_machine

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
    q_back = inverse_kinematics(machine, tip, axis, branch=branch, pole_near_rad=q[:, 4])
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
    q_from_spun = inverse_kinematics(machine, spun, pole_near_rad=q[:, 4])
    np.testing.assert_allclose(q_from_spun, q, rtol=0, atol=POSITION_ATOL_MM)
    q_from_vectors = inverse_kinematics(
        machine, frames[:, :3, 3], frames[:, :3, 2], pole_near_rad=q[:, 4]
    )
    np.testing.assert_allclose(q_from_spun, q_from_vectors, rtol=0, atol=1e-12)


def test_exact_pole_holds_c_near(machine):
    tip = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    q = inverse_kinematics(machine, tip, [0.0, 0.0, 1.0], pole_near_rad=[0.7, -5.0])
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


# Great-circle C-rate gain of the pole blend (module docstring): C turns at most
# POLE_C_GAIN / sin(half-angle) times as fast as the tool axis, A at most 1 + POLE_C_GAIN times.
POLE_C_GAIN = 2.05


@pytest.mark.parametrize("miss_over_half_angle", [0.0, 0.3, 0.583, 0.71, 0.99, 1.5, 4.0])
def test_path_past_the_pole_is_continuous_with_bounded_c_rate(machine, miss_over_half_angle):
    half_angle = machine.pole_half_angle_rad
    tip, axis = _sweep_past_pole(miss_over_half_angle * half_angle)
    q = inverse_kinematics_path(machine, tip, axis)
    turned = _angle_between(axis[1:], axis[:-1])  # tool-axis angle per sample
    c_gain = POLE_C_GAIN / np.sin(half_angle)
    assert np.all(np.abs(np.diff(q[:, 4])) <= c_gain * turned + 1e-12)
    assert np.all(np.abs(np.diff(q[:, 3])) <= (1.0 + POLE_C_GAIN) * turned + 1e-12)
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
    q = inverse_kinematics_path(machine, tip, axis, branch=branch, pole_start_rad=c_start)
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
    q = inverse_kinematics_path(machine, np.zeros((50, 3)), axis, pole_start_rad=2.5)
    np.testing.assert_allclose(q[:, 3:], np.tile([0.0, 2.5], (50, 1)), rtol=0, atol=1e-15)


def test_batched_paths_equal_single_paths(machine):
    rng = np.random.default_rng(61)
    tip_a, axis_a = _sweep_past_pole(0.2 * machine.pole_half_angle_rad, n=500)
    tip_b, axis_b = _reachable_poses(rng, 500, max_tilt_rad=0.05)
    batched = inverse_kinematics_path(
        machine, np.stack((tip_a, tip_b)), np.stack((axis_a, axis_b)), pole_start_rad=0.3
    )
    for path, tip, axis in ((0, tip_a, axis_a), (1, tip_b, axis_b)):
        single = inverse_kinematics_path(machine, tip, axis, pole_start_rad=0.3)
        np.testing.assert_allclose(batched[path], single, rtol=0, atol=1e-12)


def test_path_accepts_matrices(machine):
    q = _random_q(machine, np.random.default_rng(71), 1, a_min=0.2)
    q = q + np.linspace(0.0, 0.01, 100)[:, None]
    q[:, 3] = np.abs(q[:, 3])
    q_back = inverse_kinematics_path(
        machine, forward_kinematics_matrix(machine, q), pole_start_rad=q[0, 4]
    )
    np.testing.assert_allclose(q_back, q, rtol=0, atol=POSITION_ATOL_MM)


# --- the pole blend in the path parameter ---------------------------------------------------


def _sweep_in_sigma(machine, miss_over_half_angle, n):
    """`_sweep_past_pole` with its path parameter sigma in [0, 1] (uniform in the tool axis)."""
    tip, axis = _sweep_past_pole(miss_over_half_angle * machine.pole_half_angle_rad, n=n)
    return tip, axis, np.linspace(0.0, 1.0, n)


def _curve_near_pole(machine, n, seed=83):
    """A curved tool-axis path grazing the cone (not a great circle), seeded, sigma in [0, 1]."""
    rng = np.random.default_rng(seed)
    h = machine.pole_half_angle_rad
    sigma = np.linspace(0.0, 1.0, n)
    bend, lean, phase = rng.uniform(0.6, 1.0), rng.uniform(0.3, 0.5), rng.uniform(-np.pi, np.pi)
    kx = h * (lean + bend * (sigma - 0.5) ** 2)
    ky = 0.02 * (0.5 - sigma)
    k = np.stack((kx, ky, np.sqrt(1.0 - kx**2 - ky**2)), -1)
    axis = np.stack(  # the curve turned about z by a random phase
        (
            np.cos(phase) * k[:, 0] - np.sin(phase) * k[:, 1],
            np.sin(phase) * k[:, 0] + np.cos(phase) * k[:, 1],
            k[:, 2],
        ),
        -1,
    )
    tip = np.stack((np.linspace(-20.0, 20.0, n), 3.0 * np.sin(3.0 * sigma), np.full(n, 5.0)), -1)
    return tip, axis, sigma


def _assert_tip_exact_and_axis_in_cone(machine, q, tip, axis):
    tip_back, axis_back = forward_kinematics(machine, q)
    np.testing.assert_allclose(tip_back, tip, rtol=0, atol=POSITION_ATOL_MM)
    assert np.all(_angle_between(axis_back, axis) <= machine.pole_half_angle_rad + 1e-12)


@pytest.mark.parametrize(
    ("path", "coarse_error", "fine_error"),
    # Errors pinned (x 1.5) at 2001 and 8001 samples, 151 and 605 in the cone for the sweep.
    [("sweep", 4.6e-5, 3.8e-6), ("curve", 8.0e-7, 5.0e-8)],
)
def test_pole_blend_is_independent_of_the_sampling(machine, path, coarse_error, fine_error):
    """Coarse and dense samplings with the same sigma give the same C(sigma).

    Outside the cone C is solved exactly (agreement to the reference spline's error). Inside,
    the cone's entry and exit are located to rounding, but C's states there come from a second-order
    one-sided stencil: the difference is O(dsigma^2) of the coarser sampling, so the test pins
    the errors at two samplings and checks that they fall by >= 8 when dsigma falls by 4.
    The dense solve (32000 samples, not a superset) is read at the coarse sigma by a cubic
    spline, whose own error (~dsigma^4 C'''') is far below these. It is not denser because the
    stencil's second derivative amplifies rounding of C as eps / dsigma^2: with the general
    chain solver (C from subproblem 2, rounding ~1e-15 rad) a 64000-sample reference carries
    1.7e-8 rad of that noise inside the cone, as much as the 8001-sample error under test; at
    32000 it is a quarter of that (measured: 2.52e-8 against 2.48e-8 from the AC closed form).
    """
    from scipy.interpolate import CubicSpline

    make = (
        (lambda n: _sweep_in_sigma(machine, 0.5, n))
        if path == "sweep"
        else (lambda n: _curve_near_pole(machine, n))
    )
    tip, axis, sigma = make(32000)
    q_dense = inverse_kinematics_path(machine, tip, axis, path_parameter=sigma)
    _assert_tip_exact_and_axis_in_cone(machine, q_dense, tip, axis)
    c_dense = CubicSpline(sigma, q_dense[:, 4])
    errors = []
    for n, bound in ((2001, coarse_error), (8001, fine_error)):
        tip, axis, sigma = make(n)
        q = inverse_kinematics_path(machine, tip, axis, path_parameter=sigma)
        _assert_tip_exact_and_axis_in_cone(machine, q, tip, axis)
        inside = np.arccos(axis[:, 2]) < machine.pole_half_angle_rad
        assert 100 < np.count_nonzero(inside) < n
        error = np.abs(c_dense(sigma) - q[:, 4])
        # Outside the cone C is exact; what is left is the reference spline's own error
        # (~dsigma^4 C''''), largest at the cone's rim where C turns fastest: 3.2e-12 rad
        # measured on the sweep with 32000 samples (1/16 of it with 64000).
        np.testing.assert_allclose(error[~inside], 0.0, rtol=0, atol=1e-11)
        assert error[inside].max() <= bound
        errors.append(error[inside].max())
    assert errors[0] / errors[1] >= 8.0


@pytest.mark.parametrize(
    ("path", "rate", "acceleration", "jerk"),
    # Largest |dC/dsigma|, |d2C/dsigma2|, |d3C/dsigma3| measured at 64001 samples.
    [("sweep", 38.156, 2113.94, 3.37e5), ("curve", None, None, None)],
)
def test_pole_blend_is_c2_across_the_cone_boundaries(machine, path, rate, acceleration, jerk):
    """Finite differences of C up to the third stay bounded as the sampling is refined.

    A kink in C (the old hold-and-ramp rule) makes the second difference grow as 1/dsigma and
    a jump in C'' makes the third grow as 1/dsigma; a C2 blend keeps all three bounded.
    """
    maxima = []
    for n in (16001, 64001):
        if path == "sweep":
            tip, axis, sigma = _sweep_in_sigma(machine, 0.5, n)
        else:
            tip, axis, sigma = _curve_near_pole(machine, n)
        q = inverse_kinematics_path(machine, tip, axis, path_parameter=sigma)
        _assert_tip_exact_and_axis_in_cone(machine, q, tip, axis)
        step = sigma[1] - sigma[0]
        maxima.append([np.abs(np.diff(q[:, 4], k)).max() / step**k for k in (1, 2, 3)])
    coarse, fine = np.array(maxima)
    np.testing.assert_allclose(fine[:2], coarse[:2], rtol=1e-4, atol=0)
    np.testing.assert_allclose(fine[2], coarse[2], rtol=0.02, atol=0)
    if rate is not None:
        np.testing.assert_allclose(fine[:2], [rate, acceleration], rtol=1e-5, atol=0)
        np.testing.assert_allclose(fine[2], jerk, rtol=0.01, atol=0)


def test_pole_c_rate_gain_is_measured_over_miss_distances(machine):
    """The great-circle bound POLE_C_GAIN / sin(half-angle) holds and is nearly attained."""
    half_angle = machine.pole_half_angle_rad
    gains = []
    # Miss distances over [0, 1) half-angles, refined around the worst case (0.58).
    for miss in np.concatenate((np.linspace(0.0, 0.995, 100), np.linspace(0.57, 0.6, 31))):
        tip, axis = _sweep_past_pole(miss * half_angle, n=20001)
        q = inverse_kinematics_path(machine, tip, axis)
        turned = _angle_between(axis[1:], axis[:-1])
        gains.append(np.max(np.abs(np.diff(q[:, 4])) / turned) * np.sin(half_angle))
    assert max(gains) <= POLE_C_GAIN
    np.testing.assert_allclose(max(gains), 2.0427, rtol=0, atol=5e-4)


def test_pole_blend_depends_on_the_path_parameter_only_up_to_affine_maps(machine):
    tip, axis, sigma = _curve_near_pole(machine, 3001)
    q = inverse_kinematics_path(machine, tip, axis, path_parameter=sigma)
    q_affine = inverse_kinematics_path(machine, tip, axis, path_parameter=250.0 * sigma - 3.0)
    np.testing.assert_allclose(q_affine, q, rtol=0, atol=1e-9)
    # The default is the sample index; a (N,) parameter broadcasts over a batch of paths.
    q_index = inverse_kinematics_path(machine, tip, axis, path_parameter=np.arange(3001))
    np.testing.assert_allclose(inverse_kinematics_path(machine, tip, axis), q_index, atol=0)
    q_batch = inverse_kinematics_path(
        machine, np.stack((tip, tip)), np.stack((axis, axis)), path_parameter=sigma
    )
    np.testing.assert_allclose(q_batch, np.stack((q, q)), rtol=0, atol=1e-12)
    # A non-uniform parameter changes the blend: it is defined in sigma, not in samples.
    warped = sigma + 0.05 * np.sin(2.0 * np.pi * sigma)
    q_warped = inverse_kinematics_path(machine, tip, axis, path_parameter=warped)
    assert np.abs(q_warped[:, 4] - q[:, 4]).max() > 1e-3


@pytest.mark.parametrize("reverse", [False, True])
def test_path_ending_in_the_cone_holds_c_at_rest(machine, reverse):
    """Start (end) in the cone: C holds the exit (entry) value there, with zero C', C''."""
    tip, axis, sigma = _curve_near_pole(machine, 4001)
    inside = np.arccos(axis[:, 2]) < machine.pole_half_angle_rad
    keep = slice(int(np.argmax(inside)) + 200, None)  # start 200 samples into the cone
    tip, axis, sigma = tip[keep], axis[keep], sigma[keep]
    if reverse:
        tip, axis, sigma = tip[::-1], axis[::-1], -sigma[::-1]
    q = inverse_kinematics_path(machine, tip, axis, path_parameter=sigma)
    _assert_tip_exact_and_axis_in_cone(machine, q, tip, axis)
    c = q[:, 4] if not reverse else q[::-1, 4]
    inside = (np.arccos(axis[:, 2]) < machine.pole_half_angle_rad)[:: -1 if reverse else 1]
    exit_index = int(np.argmin(inside))
    step = abs(sigma[1] - sigma[0])
    # At the held end: value of the first solved sample outside (to its stencil's accuracy),
    # and first and second differences O(step) and O(step) (zero C', C'' there).
    np.testing.assert_allclose(c[0], c[exit_index], rtol=0, atol=0.05)
    assert abs(c[1] - c[0]) / step <= 1e-3
    assert abs(c[2] - 2 * c[1] + c[0]) / step**2 <= 1.0


def test_bad_path_parameter_raises(machine):
    tip, axis = np.zeros((4, 3)), np.tile([0.0, 0.0, 1.0], (4, 1))
    with pytest.raises(MachineSimError, match=r"path_parameter: pose 2: 1\.0 after 1\.0; expected"):
        inverse_kinematics_path(machine, tip, axis, path_parameter=[0.0, 1.0, 1.0, 2.0])
    with pytest.raises(MachineSimError, match=r"path_parameter: shape \(3,\); expected"):
        inverse_kinematics_path(machine, tip, axis, path_parameter=[0.0, 1.0, 2.0])
    with pytest.raises(MachineSimError, match=r"path_parameter: pose 1 contains NaN or inf"):
        inverse_kinematics_path(machine, tip, axis, path_parameter=[0.0, np.nan, 2.0, 3.0])
    with pytest.raises(MachineSimError, match=r"does not broadcast to the paths' shape \(4,\)"):
        inverse_kinematics_path(machine, tip, axis, path_parameter=np.zeros((2, 4)))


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


def test_nan_names_the_first_bad_pose_of_a_batch(machine):
    """Seeded sweep: non-finite entries anywhere in (B, N, 3) paths; the error names the first
    pose in C order, as a (path, sample) index, and the values found there."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        tip = rng.uniform(-10.0, 10.0, size=(3, 6, 3))
        axis = np.broadcast_to([0.0, 0.0, 1.0], tip.shape)
        bad = rng.random(tip.shape) < 0.05
        bad[tuple(rng.integers(0, n) for n in tip.shape)] = True
        tip[bad] = rng.choice([np.nan, np.inf, -np.inf], size=int(bad.sum()))
        first = tuple(int(i) for i in np.argwhere(bad.any(-1))[0])
        with pytest.raises(MachineSimError, match=r"tool_in_workpiece: pose \(") as caught:
            inverse_kinematics_path(machine, tip, axis, check_limits=False)
        assert f"pose {first} contains NaN or inf: {tip[first].tolist()}" in str(caught.value)


def test_nan_scalar_option_names_the_option(machine):
    with pytest.raises(MachineSimError, match=r"^pole_near_rad: the pose contains NaN or inf: nan"):
        inverse_kinematics(machine, np.zeros(3), [0.0, 0.0, 1.0], pole_near_rad=np.nan)


def test_module_docstring_points_to_the_derivation():
    from machine_sim.machine import kinematics

    doc = MODEL_DIR.parent / "docs" / "kinematics.md"
    assert "docs/kinematics.md" in (kinematics.__doc__ or "")
    text = doc.read_text()
    for heading in ("## Frames", "## Sign conventions", "## The pole A = 0", "### Rate bound"):
        assert heading in text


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
    with pytest.raises(MachineSimError, match=r"branch = 0: expected 1, -1 or None"):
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
