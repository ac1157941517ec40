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

Near a zero-inertia point (an axis reversing, q'_k → 0 while q''_k is not) the MVC can admit
an x at which only a large |u| keeps that axis within its limit: in continuous time it holds
for an instant, but a step of Δs to the next node at that u takes x from the node below zero,
and the forward pass would stop the tool there (a stall: two nodes at rest). So each interior
node also keeps x where one step at some admissible u changes x by at most `_STEP_SHARE` of it,
forward (u = the largest) and backward (u = the smallest): hi ≥ −κ x / 2Δs⁺ and
lo ≤ κ x / 2Δs⁻. The set of such x is again an interval [0, X] (linear constraints in (u, x),
all holding at x = 0), found by bisection; where u = 0 is admissible, as almost everywhere, it
changes nothing. With it no interior node is brought to rest: the forward step keeps at least
(1 − κ) of x, and the backward step as much.

The loops run over the fine nodes of one segment, node by node and compiled (numba): numpy
calls on five-element arrays would cost more than the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["acceleration_mvc", "phase_plane_profile", "traversal_time"]

_TINY = 1e-12  # a derivative below this (per mm^k) puts no bound on the speed
_MVC_ITERATIONS = 60  # bisection halvings of x: 2^-60 of the bracket, far below round-off
_STEP_SHARE = 0.5  # κ: the share of x one node step may take away at an admissible u


@njit(cache=True, nogil=True, error_model="numpy")
def _u_interval(
    q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, i: int, x: float
) -> tuple[float, float]:
    """The interval of u = s̈ that keeps every axis's acceleration within its limit at x, at
    node i."""
    lo, hi = -math.inf, math.inf
    for k in range(q1.shape[1]):
        d1, d2, a = q1[i, k], q2[i, k], a_lim[i, k]
        if abs(d1) <= _TINY:
            continue  # |q'' x| ≤ a is a bound on x alone: the MVC holds it
        b0 = (-a - d2 * x) / d1
        b1 = (a - d2 * x) / d1
        if b0 > b1:
            b0, b1 = b1, b0
        lo = max(lo, b0)
        hi = min(hi, b1)
    return lo, hi


@njit(cache=True, nogil=True, error_model="numpy")
def _mvc(q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, x_hi: np.ndarray) -> np.ndarray:
    """`acceleration_mvc`, node by node."""
    m, n_axes = q1.shape
    out = np.empty(m)
    for i in range(m):
        hi = x_hi[i]
        for k in range(n_axes):  # axes that do not move along the path bound x directly
            if abs(q1[i, k]) <= _TINY:
                hi = min(hi, a_lim[i, k] / max(abs(q2[i, k]), _TINY))
        lo_u, hi_u = _u_interval(q1, q2, a_lim, i, hi)
        if lo_u <= hi_u:
            out[i] = hi
            continue
        lo, top = 0.0, hi
        for _ in range(_MVC_ITERATIONS):
            mid = 0.5 * (lo + top)
            lo_u, hi_u = _u_interval(q1, q2, a_lim, i, mid)
            if lo_u <= hi_u:
                lo = mid
            else:
                top = mid
        out[i] = lo
    return out


def acceleration_mvc(
    q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, x_hi: np.ndarray
) -> np.ndarray:
    """The largest x ≤ ``x_hi`` (M,) at each node where the acceleration limits ``a_lim``
    (M, 5) leave some u; q1, q2 are (M, 5). Bisection: the feasible x form an interval
    [0, x_mvc] because the constraints are linear in (u, x) and hold at x = 0."""
    q1, q2, a_lim = (np.ascontiguousarray(v, dtype=float) for v in (q1, q2, a_lim))
    x_hi = np.ascontiguousarray(np.broadcast_to(x_hi, q1.shape[:1]), dtype=float)
    return _mvc(q1, q2, a_lim, x_hi)


@njit(cache=True, nogil=True, error_model="numpy")
def _steps_within(
    q1: np.ndarray,
    q2: np.ndarray,
    a_lim: np.ndarray,
    i: int,
    x: float,
    ds_next: float,
    ds_prev: float,
) -> bool:
    """Whether x at node i admits some u and one step either way keeps (1 − κ) of it (module
    docstring)."""
    lo, hi = _u_interval(q1, q2, a_lim, i, x)
    kx = _STEP_SHARE * x
    return lo <= hi and 2.0 * ds_next * hi + kx >= 0.0 and kx - 2.0 * ds_prev * lo >= 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def _step_caps(
    s: np.ndarray, q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, x: np.ndarray
) -> None:
    """Lower each interior node's x, in place, to the largest that `_steps_within` admits."""
    for i in range(1, x.shape[0] - 1):
        ds_next, ds_prev = s[i + 1] - s[i], s[i] - s[i - 1]
        if _steps_within(q1, q2, a_lim, i, x[i], ds_next, ds_prev):
            continue
        lo, top = 0.0, x[i]
        for _ in range(_MVC_ITERATIONS):
            mid = 0.5 * (lo + top)
            if _steps_within(q1, q2, a_lim, i, mid, ds_next, ds_prev):
                lo = mid
            else:
                top = mid
        x[i] = lo


@njit(cache=True, nogil=True, error_model="numpy")
def _forward_backward(
    s: np.ndarray, q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, x: np.ndarray
) -> None:
    """The forward (largest acceleration) and backward (largest deceleration) integrations,
    in place on the capped x."""
    m = x.shape[0]
    for i in range(m - 1):
        _, hi = _u_interval(q1, q2, a_lim, i, x[i])
        x[i + 1] = min(x[i + 1], max(0.0, x[i] + 2.0 * (s[i + 1] - s[i]) * hi))
    for i in range(m - 1, 0, -1):
        lo, _ = _u_interval(q1, q2, a_lim, i, x[i])
        x[i - 1] = min(x[i - 1], max(0.0, x[i] - 2.0 * (s[i] - s[i - 1]) * lo))


def phase_plane_profile(
    s: np.ndarray, q1: np.ndarray, q2: np.ndarray, a_lim: np.ndarray, x_cap: np.ndarray
) -> np.ndarray:
    """x = ṡ² (M,) at the nodes ``s`` (M,), from rest to rest, time-optimal under the caps
    ``x_cap`` (M,) and the acceleration limits ``a_lim`` (M, 5) (η A per node), for the path
    derivatives ``q1``, ``q2`` (M, 5)."""
    q1, q2, a_lim = (np.ascontiguousarray(v, dtype=float) for v in (q1, q2, a_lim))
    x = np.minimum(x_cap, acceleration_mvc(q1, q2, a_lim, x_cap))
    x[0] = x[-1] = 0.0
    s = np.ascontiguousarray(s, dtype=float)
    _step_caps(s, q1, q2, a_lim, x)
    _forward_backward(s, q1, q2, a_lim, x)
    return x


def traversal_time(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Time (M,) at each node of the profile x = ṡ²: dt = 2 ds / (ṡ_i + ṡ_(i+1)), exact for
    constant s̈ between nodes."""
    v = np.sqrt(np.maximum(x, 0.0))
    vm = v[1:] + v[:-1]
    dt = np.where(vm > 0, 2.0 * np.diff(s) / np.where(vm > 0, vm, 1.0), np.inf)
    return np.concatenate(([0.0], np.cumsum(dt)))
