"""Jerk-limited axis references: ruckig tracks the commanded axis state one servo cycle ahead.

A CNC's interpolator hands its axis commands to a jerk limiter before the servos see them. Here
that limiter is ruckig (community build): one ``Ruckig(5, dt_s)`` instance, fed each servo cycle
with the full commanded state of the next sample as its target.

How the references follow the commands
--------------------------------------
Each cycle ``i`` (from 1 to N-1) ruckig starts from the reference state of sample ``i - 1``
(position, velocity, acceleration, handed back with ``OutputParameter.pass_to_input``), takes
the commanded state of sample ``i`` as its target, computes a jerk-limited trajectory to it and
returns that trajectory's state one cycle ``dt_s`` later: reference ``i``. Sample 0 is the
command itself (``q_ref[0] = q_cmd[0]`` with its velocity and acceleration): we start on the
path with a matching state.

Left to itself ruckig plans the *time-optimal* trajectory to the target. With limits that do not
bite, that trajectory reaches the next sample long before one cycle has passed (about 0.1 ms
for a smooth 1 kHz command on this machine), and ruckig then reports ``Finished`` and returns
the target state *extrapolated at constant acceleration* to ``t = dt_s``: the references run
ahead of the commands by most of a cycle (tens of micrometres at 60 mm/s). We therefore set
``InputParameter.minimum_duration = dt_s``: ruckig plans a trajectory of at least one cycle, so
wherever the target is reachable within the limits it is reached exactly at ``t = dt_s`` and the
reference equals the command to rounding (~1e-13 m). Where it is not reachable (a corner, a
velocity jump, the pole), the reference has to leave the command: that deviation is the
jerk-limit error e_J.

Rendezvous
----------
Off the path, aiming at the *next* commanded state would be wrong: ruckig plans to be in that
state when its trajectory ends, a tenth of a second later, by which time the command has moved
on, so the reference chases a stale target and runs away from the path (we saw 60 mrad on A
after a 2 µrad kink). Instead, when the next state is out of reach within one cycle, the target
becomes the commanded state at the earliest later sample that ruckig can reach exactly on time
(found by doubling the horizon and bisecting): the reference rejoins the command there, in
position, velocity and acceleration, along a jerk-limited trajectory. Each cycle re-plans from
where the reference is, so the rendezvous slides closer until the reference is back on the path
and follows it exactly again. The earliest rendezvous is the smallest deviation ruckig allows.

Each axis has its own single-axis ruckig: the jerk of each axis is limited on its own, as by a
CNC's per-axis jerk filter, and an axis whose limit does not bite follows its command exactly.
(The coordinated slow-down of all axes is the feed scheduler's job, `machine_sim.feed`.) A
time-synchronised five-axis instance would stretch every axis's trajectory to the slowest one's
whenever one limit bites, turning a 2 µrad kink on A into millimetres of lag on X.

Targets outside the limits
--------------------------
ruckig rejects a target velocity or acceleration beyond the limits with a `RuckigError` (and a
target from which the velocity limit would inevitably be crossed, see ``_clamp_targets``). A
command may legitimately ask for more than the machine can do - that is what this stage
measures - so each target's velocity and acceleration are first clamped to the set ruckig
accepts, and the clamped entries are flagged in `AxisReferences.target_clamped`. The target
*position* is never changed.

What this stage does not do
---------------------------
- It never sets ``intermediate_positions``: the community build sends those to a cloud server.
- ruckig does not enforce travel limits; the references' travel is checked here after the run
  (overshoot at a corner can leave the travel although the commands do not).

Units: the public arrays are mm and rad (mm/s, rad/s, ...); ruckig works in SI (m, rad), as it
is tuned for values of order one.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import ruckig

from machine_sim.errors import MachineSimError, SimulationError
from machine_sim.machine import AXIS_NAMES, Machine

__all__ = ["AxisReferences", "jerk_limited_references"]

_N_AXES = len(AXIS_NAMES)
# Reference values within this distance (mm or rad) of a travel limit are accepted, as in
# machine_sim.kinematics: a command exactly at the limit is followed to ~1e-13.
_TRAVEL_ATOL = 1e-9
# Targets are clamped this fraction inside ruckig's own validity bounds, so that rounding in
# ruckig's recomputation of v + a|a| / (2 j) cannot make a clamped target invalid again.
_CLAMP_MARGIN = 1e-12
# A trajectory no longer than its horizon times (1 + this) reaches its target on time; ruckig
# reports durations to ~1e-15 relative.
_ON_TIME = 1e-9
# ruckig names the degree of freedom in its messages as "DoF <k>".
_DOF_PATTERN = re.compile(r"DoF \d+")
_OK_RESULTS = (ruckig.Result.Working, ruckig.Result.Finished)


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class AxisReferences:
    """Jerk-limited axis references at the servo period, the input of the servo simulation.

    All arrays are read-only; axis order X, Y, Z, A, C; mm (linear) and rad (rotary).

    Attributes
    ----------
    t_s : ndarray, shape (N,)
        Sample times ``i * dt_s``, s.
    q, qd, qdd : ndarray, shape (N, 5)
        Reference position, velocity and acceleration at the samples (mm, mm/s, mm/s², rad, ...).
    jerk : ndarray, shape (N, 5)
        Mean jerk over the cycle ending at each sample, ``(qdd[i] - qdd[i-1]) / dt_s``; 0 at
        sample 0, which no cycle precedes. Never above the jerk limit in magnitude.
    target_clamped : ndarray of bool, shape (N, 5)
        True where the commanded velocity or acceleration of that sample was outside the limits
        and was clamped before it became ruckig's target.
    dt_s : float
        Servo period, s.
    """

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    jerk: np.ndarray
    target_clamped: np.ndarray
    dt_s: float

    @classmethod
    def from_arrays(
        cls,
        q: np.ndarray,
        qd: np.ndarray,
        qdd: np.ndarray,
        dt_s: float,
        target_clamped: np.ndarray | None = None,
    ) -> AxisReferences:
        """References from position, velocity, acceleration ``(N, 5)``; jerk by differences.

        Parameters
        ----------
        q, qd, qdd : array_like, shape (N, 5)
            mm and rad units.
        dt_s : float
            Servo period, s.
        target_clamped : array_like of bool, shape (N, 5), optional
            Default all False.
        """
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        n = q.shape[0]
        jerk = np.zeros_like(qdd)
        jerk[1:] = np.diff(qdd, axis=0) / dt_s
        clamped = (
            np.zeros(q.shape, dtype=bool)
            if target_clamped is None
            else np.array(target_clamped, dtype=bool)
        )
        clamped.setflags(write=False)
        return cls(
            t_s=_readonly(np.arange(n) * dt_s),
            q=_readonly(q),
            qd=_readonly(qd),
            qdd=_readonly(qdd),
            jerk=_readonly(jerk),
            target_clamped=clamped,
            dt_s=float(dt_s),
        )

    def __len__(self) -> int:
        return int(self.q.shape[0])


def _axis_limits(machine: Machine, limits_scale: object) -> np.ndarray:
    """Velocity, acceleration and jerk limits ``(3, 5)`` in mm / rad units, scaled."""
    limits = np.stack((machine.velocity_max, machine.acceleration_max, machine.jerk_max))
    if limits_scale is None:
        return limits
    scale = np.asarray(limits_scale, dtype=float)
    try:
        scale = np.broadcast_to(scale, limits.shape)
    except ValueError:
        raise MachineSimError(
            f"limits_scale: shape {np.shape(limits_scale)}; expected a number, (5,) per axis, "
            "(3, 1) per kind (velocity, acceleration, jerk) or (3, 5)"
        ) from None
    bad = ~(np.isfinite(scale) & (scale > 0.0))
    if np.any(bad):
        kind, axis = (int(i) for i in np.argwhere(bad)[0])
        name = ("velocity", "acceleration", "jerk")[kind]
        value = float(scale[kind, axis])
        raise MachineSimError(
            f"limits_scale: {name} scale of axis {AXIS_NAMES[axis]} is {value!r}; "
            "expected a finite number > 0"
        )
    return limits * scale


def _as_commands(name: str, array: np.ndarray, n: int | None) -> np.ndarray:
    array = np.asarray(array, dtype=float)
    if array.ndim != 2 or array.shape[1] != _N_AXES or (n is not None and array.shape[0] != n):
        expected = "(N, 5)" if n is None else f"({n}, 5) like q_cmd"
        raise MachineSimError(f"{name}: shape {array.shape}; expected {expected} X, Y, Z, A, C")
    return array


def _clamp_targets(
    v: np.ndarray, a: np.ndarray, v_max: np.ndarray, a_max: np.ndarray, j_max: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clamp target velocities / accelerations ``(N, 5)`` (SI) into the set ruckig accepts.

    ruckig's ``InputParameter::validate`` accepts a target with ``|a| <= a_max``,
    ``|v| <= v_max``, and - because the target must be reachable from a state inside the
    limits - ``v + a² / (2 j_max) <= v_max`` when ``a < 0`` and ``v - a² / (2 j_max) >= -v_max``
    when ``a > 0`` (the velocity at which the acceleration was last zero). The acceleration is
    also kept below ``sqrt(2 j_max v_max)`` so that the velocity interval is never empty.
    NaN passes through unchanged (it is reported by the caller).
    """
    inside = 1.0 - _CLAMP_MARGIN
    a_cap = np.minimum(a_max, np.sqrt(2.0 * j_max * v_max)) * inside
    a_t = np.clip(a, -a_cap, a_cap)
    reach = a_t * a_t / (2.0 * j_max)
    v_hi = v_max * inside - np.where(a_t < 0.0, reach, 0.0)
    v_lo = -v_max * inside + np.where(a_t > 0.0, reach, 0.0)
    v_t = np.clip(v, v_lo, v_hi)
    clamped = (v_t != v) | (a_t != a)
    clamped &= np.isfinite(v) & np.isfinite(a)
    # Entries already inside keep their exact value (np.clip returns them unchanged).
    return v_t, a_t, clamped


def _update(
    update: Callable[[ruckig.InputParameter, ruckig.OutputParameter], object],
    inp: ruckig.InputParameter,
    out: ruckig.OutputParameter,
    cycle: int,
    axis: int,
    failure: Callable[[int, str, range | list[int]], SimulationError],
) -> object:
    """One ruckig update of ``axis``; a RuckigError becomes a SimulationError naming the cycle
    and the axis."""
    try:
        return update(inp, out)
    except ruckig.RuckigError as error:
        message = str(error).strip().removeprefix("[ruckig]").strip()
        message = _DOF_PATTERN.sub(f"axis {AXIS_NAMES[axis]}", message)
        raise failure(cycle, f"ruckig raised: {message}", [axis]) from None


def _reaches(
    update: Callable[[ruckig.InputParameter, ruckig.OutputParameter], object],
    inp: ruckig.InputParameter,
    out: ruckig.OutputParameter,
    cols: tuple[list[list[float]], list[list[float]], list[list[float]]],
    i: int,
    target: int,
    dt_s: float,
    axis: int,
    failure: Callable[[int, str, range | list[int]], SimulationError],
) -> tuple[bool, object]:
    """Plan from the state at sample i − 1 to the commanded state at ``target``; True if ruckig
    can arrive exactly on time ((target − i + 1) cycles)."""
    inp.target_position = cols[0][target]
    inp.target_velocity = cols[1][target]
    inp.target_acceleration = cols[2][target]
    horizon = (target - i + 1) * dt_s
    inp.minimum_duration = horizon
    try:
        result = update(inp, out)
    except ruckig.RuckigError:
        # ruckig found no profile of exactly this duration (it can raise instead of returning
        # a longer one): this sample is not a rendezvous it can keep.
        return False, None
    return out.trajectory.duration <= horizon * (1.0 + _ON_TIME), result


def _rendezvous(
    update: Callable[[ruckig.InputParameter, ruckig.OutputParameter], object],
    inp: ruckig.InputParameter,
    out: ruckig.OutputParameter,
    cols: tuple[list[list[float]], list[list[float]], list[list[float]]],
    i: int,
    last: int,
    dt_s: float,
    axis: int,
    failure: Callable[[int, str, range | list[int]], SimulationError],
) -> object:
    """Leave ``out`` holding the plan to the earliest reachable commanded state after sample i
    (or to the last sample), and return ruckig's result for it."""
    good, bad = None, i  # sample i itself was not reachable in one cycle
    step = 1
    while good is None:
        target = min(last, bad + step)
        ok, result = _reaches(update, inp, out, cols, i, target, dt_s, axis, failure)
        if ok:
            good = target
        elif target == last:
            # Not even the last commanded state can be reached on time: plan to it freely and
            # let the pass end off the path (the deviation is recorded, not hidden).
            inp.minimum_duration = dt_s
            return _update(update, inp, out, i, axis, failure)
        else:
            bad, step = target, 2 * step
    while good - bad > 1:  # bisect for the earliest; reachability is monotone in practice
        mid = (good + bad) // 2
        ok, _ = _reaches(update, inp, out, cols, i, mid, dt_s, axis, failure)
        if ok:
            good = mid
        else:
            bad = mid
    ok, result = _reaches(update, inp, out, cols, i, good, dt_s, axis, failure)
    if not ok or result is None:  # pragma: no cover - `good` was reachable a moment ago
        raise failure(i, "ruckig could not re-plan a rendezvous it had found", [axis])
    return result


def _describe_state(values_si: tuple[list[float], ...], scale: np.ndarray, axis: int) -> str:
    """``q = ..., qd = ..., qdd = ...`` of one axis in mm / rad units."""
    unit = "mm" if scale[axis] != 1.0 else "rad"
    q, qd, qdd = (float(v[axis]) / scale[axis] for v in values_si)
    return f"q = {q:.9g} {unit}, qd = {qd:.9g} {unit}/s, qdd = {qdd:.9g} {unit}/s²"


def jerk_limited_references(
    machine: Machine,
    q_cmd: np.ndarray,
    qd_cmd: np.ndarray,
    qdd_cmd: np.ndarray,
    dt_s: float = 1e-3,
    *,
    limits_scale: float | np.ndarray | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> AxisReferences:
    """Track commanded axis states with ruckig, one servo cycle ahead, within the axis limits.

    Parameters
    ----------
    machine : Machine
        Supplies the velocity, acceleration and jerk limits and the travel.
    q_cmd, qd_cmd, qdd_cmd : array_like, shape (N, 5)
        Commanded axis positions, velocities and accelerations at the servo period
        (mm, mm/s, mm/s² for X, Y, Z; rad, rad/s, rad/s² for A, C). N >= 1.
    dt_s : float
        Servo period, s (default 1 kHz).
    limits_scale : float or array_like, optional
        Factors on the machine's limits, broadcast to ``(3, 5)``: rows velocity, acceleration,
        jerk; columns X, Y, Z, A, C. A number scales all, ``(5,)`` scales per axis, ``(3, 1)``
        per kind (e.g. ``[[1], [1], [0.1]]`` tightens only jerk).
    progress : callable, optional
        Called as ``progress(i, n)`` every 1000 cycles and once at the end, for a progress bar.

    Returns
    -------
    AxisReferences
        ``q[0], qd[0], qdd[0]`` equal the commands; later samples equal them to ~1e-10 mm
        wherever the commands keep within the limits.

    Raises
    ------
    MachineSimError
        Inputs of the wrong shape, a bad ``dt_s`` or ``limits_scale``.
    SimulationError
        A command is NaN or infinite, ruckig raises or returns an error, or the references leave
        the travel; the message names the cycle, the axis and the values, and ``partial`` holds
        the `AxisReferences` computed up to (not including) the failing cycle.
    """
    q_cmd = _as_commands("q_cmd", q_cmd, None)
    n = q_cmd.shape[0]
    qd_cmd = _as_commands("qd_cmd", qd_cmd, n)
    qdd_cmd = _as_commands("qdd_cmd", qdd_cmd, n)
    if n < 1:
        raise MachineSimError("q_cmd: no samples; expected N >= 1 commanded axis states")
    if not (isinstance(dt_s, int | float) and math.isfinite(dt_s) and dt_s > 0.0):
        raise MachineSimError(f"dt_s = {dt_s!r}: expected a finite servo period > 0 s")
    dt_s = float(dt_s)

    limits = _axis_limits(machine, limits_scale)
    si = machine.si_per_unit  # m/mm for X, Y, Z; 1 for A, C
    v_max, a_max, j_max = limits * si

    # First cycle whose command is not finite: run up to it, then report it (keeping the rest).
    finite = np.isfinite(q_cmd) & np.isfinite(qd_cmd) & np.isfinite(qdd_cmd)
    bad_rows = np.flatnonzero(~finite.all(axis=1))
    n_run = int(bad_rows[0]) if bad_rows.size else n

    p_si = q_cmd * si
    v_si, a_si, clamped = _clamp_targets(qd_cmd * si, qdd_cmd * si, v_max, a_max, j_max)
    # Python lists: assigning a list to a ruckig vector property is the cheapest per-cycle path.
    p_list, v_list, a_list = p_si.tolist(), v_si.tolist(), a_si.tolist()

    # One single-axis ruckig per axis: ruckig limits the jerk of each axis on its own, as a
    # CNC's per-axis jerk filter does (the path-coordinated slow-down is the feed scheduler's
    # job). A time-synchronised 5-axis instance would drag every axis off its command whenever
    # one axis's limit bites, turning a 2 µm kink on A into millimetres of lag on X.
    otgs = [ruckig.Ruckig(1, dt_s) for _ in range(_N_AXES)]
    inps = [ruckig.InputParameter(1) for _ in range(_N_AXES)]
    outs = [ruckig.OutputParameter(1) for _ in range(_N_AXES)]
    for k, inp in enumerate(inps):
        inp.max_velocity = [float(v_max[k])]
        inp.max_acceleration = [float(a_max[k])]
        inp.max_jerk = [float(j_max[k])]
    # Per-axis columns of targets, as one-element lists ruckig takes without conversion cost.
    p_cols = [[[x] for x in p_si[:, k].tolist()] for k in range(_N_AXES)]
    v_cols = [[[x] for x in v_si[:, k].tolist()] for k in range(_N_AXES)]
    a_cols = [[[x] for x in a_si[:, k].tolist()] for k in range(_N_AXES)]
    p_list, v_list, a_list = p_si.tolist(), v_si.tolist(), a_si.tolist()

    # Reference 0 is the command (start on the path with a matching state; a start velocity or
    # acceleration outside the limits is clamped like every target). If sample 0 is not finite
    # there is nothing to start from, and the partial results are empty.
    pos: list[list[float]] = []
    vel: list[list[float]] = []
    acc: list[list[float]] = []
    if n_run > 0:
        pos.append(p_list[0])
        vel.append(v_list[0])
        acc.append(a_list[0])
        for k, inp in enumerate(inps):
            inp.current_position = p_cols[k][0]
            inp.current_velocity = v_cols[k][0]
            inp.current_acceleration = a_cols[k][0]

    def partial() -> AxisReferences:
        m = len(pos)
        return AxisReferences.from_arrays(
            np.asarray(pos, dtype=float).reshape(m, _N_AXES) / si,
            np.asarray(vel, dtype=float).reshape(m, _N_AXES) / si,
            np.asarray(acc, dtype=float).reshape(m, _N_AXES) / si,
            dt_s,
            clamped[:m],
        )

    def failure(cycle: int, what: str, axes: range | list[int]) -> SimulationError:
        """The error for a failed cycle, with the current and target state of ``axes``."""
        current, target = (pos[-1], vel[-1], acc[-1]), (p_list[cycle], v_list[cycle], a_list[cycle])
        lines = [f"jerk limiter: cycle {cycle} (t = {cycle * dt_s:.6f} s): {what}"]
        lines += [
            f"  axis {AXIS_NAMES[k]}: current {_describe_state(current, si, k)}; "
            f"target {_describe_state(target, si, k)}"
            for k in axes
        ]
        lines.append(f"({cycle} reference samples kept in .partial)")
        return SimulationError("\n".join(lines), partial())

    report_every = 1000  # cycles between progress calls: ~20 ms of work, a smooth bar
    last = n_run - 1
    for i in range(1, n_run):
        new_p, new_v, new_a = [0.0] * _N_AXES, [0.0] * _N_AXES, [0.0] * _N_AXES
        for k in range(_N_AXES):
            inp, out, update = inps[k], outs[k], otgs[k].update
            pc, vc, ac = p_cols[k], v_cols[k], a_cols[k]
            inp.target_position = pc[i]
            inp.target_velocity = vc[i]
            inp.target_acceleration = ac[i]
            inp.minimum_duration = dt_s
            result = _update(update, inp, out, i, k, failure)
            duration = out.trajectory.duration
            if duration > dt_s * (1.0 + _ON_TIME):
                # The next commanded state is out of reach in one cycle: rendezvous with the
                # command at the earliest later sample ruckig can reach on time (module
                # docstring, "Rendezvous"): double the horizon until it is, then bisect.
                result = _rendezvous(update, inp, out, (pc, vc, ac), i, last, dt_s, k, failure)
            if result not in _OK_RESULTS:
                raise failure(i, f"ruckig returned {result.name}", [k])
            new_p[k] = out.new_position[0]
            new_v[k] = out.new_velocity[0]
            new_a[k] = out.new_acceleration[0]
            out.pass_to_input(inp)
        pos.append(new_p)
        vel.append(new_v)
        acc.append(new_a)
        if progress is not None and i % report_every == 0:
            progress(i, n)

    if n_run < n:
        row = n_run
        axis = int(np.flatnonzero(~finite[row])[0])
        unit = "mm" if machine.is_linear[axis] else "rad"
        values = [float(a[row, axis]) for a in (q_cmd, qd_cmd, qdd_cmd)]
        raise SimulationError(
            f"jerk limiter: cycle {row} (t = {row * dt_s:.6f} s), axis {AXIS_NAMES[axis]}: "
            f"the command is not finite: q_cmd = {values[0]!r} {unit}, qd_cmd = {values[1]!r} "
            f"{unit}/s, qdd_cmd = {values[2]!r} {unit}/s²; expected finite values ({row} "
            "reference samples kept in .partial)",
            partial(),
        )

    refs = partial()
    if progress is not None:
        progress(n, n)
    _check_reference_travel(machine, refs)
    return refs


def _check_reference_travel(machine: Machine, refs: AxisReferences) -> None:
    """Raise `SimulationError` (with all references attached) if a reference leaves travel."""
    below = refs.q < machine.travel_min - _TRAVEL_ATOL
    above = refs.q > machine.travel_max + _TRAVEL_ATOL
    outside = below | above
    if not np.any(outside):
        return
    cycle, axis = (int(i) for i in np.argwhere(outside)[0])
    value = float(refs.q[cycle, axis])
    limit = float(machine.travel_min[axis] if below[cycle, axis] else machine.travel_max[axis])
    unit = "mm" if machine.is_linear[axis] else "rad"
    raise SimulationError(
        f"jerk limiter: cycle {cycle} (t = {refs.t_s[cycle]:.6f} s), axis {AXIS_NAMES[axis]}: "
        f"the reference {value:.9g} {unit} leaves the travel limit {limit:.9g} {unit} "
        f"({int(outside.sum())} samples outside; ruckig does not enforce travel: the command "
        "comes too close to the limit for the jerk limits; all references kept in .partial)",
        refs,
    )
