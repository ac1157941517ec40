"""Tests of machine_sim.machine.model: the model, its limits, the loader's checks."""

from __future__ import annotations

import math
import shutil
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from machine_sim.errors import MachineSimError
from machine_sim.machine.model import DEFAULT_MODEL_PATH, MACHINE_AXES, load_machine

MODEL_DIR = Path(__file__).resolve().parents[1] / "models"


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def _copy_model(tmp_path: Path, xml_edit=None, toml_edit=None) -> Path:
    """Copy the packaged model and limits file into tmp_path, optionally editing their text."""
    xml = (MODEL_DIR / "trunnion_ac.xml").read_text()
    toml = (MODEL_DIR / "trunnion_ac.toml").read_text()
    path = tmp_path / "trunnion_ac.xml"
    path.write_text(xml_edit(xml) if xml_edit else xml)
    path.with_suffix(".toml").write_text(toml_edit(toml) if toml_edit else toml)
    return path


def _replace_once(text: str, old: str, new: str) -> str:
    if text.count(old) != 1:
        raise ValueError(f"expected exactly one {old!r} in the model text")
    return text.replace(old, new)


def test_default_model_is_the_packaged_file(machine):
    assert DEFAULT_MODEL_PATH == MODEL_DIR / "trunnion_ac.xml"
    assert machine.model_path == DEFAULT_MODEL_PATH
    assert machine.limits_path == MODEL_DIR / "trunnion_ac.toml"


def test_axis_bookkeeping(machine):
    assert machine.axis_names == MACHINE_AXES == ("X", "Y", "Z", "A", "C")
    for name, joint_id, actuator_id in zip(
        MACHINE_AXES, machine.joint_ids, machine.actuator_ids, strict=True
    ):
        assert machine.model.joint(joint_id).name == name
        assert machine.model.actuator_trnid[actuator_id, 0] == joint_id
    np.testing.assert_array_equal(machine.is_linear, [True, True, True, False, False])


def test_travel_limits_are_the_joint_ranges(machine):
    np.testing.assert_allclose(machine.travel_min[3:4], [-math.radians(120)], rtol=0, atol=1e-12)
    np.testing.assert_allclose(machine.travel_max[3:4], [math.radians(120)], rtol=0, atol=1e-12)
    assert machine.travel_min[4] == -np.inf
    assert machine.travel_max[4] == np.inf
    for i in range(3):
        joint_range_mm = machine.model.jnt_range[machine.joint_ids[i]] * 1e3
        np.testing.assert_allclose(
            [machine.travel_min[i], machine.travel_max[i]], joint_range_mm, rtol=0, atol=1e-9
        )


def test_limits_file_converted_to_internal_units(machine):
    np.testing.assert_allclose(machine.velocity_max[:3], 500.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(machine.acceleration_max[:3], 5000.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(machine.jerk_max[:3], 50000.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        machine.velocity_max[3:], np.radians([180.0, 300.0]), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(machine.acceleration_max[3:], np.radians(2000.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(machine.jerk_max[3:], np.radians(20000.0), rtol=0, atol=1e-9)
    # kp_N_per_m = 1.59e7 -> 1.59e4 N/mm.
    np.testing.assert_allclose(machine.kp[0], 1.59e4, rtol=0, atol=1e-9)
    assert np.all(machine.kp > 0) and np.all(machine.kd > 0)
    np.testing.assert_allclose(machine.pole_half_angle_rad, math.radians(0.5), rtol=0, atol=1e-15)


def test_offsets_are_read_from_the_model(machine):
    data = mujoco.MjData(machine.model)
    mujoco.mj_kinematics(machine.model, data)
    site = machine.model.site
    np.testing.assert_allclose(
        machine.workpiece_origin_mm, data.site_xpos[site("workpiece").id] * 1e3, rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(
        machine.tool_tip_home_mm, data.site_xpos[site("tool_tip").id] * 1e3, rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(machine.a_pivot_mm, [0.0, 0.0, 1000.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(machine.c_pivot_mm, [0.0, 0.0, 915.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(machine.tool_length_mm, 100.0, rtol=0, atol=1e-9)


def test_edited_model_changes_the_offsets(tmp_path):
    def edit(xml: str) -> str:
        xml = _replace_once(
            xml,
            '<body name="c_table" pos="0 0 -0.085">',
            '<body name="c_table" pos="0.003 -0.002 -0.09">',
        )
        return _replace_once(
            xml, '<site name="tool_tip" pos="0 0 -0.38"', '<site name="tool_tip" pos="0 0 -0.395"'
        )

    moved = load_machine(_copy_model(tmp_path, xml_edit=edit))
    np.testing.assert_allclose(moved.c_pivot_mm, [3.0, -2.0, 910.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(moved.workpiece_origin_mm, [28.0, -17.0, 990.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(moved.tool_length_mm, 115.0, rtol=0, atol=1e-9)


def test_arrays_are_read_only(machine):
    for name in ("travel_min", "velocity_max", "kp", "a_pivot_mm", "tool_tip_home_mm"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(machine, name)[0] = 1.0


def test_si_conversion_round_trip(machine):
    q = np.random.default_rng(7).normal(size=(4, 5))
    np.testing.assert_allclose(machine.q_to_si(q)[:, :3], q[:, :3] * 1e-3, rtol=0, atol=1e-15)
    np.testing.assert_allclose(machine.q_from_si(machine.q_to_si(q)), q, rtol=0, atol=1e-12)


def test_model_loads_and_steps_without_warnings(machine):
    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MODEL_PATH))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(2000):
            # Gravity compensation plus a small random force, as a servo would apply.
            mujoco.mj_forward(model, data)
            force = (
                data.qfrc_bias[list(machine.dof_adr)] + rng.normal(0.0, 0.02, 5) * machine.force_max
            )
            data.ctrl[list(machine.actuator_ids)] = force
            mujoco.mj_step(model, data)
    np.testing.assert_array_equal(data.warning.number, 0)
    assert np.all(np.isfinite(data.qpos))


def test_missing_model_raises(tmp_path):
    with pytest.raises(MachineSimError, match=r"machine model not found: .*nowhere\.xml"):
        load_machine(tmp_path / "nowhere.xml")


def test_missing_limits_file_raises(tmp_path):
    path = tmp_path / "trunnion_ac.xml"
    shutil.copy(MODEL_DIR / "trunnion_ac.xml", path)
    with pytest.raises(MachineSimError, match=r"limits file not found: .*trunnion_ac\.toml"):
        load_machine(path)


def test_unknown_key_in_limits_file_raises(tmp_path):
    def edit(toml: str) -> str:
        return _replace_once(toml, "[axes.C]\n", "[axes.C]\nvelocity_rpm = 50.0\n")

    with pytest.raises(MachineSimError, match=r"\[axes\.C\]: unknown key\(s\) \['velocity_rpm'\]"):
        load_machine(_copy_model(tmp_path, toml_edit=edit))


def test_rotary_units_on_a_linear_axis_raise(tmp_path):
    def edit(toml: str) -> str:
        return _replace_once(toml, "[axes.X]\nvelocity_mm_s", "[axes.X]\nvelocity_deg_s")

    with pytest.raises(
        MachineSimError, match=r"\[axes\.X\]: unknown key\(s\) \['velocity_deg_s'\]"
    ):
        load_machine(_copy_model(tmp_path, toml_edit=edit))


def test_non_positive_limit_raises(tmp_path):
    def edit(toml: str) -> str:
        return _replace_once(
            toml, "[axes.Y]\nvelocity_mm_s = 500.0", "[axes.Y]\nvelocity_mm_s = -5"
        )

    with pytest.raises(MachineSimError, match=r"\[axes\.Y\] velocity_mm_s = -5: expected a finite"):
        load_machine(_copy_model(tmp_path, toml_edit=edit))


def test_model_that_is_not_an_ac_trunnion_raises(tmp_path):
    def edit(xml: str) -> str:
        return _replace_once(
            xml,
            '<joint name="A" class="rotary" axis="1 0 0"',
            '<joint name="A" class="rotary" axis="0 1 0"',
        )

    with pytest.raises(MachineSimError, match=r"joint 'A' has axis \[0\.0, 1\.0, 0\.0\]"):
        load_machine(_copy_model(tmp_path, xml_edit=edit))


def test_missing_site_lists_the_sites(tmp_path):
    def edit(xml: str) -> str:
        return _replace_once(xml, '<site name="workpiece"', '<site name="work"')

    with pytest.raises(MachineSimError, match=r"no site named 'workpiece'; expected sites"):
        load_machine(_copy_model(tmp_path, xml_edit=edit))
