"""What the stages that step in time share: the servo period's check, where axis states
``(q, qd, qdd)`` stop being finite, and the `CycleError` that says so."""

from __future__ import annotations

import math

import numpy as np

from machine_sim._arrays import first_nonfinite
from machine_sim.errors import CycleError, MachineSimError
from machine_sim.machine.model import Machine

__all__ = ["axis_unit", "checked_period", "first_nonfinite_state", "nonfinite_state_error"]


def checked_period(dt_s: float) -> float:
    """``dt_s`` as a float; `MachineSimError` unless it is a finite number > 0 (seconds)."""
    if not (isinstance(dt_s, int | float) and math.isfinite(dt_s) and dt_s > 0.0):
        raise MachineSimError(f"dt_s = {dt_s!r}: expected a finite servo period > 0 s")
    return float(dt_s)


def axis_unit(machine: Machine, axis: int) -> str:
    """``"mm"`` for a linear axis, ``"rad"`` for a rotary one."""
    return "mm" if machine.is_linear[axis] else "rad"


def first_nonfinite_state(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[int, int] | None:
    """``(sample, axis)`` of the first sample ``(N, 5)`` with a NaN or inf in its position,
    velocity or acceleration, and the first such axis in it; ``None`` if all are finite."""
    found = first_nonfinite(np.stack((q, qd, qdd), axis=-1), item_ndim=1)
    return None if found is None else (found[0], found[1])


def nonfinite_state_error(
    stage: str,
    kind: str,
    states: tuple[np.ndarray, np.ndarray, np.ndarray],
    at: tuple[int, int],
    machine: Machine,
    dt_s: float,
    partial: object,
) -> CycleError:
    """The error for the non-finite state at ``at`` (from `first_nonfinite_state`) of
    ``states`` = ``q_<kind>, qd_<kind>, qdd_<kind>``; ``partial`` holds the samples before it."""
    row, axis = at
    unit = axis_unit(machine, axis)
    q, qd, qdd = (float(a[row, axis]) for a in states)
    name = {"cmd": "command", "ref": "reference"}[kind]
    return CycleError(
        stage,
        row,
        row * dt_s,
        f"the {name} is not finite: q_{kind} = {q!r} {unit}, qd_{kind} = {qd!r} {unit}/s, "
        f"qdd_{kind} = {qdd!r} {unit}/s²; expected finite values",
        axis=machine.axis_names[axis],
        kept=row,
        partial=partial,
    )
