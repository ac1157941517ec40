"""Feed timing: a pass along one grid line, timed by tool-tip arc length at feed F and sampled at
the servo period.

A pass is given as a function of its path parameter σ ∈ [0, n] (piece j = ⌊σ⌋, t = σ − j)
returning tool tip, tool axis and, for the axis-space method, the axis values. The timing:

1. Sample the pass finely (32 samples a piece) and solve inverse kinematics there.
2. The speed limit along the path: the programmed feed F and, with feed scheduling, the
   largest speed at which no axis exceeds its velocity limit (v ≤ v_max,i / |dq_i/ds|) or, through
   the path's curvature in axis space, its acceleration limit (v² |d²q_i/ds²| ≤ ½ a_max,i); and
   at the joints between pieces, where the axis path is only C0, a corner speed that keeps the
   deviation of a jerk-limited axis within ``corner_tolerance_mm`` (`_corner_limit`).
3. Forward and backward passes with a tangential acceleration that uses the other half of each
   axis's acceleration budget: the pass starts and ends at rest.
4. The speed profile in time is smoothed by a moving average of width w = max_i(a_max,i /
   j_max,i) (padded with rest, so the distance is unchanged): this bounds the feed's jerk the
   way a controller's S-curve does. So that the average cannot exceed the limit where it dips,
   the limit is first eroded (a running minimum) over the path length F·w.
5. The servo samples t_k = k·dt are mapped to σ and the pass is evaluated exactly there.

Without scheduling, steps 2–3 use F alone, with the tangential acceleration limit that the
linear axes allow; the cycle time is reported both ways.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from machine_sim.errors import ScenarioError
from machine_sim.kinematics import inverse_kinematics_path
from machine_sim.machine import Machine

__all__ = ["FINE_PER_PIECE", "PassFunction", "TimedPass", "time_pass"]

# Samples a piece for the speed-limit curve: the limits vary on the scale of a piece, and 32
# resolves them to a few per cent while keeping IK of a 10-piece pass cheap.
FINE_PER_PIECE = 32
PassFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray | None]]


@dataclass(frozen=True)
class TimedPass:
    """One pass sampled at the servo period: ``(N, …)`` arrays, times from 0."""

    t_s: np.ndarray
    sigma: np.ndarray
    tip_mm: np.ndarray
    axis: np.ndarray
    q: np.ndarray
    feed_mm_s: np.ndarray
    length_mm: float
    cycle_time_s: float
    cycle_time_unscheduled_s: float


def _speed_limit(
    machine: Machine,
    s_mm: np.ndarray,
    q: np.ndarray,
    feed_mm_s: float,
    scheduling: bool,
    limits_scale: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Speed limit (M,) and tangential acceleration limit (M,) along the fine samples."""
    vmax = machine.velocity_max * limits_scale[0]
    amax = machine.acceleration_max * limits_scale[1]
    dq = np.gradient(q, s_mm, axis=0)
    ddq = np.gradient(dq, s_mm, axis=0)
    tiny = 1e-12  # |dq/ds| below this (per mm) puts no bound on the speed
    with np.errstate(divide="ignore"):
        a_t = np.min(0.5 * amax / np.maximum(np.abs(dq), tiny), axis=1)
        v = np.full_like(s_mm, feed_mm_s)
        if scheduling:
            v_vel = np.min(vmax / np.maximum(np.abs(dq), tiny), axis=1)
            v_acc = np.min(np.sqrt(0.5 * amax / np.maximum(np.abs(ddq), tiny)), axis=1)
            v = np.minimum(v, np.minimum(0.95 * v_vel, v_acc))
    if not scheduling:
        lin = machine.is_linear
        a_t = np.full_like(s_mm, 0.5 * float(np.min(amax[lin])))
    return v, a_t


def _lever_arms_mm(machine: Machine, tip_w_mm: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance of the tool tip from each axis's line of action ``(M, 5)``: 1 for the linear
    axes (their error is the tip's error), the tip's distance from the A axis (a line along
    X of the machine frame) and from the C axis (fixed in the workpiece frame) for A and C."""
    tip_m = machine.tool_tip_home_mm + q[:, :3]
    rel_a = tip_m - machine.a_pivot_mm
    r_a = np.hypot(rel_a[:, 1], rel_a[:, 2])
    c_in_w = machine.c_pivot_mm - machine.workpiece_origin_mm
    r_c = np.hypot(tip_w_mm[:, 0] - c_in_w[0], tip_w_mm[:, 1] - c_in_w[1])
    ones = np.ones_like(r_a)
    return np.stack((ones, ones, ones, r_a, r_c), axis=1)


def _corner_limit(
    machine: Machine,
    s_mm: np.ndarray,
    q: np.ndarray,
    tip_w_mm: np.ndarray,
    n_pieces: int,
    tolerance_mm: float,
    limits_scale: tuple[float, float, float],
) -> np.ndarray:
    """Speed limit (M,) at the joints between pieces, where the path is only C0 in axis space.

    A jump Δq' (per mm of path) in an axis's direction of motion becomes, at speed v, a velocity
    step Δq'·v that a jerk-limited axis can only absorb by deviating. A step Δv costs about
    Δv·√(Δv/J) of position; keeping that below ε gives Δv ≤ (ε² J)^(1/3) and so
    v ≤ (ε² J)^(1/3) / |Δq'|. For a rotary axis ε is the tolerance divided by the tool tip's
    lever arm about that axis (at least 1 mm), so that each axis may move the tip by ε.
    """
    v = np.full_like(s_mm, np.inf)
    if n_pieces < 2 or tolerance_mm <= 0:
        return v
    jmax = machine.jerk_max * limits_scale[2]
    joints = np.arange(1, n_pieces) * FINE_PER_PIECE
    arms = np.maximum(_lever_arms_mm(machine, tip_w_mm[joints], q[joints]), 1.0)
    eps = tolerance_mm / arms
    dv_ok = (eps * eps * jmax) ** (1.0 / 3.0)
    h_l = s_mm[joints] - s_mm[joints - 1]
    h_r = s_mm[joints + 1] - s_mm[joints]
    # Second-order one-sided derivatives on each side of the joint (uniform in σ, nearly in s).
    left = (3 * q[joints] - 4 * q[joints - 1] + q[joints - 2]) / (2 * h_l[:, None])
    right = (-3 * q[joints] + 4 * q[joints + 1] - q[joints + 2]) / (2 * h_r[:, None])
    jump = np.abs(right - left)
    v[joints] = np.min(dv_ok / np.maximum(jump, 1e-15), axis=1)
    return v


def _profile(s: np.ndarray, v_lim: np.ndarray, a_t: np.ndarray) -> np.ndarray:
    """Forward–backward speed profile from rest to rest under v_lim and a_t."""
    v = np.minimum(v_lim, np.inf)
    v[0] = v[-1] = 0.0
    ds = np.diff(s)
    for i in range(len(s) - 1):  # fine samples of one pass, not servo samples
        v[i + 1] = min(v[i + 1], np.sqrt(v[i] ** 2 + 2 * a_t[i] * ds[i]))
    for i in range(len(s) - 1, 0, -1):
        v[i - 1] = min(v[i - 1], np.sqrt(v[i] ** 2 + 2 * a_t[i] * ds[i - 1]))
    return v


def _time_of(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    ds = np.diff(s)
    vm = 0.5 * (v[1:] + v[:-1])
    if np.any(vm <= 0):
        raise ScenarioError("feed timing: the speed profile stalls (zero speed inside a pass)")
    return np.concatenate(([0.0], np.cumsum(ds / vm)))


def time_pass(
    path: PassFunction,
    n_pieces: int,
    machine: Machine,
    feed_mm_min: float,
    dt_s: float,
    *,
    scheduling: bool = True,
    corner_tolerance_mm: float = 0.02,
    c_start_rad: float = 0.0,
    limits_scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> TimedPass:
    """Time one pass (see the module docstring). Returns its servo-rate samples."""
    if not np.isfinite(feed_mm_min) or feed_mm_min <= 0:
        raise ScenarioError(f"[machine] feed_mm_min = {feed_mm_min!r}: expected a positive number")
    feed = feed_mm_min / 60.0
    sigma_f = np.linspace(0.0, n_pieces, FINE_PER_PIECE * n_pieces + 1)
    tip_f, axis_f, q_f = path(sigma_f)
    if q_f is None:
        q_f = inverse_kinematics_path(machine, tip_f, axis_f, c_start_rad=c_start_rad)
    s_f = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(tip_f, axis=0), axis=1))))
    length = float(s_f[-1])
    if length <= 0:
        raise ScenarioError("feed timing: a pass has zero length")
    v_lim, a_t = _speed_limit(machine, s_f, q_f, feed, scheduling, limits_scale)
    if scheduling:
        corner = _corner_limit(
            machine, s_f, q_f, tip_f, n_pieces, corner_tolerance_mm, limits_scale
        )
        v_lim = np.minimum(v_lim, corner)
    ratio = machine.acceleration_max / machine.jerk_max
    width = max(1, round(float(np.max(ratio)) / dt_s))
    # Step 4 averages the speed over `width` samples in time, i.e. over at most feed·width·dt
    # of path. Eroding the limit over that distance first keeps the average below the limit.
    reach = feed * width * dt_s
    spacing = max(float(np.min(np.diff(s_f))), 1e-9)
    v_lim = minimum_filter1d(v_lim, size=2 * int(np.ceil(reach / spacing)) + 1, mode="nearest")
    v_f = _profile(s_f, v_lim, a_t)
    t_f = _time_of(s_f, v_f)
    v0_lim, a0_t = _speed_limit(machine, s_f, q_f, feed, False, limits_scale)
    t_unsched = float(_time_of(s_f, _profile(s_f, v0_lim, a0_t))[-1])

    # Step 4: sample v(t) at dt, smooth it with a moving average padded with rest.
    n_t = int(np.ceil(t_f[-1] / dt_s)) + 1
    t_grid = np.arange(n_t) * dt_s
    v_t = np.interp(t_grid, t_f, v_f)
    v_s = np.convolve(np.concatenate((v_t, [0.0])), np.ones(width) / width)
    s_t = np.concatenate(([0.0], np.cumsum(0.5 * (v_s[1:] + v_s[:-1]) * dt_s)))
    s_t *= length / s_t[-1]  # exact end point despite the trapezoid rule
    t_s = np.arange(len(s_t)) * dt_s
    sigma = np.interp(s_t, s_f, sigma_f)
    tip, axis, q = path(sigma)
    c0 = float(q_f[0, 4])
    if q is None:
        q = inverse_kinematics_path(machine, tip, axis, c_start_rad=c0)
    return TimedPass(
        t_s=t_s,
        sigma=sigma,
        tip_mm=tip,
        axis=axis,
        q=q,
        feed_mm_s=np.gradient(s_t, dt_s),
        length_mm=length,
        cycle_time_s=float(t_s[-1]),
        cycle_time_unscheduled_s=t_unsched + width * dt_s,
    )
