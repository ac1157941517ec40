"""The pole rule's building blocks: one-sided states, cone crossings and the quintic blend.

Inside the pole cone the pole angle is the quintic Hermite blend in the path parameter λ between
its states (value, d/dλ, d²/dλ²) at the cone's entry and exit (``docs/kinematics.md``); the
states come from the solved samples outside the cone by a one-sided cubic stencil, and the
crossings from the cubic through the samples of the signed distance to the cone.
"""

from __future__ import annotations

import numpy as np

__all__ = ["best_change", "crossing", "layer_widths", "one_sided_state", "quintic_blend"]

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


# The layers: an end's slope and curvature are met within a stretch of the cone short enough
# that their terms turn the pole angle by at most this (rad) ...
_LAYER_TURN_RAD = 0.5 * np.pi
# ... the largest |H1| and |H2| on [0, 1] (H4, H3 mirror them).
_H1_MAX = 0.19753086419753085  # 16 / 81, at t = 1/3
_H2_MAX = 0.01728  # at t = 2/5
# Gauss-Legendre nodes and weights on [0, 1]: exact for the layers' polynomials (degree 8).
_GAUSS_U, _GAUSS_W = np.polynomial.legendre.leggauss(5)
_GAUSS_U, _GAUSS_W = 0.5 * (_GAUSS_U + 1.0), 0.5 * _GAUSS_W


def _h1(t: np.ndarray) -> np.ndarray:
    t2 = t * t
    return t - t2 * t * (6.0 - 8.0 * t + 3.0 * t2)


def _h2(t: np.ndarray) -> np.ndarray:
    t2 = t * t
    return 0.5 * (t2 - t2 * t * (3.0 - 3.0 * t + t2))


def layer_widths(
    width: np.ndarray, left: np.ndarray, right: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The stretches ``(K,)`` at either end of each cone within which the blend meets that
    end's slope and curvature: the whole cone, unless its terms (``width`` × slope × H1,
    ``width``² × curvature × H2) would turn the pole angle by more than `_LAYER_TURN_RAD`
    there. A cone the tool axis dwells in for several moves, leaving it at a high rate of C,
    otherwise took C through hundreds of turns (``docs/kinematics.md``, the blend, step 4)."""
    out = []
    for state in (left, right):
        with np.errstate(divide="ignore"):
            by_slope = _LAYER_TURN_RAD / (_H1_MAX * np.abs(state[..., 1]))
            by_curve = np.sqrt(_LAYER_TURN_RAD / (_H2_MAX * np.abs(state[..., 2])))
        out.append(np.minimum(width, np.minimum(by_slope, by_curve)))
    return out[0], out[1]


def best_change(
    width: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    layers: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Δ* ``(K,)``: the change of the pole angle across each cone that minimises ∫ (dC/dλ)² of
    its blend (``docs/kinematics.md``, the blend, step 3). The blend is C_L + Δ H5(t) plus the
    ends' terms, so Δ* = −(7/10) ∫ (the ends' terms)' H5'(t) dλ: with layers as wide as the
    cone, w (3/20) (C'_L + C'_R) + w² (C''_L − C''_R) / 120."""
    full = width * (
        0.15 * (left[..., 1] + right[..., 1]) + width * (left[..., 2] - right[..., 2]) / 120.0
    )
    if layers is None:
        return full
    b_left, b_right = layers
    if np.array_equal(b_left, width) and np.array_equal(b_right, width):
        return full
    safe = np.where(width > 0.0, width, 1.0)
    terms = np.zeros_like(full)
    for b, state, sign in ((b_left, left, 1.0), (b_right, right, -1.0)):
        r = (b / safe)[..., None]
        h5 = 30.0 * (r * _GAUSS_U) ** 2 * (1.0 - r * _GAUSS_U) ** 2
        d1 = 1.0 - _GAUSS_U**2 * (18.0 - 32.0 * _GAUSS_U + 15.0 * _GAUSS_U**2)  # H1'
        d2 = _GAUSS_U - 0.5 * _GAUSS_U**2 * (9.0 - 12.0 * _GAUSS_U + 5.0 * _GAUSS_U**2)  # H2'
        i1, i2 = np.sum(_GAUSS_W * d1 * h5, axis=-1), np.sum(_GAUSS_W * d2 * h5, axis=-1)
        terms += b * state[..., 1] * i1 + sign * b**2 * state[..., 2] * i2
    return np.where(
        (b_left == width) & (b_right == width), full, np.where(width > 0.0, -0.7 * terms, 0.0)
    )


def quintic_blend(
    t: np.ndarray,
    width: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    layers: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The quintic Hermite blend at ``t = (λ - λ_L) / width`` in [0, 1] between the states
    (value, d/dλ, d²/dλ²) ``left`` at λ_L and ``right`` at λ_L + width; with ``layers``
    (`layer_widths`, each end's), each end's slope and curvature terms on its own stretch
    (``b H1(τ)``, ``b² H2(τ)`` with τ = (λ − λ_L) / b, nought past it; mirrored at the right
    end), which is the same where a layer is the whole cone. C² either way: H1 and H2 meet
    nought with two derivatives at τ = 1."""
    t2, t3 = t * t, t * t * t
    h0 = 1.0 - t3 * (10.0 - 15.0 * t + 6.0 * t2)
    h1, h2 = _h1(t), _h2(t)
    h3 = 0.5 * t3 * (1.0 - 2.0 * t + t2)
    h4 = -t3 * (4.0 - 7.0 * t + 3.0 * t2)
    h5 = 1.0 - h0
    if layers is None or (np.array_equal(layers[0], width) and np.array_equal(layers[1], width)):
        return (
            left[..., 0] * h0
            + right[..., 0] * h5
            + width * (left[..., 1] * h1 + right[..., 1] * h4)
            + width**2 * (left[..., 2] * h2 + right[..., 2] * h3)
        )
    b_left, b_right = layers
    out = left[..., 0] * h0 + right[..., 0] * h5
    for b, state, tau_full, mirror in ((b_left, left, t, False), (b_right, right, 1.0 - t, True)):
        whole = b == width
        safe = np.where(b > 0.0, b, 1.0)
        tau = np.where(whole, tau_full, np.clip(tau_full * width / safe, 0.0, 1.0))
        if mirror:  # H4(t) = −H1(1 − t), H3(t) = H2(1 − t)
            slope, curve = np.where(whole, h4, -_h1(tau)), np.where(whole, h3, _h2(tau))
        else:
            slope, curve = np.where(whole, h1, _h1(tau)), np.where(whole, h2, _h2(tau))
        b_eff = np.where(whole, width, b)
        out = out + b_eff * state[..., 1] * slope + b_eff**2 * state[..., 2] * curve
    return out
