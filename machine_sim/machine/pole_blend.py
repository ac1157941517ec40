"""The pole rule's building blocks: one-sided states, cone crossings and the quintic blend.

Inside the pole cone the pole angle is the quintic Hermite blend in the path parameter λ between
its states (value, d/dλ, d²/dλ²) at the cone's entry and exit (``docs/kinematics.md``); the
states come from the solved samples outside the cone by a one-sided cubic stencil, and the
crossings from the cubic through the samples of the signed distance to the cone.
"""

from __future__ import annotations

import numpy as np

__all__ = ["crossing", "one_sided_state", "quintic_blend"]

# Points of the one-sided stencil that estimates C, dC/dλ and d²C/dλ² just outside a cone:
# the cubic through 4 solved samples is exact for cubics, so its value is 4th-, its slope 3rd-
# and its curvature 2nd-order accurate in the sample spacing.
_STENCIL = 4
# Bisection steps locating a cone boundary inside its bracketing sample interval: 2**-64 of the
# interval is below float64 resolution of λ.
_BISECTIONS = 64


def _local_polynomial(
    lam: np.ndarray, values: np.ndarray, at: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``p`` of the polynomial through ``(lam, values)`` (shape (R, K)) in powers
    of ``(λ - at) / scale``, and the ``scale``; shapes (R, K) and (R,)."""
    u = lam - at[:, None]
    scale = np.max(np.abs(u), axis=-1)
    scale = np.where(scale > 0.0, scale, 1.0)
    u = u / scale[:, None]
    vandermonde = u[..., None] ** np.arange(lam.shape[-1])
    return np.linalg.solve(vandermonde, values[..., None])[..., 0], scale


def _state_at(lam: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Value, first and second λ-derivative at ``at`` of the polynomial through the K nodes
    ``(lam, values)`` (shape (R, K), K <= 4); shape (R, 3). K = 1 gives zero derivatives."""
    state = np.zeros((len(at), 3))
    k = lam.shape[-1]
    p, scale = _local_polynomial(lam, values, at)
    state[:, 0] = p[:, 0]
    if k > 1:
        state[:, 1] = p[:, 1] / scale
    if k > 2:
        state[:, 2] = 2.0 * p[:, 2] / scale**2
    return state


def one_sided_state(
    lam: np.ndarray,
    c: np.ndarray,
    path: np.ndarray,
    edge: np.ndarray,
    step: int,
    available: np.ndarray,
    at: np.ndarray,
) -> np.ndarray:
    """C's state (value, dC/dλ, d²C/dλ²) at ``at`` from the solved samples ``edge``,
    ``edge + step``, ... (at most `_STENCIL`, at most ``available``); shape (R, 3)."""
    state = np.zeros((len(edge), 3))
    count = np.minimum(available, _STENCIL)
    for k in np.unique(count):  # at most _STENCIL groups
        rows = np.flatnonzero(count == k)
        nodes = edge[rows, None] + step * np.arange(k)
        state[rows] = _state_at(lam[path[rows, None], nodes], c[path[rows, None], nodes], at[rows])
    return state


def crossing(
    lam: np.ndarray, outside: np.ndarray, path: np.ndarray, lo: np.ndarray, outside_at_lo: bool
) -> np.ndarray:
    """λ in ``[lam[lo], lam[lo + 1]]`` where the cubic through the 4 samples of ``outside``
    around that interval (fewer on a shorter path) crosses zero; ``outside`` is >= 0 out of
    the cone and < 0 in it, ``outside_at_lo`` says which side ``lo`` is on."""
    n = lam.shape[-1]
    k = min(_STENCIL, n)
    nodes = np.clip(lo - (k // 2 - 1), 0, n - k)[:, None] + np.arange(k)
    rows = path[:, None]
    a, b = lam[path, lo], lam[path, lo + 1]
    p, scale = _local_polynomial(lam[rows, nodes], outside[rows, nodes], a)
    sign = 1.0 if outside_at_lo else -1.0
    for _ in range(_BISECTIONS):  # a moves while sign * p >= 0 (outside), b otherwise
        mid = 0.5 * (a + b)
        u = (mid - lam[path, lo]) / scale
        value = np.polynomial.polynomial.polyval(u, p.T, tensor=False)
        keep_outside = sign * value >= 0.0
        a, b = np.where(keep_outside, mid, a), np.where(keep_outside, b, mid)
    return 0.5 * (a + b)


def quintic_blend(
    t: np.ndarray, width: np.ndarray, left: np.ndarray, right: np.ndarray
) -> np.ndarray:
    """The quintic Hermite blend at ``t = (λ - λ_L) / width`` in [0, 1] between the states
    (value, d/dλ, d²/dλ²) ``left`` at λ_L and ``right`` at λ_L + width."""
    t2, t3 = t * t, t * t * t
    h0 = 1.0 - t3 * (10.0 - 15.0 * t + 6.0 * t2)
    h1 = t - t3 * (6.0 - 8.0 * t + 3.0 * t2)
    h2 = 0.5 * (t2 - t3 * (3.0 - 3.0 * t + t2))
    h3 = 0.5 * t3 * (1.0 - 2.0 * t + t2)
    h4 = -t3 * (4.0 - 7.0 * t + 3.0 * t2)
    h5 = 1.0 - h0
    return (
        left[..., 0] * h0
        + right[..., 0] * h5
        + width * (left[..., 1] * h1 + right[..., 1] * h4)
        + width**2 * (left[..., 2] * h2 + right[..., 2] * h3)
    )
