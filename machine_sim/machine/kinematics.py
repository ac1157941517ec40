"""Kinematics of a loaded `Machine`: tool pose in the workpiece frame <-> axis values.

One interface for every machine the loader accepts (table-table, head-table, head-head): each
function takes the `Machine` and solves its kinematic chain (`machine_sim.machine.chain` for the
forward kinematics and the Jacobian, `machine_sim.machine.general_ik` for the inverse). Axis
values ``q`` are ``(..., 5)`` in the order of ``machine.axis_names`` (mm, rad); tool poses are
tip positions (mm) and unit tool axes, or 4x4 frames, in the workpiece frame ``W`` (origin at
the ``workpiece`` site, moving with the part).

Along a path the pole axis (``machine.pole_axis``: C on every packaged model) takes its branch
and turn count by continuity from ``pole_start_rad``, and is blended through the pole cone
(``docs/kinematics.md``, ``docs/general_kinematics.md``).
"""

from __future__ import annotations

import numpy as np

from machine_sim.machine import chain as _chain
from machine_sim.machine import general_ik
from machine_sim.machine.model import Machine
from machine_sim.machine.pose_input import TravelViolation, require_finite

__all__ = [
    "TravelViolation",
    "check_travel",
    "forward_kinematics",
    "forward_kinematics_matrix",
    "inverse_kinematics",
    "inverse_kinematics_path",
    "jacobian",
    "jacobian_condition",
    "linear_axes_mm",
    "travel_violations",
]


def forward_kinematics(machine: Machine, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool tip (mm) and unit tool axis in the workpiece frame, each ``(..., 3)``, for axis
    values ``q`` ``(..., 5)``."""
    return _chain.tool_pose_vector(machine.chain, q)


def forward_kinematics_matrix(machine: Machine, q: np.ndarray) -> np.ndarray:
    """Tool frame (the ``tool_tip`` site's) in the workpiece frame, ``(..., 4, 4)``, mm; composed
    in g4 from eq. (14) rotations and eq. (11) translations (`chain.forward_kinematics_matrix`)."""
    return _chain.forward_kinematics_matrix(machine.chain, q)


def inverse_kinematics(
    machine: Machine,
    tool_in_workpiece: np.ndarray,
    tool_axis: np.ndarray | None = None,
    *,
    branch: int | None = 1,
    pole_near_rad: float | np.ndarray | None = None,
    check_limits: bool = True,
    all_violations: bool = False,
) -> np.ndarray:
    """Axis values ``(..., 5)`` for independent tool poses (no path continuity).

    ``branch`` is the sign of sin of the tilt axis' angle (on the AC trunnion, the sign of A);
    None takes +1 where it is within travel and -1 elsewhere. The pole axis takes the turn
    count nearest ``pole_near_rad`` (a scalar or one per pose; default 0 for a continuous axis,
    the middle of its travel otherwise), and is held there at the exact pole. See
    `general_ik.inverse_kinematics`.
    """
    if pole_near_rad is not None:
        pole_near_rad = np.asarray(pole_near_rad, dtype=float)
        require_finite("pole_near_rad", pole_near_rad, 0)
    return general_ik.inverse_kinematics(
        machine.chain,
        tool_in_workpiece,
        tool_axis,
        branch=branch,
        near_rad=(pole_near_rad, None),
        check_limits=check_limits,
        all_violations=all_violations,
    )


def inverse_kinematics_path(
    machine: Machine,
    tool_in_workpiece: np.ndarray,
    tool_axis: np.ndarray | None = None,
    *,
    pole_start_rad: float | None = None,
    branch: int | None = None,
    pole_half_angle_rad: float | None = None,
    path_parameter: np.ndarray | None = None,
    check_limits: bool = True,
    all_violations: bool = False,
) -> np.ndarray:
    """Axis values ``(..., N, 5)`` along tool paths ``(..., N, 3)`` (or ``(..., N, 4, 4)``).

    The first solved sample's pole-axis angle is the candidate nearest ``pole_start_rad``
    (default 0 for a continuous axis, the middle of its travel otherwise); later samples follow
    by continuity, and the pole cone of ``pole_half_angle_rad`` (default the machine's) is
    blended C² in ``path_parameter`` (default the sample index). See
    `general_ik.inverse_kinematics_path`.
    """
    return general_ik.inverse_kinematics_path(
        machine.chain,
        tool_in_workpiece,
        tool_axis,
        start_rad=pole_start_rad,
        branch=branch,
        pole_half_angle_rad=pole_half_angle_rad,
        path_parameter=path_parameter,
        check_limits=check_limits,
        all_violations=all_violations,
    )


def linear_axes_mm(machine: Machine, tip_mm: np.ndarray, rotary_rad: np.ndarray) -> np.ndarray:
    """X, Y, Z ``(..., 3)`` (mm) that put the tool tip at ``tip_mm`` (workpiece frame) with the
    rotary axes at ``rotary_rad`` ``(..., 2)`` (``q[..., 3:]``): the inverse kinematics of the
    linear axes alone. For fixed angles the tip is affine in X, Y, Z: a 3x3 solve per point."""
    tip = np.asarray(tip_mm, dtype=float)
    rotary = np.asarray(rotary_rad, dtype=float)
    q = np.zeros((*np.broadcast_shapes(tip.shape[:-1], rotary.shape[:-1]), 5))
    q[..., 3:] = rotary
    return np.stack(general_ik.linear_axes(machine.chain, q, tip), axis=-1)


def jacobian(machine: Machine, q: np.ndarray) -> np.ndarray:
    """Analytic Jacobian ``(..., 6, 5)`` of the tool pose in the workpiece frame: rows are the
    tip velocity (mm per unit axis rate) and the tool frame's angular velocity (rad)."""
    return _chain.jacobian(machine.chain, q)


def jacobian_condition(
    machine: Machine, q: np.ndarray, length_mm: float | None = None
) -> np.ndarray:
    """Condition number ``(...)`` of the Jacobian with its angular rows scaled by ``length_mm``
    (default the tool length): it grows without bound towards the pole."""
    return _chain.jacobian_condition(machine.chain, q, length_mm)


def travel_violations(machine: Machine, q: np.ndarray) -> list[TravelViolation]:
    """Every axis value of ``q`` outside travel: pose index, axis, value and limit."""
    return general_ik.travel_violations(machine.chain, q)


def check_travel(machine: Machine, q: np.ndarray, *, all_violations: bool = False) -> None:
    """Raise `UnreachablePoseError` naming pose, axis, value and limit of the first (or every)
    axis value outside travel."""
    general_ik.check_travel(machine.chain, q, all_violations=all_violations)
