"""Any 5-axis machine from its compiled MJCF: the kinematic chain, forward kinematics, Jacobian.

The machine is the chain from the ``workpiece`` site up to the world and down to the
``tool_tip`` site, through three slide joints named X, Y, Z and two hinge joints named two of
A, B, C, with any axis directions and anchors, on the table side, the head side or one on each.
Everything is read from the compiled model at q = 0 (`mujoco.mj_kinematics`: ``data.xaxis``,
``data.xanchor``, the sites' frames); nothing is typed in twice.

Frames and order (``docs/general_kinematics.md``):

* ``W0`` is the workpiece frame at q = 0; the chain is stored in it. The tool pose in the
  workpiece frame is the product of exponentials (Brockett; Murray, Li & Sastry 1994, §3.2)

      tool_in_W(q) = A_1(q) A_2(q) ... A_5(q) tool_home,

  with the workpiece-side joints first, from the workpiece site up (each with its axis negated:
  the table's motion seen from the table is the inverse motion), then the head-side joints from
  the world down. A hinge factor is an eq. (14) rotation about its line, a slide an eq. (11)
  translation; in g4 the product is composed right to left (``(Q * R).apply(p)`` applies Q
  first).
* Axis values ``q`` are ``(..., 5)`` in the order `Chain.axis_names`: X, Y, Z (mm), then the two
  rotary axes in alphabetical order (rad): ``X Y Z A C``, ``X Y Z B C``. Each axis value is its
  MuJoCo joint value (mm instead of m): the sign conventions are the model's own joint axes.
* The *pole axis* is the rotary factor nearest the workpiece (leftmost): where the tool axis is
  along it, its angle is undetermined. The other is the *tilt axis*.

`forward_kinematics` composes the factors in g4 (measured 9.6 µs a pose on 1e5 poses).
Inverse kinematics and the Jacobian use `tool_pose_vector` / `_chain_points`, the same product
applied to vectors with Rodrigues' formula (0.33 µs a pose, 29 times faster; the IK benchmark
needs it); the tests hold both to 1e-9 mm and 1e-12 rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import g4
from machine_sim._arrays import MM_PER_M, freeze_array_fields
from machine_sim._paths import MODEL_DIR
from machine_sim._validate import read_toml
from machine_sim.errors import PoseInputError, ScenarioError
from machine_sim.machine.pose_input import as_q
from machine_sim.machine.subproblems import rotate

__all__ = [
    "MODEL_NAMES",
    "Chain",
    "chain_from_model",
    "forward_kinematics",
    "forward_kinematics_matrix",
    "jacobian",
    "jacobian_condition",
    "load_chain",
    "tool_pose_vector",
]

MODEL_NAMES = ("trunnion_ac", "trunnion_bc", "nutating_b45", "head_table_bc", "head_head")
"""The packaged machine models (``models/<name>.xml`` with ``<name>.toml`` beside)."""

_LINEAR = ("X", "Y", "Z")
_ROTARY = ("A", "B", "C")
_SITES = ("tool_tip", "spindle_nose", "workpiece")
_TYPE_NAMES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}
# Default pole cone when the limits file has no [kinematics] table (the AC model's value).
_DEFAULT_POLE_DEG = 0.5
# Rotary axes this close to parallel (|cos| above 1 - 1e-9, i.e. within 45 µrad) do not span
# two degrees of freedom of the tool axis: subproblem 2 divides by 1 - cos².
_PARALLEL_ATOL = 1e-9
# The three slides must span space: |det| of their unit directions above this.
_SPAN_ATOL = 1e-9
# The spindle nose must lie on the tool axis through the tip (sites typed to a micrometre).
_TOOL_AXIS_ATOL_MM = 1e-6


@dataclass(frozen=True, eq=False)
class Chain:
    """The kinematic chain of a 5-axis machine, in the workpiece frame at q = 0 (mm, rad).

    Attributes
    ----------
    model_path : Path
    axis_names : tuple of str
        ``("X", "Y", "Z", r1, r2)``, the rotary axes in alphabetical order.
    joint_ids, qpos_adr : tuple of int
        MuJoCo joint id and qpos address of each axis.
    is_linear, on_table, continuous : ndarray of bool, shape (5,)
        Slide; carries the workpiece (else the tool); rotary without a range below one turn.
    travel_min, travel_max : ndarray, shape (5,)
        Joint ranges in mm / rad; -inf / +inf where unlimited.
    order : tuple of int
        Axis index of each factor A_1 ... A_5 of the product (module docstring).
    direction, point : ndarray, shape (5, 3)
        Each factor's unit direction (negated on the table side) and a point on its line (mm;
        zero for slides), in ``W0``.
    tool_home : ndarray, shape (4, 4)
        The ``tool_tip`` site's frame in ``W0`` at q = 0 (its z is the tool axis), mm.
    tool_length_mm : float
        ``spindle_nose`` to ``tool_tip`` along the tool axis.
    pole_half_angle_rad : float
        Cone about the pole axis where path IK blends the pole angle (`general_ik`).
    """

    model_path: Path
    axis_names: tuple[str, ...]
    joint_ids: tuple[int, ...]
    qpos_adr: tuple[int, ...]
    is_linear: np.ndarray
    on_table: np.ndarray
    continuous: np.ndarray
    travel_min: np.ndarray
    travel_max: np.ndarray
    order: tuple[int, ...]
    direction: np.ndarray
    point: np.ndarray
    tool_home: np.ndarray
    tool_length_mm: float
    pole_half_angle_rad: float

    def __post_init__(self) -> None:
        freeze_array_fields(self)

    @property
    def rotary_factors(self) -> tuple[int, int]:
        """Positions in `order` of the pole factor and the tilt factor."""
        first, second = (i for i, axis in enumerate(self.order) if not self.is_linear[axis])
        return first, second

    @property
    def pole_axis(self) -> int:
        """Axis index of the pole axis (the rotary factor nearest the workpiece)."""
        return self.order[self.rotary_factors[0]]

    @property
    def tilt_axis(self) -> int:
        """Axis index of the other rotary axis."""
        return self.order[self.rotary_factors[1]]

    @property
    def tool_axis_home(self) -> np.ndarray:
        """Tool axis in ``W0`` at q = 0, shape (3,)."""
        return self.tool_home[:3, 2]

    def q_to_si(self, q: np.ndarray) -> np.ndarray:
        """Axis values (mm, rad) to MuJoCo joint values (m, rad), shape (..., 5)."""
        return np.asarray(q, dtype=float) * np.where(self.is_linear, 1.0 / MM_PER_M, 1.0)


# --- loading --------------------------------------------------------------------------------


def load_chain(
    path: str | Path,
    limits_path: str | Path | None = None,
    *,
    pole_half_angle_rad: float | None = None,
) -> Chain:
    """The chain of the MJCF model at ``path`` (or a packaged model's name, `MODEL_NAMES`).

    The pole half-angle is the limits file's ``[kinematics] pole_half_angle_deg`` (default the
    model path with suffix ``.toml``; 0.5 deg if that file or table is absent), unless given.

    Raises
    ------
    ScenarioError
        The model does not compile, or is not a 5-axis chain of this kind (says what it found).
    """
    model_path = Path(path)
    if not model_path.suffix and not model_path.exists():
        model_path = MODEL_DIR / f"{model_path.name}.xml"
    try:
        model = mujoco.MjModel.from_xml_path(str(model_path))
    except ValueError as error:
        detail = " ".join(str(error).split())
        raise ScenarioError(
            f"{model_path}: MuJoCo could not load the model ({detail}); expected an MJCF "
            f"machine model, or one of {MODEL_NAMES}"
        ) from None
    if pole_half_angle_rad is None:
        limits = Path(limits_path) if limits_path is not None else model_path.with_suffix(".toml")
        degrees = _DEFAULT_POLE_DEG
        if limits.exists():
            degrees = (
                read_toml(limits, "machine limits")
                .get("kinematics", {})
                .get("pole_half_angle_deg", _DEFAULT_POLE_DEG)
            )
        pole_half_angle_rad = math.radians(float(degrees))
    return chain_from_model(model, model_path, pole_half_angle_rad)


def _describe_joints(model: mujoco.MjModel, tool: set[int], table: set[int]) -> str:
    """``X (slide, tool side), A (hinge, table side), spin (hinge, off the chain)``."""
    parts = []
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
        body = int(model.jnt_bodyid[j])
        side = {
            (True, False): "tool side",
            (False, True): "table side",
            (True, True): "moves both",
        }.get((body in tool, body in table), "off the chain")
        parts.append(f"{name} ({_TYPE_NAMES.get(int(model.jnt_type[j]), '?')}, {side})")
    return ", ".join(parts) or "no joints"


def _ancestors(model: mujoco.MjModel, body_id: int) -> list[int]:
    """Bodies from ``body_id`` up to (not including) the world, leaf first."""
    bodies = []
    while body_id > 0:
        bodies.append(body_id)
        body_id = int(model.body_parentid[body_id])
    return bodies


def _chain_joints(model: mujoco.MjModel, bodies: list[int]) -> list[int]:
    """Joints of ``bodies`` (leaf first) in order from the world down."""
    joints: list[int] = []
    for body in reversed(bodies):
        start, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        joints.extend(range(start, start + count))
    return joints


def _site(model: mujoco.MjModel, path: Path, name: str) -> int:
    site = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name))
    if site < 0:
        found = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)]
        raise ScenarioError(
            f"{path}: no site named {name!r}; expected sites {_SITES}, found {found}"
        )
    return site


def _axis_joints(
    model: mujoco.MjModel, path: Path, tool: list[int], table: list[int]
) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """Axis names and joint ids, after checking the chain holds exactly X, Y, Z and two of
    A, B, C of the right types; the error describes every joint found."""
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j): j for j in range(model.njnt)}
    rotary = tuple(r for r in _ROTARY if r in names)
    axis_names = (*_LINEAR, *rotary)
    on_chain = set(tool) ^ set(table)
    wanted = {2: _LINEAR, 3: rotary}
    ok = (
        len(rotary) == 2
        and all(n in names for n in _LINEAR)
        and all(int(model.jnt_type[names[n]]) == t for t, group in wanted.items() for n in group)
        and on_chain == {names[n] for n in axis_names}
        and not set(tool) & set(table)
    )
    if not ok:
        tool_bodies = {int(model.jnt_bodyid[j]) for j in tool}
        table_bodies = {int(model.jnt_bodyid[j]) for j in table}
        raise ScenarioError(
            f"{path}: not a 5-axis machine chain: expected slide joints X, Y, Z and hinge joints "
            "named two of A, B, C, each moving either the tool (site 'tool_tip') or the "
            "workpiece (site 'workpiece'), and no other joints on those chains; found "
            f"{_describe_joints(model, tool_bodies, table_bodies)}"
        )
    return axis_names, tuple(names[n] for n in axis_names)


def chain_from_model(model: mujoco.MjModel, path: str | Path, pole_half_angle_rad: float) -> Chain:
    """The chain of a compiled model (``path`` only names it in errors). See `load_chain`."""
    path = Path(path)
    sites = {name: _site(model, path, name) for name in _SITES}
    tool = _chain_joints(model, _ancestors(model, int(model.site_bodyid[sites["tool_tip"]])))
    table = _chain_joints(model, _ancestors(model, int(model.site_bodyid[sites["workpiece"]])))
    axis_names, joint_ids = _axis_joints(model, path, tool, table)
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    mujoco.mj_kinematics(model, data)

    work_rot = data.site_xmat[sites["workpiece"]].reshape(3, 3)
    work_pos = data.site_xpos[sites["workpiece"]] * MM_PER_M

    def in_w0(x_mm: np.ndarray) -> np.ndarray:
        return work_rot.T @ (x_mm - work_pos)

    factors = [*(j for j in reversed(table)), *tool]  # A_1 ... A_5 (module docstring)
    order = tuple(joint_ids.index(j) for j in factors)
    is_linear = np.array([name in _LINEAR for name in axis_names])
    sign = np.array([-1.0 if j in table else 1.0 for j in factors])
    direction = np.array([work_rot.T @ data.xaxis[j] for j in factors]) * sign[:, None]
    point = np.array(
        [
            np.zeros(3) if is_linear[a] else in_w0(data.xanchor[j] * MM_PER_M)
            for a, j in zip(order, factors, strict=True)
        ]
    )
    tool_home = np.eye(4)
    tool_home[:3, :3] = work_rot.T @ data.site_xmat[sites["tool_tip"]].reshape(3, 3)
    tool_home[:3, 3] = in_w0(data.site_xpos[sites["tool_tip"]] * MM_PER_M)
    nose = in_w0(data.site_xpos[sites["spindle_nose"]] * MM_PER_M) - tool_home[:3, 3]
    tool_length = float(nose @ tool_home[:3, 2])
    if (
        tool_length <= 0.0
        or np.linalg.norm(nose - tool_length * tool_home[:3, 2]) > _TOOL_AXIS_ATOL_MM
    ):
        raise ScenarioError(
            f"{path}: site 'spindle_nose' must lie on the tool axis (+z of site 'tool_tip') "
            f"above the tip; found it at {np.round(nose, 6).tolist()} mm from the tip"
        )

    scale = np.where(is_linear, MM_PER_M, 1.0)
    limited = np.array([bool(model.jnt_limited[j]) for j in joint_ids])
    ranges = np.array([model.jnt_range[j] for j in joint_ids]) * scale[:, None]
    continuous = ~is_linear & (~limited | (ranges[:, 1] - ranges[:, 0] >= 2.0 * np.pi))
    chain = Chain(
        model_path=path,
        axis_names=axis_names,
        joint_ids=joint_ids,
        qpos_adr=tuple(int(model.jnt_qposadr[j]) for j in joint_ids),
        is_linear=is_linear,
        on_table=np.array([j in table for j in joint_ids]),
        continuous=continuous,
        travel_min=np.where(limited, ranges[:, 0], -np.inf),
        travel_max=np.where(limited, ranges[:, 1], np.inf),
        order=order,
        direction=direction,
        point=point,
        tool_home=tool_home,
        tool_length_mm=tool_length,
        pole_half_angle_rad=float(pole_half_angle_rad),
    )
    _check_geometry(chain, path)
    return chain


def _check_geometry(chain: Chain, path: Path) -> None:
    """The slides span space, the rotary axes are not parallel, and the tilt axis tilts."""
    slides = np.array([chain.direction[i] for i, a in enumerate(chain.order) if chain.is_linear[a]])
    first, second = chain.rotary_factors
    u1, u2 = chain.direction[first], chain.direction[second]
    names = chain.axis_names
    if abs(np.linalg.det(slides)) < _SPAN_ATOL:
        raise ScenarioError(
            f"{path}: the slides X, Y, Z do not span space (directions {slides.round(6).tolist()})"
        )
    if abs(u1 @ u2) > 1.0 - _PARALLEL_ATOL:
        raise ScenarioError(
            f"{path}: rotary axes {names[chain.pole_axis]} and {names[chain.tilt_axis]} are "
            "parallel; expected two independent rotary axes"
        )
    if abs(u2 @ chain.tool_axis_home) > 1.0 - _PARALLEL_ATOL:
        raise ScenarioError(
            f"{path}: the tool axis at q = 0 lies along rotary axis {names[chain.tilt_axis]}, "
            "which then cannot tilt it"
        )


# --- forward kinematics ---------------------------------------------------------------------


def _factor(chain: Chain, i: int, value: np.ndarray) -> g4.Element:
    """Factor A_i as a g4 element: eq. (11) for a slide, eq. (14) for a hinge."""
    if chain.is_linear[chain.order[i]]:
        return g4.translation(value, chain.direction[i])
    return g4.rotation(value, chain.point[i], chain.direction[i])


def forward_kinematics_matrix(chain: Chain, q: np.ndarray) -> np.ndarray:
    """The tool frame (site ``tool_tip``) in the workpiece frame, shape (..., 4, 4), mm.

    Composed in g4: S = tool_home * A_5 * ... * A_1 (applied left to right), read back with
    ``as_matrix``. Its z column is the tool axis.
    """
    q = as_q(q)
    element = g4.from_matrix(chain.tool_home)
    for i in reversed(range(5)):
        element = element * _factor(chain, i, q[..., chain.order[i]])
    return element.leading().as_matrix()


def forward_kinematics(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool tip (mm) and unit tool axis in the workpiece frame, shapes (..., 3), composed in g4."""
    frame = forward_kinematics_matrix(chain, q)
    return frame[..., :3, 3], frame[..., :3, 2]


def _chain_points(
    chain: Chain, q: np.ndarray, x: np.ndarray, directions: np.ndarray | None = None, upto: int = 0
) -> tuple[np.ndarray, np.ndarray | None]:
    """Points ``x`` (and free vectors ``directions``) moved by A_{upto+1} ... A_5 applied right
    to left: the vector form of the product (Rodrigues' formula), shapes (..., 3)."""
    for i in reversed(range(upto, 5)):
        value = q[..., chain.order[i]]
        if chain.is_linear[chain.order[i]]:
            x = x + value[..., None] * chain.direction[i]
        else:
            x = rotate(chain.direction[i], value, x, chain.point[i])
            if directions is not None:
                directions = rotate(chain.direction[i], value, directions)
    return x, directions


# --- Jacobian -------------------------------------------------------------------------------


def jacobian(chain: Chain, q: np.ndarray) -> np.ndarray:
    """Spatial Jacobian of the tool in the workpiece frame, shape (..., 6, 5).

    Column ``j`` is the derivative with respect to axis ``j`` (mm or rad): rows 0–2 the tool tip's
    velocity (mm per unit), rows 3–5 the angular velocity ω (rad per unit) of the tool in ``W``.
    The tool axis moves as dk/dq_j = ω_j × k. Closed form: factor i's line, carried by the
    factors to its left, is the column's screw axis (MLS eq. 3.55).
    """
    q = as_q(q)
    tip = _tip(chain, q)
    out = np.zeros((*q.shape[:-1], 6, 5))
    for i in range(5):
        a = chain.order[i]
        point, direction = _left_carry(chain, q, i)
        if chain.is_linear[a]:
            out[..., :3, a] = direction
        else:
            out[..., :3, a] = np.cross(direction, tip - point)
            out[..., 3:, a] = direction
    return out


def _tip(chain: Chain, q: np.ndarray) -> np.ndarray:
    """Tool tip in ``W`` by the vector form, shape (..., 3)."""
    return _chain_points(chain, q, np.broadcast_to(chain.tool_home[:3, 3], (*q.shape[:-1], 3)))[0]


def tool_pose_vector(chain: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool tip and tool axis in ``W`` by the vector form (Rodrigues), shapes (..., 3); equal
    to `forward_kinematics` to rounding, about 50 times faster."""
    q = as_q(q)
    shape = (*q.shape[:-1], 3)
    tip, axis = _chain_points(
        chain,
        q,
        np.broadcast_to(chain.tool_home[:3, 3], shape),
        np.broadcast_to(chain.tool_axis_home, shape),
    )
    if axis is None:  # pragma: no cover - directions were given
        raise PoseInputError("internal: no tool axis")
    return tip, axis


def _left_carry(chain: Chain, q: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Factor i's point and direction moved by A_1 ... A_{i-1}, shapes (..., 3)."""
    shape = q.shape[:-1]
    point = np.broadcast_to(chain.point[i], (*shape, 3))
    direction = np.broadcast_to(chain.direction[i], (*shape, 3))
    for k in reversed(range(i)):
        value = q[..., chain.order[k]]
        if chain.is_linear[chain.order[k]]:
            point = point + value[..., None] * chain.direction[k]
        else:
            point = rotate(chain.direction[k], value, point, chain.point[k])
            direction = rotate(chain.direction[k], value, direction)
    return point, direction


def jacobian_condition(chain: Chain, q: np.ndarray, length_mm: float | None = None) -> np.ndarray:
    """Condition number of the 5x5 map from axis rates to (tip velocity, tool-axis rate).

    The tool-axis rate ω × k has two components in the plane normal to k; they are scaled by
    ``length_mm`` (default the tool length) so that both blocks are in mm. Shape (...); inf at
    a singularity (the pole: the pole axis does not move the tool axis).
    """
    q = as_q(q)
    jac = jacobian(chain, q)
    _, k = tool_pose_vector(chain, q)
    length = chain.tool_length_mm if length_mm is None else length_mm
    helper = np.where(np.abs(k[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = np.cross(k, helper)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(k, e1)
    rate = np.cross(np.swapaxes(jac[..., 3:, :], -1, -2), k[..., None, :])  # (..., 5, 3)
    square = np.concatenate(
        (
            jac[..., :3, :],
            length * np.einsum("...ji,...i->...j", rate, e1)[..., None, :],
            length * np.einsum("...ji,...i->...j", rate, e2)[..., None, :],
        ),
        axis=-2,
    )
    sigma = np.linalg.svd(square, compute_uv=False)
    with np.errstate(divide="ignore"):
        return np.where(sigma[..., -1] > 0.0, sigma[..., 0] / sigma[..., -1], np.inf)
