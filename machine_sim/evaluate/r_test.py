"""The R-test of ISO 10791-6: the tool tip held at one point of the workpiece (the centre of a
precision sphere on the table) while the rotary axes sweep and the linear axes compensate.

A real R-test reads the sphere's centre with three displacement probes in the spindle; here
the simulated tip is the probe. The deviation is ``tip_sim - point`` in the workpiece frame
(mm), per servo cycle. The run is cut into *sweeps*: the stretches where one rotary axis turns
(the one turning fastest; the linear axes only compensate). Per sweep: the swept axis, its
range, its speed (deg/min, the median over the sweep) and the largest |deviation| in X, Y, Z.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from machine_sim.evaluate.results import RunResult

__all__ = ["r_test", "r_test_of"]

# A rotary axis turns where its commanded speed exceeds this (rad/s, 0.06 deg/s): far below
# any sweep an R-test runs, far above the rounding of a held axis.
_TURNING_RAD_S = 1e-3
# Sweeps shorter than this many cycles are the ends of a move, not a measurement.
_MIN_SWEEP = 16


def _sweeps(turning: np.ndarray, axis: np.ndarray) -> list[tuple[int, int, int]]:
    """(first, stop, axis) of each run of samples where the same rotary axis turns fastest."""
    label = np.where(turning, axis, -1)
    edges = np.flatnonzero(np.diff(label) != 0) + 1
    bounds = [0, *edges.tolist(), len(label)]
    return [
        (a, b, int(label[a]))
        for a, b in itertools.pairwise(bounds)
        if label[a] >= 0 and b - a >= _MIN_SWEEP
    ]


def r_test(
    tip_sim_mm: np.ndarray,
    q_cmd: np.ndarray,
    qd_cmd: np.ndarray,
    axis_names: Sequence[str],
    point_mm: np.ndarray,
) -> dict[str, Any]:
    """The R-test's figures (module docstring).

    Parameters
    ----------
    tip_sim_mm : ndarray, shape (N, 3)
        The simulated tip in the workpiece frame.
    q_cmd, qd_cmd : ndarray, shape (N, 5)
        The commanded axes and their speeds (mm, rad; X Y Z then the two rotary axes).
    axis_names : sequence of str
    point_mm : ndarray, shape (3,)
        The point the tip is held at.

    Returns
    -------
    dict
        ``sweeps``: per sweep the ``axis``, ``from_deg``, ``to_deg``, ``speed_deg_min``,
        ``max_dev_mm`` (X, Y, Z) and the sample range ``first``, ``stop``; ``max_dev_mm`` over
        every sweep; ``deviation_mm`` (N, 3) for the plot.
    """
    deviation = np.asarray(tip_sim_mm, dtype=float) - np.asarray(point_mm, dtype=float)
    rotary_speed = np.abs(qd_cmd[:, 3:])
    fastest = 3 + np.argmax(rotary_speed, axis=1)
    turning = rotary_speed.max(axis=1) > _TURNING_RAD_S
    sweeps = []
    for first, stop, axis in _sweeps(turning, fastest):
        angle = np.degrees(q_cmd[first:stop, axis])
        sweeps.append(
            {
                "axis": axis_names[axis],
                "first": first,
                "stop": stop,
                "from_deg": float(angle[0]),
                "to_deg": float(angle[-1]),
                "speed_deg_min": float(np.degrees(np.median(rotary_speed[first:stop, axis - 3])))
                * 60.0,
                "max_dev_mm": np.abs(deviation[first:stop]).max(axis=0).tolist(),
            }
        )
    worst = np.max([s["max_dev_mm"] for s in sweeps], axis=0).tolist() if sweeps else None
    return {"sweeps": sweeps, "max_dev_mm": worst, "deviation_mm": deviation}


def r_test_of(result: RunResult, spec: Any) -> dict[str, Any]:
    """`r_test` of a run, the held point given by an ``[r_test]`` spec (``point_mm``)."""
    return r_test(
        result.tool_sim.tip_mm,
        result.axes_cmd.q,
        result.axes_cmd.qd,
        result.axis_names,
        np.asarray(spec.point_mm),
    )
