"""Errors of a program without a design surface, and its programmed time.

A foreign program has no surface to measure against; what its CAM system assumed is the
programmed path itself. So:

* `e_chord_mm`: the distance from the commanded tip to the programmed path - the straight
  segments between the programmed tips, and the circles of G2 / G3 - in the workpiece frame.
  This is a chord error, not the interpolation error e_I of a surface, and is named so.
* `e_axis_dev_deg`: the angle from the commanded tool axis to the programmed tool axes - at a
  programmed point, the axis there; between two points, the nearest axis on the great circle
  between theirs (the shortest reorientation, which is what a CAM system assumes between two
  tool vectors).

Both take the path parameter σ of each sample when it is known (move ⌊σ⌋): the reference is
then the sample's own move and ``window`` moves either side. Without σ every move is tried.

`programmed_time` is the time the program asks for, from its F words: G94, the length over F
(tip length relative to the workpiece with TCP on, the linear axes' length with TCP off, the
rotary axes' angle in degrees where nothing else moves); G93, 1/F minutes; rapids at the stated
rapid rate, or at each axis's velocity limit (the slowest axis sets the time); and the dwells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.machine.kinematics import forward_kinematics_matrix
from machine_sim.programs.arcs import arc_length_mm, nearest_on_arc
from machine_sim.programs.interpolate import great_circle_angle
from machine_sim.programs.poses import ProgramPoses

__all__ = ["ProgrammedTime", "e_axis_dev_deg", "e_chord_mm", "programmed_time", "segment_distance"]

# Samples times moves compared at once when σ is not known: bounds the memory to ~100 MB.
_PAIRS_PER_CHUNK = 2_000_000
# A move is treated as not moving the tip when shorter than this (mm), as in `frames`.
_STILL_MM = 1e-9


def _candidates(n_moves: int, n: int, sigma: np.ndarray | None, window: int) -> np.ndarray:
    """Moves ``(N, K)`` each sample is compared with."""
    if sigma is None:
        return np.broadcast_to(np.arange(n_moves), (n, n_moves))
    own = np.clip(np.floor(np.asarray(sigma, dtype=float)).astype(np.int64), 0, n_moves - 1)
    return np.clip(own[:, None] + np.arange(-window, window + 1), 0, n_moves - 1)


def _arcs_in_workpiece(poses: ProgramPoses) -> tuple[np.ndarray, np.ndarray]:
    """Arc centres and normals ``(M, 3)`` in the workpiece frame; a TCP-off arc is in the
    linear axes, carried over by the rigid map of forward kinematics at its start's A, C
    (exact while A, C do not move)."""
    prog = poses.program
    center, normal = np.array(prog.arc_center_mm), np.array(prog.arc_normal)
    joint = prog.is_arc & ~prog.tcp[1:]
    if np.any(joint):
        q0 = np.zeros((int(np.sum(joint)), 5))
        q0[:, 3:] = poses.q[:-1][joint, 3:]
        frame = forward_kinematics_matrix(poses.machine, q0)
        rot, origin = frame[:, :3, :3], frame[:, :3, 3]
        center[joint] = np.einsum("nij,nj->ni", rot, center[joint]) + origin
        normal[joint] = np.einsum("nij,nj->ni", rot, normal[joint])
    return center, normal


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` (…, 3) to the segments ``a``-``b`` (…, 3), broadcast; a
    zero-length segment is its point."""
    ab = b - a
    length2 = np.sum(ab * ab, axis=-1)
    s = np.clip(np.sum((p - a) * ab, axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)


def _chunks(n: int, k: int) -> list[slice]:
    step = max(1, _PAIRS_PER_CHUNK // max(k, 1))
    return [slice(i, min(i + step, n)) for i in range(0, n, step)]


def e_chord_mm(
    poses: ProgramPoses, tip_mm: np.ndarray, sigma: np.ndarray | None = None, *, window: int = 1
) -> np.ndarray:
    """Distance ``(N,)`` in mm from each commanded tip ``(N, 3)`` to the programmed path."""
    tip = np.asarray(tip_mm, dtype=float).reshape(-1, 3)
    prog = poses.program
    center, normal = _arcs_in_workpiece(poses)
    cand = _candidates(prog.n_moves, len(tip), sigma, window)
    out = np.empty(len(tip))
    for part in _chunks(len(tip), cand.shape[1]):
        moves = cand[part]
        p = np.broadcast_to(tip[part, None, :], (*moves.shape, 3))
        a, b = poses.tip_mm[moves], poses.tip_mm[moves + 1]
        d = segment_distance(p, a, b)
        arc = prog.is_arc[moves]
        if np.any(arc):
            mv = moves[arc]
            d[arc] = nearest_on_arc(
                p[arc], a[arc], b[arc], center[mv], normal[mv], prog.arc_angle_rad[mv]
            )
        out[part] = d.min(axis=1)
    return out


def _axis_arc_angle(k: np.ndarray, k0: np.ndarray, k1: np.ndarray) -> np.ndarray:
    """Angle (rad) from unit vectors ``k`` to the great-circle arcs from ``k0`` to ``k1``."""
    ends = np.minimum(great_circle_angle(k, k0), great_circle_angle(k, k1))
    n = np.cross(k0, k1)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n_hat = n / np.where(norm > 0.0, norm, 1.0)
    along = k - np.sum(k * n_hat, axis=-1, keepdims=True) * n_hat
    inside = (np.sum(np.cross(k0, along) * n_hat, axis=-1) >= 0.0) & (
        np.sum(np.cross(along, k1) * n_hat, axis=-1) >= 0.0
    )
    off_plane = np.arcsin(np.clip(np.abs(np.sum(k * n_hat, axis=-1)), 0.0, 1.0))
    ok = inside & (norm[..., 0] > 1e-12) & (np.sum(along * (k0 + k1), axis=-1) > 0.0)
    return np.where(ok, np.minimum(off_plane, ends), ends)


def e_axis_dev_deg(
    poses: ProgramPoses,
    tool_axis: np.ndarray,
    sigma: np.ndarray | None = None,
    *,
    window: int = 0,
) -> np.ndarray:
    """Angle ``(N,)`` in degrees from each commanded tool axis ``(N, 3)`` to the programmed
    axes (module docstring); by default against the sample's own move only."""
    k = np.asarray(tool_axis, dtype=float).reshape(-1, 3)
    k = k / np.linalg.norm(k, axis=-1, keepdims=True)
    cand = _candidates(poses.n_moves, len(k), sigma, window)
    out = np.empty(len(k))
    for part in _chunks(len(k), cand.shape[1]):
        moves = cand[part]
        kk = np.broadcast_to(k[part, None, :], (*moves.shape, 3))
        angle = _axis_arc_angle(kk, poses.tool_axis[moves], poses.tool_axis[moves + 1])
        out[part] = angle.min(axis=1)
    return np.degrees(out)


@dataclass(frozen=True, eq=False)
class ProgrammedTime:
    """Per move ``(M,)``: the programmed time (s), the length it was timed by (mm; the tip's
    with TCP on, the linear axes' with TCP off), the rotary angle (deg) and the length of the
    tip's programmed path in the workpiece frame (mm: the chord, or the arc with TCP on)."""

    time_s: np.ndarray
    length_mm: np.ndarray
    rotary_deg: np.ndarray
    tip_length_mm: np.ndarray
    # The program's dwells (G4 P, APT DELAY; `Program.dwell_s`), s: part of the time it asks
    # for, at no move's feed.
    dwell_s: float = 0.0

    def __post_init__(self) -> None:
        freeze_fields(self, ("time_s", "length_mm", "rotary_deg", "tip_length_mm"))

    @property
    def tip_feed_mm_min(self) -> np.ndarray:
        """The tip speed relative to the workpiece that gives each move its programmed time
        (mm/min): what a feed schedule along the tip's path must follow. A move that does not
        move the tip (a reorientation about it, as in an R-test) gets instead the rotary axes'
        speed that gives its time, in deg/min: the feed planner reads F there as that
        (`machine_sim.control.feed`); one that moves nothing gets the largest of the others."""
        with np.errstate(divide="ignore", invalid="ignore"):
            feed = self.tip_length_mm / self.time_s * 60.0
            turning = self.rotary_deg / self.time_s * 60.0
        moving = (self.tip_length_mm > _STILL_MM) & np.isfinite(feed) & (feed > 0)
        reorienting = ~moving & np.isfinite(turning) & (turning > 0)
        fill = float(np.max(feed[moving])) if np.any(moving) else 1000.0
        return np.where(moving, feed, np.where(reorienting, turning, fill))

    @property
    def total_s(self) -> float:
        """The moves' times and the dwells."""
        return float(np.sum(self.time_s)) + self.dwell_s

    @property
    def feed_mm_min(self) -> np.ndarray:
        """The programmed speed of each move along its length, mm/min (NaN if it is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.length_mm > _STILL_MM, self.length_mm / self.time_s * 60.0, np.nan)


def _lengths(poses: ProgramPoses) -> np.ndarray:
    """Length of each move (mm): the tip's with TCP on, the linear axes' with TCP off."""
    prog = poses.program
    tcp = prog.tcp[1:]
    pts = np.where(tcp[:, None], poses.tip_mm[:, :3][1:], poses.q[1:, :3])
    start = np.where(tcp[:, None], poses.tip_mm[:-1], poses.q[:-1, :3])
    length = np.linalg.norm(pts - start, axis=1)
    arc = prog.is_arc
    if np.any(arc):
        length[arc] = arc_length_mm(
            start[arc], pts[arc], prog.arc_center_mm[arc], prog.arc_normal[arc],
            prog.arc_angle_rad[arc],
        )  # fmt: skip
    return length


def programmed_time(
    poses: ProgramPoses, *, rapid_mm_min: float | None = None, rapid_deg_min: float | None = None
) -> ProgrammedTime:
    """The time the program asks for, move by move (module docstring).

    ``rapid_mm_min`` / ``rapid_deg_min``: the rapid rates of the linear and rotary axes; None
    (default) uses each axis's velocity limit from the machine."""
    prog = poses.program
    length = _lengths(poses)
    rotary = np.degrees(np.linalg.norm(np.diff(poses.q[:, 3:], axis=0), axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        g94_min = np.where(length > _STILL_MM, length, rotary) / prog.feed
        minutes = np.where(prog.inverse_time, 1.0 / prog.feed, g94_min)
    step = np.abs(np.diff(poses.q, axis=0))
    v_max = poses.machine.velocity_max * 60.0  # per minute
    if rapid_mm_min is not None:
        v_max = np.r_[np.full(3, rapid_mm_min), v_max[3:]]
    if rapid_deg_min is not None:
        v_max = np.r_[v_max[:3], np.full(2, np.radians(rapid_deg_min))]
    rapid_min = np.max(step / v_max, axis=1)
    minutes = np.where(prog.is_rapid, rapid_min, minutes)
    tip_length = np.linalg.norm(np.diff(poses.tip_mm, axis=0), axis=1)
    tip_length = np.where(prog.tcp[1:] & prog.is_arc, length, tip_length)
    return ProgrammedTime(
        minutes * 60.0, length, rotary, tip_length, dwell_s=float(np.sum(prog.dwell_s))
    )
