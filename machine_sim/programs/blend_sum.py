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
(a blend wider than half a move, λ > ½). Where one span alone covers σ and it is that of the
nearest corner, the value is mode_blend's own expression, bit for bit; where several do, or
only a farther corner's, the polyline of σ's move plus every covering span's ``c_k``.

The sum holds in a chart whose coordinates do not depend on the corner (q, tcp); the vector
chart's base is each corner's own tool axis, so its blends never overlap
(`machine_sim.programs.blend_widen` widens only tcp blends). A span never crosses a corner
that keeps its stop (λ = 0) or a blend it may not overlap, so a move inside a span has a
blended end, whose ``x``, ``a``, ``b`` give the move's polyline.
"""

from __future__ import annotations

import numpy as np

__all__ = ["chart_sum", "legs"]


def legs(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """α(w), β(w): the quintic Bernstein weights of a blend's incoming and outgoing legs
    (`machine_sim.programs.mode_blend`)."""
    # b0 + 0.6 b1 + 0.2 b2 and 0.2 b3 + 0.6 b4 + b5 of the Bernstein basis b_i = C(5, i)
    # w^i v^(5−i), factored: v³ (v² + 3 w v + 2 w²) and w³ (2 v² + 3 w v + w²), a third of
    # the operations (the planner's verification evaluates it at every sample in a blend).
    v = 1.0 - w
    wv, w2, v2 = w * v, w * w, v * v
    return v2 * v * (v2 + 3.0 * wv + 2.0 * w2), w2 * w * (2.0 * v2 + 3.0 * wv + w2)


def _own(x: np.ndarray, a: np.ndarray, b: np.ndarray, lam: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``x_k + λ (−α a + β b)``: a blend's chart value at ``s = σ − k`` inside its span."""
    alpha, beta = legs((s + lam) / (2.0 * lam))
    return x + lam[:, None] * (-alpha[:, None] * a + beta[:, None] * b)


def _ramp(a: np.ndarray, b: np.ndarray, lam: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``c_k``: what corner k's blend adds to the polyline at ``s = σ − k`` in its span."""
    alpha, beta = legs((s + lam) / (2.0 * lam))
    leg = np.where((s < 0.0)[:, None], a, b)
    return lam[:, None] * (-alpha[:, None] * a + beta[:, None] * b) - s[:, None] * leg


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
        lam = half_width[c]
        return rows, _own(x[c], a[c], b[c], lam, sigma[rows] - k[rows]), c
    count = own.astype(np.int64)
    corner = np.where(own, k - 1, -1)
    covering = []
    for offset in (o for o in range(-reach, reach + 1) if o):
        j = np.clip(k + offset, 1, n_moves - 1)
        hit = (k + offset == j) & (np.abs(sigma - j) < half_width[j - 1])
        if hit.any():
            covering.append((j, hit))
            count += hit
            corner = np.where(hit & (corner < 0), j - 1, corner)
    rows = np.flatnonzero(count > 0)
    out = np.empty((len(rows), 6))
    alone = own[rows] & (count[rows] == 1)
    r = rows[alone]
    c = k[r] - 1
    out[alone] = _own(x[c], a[c], b[c], half_width[c], sigma[r] - k[r])
    if alone.all():
        return rows, out, corner[rows]
    shared = rows[~alone]
    sig = sigma[shared]
    # The polyline of σ's move m from a blended end: point m + 1 (corner m) or point m.
    m = np.clip(np.floor(sig).astype(np.int64), 0, n_moves - 1)
    end = np.minimum(m, n_moves - 2)
    by_end = (m <= n_moves - 2) & (half_width[end] > 0.0)
    start = np.maximum(m - 1, 0)
    p0 = np.where(by_end[:, None], x[end] - a[end], x[start])
    p1 = np.where(by_end[:, None], x[end], x[start] + b[start])
    value = p0 + (sig - m)[:, None] * (p1 - p0)
    for j, hit in [(k, own), *covering]:
        mine = hit[shared]
        if mine.any():
            cj = j[shared[mine]] - 1
            value[mine] += _ramp(a[cj], b[cj], half_width[cj], sig[mine] - cj - 1)
    out[~alone] = value
    return rows, out, corner[rows]
