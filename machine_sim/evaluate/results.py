"""The finished results of one scenario run: what the report and the recorder read.

Every array is sampled at the servo period on one timeline. Positions are in the workpiece
frame in mm; axis values in mm and rad (X, Y, Z, A, C). The three axis-level signals are:

* ``cmd``: the commanded axis path (inverse kinematics of the timed, interpolated tool path);
* ``ref``: ruckig's jerk-limited references that the servos are asked to follow;
* ``sim``: the axis values the MuJoCo servo simulation actually reached.

Samples where the tool is not cutting (link moves between passes) have ``cutting = False``;
error statistics use cutting samples only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from machine_sim.geometry.surfaces import BezierPatch

__all__ = ["AxisSignal", "RunResult", "ToolSignal"]


@dataclass(frozen=True)
class AxisSignal:
    """Axis position, velocity, acceleration and jerk, each ``(N, 5)`` (mm, rad, per s^k)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True)
class ToolSignal:
    """Tool tip ``(N, 3)`` mm and unit tool axis ``(N, 3)`` in the workpiece frame."""

    tip_mm: np.ndarray
    tool_axis: np.ndarray


@dataclass(frozen=True)
class RunResult:
    """Everything one run computed. ``errors`` holds the per-sample error series (mm, deg)."""

    scenario: str
    method: str  # the paper's name, e.g. "linear MI"
    dt_s: float
    t_s: np.ndarray  # (N,)
    cutting: np.ndarray  # (N,) bool
    pass_index: np.ndarray  # (N,) int, −1 on link moves
    surface: BezierPatch | None  # None for a §4 motion, which has no design surface
    precision_poses: np.ndarray  # (P, 4, 4) tool frames in the workpiece frame
    tool_cmd: ToolSignal
    tool_ref: ToolSignal  # forward kinematics of the references
    tool_sim: ToolSignal  # measured from the model's sites
    axes_cmd: AxisSignal
    axes_ref: AxisSignal
    axes_sim: AxisSignal
    errors: dict[str, np.ndarray]  # e_interp_mm, e_jerk_mm, e_servo_mm, e_total_mm, ...
    report: dict[str, object] = field(default_factory=dict)
    model_path: str = ""
