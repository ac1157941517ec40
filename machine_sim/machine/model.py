"""The machine: an MJCF AC-trunnion mill and its limits file, loaded into one `Machine` value.

`load_machine` compiles ``models/trunnion_ac.xml`` with MuJoCo and reads ``trunnion_ac.toml``
beside it. Everything the kinematics needs - the A pivot, the C axis position, the work offset,
the tool tip and the tool length - is read from the compiled model at q = 0, never typed in twice.
The loader also checks that the model has the structure the analytic kinematics assumes (an
orthogonal AC trunnion with axis-aligned frames) and says what it found when it does not.

Units: inside `Machine` lengths are mm and angles rad (the model and MuJoCo are SI; `q_to_si` and
`q_from_si` convert). Axis values are ordered ``("X", "Y", "Z", "A", "C")`` everywhere.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from machine_sim._paths import MODEL_DIR
from machine_sim.errors import MachineSimError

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

# Keys of one [axes.<name>] table: (key, factor to internal units mm / rad / N / N m).
_MM_PER_M = 1e3
_LINEAR_KEYS = {
    "velocity_mm_s": ("velocity_max", 1.0),
    "acceleration_mm_s2": ("acceleration_max", 1.0),
    "jerk_mm_s3": ("jerk_max", 1.0),
    "kp_N_per_m": ("kp", 1.0 / _MM_PER_M),  # -> N/mm
    "kd_N_s_per_m": ("kd", 1.0 / _MM_PER_M),  # -> N s/mm
    "ff_velocity": ("ff_velocity", 1.0),
    "ff_acceleration": ("ff_acceleration", 1.0),
}
_DEG = math.pi / 180.0
_ROTARY_KEYS = {
    "velocity_deg_s": ("velocity_max", _DEG),
    "acceleration_deg_s2": ("acceleration_max", _DEG),
    "jerk_deg_s3": ("jerk_max", _DEG),
    "kp_N_m_per_rad": ("kp", 1.0),
    "kd_N_m_s_per_rad": ("kd", 1.0),
    "ff_velocity": ("ff_velocity", 1.0),
    "ff_acceleration": ("ff_acceleration", 1.0),
}
_TOP_REQUIRED = {"axes", "kinematics"}
_TOP_OPTIONAL = {"status"}
_KINEMATICS_KEYS = {"pole_half_angle_deg"}


def _readonly(values: Any) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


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

    @property
    def si_per_unit(self) -> np.ndarray:
        """Factor from internal units to MuJoCo's, shape ``(5,)``: 1e-3 m/mm, 1 rad/rad."""
        return np.where(self.is_linear, 1.0 / _MM_PER_M, 1.0)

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
    MachineSimError
        A file is missing or malformed, or the model lacks the structure of an AC trunnion.
    """
    model_path = Path(path) if path is not None else DEFAULT_MODEL_PATH
    limits_file = Path(limits_path) if limits_path is not None else model_path.with_suffix(".toml")
    if not model_path.is_file():
        raise MachineSimError(f"machine model not found: {model_path} (expected an MJCF file)")
    if not limits_file.is_file():
        raise MachineSimError(
            f"machine limits file not found: {limits_file} (expected a TOML file beside the "
            f"model {model_path.name}, or pass limits_path)"
        )
    try:
        model = mujoco.MjModel.from_xml_path(str(model_path))
    except ValueError as error:
        raise MachineSimError(
            f"{model_path}: MuJoCo could not compile the model: {error}"
        ) from None

    joint_ids = tuple(_joint_id(model, model_path, name) for name in MACHINE_AXES)
    actuator_ids = tuple(
        _actuator_id(model, model_path, name, j)
        for name, j in zip(MACHINE_AXES, joint_ids, strict=True)
    )
    site_ids = {name: _site_id(model, model_path, name) for name in _SITES}
    geometry = _read_geometry(model, model_path, joint_ids, site_ids)

    is_linear = np.array([name in _LINEAR for name in MACHINE_AXES])
    scale = np.where(is_linear, _MM_PER_M, 1.0)
    limited = np.array([bool(model.jnt_limited[j]) for j in joint_ids])
    ranges = np.array([model.jnt_range[j] for j in joint_ids]) * scale[:, None]
    travel_min = np.where(limited, ranges[:, 0], -np.inf)
    travel_max = np.where(limited, ranges[:, 1], np.inf)
    force_max = np.array([np.max(np.abs(model.actuator_ctrlrange[a])) for a in actuator_ids])

    limits = _read_limits(limits_file)

    return Machine(
        model=model,
        model_path=model_path,
        limits_path=limits_file,
        axis_names=MACHINE_AXES,
        joint_ids=joint_ids,
        qpos_adr=tuple(int(model.jnt_qposadr[j]) for j in joint_ids),
        dof_adr=tuple(int(model.jnt_dofadr[j]) for j in joint_ids),
        actuator_ids=actuator_ids,
        is_linear=_readonly(is_linear).astype(bool),
        travel_min=_readonly(travel_min),
        travel_max=_readonly(travel_max),
        force_max=_readonly(force_max),
        tool_site_id=site_ids["tool_tip"],
        workpiece_site_id=site_ids["workpiece"],
        **geometry,
        **limits,
    )


def _joint_id(model: mujoco.MjModel, path: Path, name: str) -> int:
    joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if joint_id < 0:
        found = [model.joint(i).name for i in range(model.njnt)]
        raise MachineSimError(
            f"{path}: no joint named {name!r}; expected joints {MACHINE_AXES}, found {found}"
        )
    expected = mujoco.mjtJoint.mjJNT_SLIDE if name in _LINEAR else mujoco.mjtJoint.mjJNT_HINGE
    if model.jnt_type[joint_id] != expected:
        raise MachineSimError(
            f"{path}: joint {name!r} is of type {mujoco.mjtJoint(model.jnt_type[joint_id]).name}; "
            f"expected {expected.name}"
        )
    return joint_id


def _actuator_id(model: mujoco.MjModel, path: Path, name: str, joint_id: int) -> int:
    for actuator_id in range(model.nu):
        if (
            model.actuator_trntype[actuator_id] == mujoco.mjtTrn.mjTRN_JOINT
            and model.actuator_trnid[actuator_id, 0] == joint_id
        ):
            gear = float(model.actuator_gear[actuator_id, 0])
            if not math.isclose(gear, 1.0, rel_tol=0.0, abs_tol=1e-12):
                raise MachineSimError(
                    f"{path}: actuator on joint {name!r} has gear {gear}; "
                    "expected 1 (ctrl is the joint force / torque)"
                )
            return actuator_id
    raise MachineSimError(f"{path}: no actuator drives joint {name!r}; expected one motor per axis")


def _site_id(model: mujoco.MjModel, path: Path, name: str) -> int:
    site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site_id < 0:
        found = [model.site(i).name for i in range(model.nsite)]
        raise MachineSimError(
            f"{path}: no site named {name!r}; expected sites {_SITES}, found {found}"
        )
    return site_id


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

    for name, joint_id in axes.items():
        found = data.xaxis[joint_id]
        if not np.allclose(found, _AXIS_DIRECTIONS[name], rtol=0.0, atol=_STRUCTURE_ATOL):
            raise MachineSimError(
                f"{path}: joint {name!r} has axis {np.round(found, 12).tolist()} in the machine "
                f"frame at q = 0; the AC-trunnion kinematics expect {list(_AXIS_DIRECTIONS[name])}"
            )
    for name in ("tool_tip", "workpiece"):
        found = data.site_xmat[site_ids[name]].reshape(3, 3)
        if not np.allclose(found, np.eye(3), rtol=0.0, atol=_STRUCTURE_ATOL):
            raise MachineSimError(
                f"{path}: site {name!r} is rotated at q = 0 (xmat {np.round(found, 6).tolist()}); "
                "expected its axes parallel to the machine axes"
            )

    tool_chain = _ancestors(model, int(model.site_bodyid[site_ids["tool_tip"]]))
    table_chain = _ancestors(model, int(model.site_bodyid[site_ids["workpiece"]]))
    for name, joint_id in axes.items():
        body_id = int(model.jnt_bodyid[joint_id])
        in_tool, in_table = body_id in tool_chain, body_id in table_chain
        if (in_tool, in_table) != (name in _LINEAR, name not in _LINEAR):
            carrier = "tool" if name in _LINEAR else "workpiece"
            raise MachineSimError(
                f"{path}: joint {name!r} must move only the {carrier} chain "
                f"(moves tool: {in_tool}, moves workpiece: {in_table})"
            )
    a_body, c_body = int(model.jnt_bodyid[axes["A"]]), int(model.jnt_bodyid[axes["C"]])
    if a_body not in _ancestors(model, c_body):
        raise MachineSimError(
            f"{path}: the C table must be carried by the A cradle (C on top of A)"
        )
    if model.body_jntnum[c_body] != 1 or any(
        model.body_jntnum[b] for b in table_chain - _ancestors(model, c_body) - {c_body}
    ):
        raise MachineSimError(f"{path}: unexpected extra joints in the workpiece chain")
    if (
        len([j for j in range(model.njnt) if int(model.jnt_bodyid[j]) in tool_chain | table_chain])
        != 5
    ):
        raise MachineSimError(
            f"{path}: the tool and workpiece chains must hold exactly the joints {MACHINE_AXES}"
        )

    tool_tip = data.site_xpos[site_ids["tool_tip"]] * _MM_PER_M
    nose = data.site_xpos[site_ids["spindle_nose"]] * _MM_PER_M
    tool_length_mm = float(nose[2] - tool_tip[2])
    if not np.allclose(nose[:2], tool_tip[:2], rtol=0.0, atol=1e-6) or tool_length_mm <= 0.0:
        raise MachineSimError(
            f"{path}: site 'spindle_nose' {nose.tolist()} mm must lie above 'tool_tip' "
            f"{tool_tip.tolist()} mm on the tool axis"
        )
    return {
        "a_pivot_mm": _readonly(data.xanchor[axes["A"]] * _MM_PER_M),
        "c_pivot_mm": _readonly(data.xanchor[axes["C"]] * _MM_PER_M),
        "workpiece_origin_mm": _readonly(data.site_xpos[site_ids["workpiece"]] * _MM_PER_M),
        "tool_tip_home_mm": _readonly(tool_tip),
        "tool_length_mm": tool_length_mm,
    }


def _number(
    path: Path, key: str, value: Any, *, minimum: float = 0.0, strict: bool = True
) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > minimum if strict else value >= minimum)
    if not ok:
        relation = ">" if strict else ">="
        raise MachineSimError(
            f"{path}: {key} = {value!r}: expected a finite number {relation} {minimum}"
        )
    return float(value)


def _check_keys(
    path: Path,
    where: str,
    found: set[str],
    required: set[str],
    optional: frozenset[str] = frozenset(),
) -> None:
    valid = required | optional
    extra = sorted(found - valid)
    if extra:
        raise MachineSimError(
            f"{path}: {where}: unknown key(s) {extra}; valid keys are {sorted(valid)}"
        )
    missing = sorted(required - found)
    if missing:
        raise MachineSimError(f"{path}: {where}: missing key(s) {missing}")


def _table(path: Path, where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise MachineSimError(f"{path}: {where} = {value!r}: expected a table")
    return value


def _read_limits(path: Path) -> dict[str, Any]:
    """Per-axis limits and gains in internal units, keyed by `Machine` field name."""
    try:
        with path.open("rb") as stream:
            document = tomllib.load(stream)
    except tomllib.TOMLDecodeError as error:
        raise MachineSimError(f"{path}: not valid TOML: {error}") from None
    _check_keys(path, "top level", set(document), _TOP_REQUIRED, frozenset(_TOP_OPTIONAL))
    axes = _table(path, "[axes]", document["axes"])
    _check_keys(path, "[axes]", set(axes), set(MACHINE_AXES))

    columns: dict[str, list[float]] = {}
    for name in MACHINE_AXES:
        table = _table(path, f"[axes.{name}]", axes[name])
        keys = _LINEAR_KEYS if name in _LINEAR else _ROTARY_KEYS
        _check_keys(path, f"[axes.{name}]", set(table), set(keys))
        for key, (field, factor) in keys.items():
            # Feed-forward fractions may be 0 (feed-forward off); limits and gains must be > 0.
            value = _number(path, f"[axes.{name}] {key}", table[key], strict=field[:3] != "ff_")
            columns.setdefault(field, []).append(value * factor)

    kinematics = _table(path, "[kinematics]", document["kinematics"])
    _check_keys(path, "[kinematics]", set(kinematics), _KINEMATICS_KEYS)
    pole_deg = _number(path, "[kinematics] pole_half_angle_deg", kinematics["pole_half_angle_deg"])
    if pole_deg >= 45.0:
        # Beyond 45 deg the "pole" would swallow ordinary 5-axis work; it is a singularity cone.
        raise MachineSimError(
            f"{path}: [kinematics] pole_half_angle_deg = {pole_deg}: expected < 45"
        )
    result: dict[str, Any] = {field: _readonly(values) for field, values in columns.items()}
    result["pole_half_angle_rad"] = math.radians(pole_deg)
    return result
