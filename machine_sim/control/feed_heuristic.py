"""The heuristic feed schedule of the first release, kept for ``feed_scheduling = false``
(the programmed feed alone) and ``feed_planner = "heuristic"`` (a baseline to compare with).

It is not guaranteed to keep the command within the limits: at the joints between pieces it
passes at the speed that keeps a jerk-limited axis within ``corner_tolerance_mm`` of the
corner, leaving ruckig to cut it. `machine_sim.control.feed` explains the planner that is.

1. The speed limit v(s): the programmed feed F and, with scheduling, the largest speed at
   which the path's shape alone keeps every axis within half its limits:
   v |q'_i| ≤ V_i, v² |q''_i| ≤ ½ A_i, v³ |q'''_i| ≤ ½ J_i; at joints, `_joint_limit`.
2. Forward and backward passes with a tangential acceleration that uses the other half of each
   axis's acceleration budget: the pass starts and ends at rest.
3. The S-curve of `machine_sim.control.timing.smooth_in_time`, of width w = max_i(A_i / J_i);
   so that the average cannot exceed the limit where it dips, the limit is first eroded (a
   running minimum) over the path length F·w.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.ndimage import minimum_filter1d

from machine_sim.control.pass_geometry import PassGeometry, fine_per_piece
from machine_sim.control.timing import Limits, smooth_in_time
from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import jacobian
from machine_sim.machine.model import Machine

__all__ = ["heuristic_arc_length", "unscheduled_time_s"]

_TINY = 1e-12  # a derivative below this (per mm^k) puts no bound on the speed


def _lever_arms_mm(machine: Machine, q: np.ndarray) -> np.ndarray:
    """How far each axis's error moves the tool tip, per unit ``(M, 5)``, at least 1 mm: the
    norms of the tip rows of the Jacobian, i.e. 1 for a linear axis and the tip's distance
    from the axis line for a rotary one, on any machine."""
    return np.maximum(np.linalg.norm(jacobian(machine, q)[:, :3, :], axis=1), 1.0)


def _joint_limit(
    jump1: np.ndarray, jump2: np.ndarray, arms: np.ndarray, lim: Limits, tolerance_mm: float
) -> np.ndarray:
    """Speed (n − 1,) at each joint that keeps a jerk-limited axis within the tolerance.

    A velocity step Δv costs about Δv·√(Δv/J) of position, so Δv ≤ (ε² J)^(1/3) with
    Δv = |Δq'|·v; an acceleration step Δa costs about Δa³/(6 J²), so Δa ≤ (6 ε J²)^(1/3) with
    Δa = |Δq''|·v². ε is the tolerance at the tool tip divided by the axis's lever arm.
    """
    if not tolerance_mm > 0:
        raise ScenarioError(f"corner_tolerance_mm = {tolerance_mm!r}: expected a positive length")
    eps = tolerance_mm / arms
    dv_ok = (eps * eps * lim.j) ** (1.0 / 3.0)
    da_ok = (6.0 * eps * lim.j * lim.j) ** (1.0 / 3.0)
    v1 = dv_ok / np.maximum(np.abs(jump1), _TINY)
    v2 = np.sqrt(da_ok / np.maximum(np.abs(jump2), _TINY))
    return np.min(np.minimum(v1, v2), axis=1)


def _per_piece(geo: PassGeometry, n_pieces: int) -> tuple[np.ndarray, ...]:
    """q', q'', q''' ``(n, F + 1, 5)`` of each piece, both ends included, and the jumps."""
    f = fine_per_piece(n_pieces)
    idx = np.arange(n_pieces)[:, None] * f + np.arange(f + 1)[None, :]
    s, q = geo.s_mm, geo.q
    d1, d2, d3 = [], [], []
    for j in range(n_pieces):  # a pass has at most a few dozen pieces
        a1 = np.gradient(q[idx[j]], s[idx[j]], axis=0, edge_order=2)
        a2 = np.gradient(a1, s[idx[j]], axis=0, edge_order=2)
        d1.append(a1)
        d2.append(a2)
        d3.append(np.gradient(a2, s[idx[j]], axis=0, edge_order=2))
    q1, q2, q3 = np.array(d1), np.array(d2), np.array(d3)
    return q1, q2, q3, q1[1:, 0] - q1[:-1, -1], q2[1:, 0] - q2[:-1, -1]


def _speed_limit(
    machine: Machine,
    geo: PassGeometry,
    n_pieces: int,
    feed_mm_s: float,
    lim: Limits,
    tolerance_mm: float,
) -> np.ndarray:
    """The scheduled speed limit (M,) at the fine samples (step 1)."""
    q1, q2, q3, jump1, jump2 = _per_piece(geo, n_pieces)
    v = np.minimum(
        lim.v / np.maximum(np.abs(q1), _TINY),
        np.minimum(
            np.sqrt(0.5 * lim.a / np.maximum(np.abs(q2), _TINY)),
            np.cbrt(0.5 * lim.j / np.maximum(np.abs(q3), _TINY)),
        ),
    ).min(axis=2)  # (n, F + 1)
    v = np.minimum(v, feed_mm_s)
    f = fine_per_piece(n_pieces)
    out = np.full(len(geo.s_mm), np.inf)
    for j in range(n_pieces):  # a joint sample belongs to both of its pieces
        seg = slice(j * f, (j + 1) * f + 1)
        out[seg] = np.minimum(out[seg], v[j])
    if n_pieces > 1:
        joints = np.arange(1, n_pieces) * f
        arms = _lever_arms_mm(machine, geo.q[joints])
        out[joints] = np.minimum(out[joints], _joint_limit(jump1, jump2, arms, lim, tolerance_mm))
    return out


def _profile(s: np.ndarray, v_lim: np.ndarray, a_t: np.ndarray) -> np.ndarray:
    """Forward–backward speed profile from rest to rest under v_lim and a_t (step 2)."""
    v = np.array(v_lim, dtype=float)
    v[0] = v[-1] = 0.0
    _forward_backward(np.diff(s), np.ascontiguousarray(a_t, dtype=float), v)
    return v


@njit(cache=True, nogil=True)
def _forward_backward(ds: np.ndarray, a_t: np.ndarray, v: np.ndarray) -> None:
    """The two passes of `_profile` over the fine samples of one pass, in place:
    v_{i+1} ≤ √(v_i² + 2 a_i Δs_i) forward, then the same backward."""
    for i in range(len(ds)):
        v[i + 1] = min(v[i + 1], math.sqrt(v[i] * v[i] + 2.0 * a_t[i] * ds[i]))
    for i in range(len(ds), 0, -1):
        v[i - 1] = min(v[i - 1], math.sqrt(v[i] * v[i] + 2.0 * a_t[i - 1] * ds[i - 1]))


def _time_of(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Time at each node of a speed profile along arc length; a stretch where the tip does
    not move (a reorientation about it) takes no time at tip feed."""
    vm = 0.5 * (v[1:] + v[:-1])
    ds = np.diff(s)
    if np.any((vm <= 0) & (ds > 0)):
        raise ScenarioError("feed timing: the speed profile stalls (zero speed inside a pass)")
    return np.concatenate(([0.0], np.cumsum(np.where(ds > 0, ds / np.where(vm > 0, vm, 1.0), 0.0))))


def _linear_tangential(machine: Machine, s: np.ndarray, lim: Limits) -> np.ndarray:
    return np.full_like(s, 0.5 * float(np.min(lim.a[machine.is_linear])))


def unscheduled_time_s(
    machine: Machine,
    geo: PassGeometry,
    feed_mm_s: float | np.ndarray,
    lim: Limits,
    width: int,
    dt_s: float,
) -> float:
    """The pass's time at the programmed feed alone (one, or one per fine node), with the
    linear axes' acceleration."""
    s = geo.s_mm
    v_lim = np.broadcast_to(np.asarray(feed_mm_s, dtype=float), s.shape).copy()
    v = _profile(s, v_lim, _linear_tangential(machine, s, lim))
    return float(_time_of(s, v)[-1]) + width * dt_s


def heuristic_arc_length(
    machine: Machine,
    geo: PassGeometry,
    n_pieces: int,
    feed_mm_s: float,
    lim: Limits,
    dt_s: float,
    *,
    scheduling: bool,
    corner_tolerance_mm: float,
) -> np.ndarray:
    """Arc length at the servo samples of the heuristic schedule (module docstring)."""
    s = geo.s_mm
    width = max(1, round(float(np.max(lim.a / lim.j)) / dt_s))
    if scheduling:
        q1 = np.gradient(geo.q, s, axis=0, edge_order=2)
        a_t = np.min(0.5 * lim.a / np.maximum(np.abs(q1), _TINY), axis=1)
        v_lim = _speed_limit(machine, geo, n_pieces, feed_mm_s, lim, corner_tolerance_mm)
        spacing = max(float(np.min(np.diff(s))), 1e-9)
        size = 2 * int(np.ceil(feed_mm_s * width * dt_s / spacing)) + 1
        v_lim = minimum_filter1d(v_lim, size=size, mode="nearest")
    else:
        v_lim, a_t = np.full_like(s, feed_mm_s), _linear_tangential(machine, s, lim)
    v_f = _profile(s, v_lim, a_t)
    return smooth_in_time(_time_of(s, v_f), v_f, dt_s, width, geo.length_mm)
