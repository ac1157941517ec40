"""Checked inputs of the kinematics: axis values, tool poses, path parameters; travel violations.

Shared by every solver (`machine_sim.machine.general_ik` and the AC reference
`machine_sim.machine.ac_kinematics`): each array a user or a stage hands to the kinematics is
checked here once, and every error names the argument, the pose index and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import first_nonfinite
from machine_sim.errors import PoseInputError

__all__ = [
    "TravelViolation",
    "as_path_parameter",
    "as_pose",
    "as_q",
    "pose_label",
    "require_finite",
]

# A tool axis must be a unit vector to this tolerance before it is renormalised: normals and
# rotation matrices from float64 (or float32) code are unit to ~1e-7, while an un-normalised
# r_u x r_v is off by far more and is a caller's mistake.
_UNIT_ATOL = 1e-6
# Bottom row of a homogeneous matrix must be (0, 0, 0, 1) to this tolerance.
_HOMOGENEOUS_ATOL = 1e-9

_ROTARY = ("A", "B", "C")


@dataclass(frozen=True)
class TravelViolation:
    """One axis value outside travel: pose index (into the leading shape), axis, value, limit."""

    index: tuple[int, ...]
    axis: str
    value: float
    limit: float

    def describe(self) -> str:
        """One line: ``pose 12: axis A = 2.3562 rad (135.000 deg) is above its limit ...``."""
        where = pose_label(self.index)
        relation = "above" if self.value > self.limit else "below"
        if self.axis in _ROTARY:
            value = f"{self.value:+.6f} rad ({np.degrees(self.value):+.3f} deg)"
            limit = f"{self.limit:+.6f} rad ({np.degrees(self.limit):+.3f} deg)"
        else:
            value, limit = f"{self.value:+.6f} mm", f"{self.limit:+.6f} mm"
        return f"{where}: axis {self.axis} = {value} is {relation} its travel limit {limit}"


def pose_label(index: tuple[int, ...]) -> str:
    """``pose 12`` for a path index, ``pose (2, 12)`` for a batch of paths, ``the pose`` alone."""
    if not index:
        return "the pose"
    return f"pose {index[0]}" if len(index) == 1 else f"pose {index}"


def require_finite(name: str, array: np.ndarray, item_ndim: int) -> None:
    """Raise naming the first pose whose entries are NaN or infinite."""
    index = first_nonfinite(array, item_ndim)
    if index is not None:
        raise PoseInputError(
            f"{name}: {pose_label(index)} contains NaN or inf: "
            f"{array[index].tolist()}; expected finite values"
        )


def as_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim < 1 or q.shape[-1] != 5:
        raise PoseInputError(
            f"q: shape {q.shape}; expected (..., 5) axis values (X, Y, Z and two rotary axes)"
        )
    require_finite("q", q, 1)
    return q


def as_pose(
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
        require_finite("tool_in_workpiece", pose, 2)
        bottom = pose[..., 3, :]
        if not np.allclose(bottom, (0.0, 0.0, 0.0, 1.0), rtol=0.0, atol=_HOMOGENEOUS_ATOL):
            index = tuple(np.argwhere(np.abs(bottom - (0, 0, 0, 1)).max(-1) > _HOMOGENEOUS_ATOL)[0])
            raise PoseInputError(
                f"tool_in_workpiece: {pose_label(index)}: bottom row {bottom[index].tolist()}; "
                "expected [0, 0, 0, 1]"
            )
        position, axis = pose[..., :3, 3], pose[..., :3, 2]
        axis_name = "tool_in_workpiece z column"
    else:
        axis = np.asarray(tool_axis, dtype=float)
        for name, array in (("tool_in_workpiece", pose), ("tool_axis", axis)):
            if array.ndim < 1 or array.shape[-1] != 3:
                raise PoseInputError(f"{name}: shape {array.shape}; expected (..., 3)")
        require_finite("tool_in_workpiece", pose, 1)
        require_finite("tool_axis", axis, 1)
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
            f"{axis_name}: {pose_label(index)}: length {norm[index]:.9g}; expected a unit vector "
            f"(within {_UNIT_ATOL})"
        )
    return position, axis / norm[..., None]


def as_path_parameter(path_parameter: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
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
    require_finite("path_parameter", lam, 0)
    not_increasing = ~(np.diff(lam, axis=-1) > 0.0)
    if np.any(not_increasing):
        *path, i = (int(j) for j in np.argwhere(not_increasing)[0])
        where = pose_label((*path, i + 1))
        raise PoseInputError(
            f"path_parameter: {where}: {float(lam[(*path, i + 1)])!r} after "
            f"{float(lam[(*path, i)])!r}; expected strictly increasing values along the path"
        )
    return lam
