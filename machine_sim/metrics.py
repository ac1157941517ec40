"""Error measures, all in the workpiece frame and in mm.

This module holds the interpolation error of the paper (§6) and the statistics every report
uses (max −, max +, range, as in Tables 4 and 6, and RMS).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from machine_sim.errors import ScenarioError
from machine_sim.toolpath import Pieces

__all__ = ["ErrorStats", "InterpolationError", "error_stats", "interpolation_error"]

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


def error_stats(signed_mm: np.ndarray) -> ErrorStats:
    """Statistics of signed errors (any shape). Max − and max + are clipped at 0: the ends of
    every piece lie on the surface, so a method that never cuts in has max − = 0."""
    d = np.asarray(signed_mm, dtype=float).ravel()
    if d.size == 0:
        raise ScenarioError("no error samples to summarise")
    max_neg = max(0.0, -float(d.min()))
    max_pos = max(0.0, float(d.max()))
    return ErrorStats(max_neg, max_pos, max_neg + max_pos, float(np.sqrt(np.mean(d * d))))


@dataclass(frozen=True)
class InterpolationError:
    """Signed distances ``(L, n, S)`` of the tool point from the surface at piece parameters
    ``t`` (S,), and their statistics. With dense sampling ``extremes`` holds the refined
    per-piece minima and maxima, which the statistics include."""

    t: np.ndarray
    signed_mm: np.ndarray
    stats: ErrorStats
    extremes_mm: np.ndarray | None = None


def _distance(pieces: Pieces, t: np.ndarray, clamp: bool, per_piece: bool = False) -> np.ndarray:
    pts, _ = pieces.evaluate(t, per_piece=per_piece)
    return pieces.surface.signed_distance(pts, clamp=clamp)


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
        d = _distance(pieces, t, clamp)
        return InterpolationError(t, d, error_stats(d))
    if samples != "dense":
        raise ScenarioError(f"[toolpath] samples = {samples!r}: expected 'paper' or 'dense'")
    t = np.linspace(0.0, 1.0, _DENSE_SAMPLES + 1)
    d = _distance(pieces, t, clamp)
    extremes = []
    for sign in (1.0, -1.0):
        k = np.argmax(sign * d, axis=-1)  # (L, n)
        lo = t[np.maximum(k - 1, 0)]
        hi = t[np.minimum(k + 1, len(t) - 1)]
        extremes.append(_golden_max(pieces, lo, hi, sign, clamp))
    ext = np.stack(extremes, axis=-1)  # (L, n, 2)
    all_d = np.concatenate((d.reshape(-1), ext.reshape(-1)))
    return InterpolationError(t, d, error_stats(all_d), ext)


def _golden_max(
    pieces: Pieces, lo: np.ndarray, hi: np.ndarray, sign: float, clamp: bool
) -> np.ndarray:
    """Maximise sign·d(t) on [lo, hi] for every piece at once; returns d at the maximiser."""
    inv_phi = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = lo.copy(), hi.copy()
    c = b - inv_phi * (b - a)
    e = a + inv_phi * (b - a)

    def f(tt: np.ndarray) -> np.ndarray:
        return sign * _distance(pieces, tt, clamp, per_piece=True)

    fc, fe = f(c), f(e)
    for _ in range(_GOLDEN_ITERATIONS):
        left = fc > fe
        b = np.where(left, e, b)
        a = np.where(left, a, c)
        c_new = b - inv_phi * (b - a)
        e_new = a + inv_phi * (b - a)
        # One of the two interior points could be reused; evaluating both keeps it vectorised.
        c, e = c_new, e_new
        fc, fe = f(c), f(e)
    best = np.maximum(fc, fe)
    return sign * best
