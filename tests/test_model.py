"""Tests of machine_sim.machine.model and .limits: the model, its limits file, the checks."""

from __future__ import annotations

import dataclasses
import math
import shutil
import tomllib
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from machine_sim.errors import ScenarioError
from machine_sim.machine.friction_params import LinearFriction, RotaryFriction
from machine_sim.machine.limits import (
    AxesLimits,
    LimitsFile,
    LinearAxisLimits,
    RotaryAxisLimits,
)
from machine_sim.machine.model import (
    DEFAULT_MODEL_PATH,
    MACHINE_AXES,
    MODEL_NAMES,
    Machine,
    load_machine,
)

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


def _line_through(chain, axis: int, point_in_w0: np.ndarray) -> None:
    """Assert that the chain's factor for ``axis`` lies on the line through ``point_in_w0``."""
    i = chain.order.index(axis)
    miss = np.cross(chain.point[i] - point_in_w0, chain.direction[i])
    np.testing.assert_allclose(miss, 0.0, rtol=0, atol=1e-9)


def test_chain_is_read_from_the_model(machine):
    data = mujoco.MjData(machine.model)
    mujoco.mj_kinematics(machine.model, data)
    site = machine.model.site
    work_mm = data.site_xpos[site("workpiece").id] * 1e3
    tip_mm = data.site_xpos[site("tool_tip").id] * 1e3
    np.testing.assert_allclose(machine.chain.tool_home[:3, 3], tip_mm - work_mm, rtol=0, atol=1e-9)
    _line_through(machine.chain, 3, np.array([0.0, 0.0, 1000.0]) - work_mm)  # the A pivot
    _line_through(machine.chain, 4, np.array([0.0, 0.0, 915.0]) - work_mm)  # the C axis
    np.testing.assert_allclose(machine.tool_length_mm, 100.0, rtol=0, atol=1e-9)
    assert machine.axis_names == ("X", "Y", "Z", "A", "C")
    assert machine.pole_axis == 4 and machine.tilt_axis == 3


def test_edited_model_changes_the_chain(tmp_path):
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
    work_mm = np.array([28.0, -17.0, 990.0])  # the work offset moves with the C table
    _line_through(moved.chain, 4, np.array([3.0, -2.0, 910.0]) - work_mm)
    np.testing.assert_allclose(moved.tool_length_mm, 115.0, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("old", "new", "named"),
    [
        ('<body name="c_table" pos="0 0 -0.085">', '<body name="c_table" pos="0 0 inf">',
         "body 'c_table': body_pos = [0, 0, inf]"),
        ('<site name="tool_tip" pos="0 0 -0.38"', '<site name="tool_tip" pos="0 nan -0.38"',
         "site 'tool_tip': site_pos = [0, nan, -0.38]"),
    ],
)  # fmt: skip
def test_a_model_with_nan_or_inf_geometry_names_the_object(tmp_path, old, new, named):
    """MuJoCo compiles a NaN or inf position; the loader refuses it, naming the file, the
    object, the field and its values (it would otherwise fail in the run, naming the program)."""
    path = _copy_model(tmp_path, xml_edit=lambda xml: _replace_once(xml, old, new))
    with pytest.raises(ScenarioError) as err:
        load_machine(path)
    assert str(path) in str(err.value) and named in str(err.value)
    assert "expected finite numbers" in str(err.value)


def _array_fields(machine: Machine) -> list[str]:
    return [
        f.name
        for f in dataclasses.fields(machine)
        if isinstance(getattr(machine, f.name), np.ndarray)
    ]


def test_every_array_is_read_only(machine):
    names = _array_fields(machine)
    assert len(names) == 11  # is_linear, travel (2), limits (3), gains (4), force
    for name in names:
        array = getattr(machine, name)
        assert not array.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            array[0] = array[1]


def test_replace_freezes_new_arrays_too(machine):
    stiff = dataclasses.replace(machine, kp=machine.kp * 16, is_linear=np.ones(5, dtype=bool))
    assert not any(getattr(stiff, name).flags.writeable for name in _array_fields(stiff))
    assert stiff.is_linear.dtype == bool
    np.testing.assert_array_equal(stiff.kp, machine.kp * 16)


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


# --- bad model files ----------------------------------------------------------------------


def test_missing_model_raises(tmp_path):
    with pytest.raises(ScenarioError, match=r"nowhere\.xml: no such machine model file"):
        load_machine(tmp_path / "nowhere.xml")


def test_model_that_is_a_directory_raises(tmp_path):
    path = tmp_path / "trunnion_ac.xml"
    path.mkdir()
    with pytest.raises(
        ScenarioError, match=r"trunnion_ac\.xml: is a directory; expected a machine"
    ):
        load_machine(path)


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", r"trunnion_ac\.xml: the file is empty; expected a machine model \(MJCF XML\)"),
        (b"  \n\t\n", r"trunnion_ac\.xml: the file is empty"),
        (b"\x00\x01\x02\xff", r"trunnion_ac\.xml: a binary file; expected a machine model"),
    ],
    ids=["empty", "blank", "binary"],
)
def test_empty_or_binary_model_raises(tmp_path, content, match):
    path = _copy_model(tmp_path)
    path.write_bytes(content)
    with pytest.raises(ScenarioError, match=match):
        load_machine(path)


def test_xml_syntax_error_names_the_file_and_line(tmp_path):
    path = _copy_model(tmp_path, xml_edit=lambda xml: _replace_once(xml, "</worldbody>", ""))
    with pytest.raises(
        ScenarioError,
        match=r"trunnion_ac\.xml: not well-formed XML \(.*XML_ERROR_MISMATCHED_ELEMENT.*"
        r"Line number=\d+.*\); expected an MJCF model$",
    ) as caught:
        load_machine(path)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            (
                '<joint name="A" class="rotary" axis="1 0 0"',
                '<joint name="A" class="rotary" axis="0 0 0"',
            ),
            r"could not compile the model \(Error: axis too small in joint Element name 'A'",
        ),
        (
            ('<joint name="A" class="rotary"', '<joint name="A" class="rotary" bogus="1"'),
            r"could not compile the model \(XML Error: Schema violation: unrecognized attribute",
        ),
    ],
    ids=["zero-axis", "unknown-attribute"],
)
def test_mujoco_compile_error_names_the_file(tmp_path, edit, match):
    path = _copy_model(tmp_path, xml_edit=lambda xml: _replace_once(xml, *edit))
    with pytest.raises(ScenarioError, match=r"trunnion_ac\.xml: MuJoCo " + match) as caught:
        load_machine(path)
    assert str(caught.value).endswith("; expected a valid MJCF model")


def test_missing_limits_file_raises(tmp_path):
    path = tmp_path / "trunnion_ac.xml"
    shutil.copy(MODEL_DIR / "trunnion_ac.xml", path)
    with pytest.raises(
        ScenarioError,
        match=r"trunnion_ac\.toml: no such machine limits file; expected a TOML file beside the "
        r"model trunnion_ac\.xml, or pass limits_path",
    ):
        load_machine(path)


# --- required joints, actuators and sites ----------------------------------------------------


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            ('<joint name="A"', '<joint name="tilt"', 'joint="A"', 'joint="tilt"'),
            r"not a 5-axis machine chain: expected slide joints X, Y, Z and hinge joints named "
            r"two of A, B, C.*; found X \(slide, tool side\), Y \(slide, tool side\), "
            r"Z \(slide, tool side\), tilt \(hinge, table side\), C \(hinge, table side\)$",
        ),
        (
            ('<motor name="C"', '<motor name="c_drive"'),
            r"no actuator named 'C'; expected actuators \('X', 'Y', 'Z', 'A', 'C'\), "
            r"found \['X', 'Y', 'Z', 'A', 'c_drive'\]",
        ),
        (
            ('<site name="workpiece"', '<site name="work"'),
            r"no site named 'workpiece'; expected sites \('tool_tip', 'spindle_nose', "
            r"'workpiece'\), found \['spindle_nose', 'tool_tip', 'work'\]",
        ),
        (
            ('<motor name="C" joint="C"', '<motor name="C" joint="A"'),
            r"actuator 'C' does not drive joint 'C'; expected one motor per axis",
        ),
        (
            ('<motor name="C" joint="C" gear="1"', '<motor name="C" joint="C" gear="2"'),
            r"actuator 'C' has gear 2\.0; expected 1",
        ),
        (
            ('<joint name="A" class="rotary"', '<joint name="A" class="linear"'),
            r"not a 5-axis machine chain: .*; found .*, A \(slide, table side\), C \(hinge",
        ),
    ],
    ids=["joint", "actuator", "site", "actuator-joint", "gear", "joint-type"],
)
def test_missing_or_wrong_named_object_lists_the_names(tmp_path, edit, match):
    def apply(xml: str) -> str:
        for old, new in zip(edit[::2], edit[1::2], strict=True):
            xml = _replace_once(xml, old, new)
        return xml

    with pytest.raises(ScenarioError, match=r"trunnion_ac\.xml: " + match):
        load_machine(_copy_model(tmp_path, xml_edit=apply))


def test_model_without_any_machine_lists_none(tmp_path):
    path = _copy_model(tmp_path)
    path.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(ScenarioError, match=r"no site named 'tool_tip'; .*, found none$"):
        load_machine(path)


def test_model_with_parallel_rotary_axes_raises(tmp_path):
    def edit(xml: str) -> str:
        return _replace_once(
            xml,
            '<joint name="A" class="rotary" axis="1 0 0"',
            '<joint name="A" class="rotary" axis="0 0 1"',
        )

    with pytest.raises(ScenarioError, match=r"trunnion_ac\.xml: .*parallel"):
        load_machine(_copy_model(tmp_path, xml_edit=edit))


def test_a_tilt_axis_of_any_direction_loads_and_follows_mujoco(tmp_path):
    """A cradle tilted about Y (a "B" axis that happens to be named A) is still a 5-axis chain."""

    def edit(xml: str) -> str:
        return _replace_once(
            xml,
            '<joint name="A" class="rotary" axis="1 0 0"',
            '<joint name="A" class="rotary" axis="0 1 0"',
        )

    tilted = load_machine(_copy_model(tmp_path, xml_edit=edit))
    np.testing.assert_allclose(
        tilted.chain.direction[tilted.chain.order.index(3)], [0.0, -1.0, 0.0], rtol=0, atol=1e-12
    )


# --- the limits file ------------------------------------------------------------------------


def test_limits_schema_covers_every_axis_and_unit():
    assert tuple(AxesLimits.model_fields) == ("X", "Y", "Z", "A", "B", "C")
    for table in (LinearAxisLimits, RotaryAxisLimits):
        assert [*table.UNITS, "friction"] == list(table.model_fields)


def test_limits_file_keys_are_the_schema(machine):
    """The packaged file sets every key (no defaults hide a forgotten one)."""
    document = tomllib.loads(machine.limits_path.read_text())
    assert set(document) == set(LimitsFile.model_fields)
    for name in machine.axis_names:
        table = LinearAxisLimits if name in ("X", "Y", "Z") else RotaryAxisLimits
        assert set(document["axes"][name]) == set(table.model_fields)
        friction = LinearFriction if name in ("X", "Y", "Z") else RotaryFriction
        assert set(document["axes"][name]["friction"]) == set(friction.model_fields)


def test_friction_model_mujoco_accepts_a_zero_bristle(tmp_path):
    """Under friction_model = "mujoco" the tables are not simulated: a zero bristle loads."""
    path = _copy_model(
        tmp_path,
        toml_edit=lambda toml: _replace_once(
            _replace_once(toml, 'friction_model = "lugre"', 'friction_model = "mujoco"'),
            "bristle_stiffness_N_per_m = 2e+08",
            "bristle_stiffness_N_per_m = 0.0",
        ),
    )
    machine = load_machine(path)
    assert machine.friction_model == "mujoco"
    assert machine.friction is not None and machine.friction.stiffness[2] == 0.0


def test_packaged_friction_is_the_assumed_rule(machine):
    """trunnion_ac's tables are the assumptions their comment states (Coulomb = frictionloss,
    static 1.2 x, viscous = damping, 1 um / 10 urad pre-sliding, critical bristle damping)."""
    f = machine.friction
    dofs = list(machine.dof_adr)
    np.testing.assert_allclose(f.coulomb, machine.model.dof_frictionloss[dofs], rtol=0, atol=0)
    np.testing.assert_allclose(f.static, 1.2 * f.coulomb, rtol=1e-12, atol=0)
    np.testing.assert_allclose(f.viscous, machine.model.dof_damping[dofs], rtol=0, atol=0)
    deflection = np.where(machine.is_linear, 1e-6, 1e-5)
    np.testing.assert_allclose(f.coulomb / f.stiffness, deflection, rtol=1e-12, atol=0)
    data = mujoco.MjData(machine.model)
    mujoco.mj_forward(machine.model, data)
    full = np.zeros((machine.model.nv, machine.model.nv))
    mujoco.mj_fullM(machine.model, data, full)
    inertia = full[dofs, dofs]
    # Written to three significant figures: within half a unit of the third.
    np.testing.assert_allclose(f.damping, 2.0 * np.sqrt(f.stiffness * inertia), rtol=5e-3)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            ("[axes.C]\n", "[axes.C]\nvelocity_rpm = 50.0\n"),
            r"\[axes\.C\] velocity_rpm: unknown key \(valid keys here: velocity_deg_s, "
            r"acceleration_deg_s2, jerk_deg_s3, kp_N_m_per_rad, kd_N_m_s_per_rad, ff_velocity, "
            r"ff_acceleration, friction\)",
        ),
        (
            ("[axes.X]\nvelocity_mm_s", "[axes.X]\nvelocity_deg_s"),
            r"\[axes\.X\] velocity_mm_s: missing \(required\)\n.*\[axes\.X\] velocity_deg_s: "
            r"unknown key \(valid keys here: velocity_mm_s, ",
        ),
        (
            ("[axes.Y]\nvelocity_mm_s = 500.0", "[axes.Y]\nvelocity_mm_s = -5"),
            r"\[axes\.Y\] velocity_mm_s = -5: expected greater than 0",
        ),
        (("kp_N_m_per_rad = 7.60e4", "kp_N_m_per_rad = 0"), r"\[axes\.A\] kp_N_m_per_rad = 0: "),
        (("kd_N_s_per_m = 1.62e5", "kd_N_s_per_m = inf"), r"\[axes\.X\] kd_N_s_per_m = inf: exp"),
        (
            ("[axes.Z]\nvelocity_mm_s = 500.0", '[axes.Z]\nvelocity_mm_s = "fast"'),
            r"\[axes\.Z\] velocity_mm_s = 'fast': expected a valid number",
        ),
        (
            ("[axes.Z]\nvelocity_mm_s = 500.0", "[axes.Z]\nvelocity_mm_s = true"),
            r"\[axes\.Z\] velocity_mm_s = True: expected a valid number",
        ),
        (
            (
                "kp_N_per_m = 1.59e7\nkd_N_s_per_m = 1.62e5\nff_velocity = 1.0",
                "kp_N_per_m = 1.59e7\nkd_N_s_per_m = 1.62e5\nff_velocity = -0.5",
            ),
            r"\[axes\.X\] ff_velocity = -0.5: expected greater than or equal to 0",
        ),
        (
            (
                "kp_N_per_m = 1.59e7\nkd_N_s_per_m = 1.62e5\nff_velocity = 1.0",
                "kp_N_per_m = 1.59e7\nkd_N_s_per_m = 1.62e5\nff_velocity = nan",
            ),
            r"\[axes\.X\] ff_velocity = nan: expected a finite number",
        ),
        (
            (("[axes.C]", "[axes.W]"), ("[axes.C.friction]", "[axes.W.friction]")),
            r"\[axes\] W: unknown key \(valid keys here: X, Y, Z, A, B, C\)",
        ),
        (
            (("[axes.C]", "[axes.B]"), ("[axes.C.friction]", "[axes.B.friction]")),
            r"missing \[axes\.C\]; \[axes\.B\] is not an axis of the model; expected one table "
            r"per axis of the model: \[axes\.X\], \[axes\.Y\], \[axes\.Z\], \[axes\.A\], "
            r"\[axes\.C\]",
        ),
        (("kd_N_m_s_per_rad = 176.0\n", ""), r"\[axes\.C\] kd_N_m_s_per_rad: missing \(required\)"),
        (
            ("pole_half_angle_deg = 0.5", "pole_half_angle_deg = 45"),
            r"\[kinematics\] pole_half_angle_deg = 45: expected a half-angle in \(0, 45\) deg",
        ),
        (
            ("pole_half_angle_deg = 0.5", "pole_half_angle_deg = 0.0"),
            r"\[kinematics\] pole_half_angle_deg = 0\.0: expected a half-angle in \(0, 45\) deg",
        ),
        (
            ('status = "assumed"', 'status = "assumed"\ngains = 1'),
            r"gains: unknown key \(valid keys here: status, friction_model, axes, kinematics, "
            r"servo, servo_presets\)",
        ),
        (("[kinematics]", "[kinematics]\n[[x"), r"trunnion_ac\.toml: not valid TOML: "),
        # The friction tables (machine_sim/machine/friction_params.py).
        (
            ("[axes.Y.friction]\ncoulomb_N = 150.0", "[axes.Y.friction]\ncoulomb_N = -150.0"),
            r"\[axes\.Y\.friction\] coulomb_N = -150\.0: expected greater than or equal to 0",
        ),
        (
            ("[axes.Z.friction]\ncoulomb_N = 200.0", "[axes.Z.friction]\ncoulomb_N = nan"),
            r"\[axes\.Z\.friction\] coulomb_N = nan: expected a finite number",
        ),
        (
            ("static_N_m = 6.0", "static_N_m = 4.0"),
            r"\[axes\.C\.friction\]: static_N_m = 4 is below coulomb_N_m = 5: expected the "
            r"static friction level at or above the Coulomb level",
        ),
        (
            ("bristle_stiffness_N_per_m = 2e+08", "bristle_stiffness_N_per_m = 0.0"),
            r"\[axes\.Z\.friction\] bristle_stiffness_N_per_m = 0: expected > 0 under "
            r"friction_model = \"lugre\"",
        ),
        (
            ("bristle_stiffness_N_m_per_rad = 1.5e+06", "bristle_stiffness_N_m_per_rad = 1e9"),
            r"\[axes\.A\.friction\] bristle_stiffness_N_m_per_rad = 1e\+09: expected at most "
            r"4\.8\d+e\+06: the bristle mode",
        ),
        (
            (
                "stribeck_velocity_deg_s = 1.0\nbristle_stiffness_N_m_per_rad = 1.5e+06",
                "stribeck_velocity_deg_s = 0.0\nbristle_stiffness_N_m_per_rad = 1.5e+06",
            ),
            r"\[axes\.A\.friction\] stribeck_velocity_deg_s = 0\.0: expected greater than 0",
        ),
        (
            ('friction_model = "lugre"', 'friction_model = "gms"'),
            r"friction_model = 'gms': expected 'lugre' or 'mujoco'",
        ),
    ],
    ids=[
        "unknown-key",
        "rotary-units-on-linear",
        "negative",
        "zero-gain",
        "inf-gain",
        "string",
        "bool",
        "negative-ff",
        "nan-ff",
        "unknown-axis",
        "wrong-rotary-axis",
        "missing-key",
        "pole-45",
        "pole-0",
        "unknown-top-level",
        "not-toml",
        "negative-coulomb",
        "nan-coulomb",
        "static-below-coulomb",
        "zero-bristle-lugre",
        "bristle-too-stiff",
        "zero-stribeck",
        "unknown-friction-model",
    ],
)
def test_bad_limits_file_names_file_key_value_and_expectation(tmp_path, edit, match):
    edits = edit if isinstance(edit[0], tuple) else (edit,)

    def apply(toml: str) -> str:
        for old, new in edits:
            toml = _replace_once(toml, old, new)
        return toml

    path = _copy_model(tmp_path, toml_edit=apply)
    with pytest.raises(ScenarioError, match=match) as caught:
        load_machine(path)
    for line in str(caught.value).splitlines():
        assert line.startswith(f"{path.with_suffix('.toml')}: "), line


@pytest.mark.parametrize(
    ("content", "match"),
    [(b"", r"axes: missing \(required\)\n.*kinematics: missing"), (b"\x00", r"a binary file")],
    ids=["empty", "binary"],
)
def test_empty_or_binary_limits_file_raises(tmp_path, content, match):
    path = _copy_model(tmp_path)
    path.with_suffix(".toml").write_bytes(content)
    with pytest.raises(ScenarioError, match=match):
        load_machine(path)


def test_limits_path_that_is_a_directory_raises(tmp_path):
    with pytest.raises(ScenarioError, match=r"is a directory; expected a machine limits file"):
        load_machine(_copy_model(tmp_path), limits_path=tmp_path)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_every_models_gains_are_tuned_to_its_own_inertias(name):
    """The limits files say kp = m w^2 and kd = 2 zeta w m for 2 pi 25 Hz and zeta = 0.8 on the
    model's axis inertias at q = 0 (typed to 3 significant digits: 0.5 %)."""
    machine = load_machine(name)
    data = mujoco.MjData(machine.model)
    mujoco.mj_forward(machine.model, data)
    full = np.zeros((machine.model.nv, machine.model.nv))
    mujoco.mj_fullM(machine.model, data, full)
    inertia = np.array([full[i, i] for i in machine.dof_adr])
    omega = 2 * np.pi * 25.0
    per_si = np.where(machine.is_linear, 1e3, 1.0)  # N/mm -> N/m
    np.testing.assert_allclose(machine.kp * per_si, inertia * omega**2, rtol=5e-3, atol=0)
    np.testing.assert_allclose(machine.kd * per_si, 2 * 0.8 * omega * inertia, rtol=5e-3, atol=0)
