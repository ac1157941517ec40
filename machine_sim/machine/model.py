"""The machine: an MJCF 5-axis model and its limits file, loaded into one `Machine` value.

`load_machine` compiles a model (default ``models/trunnion_ac.xml``; a packaged model's name
from `MODEL_NAMES` also works) and reads the limits file beside it (its schema is
`machine_sim.machine.limits`). The kinematic chain - which joints carry the tool and which the
workpiece, their axes, anchors and the tool length - is read from the compiled model at q = 0
by `machine_sim.machine.chain`, never typed in twice; any table-table, head-table or head-head
machine with slides X, Y, Z and two hinges named from A, B, C loads. Every problem with either
file is a `ScenarioError` that names the file and what was expected.

Units: inside `Machine` lengths are mm and angles rad (the model and MuJoCo are SI; `q_to_si` and
`q_from_si` convert). Axis values are ordered as `Machine.axis_names`: ``X Y Z`` and the two
rotary axes in alphabetical order (``X Y Z A C``, ``X Y Z B C``).

The tool length (`Machine.with_tool_length`, ``[machine] tool_length_mm``, G43 H) is one
mechanism: the ``tool_tip`` site of a copy of the compiled model moves along the tool axis and
the geom named ``tool`` stretches with it, and the chain is read again from that model. So the
kinematics, the simulated tool tip, the drawing and the recording all follow it.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from machine_sim._arrays import MM_PER_M, freeze_array_fields, readonly
from machine_sim._paths import MODEL_DIR
from machine_sim._validate import read_input
from machine_sim.errors import PoseInputError, ScenarioError
from machine_sim.machine.chain import MODEL_NAMES, Chain, chain_from_model
from machine_sim.machine.friction_params import FrictionParams, axis_friction
from machine_sim.machine.limits import read_limits
from machine_sim.machine.servo_schema import ServoSpec

__all__ = [
    "DEFAULT_MODEL_PATH",
    "MACHINE_AXES",
    "MODEL_NAMES",
    "Machine",
    "load_machine",
    "model_file",
]

MACHINE_AXES: tuple[str, ...] = ("X", "Y", "Z", "A", "C")
"""The axes of the default machine (the AC trunnion); a machine's own are `Machine.axis_names`."""

DEFAULT_MODEL_PATH = MODEL_DIR / "trunnion_ac.xml"
"""The packaged model, resolved relative to the repository (works with ``pip install -e .``)."""

_SITES = ("tool_tip", "spindle_nose", "workpiece")
# Actuator gear must be 1 (ctrl is the joint force / torque); gears are typed exactly.
_GEAR_ATOL = 1e-12
# The geom named "tool" keeps at least this half-length (m) when a shorter tool is set: the
# drawing stays a visible stub while the kinematics take the exact length.
_MIN_TOOL_HALF_LENGTH_M = 1e-4

# Objects the loader looks up by name: kind -> MuJoCo object type (as mink's configuration.py
# maps its frame types), the model's count of that kind.
_KIND_TO_ENUM = {
    "joint": mujoco.mjtObj.mjOBJ_JOINT,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
    "site": mujoco.mjtObj.mjOBJ_SITE,
}
_KIND_TO_COUNT = {"joint": "njnt", "actuator": "nu", "site": "nsite"}


@dataclass(frozen=True, eq=False)
class Machine:
    """A loaded machine: compiled MuJoCo model, its kinematic chain, limits, gains.

    All arrays are read-only, shape ``(5,)`` in the order of `axis_names`, in mm (linear axes)
    and rad (rotary axes).

    Attributes
    ----------
    model : mujoco.MjModel
        The compiled model (SI units), with the tool length set (module docstring).
    model_path, limits_path : Path
        Files the machine was loaded from.
    name : str
        The model file's stem (``trunnion_ac``).
    chain : Chain
        The kinematic chain (`machine_sim.machine.chain`): factors, pole and tilt axes.
    axis_names : tuple of str
        ``("X", "Y", "Z", r1, r2)``, the rotary axes in alphabetical order.
    joint_ids, qpos_adr, dof_adr, actuator_ids : tuple of int
        MuJoCo indices of each axis' joint, its qpos / qvel address and its motor actuator.
    is_linear : ndarray of bool
        True for X, Y, Z.
    travel_min, travel_max : ndarray
        Travel limits from the joint ranges; ``-inf`` / ``+inf`` for an unlimited joint.
    velocity_max, acceleration_max, jerk_max : ndarray
        mm/s, mm/s², mm/s³ (linear) and rad/s, rad/s², rad/s³ (rotary). ASSUMED values.
    kp, kd : ndarray
        Servo gains, N/mm and N s/mm (linear), N m/rad and N m s/rad (rotary). ASSUMED values.
    ff_velocity, ff_acceleration : ndarray
        Feed-forward fractions (1.0 = 100 %), dimensionless.
    force_max : ndarray
        Peak actuator force / torque (N, N m) from the actuators' ``ctrlrange``.
    tool_site_id, workpiece_site_id : int
        MuJoCo site ids of ``tool_tip`` and ``workpiece``.
    model_tool_length_mm : float
        The tool length the model file itself has.
    servo_defaults : ServoSpec
        The limits file's ``[servo]``: the controller a scenario's ``[servo]`` starts from.
    servo_presets : mapping of str to ServoSpec
        The limits file's ``[servo_presets.<name>]``: controllers a scenario names with
        ``[servo] preset`` to start from instead.
    friction_model : str
        The plant's friction: ``"lugre"`` (`friction`, a force in the physics substeps,
        `machine_sim.control.lugre`) or ``"mujoco"`` (the joints' ``frictionloss`` and
        ``damping``); the limits file's ``friction_model``.
    friction : FrictionParams or None
        The feed drives' LuGre friction (`machine_sim.machine.friction_params`): the limits
        file's ``[axes.<axis>.friction]``, else assumed from the joint's ``frictionloss`` and
        ``damping``; None: no LuGre parameters (``friction_model = "mujoco"`` only).
    """

    model: mujoco.MjModel
    model_path: Path
    limits_path: Path
    name: str
    chain: Chain
    axis_names: tuple[str, ...]
    joint_ids: tuple[int, ...]
    qpos_adr: tuple[int, ...]
    dof_adr: tuple[int, ...]
    actuator_ids: tuple[int, ...]
    is_linear: np.ndarray
    travel_min: np.ndarray
    travel_max: np.ndarray
    velocity_max: np.ndarray
    acceleration_max: np.ndarray
    jerk_max: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    ff_velocity: np.ndarray
    ff_acceleration: np.ndarray
    force_max: np.ndarray
    tool_site_id: int
    workpiece_site_id: int
    model_tool_length_mm: float
    servo_defaults: ServoSpec = field(default_factory=ServoSpec)
    servo_presets: Mapping[str, ServoSpec] = field(default_factory=dict)
    friction_model: str = "mujoco"
    friction: FrictionParams | None = None

    def __post_init__(self) -> None:
        freeze_array_fields(self)  # read-only, also when built by `dataclasses.replace`

    @property
    def tool_length_mm(self) -> float:
        """Spindle gauge line (site ``spindle_nose``) to tool tip, along the tool axis."""
        return self.chain.tool_length_mm

    @property
    def pole_half_angle_rad(self) -> float:
        """Cone about the pole axis where path IK blends the pole angle (``docs/kinematics.md``)."""
        return self.chain.pole_half_angle_rad

    @property
    def pole_axis(self) -> int:
        """Index of the pole axis: the rotary axis nearest the workpiece in the chain (C on
        every packaged model)."""
        return self.chain.pole_axis

    @property
    def tilt_axis(self) -> int:
        """Index of the other rotary axis (A or B)."""
        return self.chain.tilt_axis

    @property
    def si_per_unit(self) -> np.ndarray:
        """Factor from internal units to MuJoCo's, shape ``(5,)``: 1e-3 m/mm, 1 rad/rad."""
        return np.where(self.is_linear, 1.0 / MM_PER_M, 1.0)

    def q_to_si(self, q: np.ndarray) -> np.ndarray:
        """Axis values ``(..., 5)`` in mm / rad to MuJoCo joint values in m / rad."""
        return np.asarray(q, dtype=float) * self.si_per_unit

    def q_from_si(self, q_si: np.ndarray) -> np.ndarray:
        """MuJoCo joint values ``(..., 5)`` in m / rad to axis values in mm / rad."""
        return np.asarray(q_si, dtype=float) / self.si_per_unit

    def with_pole_half_angle(self, half_angle_rad: float) -> Machine:
        """The same machine with another pole cone (``[machine] pole_tolerance_deg``)."""
        chain = dataclasses.replace(self.chain, pole_half_angle_rad=float(half_angle_rad))
        return dataclasses.replace(self, chain=chain)

    def with_limits(
        self, velocity_max: np.ndarray, acceleration_max: np.ndarray, jerk_max: np.ndarray
    ) -> Machine:
        """The same machine under other velocity, acceleration and jerk limits ``(5,)`` each
        (mm, rad, s: a controller's settings, `machine_sim.machine.controller_limits`)."""
        given = {"velocity": velocity_max, "acceleration": acceleration_max, "jerk": jerk_max}
        arrays = []
        for kind, values in given.items():
            a = np.array(values, dtype=float)
            if a.shape != self.velocity_max.shape or not np.all(np.isfinite(a) & (a > 0.0)):
                raise PoseInputError(
                    f"{kind} limits {a!r}: expected {len(self.axis_names)} finite values > 0"
                )
            arrays.append(a)
        v, a, j = arrays
        return dataclasses.replace(self, velocity_max=v, acceleration_max=a, jerk_max=j)

    def with_tool_length(self, tool_length_mm: float) -> Machine:
        """The same machine holding a tool of another length (mm, gauge line to tip).

        A copy of the compiled model gets the ``tool_tip`` site moved along the tool axis and
        the geom named ``tool`` (if any) stretched to the new tip; the chain is read again
        from it, so kinematics, simulation and drawing agree."""
        if not (math.isfinite(tool_length_mm) and tool_length_mm > 0.0):
            raise PoseInputError(f"tool_length_mm = {tool_length_mm!r}: expected a length > 0 mm")
        model = copy.deepcopy(self.model)
        shift_m = (self.tool_length_mm - tool_length_mm) / MM_PER_M  # along the tool's +z
        site = self.tool_site_id
        site_z = _quat_z(model.site_quat[site])
        model.site_pos[site] += shift_m * site_z
        _stretch_tool_geom(model, int(model.site_bodyid[site]), site_z, shift_m)
        chain = chain_from_model(model, self.model_path, self.pole_half_angle_rad)
        return dataclasses.replace(self, model=model, chain=chain)


def _quat_z(quat_wxyz: np.ndarray) -> np.ndarray:
    """The z axis of the frame with unit quaternion ``quat_wxyz`` (in its parent's frame)."""
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=float))
    return mat.reshape(3, 3)[:, 2]


def _stretch_tool_geom(
    model: mujoco.MjModel, body: int, z_axis: np.ndarray, shift_m: float
) -> None:
    """Move the tip end of the geom named ``tool`` (a cylinder or capsule along ``z_axis`` in
    ``body``) by ``shift_m`` along the axis; the spindle end stays. Other shapes stay as drawn."""
    geom = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tool"))
    shapes = {int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE)}
    if geom < 0 or int(model.geom_bodyid[geom]) != body or int(model.geom_type[geom]) not in shapes:
        return
    if abs(abs(float(_quat_z(model.geom_quat[geom]) @ z_axis)) - 1.0) > 1e-9:
        return
    half = float(model.geom_size[geom, 1])
    new_half = max(half - 0.5 * shift_m, _MIN_TOOL_HALF_LENGTH_M)
    top = model.geom_pos[geom] + half * z_axis
    model.geom_size[geom, 1] = new_half
    model.geom_pos[geom] = top - new_half * z_axis
    radius = float(model.geom_size[geom, 0])
    capsule = int(model.geom_type[geom]) == int(mujoco.mjtGeom.mjGEOM_CAPSULE)
    model.geom_rbound[geom] = (new_half + radius) if capsule else math.hypot(radius, new_half)


def model_file(name: str | Path | None) -> Path:
    """The MJCF file for ``name``: a packaged model's name (`MODEL_NAMES`, or a packaged limits
    preset such as ``trunnion_ac_linuxcnc``: any ``models/<name>.xml``) or a path."""
    if name is None:
        return DEFAULT_MODEL_PATH
    path = Path(name)
    if path.suffix == "" and (MODEL_DIR / f"{name}.xml").is_file():
        return MODEL_DIR / f"{name}.xml"
    return path


def load_machine(
    path: str | Path | None = None,
    limits_path: str | Path | None = None,
    *,
    tool_length_mm: float | None = None,
) -> Machine:
    """Load an MJCF machine model and its limits file.

    Parameters
    ----------
    path : str or Path, optional
        The MJCF file, or a packaged model's name (`MODEL_NAMES`); default ``trunnion_ac``.
    limits_path : str or Path, optional
        The limits / gains TOML file; default the model path with suffix ``.toml``.
    tool_length_mm : float, optional
        Override the model's tool length (`Machine.with_tool_length`).

    Returns
    -------
    Machine

    Raises
    ------
    ScenarioError
        A file is missing, unreadable or malformed (not XML, not an MJCF model MuJoCo compiles,
        not a valid limits file), or the model is not a 5-axis chain of slides X, Y, Z and two
        hinges from A, B, C. Every message names the file and what was expected.
    """
    model_path = model_file(path)
    limits_file = Path(limits_path) if limits_path is not None else model_path.with_suffix(".toml")
    _check_model_file(model_path)
    model = _compile(model_path)
    site_ids = {name: _named_id(model, "site", name, model_path, _SITES) for name in _SITES}
    if not limits_file.exists():
        raise ScenarioError(
            f"{limits_file}: no such machine limits file; expected a TOML file beside the "
            f"model {model_path.name}, or pass limits_path"
        )
    # The chain first: it names the axes, and the limits file must hold exactly those.
    chain = chain_from_model(model, model_path, math.radians(0.5))
    limits = read_limits(limits_file, chain.axis_names)
    chain = dataclasses.replace(chain, pole_half_angle_rad=limits.pop("pole_half_angle_rad"))
    tables = limits.pop("friction_tables")
    lugre = limits["friction_model"] == "lugre"
    joint_ids = chain.joint_ids
    actuator_ids = tuple(
        _axis_actuator(model, model_path, name, j, chain.axis_names)
        for name, j in zip(chain.axis_names, joint_ids, strict=True)
    )
    force_max = np.array([np.max(np.abs(model.actuator_ctrlrange[a])) for a in actuator_ids])
    machine = Machine(
        model=model,
        model_path=model_path,
        limits_path=limits_file,
        name=model_path.stem,
        chain=chain,
        axis_names=chain.axis_names,
        joint_ids=joint_ids,
        qpos_adr=chain.qpos_adr,
        dof_adr=tuple(int(model.jnt_dofadr[j]) for j in joint_ids),
        actuator_ids=actuator_ids,
        is_linear=readonly(chain.is_linear, dtype=bool),
        travel_min=readonly(chain.travel_min),
        travel_max=readonly(chain.travel_max),
        force_max=readonly(force_max),
        tool_site_id=site_ids["tool_tip"],
        workpiece_site_id=site_ids["workpiece"],
        model_tool_length_mm=chain.tool_length_mm,
        friction=axis_friction(model, chain, tables, str(limits_file), lugre),
        **limits,
    )
    if tool_length_mm is not None:
        machine = machine.with_tool_length(tool_length_mm)
    return machine


# --- the model file -------------------------------------------------------------------------


def _check_model_file(path: Path) -> None:
    """Raise unless ``path`` is a readable, non-empty text file (MuJoCo parses it next)."""
    raw = read_input(path, "machine model", "MJCF XML")
    if not raw.strip():
        raise ScenarioError(f"{path}: the file is empty; expected a machine model (MJCF XML)")


def _compile(path: Path) -> mujoco.MjModel:
    """The compiled model; MuJoCo's parse and compile errors become one-line `ScenarioError`s."""
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as error:
        detail = " ".join(str(error).split())  # MuJoCo's messages span lines
        if detail.startswith("XML parse error"):
            raise ScenarioError(
                f"{path}: not well-formed XML ({detail}); expected an MJCF model"
            ) from None
        raise ScenarioError(
            f"{path}: MuJoCo could not compile the model ({detail}); expected a valid MJCF model"
        ) from None
    _check_finite(model, path)
    return model


# The compiled model's geometry the chain and the servos read, by MuJoCo's object kind: a NaN
# or inf there (MuJoCo compiles it) would surface far downstream, naming the program.
_FINITE_FIELDS = (
    ("body", "body_pos"),
    ("body", "body_quat"),
    ("body", "body_ipos"),
    ("body", "body_iquat"),
    ("body", "body_mass"),
    ("body", "body_inertia"),
    ("joint", "jnt_pos"),
    ("joint", "jnt_axis"),
    ("joint", "jnt_range"),
    ("site", "site_pos"),
    ("site", "site_quat"),
    ("actuator", "actuator_gear"),
    ("actuator", "actuator_ctrlrange"),
    ("dof", "dof_damping"),
    ("dof", "dof_armature"),
    ("dof", "dof_frictionloss"),
)
_KIND_NAME_ENUM = {
    "body": mujoco.mjtObj.mjOBJ_BODY,
    "joint": mujoco.mjtObj.mjOBJ_JOINT,
    "site": mujoco.mjtObj.mjOBJ_SITE,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
}


def _check_finite(model: mujoco.MjModel, path: Path) -> None:
    """Every number of `_FINITE_FIELDS` finite, else a `ScenarioError` naming the object."""
    for kind, field_name in _FINITE_FIELDS:
        values = np.asarray(getattr(model, field_name))
        rows = values.reshape(len(values), -1) if values.size else values.reshape(0, 1)
        bad = np.flatnonzero(~np.all(np.isfinite(rows), axis=1))
        if not len(bad):
            continue
        i = int(bad[0])
        if kind == "dof":
            joint = _object_name(model, "joint", int(model.dof_jntid[i]))
            what = f"the degree of freedom of joint {joint!r}"
        else:
            what = f"{kind} {_object_name(model, kind, i)!r}"
        shown = ", ".join(f"{v:g}" for v in rows[i])
        raise ScenarioError(
            f"{path}: {what}: {field_name} = [{shown}]: expected finite numbers (no NaN or inf)"
        )


def _object_name(model: mujoco.MjModel, kind: str, index: int) -> str:
    name = mujoco.mj_id2name(model, _KIND_NAME_ENUM[kind], index)
    return name if name else f"#{index}"


# --- named objects --------------------------------------------------------------------------


def _named_id(
    model: mujoco.MjModel, kind: str, name: str, path: Path, required: tuple[str, ...]
) -> int:
    """Id of the ``kind`` (joint, actuator, site) called ``name``; the error lists the model's
    names of that kind and the ``required`` ones."""
    obj = _KIND_TO_ENUM[kind]
    object_id = int(mujoco.mj_name2id(model, obj, name))
    if object_id < 0:
        count = int(getattr(model, _KIND_TO_COUNT[kind]))
        names = [mujoco.mj_id2name(model, obj, i) for i in range(count)]
        found = [n for n in names if n] or "none"
        raise ScenarioError(
            f"{path}: no {kind} named {name!r}; expected {kind}s {required}, found {found}"
        )
    return object_id


def _axis_actuator(
    model: mujoco.MjModel, path: Path, name: str, joint_id: int, axis_names: tuple[str, ...]
) -> int:
    """The motor of axis ``name``: an actuator of that name driving its joint with gear 1."""
    actuator_id = _named_id(model, "actuator", name, path, axis_names)
    if (
        model.actuator_trntype[actuator_id] != mujoco.mjtTrn.mjTRN_JOINT
        or model.actuator_trnid[actuator_id, 0] != joint_id
    ):
        raise ScenarioError(
            f"{path}: actuator {name!r} does not drive joint {name!r}; expected one motor per "
            "axis, named after its joint"
        )
    gear = float(model.actuator_gear[actuator_id, 0])
    if not math.isclose(gear, 1.0, rel_tol=0.0, abs_tol=_GEAR_ATOL):
        raise ScenarioError(
            f"{path}: actuator {name!r} has gear {gear}; "
            "expected 1 (ctrl is the joint force / torque)"
        )
    return actuator_id
