"""Link moves between passes: retract along the spindle, move above the next start, approach.

Each leg is a time-optimal jerk-limited point-to-point move planned offline by ruckig (no
intermediate positions: in the community build those are planned by a cloud server).
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np
import ruckig

from machine_sim.control._cycles import axis_unit, checked_period
from machine_sim.control._ruckig import (
    OK_RESULTS,
    RuckigFailure,
    describe_exception,
    describe_result,
)
from machine_sim.errors import MachineSimError, PoseInputError, SimulationError
from machine_sim.machine.model import Machine

__all__ = ["link_move"]

_STAGE = "link move"  # the stage named in its errors
_N_AXES = 5  # X, Y, Z and two rotary axes
_LEGS = ("retract", "move above the next start", "approach")
# Legs are planned at this fraction of each limit. At 100 % the jerk limiter downstream sits on
# a knife edge: ruckig's test whether the next sample is reachable in one cycle flips on 1e-8 mm
# changes of the command, and a flip becomes a rendezvous that leaves the command by 0.03 mm
# (measured on machine_bicubic_mi when the IK's rounding changed by 6e-8 mm). 0.1 % below the
# limits the references follow the legs to rounding; the legs take at most 0.1 % longer.
_LIMIT_FRACTION = 0.999


def link_move(
    machine: Machine,
    q_from: np.ndarray,
    q_to: np.ndarray,
    retract_mm: float,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Retract along the spindle (+Z), move to above the next start, approach: each leg a
    time-optimal jerk-limited point-to-point move (ruckig offline, no intermediate positions).

    Parameters
    ----------
    machine : Machine
        Supplies the velocity, acceleration and jerk limits.
    q_from, q_to : array_like, shape (5,)
        Axis values X, Y, Z, A, C (mm, rad) at the end of one pass and the start of the next.
    retract_mm : float
        How far Z rises above both, mm.
    dt_s : float
        Servo period, s.

    Returns
    -------
    q, qd, qdd : ndarray, shape (M, 5)
        The link's samples at ``dt_s``, ``dt_s`` after ``q_from`` up to ``q_to`` itself.

    Raises
    ------
    MachineSimError
        An input that is not finite (`PoseInputError` for the axis values), or a bad ``dt_s``.
    SimulationError
        ruckig cannot plan a leg (it raises, or returns an error or a code it does not name):
        the message names the leg and, where ruckig says, the axis.
    """
    q_from = _axis_values(machine, "q_from", q_from)
    q_to = _axis_values(machine, "q_to", q_to)
    if not (isinstance(retract_mm, Real) and math.isfinite(retract_mm)):
        raise MachineSimError(
            f"{_STAGE}: retract_mm = {retract_mm!r}: expected a finite distance in mm"
        )
    checked_period(dt_s)
    up = np.array([0.0, 0.0, retract_mm, 0.0, 0.0])
    legs = [(q_from, q_from + up), (q_from + up, q_to + up), (q_to + up, q_to)]
    si = machine.q_to_si(np.ones(_N_AXES))
    otg = ruckig.Ruckig(_N_AXES)
    out_q: list[np.ndarray] = []
    out_qd: list[np.ndarray] = []
    out_qdd: list[np.ndarray] = []
    for leg, (a, b) in enumerate(legs):
        traj = _plan_leg(machine, otg, leg, a, b)
        times = np.arange(1, int(np.ceil(traj.duration / dt_s)) + 1) * dt_s
        times = np.minimum(times, traj.duration)
        samples = [traj.at_time(float(t)) for t in times]
        for k, buf in enumerate((out_q, out_qd, out_qdd)):
            buf.append(np.array([s[k] for s in samples]) / si)
    return np.concatenate(out_q), np.concatenate(out_qd), np.concatenate(out_qdd)


def _axis_values(machine: Machine, name: str, values: np.ndarray) -> np.ndarray:
    """``values`` as a float array ``(5,)``; `PoseInputError` naming the first bad axis."""
    q = np.asarray(values, dtype=float)
    if q.shape != (_N_AXES,):
        raise PoseInputError(
            f"{_STAGE}: {name}: shape {q.shape}; expected (5,) axis values X, Y, Z, A, C"
        )
    bad = np.flatnonzero(~np.isfinite(q))
    if bad.size:
        k = int(bad[0])
        raise PoseInputError(
            f"{_STAGE}: {name}: axis {machine.axis_names[k]} = {float(q[k])!r} "
            f"{axis_unit(machine, k)}; expected finite axis values"
        )
    return q


def _plan_leg(
    machine: Machine, otg: ruckig.Ruckig, leg: int, a: np.ndarray, b: np.ndarray
) -> ruckig.Trajectory:
    """The time-optimal trajectory of one leg from ``a`` to ``b`` (mm, rad), at rest at both
    ends; any ruckig failure becomes a `SimulationError` naming the leg."""
    inp = ruckig.InputParameter(_N_AXES)
    inp.current_position = list(machine.q_to_si(a))
    inp.target_position = list(machine.q_to_si(b))
    inp.max_velocity = list(machine.q_to_si(_LIMIT_FRACTION * machine.velocity_max))
    inp.max_acceleration = list(machine.q_to_si(_LIMIT_FRACTION * machine.acceleration_max))
    inp.max_jerk = list(machine.q_to_si(_LIMIT_FRACTION * machine.jerk_max))
    traj = ruckig.Trajectory(_N_AXES)
    try:
        result = otg.calculate(inp, traj)
    except (ruckig.RuckigError, ValueError) as error:
        said = describe_exception(error, machine.axis_names)
        if said is None:
            raise
        raise _leg_error(machine, leg, (a, b), said) from None
    if result not in OK_RESULTS:
        raise _leg_error(machine, leg, (a, b), describe_result(result))
    return traj


def _leg_error(
    machine: Machine, leg: int, ends: tuple[np.ndarray, np.ndarray], said: RuckigFailure
) -> SimulationError:
    """``link move: leg 2 of 3 (move above the next start), axis Z: ruckig ...``, with the
    leg's end points (mm, rad) and ruckig's further lines below."""
    head = f"{_STAGE}: leg {leg + 1} of {len(_LEGS)} ({_LEGS[leg]})"
    moving = np.flatnonzero(ends[0] != ends[1])
    # The axis ruckig names; else the leg's only moving axis (Z in a retract or an approach).
    axis = said.dof if said.dof is not None else (int(moving[0]) if moving.size == 1 else None)
    if axis is not None and axis < _N_AXES:
        head += f", axis {machine.axis_names[axis]}"
    lines = [
        f"{head}: {said.what}",
        f"  from {_point(machine, ends[0])}",
        f"  to {_point(machine, ends[1])}",
        *(f"  {d}" for d in said.details),
    ]
    return SimulationError("\n".join(lines))


def _point(machine: Machine, q: np.ndarray) -> str:
    """``X = 10 mm, ..., C = 0.3 rad``."""
    return ", ".join(
        f"{name} = {float(q[k]):.9g} {axis_unit(machine, k)}"
        for k, name in enumerate(machine.axis_names)
    )
