"""A program's points on a machine: every point's tip, tool axis, axis values and full frame.

`program_poses` completes each point of a `Program` from what it was programmed in:

* axis values (TCP off): forward kinematics gives the tip and the tool axis;
* tip and rotary axes (TCP-on G-code): the tool axis from A, C, and the linear axes that put the
  tip there at those A, C (`linear_axes_mm`, exact: forward kinematics is affine in X, Y, Z);
* tip and tool axis (APT): A and C from `inverse_kinematics_path` over those points, with branch
  continuity, C unwinding and the pole rule, starting from ``pole_start_rad``.

Every point is checked against the machine's travel; the error names the program point and its
line. The frames follow `machine_sim.programs.frames`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import g4
from machine_sim._arrays import freeze_fields
from machine_sim.errors import UnreachablePoseError
from machine_sim.machine.kinematics import (
    check_travel,
    forward_kinematics,
    inverse_kinematics_path,
    linear_axes_mm,
)
from machine_sim.machine.model import Machine
from machine_sim.programs.arcs import arc_points
from machine_sim.programs.frames import tool_frames
from machine_sim.programs.program import Program, program_error

__all__ = ["ProgramPoses", "linear_axes_mm", "program_poses"]


@dataclass(frozen=True, eq=False)
class ProgramPoses:
    """A program's ``P`` points on a machine, all read-only.

    ``tip_mm``, ``tool_axis`` ``(P, 3)`` in the workpiece frame, ``q`` ``(P, 5)`` (mm, rad; C
    unwrapped), ``frames`` ``(P, 4, 4)`` tool frames (x along the motion, §6)."""

    program: Program
    machine: Machine
    tip_mm: np.ndarray
    tool_axis: np.ndarray
    q: np.ndarray
    frames: np.ndarray

    def __post_init__(self) -> None:
        freeze_fields(self, ("tip_mm", "tool_axis", "q", "frames"))

    @property
    def n_moves(self) -> int:
        return self.program.n_moves

    def elements(self) -> g4.Element:
        """The frames as G4 poses ``(P,)`` (`g4.from_matrix`)."""
        return g4.from_matrix(self.frames)

    def point_line(self, point: int) -> int | None:
        """The file line of a point (that of the move ending there; None for the start)."""
        return None if point == 0 else int(self.program.line[point - 1])


def _locate(program: Program, exc: UnreachablePoseError, points: np.ndarray) -> None:
    """Name the program point and line of the first travel violation in ``exc``."""
    if exc.violations and exc.violations[0].index:
        point = int(points[exc.violations[0].index[0]])
        line = f", line {program.line[point - 1]}" if point > 0 else " (the start)"
        exc.locate(f"program point {point}{line}")
    exc.locate(program.source)


def program_poses(
    program: Program, machine: Machine, *, pole_start_rad: float = 0.0
) -> ProgramPoses:
    """Complete every point of ``program`` on ``machine`` (module docstring).

    ``pole_start_rad`` picks C's turn count and branch for points given by their tool axis only
    (APT); G-code points keep the A and C they were programmed with."""
    q = np.array(program.q, dtype=float)
    tip = np.array(program.tip_mm, dtype=float)
    axis = np.array(program.tool_axis, dtype=float)
    joint = np.all(np.isfinite(q), axis=1)
    rotary = ~joint & np.all(np.isfinite(q[:, 3:]), axis=1) & np.all(np.isfinite(tip), axis=1)
    posed = ~joint & ~rotary
    if np.any(posed & ~(np.all(np.isfinite(tip), axis=1) & np.all(np.isfinite(axis), axis=1))):
        point = int(np.argmax(posed))
        raise program_error(
            program.source, None, "", f"program point {point}: neither axis values nor a pose"
        )
    if np.any(joint):
        tip[joint], axis[joint] = forward_kinematics(machine, q[joint])
    if np.any(rotary):
        q[rotary, :3] = linear_axes_mm(machine, tip[rotary], q[rotary, 3:])
        axis[rotary] = forward_kinematics(machine, q[rotary])[1]
    checked = np.flatnonzero(joint | rotary)
    try:
        check_travel(machine, q[checked])
        if np.any(posed):
            points = np.flatnonzero(posed)
            checked = points
            q[points] = inverse_kinematics_path(
                machine, tip[points], axis[points], pole_start_rad=pole_start_rad
            )
    except UnreachablePoseError as exc:
        _locate(program, exc, checked)
        raise
    return ProgramPoses(
        program, machine, tip, axis, q, tool_frames(tip, axis, _directions(program, tip))
    )


def _directions(program: Program, tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each move's direction at its start and end ``(M, 3)`` for the frames' x: the chord, an
    arc's tangents (TCP on), zero for rapids (they do not set the tool's x)."""
    start = np.diff(tip, axis=0)
    start[program.is_rapid] = 0.0
    end = start.copy()
    arcs = np.flatnonzero(program.is_arc & program.tcp[1:])
    if len(arcs):
        # The tangents by a difference of 1e-6 of the arc: accurate to ~1e-6 rad, far below
        # what the frame's x needs.
        t = np.array([0.0, 1e-6, 1.0 - 1e-6, 1.0])
        rows = np.repeat(arcs, 4)
        pts = arc_points(
            tip[rows], tip[rows + 1], program.arc_center_mm[rows], program.arc_normal[rows],
            program.arc_angle_rad[rows], np.tile(t, len(arcs)),
        ).reshape(len(arcs), 4, 3)  # fmt: skip
        start[arcs] = pts[:, 1] - pts[:, 0]
        end[arcs] = pts[:, 3] - pts[:, 2]
    return start, end
