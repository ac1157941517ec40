"""Feed timing: a pass along one grid line, timed by tool-tip arc length at feed F and sampled at
the servo period, with the axis commands that the jerk limiter then follows.

A pass is given as a function of its path parameter σ ∈ [0, n] (piece j = ⌊σ⌋, t = σ − j)
returning tool tip, tool axis and, for the axis-space method, the axis values. The timing:

1. Sample the pass finely (32 samples a piece, 512 a pass at least) and solve inverse kinematics
   there. Within each piece take the axis path's derivatives q', q'', q''' with respect to arc
   length s.
2. The speed limit v(s): the programmed feed F and, with feed scheduling, the largest speed at
   which the path's shape alone keeps every axis within half its limits:
   v |q'_i| ≤ V_i, v² |q''_i| ≤ ½ A_i, v³ |q'''_i| ≤ ½ J_i.
   At the joints between pieces the axis path is only C0 (linear pieces) or C1: a jump Δq' or
   Δq'' there is a velocity or acceleration step that a jerk-limited axis can only absorb by
   deviating. `_joint_limit` caps the speed so the deviation stays within
   ``corner_tolerance_mm`` at the tool tip.
3. Forward and backward passes with a tangential acceleration that uses the other half of each
   axis's acceleration budget: the pass starts and ends at rest.
4. The speed profile in time is smoothed by a moving average of width w = max_i(A_i / J_i)
   (padded with rest, so the distance is unchanged): this bounds the tangential jerk the way a
   controller's S-curve does (axis jerk from it ≤ ½ J_i). So that the average cannot exceed the
   limit where it dips, the limit is first eroded (a running minimum) over the path length F·w.
5. The servo samples t_k = k·dt are mapped to σ and the pass is evaluated exactly there. The
   axis commands are then interpolated by a cubic spline in time, clamped at rest at both
   ends, and its derivatives are the commanded velocity and acceleration. A cubic spline has
   constant jerk in each servo cycle, exactly ruckig's model of a cycle, so the commanded
   (q, qd, qdd) are consistent and ruckig reproduces them wherever they keep within the limits.
   (Finite differences are not consistent: their velocity is off by j·dt²/6, which ruckig can
   only absorb with more than the allowed jerk, and it then falls behind.)

Without scheduling, steps 2–3 use F alone, with the tangential acceleration that the linear
axes allow; the cycle time is reported both ways.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import minimum_filter1d

from machine_sim._arrays import freeze_fields
from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import inverse_kinematics_path
from machine_sim.machine.model import Machine

__all__ = ["PassFunction", "TimedPass", "fine_per_piece", "time_pass"]

# Samples a piece for the speed-limit curve: the limits vary on the scale of a piece, and 32
# resolves them to a few per cent while keeping IK of a 10-piece pass cheap. A pass gets at
# least 512 in all, so that a pass of one or a few pieces (a §4 motion) still resolves what
# happens within a piece, such as C's swing out of the pole cone.
_FINE_MIN_PER_PIECE = 32
_FINE_MIN_PER_PASS = 512


def fine_per_piece(n_pieces: int) -> int:
    """Fine samples per piece for a pass of ``n_pieces`` pieces."""
    return max(_FINE_MIN_PER_PIECE, -(-_FINE_MIN_PER_PASS // n_pieces))


PassFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray | None]]
_TINY = 1e-12  # a derivative below this (per mm^k) puts no bound on the speed


@dataclass(frozen=True, eq=False)
class TimedPass:
    """One pass sampled at the servo period: ``(N, …)`` arrays, times from 0, all read-only.

    ``q``, ``qd``, ``qdd`` are the commanded axis positions, velocities and accelerations
    (mm, rad, per s, per s²), consistent with constant jerk in each cycle."""

    t_s: np.ndarray
    sigma: np.ndarray
    tip_mm: np.ndarray
    tool_axis: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    feed_mm_s: np.ndarray
    length_mm: float
    cycle_time_s: float
    cycle_time_unscheduled_s: float

    def __post_init__(self) -> None:
        freeze_fields(self, ("t_s", "sigma", "tip_mm", "tool_axis", "q", "qd", "qdd", "feed_mm_s"))


@dataclass(frozen=True)
class _Limits:
    v: np.ndarray  # (5,) mm/s or rad/s
    a: np.ndarray
    j: np.ndarray

    @classmethod
    def of(cls, machine: Machine, scale: tuple[float, float, float]) -> _Limits:
        return cls(
            machine.velocity_max * scale[0],
            machine.acceleration_max * scale[1],
            machine.jerk_max * scale[2],
        )


def _piece_derivatives(
    s_mm: np.ndarray, q: np.ndarray, n_pieces: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q', q'', q''' ``(n, F + 1, 5)`` within each piece, and the one-sided jumps of q' and q''
    at the n − 1 joints ``(n − 1, 5)`` (second-order one-sided differences at piece ends)."""
    f = fine_per_piece(n_pieces)
    idx = np.arange(n_pieces)[:, None] * f + np.arange(f + 1)[None, :]
    d1, d2, d3 = [], [], []
    for j in range(n_pieces):  # a pass has at most a few dozen pieces
        sj, qj = s_mm[idx[j]], q[idx[j]]
        a1 = np.gradient(qj, sj, axis=0, edge_order=2)
        a2 = np.gradient(a1, sj, axis=0, edge_order=2)
        d1.append(a1)
        d2.append(a2)
        d3.append(np.gradient(a2, sj, axis=0, edge_order=2))
    q1, q2, q3 = np.array(d1), np.array(d2), np.array(d3)
    jump1 = q1[1:, 0] - q1[:-1, -1]
    jump2 = q2[1:, 0] - q2[:-1, -1]
    return q1, q2, q3, jump1, jump2


def _lever_arms_mm(machine: Machine, tip_w_mm: np.ndarray, q: np.ndarray) -> np.ndarray:
    """How far each axis's error moves the tool tip, per unit ``(M, 5)``: 1 for the linear
    axes, the tip's distance from the A axis (a line along X of the machine frame) and from
    the C axis (fixed in the workpiece frame) for A and C, at least 1 mm."""
    tip_m = machine.tool_tip_home_mm + q[:, :3]
    rel_a = tip_m - machine.a_pivot_mm
    r_a = np.hypot(rel_a[:, 1], rel_a[:, 2])
    c_in_w = machine.c_pivot_mm - machine.workpiece_origin_mm
    r_c = np.hypot(tip_w_mm[:, 0] - c_in_w[0], tip_w_mm[:, 1] - c_in_w[1])
    ones = np.ones_like(r_a)
    return np.maximum(np.stack((ones, ones, ones, r_a, r_c), axis=1), 1.0)


def _joint_limit(
    jump1: np.ndarray, jump2: np.ndarray, arms: np.ndarray, lim: _Limits, tolerance_mm: float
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


def _speed_limit(
    machine: Machine,
    s_mm: np.ndarray,
    q: np.ndarray,
    tip_mm: np.ndarray,
    n_pieces: int,
    feed_mm_s: float,
    lim: _Limits,
    tolerance_mm: float,
) -> np.ndarray:
    """The scheduled speed limit (M,) at the fine samples (step 2)."""
    q1, q2, q3, jump1, jump2 = _piece_derivatives(s_mm, q, n_pieces)
    v = np.minimum(
        lim.v / np.maximum(np.abs(q1), _TINY),
        np.minimum(
            np.sqrt(0.5 * lim.a / np.maximum(np.abs(q2), _TINY)),
            np.cbrt(0.5 * lim.j / np.maximum(np.abs(q3), _TINY)),
        ),
    ).min(axis=2)  # (n, F + 1)
    v = np.minimum(v, feed_mm_s)
    f = fine_per_piece(n_pieces)
    out = np.full(len(s_mm), np.inf)
    for j in range(n_pieces):  # a joint sample belongs to both of its pieces
        seg = slice(j * f, (j + 1) * f + 1)
        out[seg] = np.minimum(out[seg], v[j])
    if n_pieces > 1:
        joints = np.arange(1, n_pieces) * f
        arms = _lever_arms_mm(machine, tip_mm[joints], q[joints])
        out[joints] = np.minimum(out[joints], _joint_limit(jump1, jump2, arms, lim, tolerance_mm))
    return out


def _tangential_limit(q1_flat: np.ndarray, lim: _Limits) -> np.ndarray:
    """Tangential acceleration (M,) that uses half of each axis's acceleration budget."""
    return np.min(0.5 * lim.a / np.maximum(np.abs(q1_flat), _TINY), axis=1)


def _profile(s: np.ndarray, v_lim: np.ndarray, a_t: np.ndarray) -> np.ndarray:
    """Forward–backward speed profile from rest to rest under v_lim and a_t (step 3)."""
    v = v_lim.copy()
    v[0] = v[-1] = 0.0
    ds = np.diff(s)
    for i in range(len(s) - 1):  # fine samples of one pass, not servo samples
        v[i + 1] = min(v[i + 1], np.sqrt(v[i] ** 2 + 2 * a_t[i] * ds[i]))
    for i in range(len(s) - 1, 0, -1):
        v[i - 1] = min(v[i - 1], np.sqrt(v[i] ** 2 + 2 * a_t[i - 1] * ds[i - 1]))
    return v


def _time_of(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    vm = 0.5 * (v[1:] + v[:-1])
    if np.any(vm <= 0):
        raise ScenarioError("feed timing: the speed profile stalls (zero speed inside a pass)")
    return np.concatenate(([0.0], np.cumsum(np.diff(s) / vm)))


def _smooth_in_time(
    t_f: np.ndarray, v_f: np.ndarray, dt_s: float, width: int, length: float
) -> np.ndarray:
    """Arc length at the servo samples after the moving-average S-curve (step 4)."""
    n_t = int(np.ceil(t_f[-1] / dt_s)) + 1
    v_t = np.interp(np.arange(n_t) * dt_s, t_f, v_f)
    v_s = np.convolve(np.concatenate((v_t, [0.0])), np.ones(width) / width)
    s_t = np.concatenate(([0.0], np.cumsum(0.5 * (v_s[1:] + v_s[:-1]) * dt_s)))
    s_t *= length / s_t[-1]  # exact end point despite the trapezoid rule
    # The padding at rest repeats the end point: keep the first sample that reaches it, so
    # that the path parameter increases strictly (inverse kinematics needs it to).
    s_t = s_t[np.r_[True, np.diff(s_t) > 0]]
    s_t[-1] = length
    return s_t


def _commands(q: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of the cubic spline through ``q`` (step 5), at rest at both
    ends."""
    if len(q) < 2:
        z = np.zeros_like(q)
        return z, z
    t = np.arange(len(q)) * dt_s
    rest = np.zeros(q.shape[1])
    spline = CubicSpline(t, q, axis=0, bc_type=((1, rest), (1, rest)))
    return spline(t, 1), spline(t, 2)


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
    lim = _Limits.of(machine, limits_scale)
    sigma_f = np.linspace(0.0, n_pieces, fine_per_piece(n_pieces) * n_pieces + 1)
    tip_f, axis_f, q_f = path(sigma_f)
    if q_f is None:
        q_f = inverse_kinematics_path(
            machine, tip_f, axis_f, c_start_rad=c_start_rad, path_parameter=sigma_f
        )
    s_f = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(tip_f, axis=0), axis=1))))
    length = float(s_f[-1])
    if length <= 0:
        raise ScenarioError(
            "feed timing: the tool tip does not move in this pass (zero length); a pure "
            "reorientation about the tip cannot be timed by tip feed: give it a translation"
        )
    width = max(1, round(float(np.max(lim.a / lim.j)) / dt_s))
    q1 = np.gradient(q_f, s_f, axis=0, edge_order=2)
    a_t = _tangential_limit(q1, lim)
    linear_a_t = np.full_like(s_f, 0.5 * float(np.min(lim.a[machine.is_linear])))
    t_unsched = float(_time_of(s_f, _profile(s_f, np.full_like(s_f, feed), linear_a_t))[-1])
    if scheduling:
        v_lim = _speed_limit(machine, s_f, q_f, tip_f, n_pieces, feed, lim, corner_tolerance_mm)
        # Step 4 averages the speed over `width` samples in time, i.e. over at most F·w of
        # path; eroding the limit over that distance first keeps the average below the limit.
        spacing = max(float(np.min(np.diff(s_f))), 1e-9)
        size = 2 * int(np.ceil(feed * width * dt_s / spacing)) + 1
        v_lim = minimum_filter1d(v_lim, size=size, mode="nearest")
    else:
        v_lim, a_t = np.full_like(s_f, feed), linear_a_t
    v_f = _profile(s_f, v_lim, a_t)
    s_t = _smooth_in_time(_time_of(s_f, v_f), v_f, dt_s, width, length)
    t_s = np.arange(len(s_t)) * dt_s
    sigma = np.interp(s_t, s_f, sigma_f)
    tip, axis, q = path(sigma)
    if q is None:
        # The same path parameter as on the fine grid: the same C(σ) through the pole cone.
        q = inverse_kinematics_path(
            machine, tip, axis, c_start_rad=float(q_f[0, 4]), path_parameter=sigma
        )
    qd, qdd = _commands(q, dt_s)
    return TimedPass(
        t_s=t_s,
        sigma=sigma,
        tip_mm=tip,
        tool_axis=axis,
        q=q,
        qd=qd,
        qdd=qdd,
        feed_mm_s=np.gradient(s_t, dt_s),
        length_mm=length,
        cycle_time_s=float(t_s[-1]),
        cycle_time_unscheduled_s=t_unsched + width * dt_s,
    )
