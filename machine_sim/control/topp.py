"""Time-optimal speed along a path under axis velocity and acceleration limits (phase plane).

The path is q(s), s the tool-tip arc length, with derivatives q', q'' at nodes s_i. A timing
s(t) gives the axis velocity and acceleration

    q̇ = q' ṡ,        q̈ = q' s̈ + q'' ṡ².

With x = ṡ² and u = s̈ = ½ dx/ds these are linear in (u, x): each axis k bounds x by
(V_k / |q'_k|)² and confines u to an interval whose ends move linearly with x,

    −η A_k ≤ q'_k u + q''_k x ≤ η A_k.

The largest x at which the intervals of all axes still meet is the maximum-velocity curve
(MVC). The time-optimal x(s) from rest to rest is found by the classical forward–backward
integration in the phase plane (Bobrow et al. 1985; Pham 2014 for the reachability view):
forward with the largest u, backward with the smallest, each capped by the MVC and the
given caps. With η = 1 and no other cap, its time is the velocity-and-acceleration optimum,
which no jerk-limited timing can beat: the lower bound the feed report shows.

The loops run over the fine nodes of one segment (hundreds), in plain floats: numpy calls on
five-element arrays would cost more than the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["acceleration_mvc", "phase_plane_profile", "traversal_time"]

_TINY = 1e-12  # a derivative below this (per mm^k) puts no bound on the speed
_MVC_ITERATIONS = 60  # bisection halvings of x: 2^-60 of the bracket, far below round-off


def _u_interval(
    q1: list[float], q2: list[float], a_lim: list[float], x: float
) -> tuple[float, float]:
    """The interval of u = s̈ that keeps every axis's acceleration within its limit at x."""
    lo, hi = -math.inf, math.inf
    for d1, d2, a in zip(q1, q2, a_lim, strict=True):
        if abs(d1) <= _TINY:
            continue  # |q'' x| ≤ a is a bound on x alone: the MVC holds it
        b0 = (-a - d2 * x) / d1
        b1 = (a - d2 * x) / d1
        if b0 > b1:
            b0, b1 = b1, b0
        lo = max(lo, b0)
        hi = min(hi, b1)
    return lo, hi


def acceleration_mvc(
    q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, x_hi: np.ndarray
) -> np.ndarray:
    """The largest x ≤ ``x_hi`` (M,) at each node where the acceleration limits ``a_lim``
    (M, 5) leave some u; q1, q2 are (M, 5). Vectorised bisection: the feasible x form an
    interval [0, x_mvc] because the constraints are linear in (u, x) and hold at x = 0."""
    small = np.abs(q1) <= _TINY
    # Axes that do not move along the path bound x directly.
    with np.errstate(divide="ignore"):
        direct = np.where(small, a_lim / np.maximum(np.abs(q2), _TINY), np.inf).min(axis=1)
    hi = np.minimum(x_hi, direct)
    safe_q1 = np.where(small, 1.0, q1)

    def meets(x: np.ndarray) -> np.ndarray:
        b0 = (-a_lim - q2 * x[:, None]) / safe_q1
        b1 = (a_lim - q2 * x[:, None]) / safe_q1
        lo_k = np.where(small, -np.inf, np.minimum(b0, b1))
        hi_k = np.where(small, np.inf, np.maximum(b0, b1))
        return lo_k.max(axis=1) <= hi_k.min(axis=1)

    ok = meets(hi)
    lo = np.zeros_like(hi)
    top = hi.copy()
    for _ in range(_MVC_ITERATIONS):
        mid = 0.5 * (lo + top)
        good = meets(mid)
        lo = np.where(good, mid, lo)
        top = np.where(good, top, mid)
    return np.where(ok, hi, lo)


def phase_plane_profile(
    s: np.ndarray, q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, x_cap: np.ndarray
) -> np.ndarray:
    """x = ṡ² (M,) at the nodes ``s`` (M,), from rest to rest, time-optimal under the caps
    ``x_cap`` (M,) and the acceleration limits ``a_lim`` (M, 5) (η A per node), for the path
    derivatives ``q1``, ``q2`` (M, 5)."""
    cap = np.minimum(x_cap, acceleration_mvc(q1, q2, a_lim, x_cap))
    cap[0] = cap[-1] = 0.0
    ds = np.diff(s).tolist()
    d1, d2, al = q1.tolist(), q2.tolist(), a_lim.tolist()
    x = cap.tolist()
    m = len(x)
    for i in range(m - 1):  # forward: the largest acceleration
        _, hi = _u_interval(d1[i], d2[i], al[i], x[i])
        x[i + 1] = min(x[i + 1], max(0.0, x[i] + 2.0 * ds[i] * hi))
    for i in range(m - 1, 0, -1):  # backward: the largest deceleration
        lo, _ = _u_interval(d1[i], d2[i], al[i], x[i])
        x[i - 1] = min(x[i - 1], max(0.0, x[i] - 2.0 * ds[i - 1] * lo))
    return np.asarray(x)


def traversal_time(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Time (M,) at each node of the profile x = ṡ²: dt = 2 ds / (ṡ_i + ṡ_(i+1)), exact for
    constant s̈ between nodes."""
    v = np.sqrt(np.maximum(x, 0.0))
    vm = v[1:] + v[:-1]
    dt = np.where(vm > 0, 2.0 * np.diff(s) / np.where(vm > 0, vm, 1.0), np.inf)
    return np.concatenate(([0.0], np.cumsum(dt)))
