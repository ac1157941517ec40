"""A rational Bézier patch's point and derivatives, point by point, compiled (numba).

The arithmetic of `machine_sim.geometry.surfaces.BezierPatch._jet`: the Bernstein bases of
degree n, n − 1 and n − 2 at u and v (``C(n, i) tⁱ (1 − t)ⁿ⁻ⁱ``, by the recurrence of degrees
rather than powers), their derivatives from
``d/dt Bᵢⁿ = n (Bᵢ₋₁ⁿ⁻¹ − Bᵢⁿ⁻¹)`` applied once and twice, the homogeneous sums
``H_ab = Σ_j Σ_i B_j^(b)(v) B_i^(a)(u) P_ji`` and the quotient rule for the cartesian
derivatives. In numpy these were a dozen temporaries of width 3 and 4 per call, several times
the cost of the arithmetic; the nearest-point search calls it in every Newton step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["CONVERGED", "NOT_CONVERGED", "POLE", "nearest_newton", "patch_jet"]

# LLVM may fuse a product and a sum into one FMA (one rounding instead of two): it halves the
# jet's arithmetic. No other fast-math licence (NaN and infinity keep their meaning, sums keep
# their order).
_CONTRACT = {"contract"}


@njit(cache=True, nogil=True, fastmath=_CONTRACT)
def _basis_jet(n: int, t: float, order: int, work: np.ndarray, out: np.ndarray) -> None:
    """B, B' (and B'') of degree n at t into ``out`` (3, n + 1). The bases of degree 0 … n
    come from the recurrence B_i^m = (1 − t) B_i^(m−1) + t B_(i−1)^(m−1) in ``work``
    (n + 1,), so no power is taken; degree n − 1 and n − 2 give the derivatives."""
    out[:, :] = 0.0
    s = 1.0 - t
    for m in range(n + 1):
        if m == 0:
            work[0] = 1.0
        else:
            work[m] = t * work[m - 1]
            for i in range(m - 1, 0, -1):
                work[i] = s * work[i] + t * work[i - 1]
            work[0] = s * work[0]
        if m == n - 1:
            for r in range(n):
                b = n * work[r]
                out[1, r] -= b
                out[1, r + 1] += b
        elif m == n - 2 and order >= 2:
            for r in range(n - 1):
                c = n * (n - 1) * work[r]
                out[2, r] += c
                out[2, r + 1] -= 2.0 * c
                out[2, r + 2] += c
    for i in range(n + 1):
        out[0, i] = work[i]


@njit(cache=True, nogil=True, inline="always", fastmath=_CONTRACT)
def _add_row(h: np.ndarray, m: int, c: float, x: float, y: float, z: float, w: float) -> None:
    """h[m] += c (x, y, z, w)."""
    h[m, 0] += c * x
    h[m, 1] += c * y
    h[m, 2] += c * z
    h[m, 3] += c * w


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_CONTRACT)
def _jet_at(
    points_h: np.ndarray,
    u: float,
    v: float,
    order: int,
    work: np.ndarray,
    bu: np.ndarray,
    bv: np.ndarray,
    h: np.ndarray,
    out: np.ndarray,
) -> float:
    """At one (u, v): ``out[0..2]`` = r, r_u, r_v and, for ``order`` 2, ``out[3..5]`` = r_uu,
    r_uv, r_vv (rows of 3); returns the homogeneous weight H_W. ``bu``, ``bv``, ``h`` are
    scratch arrays (3, nu + 1), (3, nv + 1), (6, 4)."""
    nv1, nu1 = points_h.shape[0], points_h.shape[1]
    _basis_jet(nu1 - 1, u, order, work, bu)
    _basis_jet(nv1 - 1, v, order, work, bv)
    # Row by row: S_a = Σ_i B_i^(a)(u) P_ji (a = 0 … order, 4 coordinates each), then
    # H_ab += B_j^(b)(v) S_a, so each control point is read once and the sums over i are
    # shared by the three v-derivatives.
    h[:, :] = 0.0
    for j in range(nv1):
        s00 = s01 = s02 = s03 = 0.0
        s10 = s11 = s12 = s13 = 0.0
        s20 = s21 = s22 = s23 = 0.0
        for i in range(nu1):
            p0, p1, p2, p3 = (
                points_h[j, i, 0],
                points_h[j, i, 1],
                points_h[j, i, 2],
                points_h[j, i, 3],
            )
            b0, b1, b2 = bu[0, i], bu[1, i], bu[2, i]
            s00 += b0 * p0
            s01 += b0 * p1
            s02 += b0 * p2
            s03 += b0 * p3
            s10 += b1 * p0
            s11 += b1 * p1
            s12 += b1 * p2
            s13 += b1 * p3
            s20 += b2 * p0  # zero unless order 2: _basis_jet clears the row
            s21 += b2 * p1
            s22 += b2 * p2
            s23 += b2 * p3
        c0, c1 = bv[0, j], bv[1, j]
        _add_row(h, 0, c0, s00, s01, s02, s03)  # H00
        _add_row(h, 1, c0, s10, s11, s12, s13)  # H10
        _add_row(h, 2, c1, s00, s01, s02, s03)  # H01
        if order >= 2:
            c2 = bv[2, j]
            _add_row(h, 3, c0, s20, s21, s22, s23)  # H20
            _add_row(h, 4, c1, s10, s11, s12, s13)  # H11
            _add_row(h, 5, c2, s00, s01, s02, s03)  # H02
    w = h[0, 3]
    inv_w = 1.0 / w
    w_u, w_v = h[1, 3], h[2, 3]
    for c in range(3):
        r = h[0, c] * inv_w
        # quotient rule: w r = X  ⇒  w r_u + w_u r = X_u
        r_u = (h[1, c] - w_u * r) * inv_w
        r_v = (h[2, c] - w_v * r) * inv_w
        out[0, c], out[1, c], out[2, c] = r, r_u, r_v
        if order >= 2:
            # differentiate again: w r_uu + 2 w_u r_u + w_uu r = X_uu, etc.
            out[3, c] = (h[3, c] - 2.0 * w_u * r_u - h[3, 3] * r) * inv_w
            out[4, c] = (h[4, c] - w_u * r_v - w_v * r_u - h[4, 3] * r) * inv_w
            out[5, c] = (h[5, c] - 2.0 * w_v * r_v - h[5, 3] * r) * inv_w
    return w


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_CONTRACT)
def patch_jet(
    points_h: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    order: int,
    work: np.ndarray,
    out: np.ndarray,
    weight: np.ndarray,
) -> None:
    """At every (u[k], v[k]): ``out[0..2, k]`` = r, r_u, r_v and, for ``order`` 2,
    ``out[3..5, k]`` = r_uu, r_uv, r_vv (each (N, 3)); ``weight[k]`` the homogeneous weight
    H_W (a pole where it vanishes; the caller decides what that means)."""
    bu = np.zeros((3, points_h.shape[1]))
    bv = np.zeros((3, points_h.shape[0]))
    h = np.zeros((6, 4))
    row = np.zeros((6, 3))
    for k in range(u.shape[0]):
        weight[k] = _jet_at(points_h, u[k], v[k], order, work, bu, bv, h, row)
        for m in range(3 * order):
            for c in range(3):
                out[m, k, c] = row[m, c]


# What `nearest_newton` says of each point.
CONVERGED, POLE, NOT_CONVERGED = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_CONTRACT)
def _newton_step(
    jet: np.ndarray,
    p: np.ndarray,
    x0: float,
    x1: float,
    lower: float,
    upper: float,
    max_step: float,
    grad_rounding: float,
) -> tuple[float, float, float, float, float, bool]:
    """From the jet at (x0, x1): the (cut) Newton step, the free gradient, f = ½|r − p|²,
    and whether the gradient is zero to within its own rounding."""
    d0, d1, d2 = jet[0, 0] - p[0], jet[0, 1] - p[1], jet[0, 2] - p[2]
    f0 = 0.5 * (d0 * d0 + d1 * d1 + d2 * d2)
    g0 = jet[1, 0] * d0 + jet[1, 1] * d1 + jet[1, 2] * d2
    g1 = jet[2, 0] * d0 + jet[2, 1] * d1 + jet[2, 2] * d2
    n00 = jet[1, 0] * jet[1, 0] + jet[1, 1] * jet[1, 1] + jet[1, 2] * jet[1, 2]
    n01 = jet[1, 0] * jet[2, 0] + jet[1, 1] * jet[2, 1] + jet[1, 2] * jet[2, 2]
    n11 = jet[2, 0] * jet[2, 0] + jet[2, 1] * jet[2, 1] + jet[2, 2] * jet[2, 2]
    h00 = n00 + (jet[3, 0] * d0 + jet[3, 1] * d1 + jet[3, 2] * d2)
    h01 = n01 + (jet[4, 0] * d0 + jet[4, 1] * d1 + jet[4, 2] * d2)
    h11 = n11 + (jet[5, 0] * d0 + jet[5, 1] * d1 + jet[5, 2] * d2)
    # The gradient is zero to within its rounding: eps times |r_a| (|d| + |r|).
    size = math.sqrt(2.0 * f0) + math.sqrt(jet[0, 0] ** 2 + jet[0, 1] ** 2 + jet[0, 2] ** 2)
    noise0, noise1 = grad_rounding * math.sqrt(n00) * size, grad_rounding * math.sqrt(n11) * size
    # Projected Newton (Bertsekas 1982): a variable on a bound with the gradient pushing
    # outwards is held; its row and column become the identity's.
    if (x0 <= lower and g0 > 0.0) or (x0 >= upper and g0 < 0.0):
        g0, h00, h01, n00, n01 = 0.0, 1.0, 0.0, 1.0, 0.0
    if (x1 <= lower and g1 > 0.0) or (x1 >= upper and g1 < 0.0):
        g1, h11, h01, n11, n01 = 0.0, 1.0, 0.0, 1.0, 0.0
    det = h00 * h11 - h01 * h01
    if not (h00 > 0.0 and det > 0.0):  # not positive definite: Gauss–Newton
        h00, h01, h11 = n00, n01, n11
        det = h00 * h11 - h01 * h01
    s0 = -(h11 * g0 - h01 * g1) / det
    s1 = -(h00 * g1 - h01 * g0) / det
    cut = min(1.0, max_step / max(abs(s0), abs(s1), 1e-300))
    stalled = abs(g0) <= noise0 and abs(g1) <= noise1
    return s0 * cut, s1 * cut, g0, g1, f0, stalled


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_CONTRACT)
def _line_search(
    points_h: np.ndarray,
    work: np.ndarray,
    p: np.ndarray,
    x: tuple[float, float, float, float, float, float, float],
    bounds: tuple[float, float],
    tol: np.ndarray,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[float, float]:
    """Backtracking along the projected arc clip(x + α step), α = 1, ½, ¼, … (Armijo); ``x``
    is (x0, x1, step0, step1, g0, g1, f0). The first point accepted, or x itself."""
    x0, x1, s0, s1, g0, g1, f0 = x
    lower, upper = bounds
    w_pole, tiny_step, armijo, halvings = tol[0], tol[4], tol[5], int(tol[6])
    bu, bv, h, jet = scratch
    alpha = 1.0
    for _ in range(halvings + 1):
        t0 = min(max(x0 + alpha * s0, lower), upper)
        t1 = min(max(x1 + alpha * s1, lower), upper)
        e0, e1 = t0 - x0, t1 - x1
        f_trial = math.nan
        if _jet_at(points_h, t0, t1, 1, work, bu, bv, h, jet) > w_pole:  # else beyond a pole
            q0, q1, q2 = jet[0, 0] - p[0], jet[0, 1] - p[1], jet[0, 2] - p[2]
            f_trial = 0.5 * (q0 * q0 + q1 * q1 + q2 * q2)
        if f_trial <= f0 + armijo * (g0 * e0 + g1 * e1) or (
            max(abs(e0), abs(e1)) <= tiny_step and math.isfinite(f_trial)
        ):
            return t0, t1
        alpha *= 0.5
    return x0, x1


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_CONTRACT)
def nearest_newton(
    points_h: np.ndarray,
    work: np.ndarray,
    points: np.ndarray,
    uv: np.ndarray,
    lower: float,
    upper: float,
    tol: np.ndarray,
    status: np.ndarray,
) -> None:
    """(Projected) Newton on f = ½|r(u, v) − p|² for each point ``points[k]`` (N, 3) from
    ``uv[k]`` (N, 2), in place; `BezierPatch.nearest` states the method. ``tol`` holds
    (pole weight, step tolerance, gradient rounding, largest step, tiny step, Armijo constant,
    halvings, iterations). ``status[k]`` is `CONVERGED`, `POLE` (the weight vanished at a
    Newton point) or `NOT_CONVERGED`."""
    w_pole, step_tol, grad_rounding, max_step = tol[0], tol[1], tol[2], tol[3]
    iterations = int(tol[7])
    bu = np.zeros((3, points_h.shape[1]))
    bv = np.zeros((3, points_h.shape[0]))
    h = np.zeros((6, 4))
    jet = np.zeros((6, 3))
    scratch = (bu, bv, h, np.zeros((6, 3)))
    for k in range(points.shape[0]):
        p = points[k]
        x0, x1 = uv[k, 0], uv[k, 1]
        status[k] = NOT_CONVERGED
        for _ in range(iterations):
            if not _jet_at(points_h, x0, x1, 2, work, bu, bv, h, jet) > w_pole:
                status[k] = POLE
                break
            s0, s1, g0, g1, f0, stalled = _newton_step(
                jet, p, x0, x1, lower, upper, max_step, grad_rounding
            )
            if not stalled and max(abs(s0), abs(s1)) <= min(step_tol, tol[4]):
                # The line search would take this step whole (it is below its tiny step)
                # unless the trial point's weight fell below the pole's, within 1e-13 of
                # here: the last step, without the jet the search would spend on it (the
                # caller's jet at the result still names a pole).
                new0 = min(max(x0 + s0, lower), upper)
                new1 = min(max(x1 + s1, lower), upper)
            else:
                new0, new1 = _line_search(
                    points_h, work, p, (x0, x1, s0, s1, g0, g1, f0), (lower, upper), tol, scratch
                )
            moved = max(abs(new0 - x0), abs(new1 - x1))
            x0, x1 = new0, new1
            if stalled or moved <= step_tol:
                status[k] = CONVERGED
                break
        uv[k, 0], uv[k, 1] = x0, x1
