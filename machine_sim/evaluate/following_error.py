"""The tool tip's following error split along the path and across it (the contour error).

Per sample, ``e = tip_ref - tip_sim`` (mm, workpiece frame: where the references put the tip
against where the simulated machine has it) and ``t`` the unit direction of motion of the
reference tip (its central difference). Then

* the **along-path** error ``e . t``: the tip behind (> 0) or ahead of its reference along the
  path; it costs time, not shape;
* the **contour** error ``|e - (e . t) t|``: the part across the path, to first order the
  distance of the simulated tip from the reference path; it is the shape error a part shows.

Where the reference tip is still (speed below `STILL_MM_S`) there is no direction: the whole
error counts as contour there.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STILL_MM_S", "split_following_error"]

STILL_MM_S = 1e-3
"""Reference tip speeds below this (mm/s) have no direction of motion."""


def split_following_error(
    tip_ref_mm: np.ndarray, tip_sim_mm: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(along_mm, contour_mm)``, each shape ``(N,)``, of tips of shape ``(N, 3)``."""
    tip_ref = np.asarray(tip_ref_mm, dtype=float)
    error = tip_ref - np.asarray(tip_sim_mm, dtype=float)
    if len(tip_ref) < 2:
        return np.zeros(len(tip_ref)), np.linalg.norm(error, axis=-1)
    velocity = np.gradient(tip_ref, dt_s, axis=0)
    speed = _norm3(velocity)
    moving = speed > STILL_MM_S
    tangent = np.where(moving[:, None], velocity / np.where(moving, speed, 1.0)[:, None], 0.0)
    along = np.einsum("ni,ni->n", error, tangent)
    contour = _norm3(error - along[:, None] * tangent)
    return along, contour


def _norm3(v: np.ndarray) -> np.ndarray:
    """|v| of each row of ``v`` ``(N, 3)``: np.linalg.norm(v, axis=-1) to the bit (the same
    sum of squares in the same order), at twice its speed (no reduction over a short axis)."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    return np.sqrt(x * x + y * y + z * z)
