"""The closed-form AC-trunnion solver: the reference the general chain solver is tested against.

The pipeline uses `machine_sim.machine.kinematics`, which solves any 5-axis chain
(`general_ik`). This module keeps the specialised solver of the AC trunnion for two jobs: the
tests hold the general solver equal to it to 1e-9 on ``trunnion_ac``, and ``python -m
machine_sim.bench kinematics`` measures the general solver against it. It accepts only a machine
whose axes are X, Y, Z, A, C.

Axis values ``q = (X, Y, Z, A, C)`` are in (mm, mm, mm, rad, rad), shape ``(..., 5)``; tool poses
are tip positions and unit tool axes, or 4x4 frames, in the workpiece frame ``W`` (origin at the
``workpiece`` site, fixed to the C table). A and C are the table's right-handed rotations (ISO
+A', +C'), so the tool axis seen in ``W`` is ``(sin A sin C, sin A cos C, cos A)``.

`forward_kinematics` and `inverse_kinematics` are closed-form, with the two branches
``(A, C)`` and ``(-A, C + pi)``; `inverse_kinematics_path` picks branch and turn count by
continuity and blends C through the pole cone about A = 0 (C² in the path parameter, with a
bounded rate). The frames, sign conventions, forward-kinematics formula, pole rule and its rate
bound are derived in ``docs/kinematics.md``.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from machine_sim._arrays import MM_PER_M
from machine_sim.errors import PoseInputError, ScenarioError, UnreachablePoseError
from machine_sim.machine.model import Machine
from machine_sim.machine.pole_blend import (
    best_change,
    crossing,
    layer_widths,
    one_sided_state,
    quintic_blend,
)
from machine_sim.machine.pose_input import (
    TravelViolation,
    as_path_parameter,
    as_pose,
    as_q,
    require_finite,
)

_AC_AXES = ("X", "Y", "Z", "A", "C")

__all__ = [
    "check_travel",
    "forward_kinematics",
    "forward_kinematics_matrix",
    "inverse_kinematics",
    "inverse_kinematics_path",
    "offsets_mm",
    "travel_violations",
]

# Below this sin A the tool axis' azimuth atan2(kx, ky) is float rounding of a unit vector
# (~1e-16) amplified; holding C there changes the tool axis by < 1e-12 rad.
_EXACT_POLE_SIN = 1e-12
# Axis values within this distance (mm or rad) of a travel limit are accepted: round trips
# through FK and IK move values by ~1e-12, and a pose exactly at the limit is reachable.
_TRAVEL_ATOL = 1e-9
# Show at most this many violations in one error message (all are in `.violations`).
_MAX_LISTED = 20


# --- rotations applied to (..., 3) vectors --------------------------------------------------


def _rotate_x(angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rx(angle) v, right-handed about +x."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack((v[..., 0], c * v[..., 1] - s * v[..., 2], s * v[..., 1] + c * v[..., 2]), -1)


def _rotate_z(angle: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rz(angle) v, right-handed about +z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack((c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]), -1)


# --- input checks ---------------------------------------------------------------------------


# --- forward kinematics ---------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def offsets_mm(machine: Machine) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A-axis point, A-to-C vector, C-to-work-offset vector, tool tip at home; mm in ``M``.

    Read from the compiled model at q = 0 (the joint anchors and the sites; the tool tip is
    where `Machine.with_tool_length` put it)."""
    if machine.axis_names != _AC_AXES:
        raise ScenarioError(
            f"{machine.model_path}: axes {machine.axis_names}; the AC reference solver needs "
            f"{_AC_AXES} (use machine_sim.machine.kinematics for any machine)"
        )
    model, data = machine.model, mujoco.MjData(machine.model)
    mujoco.mj_kinematics(model, data)
    a_mm = data.xanchor[machine.joint_ids[3]] * MM_PER_M
    c_mm = data.xanchor[machine.joint_ids[4]] * MM_PER_M
    work_mm = data.site_xpos[machine.workpiece_site_id] * MM_PER_M
    tip_mm = data.site_xpos[machine.tool_site_id] * MM_PER_M
    return a_mm, c_mm - a_mm, work_mm - c_mm, tip_mm


def forward_kinematics(machine: Machine, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool tip and tool axis in the workpiece frame for axis values ``q``.

    Parameters
    ----------
    machine : Machine
    q : array_like, shape (..., 5)
        Axis values X, Y, Z (mm), A, C (rad).

    Returns
    -------
    tip_in_workpiece_mm : ndarray, shape (..., 3)
    tool_axis_in_workpiece : ndarray, shape (..., 3)
        Unit vectors ``(sin A sin C, sin A cos C, cos A)``.
    """
    q = as_q(q)
    a, a_to_c, c_to_w, tip_home = offsets_mm(machine)
    angle_a, angle_c = q[..., 3], q[..., 4]
    tip_in_machine = tip_home + q[..., :3]
    tip = _rotate_z(-angle_c, _rotate_x(-angle_a, tip_in_machine - a) - a_to_c) - c_to_w
    sin_a = np.sin(angle_a)
    axis = np.stack((sin_a * np.sin(angle_c), sin_a * np.cos(angle_c), np.cos(angle_a)), -1)
    return tip, axis


def forward_kinematics_matrix(machine: Machine, q: np.ndarray) -> np.ndarray:
    """Tool frame in the workpiece frame as homogeneous matrices, shape ``(..., 4, 4)``, mm.

    The rotation is ``Rz(-C) Rx(-A)``: the columns are the non-rotating tool's x, y, z axes
    (parallel to the machine's X, Y, Z) seen from the workpiece. See `forward_kinematics`.
    """
    tip, _ = forward_kinematics(machine, q)
    q = np.asarray(q, dtype=float)
    identity = np.broadcast_to(np.eye(3), (*q.shape[:-1], 3, 3))
    # Rotate each column of the identity: R = Rz(-C) Rx(-A) I, column by column.
    columns = _rotate_z(
        -q[..., 4, None], _rotate_x(-q[..., 3, None], np.swapaxes(identity, -1, -2))
    )
    matrix = np.zeros((*q.shape[:-1], 4, 4))
    matrix[..., :3, :3] = np.swapaxes(columns, -1, -2)
    matrix[..., :3, 3] = tip
    matrix[..., 3, 3] = 1.0
    return matrix


# --- inverse kinematics ---------------------------------------------------------------------


def _tilt_and_azimuth(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A`` of the + branch in [0, pi], its ``C = atan2(kx, ky)``, and ``sin A``; shape (...)."""
    sin_a = np.hypot(axis[..., 0], axis[..., 1])
    return np.arctan2(sin_a, axis[..., 2]), np.arctan2(axis[..., 0], axis[..., 1]), sin_a


def _tilt_for_c(axis: np.ndarray, angle_c: np.ndarray) -> np.ndarray:
    """Signed A that brings the tool axis closest to ``axis`` for a given C (the pole rule)."""
    lean = axis[..., 0] * np.sin(angle_c) + axis[..., 1] * np.cos(angle_c)
    return np.arctan2(lean, axis[..., 2])


def _solve_linear_axes(
    machine: Machine, tip: np.ndarray, angle_a: np.ndarray, angle_c: np.ndarray
) -> np.ndarray:
    """X, Y, Z (mm) that put the tool tip at ``tip`` (in ``W``) for the given A, C."""
    a, a_to_c, c_to_w, tip_home = offsets_mm(machine)
    tip_in_machine = a + _rotate_x(angle_a, a_to_c + _rotate_z(angle_c, tip + c_to_w))
    return tip_in_machine - tip_home


def _finish(
    machine: Machine,
    tip: np.ndarray,
    angle_a: np.ndarray,
    angle_c: np.ndarray,
    check_limits: bool,
    all_violations: bool,
) -> np.ndarray:
    linear = _solve_linear_axes(machine, tip, angle_a, angle_c)
    q = np.concatenate((linear, angle_a[..., None], angle_c[..., None]), axis=-1)
    if check_limits:
        check_travel(machine, q, all_violations=all_violations)
    return q


def _branch_sign(branch: int | None, allow_none: bool) -> int | None:
    if branch is None and allow_none:
        return None
    if branch not in (1, -1):
        choices = "1, -1 or None" if allow_none else "1 or -1"
        raise PoseInputError(f"branch = {branch!r}: expected {choices} (the sign of A)")
    return int(branch)


def inverse_kinematics(
    machine: Machine,
    tool_in_workpiece: np.ndarray,
    tool_axis: np.ndarray | None = None,
    *,
    branch: int = 1,
    c_near_rad: float | np.ndarray = 0.0,
    check_limits: bool = True,
    all_violations: bool = False,
) -> np.ndarray:
    """Axis values for independent tool poses in the workpiece frame (no path continuity).

    The tool's spin about its own axis is ignored: it is not a machine axis.

    Parameters
    ----------
    machine : Machine
    tool_in_workpiece : array_like, shape (..., 3) or (..., 4, 4)
        Tool-tip positions in mm (then `tool_axis` is required), or tool frames in the workpiece
        frame as homogeneous matrices in mm whose z column is the tool axis.
    tool_axis : array_like, shape (..., 3), optional
        Unit tool axes (from the tip into the spindle), broadcast against the positions.
    branch : {1, -1}
        Sign of A. Off the pole both branches reach every reachable tool axis.
    c_near_rad : float or array_like, shape (...)
        C is the solution of the branch nearest this value (choosing C's turn count); at the
        exact pole (``sin A < 1e-12``) C is held at this value.
    check_limits : bool
        Raise `UnreachablePoseError` when an axis value is outside travel.
    all_violations : bool
        Report every travel violation in one error instead of the first.

    Returns
    -------
    q : ndarray, shape (..., 5)
        X, Y, Z (mm), A, C (rad).

    Raises
    ------
    MachineSimError
        Malformed input: wrong shape, NaN or inf, a tool axis that is not a unit vector.
    UnreachablePoseError
        A pose needs an axis value outside travel (names pose index, axis, value and limit).
    """
    sign = _branch_sign(branch, allow_none=False)
    if sign is None:  # pragma: no cover - allow_none=False never returns None
        raise PoseInputError("branch: expected +1 or -1")
    tip, axis = as_pose(tool_in_workpiece, tool_axis)
    c_near = np.asarray(c_near_rad, dtype=float)
    require_finite("c_near_rad", c_near, 0)
    tilt, azimuth, sin_a = _tilt_and_azimuth(axis)
    if sign < 0:
        azimuth = azimuth + np.pi
    angle_c = azimuth + 2.0 * np.pi * np.round((c_near - azimuth) / (2.0 * np.pi))
    pole = sin_a < _EXACT_POLE_SIN
    angle_c = np.where(pole, c_near, angle_c)
    angle_a = np.where(pole, _tilt_for_c(axis, angle_c), sign * tilt)
    return _finish(machine, tip, angle_a, angle_c, check_limits, all_violations)


# --- the pole cone along a path -------------------------------------------------------------
def _blend_cones(
    lam: np.ndarray, c_solved: np.ndarray, solved: np.ndarray, outside: np.ndarray
) -> np.ndarray:
    """C along (B, N) paths: ``c_solved`` where solved, the quintic blend in each pole cone,
    the turn count after each cone re-chosen (``docs/kinematics.md``). Paths entirely in the
    pole are returned unchanged."""
    n = lam.shape[-1]
    inside = ~solved
    starts = inside & ~np.pad(inside[:, :-1], ((0, 0), (1, 0)))
    ends = inside & ~np.pad(inside[:, 1:], ((0, 0), (0, 1)))
    path, first = np.nonzero(starts)
    _, last = np.nonzero(ends)
    if path.size == 0:
        return c_solved
    index = np.arange(n)
    # Lengths of the solved runs next to each cone (the one-sided stencils stay inside them).
    unsolved_before = np.maximum.accumulate(np.where(inside, index, -1), axis=-1)
    unsolved_after = np.flip(
        np.minimum.accumulate(np.flip(np.where(inside, index, n), -1), axis=-1), -1
    )
    entered = first > 0
    leaves = last < n - 1
    left = np.zeros((path.size, 3))
    right = np.zeros((path.size, 3))
    lam_left = lam[path, first]
    lam_right = lam[path, last]
    e, x = np.flatnonzero(entered), np.flatnonzero(leaves)
    lam_left[e] = crossing(lam, outside, path[e], first[e] - 1, outside_at_lo=True)
    lam_right[x] = crossing(lam, outside, path[x], last[x], outside_at_lo=False)
    before = first[e] - 1
    left[e] = one_sided_state(
        lam,
        c_solved,
        path[e],
        before,
        -1,
        before - unsolved_before[path[e], before],
        lam_left[e],
    )
    after = last[x] + 1
    right[x] = one_sided_state(
        lam, c_solved, path[x], after, 1, unsolved_after[path[x], after] - after, lam_right[x]
    )
    # A path starting (ending) in a cone holds there: the other end's value (set below, after
    # the turns), zero derivatives.
    lam_left[~entered] = lam[path[~entered], 0]
    lam_right[~leaves] = lam[path[~leaves], n - 1]
    width = lam_right - lam_left

    # Turn count after each crossed cone: C + m pi nearest the L2-optimal change Δ*
    # (docs/kinematics.md, the blend, step 3).
    through = entered & leaves
    layers = layer_widths(width, left, right)
    change = best_change(width, left, right, layers)
    turns = np.where(through, np.round((change - (right[:, 0] - left[:, 0])) / np.pi), 0.0)
    impulse = np.zeros_like(c_solved)
    np.add.at(impulse, (path[through], last[through] + 1), np.pi * turns[through])
    shift = np.cumsum(impulse, axis=-1)
    angle_c = c_solved + shift
    left[:, 0] += shift[path, np.maximum(first - 1, 0)]
    right[:, 0] += shift[path, np.minimum(last + 1, n - 1)]
    right[~leaves, 0] = left[~leaves, 0]
    left[~entered, 0] = right[~entered, 0]

    run = np.cumsum(starts.ravel())[inside.ravel()] - 1  # the cone of each pole sample
    rows, cols = np.nonzero(inside)
    safe_width = np.where(width > 0.0, width, 1.0)[run]
    t = np.clip((lam[rows, cols] - lam_left[run]) / safe_width, 0.0, 1.0)
    angle_c[rows, cols] = quintic_blend(
        t, width[run], left[run], right[run], (layers[0][run], layers[1][run])
    )
    return angle_c


def inverse_kinematics_path(
    machine: Machine,
    tool_in_workpiece: np.ndarray,
    tool_axis: np.ndarray | None = None,
    *,
    c_start_rad: float = 0.0,
    branch: int | None = None,
    pole_half_angle_rad: float | None = None,
    path_parameter: np.ndarray | None = None,
    check_limits: bool = True,
    all_violations: bool = False,
) -> np.ndarray:
    """Axis values along tool paths, continuous in A and C (branch and turns by continuity).

    The path runs along the last leading axis (``N``); further leading axes are independent
    paths. The tool's spin about its own axis is ignored: it is not a machine axis. See
    ``docs/kinematics.md`` for the pole rule and the continuity rule.

    Parameters
    ----------
    machine : Machine
    tool_in_workpiece : array_like, shape (..., N, 3) or (..., N, 4, 4)
        Tool-tip positions in mm with `tool_axis`, or homogeneous tool frames in mm.
    tool_axis : array_like, shape (..., N, 3), optional
        Unit tool axes.
    c_start_rad : float
        The first sample solved outside the pole cone takes the candidate C nearest this value
        (this fixes the turn count and, unless `branch` is given, the branch).
    branch : {None, 1, -1}
        Force the sign of A at that first sample; later samples follow by continuity.
    pole_half_angle_rad : float, optional
        Half-angle of the pole cone; default the machine's ``pole_half_angle_rad``.
    path_parameter : array_like, shape (..., N), optional
        Strictly increasing values λ along each path (the path parameter σ, arc length, time)
        in which C's blend through the pole cone is defined; broadcast against the paths.
        Default the sample index. Give it when the same path is solved at several samplings:
        C(λ) is then the same (``docs/kinematics.md``).
    check_limits, all_violations : bool
        As in `inverse_kinematics`.

    Returns
    -------
    q : ndarray, shape (..., N, 5)
        X, Y, Z (mm), A, C (rad); C is unwrapped (may exceed one turn).

    Raises
    ------
    MachineSimError
        Malformed input (shape, NaN or inf, non-unit tool axis, bad option).
    UnreachablePoseError
        A sample needs an axis value outside travel.
    """
    sign = _branch_sign(branch, allow_none=True)
    half_angle = machine.pole_half_angle_rad if pole_half_angle_rad is None else pole_half_angle_rad
    if not (np.isfinite(half_angle) and 0.0 <= half_angle < np.pi / 4):
        raise PoseInputError(f"pole_half_angle_rad = {half_angle!r}: expected 0 <= value < pi/4")
    if not np.isfinite(c_start_rad):
        raise PoseInputError(f"c_start_rad = {c_start_rad!r}: expected a finite angle")
    tip, axis = as_pose(tool_in_workpiece, tool_axis)
    if tip.ndim < 2:
        raise PoseInputError(f"tool path: shape {tip.shape}; expected (..., N, 3) samples")

    tilt, azimuth, sin_a = _tilt_and_azimuth(axis)
    solved = (tilt >= half_angle) & (sin_a >= _EXACT_POLE_SIN)
    n = azimuth.shape[-1]
    index = np.arange(n)
    # For each sample, the last solved sample at or before it.
    before = np.maximum.accumulate(np.where(solved, index, -1), axis=-1)
    first = np.argmax(solved, axis=-1)[..., None]
    held = np.where(before < 0, first, before)

    # Candidates C_raw + m pi; unwrapping with period pi picks the one nearest the predecessor.
    # Pole samples repeat the entry azimuth, so the cone is crossed in one unwrap step.
    unwrapped = np.unwrap(np.take_along_axis(azimuth, held, axis=-1), period=np.pi, axis=-1)
    start = unwrapped[..., :1]
    if sign is None:
        turns = np.round((c_start_rad - start) / np.pi)
    else:
        parity = 0.0 if sign > 0 else 1.0
        turns = 2.0 * np.round((c_start_rad - start - parity * np.pi) / (2.0 * np.pi)) + parity
    c_solved = unwrapped + turns * np.pi  # at pole samples: C on entering the cone

    # Pole samples: the quintic blend in λ between the cone's entry and exit states.
    lam = as_path_parameter(path_parameter, azimuth.shape)
    flat = (-1, n)
    angle_c = _blend_cones(
        lam.reshape(flat),
        c_solved.reshape(flat),
        solved.reshape(flat),
        (np.cos(half_angle) - axis[..., 2]).reshape(flat),
    ).reshape(azimuth.shape)
    angle_c = np.where(solved.any(axis=-1, keepdims=True), angle_c, c_start_rad)

    odd = np.round((angle_c - azimuth) / np.pi) % 2 == 1
    angle_a = np.where(solved, np.where(odd, -tilt, tilt), _tilt_for_c(axis, angle_c))
    return _finish(machine, tip, angle_a, angle_c, check_limits, all_violations)


# --- travel limits --------------------------------------------------------------------------


def travel_violations(machine: Machine, q: np.ndarray) -> list[TravelViolation]:
    """Every axis value of ``q`` (shape ``(..., 5)``) outside travel, in pose then axis order."""
    q = as_q(q)
    below = q < machine.travel_min - _TRAVEL_ATOL
    above = q > machine.travel_max + _TRAVEL_ATOL
    violations = []
    for *index, axis in np.argwhere(below | above):
        value = float(q[(*index, axis)])
        limit = machine.travel_min[axis] if below[(*index, axis)] else machine.travel_max[axis]
        violations.append(
            TravelViolation(tuple(int(i) for i in index), _AC_AXES[axis], value, float(limit))
        )
    return violations


def check_travel(machine: Machine, q: np.ndarray, *, all_violations: bool = False) -> None:
    """Raise `UnreachablePoseError` if any axis value of ``q`` (``(..., 5)``) is outside travel.

    The message names the pose index, axis, value and limit of the first violation, or of every
    violation (up to 20 listed) with ``all_violations=True``; the error's ``violations``
    attribute holds them all as `TravelViolation`.
    """
    q = as_q(q)
    outside = (q < machine.travel_min - _TRAVEL_ATOL) | (q > machine.travel_max + _TRAVEL_ATOL)
    if not np.any(outside):
        return
    if all_violations:
        violations = travel_violations(machine, q)
        lines = [v.describe() for v in violations[:_MAX_LISTED]]
        if len(violations) > _MAX_LISTED:
            lines.append(f"... and {len(violations) - _MAX_LISTED} more")
        message = f"{len(violations)} axis values outside travel:\n  " + "\n  ".join(lines)
    else:
        *index, axis = (int(i) for i in np.argwhere(outside)[0])
        value = float(q[(*index, axis)])
        below = value < machine.travel_min[axis]
        limit = float(machine.travel_min[axis] if below else machine.travel_max[axis])
        violations = [TravelViolation(tuple(index), _AC_AXES[axis], value, limit)]
        message = violations[0].describe() + " (the first pose outside travel)"
    raise UnreachablePoseError(message, violations)
