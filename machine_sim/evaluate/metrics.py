"""Error measures, all in the workpiece frame and in mm.

This module holds the interpolation error of the paper (§6) and the statistics every report
uses (max −, max +, range, as in Tables 4 and 6, and RMS).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.errors import ScenarioError
from machine_sim.geometry.toolpath import Pieces

__all__ = [
    "CONTOUR_WINDOW_MM",
    "ErrorStats",
    "InterpolationError",
    "angle_between_deg",
    "arc_length_by_group",
    "contour_error",
    "error_stats",
    "interpolation_error",
]

Samples = Literal["paper", "dense"]
# Dense sampling: this many samples per piece before the 1-D refinement. Enough that the
# extreme sample brackets the true extreme of these smooth error curves (a piece's error has at
# most a few extrema), after which golden-section search finds it to ~1e-10 in t.
_DENSE_SAMPLES = 64
_GOLDEN_ITERATIONS = 50


@dataclass(frozen=True)
class ErrorStats:
    """Max − (a magnitude, as in the paper's tables), max +, range and RMS, in mm."""

    max_neg: float
    max_pos: float
    range: float
    rms: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_moments(cls, low: float, high: float, sum_sq: float, count: int) -> ErrorStats:
        """The statistics of ``count`` signed errors from their least and greatest values and
        their sum of squares (what a run summarised window by window keeps,
        `machine_sim.evaluate.online`). Max − and max + are clipped at 0: the ends of every
        piece lie on the surface, so a method that never cuts in has max − = 0."""
        if count == 0:
            raise ScenarioError("no error samples to summarise")
        max_neg = max(0.0, -float(low))
        max_pos = max(0.0, float(high))
        return cls(max_neg, max_pos, max_neg + max_pos, float(np.sqrt(sum_sq / count)))


def error_stats(signed_mm: np.ndarray) -> ErrorStats:
    """Statistics of signed errors (any shape); see `ErrorStats.from_moments`."""
    d = np.asarray(signed_mm, dtype=float).ravel()
    if d.size == 0:
        raise ScenarioError("no error samples to summarise")
    # np.sum(d * d) / d.size is np.mean(d * d) to the bit (both reduce with np.add).
    return ErrorStats.from_moments(d.min(), d.max(), np.sum(d * d), d.size)


@dataclass(frozen=True, eq=False)
class InterpolationError:
    """Signed distances ``(L, n, S)`` of the tool point from the surface at piece parameters
    ``t`` (S,), and their statistics. With dense sampling ``extremes`` ``(L, n, 2)`` holds the
    refined per-piece minima and maxima, which the statistics include.

    A value: the arrays are read-only, and equality is identity (``eq=False``)."""

    t: np.ndarray
    signed_mm: np.ndarray
    stats: ErrorStats
    extremes_mm: np.ndarray | None = None

    def __post_init__(self) -> None:
        freeze_fields(self, ("t", "signed_mm"))
        if self.extremes_mm is not None:
            freeze_fields(self, ("extremes_mm",))


def _distance(
    pieces: Pieces,
    t: np.ndarray,
    clamp: bool,
    per_piece: bool = False,
    start_uv: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of the tool points at ``t`` and the parameters of their feet."""
    pts, _ = pieces.evaluate(t, per_piece=per_piece)
    return pieces.surface.signed_distance_and_uv(pts, clamp=clamp, start_uv=start_uv)


def interpolation_error(
    pieces: Pieces, samples: Samples = "paper", clamp: bool = False
) -> InterpolationError:
    """The paper's measure (§6): each piece sampled at n + 1 equally spaced parameters
    (``samples="paper"``), the signed distance of each tool point to its nearest surface
    point, positive along the normal. ``samples="dense"`` finds the true extremes: 64 samples
    a piece, then golden-section search on each piece around its extreme samples."""
    n = pieces.lines.n
    if samples == "paper":
        t = np.linspace(0.0, 1.0, n + 1)
        d, _ = _distance(pieces, t, clamp)
        return InterpolationError(t, d, error_stats(d))
    if samples != "dense":
        raise ScenarioError(f"[toolpath] samples = {samples!r}: expected 'paper' or 'dense'")
    t = np.linspace(0.0, 1.0, _DENSE_SAMPLES + 1)
    d, uv = _distance(pieces, t, clamp)
    extremes = []
    for sign in (1.0, -1.0):
        k = np.argmax(sign * d, axis=-1)  # (L, n)
        lo = t[np.maximum(k - 1, 0)]
        hi = t[np.minimum(k + 1, len(t) - 1)]
        feet = np.take_along_axis(uv, k[..., None, None], axis=-2)[..., 0, :]  # (L, n, 2)
        extremes.append(_golden_max(pieces, (lo, hi), feet, sign, clamp))
    ext = np.stack(extremes, axis=-1)  # (L, n, 2)
    all_d = np.concatenate((d.reshape(-1), ext.reshape(-1)))
    return InterpolationError(t, d, error_stats(all_d), ext)


def _golden_max(
    pieces: Pieces,
    bracket: tuple[np.ndarray, np.ndarray],
    feet: np.ndarray,
    sign: float,
    clamp: bool,
) -> np.ndarray:
    """Maximise sign·d(t) on [lo, hi] (``bracket``) for every piece at once; returns d at the
    maximiser. ``feet`` (L, n, 2): the surface parameters of the nearest point of a tool point
    in the bracket (its extreme sample's), where the nearest-point search starts.

    Golden-section search: each step keeps one interior point and its distance and evaluates
    one new point a piece, whose nearest-point search starts from the foot of the interior
    point next to it (at most a bracket away, and closer each step)."""
    inv_phi = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = bracket[0].copy(), bracket[1].copy()
    c = b - inv_phi * (b - a)
    e = a + inv_phi * (b - a)
    fc, uv_c = _distance(pieces, c, clamp, per_piece=True, start_uv=feet)
    fe, uv_e = _distance(pieces, e, clamp, per_piece=True, start_uv=feet)
    fc, fe = sign * fc, sign * fe
    for _ in range(_GOLDEN_ITERATIONS):
        left = fc > fe  # the maximum lies in [a, e]: e ← c, and a new c
        b = np.where(left, e, b)
        a = np.where(left, a, c)
        kept_t, kept_f, kept_uv = (
            np.where(left, c, e),
            np.where(left, fc, fe),
            np.where(left[..., None], uv_c, uv_e),
        )
        new_t = np.where(left, b - inv_phi * (b - a), a + inv_phi * (b - a))
        new_f, new_uv = _distance(pieces, new_t, clamp, per_piece=True, start_uv=kept_uv)
        new_f = sign * new_f
        c, fc, uv_c = (
            np.where(left, new_t, kept_t),
            np.where(left, new_f, kept_f),
            np.where(left[..., None], new_uv, kept_uv),
        )
        e, fe, uv_e = (
            np.where(left, kept_t, new_t),
            np.where(left, kept_f, new_f),
            np.where(left[..., None], kept_uv, new_uv),
        )
    best = np.maximum(fc, fe)
    return sign * best


# The window of the contour error: a point's foot is searched on the path within this arc
# length (mm) either side of where the path is at the point's own time. Wide enough for any real
# lag: 20 mm is the following error of a 10 m/min feed on a position loop of Kv = 8 /s, softer
# than any machine tool's (Kv 20-80 /s; Altintas, "Manufacturing Automation", 2nd ed., ch. 6).
# Narrow enough that a path coming back over itself after more than 20 mm of travel is not
# matched there: a full circle of circumference above 20 mm (radius above 3.2 mm; a ballbar's
# is 50 mm or more) is never matched a lap off.
CONTOUR_WINDOW_MM = 20.0


def contour_error(
    points_mm: np.ndarray,
    path_mm: np.ndarray,
    groups: np.ndarray | None = None,
    window_mm: float = CONTOUR_WINDOW_MM,
    only: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to the nearest point of a sampled path curve, and the arc length
    along the path at that foot point.

    ``points_mm`` ``(N, 3)`` and ``path_mm`` ``(M, 3)``; with ``groups`` (one label per point
    and per path sample, so ``N == M``), each point is compared only with the path samples of
    its own group (its own pass). The path is taken as the polyline through its samples; at
    servo-rate spacing (≈ feed·dt) its chord error is far below the errors measured.

    Where points and path share one timeline (``N == M``, or ``groups``), point i's foot is
    the nearest point of the polyline within ``window_mm`` of arc length either side of path
    sample i (`CONTOUR_WINDOW_MM`: a lag larger than that is no real servo's, and a path that
    comes back over itself further along than that is not matched there). Otherwise the
    whole path is searched. The distance is exact: that of trying every segment in the window
    (`contour_kernel`). Between feet equally near (to 1e-12 mm, a dwell's repeated samples),
    the one nearest sample i in arc length wins.

    ``only`` (N,) bool, optional, on a shared timeline: measure just those points (the others
    NaN), each against the same path as without it (a window's own samples, its context
    searched but not measured).

    Returns ``(distance_mm (N,), foot_arc_mm (N,))``; the arc length restarts in each group.
    """
    from machine_sim.evaluate.contour_kernel import windowed_nearest  # noqa: PLC0415

    if not window_mm > 0.0:
        raise ScenarioError(f"contour error window_mm = {window_mm!r}: expected a length > 0")
    pts = np.asarray(points_mm, dtype=float)
    path = np.asarray(path_mm, dtype=float)
    timed = groups is not None or len(pts) == len(path)
    labels = np.zeros(len(path), dtype=int) if groups is None else np.asarray(groups)
    point_labels = labels if timed else np.zeros(len(pts), dtype=int)
    dist = np.full(len(pts), np.nan)
    foot = np.full(len(pts), np.nan)
    for g in np.unique(labels):
        sel_path = np.flatnonzero(labels == g)
        sel_pts = np.flatnonzero(point_labels == g)
        first_pt = sel_pts[0] if sel_pts.size else 0
        if only is not None and timed:
            sel_pts = sel_pts[np.asarray(only, dtype=bool)[sel_pts]]
        if sel_path.size == 0 or sel_pts.size == 0:
            continue
        poly = np.ascontiguousarray(path[sel_path])
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))))
        if len(poly) == 1:
            dist[sel_pts] = np.linalg.norm(pts[sel_pts] - poly[0], axis=1)
            foot[sel_pts] = 0.0
            continue
        if timed:
            guess = sel_pts - first_pt
            lo, hi = arc[guess] - window_mm, arc[guess] + window_mm
        else:
            from scipy.spatial import cKDTree  # noqa: PLC0415

            guess = np.asarray(cKDTree(poly).query(pts[sel_pts], k=1)[1])
            lo, hi = np.full(len(sel_pts), -np.inf), np.full(len(sel_pts), np.inf)
        dist[sel_pts], foot[sel_pts] = windowed_nearest(
            np.ascontiguousarray(pts[sel_pts]), poly, arc, lo, hi, guess.astype(np.int64)
        )
    return dist, foot


def arc_length_by_group(path_mm: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Arc length along ``path_mm`` ``(N, 3)``, restarting at 0 in each group."""
    steps = np.linalg.norm(np.diff(path_mm, axis=0), axis=1)
    same = groups[1:] == groups[:-1]
    steps = np.where(same, steps, 0.0)
    s = np.concatenate(([0.0], np.cumsum(steps)))
    starts = np.flatnonzero(np.r_[True, ~same])
    offset = np.repeat(s[starts], np.diff(np.r_[starts, len(s)]))
    return s - offset


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (deg) between unit vectors ``(N, 3)``, accurate for small angles (atan2 form)."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.einsum("...i,...i->...", a, b)
    return np.degrees(np.arctan2(cross, dot))
