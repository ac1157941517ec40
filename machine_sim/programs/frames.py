"""Full tool frames at a program's points: the paper's §6 choice of the tool's x axis.

A program gives five of a pose's six degrees of freedom: the tip and the tool axis. The sixth,
the tool's turn about its own axis, is no machine axis, but it shapes a motion interpolated
between poses (§5), so it must be chosen, and chosen the same way at every point:

* x lies along the direction of motion at the point, made normal to the tool axis (§6 takes
  the surface tangent along the pass; here the tangent of the programmed path: the sum of
  the unit directions of the moves into and out of the point, one of them at the ends; an
  arc's direction is its tangent there; rapids do not count, a cut's direction is the cut's);
* its sign is kept from one point to the next (x · x_prev >= 0), so that a zig-zag raster or a
  move back along the same line does not spin the frame half a turn;
* where there is no direction to follow (a pure reorientation about the tip, a reversal, a move
  along the tool axis), x is the previous point's x made normal to the new tool axis; before
  the first point with a direction, the first one's; in a program without any, the
  workpiece's x (or y, where x is the tool axis).

Frames are 4x4 homogeneous matrices in the workpiece frame (mm): columns x, y = z × x, z (the
tool axis) and the tip.
"""

from __future__ import annotations

import numpy as np

from machine_sim.programs._ffill import last_set_index

__all__ = ["motion_x_axes", "tool_frames"]

# A move shorter than this (mm) does not move the tip: printed programs give 1e-4 mm at best,
# and float rounding of a few hundred mm is ~1e-13 mm.
_STILL_MM = 1e-9
# The direction of motion must be this far (sine of the angle) from the tool axis to define x:
# 1e-6 rad keeps x's direction error from rounding of the tip (1e-13 mm over 1e-4 mm) far
# below anything interpolated, while a plunge along the axis is recognised as such.
_ALONG_AXIS_SIN = 1e-6


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", u, v)


def _normalised(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.sqrt(_dot(v, v))
    return v / np.where(norm > 0.0, norm, 1.0)[:, None], norm


def _project(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return v - _dot(v, axis)[:, None] * axis


def _tangents(tip: np.ndarray, directions: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """Unnormalised tangents ``(P, 3)``: the unit direction of the move in at its end plus that
    of the move out at its start (the chords when ``directions`` is None)."""
    if directions is None:
        chord = np.diff(tip, axis=0)
        directions = (chord, chord)
    start, end = (_normalised(np.asarray(d, dtype=float)) for d in directions)
    tangent = np.zeros_like(tip)
    tangent[1:] += np.where((end[1] >= _STILL_MM)[:, None], end[0], 0.0)
    tangent[:-1] += np.where((start[1] >= _STILL_MM)[:, None], start[0], 0.0)
    return tangent


def motion_x_axes(
    tip_mm: np.ndarray,
    tool_axis: np.ndarray,
    directions: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The tool's unit x axes ``(P, 3)`` at points ``(P, 3)`` with unit tool axes (module
    docstring). ``directions`` are each move's direction at its start and at its end ``(P - 1,
    3)`` (an arc's tangents; zero for a move to ignore, such as a rapid); default the chords."""
    tip = np.asarray(tip_mm, dtype=float)
    axis = np.asarray(tool_axis, dtype=float)
    n = len(tip)
    if n == 0:
        return np.zeros((0, 3))
    tangent = _tangents(tip, directions)
    length = np.sqrt(_dot(tangent, tangent))
    x, x_norm = _normalised(_project(tangent, axis))
    valid = x_norm > _ALONG_AXIS_SIN * np.maximum(length, _STILL_MM)
    valid &= length > _STILL_MM
    idx = np.flatnonzero(valid)
    if len(idx) == 0:
        fallback = np.where(np.abs(axis[:1, 0]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        return _carry(np.repeat(fallback, n, axis=0), axis, np.zeros(n, dtype=bool))
    # Keep the sign from one valid x to the next: a cumulative product of the flips.
    flips = np.ones(len(idx))
    flips[1:] = np.where(_dot(x[idx[1:]], x[idx[:-1]]) < 0.0, -1.0, 1.0)
    x[idx] *= np.cumprod(flips)[:, None]
    return _carry(x, axis, valid)


def _carry(x: np.ndarray, axis: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Each point's x from the last valid point at or before it (before the first valid one,
    from that one), made normal to the point's tool axis; where that x lies along the new
    tool axis, the workpiece's x (or y) made normal to it."""
    n = len(x)
    last = last_set_index(valid)
    first = int(np.argmax(valid)) if np.any(valid) else 0
    source = np.where(last >= 0, last, first)
    if not np.any(valid):
        source = np.arange(n)
    out, norm = _normalised(_project(x[source], axis))
    bad = norm < _ALONG_AXIS_SIN
    if np.any(bad):
        alt = np.where(np.abs(axis[bad, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        out[bad] = _normalised(_project(alt, axis[bad]))[0]
    return out


def tool_frames(
    tip_mm: np.ndarray,
    tool_axis: np.ndarray,
    directions: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Tool frames ``(P, 4, 4)`` in the workpiece frame at the points (module docstring;
    ``directions`` as in `motion_x_axes`)."""
    tip = np.asarray(tip_mm, dtype=float)
    z, _ = _normalised(np.asarray(tool_axis, dtype=float))
    x = motion_x_axes(tip, z, directions)
    frames = np.zeros((len(tip), 4, 4))
    frames[:, :3, 0] = x
    frames[:, :3, 1] = np.cross(z, x)
    frames[:, :3, 2] = z
    frames[:, :3, 3] = tip
    frames[:, 3, 3] = 1.0
    return frames
