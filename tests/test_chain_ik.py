"""General inverse kinematics on every model: round trips, poles, unwinding, travel, AC equality."""

from __future__ import annotations

import numpy as np
import pytest
from test_chain import random_q

from machine_sim.errors import PoseInputError, UnreachablePoseError
from machine_sim.machine import load_machine
from machine_sim.machine.ac_kinematics import inverse_kinematics as ac_inverse_kinematics
from machine_sim.machine.ac_kinematics import inverse_kinematics_path as ac_inverse_kinematics_path
from machine_sim.machine.chain import MODEL_NAMES, Chain, load_chain, tool_pose_vector
from machine_sim.machine.general_ik import (
    inverse_kinematics,
    inverse_kinematics_path,
    rotary_solutions,
)


@pytest.fixture(scope="module", params=MODEL_NAMES)
def chain(request: pytest.FixtureRequest) -> Chain:
    return load_chain(request.param)


def pole_direction(chain: Chain) -> np.ndarray:
    """The pole axis' direction on the side the home tool axis points to."""
    u1 = chain.direction[chain.rotary_factors[0]]
    return u1 * np.sign(u1 @ chain.tool_axis_home)


def axes_from_pole(chain: Chain, tilt: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
    """Unit tool axes at ``tilt`` from the pole direction, turned by ``azimuth`` about it."""
    p = pole_direction(chain)
    e1 = np.cross(p, [1.0, 0.0, 0.0] if abs(p[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(p, e1)
    s = np.sin(tilt)[..., None]
    return np.cos(tilt)[..., None] * p + s * (
        np.cos(azimuth)[..., None] * e1 + np.sin(azimuth)[..., None] * e2
    )


def _reachable_q(chain: Chain, seed: int, n: int) -> np.ndarray:
    """Axis values within travel with the tilt axis away from its poles (|sin| > 0.05)."""
    q = random_q(chain, np.random.default_rng(seed), 4 * n)
    keep = np.abs(np.sin(q[:, chain.tilt_axis])) > 0.05
    return q[keep][:n]


@pytest.mark.parametrize("branch", [1, -1])
def test_ik_of_fk_recovers_axis_values_on_both_branches(chain, branch):
    q = _reachable_q(chain, 21, 200)
    q = q[np.sign(np.sin(q[:, chain.tilt_axis])) == branch]
    tip, axis = tool_pose_vector(chain, q)
    near = (q[:, chain.pole_axis], q[:, chain.tilt_axis])
    q_ik = inverse_kinematics(chain, tip, axis, branch=branch, near_rad=near)
    np.testing.assert_allclose(q_ik, q, rtol=0, atol=1e-9)


@pytest.mark.parametrize("branch", [1, -1])
def test_fk_of_ik_recovers_the_pose(chain, branch):
    q = _reachable_q(chain, 22, 200)
    tip, axis = tool_pose_vector(chain, q)
    q_ik = inverse_kinematics(chain, tip, axis, branch=branch, check_limits=False)
    tip2, axis2 = tool_pose_vector(chain, q_ik)
    np.testing.assert_allclose(tip2, tip, rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis2, axis, rtol=0, atol=1e-12)
    assert np.all(np.sign(np.sin(q_ik[:, chain.tilt_axis])) == branch)


@pytest.mark.parametrize("miss_deg", [0.0, 0.2, -0.35, 2.0])
def test_path_through_the_pole_is_continuous_with_bounded_rate(chain, miss_deg):
    n = 801
    s = np.linspace(-1.0, 1.0, n)
    tilt = np.hypot(np.radians(10.0) * s, np.radians(miss_deg))
    azimuth = np.arctan2(np.radians(miss_deg), np.radians(10.0) * s)
    axis = axes_from_pole(chain, tilt, azimuth)
    tip = np.stack((20.0 * s, 5.0 * np.sin(3 * s), 2.0 * s), axis=-1)
    q = inverse_kinematics_path(chain, tip, axis)
    tip2, axis2 = tool_pose_vector(chain, q)
    np.testing.assert_allclose(tip2, tip, rtol=0, atol=1e-9)
    deviation = np.arccos(np.clip(np.sum(axis2 * axis, -1), -1, 1))
    assert deviation.max() <= chain.pole_half_angle_rad + 1e-9
    omega = np.radians(20.0) / (n - 1)  # tool-axis turn per sample
    rate = np.abs(np.diff(q[:, chain.pole_axis]))
    assert rate.max() <= 2.05 * omega / np.sin(chain.pole_half_angle_rad) + 1e-9
    assert np.abs(np.diff(q[:, chain.tilt_axis])).max() <= 3.05 * omega + 1e-9
    accel = np.abs(np.diff(q[:, chain.pole_axis], 2))
    assert accel.max() < 1e-2  # C² blend: no step in the rate


@pytest.mark.parametrize("turns", [2.5, -2.5])
def test_path_circling_the_pole_unwinds_over_several_turns(chain, turns):
    if np.isfinite(chain.travel_max[chain.pole_axis]):
        turns = 0.9 * np.sign(turns)  # the fork head's C has +-1 turn of travel
    n = 2000
    azimuth = np.linspace(0.0, 2 * np.pi * turns, n)
    axis = axes_from_pole(chain, np.full(n, np.radians(30.0)), azimuth)
    q = inverse_kinematics_path(chain, np.zeros((n, 3)), axis)
    pole = q[:, chain.pole_axis]
    assert np.abs(np.diff(pole)).max() < 4 * abs(turns) * 2 * np.pi / n
    assert abs(abs(pole[-1] - pole[0]) - 2 * np.pi * abs(turns)) < 1e-6
    np.testing.assert_allclose(tool_pose_vector(chain, q)[1], axis, rtol=0, atol=1e-12)


def test_more_turns_than_travel_is_a_travel_error():
    chain = load_chain("head_head")
    n = 1000
    azimuth = np.linspace(0.0, 3 * np.pi, n)
    axis = axes_from_pole(chain, np.full(n, np.radians(30.0)), azimuth)
    with pytest.raises(UnreachablePoseError, match=r"axis C = .* (above|below) its travel limit"):
        inverse_kinematics_path(chain, np.zeros((n, 3)), axis)


@pytest.mark.parametrize(
    ("name", "tilt_deg", "match"),
    [
        ("trunnion_ac", 130.0, r"pose 0: axis A = .*deg.* its travel limit .*120\.000 deg"),
        ("trunnion_bc", 115.0, r"pose 0: axis B = .* its travel limit .*110\.000 deg"),
        ("head_table_bc", 115.0, r"pose 0: axis B = .* its travel limit .*110\.000 deg"),
        ("head_head", 115.0, r"pose 0: axis A = .* its travel limit .*110\.000 deg"),
        ("nutating_b45", 100.0, r"pose 0: .*unreachable orientation.*0\.000 to 90\.000 deg"),
    ],
)
def test_out_of_reach_tilts_name_pose_axis_value_and_limit(name, tilt_deg, match):
    chain = load_chain(name)
    axis = axes_from_pole(chain, np.radians([tilt_deg]), np.array([0.3]))
    with pytest.raises(UnreachablePoseError, match=match):
        inverse_kinematics(chain, np.zeros((1, 3)), axis, all_violations=True)
    with pytest.raises(UnreachablePoseError, match=match) as info:
        inverse_kinematics_path(chain, np.zeros((1, 3)), axis, all_violations=True)
    if "travel" in match:
        assert any(v.axis == chain.axis_names[chain.tilt_axis] for v in info.value.violations)


def test_both_solutions_reach_the_same_tool_axis(chain):
    q = _reachable_q(chain, 23, 100)
    _, axis = tool_pose_vector(chain, q)
    alpha, beta, g2 = rotary_solutions(chain, axis)
    assert np.all(g2 > 0)
    for b in range(2):
        q2 = np.zeros_like(q)
        q2[:, chain.pole_axis], q2[:, chain.tilt_axis] = alpha[b], beta[b]
        np.testing.assert_allclose(tool_pose_vector(chain, q2)[1], axis, rtol=0, atol=1e-12)


def test_bad_branch_is_named():
    chain = load_chain("trunnion_bc")
    with pytest.raises(PoseInputError, match="branch = 2"):
        inverse_kinematics(chain, np.zeros(3), [0, 0, 1.0], branch=2)


# --- the AC model: the general solver equals the specialised one ----------------------------


def _smooth_paths(rng: np.random.Generator, count: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random smooth tool-axis paths, some passing near the pole; tips in a 40 mm box."""
    s = np.linspace(0.0, 1.0, n)
    tips, axes = [], []
    for _ in range(count):
        c = rng.normal(size=(3, 3)) * [[0.4], [0.4], [0.0]]
        k = np.stack(
            (c[0, 0] + c[0, 1] * s + c[0, 2] * s**2, c[1, 0] + c[1, 1] * s, np.ones(n)), -1
        )
        if rng.uniform() < 0.5:  # through or near the pole
            k[:, :2] = np.stack((rng.uniform(-3, 3) * 1e-2 + 0.3 * (s - 0.5), 0.4 * (s - 0.5)), -1)
        axes.append(k / np.linalg.norm(k, axis=-1, keepdims=True))
        tips.append(rng.uniform(-40, 40, size=3) + np.outer(s, rng.uniform(-20, 20, size=3)))
    return np.array(tips), np.array(axes)


def test_general_ik_equals_the_ac_solver_on_independent_poses():
    machine, chain = load_machine(), load_chain("trunnion_ac")
    rng = np.random.default_rng(24)
    tilt = np.arccos(rng.uniform(np.cos(np.radians(100.0)), 1.0, 2000))
    azimuth = rng.uniform(-np.pi, np.pi, 2000)
    axis = np.stack(
        (np.sin(tilt) * np.sin(azimuth), np.sin(tilt) * np.cos(azimuth), np.cos(tilt)), -1
    )
    tip = rng.uniform(-40.0, 40.0, (2000, 3))
    for branch in (1, -1):
        expected = ac_inverse_kinematics(machine, tip, axis, branch=branch)
        found = inverse_kinematics(chain, tip, axis, branch=branch)
        np.testing.assert_allclose(found, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("c_start", [0.0, 2.0, -7.0])
def test_general_path_ik_equals_the_ac_solver(c_start):
    machine, chain = load_machine(), load_chain("trunnion_ac")
    tip, axis = _smooth_paths(np.random.default_rng(25), 12, 600)
    expected = ac_inverse_kinematics_path(machine, tip, axis, c_start_rad=c_start)
    found = inverse_kinematics_path(chain, tip, axis, start_rad=c_start)
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("branch", [1, -1])
def test_general_path_ik_equals_the_ac_solver_with_a_forced_branch(branch):
    machine, chain = load_machine(), load_chain("trunnion_ac")
    tip, axis = _smooth_paths(np.random.default_rng(26), 6, 400)
    expected = ac_inverse_kinematics_path(machine, tip, axis, branch=branch)
    found = inverse_kinematics_path(chain, tip, axis, branch=branch)
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_the_linear_axes_fast_path_equals_cramers_rule(name):
    """Every packaged model has its slides side by side in the product, so `linear_axes` turns
    the tip back through the rotations; the general Cramer solve (any factor order) must agree."""
    from machine_sim.machine.general_ik import _linear_axes_cramer, linear_axes

    chain = load_chain(name)
    rng = np.random.default_rng(27)
    q = rng.uniform(-3.0, 3.0, size=(500, 5))
    tip = rng.uniform(-80.0, 80.0, size=(500, 3))
    fast = np.stack(linear_axes(chain, q, tip), -1)
    cramer = np.stack(_linear_axes_cramer(chain, q, tip), -1)
    np.testing.assert_allclose(fast, cramer, rtol=0, atol=1e-9)
    q[:, :3] = fast
    np.testing.assert_allclose(tool_pose_vector(chain, q)[0], tip, rtol=0, atol=1e-9)
