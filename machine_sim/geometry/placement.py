"""Where the part sits in the workpiece frame: turned by a setup rotation, then offset.

A part set up on a fixture at an angle is the second of the three ways the field deals with
the pole (a tool axis near the first rotary axis): turned, a nearly flat part's normals leave
the pole cone.
"""

from __future__ import annotations

import numpy as np

from machine_sim.geometry.surfaces import BezierPatch

__all__ = ["part_rotation", "place_patch"]


def part_rotation(angles_deg: list[float] | np.ndarray) -> np.ndarray:
    """The rotation ``(3, 3)`` about the workpiece frame's X, then Y, then Z axis by the
    three angles in degrees (fixed axes: R = R_z R_y R_x)."""
    ax, ay, az = np.radians(np.asarray(angles_deg, dtype=float))
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    r_x = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    r_y = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    r_z = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    return r_z @ r_y @ r_x


def place_patch(surface: BezierPatch, rotation: np.ndarray, offset_mm: np.ndarray) -> BezierPatch:
    """The patch turned by ``rotation`` about the workpiece origin, then moved by
    ``offset_mm``. A rational patch is turned and moved through its homogeneous control
    points (X, Y, Z, W): the weights are unchanged, and W = 0 points (directions) only turn."""
    h = surface.to_homogeneous()
    h[..., :3] = h[..., :3] @ np.asarray(rotation).T + h[..., 3:4] * np.asarray(offset_mm)
    return BezierPatch.from_homogeneous(h, name=surface.name)
