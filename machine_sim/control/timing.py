"""Timing primitives shared by the feed planners: the limits applied, the S-curve smoothing of
a speed profile in time, and the commanded state of a sampled axis path.

`smooth_in_time` turns a speed profile along the path into arc length at the servo samples:
the profile in time is averaged over a window of w samples, padded with rest so the distance
is unchanged. An average of a profile whose tangential acceleration is bounded by a bounds
its derivative, the tangential jerk, by about 2a / (w dt): the controller's S-curve.

`spline_commands` gives the velocity and acceleration of the cubic spline through the
samples, at rest at both ends. A cubic spline has constant jerk in each servo cycle, exactly
ruckig's model of a cycle, so the commanded (q, qd, qdd) are consistent and ruckig reproduces
them wherever they keep within the limits. (Finite differences are not consistent: their
velocity is off by j·dt²/6, which ruckig can only absorb with more than the allowed jerk.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from machine_sim.machine.model import Machine

__all__ = ["SPLINE_MARGIN_SAMPLES", "Limits", "smooth_in_time", "spline_commands"]

SPLINE_MARGIN_SAMPLES = 48
"""Samples of margin either side of a stretch of a pass whose spline commands must equal the
whole pass's to rounding (`spline_commands`): the design's estimate was ~40."""


@dataclass(frozen=True)
class Limits:
    """Per-axis limits applied ``(5,)``: the machine's, times the scenario's scales."""

    v: np.ndarray  # mm/s or rad/s
    a: np.ndarray  # mm/s² or rad/s²
    j: np.ndarray  # mm/s³ or rad/s³

    @classmethod
    def of(cls, machine: Machine, scale: tuple[float, float, float]) -> Limits:
        return cls(
            machine.velocity_max * scale[0],
            machine.acceleration_max * scale[1],
            machine.jerk_max * scale[2],
        )

    def as_tuple(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.v, self.a, self.j


def smooth_in_time(
    t_f: np.ndarray, v_f: np.ndarray, dt_s: float, width: int, length: float
) -> np.ndarray:
    """Arc length at the servo samples after the moving-average S-curve of ``width`` samples,
    for the speed ``v_f`` at the times ``t_f`` of a profile from rest to rest."""
    n_t = int(np.ceil(t_f[-1] / dt_s)) + 1
    # The same arithmetic as written out plainly, with the temporaries of a long segment
    # (~10 M samples for a 2-hour program) computed in place: a few arrays of it at a time.
    t = np.arange(n_t, dtype=float)
    t *= dt_s
    v_t = np.interp(t, t_f, v_f)
    del t
    if not np.any(v_t > 0.0):
        # A profile over within one cycle (a move of nothing but round-off, as a zero-length
        # rapid at a program's end): its samples see none of it. One cycle's pulse, averaged
        # like any other, covers the length in w + 1 cycles instead of none.
        v_t = np.array([0.0, 1.0])
    padded = np.empty(len(v_t) + 1)
    padded[:-1], padded[-1] = v_t, 0.0
    del v_t
    v_s = np.convolve(padded, np.ones(width) / width)
    del padded
    step = np.add(v_s[1:], v_s[:-1])
    del v_s
    step *= 0.5
    step *= dt_s
    s_t = np.empty(len(step) + 1)
    s_t[0] = 0.0
    np.cumsum(step, out=s_t[1:])
    del step
    s_t *= length / s_t[-1]  # exact end point despite the trapezoid rule
    # The padding at rest repeats the end point: keep the first sample that reaches it, so
    # that the path parameter increases strictly (inverse kinematics needs it to).
    keep = np.empty(len(s_t), dtype=bool)
    keep[0] = True
    np.greater(s_t[1:], s_t[:-1], out=keep[1:])
    s_t = s_t[keep]
    s_t[-1] = length
    return s_t


def spline_commands(
    q: np.ndarray,
    dt_s: float,
    *,
    first_index: int = 0,
    start_at_rest: bool = True,
    end_at_rest: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of the cubic spline through ``q`` ``(N, 5)`` sampled every
    ``dt_s``, at rest at both ends.

    A stretch of a longer pass (`machine_sim.control.pass_command`): ``q`` holds the samples
    from ``first_index`` on (the knots are the pass's own, ``(first_index + i) dt``), and an
    end that is not the pass's (``start_at_rest`` / ``end_at_rest`` false) takes the
    not-a-knot condition instead of rest. The spline's tridiagonal system carries a change at
    one end into the samples k knots away by (2 − √3)^k ≈ 0.268^k, so such a stretch, given
    `SPLINE_MARGIN_SAMPLES` samples of margin beyond the part that is kept, equals the whole
    pass's spline there to rounding (0.268^48 ≈ 3e-28 of the end's mismatch)."""
    if len(q) < 2:
        z = np.zeros_like(q)
        return z, z
    t = np.arange(first_index, first_index + len(q)) * dt_s
    rest = np.zeros(q.shape[1])
    bc = ((1, rest) if start_at_rest else "not-a-knot", (1, rest) if end_at_rest else "not-a-knot")
    spline = CubicSpline(t, q, axis=0, bc_type=bc)
    # At its knots, piece i of the spline, c0 x³ + c1 x² + c2 x + c3 in x = t − t_i, has the
    # velocity c2 and the acceleration 2 c1: read off its coefficients, not evaluated (and
    # the last knot at x = h from the last piece's start), the same values as `spline(t, 1)`
    # and `spline(t, 2)` (tested) without locating 65 536 samples among 65 536 knots.
    c0, c1, c2 = spline.c[0], spline.c[1], spline.c[2]
    h = t[-1] - t[-2]
    qd, qdd = np.empty_like(q), np.empty_like(q)
    qd[:-1], qdd[:-1] = c2, c1 * 2.0
    qd[-1] = c2[-1] + c1[-1] * h * 2.0 + c0[-1] * (h * h) * 3.0
    qdd[-1] = c1[-1] * 2.0 + c0[-1] * h * 6.0
    return qd, qdd
