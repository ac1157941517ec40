"""A program's blended chart coordinates where neighbouring corners' blends overlap.

In a chart where a program's moves are straight (`machine_sim.programs.mode_blend`), the
unblended path is the polyline ``x(σ) = x_0 + a_1 σ + Σ_k (b_k − a_k) max(σ − k, 0)``, one
move a unit of σ, ``a_k`` and ``b_k`` the velocities per σ of the moves ending and starting at
point k. The blend of corner k replaces its ramp ``max(s, 0)`` (s = σ − k) by the quintic's

    R_λ(s) = λ β(w),  w = (s + λ) / 2λ,  β = 0.2 B3 + 0.6 B4 + B5 (the legs' weight),

which equals ``max(s, 0)`` for |s| ≥ λ and meets it there with the same first and second
derivatives: on [k − λ, k + λ] ``x_k + λ (−α a_k + β b_k)`` (mode_blend's construction) is
``x_k + a_k s + (b_k − a_k) R_λ(s)``, since −α + β = s / λ. Each corner's ramp enters the sum
on its own, so the blended path is

    x(σ) = polyline(σ) + Σ_k c_k(σ),  c_k = λ_k (−α a_k + β b_k) − s (a_k if s < 0 else b_k),

which is zero outside [k − λ_k, k + λ_k] and C² everywhere, whether or not the spans overlap
(a blend wider than half a move, λ > ½). Where no span is wider than half a move, the value
is mode_blend's own expression of the nearest corner's blend, bit for bit; otherwise the
polyline of σ's move plus every covering span's ``c_k``.

The sum holds in a chart whose coordinates do not depend on the corner (q, tcp); the vector
chart's base is each corner's own tool axis, so its blends never overlap
(`machine_sim.programs.blend_widen` widens only tcp and q blends). A span never crosses a corner
that keeps its stop (λ = 0) or a blend it may not overlap, so a move inside a span has a
blended end, whose ``x``, ``a``, ``b`` give the move's polyline.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["chart_sum", "legs", "ramps"]


def legs(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """α(w), β(w): the quintic Bernstein weights of a blend's incoming and outgoing legs
    (`machine_sim.programs.mode_blend`)."""
    # b0 + 0.6 b1 + 0.2 b2 and 0.2 b3 + 0.6 b4 + b5 of the Bernstein basis b_i = C(5, i)
    # w^i v^(5−i), factored: v³ (v² + 3 w v + 2 w²) and w³ (2 v² + 3 w v + w²), a third of
    # the operations (the planner's verification evaluates it at every sample in a blend).
    v = 1.0 - w
    wv, w2, v2 = w * v, w * w, v * v
    return v2 * v * (v2 + 3.0 * wv + 2.0 * w2), w2 * w * (2.0 * v2 + 3.0 * wv + w2)


def ramps(s: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R1(s) − s₊ and R2(s) − s₊² / 2 at ``s`` in [−λ, λ] (shapes alike): the ramps of a
    blend's velocity and curvature jumps (`machine_sim.programs.curved_blend`)."""
    w = (s + lam) / (2.0 * lam)
    v = 1.0 - w
    w3 = w * w * w
    beta = w3 * (2.0 * v * v + 3.0 * w * v + w * w)
    gamma = w3 * (0.5 * w - v * v)
    ahead = np.maximum(s, 0.0)
    return lam * beta - ahead, lam * lam * gamma - 0.5 * ahead * ahead


@njit(cache=True, nogil=True)
def _weights(w: float) -> tuple[float, float]:
    """`legs` at one w, in the same operations (the kernels' values are numpy's, bit for bit)."""
    v = 1.0 - w
    wv, w2, v2 = w * v, w * w, v * v
    return v2 * v * (v2 + 3.0 * wv + 2.0 * w2), w2 * w * (2.0 * v2 + 3.0 * wv + w2)


@njit(cache=True, nogil=True)
def _own(
    sigma: np.ndarray,
    k: np.ndarray,
    half_width: np.ndarray,
    x: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
) -> np.ndarray:
    """``x_k + λ (−α a + β b)``: each σ's value in the span of its nearest corner ``k``
    (mode_blend's expression, its operations in numpy's order: the same values bit for bit)."""
    out = np.empty((len(sigma), 6))
    for i in range(len(sigma)):
        c = k[i] - 1
        lam = half_width[c]
        alpha, beta = _weights((sigma[i] - k[i] + lam) / (2.0 * lam))
        for d in range(6):
            out[i, d] = x[c, d] + lam * (-alpha * a[c, d] + beta * b[c, d])
    return out


def chart_sum(
    sigma: np.ndarray, half_width: np.ndarray, x: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows of ``sigma`` (N,) (move σ in [0, M]) inside a blend's span, their chart
    coordinates ``(n, 6)`` and one corner (array index) whose span covers each (its chart is
    theirs); ``half_width`` λ and ``x``, ``a``, ``b`` over the ``M − 1`` corners (corner
    k − 1 at point k)."""
    n_moves = len(half_width) + 1
    k = np.clip(np.rint(sigma).astype(np.int64), 1, n_moves - 1)
    own = np.abs(sigma - k) < half_width[k - 1]
    reach = int(np.ceil(half_width.max(initial=0.0) - 0.5))
    if reach == 0:  # no span is wider than half a move: the nearest corner's alone
        rows = np.flatnonzero(own)
        c = k[rows] - 1
        return rows, _own(sigma[rows], k[rows], half_width, x, a, b), c
    inside, value, corner = _summed(sigma, k, half_width, x, a, b, reach)
    rows = np.flatnonzero(inside)
    return rows, value[rows], corner[rows]


@njit(cache=True, nogil=True)
def _summed(
    sigma: np.ndarray,
    k: np.ndarray,
    half_width: np.ndarray,
    x: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    reach: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`chart_sum` where spans overlap, row by row: whether each σ is inside a span, its
    value (the polyline of its move plus every covering span's ``c_k``) and the first corner
    covering it."""
    n, n_moves = len(sigma), len(half_width) + 1
    inside = np.zeros(n, dtype=np.bool_)
    value = np.zeros((n, 6))
    corner = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        sig = sigma[i]
        for offset in range(-reach, reach + 1):
            j = k[i] + offset
            if j < 1 or j > n_moves - 1:
                continue
            lam = half_width[j - 1]
            s = sig - j
            if not abs(s) < lam:
                continue
            if corner[i] < 0:
                corner[i] = j - 1
                inside[i] = True
                # The polyline of σ's move m from a blended end: point m + 1 or point m.
                m = min(max(int(np.floor(sig)), 0), n_moves - 1)
                if m <= n_moves - 2 and half_width[m] > 0.0:
                    for d in range(6):
                        value[i, d] = x[m, d] + (sig - m - 1.0) * a[m, d]
                else:
                    for d in range(6):
                        value[i, d] = x[m - 1, d] + (sig - m) * b[m - 1, d]
            # c_k = λ (−α a + β b) − s (a if s < 0 else b), as weights of a and b.
            alpha, beta = _weights((s + lam) / (2.0 * lam))
            weight_a = -lam * alpha - min(s, 0.0)
            weight_b = lam * beta - max(s, 0.0)
            for d in range(6):
                value[i, d] += weight_a * a[j - 1, d] + weight_b * b[j - 1, d]
    return inside, value, corner
