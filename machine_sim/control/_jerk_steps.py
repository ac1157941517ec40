"""The jerk limiter's per-sample preparation in one compiled pass: the targets clamped into the
set ruckig accepts, and which commanded steps are feasible constant-jerk cycles.

Both were a dozen whole-array numpy expressions each (~0.6 µs a cycle, more than the rest of
the stage where ruckig is idle). The kernel evaluates the same expressions, operation for
operation in the same order, so that its results are those of the numpy code bit for bit
(`tests/test_j_window.py` checks it against that code on seeded random values with limits,
zeros and NaN among them). Compiled without ``fastmath``: no reassociation, no fused
multiply-add. The formulas and their reasons are in `machine_sim.control.jerk_limit`
(``_clamp_targets``, ``_feasible_steps``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["clamp_targets", "feasible_steps"]


@njit(cache=True, nogil=True, inline="always")
def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip(x, lo, hi)`` for one float: NaN passes, else max then min (numpy's
    ``_NPY_MIN(_NPY_MAX(x, lo), hi)``)."""
    if math.isnan(x):
        return x
    y = x if x > lo else lo
    return y if y < hi else hi


@njit(cache=True, nogil=True)
def clamp_targets(
    v: np.ndarray, a: np.ndarray, a_cap: np.ndarray, v_inside: np.ndarray, two_j: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clamped target velocities and accelerations ``(N, 5)`` (SI) and where they changed.

    ``a_cap`` = ``min(a_max, sqrt(2 j_max v_max)) * inside``, ``v_inside`` = ``v_max * inside``,
    ``two_j`` = ``2 j_max``, each ``(5,)``: the numpy code's per-axis factors, computed there.
    """
    n, m = v.shape
    v_t = np.empty((n, m))
    a_t = np.empty((n, m))
    clamped = np.zeros((n, m), dtype=np.bool_)
    for i in range(n):
        for k in range(m):
            ak = _clip(a[i, k], -a_cap[k], a_cap[k])
            reach = ak * ak / two_j[k]
            hi = v_inside[k] - (reach if ak < 0.0 else 0.0)
            lo = -v_inside[k] + (reach if ak > 0.0 else 0.0)
            vk = _clip(v[i, k], lo, hi)
            v_t[i, k], a_t[i, k] = vk, ak
            finite = math.isfinite(v[i, k]) and math.isfinite(a[i, k])
            clamped[i, k] = finite and (vk != v[i, k] or ak != a[i, k])
    return v_t, a_t, clamped


@njit(cache=True, nogil=True)
def feasible_steps(
    p: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    v_lim: np.ndarray,
    a_lim: np.ndarray,
    j_lim: np.ndarray,
    dt_s: float,
    dt2: float,
    dt3: float,
) -> np.ndarray:
    """``(N, 5)``: True where the step from sample i − 1 to i is one feasible constant-jerk
    cycle (row 0 False). ``v_lim``, ``a_lim``, ``j_lim`` are the limits times the margin,
    ``dt2``, ``dt3`` = ``dt_s**2``, ``dt_s**3`` as Python computes them."""
    n, m = p.shape
    ok = np.zeros((n, m), dtype=np.bool_)
    for i in range(1, n):
        for k in range(m):
            p0, v0, a0 = p[i - 1, k], v[i - 1, k], a[i - 1, k]
            p1, v1, a1 = p[i, k], v[i, k], a[i, k]
            j = (a1 - a0) / dt_s
            p_pred = p0 + v0 * dt_s + a0 * dt2 / 2 + j * dt3 / 6
            v_pred = v0 + a0 * dt_s + j * dt2 / 2
            j_eff = abs(j) + 6.0 * abs(p1 - p_pred) / dt3 + 2.0 * abs(v1 - v_pred) / dt2
            t_ext = -a0 / j if j != 0 else -1.0
            if t_ext > 0 and t_ext < dt_s:
                v_ext = v0 + a0 * t_ext + j * (t_ext * t_ext) / 2
            else:
                v_ext = v1
            ok[i, k] = (
                abs(v1) <= v_lim[k]
                and abs(v_ext) <= v_lim[k]
                and abs(a1) <= a_lim[k]
                and j_eff <= j_lim[k]
            )
    return ok
