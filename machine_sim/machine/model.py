"""The machine: an MJCF AC-trunnion mill and its limits file, loaded into one `Machine` value.

`load_machine` compiles ``models/trunnion_ac.xml`` with MuJoCo and reads ``trunnion_ac.toml``
beside it (its schema is `machine_sim.machine.limits`). Everything the kinematics needs - the A
pivot, the C axis position, the work offset, the tool tip and the tool length - is read from the
compiled model at q = 0, never typed in twice. The loader also checks that the model has the
structure the analytic kinematics assumes (an orthogonal AC trunnion with axis-aligned frames)
and says what it found when it does not. Every problem with either file is a `ScenarioError`
that names the file and what was expected.

Units: inside `Machine` lengths are mm and angles rad (the model and MuJoCo are SI; `q_to_si` and
`q_from_si` convert). Axis values are ordered ``("X", "Y", "Z", "A", "C")`` everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from machine_sim._arrays import MM_PER_M, freeze_array_fields, readonly
from machine_sim._paths import MODEL_DIR
from machine_sim._validate import read_input
from machine_sim.errors import ScenarioError
from machine_sim.machine.limits import read_limits

__all__ = ["DEFAULT_MODEL_PATH", "MACHINE_AXES", "Machine", "load_machine"]

MACHINE_AXES: tuple[str, ...] = ("X", "Y", "Z", "A", "C")
"""Machine axes in the order of every ``(..., 5)`` axis-value array."""

DEFAULT_MODEL_PATH = MODEL_DIR / "trunnion_ac.xml"
"""The packaged model, resolved relative to the repository (works with ``pip install -e .``)."""

_LINEAR = ("X", "Y", "Z")
# Joint axis each machine axis must have in the machine (world) frame at q = 0.
_AXIS_DIRECTIONS = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1), "A": (1, 0, 0), "C": (0, 0, 1)}
_SITES = ("tool_tip", "spindle_nose", "workpiece")
# Structure checks compare unit vectors / rotation matrices computed by MuJoCo in float64; a model
# written with exact axes gives errors ~1e-16, so 1e-9 only rejects genuinely different geometry.
_STRUCTURE_ATOL = 1e-9
# The spindle nose must lie on the tool axis through the tip: the sites' positions are typed in
# mm to a micrometre at most, so 1e-6 mm only rejects a genuinely offset nose.
_TOOL_AXIS_ATOL_MM = 1e-6
# Actuator gear must be 1 (ctrl is the joint force / torque); gears are typed exactly.
_GEAR_ATOL = 1e-12

# Objects the loader looks up by name: kind -> MuJoCo object type (as mink's configuration.py
# maps its frame types), the model's count of that kind, and the names the machine requires.
_KIND_TO_ENUM = {
    "joint": mujoco.mjtObj.mjOBJ_JOINT,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
    "site": mujoco.mjtObj.mjOBJ_SITE,
}
_KIND_TO_COUNT = {"joint": "njnt", "actuator": "nu", "site": "nsite"}
_REQUIRED_NAMES = {"joint": MACHINE_AXES, "actuator": MACHINE_AXES, "site": _SITES}


@dataclass(frozen=True, eq=False)
class Machine:
    """A loaded machine: compiled MuJoCo model, axis bookkeeping, limits, gains and offsets.

    All arrays are read-only, shape ``(5,)`` in axis order X, Y, Z, A, C unless stated, in mm
    (linear axes) and rad (rotary axes). Offsets are ``(3,)`` points in the machine (MuJoCo world)
    frame at q = 0, in mm.

    Attributes
    ----------
    model : mujoco.MjModel
        The compiled model (SI units).
    model_path, limits_path : Path
        Files the machine was loaded from.
    axis_names : tuple of str
        ``("X", "Y", "Z", "A", "C")``.
    joint_ids, qpos_adr, dof_adr, actuator_ids : tuple of int
        MuJoCo indices of each axis' joint, its qpos / qvel address and its motor actuator.
    is_linear : ndarray of bool
        True for X, Y, Z.
    travel_min, travel_max : ndarray
        Travel limits from the joint ranges; ``-inf`` / ``+inf`` for an unlimited joint (C).
    velocity_max, acceleration_max, jerk_max : ndarray
        mm/s, mm/s², mm/s³ (linear) and rad/s, rad/s², rad/s³ (rotary). ASSUMED values.
    kp, kd : ndarray
        Servo gains, N/mm and N s/mm (linear), N m/rad and N m s/rad (rotary). ASSUMED values.
    ff_velocity, ff_acceleration : ndarray
        Feed-forward fractions (1.0 = 100 %), dimensionless.
    force_max : ndarray
        Peak actuator force / torque (N, N m) from the actuators' ``ctrlrange``.
    a_pivot_mm : ndarray
        A point on the A axis (the A joint anchor).
    c_pivot_mm : ndarray
        A point on the C axis at A = 0 (the C joint anchor).
    workpiece_origin_mm : ndarray
        The work offset (site ``workpiece``) at A = C = 0.
    tool_tip_home_mm : ndarray
        The tool tip (site ``tool_tip``) at X = Y = Z = 0.
    tool_length_mm : float
        Spindle gauge line (site ``spindle_nose``) to tool tip, along the tool axis.
    pole_half_angle_rad : float
        Cone about the C axis where path IK ramps C instead of solving it (see kinematics).
    tool_site_id, workpiece_site_id : int
        MuJoCo site ids of ``tool_tip`` and ``workpiece``.
    """

    model: mujoco.MjModel
    model_path: Path
    limits_path: Path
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
    a_pivot_mm: np.ndarray
    c_pivot_mm: np.ndarray
    workpiece_origin_mm: np.ndarray
    tool_tip_home_mm: np.ndarray
    tool_length_mm: float
    pole_half_angle_rad: float
    tool_site_id: int
    workpiece_site_id: int

    def __post_init__(self) -> None:
        freeze_array_fields(self)  # read-only, also when built by `dataclasses.replace`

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


def load_machine(path: str | Path | None = None, limits_path: str | Path | None = None) -> Machine:
    """Load an MJCF machine model and its limits file.

    Parameters
    ----------
    path : str or Path, optional
        The MJCF file; default the packaged ``models/trunnion_ac.xml``.
    limits_path : str or Path, optional
        The limits / gains TOML file; default the model path with suffix ``.toml``.

    Returns
    -------
    Machine

    Raises
    ------
    ScenarioError
        A file is missing, unreadable or malformed (not XML, not an MJCF model MuJoCo compiles,
        not a valid limits file), or the model lacks the structure of an AC trunnion. Every
        message names the file and what was expected.
    """
    model_path = Path(path) if path is not None else DEFAULT_MODEL_PATH
    limits_file = Path(limits_path) if limits_path is not None else model_path.with_suffix(".toml")
    _check_model_file(model_path)
    model = _compile(model_path)

    joint_ids = tuple(_axis_joint(model, model_path, name) for name in MACHINE_AXES)
    actuator_ids = tuple(
        _axis_actuator(model, model_path, name, j)
        for name, j in zip(MACHINE_AXES, joint_ids, strict=True)
    )
    site_ids = {name: _named_id(model, "site", name, model_path) for name in _SITES}
    geometry = _read_geometry(model, model_path, joint_ids, site_ids)

    is_linear = np.array([name in _LINEAR for name in MACHINE_AXES])
    scale = np.where(is_linear, MM_PER_M, 1.0)
    limited = np.array([bool(model.jnt_limited[j]) for j in joint_ids])
    ranges = np.array([model.jnt_range[j] for j in joint_ids]) * scale[:, None]
    travel_min = np.where(limited, ranges[:, 0], -np.inf)
    travel_max = np.where(limited, ranges[:, 1], np.inf)
    force_max = np.array([np.max(np.abs(model.actuator_ctrlrange[a])) for a in actuator_ids])

    if not limits_file.exists():
        raise ScenarioError(
            f"{limits_file}: no such machine limits file; expected a TOML file beside the "
            f"model {model_path.name}, or pass limits_path"
        )
    limits = read_limits(limits_file, MACHINE_AXES)

    return Machine(
        model=model,
        model_path=model_path,
        limits_path=limits_file,
        axis_names=MACHINE_AXES,
        joint_ids=joint_ids,
        qpos_adr=tuple(int(model.jnt_qposadr[j]) for j in joint_ids),
        dof_adr=tuple(int(model.jnt_dofadr[j]) for j in joint_ids),
        actuator_ids=actuator_ids,
        is_linear=readonly(is_linear, dtype=bool),
        travel_min=readonly(travel_min),
        travel_max=readonly(travel_max),
        force_max=readonly(force_max),
        tool_site_id=site_ids["tool_tip"],
        workpiece_site_id=site_ids["workpiece"],
        **geometry,
        **limits,
    )


# --- the model file -------------------------------------------------------------------------


def _check_model_file(path: Path) -> None:
    """Raise unless ``path`` is a readable, non-empty text file (MuJoCo parses it next)."""
    raw = read_input(path, "machine model", "MJCF XML")
    if not raw.strip():
        raise ScenarioError(f"{path}: the file is empty; expected a machine model (MJCF XML)")


def _compile(path: Path) -> mujoco.MjModel:
    """The compiled model; MuJoCo's parse and compile errors become one-line `ScenarioError`s."""
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as error:
        detail = " ".join(str(error).split())  # MuJoCo's messages span lines
        if detail.startswith("XML parse error"):
            raise ScenarioError(
                f"{path}: not well-formed XML ({detail}); expected an MJCF model"
            ) from None
        raise ScenarioError(
            f"{path}: MuJoCo could not compile the model ({detail}); expected a valid MJCF model"
        ) from None


# --- named objects --------------------------------------------------------------------------


def _named_id(model: mujoco.MjModel, kind: str, name: str, path: Path) -> int:
    """Id of the ``kind`` (joint, actuator, site) called ``name``; the error lists the model's
    names of that kind."""
    obj = _KIND_TO_ENUM[kind]
    object_id = int(mujoco.mj_name2id(model, obj, name))
    if object_id < 0:
        count = int(getattr(model, _KIND_TO_COUNT[kind]))
        names = [mujoco.mj_id2name(model, obj, i) for i in range(count)]
        found = [n for n in names if n] or "none"
        raise ScenarioError(
            f"{path}: no {kind} named {name!r}; expected {kind}s {_REQUIRED_NAMES[kind]}, "
            f"found {found}"
        )
    return object_id


def _axis_joint(model: mujoco.MjModel, path: Path, name: str) -> int:
    """The joint of axis ``name``: a slide for X, Y, Z and a hinge for A, C."""
    joint_id = _named_id(model, "joint", name, path)
    expected = mujoco.mjtJoint.mjJNT_SLIDE if name in _LINEAR else mujoco.mjtJoint.mjJNT_HINGE
    if model.jnt_type[joint_id] != expected:
        raise ScenarioError(
            f"{path}: joint {name!r} is of type {mujoco.mjtJoint(model.jnt_type[joint_id]).name}; "
            f"expected {expected.name}"
        )
    return joint_id


def _axis_actuator(model: mujoco.MjModel, path: Path, name: str, joint_id: int) -> int:
    """The motor of axis ``name``: an actuator of that name driving its joint with gear 1."""
    actuator_id = _named_id(model, "actuator", name, path)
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


# --- structure and offsets ------------------------------------------------------------------


def _ancestors(model: mujoco.MjModel, body_id: int) -> set[int]:
    bodies = set()
    while body_id > 0:
        bodies.add(body_id)
        body_id = int(model.body_parentid[body_id])
    return bodies


def _read_geometry(
    model: mujoco.MjModel, path: Path, joint_ids: tuple[int, ...], site_ids: dict[str, int]
) -> dict[str, Any]:
    """Offsets in mm at q = 0, after checking the chain structure the analytic IK assumes."""
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)
    axes = dict(zip(MACHINE_AXES, joint_ids, strict=True))
    _check_frames(data, path, axes, site_ids)
    _check_chains(model, path, axes, site_ids)

    tool_tip = data.site_xpos[site_ids["tool_tip"]] * MM_PER_M
    nose = data.site_xpos[site_ids["spindle_nose"]] * MM_PER_M
    tool_length_mm = float(nose[2] - tool_tip[2])
    on_axis = np.allclose(nose[:2], tool_tip[:2], rtol=0.0, atol=_TOOL_AXIS_ATOL_MM)
    if not on_axis or tool_length_mm <= 0.0:
        raise ScenarioError(
            f"{path}: site 'spindle_nose' {nose.tolist()} mm must lie above 'tool_tip' "
            f"{tool_tip.tolist()} mm on the tool axis"
        )
    return {
        "a_pivot_mm": readonly(data.xanchor[axes["A"]] * MM_PER_M),
        "c_pivot_mm": readonly(data.xanchor[axes["C"]] * MM_PER_M),
        "workpiece_origin_mm": readonly(data.site_xpos[site_ids["workpiece"]] * MM_PER_M),
        "tool_tip_home_mm": readonly(tool_tip),
        "tool_length_mm": tool_length_mm,
    }


def _check_frames(
    data: mujoco.MjData, path: Path, axes: dict[str, int], site_ids: dict[str, int]
) -> None:
    """Joint axes along the machine axes and the tool and work sites unrotated, at q = 0."""
    for name, joint_id in axes.items():
        found = data.xaxis[joint_id]
        if not np.allclose(found, _AXIS_DIRECTIONS[name], rtol=0.0, atol=_STRUCTURE_ATOL):
            raise ScenarioError(
                f"{path}: joint {name!r} has axis {np.round(found, 12).tolist()} in the machine "
                f"frame at q = 0; the AC-trunnion kinematics expect {list(_AXIS_DIRECTIONS[name])}"
            )
    for name in ("tool_tip", "workpiece"):
        found = data.site_xmat[site_ids[name]].reshape(3, 3)
        if not np.allclose(found, np.eye(3), rtol=0.0, atol=_STRUCTURE_ATOL):
            raise ScenarioError(
                f"{path}: site {name!r} is rotated at q = 0 (xmat {np.round(found, 6).tolist()}); "
                "expected its axes parallel to the machine axes"
            )


def _check_chains(
    model: mujoco.MjModel, path: Path, axes: dict[str, int], site_ids: dict[str, int]
) -> None:
    """X, Y, Z carry the tool; A then C (on top of A) carry the workpiece; no other joints."""
    tool_chain = _ancestors(model, int(model.site_bodyid[site_ids["tool_tip"]]))
    table_chain = _ancestors(model, int(model.site_bodyid[site_ids["workpiece"]]))
    for name, joint_id in axes.items():
        body_id = int(model.jnt_bodyid[joint_id])
        in_tool, in_table = body_id in tool_chain, body_id in table_chain
        if (in_tool, in_table) != (name in _LINEAR, name not in _LINEAR):
            carrier = "tool" if name in _LINEAR else "workpiece"
            raise ScenarioError(
                f"{path}: joint {name!r} must move only the {carrier} chain "
                f"(moves tool: {in_tool}, moves workpiece: {in_table})"
            )
    a_body, c_body = int(model.jnt_bodyid[axes["A"]]), int(model.jnt_bodyid[axes["C"]])
    if a_body not in _ancestors(model, c_body):
        raise ScenarioError(f"{path}: the C table must be carried by the A cradle (C on top of A)")
    if model.body_jntnum[c_body] != 1 or any(
        model.body_jntnum[b] for b in table_chain - _ancestors(model, c_body) - {c_body}
    ):
        raise ScenarioError(f"{path}: unexpected extra joints in the workpiece chain")
    chains = tool_chain | table_chain
    if sum(int(model.jnt_bodyid[j]) in chains for j in range(model.njnt)) != len(MACHINE_AXES):
        raise ScenarioError(
            f"{path}: the tool and workpiece chains must hold exactly the joints {MACHINE_AXES}"
        )
