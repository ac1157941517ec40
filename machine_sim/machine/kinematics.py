"""Analytic kinematics of the AC-trunnion mill: tool pose in the workpiece frame <-> axis values.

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

from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import first_nonfinite
from machine_sim.errors import PoseInputError, UnreachablePoseError
from machine_sim.machine.model import MACHINE_AXES, Machine

__all__ = [
    "TravelViolation",
    "check_travel",
    "forward_kinematics",
    "forward_kinematics_matrix",
    "inverse_kinematics",
    "inverse_kinematics_path",
    "travel_violations",
]

# Below this sin A the tool axis' azimuth atan2(kx, ky) is float rounding of a unit vector
# (~1e-16) amplified; holding C there changes the tool axis by < 1e-12 rad.
_EXACT_POLE_SIN = 1e-12
# A tool axis must be a unit vector to this tolerance before it is renormalised: normals and
# rotation matrices from float64 (or float32) code are unit to ~1e-7, while an un-normalised
# r_u x r_v is off by far more and is a caller's mistake.
_UNIT_ATOL = 1e-6
# Bottom row of a homogeneous matrix must be (0, 0, 0, 1) to this tolerance.
_HOMOGENEOUS_ATOL = 1e-9
# Axis values within this distance (mm or rad) of a travel limit are accepted: round trips
# through FK and IK move values by ~1e-12, and a pose exactly at the limit is reachable.
_TRAVEL_ATOL = 1e-9
# Show at most this many violations in one error message (all are in `.violations`).
_MAX_LISTED = 20


@dataclass(frozen=True)
class TravelViolation:
    """One axis value outside travel: pose index (into the leading shape), axis, value, limit."""

    index: tuple[int, ...]
    axis: str
    value: float
    limit: float

    def describe(self) -> str:
        """One line: ``pose 12: axis A = 2.3562 rad (135.000 deg) is above its limit ...``."""
        where = _pose_label(self.index)
        relation = "above" if self.value > self.limit else "below"
        if self.axis in ("A", "C"):
            value = f"{self.value:+.6f} rad ({np.degrees(self.value):+.3f} deg)"
            limit = f"{self.limit:+.6f} rad ({np.degrees(self.limit):+.3f} deg)"
        else:
            value, limit = f"{self.value:+.6f} mm", f"{self.limit:+.6f} mm"
        return f"{where}: axis {self.axis} = {value} is {relation} its travel limit {limit}"


def _pose_label(index: tuple[int, ...]) -> str:
    """``pose 12`` for a path index, ``pose (2, 12)`` for a batch of paths, ``the pose`` alone."""
    if not index:
        return "the pose"
    return f"pose {index[0]}" if len(index) == 1 else f"pose {index}"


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


def _require_finite(name: str, array: np.ndarray, item_ndim: int) -> None:
    """Raise naming the first pose whose entries are NaN or infinite."""
    index = first_nonfinite(array, item_ndim)
    if index is not None:
        raise PoseInputError(
            f"{name}: {_pose_label(index)} contains NaN or inf: "
            f"{array[index].tolist()}; expected finite values"
        )


def _as_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim < 1 or q.shape[-1] != 5:
        raise PoseInputError(f"q: shape {q.shape}; expected (..., 5) axis values X, Y, Z, A, C")
    _require_finite("q", q, 1)
    return q


def _as_pose(
    tool_in_workpiece: np.ndarray, tool_axis: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Tip positions ``(..., 3)`` mm and unit tool axes ``(..., 3)``, checked and broadcast."""
    pose = np.asarray(tool_in_workpiece, dtype=float)
    if tool_axis is None:
        if pose.ndim < 2 or pose.shape[-2:] != (4, 4):
            raise PoseInputError(
                f"tool_in_workpiece: shape {pose.shape} without tool_axis; expected (..., 4, 4) "
                "homogeneous matrices, or (..., 3) tip positions together with tool_axis"
            )
        _require_finite("tool_in_workpiece", pose, 2)
        bottom = pose[..., 3, :]
        if not np.allclose(bottom, (0.0, 0.0, 0.0, 1.0), rtol=0.0, atol=_HOMOGENEOUS_ATOL):
            index = tuple(np.argwhere(np.abs(bottom - (0, 0, 0, 1)).max(-1) > _HOMOGENEOUS_ATOL)[0])
            raise PoseInputError(
                f"tool_in_workpiece: {_pose_label(index)}: bottom row {bottom[index].tolist()}; "
                "expected [0, 0, 0, 1]"
            )
        position, axis = pose[..., :3, 3], pose[..., :3, 2]
        axis_name = "tool_in_workpiece z column"
    else:
        axis = np.asarray(tool_axis, dtype=float)
        for name, array in (("tool_in_workpiece", pose), ("tool_axis", axis)):
            if array.ndim < 1 or array.shape[-1] != 3:
                raise PoseInputError(f"{name}: shape {array.shape}; expected (..., 3)")
        _require_finite("tool_in_workpiece", pose, 1)
        _require_finite("tool_axis", axis, 1)
        try:
            position, axis = np.broadcast_arrays(pose, axis)
        except ValueError:
            raise PoseInputError(
                f"tool_in_workpiece {pose.shape} and tool_axis {axis.shape} do not broadcast"
            ) from None
        axis_name = "tool_axis"
    norm = np.linalg.norm(axis, axis=-1)
    off = np.abs(norm - 1.0) > _UNIT_ATOL
    if np.any(off):
        index = tuple(int(i) for i in np.argwhere(off)[0])
        raise PoseInputError(
            f"{axis_name}: {_pose_label(index)}: length {norm[index]:.9g}; expected a unit vector "
            f"(within {_UNIT_ATOL})"
        )
    return position, axis / norm[..., None]


# --- forward kinematics ---------------------------------------------------------------------


def _offsets(machine: Machine) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A-axis point, A-to-C vector, C-to-work-offset vector, tool tip at home; mm in ``M``."""
    a = machine.a_pivot_mm
    return (
        a,
        machine.c_pivot_mm - a,
        machine.workpiece_origin_mm - machine.c_pivot_mm,
        machine.tool_tip_home_mm,
    )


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
    q = _as_q(q)
    a, a_to_c, c_to_w, tip_home = _offsets(machine)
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
    a, a_to_c, c_to_w, tip_home = _offsets(machine)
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
    tip, axis = _as_pose(tool_in_workpiece, tool_axis)
    c_near = np.asarray(c_near_rad, dtype=float)
    _require_finite("c_near_rad", c_near, 0)
    tilt, azimuth, sin_a = _tilt_and_azimuth(axis)
    if sign < 0:
        azimuth = azimuth + np.pi
    angle_c = azimuth + 2.0 * np.pi * np.round((c_near - azimuth) / (2.0 * np.pi))
    pole = sin_a < _EXACT_POLE_SIN
    angle_c = np.where(pole, c_near, angle_c)
    angle_a = np.where(pole, _tilt_for_c(axis, angle_c), sign * tilt)
    return _finish(machine, tip, angle_a, angle_c, check_limits, all_violations)


# --- the pole cone along a path -------------------------------------------------------------

# Points of the one-sided stencil that estimates C, dC/dλ and d²C/dλ² just outside a cone:
# the cubic through 4 solved samples is exact for cubics, so its value is 4th-, its slope 3rd-
# and its curvature 2nd-order accurate in the sample spacing.
_STENCIL = 4
# Bisection steps locating a cone boundary inside its bracketing sample interval: 2**-64 of the
# interval is below float64 resolution of λ.
_BISECTIONS = 64


def _as_path_parameter(path_parameter: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
    """λ along each path, broadcast to ``shape`` = (..., N); default the sample index."""
    n = shape[-1]
    if path_parameter is None:
        return np.broadcast_to(np.arange(n, dtype=float), shape)
    lam = np.asarray(path_parameter, dtype=float)
    if lam.ndim < 1 or lam.shape[-1] != n:
        raise PoseInputError(
            f"path_parameter: shape {lam.shape}; expected (..., {n}), one value per sample of "
            f"the paths of shape {shape}"
        )
    try:
        lam = np.broadcast_to(lam, shape)
    except ValueError:
        raise PoseInputError(
            f"path_parameter: shape {lam.shape} does not broadcast to the paths' shape {shape}"
        ) from None
    _require_finite("path_parameter", lam, 0)
    not_increasing = ~(np.diff(lam, axis=-1) > 0.0)
    if np.any(not_increasing):
        *path, i = (int(j) for j in np.argwhere(not_increasing)[0])
        where = _pose_label((*path, i + 1))
        raise PoseInputError(
            f"path_parameter: {where}: {float(lam[(*path, i + 1)])!r} after "
            f"{float(lam[(*path, i)])!r}; expected strictly increasing values along the path"
        )
    return lam


def _local_polynomial(
    lam: np.ndarray, values: np.ndarray, at: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``p`` of the polynomial through ``(lam, values)`` (shape (R, K)) in powers
    of ``(λ - at) / scale``, and the ``scale``; shapes (R, K) and (R,)."""
    u = lam - at[:, None]
    scale = np.max(np.abs(u), axis=-1)
    scale = np.where(scale > 0.0, scale, 1.0)
    u = u / scale[:, None]
    vandermonde = u[..., None] ** np.arange(lam.shape[-1])
    return np.linalg.solve(vandermonde, values[..., None])[..., 0], scale


def _state_at(lam: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Value, first and second λ-derivative at ``at`` of the polynomial through the K nodes
    ``(lam, values)`` (shape (R, K), K <= 4); shape (R, 3). K = 1 gives zero derivatives."""
    state = np.zeros((len(at), 3))
    k = lam.shape[-1]
    p, scale = _local_polynomial(lam, values, at)
    state[:, 0] = p[:, 0]
    if k > 1:
        state[:, 1] = p[:, 1] / scale
    if k > 2:
        state[:, 2] = 2.0 * p[:, 2] / scale**2
    return state


def _one_sided_state(
    lam: np.ndarray,
    c: np.ndarray,
    path: np.ndarray,
    edge: np.ndarray,
    step: int,
    available: np.ndarray,
    at: np.ndarray,
) -> np.ndarray:
    """C's state (value, dC/dλ, d²C/dλ²) at ``at`` from the solved samples ``edge``,
    ``edge + step``, ... (at most `_STENCIL`, at most ``available``); shape (R, 3)."""
    state = np.zeros((len(edge), 3))
    count = np.minimum(available, _STENCIL)
    for k in np.unique(count):  # at most _STENCIL groups
        rows = np.flatnonzero(count == k)
        nodes = edge[rows, None] + step * np.arange(k)
        state[rows] = _state_at(lam[path[rows, None], nodes], c[path[rows, None], nodes], at[rows])
    return state


def _crossing(
    lam: np.ndarray, outside: np.ndarray, path: np.ndarray, lo: np.ndarray, outside_at_lo: bool
) -> np.ndarray:
    """λ in ``[lam[lo], lam[lo + 1]]`` where the cubic through the 4 samples of ``outside``
    around that interval (fewer on a shorter path) crosses zero; ``outside`` is >= 0 out of
    the cone and < 0 in it, ``outside_at_lo`` says which side ``lo`` is on."""
    n = lam.shape[-1]
    k = min(_STENCIL, n)
    nodes = np.clip(lo - (k // 2 - 1), 0, n - k)[:, None] + np.arange(k)
    rows = path[:, None]
    a, b = lam[path, lo], lam[path, lo + 1]
    p, scale = _local_polynomial(lam[rows, nodes], outside[rows, nodes], a)
    sign = 1.0 if outside_at_lo else -1.0
    for _ in range(_BISECTIONS):  # a moves while sign * p >= 0 (outside), b otherwise
        mid = 0.5 * (a + b)
        u = (mid - lam[path, lo]) / scale
        value = np.polynomial.polynomial.polyval(u, p.T, tensor=False)
        keep_outside = sign * value >= 0.0
        a, b = np.where(keep_outside, mid, a), np.where(keep_outside, b, mid)
    return 0.5 * (a + b)


def _quintic_blend(
    t: np.ndarray, width: np.ndarray, left: np.ndarray, right: np.ndarray
) -> np.ndarray:
    """The quintic Hermite blend at ``t = (λ - λ_L) / width`` in [0, 1] between the states
    (value, d/dλ, d²/dλ²) ``left`` at λ_L and ``right`` at λ_L + width."""
    t2, t3 = t * t, t * t * t
    h0 = 1.0 - t3 * (10.0 - 15.0 * t + 6.0 * t2)
    h1 = t - t3 * (6.0 - 8.0 * t + 3.0 * t2)
    h2 = 0.5 * (t2 - t3 * (3.0 - 3.0 * t + t2))
    h3 = 0.5 * t3 * (1.0 - 2.0 * t + t2)
    h4 = -t3 * (4.0 - 7.0 * t + 3.0 * t2)
    h5 = 1.0 - h0
    return (
        left[..., 0] * h0
        + right[..., 0] * h5
        + width * (left[..., 1] * h1 + right[..., 1] * h4)
        + width**2 * (left[..., 2] * h2 + right[..., 2] * h3)
    )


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
    lam_left[e] = _crossing(lam, outside, path[e], first[e] - 1, outside_at_lo=True)
    lam_right[x] = _crossing(lam, outside, path[x], last[x], outside_at_lo=False)
    before = first[e] - 1
    left[e] = _one_sided_state(
        lam,
        c_solved,
        path[e],
        before,
        -1,
        before - unsolved_before[path[e], before],
        lam_left[e],
    )
    after = last[x] + 1
    right[x] = _one_sided_state(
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
    best_change = width * (
        0.15 * (left[:, 1] + right[:, 1]) + width * (left[:, 2] - right[:, 2]) / 120.0
    )
    turns = np.where(through, np.round((best_change - (right[:, 0] - left[:, 0])) / np.pi), 0.0)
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
    angle_c[rows, cols] = _quintic_blend(t, width[run], left[run], right[run])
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
    tip, axis = _as_pose(tool_in_workpiece, tool_axis)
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
    lam = _as_path_parameter(path_parameter, azimuth.shape)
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
    q = _as_q(q)
    below = q < machine.travel_min - _TRAVEL_ATOL
    above = q > machine.travel_max + _TRAVEL_ATOL
    violations = []
    for *index, axis in np.argwhere(below | above):
        value = float(q[(*index, axis)])
        limit = machine.travel_min[axis] if below[(*index, axis)] else machine.travel_max[axis]
        violations.append(
            TravelViolation(tuple(int(i) for i in index), MACHINE_AXES[axis], value, float(limit))
        )
    return violations


def check_travel(machine: Machine, q: np.ndarray, *, all_violations: bool = False) -> None:
    """Raise `UnreachablePoseError` if any axis value of ``q`` (``(..., 5)``) is outside travel.

    The message names the pose index, axis, value and limit of the first violation, or of every
    violation (up to 20 listed) with ``all_violations=True``; the error's ``violations``
    attribute holds them all as `TravelViolation`.
    """
    q = _as_q(q)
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
        violations = [TravelViolation(tuple(index), MACHINE_AXES[axis], value, limit)]
        message = violations[0].describe() + " (all_violations=True lists every one)"
    raise UnreachablePoseError(message, violations)
