"""The kinematic chain of any 5-axis model: loading, FK against MuJoCo, g4 vs vectors, Jacobian."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from machine_sim.errors import ScenarioError
from machine_sim.machine import load_machine
from machine_sim.machine.ac_kinematics import forward_kinematics as ac_forward_kinematics
from machine_sim.machine.chain import (
    MODEL_NAMES,
    Chain,
    forward_kinematics,
    forward_kinematics_matrix,
    jacobian,
    jacobian_condition,
    load_chain,
    tool_pose_vector,
)

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.fixture(scope="module", params=MODEL_NAMES)
def chain(request: pytest.FixtureRequest) -> Chain:
    return load_chain(request.param)


def random_q(chain: Chain, rng: np.random.Generator, n: int) -> np.ndarray:
    """Axis values within travel (continuous axes over +-2 turns)."""
    lo = np.where(np.isfinite(chain.travel_min), chain.travel_min, -4.0 * np.pi)
    hi = np.where(np.isfinite(chain.travel_max), chain.travel_max, 4.0 * np.pi)
    return rng.uniform(lo, hi, size=(n, 5))


def mujoco_tool_in_workpiece(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip (mm) and tool axis of the ``tool_tip`` site in the ``workpiece`` site's frame."""
    model = mujoco.MjModel.from_xml_path(str(chain.model_path))
    data = mujoco.MjData(model)
    tool, work = model.site("tool_tip").id, model.site("workpiece").id
    tips, axes = [], []
    for row in chain.q_to_si(q):
        data.qpos[:] = 0.0
        data.qpos[list(chain.qpos_adr)] = row
        mujoco.mj_kinematics(model, data)
        rot = data.site_xmat[work].reshape(3, 3)
        tips.append(rot.T @ (data.site_xpos[tool] - data.site_xpos[work]) * 1e3)
        axes.append(rot.T @ data.site_xmat[tool].reshape(3, 3)[:, 2])
    return np.array(tips), np.array(axes)


def test_fk_equals_mujoco_site_poses(chain):
    q = random_q(chain, np.random.default_rng(11), 200)
    tip, axis = forward_kinematics(chain, q)
    tip_mj, axis_mj = mujoco_tool_in_workpiece(chain, q)
    np.testing.assert_allclose(tip, tip_mj, rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis, axis_mj, rtol=0, atol=1e-12)


def test_fk_frame_is_the_tool_site_frame(chain):
    q = random_q(chain, np.random.default_rng(12), 20)
    frame = forward_kinematics_matrix(chain, q)
    np.testing.assert_allclose(
        frame[:, :3, :3] @ np.swapaxes(frame[:, :3, :3], 1, 2),
        np.broadcast_to(np.eye(3), (20, 3, 3)),
        rtol=0,
        atol=1e-12,
    )
    np.testing.assert_allclose(frame[:, 3], np.broadcast_to([0, 0, 0, 1.0], (20, 4)), atol=0)


def test_g4_fk_equals_the_vector_form(chain):
    q = random_q(chain, np.random.default_rng(13), 500)
    tip, axis = forward_kinematics(chain, q)
    tip_v, axis_v = tool_pose_vector(chain, q)
    np.testing.assert_allclose(tip, tip_v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis, axis_v, rtol=0, atol=1e-12)


def test_general_fk_equals_the_ac_solver():
    machine, chain = load_machine(), load_chain("trunnion_ac")
    assert chain.axis_names == machine.axis_names
    q = random_q(chain, np.random.default_rng(14), 300)
    tip, axis = forward_kinematics(chain, q)
    tip_ac, axis_ac = ac_forward_kinematics(machine, q)
    np.testing.assert_allclose(tip, tip_ac, rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis, axis_ac, rtol=0, atol=1e-12)


def test_jacobian_against_finite_differences(chain):
    q = random_q(chain, np.random.default_rng(15), 50)
    jac = jacobian(chain, q)
    _, axis = tool_pose_vector(chain, q)
    step = 1e-6
    for j in range(5):
        dq = np.zeros(5)
        dq[j] = step
        tip_p, axis_p = tool_pose_vector(chain, q + dq)
        tip_m, axis_m = tool_pose_vector(chain, q - dq)
        np.testing.assert_allclose(jac[:, :3, j], (tip_p - tip_m) / (2 * step), rtol=0, atol=1e-6)
        axis_rate = np.cross(jac[:, 3:, j], axis)
        np.testing.assert_allclose(axis_rate, (axis_p - axis_m) / (2 * step), rtol=0, atol=1e-9)


def test_condition_number_grows_towards_the_pole(chain):
    q = np.zeros((3, 5))
    q[:, chain.tilt_axis] = [0.5, 1e-3, 0.0]
    cond = jacobian_condition(chain, q)
    assert 1.0 <= cond[0] < cond[1] < 1e6
    assert cond[2] > 1e12


def test_axis_conventions_are_the_models_joints(chain):
    """The pole axis is the rotary axis nearest the workpiece; C is it on every packaged model."""
    assert chain.axis_names[chain.pole_axis] == "C"
    assert chain.axis_names[:3] == ("X", "Y", "Z")
    np.testing.assert_allclose(chain.tool_axis_home, [0, 0, 1], rtol=0, atol=1e-12)


def _edited_model(tmp_path: Path, old: str, new: str) -> Path:
    text = (MODELS / "trunnion_ac.xml").read_text()
    assert old in text
    path = tmp_path / "edited.xml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('joint name="C"', 'joint name="D"', r"two of A, B, C.*D \(hinge, table side\)"),
        (
            'joint name="A" class="rotary"',
            'joint name="A" class="linear"',
            r"A \(slide, table side\)",
        ),
        ('<site name="workpiece"', '<site name="work"', r"no site named 'workpiece'"),
        (
            'site name="spindle_nose" pos="0 0 -0.28"',
            'site name="spindle_nose" pos="0.01 0 -0.28"',
            "spindle_nose",
        ),
    ],
)
def test_a_model_that_is_not_a_5_axis_chain_says_what_it_found(tmp_path, old, new, match):
    path = _edited_model(tmp_path, old, new)
    if 'name="D"' in new:  # rename the actuator with its joint
        path.write_text(path.read_text().replace('joint="C"', 'joint="D"'))
    with pytest.raises(ScenarioError, match=match) as info:
        load_chain(path)
    assert str(path) in str(info.value)


def test_parallel_rotary_axes_are_refused(tmp_path):
    path = _edited_model(
        tmp_path,
        'joint name="C" class="rotary" axis="0 0 1"',
        'joint name="C" class="rotary" axis="1 0 0"',
    )
    with pytest.raises(ScenarioError, match="parallel"):
        load_chain(path)


def test_chain_arrays_are_read_only(chain):
    with pytest.raises(ValueError, match="read-only"):
        chain.direction[0, 0] = 1.0
