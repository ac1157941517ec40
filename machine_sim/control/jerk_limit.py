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
(The coordinated slow-down of all axes is the feed scheduler's job, `machine_sim.control.feed`.) A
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

Windows
-------
A long run is followed window by window (``carry``, ``n_out``): each call returns the references
of its first ``n_out`` commands and the tracker's state after them, a `JerkCarry` (each axis's
ruckig state, its on-path flag and its last rendezvous, and the last target, from which the next
window's first step is tested). The next call continues from it, so that the windows' references
joined are those of one call over all the commands, bit for bit. The commands past ``n_out`` are
look-ahead: the rendezvous search reads commands ahead of the cycle (observed at most 1023
samples on the scenarios of ``scenarios/``, ``fast_pass``), and where no later command can be
reached it aims at the block's last one. That reach has no bound, so the call does not guess: if
the search must read past the commands given (and they do not end the block, ``block_end``) it
raises `JerkLookaheadShort`, and the caller passes more (`jerk_limited_window` does so).

Units: the public arrays are mm and rad (mm/s, rad/s, ...); ruckig works in SI (m, rad), as it
is tuned for values of order one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.control._cycles import (
    axis_unit,
    checked_period,
    first_nonfinite_state,
    nonfinite_state_error,
)
from machine_sim.control._jerk_axis import AxisLimiter, ReadsPast, RuckigFailed
from machine_sim.control._jerk_steps import clamp_targets, feasible_steps
from machine_sim.control._ruckig import RuckigFailure
from machine_sim.control.feasibility import KINDS
from machine_sim.errors import CycleError, MachineSimError
from machine_sim.machine.model import Machine

__all__ = [
    "JERK_LOOKAHEAD_CYCLES",
    "AxisReferences",
    "JerkCarry",
    "JerkLookaheadShort",
    "jerk_limited_references",
    "jerk_limited_window",
]

_N_AXES = 5  # X, Y, Z and two rotary axes
_STAGE = "jerk limiter"  # the stage named in its errors
# Reference values within this distance (mm or rad) of a travel limit are accepted, as in
# machine_sim.machine.kinematics: a command exactly at the limit is followed to ~1e-13.
_TRAVEL_ATOL = 1e-9
# Targets are clamped this fraction inside ruckig's own validity bounds, so that rounding in
# ruckig's recomputation of v + a|a| / (2 j) cannot make a clamped target invalid again.
_CLAMP_MARGIN = 1e-12
_PROGRESS_EVERY = 1000  # cycles between progress calls: a smooth bar at little cost
# Command samples a window should be given past its last output sample: twice the farthest the
# rendezvous search read on the blocks of the 37 scenarios of scenarios/ that build one (1023
# samples, fast_pass, whose commands are not feasible; 255 on any other; 0 on the programs). A
# search that must read farther raises `JerkLookaheadShort`.
JERK_LOOKAHEAD_CYCLES = 2048


class JerkLookaheadShort(RuntimeError):
    """The rendezvous search of a window must read a command past those given: call again with
    at least ``needed`` command samples past the window's ``n_out`` (``given`` were), from the
    same carry. Not a user error: the windowed pipeline's signal to pass more look-ahead."""

    def __init__(self, cycle: int, needed: int, given: int) -> None:
        self.cycle, self.needed, self.given = cycle, needed, given
        super().__init__(
            f"jerk limiter: cycle {cycle}: the rendezvous search reads {needed} command samples "
            f"past the window, {given} given; pass more look-ahead"
        )


@dataclass(frozen=True, eq=False)
class JerkCarry:
    """The jerk limiter's state after a window's last output sample: the next window continues
    from it as one call over all the commands would (`jerk_limited_references`, ``carry``).

    Attributes
    ----------
    cycle : int
        The cycle the next window starts at (its ``cycle_offset``): one past the last output.
    state_si : ndarray, shape (3, 5)
        Reference position, velocity and acceleration at cycle ``cycle - 1``, SI (m, rad, m/s,
        ...): the state each axis's ruckig plans its next cycle from.
    target_si : ndarray, shape (3, 5)
        ruckig's target at cycle ``cycle - 1`` (the command, its velocity and acceleration
        clamped), SI: the next window's first commanded step is tested from it.
    on_path : ndarray of bool, shape (5,)
        Which axes follow their command exactly (copied, not asked of ruckig).
    rendezvous : ndarray of int, shape (5,)
        Each axis's last rendezvous cycle if it lies after ``cycle`` (its next search tries it
        first), else −1.
    """

    cycle: int
    state_si: np.ndarray
    target_si: np.ndarray
    on_path: np.ndarray
    rendezvous: np.ndarray

    def __post_init__(self) -> None:
        freeze_fields(self, ("state_si", "target_si"))
        freeze_fields(self, ("on_path", "rendezvous"), dtype=None)


@dataclass(frozen=True, eq=False)
class AxisReferences:
    """Jerk-limited axis references at the servo period, the input of the servo simulation.

    All arrays are read-only; axis order X, Y, Z, A, C; mm (linear) and rad (rotary).

    Attributes
    ----------
    t_s : ndarray, shape (N,)
        Sample times ``(cycle_offset + i) * dt_s``, s (``cycle_offset`` 0 but in a window).
    q, qd, qdd : ndarray, shape (N, 5)
        Reference position, velocity and acceleration at the samples (mm, mm/s, mm/s², rad, ...).
    jerk : ndarray, shape (N, 5)
        Mean jerk over the cycle ending at each sample, ``(qdd[i] - qdd[i-1]) / dt_s``; 0 at
        the first sample of a run, which no cycle precedes (a window continuing a carry has
        the cycle's real jerk there). Never above the jerk limit in magnitude.
    target_clamped : ndarray of bool, shape (N, 5)
        True where the commanded velocity or acceleration of that sample was outside the limits
        and was clamped before it became ruckig's target.
    dt_s : float
        Servo period, s.
    carry : JerkCarry or None
        The limiter's state after the last sample, from which a next window continues; None
        for references not made by the limiter or cut short by an error.
    """

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    jerk: np.ndarray
    target_clamped: np.ndarray
    dt_s: float
    carry: JerkCarry | None = None

    @classmethod
    def from_arrays(
        cls,
        q: np.ndarray,
        qd: np.ndarray,
        qdd: np.ndarray,
        dt_s: float,
        target_clamped: np.ndarray | None = None,
        *,
        cycle_offset: int = 0,
        qdd_before: np.ndarray | None = None,
        carry: JerkCarry | None = None,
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
        cycle_offset : int
            The cycle of the first sample: ``t_s = (cycle_offset + i) * dt_s``.
        qdd_before : array_like, shape (5,), optional
            The acceleration of the sample before the first (a window's): ``jerk[0]`` is the
            difference to it; without it ``jerk[0]`` is 0.
        carry : JerkCarry, optional
            The limiter's state after the last sample.
        """
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (q, qd, qdd))
        jerk = np.zeros_like(qdd)
        if qdd_before is None:
            jerk[1:] = np.diff(qdd, axis=0) / dt_s
        elif len(qdd):
            before = np.asarray(qdd_before, dtype=float).reshape(1, _N_AXES)
            jerk[:] = np.diff(np.concatenate((before, qdd)), axis=0) / dt_s
        clamped = (
            np.zeros(q.shape, dtype=bool)
            if target_clamped is None
            else np.array(target_clamped, dtype=bool)
        )
        return cls(
            t_s=np.arange(cycle_offset, cycle_offset + q.shape[0]) * dt_s,
            q=q,
            qd=qd,
            qdd=qdd,
            jerk=jerk,
            target_clamped=clamped,
            dt_s=float(dt_s),
            carry=carry,
        )

    def __post_init__(self) -> None:
        freeze_fields(self, ("t_s", "q", "qd", "qdd", "jerk"))
        freeze_fields(self, ("target_clamped",), dtype=None)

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
            f"limits_scale: shape {np.shape(np.asarray(limits_scale))}; expected a number, "
            "(5,) per axis, (3, 1) per kind (velocity, acceleration, jerk) or (3, 5)"
        ) from None
    bad = ~(np.isfinite(scale) & (scale > 0.0))
    if np.any(bad):
        kind, axis = (int(i) for i in np.argwhere(bad)[0])
        name = KINDS[kind]
        value = float(scale[kind, axis])
        raise MachineSimError(
            f"limits_scale: {name} scale of axis {machine.axis_names[axis]} is {value!r}; "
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
    # Entries already inside keep their exact value (as np.clip returns them): the kernel
    # evaluates a_t = clip(a, -a_cap, a_cap), reach = a_t² / (2 j_max), v_t = clip(v,
    # -v_max + [a_t > 0] reach, v_max - [a_t < 0] reach), all limits times `inside`.
    inside = 1.0 - _CLAMP_MARGIN
    a_cap = np.minimum(a_max, np.sqrt(2.0 * j_max * v_max)) * inside
    v_t, a_t, clamped = clamp_targets(
        np.ascontiguousarray(v), np.ascontiguousarray(a), a_cap, v_max * inside, 2.0 * j_max
    )
    return v_t, a_t, clamped


def _feasible_steps(
    p: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    j_max: np.ndarray,
    dt_s: float,
) -> np.ndarray:
    """``(N, 5)``: True where the commanded step from sample i − 1 to i is one constant-jerk
    cycle within the limits, so that ruckig (minimum duration one cycle) would return sample i.

    The step's jerk (a_i − a_(i−1)) / dt, plus what it would take to make up any mismatch in
    position and velocity, and |v| (also at its extreme inside the cycle) and |a| must stay
    within the limits.
    """
    # The kernel evaluates, for each step:
    #   j = (a_i - a_(i-1)) / dt, and the end state of one cycle of that jerk, p_pred, v_pred;
    #   j_eff = |j| + 6 |p_i - p_pred| / dt³ + 2 |v_i - v_pred| / dt²: what the step misses in
    #     position and velocity has to be made up with jerk (a position residual r costs about
    #     6 r / dt³, a velocity residual 2 r / dt²), so a step is only copied if ruckig could
    #     reach its end state within the jerk limit;
    #   v_ext, the velocity at the acceleration's zero inside the cycle (if any), else v_i;
    # and tests |v_i|, |v_ext|, |a_i| and j_eff against the limits times `margin`: a hair
    # inside them, so that a step copied right after ruckig has brought the axis back (to
    # within `_on_command`'s tolerance) stays within them too.
    margin = 1.0 - 1e-6
    return feasible_steps(
        np.ascontiguousarray(p),
        np.ascontiguousarray(v),
        np.ascontiguousarray(a),
        v_max * margin,
        a_max * margin,
        j_max * margin,
        dt_s,
        dt_s**2,
        dt_s**3,
    )


def _on_command(p: float, v: float, a: float, pc: float, vc: float, ac: float) -> bool:
    """True where ruckig has brought an axis back onto its command (SI), to a few units in the
    last place: copying the command from there must not show in third differences of the
    positions (1e-15 m over dt³ = 1e-9 s³ is already 1e-6 m/s³)."""
    return (
        abs(p - pc) <= 4e-16 * max(1.0, abs(pc)) and abs(v - vc) <= 1e-13 and abs(a - ac) <= 1e-10
    )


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
    carry: JerkCarry | None = None,
    n_out: int | None = None,
    block_end: bool | None = None,
    cycle_offset: int = 0,
) -> AxisReferences:
    """Track commanded axis states with ruckig, one servo cycle ahead, within the axis limits.

    Parameters
    ----------
    machine : Machine
        Supplies the velocity, acceleration and jerk limits and the travel.
    q_cmd, qd_cmd, qdd_cmd : array_like, shape (N, 5)
        Commanded axis positions, velocities and accelerations at the servo period
        (mm, mm/s, mm/s² for X, Y, Z; rad, rad/s, rad/s² for A, C). N >= 1. In a window: from
        its first sample on, with look-ahead past ``n_out``.
    dt_s : float
        Servo period, s (default 1 kHz).
    limits_scale : float or array_like, optional
        Factors on the machine's limits, broadcast to ``(3, 5)``: rows velocity, acceleration,
        jerk; columns X, Y, Z, A, C. A number scales all, ``(5,)`` scales per axis, ``(3, 1)``
        per kind (e.g. ``[[1], [1], [0.1]]`` tightens only jerk).
    progress : callable, optional
        Called as ``progress(i, n)`` every 1000 cycles and once at the end, for a progress bar
        (``n`` the samples returned, ``i`` counted from the first).
    carry : JerkCarry, optional
        The state after the window before (its references' ``carry``): reference 0 is the
        tracker's step from it, not the command. Default: start on the command.
    n_out : int, optional
        Return the references of the first ``n_out`` commands only (1 <= n_out <= N); the
        commands after them are look-ahead for the rendezvous search (`JERK_LOOKAHEAD_CYCLES`).
        Default all N.
    block_end : bool, optional
        Whether the last command given is the last of the block the servos follow (the search
        may aim there, as a call over the whole block does). Default: True without ``n_out``,
        False with it.
    cycle_offset : int
        The cycle of the first command (with a carry: ``carry.cycle``); ``t_s`` and the errors
        count from it.

    Returns
    -------
    AxisReferences
        Without a carry ``q[0], qd[0], qdd[0]`` equal the commands; later samples equal them
        to ~1e-10 mm wherever the commands keep within the limits. ``carry`` holds the state
        after the last sample. Windows joined equal one call over all their commands, bit for
        bit (module docstring).

    Raises
    ------
    MachineSimError
        Inputs of the wrong shape, a bad ``dt_s``, ``limits_scale``, ``n_out``,
        ``cycle_offset`` or a carry of another cycle.
    CycleError
        A command is NaN or infinite, ruckig raises or returns an error, or the references leave
        the travel; the message names the cycle (counted from ``cycle_offset``), the axis and the
        values, and ``partial`` holds the `AxisReferences` computed up to (not including) the
        failing cycle.
    JerkLookaheadShort
        The rendezvous search must read past the commands given (only with ``block_end``
        False): call again with more look-ahead.
    """
    commands, dt_s = _checked_commands(q_cmd, qd_cmd, qdd_cmd, dt_s)
    n = commands[0].shape[0]
    ends = n_out is None if block_end is None else bool(block_end)
    n_out = _checked_window(n, n_out, carry, cycle_offset)
    window = _Window(n_out, ends, carry, int(cycle_offset))
    tracker = _Tracker(machine, commands, dt_s, _axis_limits(machine, limits_scale), window)
    try:
        tracker.run(progress)
    except ReadsPast as short:
        raise JerkLookaheadShort(
            cycle_offset + short.cycle, short.sample + 1 - n_out, n - n_out
        ) from None
    except RuckigFailed as failed:
        raise tracker.failure(failed.cycle, failed.axis, failed.said) from None
    refs = tracker.partial(tracker.n_loop, with_carry=True)
    if tracker.nonfinite is not None and tracker.nonfinite[0] < n_out:
        raise _shifted(
            nonfinite_state_error(_STAGE, "cmd", commands, tracker.nonfinite, machine, dt_s, refs),
            cycle_offset,
            dt_s,
        )
    if progress is not None:
        progress(n_out, n_out)
    _check_reference_travel(machine, refs, cycle_offset)
    return refs


def jerk_limited_window(
    machine: Machine,
    commands: Callable[[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]],
    i0: int,
    i1: int,
    n_block: int,
    dt_s: float = 1e-3,
    *,
    carry: JerkCarry | None = None,
    limits_scale: float | np.ndarray | None = None,
    progress: Callable[[int, int], object] | None = None,
    lookahead: int = JERK_LOOKAHEAD_CYCLES,
    cycle_offset: int = 0,
) -> AxisReferences:
    """The references of samples ``[i0, i1)`` of a block of ``n_block``, with as much look-ahead
    as the rendezvous search reads: `jerk_limited_references` over ``commands(i0, e)``,
    ``e = min(i1 + lookahead, n_block)``, called again with the look-ahead doubled (at least
    what it asked for) while it raises `JerkLookaheadShort`.

    ``commands(a, b)`` returns the commanded ``q, qd, qdd`` ``(b - a, 5)`` of block samples
    ``[a, b)``; ``carry`` is the state after sample ``i0 - 1`` (None for ``i0 = 0``);
    ``cycle_offset`` is the block's first cycle in the run (errors and ``t_s`` count from it).
    """
    if not 0 <= i0 < i1 <= n_block:
        raise MachineSimError(
            f"window [{i0}, {i1}) of a block of {n_block} samples; expected 0 <= i0 < i1 <= n_block"
        )
    if lookahead < 0:
        raise MachineSimError(f"lookahead = {lookahead!r}: expected a number of cycles >= 0")
    while True:
        end = min(i1 + lookahead, n_block)
        q, qd, qdd = commands(i0, end)
        try:
            return jerk_limited_references(
                machine,
                q,
                qd,
                qdd,
                dt_s,
                limits_scale=limits_scale,
                progress=progress,
                carry=carry,
                n_out=i1 - i0,
                block_end=end == n_block,
                cycle_offset=cycle_offset + i0,
            )
        except JerkLookaheadShort as short:
            if end == n_block:  # not reached: the whole block's commands were given
                raise
            lookahead = max(2 * lookahead, short.needed, 1)


def _checked_commands(
    q_cmd: np.ndarray, qd_cmd: np.ndarray, qdd_cmd: np.ndarray, dt_s: float
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], float]:
    """The commands as float arrays ``(N, 5)``, N >= 1, and a valid servo period."""
    q_cmd = _as_commands("q_cmd", q_cmd, None)
    n = q_cmd.shape[0]
    qd_cmd = _as_commands("qd_cmd", qd_cmd, n)
    qdd_cmd = _as_commands("qdd_cmd", qdd_cmd, n)
    if n < 1:
        raise MachineSimError("q_cmd: no samples; expected N >= 1 commanded axis states")
    return (q_cmd, qd_cmd, qdd_cmd), checked_period(dt_s)


def _checked_window(n: int, n_out: int | None, carry: JerkCarry | None, cycle_offset: int) -> int:
    """``n_out`` (default ``n``) once it, ``cycle_offset`` and the carry are seen to fit."""
    if not isinstance(cycle_offset, int | np.integer) or cycle_offset < 0:
        raise MachineSimError(f"cycle_offset = {cycle_offset!r}: expected an integer cycle >= 0")
    if carry is not None and carry.cycle != cycle_offset:
        raise MachineSimError(
            f"carry: the state before cycle {carry.cycle}, but this window starts at cycle "
            f"{cycle_offset} (cycle_offset); expected the carry of the window just before"
        )
    if n_out is None:
        return n
    if not isinstance(n_out, int | np.integer) or not 1 <= n_out <= n:
        raise MachineSimError(
            f"n_out = {n_out!r}: expected an integer from 1 to {n}, the commands given"
        )
    return int(n_out)


@dataclass(frozen=True)
class _Window:
    """Which part of the commands a call follows: the first ``n_out``, from ``carry`` (or on
    the command), at cycle ``offset``; ``block_end`` if the commands end the block."""

    n_out: int
    block_end: bool
    carry: JerkCarry | None
    offset: int


class _Tracker:
    """One run of the limiter: the targets in SI, one `AxisLimiter` per axis, the references.

    The commands are followed up to (not including) the first sample that is not finite,
    ``nonfinite`` (sample, axis), or to the end if there is none: ``n_run`` samples, of which the
    first ``n_loop`` (at most the window's ``n_out``) are output; the rest is look-ahead.
    """

    def __init__(
        self,
        machine: Machine,
        commands: tuple[np.ndarray, np.ndarray, np.ndarray],
        dt_s: float,
        limits: np.ndarray,
        window: _Window,
    ) -> None:
        q_cmd, qd_cmd, qdd_cmd = commands
        n = q_cmd.shape[0]
        self.n, self.dt_s, self.axis_names = n, dt_s, machine.axis_names
        self.window = window
        self.si = si = machine.si_per_unit  # m/mm for X, Y, Z; 1 for A, C
        v_max, a_max, j_max = limits * si
        # First cycle whose command is not finite: run up to it, then report it (keeping the rest).
        self.nonfinite = _first_nonfinite_command(q_cmd, qd_cmd, qdd_cmd)
        self.n_run = n_run = n if self.nonfinite is None else self.nonfinite[0]
        self.n_loop = n_loop = min(n_run, window.n_out)
        p_si = q_cmd * si
        v_si, a_si, self.clamped = _clamp_targets(qd_cmd * si, qdd_cmd * si, v_max, a_max, j_max)
        self.targets_si = p_si, v_si, a_si
        # Reference 0 is the command (start on the path with a matching state; a start velocity
        # or acceleration outside the limits is clamped like every target), or the step from a
        # window's carry. If sample 0 is not finite there is nothing to start from, and the
        # partial results are empty.
        self.ref = np.zeros((3, window.n_out, _N_AXES))  # position, velocity, acceleration (SI)
        carry = window.carry
        if n_run > 0 and carry is None:
            self.ref[:, 0] = p_si[0], v_si[0], a_si[0]
        # One single-axis ruckig per axis (module docstring), with its columns of targets.
        # Past a sample that is not finite the search never reads: the block ends there.
        self.limiters = [
            AxisLimiter(
                k,
                machine.axis_names[k],
                (float(v_max[k]), float(a_max[k]), float(j_max[k])),
                (p_si[:, k], v_si[:, k], a_si[:, k]),
                dt_s,
                window.block_end or self.nonfinite is not None,
            )
            for k in range(_N_AXES)
        ]
        # Where an axis is on its command and the command's next cycle is itself a feasible
        # constant-jerk step, ruckig's answer is that commanded state (to ~1e-13 m: tested), so
        # it is copied without asking ruckig; whole stretches of such cycles are copied at once.
        # A window's first step starts at the carried target.
        if carry is None:
            self.step_ok = _feasible_steps(
                p_si[:n_loop], v_si[:n_loop], a_si[:n_loop], v_max, a_max, j_max, dt_s
            )
        else:
            p_w, v_w, a_w = (
                np.concatenate((carry.target_si[j, None], x[:n_loop]))
                for j, x in enumerate(self.targets_si)
            )
            self.step_ok = _feasible_steps(p_w, v_w, a_w, v_max, a_max, j_max, dt_s)[1:]
            for k, lim in enumerate(self.limiters):
                state = carry.state_si[:, k].tolist()
                lim.inp.current_position, lim.inp.current_velocity = state[:1], state[1:2]
                lim.inp.current_acceleration = state[2:]
                rendezvous = int(carry.rendezvous[k])
                lim.last_rendezvous = rendezvous - window.offset if rendezvous >= 0 else -1

    def run(self, progress: Callable[[int, int], object] | None) -> None:
        """Fill the references of samples 1 (0 after a carry) to ``n_loop`` − 1: the per-cycle
        loop.

        This is the hot path, kept in one function with its state in locals. Its fast branch
        copies a stretch of feasible commanded steps at once (``step_ok``, while every axis is on
        its command); only the other cycles ask ruckig, axis by axis."""
        ref, (p_si, v_si, a_si) = self.ref, self.targets_si
        limiters, step_ok, n_loop, n_out = (
            self.limiters,
            self.step_ok,
            self.n_loop,
            self.window.n_out,
        )
        carry = self.window.carry
        on_path = np.ones(_N_AXES, dtype=bool) if carry is None else carry.on_path.copy()
        blocked = np.flatnonzero(~step_ok.all(axis=1))  # cycles where some axis needs ruckig
        last = self.n_run - 1  # the last command the rendezvous search may aim at
        i = 1 if carry is None else 0
        next_progress = _PROGRESS_EVERY
        while i < n_loop:
            if on_path.all():
                # Copy up to the first cycle at which some axis's step is not feasible.
                at = int(np.searchsorted(blocked, i))
                j = n_loop if at == len(blocked) else int(blocked[at])
                ref[0, i:j], ref[1, i:j], ref[2, i:j] = p_si[i:j], v_si[i:j], a_si[i:j]
                if j > i:
                    for lim in limiters:
                        lim.place(j - 1)
                i = j
                if i >= n_loop:
                    break
            for k, lim in enumerate(limiters):
                if on_path[k] and step_ok[i, k]:
                    ref[:, i, k] = p_si[i, k], v_si[i, k], a_si[i, k]
                    lim.place(i)
                    continue
                p, v, a = lim.step(i, last)
                ref[:, i, k] = p, v, a
                on_path[k] = _on_command(p, v, a, p_si[i, k], v_si[i, k], a_si[i, k])
                if on_path[k]:
                    lim.place(i)
            if progress is not None and i >= next_progress:
                progress(i, n_out)
                next_progress = i + _PROGRESS_EVERY
            i += 1
        self.on_path = on_path

    def carry_out(self) -> JerkCarry:
        """The state after the last output sample (once `run` has filled them all)."""
        m, offset = self.window.n_out, self.window.offset
        # A rendezvous at or before the next cycle is never tried again (`_earliest`): -1.
        hints = [lim.last_rendezvous + offset for lim in self.limiters]
        return JerkCarry(
            cycle=offset + m,
            state_si=self.ref[:, m - 1],
            target_si=np.stack([x[m - 1] for x in self.targets_si]),
            on_path=self.on_path,
            rendezvous=np.array([h if h > offset + m else -1 for h in hints], dtype=np.int64),
        )

    def partial(self, m: int, with_carry: bool = False) -> AxisReferences:
        """The references of the first ``m`` samples, in mm / rad units; ``with_carry``: the
        carry after them (only for all ``n_out``, the state of cut-short results is not kept)."""
        ref, si, window = self.ref, self.si, self.window
        carry = window.carry
        full = with_carry and m == window.n_out
        return AxisReferences.from_arrays(
            ref[0, :m] / si,
            ref[1, :m] / si,
            ref[2, :m] / si,
            self.dt_s,
            self.clamped[:m],
            cycle_offset=window.offset,
            qdd_before=None if carry is None else carry.state_si[2] / si,
            carry=self.carry_out() if full else None,
        )

    def failure(self, cycle: int, axis: int, said: RuckigFailure) -> CycleError:
        """The error for ruckig failing on ``axis`` in ``cycle`` (of this window), with the
        axis's current and target state; the references of the cycles before are kept."""
        carry = self.window.carry
        before = self.ref[:, cycle - 1] if cycle > 0 or carry is None else carry.state_si
        current = tuple(before[j].tolist() for j in range(3))
        target = tuple(values[cycle].tolist() for values in self.targets_si)
        at = self.window.offset + cycle
        return CycleError(
            _STAGE,
            at,
            at * self.dt_s,
            said.what,
            axis=self.axis_names[axis],
            details=(
                f"current {_describe_state(current, self.si, axis)}",
                f"target {_describe_state(target, self.si, axis)}",
                *said.details,
            ),
            kept=cycle,
            partial=self.partial(cycle),
        )


def _first_nonfinite_command(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> tuple[int, int] | None:
    """`first_nonfinite_state`, after a quick test: a finite sum of all the commands means
    every one is finite (a NaN or inf makes it NaN or inf; an overflow of finite values only
    sends it to the full search, which is exact)."""
    if math.isfinite(float(q.sum()) + float(qd.sum()) + float(qdd.sum())):
        return None
    return first_nonfinite_state(q, qd, qdd)


def _shifted(error: CycleError, offset: int, dt_s: float) -> CycleError:
    """``error`` of a window's own cycle count, renamed to the run's cycle (offset added)."""
    if offset == 0:
        return error
    at = error.cycle + offset
    return CycleError(
        error.stage,
        at,
        at * dt_s,
        error.what,
        axis=error.axis,
        details=error.details,
        kept=error.kept,
        partial=error.partial,
    )


def _check_reference_travel(machine: Machine, refs: AxisReferences, offset: int = 0) -> None:
    """Raise `CycleError` (with all references attached) if a reference leaves the travel;
    ``offset``: the cycle of the first sample."""
    below = refs.q < machine.travel_min - _TRAVEL_ATOL
    above = refs.q > machine.travel_max + _TRAVEL_ATOL
    outside = below | above
    if not np.any(outside):
        return
    cycle, axis = (int(i) for i in np.argwhere(outside)[0])
    value = float(refs.q[cycle, axis])
    limit = float(machine.travel_min[axis] if below[cycle, axis] else machine.travel_max[axis])
    unit = axis_unit(machine, axis)
    raise CycleError(
        _STAGE,
        offset + cycle,
        float(refs.t_s[cycle]),
        f"the reference {value:.9g} {unit} leaves the travel limit {limit:.9g} {unit} "
        f"({int(outside.sum())} samples outside; ruckig does not enforce travel: the command "
        "comes too close to the limit for the jerk limits)",
        axis=machine.axis_names[axis],
        kept=len(refs),
        partial=refs,
    )
