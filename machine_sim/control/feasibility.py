"""Is a commanded axis path within the machine's limits? Ratios to the limits, sample by sample.

A command is feasible when, on every servo sample and every axis, both

* its finite differences at the servo period, |Δq|/dt, |Δ²q|/dt², |Δ³q|/dt³, and
* the state ruckig is given as its target, |qd|, |qdd|, and the constant jerk of each cycle
  of the cubic spline through the samples, |Δqdd|/dt,

are within the velocity, acceleration and jerk limits. Then ruckig has nothing to fix: it
copies the command, and the jerk-limit error is zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import freeze_fields

__all__ = ["DIFFERENCE_SPAN", "FEASIBLE_RTOL", "KINDS", "LimitRatios", "limit_ratios"]

FEASIBLE_RTOL = 1e-6
"""A ratio to a limit up to 1 + this is within it: the rounding of a cubic spline's
derivatives and of three differences of mm-sized positions at 1 kHz."""

KINDS = ("velocity", "acceleration", "jerk")
DIFFERENCE_SPAN = 3
"""Samples a third difference reaches back: the context a chunk of a path needs before it."""


@dataclass(frozen=True, eq=False)
class LimitRatios:
    """``ratio[i, k, d]``: the larger of the finite-difference and the spline-state ratio of
    sample ``i``, axis ``k``, derivative ``d`` (0 velocity, 1 acceleration, 2 jerk) to its
    limit. A differenced sample is attributed to the last sample it uses."""

    ratio: np.ndarray  # (N, 5, 3)

    def __post_init__(self) -> None:
        freeze_fields(self, ("ratio",))

    @property
    def worst(self) -> float:
        """The largest ratio of the path (0 for a path of one sample)."""
        return float(self.ratio.max()) if self.ratio.size else 0.0

    def violations(self, rtol: float = FEASIBLE_RTOL) -> np.ndarray:
        """``(V, 3)`` rows (sample, axis, kind) of every ratio above ``1 + rtol``."""
        return np.argwhere(self.ratio > 1.0 + rtol)

    def binding(self) -> tuple[np.ndarray, np.ndarray]:
        """Per sample: the axis and the kind of its largest ratio, each ``(N,)``."""
        flat = self.ratio.reshape(len(self.ratio), -1).argmax(axis=1)
        return flat // 3, flat % 3


def _differences(q: np.ndarray, dt_s: float, order: int, first: int = 0) -> np.ndarray:
    """|Δ^order q| / dt^order of the samples ``q[first:]`` (``q`` ``(N, 5)``), attributed to
    the last sample they use; zero for the first ``order`` samples of a path (``first`` 0).
    With ``first`` ≥ ``order`` the samples before it are context: the same differences as
    those of the whole path at these samples."""
    if first:
        return np.abs(np.diff(q[first - order :], n=order, axis=0)) / dt_s**order
    out = np.zeros_like(q)
    if len(q) > order:
        out[order:] = np.abs(np.diff(q, n=order, axis=0)) / dt_s**order
    return out


def limit_ratios(
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    dt_s: float,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    *,
    first: int = 0,
) -> LimitRatios:
    """Ratios to the ``(velocity, acceleration, jerk)`` limits ``(5,)`` each, of the command
    ``q, qd, qdd`` ``(N, 5)`` sampled every ``dt_s``.

    ``first``: the ratios of the samples ``first:`` only, the ones before being the context of
    their differences (a chunk of a longer path, `machine_sim.control.pass_command`): 0, or at
    least `DIFFERENCE_SPAN`; the result is then ``(N − first, 5, 3)``."""
    if first and first < DIFFERENCE_SPAN:
        raise ValueError(f"first = {first}: expected 0 or at least {DIFFERENCE_SPAN}")
    v_max, a_max, j_max = (np.asarray(x, dtype=float) for x in limits)
    own = slice(first, None)
    spline_jerk = _differences(qdd, dt_s, 1, first)
    velocity = np.maximum(_differences(q, dt_s, 1, first), np.abs(qd[own])) / v_max
    acceleration = np.maximum(_differences(q, dt_s, 2, first), np.abs(qdd[own])) / a_max
    jerk = np.maximum(_differences(q, dt_s, 3, first), spline_jerk) / j_max
    return LimitRatios(np.stack((velocity, acceleration, jerk), axis=-1))
