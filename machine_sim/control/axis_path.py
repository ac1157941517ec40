"""The ``axis`` method: straight lines in machine axes between the inverse-kinematics solutions
of the precision poses.

This is what a 5-axis controller without tool-centre-point control does with plain G-code: it
interpolates X, Y, Z, A, C linearly, and the tool tip between the precision poses leaves the
intended path (the well-known nonlinearity error of 5-axis machining). MI avoids it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.geometry.toolpath import (
    Direction,
    LineSet,
    grid_lines,
    precision_params,
    precision_poses,
)
from machine_sim.machine.kinematics import forward_kinematics, inverse_kinematics_path
from machine_sim.machine.model import Machine

__all__ = ["AxisPieces", "build_axis_pieces"]


@dataclass(frozen=True, eq=False)
class AxisPieces:
    """Linear pieces in axis space: ``q_precision`` ``(L, n + 1, 5)`` along each line.

    The arrays are read-only."""

    surface: BezierPatch
    lines: LineSet
    machine: Machine
    q_precision: np.ndarray
    precision_points: np.ndarray  # (L, n + 1, 3) the tips (the CL points with a cutter)
    precision_frames: np.ndarray  # (L, n + 1, 4, 4)
    method: str = "axis"
    order: int = 2

    def __post_init__(self) -> None:
        freeze_fields(self, ("q_precision", "precision_points", "precision_frames"))

    @property
    def label(self) -> str:
        return "linear axis"

    def evaluate_line(
        self, line: int, sigma: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip, tool axis ``(M, 3)`` and axis values ``(M, 5)`` at path parameters ``sigma``."""
        n = self.lines.n
        sig = np.asarray(sigma, dtype=float)
        j = np.clip(np.floor(sig).astype(int), 0, n - 1)
        t = (sig - j)[:, None]
        qp = self.q_precision[line]
        q = (1 - t) * qp[j] + t * qp[j + 1]
        tip, axis = forward_kinematics(self.machine, q)
        return tip, axis, q


def build_axis_pieces(
    surface: BezierPatch,
    n: int,
    machine: Machine,
    *,
    direction: Direction = "both",
    lead_rad: float = 0.0,
    tilt_rad: float = 0.0,
    cutter: Cutter | None = None,
    lines: LineSet | None = None,
) -> AxisPieces:
    """Precision poses at the grid points of every line (tool axes inclined by lead and tilt;
    with a ``cutter`` its CL poses, `precision_poses`), solved for the axes with continuity.
    ``lines`` replaces the grid of ``n`` and ``direction`` (a raster's)."""
    if lines is None:
        lines = grid_lines(n, direction)
    n = lines.n
    s = np.broadcast_to(precision_params(n, 2)[:, 0], (len(lines.along), n)).copy()
    s = np.concatenate((s, np.ones((len(lines.along), 1))), axis=1)  # the n + 1 grid points
    incline = {"lead_rad": lead_rad, "tilt_rad": tilt_rad}
    pts, _, poses = precision_poses(surface, lines, s, cutter=cutter, **incline)
    frames = poses.as_matrix()
    q = inverse_kinematics_path(machine, frames)
    return AxisPieces(surface, lines, machine, q, pts, frames)
