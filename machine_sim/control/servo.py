"""MuJoCo servo simulation: per-axis PD servos with feed-forward track the jerk-limited references.

The model (``models/trunnion_ac.xml``) is stepped at its own timestep (0.5 ms) under a servo loop
at the reference period ``dt_s`` (1 ms): the drive command is computed once per servo cycle and
held for the ``dt_s / timestep`` physics substeps of that cycle (zero-order hold, as a digital
position loop does).

The servo law
-------------
Per axis, in MuJoCo's SI units (N or N m), at the state ``q, qd`` of the start of cycle ``i``::

    u = kp (q_ref - q) + kd (qd_ref - qd)                          PD on the reference
        + ff_acceleration * M_axis(q) qdd_ref                      inertia feed-forward
        + ff_velocity * (damping qd_ref + f_friction(qd_ref))         drive-loss feed-forward
        + qfrc_bias(q, qd)                                         gravity (and Coriolis) comp.
    u = clip(u, -force_max, +force_max)

``f_friction`` is the joint's Coulomb friction as MuJoCo simulates it (saturating above a slip
velocity of ~0.25 mm/s; `machine_sim.control.friction`).
``M_axis`` is the axis' diagonal entry of the joint-space inertia matrix at the current pose
(armature included), ``damping`` and ``frictionloss`` are the joint's viscous and Coulomb losses
from the model, and ``qfrc_bias`` is MuJoCo's bias force (gravity plus Coriolis/centrifugal
terms), i.e. the torque that holds the current pose against gravity. This is the law written in
``models/trunnion_ac.toml``; the gains and ``ff_*`` fractions come from that file. With all
feed-forward fractions at 1 and a model that is exactly the plant, the feed-forward alone is the
inverse dynamics of the reference and the PD terms only correct disturbances (the frictionloss
constraint's smoothing, coupling through the off-diagonal inertia, the zero-order hold).

Each cycle the state is taken *before* the cycle's first substep (``mj_step1`` computes the
kinematics, inertia and bias at that state, the command is applied, ``mj_step2`` integrates;
the remaining substeps are plain ``mj_step``). So sample ``i`` of `SimResult` holds the state
``q, qd`` at ``t_i``, the acceleration MuJoCo computed at ``t_i`` under the command, the command
itself, and the tool pose read from the sites at that same state.

The measured tool pose
----------------------
Tool tip and tool axis come from the model's sites ``tool_tip`` and ``workpiece``, expressed in
the workpiece frame: ``tip_W = R_W^T (p_tip - p_W)``, ``axis_W = R_W^T z_tip``. This reads the
simulated bodies, independently of `machine_sim.machine.kinematics`.

Failures
--------
A non-finite drive command or state, a tracking error beyond the divergence bound, or a MuJoCo
instability warning stops the run with a `CycleError` naming the cycle and axis; its
``partial`` holds the `SimResult` of the cycles completed before.

In windows
----------
A long run is simulated window by window (issue 25): each window continues from the state the
one before carries (`ServoCarry`: MuJoCo's integration state and every controller state), so
that the windows' samples, concatenated, are the whole run's bit for bit. The servo law reads
one reference sample past a window (`SERVO_MARGIN_CYCLES`: the held acceleration of its last
cycle); `ServoStream` feeds windows of references as they come and holds that sample back.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np

from machine_sim._arrays import MM_PER_M, freeze_fields
from machine_sim.control import mujoco_c
from machine_sim.control._cycles import (
    axis_unit,
    checked_period,
    first_nonfinite_state,
    nonfinite_state_error,
)
from machine_sim.control.cascade import Cascade, CascadeState, cascade_model
from machine_sim.control.cascade_kernel import cascade_block
from machine_sim.control.friction import drive_losses
from machine_sim.control.jerk_limit import AxisReferences
from machine_sim.control.lugre import (
    Friction,
    drive_losses_lugre,
    friction_substep,
    idle_friction,
    initial_bristle,
    plant_model,
)
from machine_sim.control.sensing import IDEAL, Sensor, ServoSettings
from machine_sim.control.servo_kernel import (
    block_clear,
    ideal_block,
    ideal_cycle,
    ideal_friction_block,
    sensed_block,
    sensed_cycle,
    sensed_friction_block,
)
from machine_sim.errors import CycleError, FollowingErrorAlarm, MachineSimError
from machine_sim.machine.model import Machine

__all__ = ["SERVO_MARGIN_CYCLES", "ServoCarry", "ServoStream", "SimResult", "simulate"]

_N_AXES = 5  # X, Y, Z and two rotary axes
_STAGE = "servo simulation"  # the stage named in its errors
# dt_s / timestep must be an integer to this relative tolerance (1 ms / 0.5 ms in floating point
# is 2 within ~1e-16; 1e-9 only rejects periods that are genuinely not a multiple).
_SUBSTEP_RTOL = 1e-9
# A tracking error beyond this (mm for X, Y, Z; rad for A, C) means the servo has lost the path:
# the model's servos track jerk-limited references to ~10 um / ~1e-4 rad (tests/test_sim.py), so
# 10 mm / 0.1 rad (5.7 deg) is ~1000 times that. Past it the loop is either unstable or its drive
# is far too weak for the references (a drive 6 % short of the peak force already lags ~2 mm);
# either way the run no longer measures tracking.
_DIVERGED_ERROR = np.array([10.0, 10.0, 10.0, 0.1, 0.1])
# MuJoCo resets the data (and warns) on a NaN or huge qpos / qvel / qacc, and zeroes a NaN or
# huge ctrl (and warns): any of these means the simulation is unstable.
_INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)
_WARNING_INDEX = np.array([int(w) for w in _INSTABILITY_WARNINGS], dtype=np.int64)
_REPORT_EVERY = 1000  # cycles between progress calls: ~40 ms of work, a smooth bar
# Cycles between vectorised divergence checks: a diverging servo grows by orders of magnitude
# within a few cycles, so at most 64 ms of machine time are simulated past the failure.
_CHECK_EVERY = 64
_COMPILED_LOOP = True  # step the servo loops in C where MuJoCo's library is found (tests: False)
# MuJoCo's fatal errors (a stack overflow in its arena) are caught by the bindings only inside
# their own calls; inside a compiled loop MuJoCo would end the process. The loops step in C
# only while the arena and stack have used at most this share of the data's memory so far.
_C_STEPPING_MEMORY_SHARE = 0.5
# Reference samples past a window that a window's simulation reads: the held acceleration of
# its last cycle is (qd_ref[i + 1] - qd_ref[i]) / dt (`held_acceleration`); nothing reads
# further ahead, and nothing before the window (the states carry).
SERVO_MARGIN_CYCLES = 1
_MJ_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # MuJoCo's whole state, as a carry holds it


@dataclass(frozen=True, eq=False)
class ServoCarry:
    """The servo simulation's state after the last cycle of a window, from which `simulate`
    continues with the next window (``carry=``) as if it had never stopped.

    Everything the loop keeps from one cycle to the next: MuJoCo's whole integration state
    (``mj_getState`` with ``mjSTATE_INTEGRATION``: the clock, positions, velocities, the
    solver's warm start, the drive commands and applied forces held, ...), its memory use so
    far (which decides where the loop steps in C) and warning counters, the plant model
    stepped, and the controller's states. `simulate` works on copies, so a carry can be used
    again (a window retried); it is small (a few hundred numbers besides the model).

    Attributes
    ----------
    cycle : int
        The global index of the next cycle: the window's ``cycle_offset`` plus its length.
    mj_state : ndarray
        MuJoCo's integration state after the window's last cycle (at the start of ``cycle``).
    mj_memory : ndarray of int
        The data's stack and arena use so far (``maxuse_stack``, ``maxuse_arena``) and its
        warning counters (``warning.number``, ``warning.lastinfo``).
    model : mujoco.MjModel
        The plant model the loop steps (the cascade's and LuGre's copies); not to be changed.
    law_bristle : ndarray or None
        The nominal LuGre bristle (5,) along the reference of the law's feed-forward, where
        it integrates one (`lugre.reference_friction`), else None.
    plant_friction : (ndarray, ndarray) or None
        Under LuGre: the plant's bristles (5,) and the force held at the joints (nv,).
    sensor : tuple of ndarray or None
        The sensed law's measurement state: delay line, counters, velocity estimate, last
        sensed positions (`sensing.Sensor`).
    cascade : CascadeState or None
        The cascade controller's state.
    """

    cycle: int
    mj_state: np.ndarray
    mj_memory: np.ndarray
    model: mujoco.MjModel
    law_bristle: np.ndarray | None
    plant_friction: tuple[np.ndarray, np.ndarray] | None
    sensor: tuple[np.ndarray, ...] | None
    cascade: CascadeState | None

    def __eq__(self, other: object) -> bool:
        """The same state bit for bit: from either the next window gives the same samples
        (the plant model, which the machine and settings make, is not compared)."""
        if not isinstance(other, ServoCarry):
            return NotImplemented
        mine, theirs = self._states(), other._states()
        return (
            self.cycle == other.cycle
            and len(mine) == len(theirs)
            and all(_same_bits(a, b) for a, b in zip(mine, theirs, strict=True))
        )

    __hash__ = None  # type: ignore[assignment]  # mutable arrays inside

    def _states(self) -> list[object]:
        """Every state the carry holds, flattened (None where a part is absent)."""
        out: list[object] = [self.mj_state, self.mj_memory, self.law_bristle]
        for part in (self.plant_friction, self.sensor, self.cascade):
            out.extend([None] if part is None else part)
        return out

    @property
    def time_s(self) -> float:
        """MuJoCo's clock at the start of ``cycle`` (the state's first entry), s."""
        return float(self.mj_state[0])

    def restored(self) -> mujoco.MjData:
        """New data of ``model`` in the carried state, to step the next cycle from."""
        data = mujoco.MjData(self.model)
        mujoco.mj_setState(self.model, data, self.mj_state, _MJ_STATE)
        data.maxuse_stack, data.maxuse_arena = (int(x) for x in self.mj_memory[:2])
        warnings = self.mj_memory[2:].reshape(2, -1)
        data.warning.number[:] = warnings[0]
        data.warning.lastinfo[:] = warnings[1]
        return data

    @staticmethod
    def state_of(data: mujoco.MjData, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """``data``'s (mj_state, mj_memory) as `restored` takes them."""
        state = np.empty(mujoco.mj_stateSize(model, _MJ_STATE))
        mujoco.mj_getState(model, data, state, _MJ_STATE)
        memory = np.concatenate(
            (
                [int(data.maxuse_stack), int(data.maxuse_arena)],
                data.warning.number,
                data.warning.lastinfo,
            )
        ).astype(np.int64)
        return state, memory


@dataclass(frozen=True, eq=False)
class SimResult:
    """The simulated axes, drive commands and measured tool pose, one sample per servo cycle.

    All arrays are read-only; axes X, Y, Z, A, C; mm and rad units unless stated.

    Attributes
    ----------
    t_s : ndarray, shape (N,)
        Sample times, s (those of the references).
    q, qd, qdd : ndarray, shape (N, 5)
        Simulated axis position, velocity, acceleration at ``t_s``.
    torque : ndarray, shape (N, 5)
        Drive command held over the cycle starting at ``t_s``: N for X, Y, Z; N m for A, C
        (after clipping to ``force_max``).
    tool_tip_mm : ndarray, shape (N, 3)
        Measured tool tip (site ``tool_tip``) in the workpiece frame.
    tool_axis : ndarray, shape (N, 3)
        Measured tool axis (z of site ``tool_tip``) in the workpiece frame, unit vectors.
    saturated : ndarray of bool, shape (N, 5)
        True where the servo law asked for more than ``force_max`` and was clipped.
    qd_sensed : ndarray, shape (N, 5)
        The velocity the controller acted on at ``t_s`` (its estimate; ``qd`` for exact
        sensing): the velocity loop's, of the motor on a two-mass drive, for the cascade.
    dt_s : float
        Servo period, s.
    carry : ServoCarry or None
        The state after the last sample, to continue the simulation with the next window
        (`simulate`'s ``carry``); None on a partial result.
    """

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    torque: np.ndarray
    tool_tip_mm: np.ndarray
    tool_axis: np.ndarray
    saturated: np.ndarray
    dt_s: float
    axis_names: tuple[str, ...] = ("X", "Y", "Z", "A", "C")
    qd_sensed: np.ndarray | None = None
    carry: ServoCarry | None = None

    def __post_init__(self) -> None:
        freeze_fields(self, ("t_s", "q", "qd", "qdd", "torque", "tool_tip_mm", "tool_axis"))
        freeze_fields(self, ("saturated",), dtype=None)
        if self.qd_sensed is None:
            object.__setattr__(self, "qd_sensed", self.qd)
        freeze_fields(self, ("qd_sensed",))

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def saturation_counts(self) -> dict[str, int]:
        """Cycles in saturation per axis name."""
        counts = self.saturated.sum(axis=0)
        return {name: int(c) for name, c in zip(self.axis_names, counts, strict=True)}


def _substeps(model: mujoco.MjModel, dt_s: float) -> int:
    checked_period(dt_s)
    timestep = float(model.opt.timestep)
    ratio = dt_s / timestep
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > _SUBSTEP_RTOL * ratio:
        raise MachineSimError(
            f"dt_s = {dt_s!r} s is not a whole multiple of the model timestep {timestep!r} s "
            f"(ratio {ratio:.9g}); expected a servo period of k * {timestep!r} s, k = 1, 2, ..."
        )
    return int(substeps)


def _int_addresses(machine: Machine, m_adr: np.ndarray) -> tuple[np.ndarray, ...]:
    """The axes' (qpos, dof, actuator) addresses and M's addresses (the law's (5, 5)
    `inertia_addresses`, the cascade's diagonal) as the compiled kernels take them:
    contiguous int64 arrays."""
    return tuple(
        np.ascontiguousarray(x, dtype=np.int64)
        for x in (machine.qpos_adr, machine.dof_adr, machine.actuator_ids, m_adr)
    )


def _index(values: tuple[int, ...]) -> slice | np.ndarray:
    """A slice when the MuJoCo addresses are consecutive (a view, cheaper), else an index."""
    first = values[0]
    if list(values) == list(range(first, first + len(values))):
        return slice(first, first + len(values))
    return np.array(values)


def simulate(
    machine: Machine,
    refs: AxisReferences,
    dt_s: float = 1e-3,
    *,
    progress: Callable[[int, int], object] | None = None,
    settings: ServoSettings = IDEAL,
    carry: ServoCarry | None = None,
    n_out: int | None = None,
    cycle_offset: int = 0,
) -> SimResult:
    """Simulate the servos tracking ``refs`` on the MuJoCo model and measure the tool pose.

    ``settings`` (`machine_sim.control.sensing`) set what the controller senses and assumes;
    the default, the ideal controller, runs the original loop bit for bit.

    In windows: ``refs`` holds the window's samples from its first, global cycle
    ``cycle_offset``, followed by `SERVO_MARGIN_CYCLES` samples of look-ahead (none after the
    last window); ``n_out`` says how many are the window's; ``carry`` is the previous window's
    `SimResult.carry`. The windows' results, concatenated, are the whole run's bit for bit.

    Parameters
    ----------
    machine : Machine
        Model, axis addresses, gains, feed-forward fractions and drive limits.
    refs : AxisReferences
        Reference ``q, qd, qdd`` of shape ``(N, 5)`` at the servo period, N >= 1.
    dt_s : float
        Servo period, s; must equal ``refs.dt_s`` and be a whole multiple of the model's
        timestep.
    progress : callable, optional
        Called as ``progress(i, n)`` every 1000 cycles and once at the end (``i`` counted
        in the window, ``n`` its cycles).
    carry : ServoCarry, optional
        The state to continue from (the previous window's); None starts on the reference
        state.
    n_out : int, optional
        The window's cycles: the first ``n_out`` samples of ``refs`` (default all); the
        samples after are look-ahead.
    cycle_offset : int
        The global index of the window's first cycle (``carry.cycle`` where carried): the
        cycle that errors name, and the clock's (and a disturbance's) time.

    Returns
    -------
    SimResult
        ``n_out`` samples. Without a carry it starts from the reference state:
        ``q[0] = refs.q[0]``, ``qd[0] = refs.qd[0]``. ``carry`` holds the state after it.

    Raises
    ------
    MachineSimError
        ``dt_s`` differs from the references' period or is not a multiple of the timestep;
        ``n_out`` or ``cycle_offset`` out of range, or not the carry's.
    CycleError
        The simulation produced a non-finite value, diverged from the references or made MuJoCo
        warn of instability; names the (global) cycle and axis. ``partial`` holds the
        `SimResult` of the window's cycles before.
    """
    substeps = _substeps(machine.model, dt_s)
    if not math.isclose(refs.dt_s, dt_s, rel_tol=_SUBSTEP_RTOL, abs_tol=0.0):
        raise MachineSimError(
            f"dt_s = {dt_s!r} s but the references were computed at dt_s = {refs.dt_s!r} s"
        )
    n = _window_length(refs, n_out, carry, cycle_offset)
    # First sample whose reference is not finite: simulate up to it, then report it. (A
    # look-ahead sample's is the next window's to report; the last cycle's command reads it.)
    nonfinite = first_nonfinite_state(refs.q[:n], refs.qd[:n], refs.qdd[:n])
    n_run = n if nonfinite is None else nonfinite[0]
    loop = _ServoLoop(machine, refs, substeps, dt_s, settings, (n, cycle_offset, carry))
    try:
        loop.run(n_run, progress)
        if nonfinite is not None:
            states = (refs.q, refs.qd, refs.qdd)
            partial = loop.result(n_run)
            raise nonfinite_state_error(_STAGE, "ref", states, nonfinite, machine, dt_s, partial)
    except CycleError as error:
        raise _global(error, cycle_offset, dt_s) from None
    if progress is not None:
        progress(n, n)
    return loop.result(n, carry=True)


class ServoStream:
    """The servo simulation fed window by window with consecutive references, as they come
    (from the jerk limiter's windows): each `push` simulates all the samples it can and holds
    the last `SERVO_MARGIN_CYCLES` back as the look-ahead of their last cycle; `finish`
    simulates what is held at the end of the references. The results, concatenated, are
    `simulate` of all the references at once, bit for bit.

    ``cycle_offset``: the global index of the first reference pushed (the windows' errors
    name global cycles). ``progress(i, n)`` as `simulate`'s, for each window.
    """

    def __init__(
        self,
        machine: Machine,
        dt_s: float = 1e-3,
        *,
        settings: ServoSettings = IDEAL,
        progress: Callable[[int, int], object] | None = None,
        cycle_offset: int = 0,
    ) -> None:
        self.machine, self.dt_s, self.settings, self.progress = machine, dt_s, settings, progress
        self.cycle = cycle_offset  # the global index of the first sample held
        self.carry: ServoCarry | None = None
        self.held: AxisReferences | None = None

    def push(self, refs: AxisReferences) -> SimResult | None:
        """Simulate up to the last ``SERVO_MARGIN_CYCLES`` samples of what is held and
        ``refs``; None where nothing is yet to simulate (fewer samples than the margin)."""
        joined = refs if self.held is None else _joined(self.held, refs)
        n_out = len(joined) - SERVO_MARGIN_CYCLES
        if n_out < 1:
            self.held = joined
            return None
        return self._simulate(joined, n_out, _tail(joined, n_out))

    def finish(self) -> SimResult | None:
        """Simulate the samples held at the end of the references (no look-ahead, as the
        whole run's last cycles); None if none are held."""
        if self.held is None or len(self.held) == 0:
            return None
        return self._simulate(self.held, len(self.held), None)

    def _simulate(self, refs: AxisReferences, n_out: int, held: AxisReferences | None) -> SimResult:
        sim = simulate(
            self.machine, refs, self.dt_s, progress=self.progress, settings=self.settings,
            carry=self.carry, n_out=n_out, cycle_offset=self.cycle,
        )  # fmt: skip
        self.carry, self.held = sim.carry, held
        self.cycle += n_out
        return sim


def _arrays(refs: AxisReferences) -> list[str]:
    """The names of the per-sample arrays of ``refs``."""
    return [
        f.name
        for f in dataclasses.fields(refs)
        if isinstance(getattr(refs, f.name), np.ndarray) and getattr(refs, f.name).ndim >= 1
    ]


def _tail(refs: AxisReferences, start: int) -> AxisReferences:
    """Samples ``start`` to the end of ``refs`` (a copy: not holding the window's arrays)."""
    cut: dict[str, Any] = {k: getattr(refs, k)[start:].copy() for k in _arrays(refs)}
    return dataclasses.replace(refs, **cut)


def _joined(a: AxisReferences, b: AxisReferences) -> AxisReferences:
    """The samples of ``a`` then ``b`` (the other fields ``b``'s)."""
    both: dict[str, Any] = {k: np.concatenate((getattr(a, k), getattr(b, k))) for k in _arrays(b)}
    return dataclasses.replace(b, **both)


def _same_bits(a: object, b: object) -> bool:
    """Whether ``a`` and ``b`` (arrays, numbers or None) are equal bit for bit."""
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and a == b


def _window_length(
    refs: AxisReferences, n_out: int | None, carry: ServoCarry | None, cycle_offset: int
) -> int:
    """The window's cycles (``n_out``, default all of ``refs``), checked with its offset."""
    n = len(refs) if n_out is None else n_out
    if len(refs) < 1:
        raise MachineSimError("refs: no samples; expected N >= 1 reference states")
    if not (isinstance(n, int | np.integer) and 1 <= n <= len(refs)):
        raise MachineSimError(
            f"n_out = {n_out!r}: expected a whole number of cycles from 1 to the "
            f"{len(refs)} reference samples given"
        )
    if not (isinstance(cycle_offset, int | np.integer) and cycle_offset >= 0):
        raise MachineSimError(f"cycle_offset = {cycle_offset!r}: expected a cycle index >= 0")
    if carry is not None and carry.cycle != cycle_offset:
        raise MachineSimError(
            f"cycle_offset = {cycle_offset!r}, but the carry is the state before cycle "
            f"{carry.cycle}: expected the window to start where the carry's ended"
        )
    return int(n)


def _global(error: CycleError, offset: int, dt_s: float) -> CycleError:
    """``error`` of a window's loop (cycles counted in the window) naming the global cycles;
    itself for the window at 0. ``kept`` still counts the window's samples in ``partial``."""
    if offset == 0:
        return error
    end = None if error.cycle_end is None else error.cycle_end + offset
    return type(error)(
        error.stage,
        error.cycle + offset,
        (error.cycle + offset) * dt_s,
        error.what,
        axis=error.axis,
        cycle_end=end,
        details=error.details,
        kept=error.kept,
        partial=error.partial,
    )


class _ServoLaw(NamedTuple):
    """The servo law (module docstring) with everything that depends only on the references
    precomputed over the path, in SI: ``u = base - kp q - kd qd + acc_ff M_axis(q) +
    qfrc_bias(q, qd)``, then clipped to ``[ctrl_lo, ctrl_hi]``."""

    q_ref: np.ndarray  # (N, 5) m, rad
    base: np.ndarray  # (N, 5) kp q_ref + kd qd_ref + the drive-loss feed-forward
    acc_ff: np.ndarray  # (N, 5) ff_acceleration qdd_ref
    gains: np.ndarray  # (5, 10): -kp q - kd qd = gains @ (q, qd)
    m_adr: np.ndarray  # (5, 5) addresses of M[axis k, axis j] in data.M, -1: not fed forward
    ctrl_lo: np.ndarray  # (5,) -force_max
    ctrl_hi: np.ndarray  # (5,) +force_max
    clip_here: bool  # False where MuJoCo's own ctrlrange already is +-force_max

    @classmethod
    def of(
        cls,
        machine: Machine,
        refs: AxisReferences,
        settings: ServoSettings = IDEAL,
        n_out: int | None = None,
        bristle: np.ndarray | None = None,
    ) -> _ServoLaw:
        """The law over the first ``n_out`` samples of ``refs`` (default all; the samples
        after are look-ahead: the held acceleration of the last one reads the next velocity),
        the nominal LuGre friction integrated from ``bristle`` (advanced in place) if given."""
        n_out = len(refs) if n_out is None else n_out
        model = machine.model
        si = machine.si_per_unit
        kp = machine.kp / si  # N/mm -> N/m, N s/mm -> N s/m; unchanged for rotary axes
        kd = machine.kd / si
        dofs = np.array(machine.dof_adr)
        # Diagonal of the sparse (CSR, lower-triangular) inertia matrix data.M: last entry of
        # each row.
        m_diag_adr = (model.M_rowadr + model.M_rownnz - 1)[dofs]
        lugre = machine.friction_model == "lugre"
        m_adr = inertia_addresses(model, dofs, coupled=lugre)
        # The drive limit is +-force_max. MuJoCo already clamps ctrl to ctrlrange when the
        # actuator is ctrl-limited; when that range is exactly +-force_max (as `load_machine`
        # reads it) the clamp is left to MuJoCo, otherwise it is done here (a replaced
        # force_max, a model without ctrl limits).
        actuators = np.array(machine.actuator_ids)
        force_max = np.asarray(machine.force_max, dtype=float)
        ctrl_lo, ctrl_hi = -force_max, force_max
        clip_here = not (
            bool(np.all(model.actuator_ctrllimited[actuators]))
            and np.array_equal(model.actuator_ctrlrange[actuators, 0], ctrl_lo)
            and np.array_equal(model.actuator_ctrlrange[actuators, 1], ctrl_hi)
        )
        q_ref = refs.q[:n_out] * si
        qd_ref = qd_law = qd_damped = refs.qd[:n_out] * si
        exact = lugre and exact_friction(settings)
        acc = (held_acceleration(refs)[:n_out] if lugre else refs.qdd[:n_out]) * si
        if exact:  # the plant's velocity state on the reference, exactly known
            h = float(model.opt.timestep)
            qd_stepped = stepped_velocity(refs, h) * si  # the look-ahead's too
            acc = held_acceleration(refs, qd_stepped / si)[:n_out] * si
            qd_law = qd_stepped[:n_out]
            # The implicit damping acts on each substep's end velocity: over the cycle's n
            # substeps their mean is the stepped velocity plus (n + 1) h / 2 of acceleration.
            qd_damped = qd_law + 0.5 * (round(refs.dt_s / h) + 1) * h * acc
        if lugre:
            losses = drive_losses_lugre(machine, qd_damped, refs.dt_s, exact, bristle)
        else:
            losses = drive_losses(model, dofs, qd_ref)
        if settings.friction_error != 0.0:  # the nominal model's losses
            losses = (1.0 + settings.friction_error) * losses
        ff_v, ff_a = settings.fractions(machine.ff_velocity, machine.ff_acceleration)
        base = kp * q_ref + kd * qd_law + ff_v * losses
        acc_ff = ff_a * acc
        if settings.inertia_error != 0.0:  # the nominal model's inertia
            acc_ff = (1.0 + settings.inertia_error) * acc_ff
        gains = np.hstack((np.diag(-kp), np.diag(-kd)))
        assert np.array_equal(np.diag(m_adr), m_diag_adr)
        return cls(q_ref, base, acc_ff, gains, m_adr, ctrl_lo, ctrl_hi, clip_here)


def inertia_addresses(model: mujoco.MjModel, dofs: np.ndarray, coupled: bool) -> np.ndarray:
    """(5, 5) addresses in MjData's sparse M (CSR, lower-triangular, by row) of the axes'
    joint-space inertia ``M[dof_k, dof_j]``; -1 where the entry is structurally zero, and
    off the diagonal unless ``coupled``. The inertia feed-forward is ``sum_j M_kj acc_j``:
    with ``coupled`` (under LuGre) the full axes' block, so that an axis carried by another
    (a nutating B under C, a head's A on Y: off-diagonal terms up to 4x the diagonal) gets
    the force the other's acceleration asks of it; otherwise its diagonal, as before."""
    n = len(dofs)
    out = np.full((n, n), -1, dtype=np.int64)
    for k in range(n):
        for j in range(n):
            if not coupled and j != k:
                continue
            row, col = max(dofs[k], dofs[j]), min(dofs[k], dofs[j])
            start = int(model.M_rowadr[row])
            cols = model.M_colind[start : start + int(model.M_rownnz[row])]
            hit = np.flatnonzero(cols == col)
            if hit.size:
                out[k, j] = start + int(hit[0])
    return out


def held_acceleration(refs: AxisReferences, qd: np.ndarray | None = None) -> np.ndarray:
    """The acceleration a command held over cycle i must give (N, 5): the mean over the cycle
    of the velocity ``qd`` (the reference's by default), ``(qd[i+1] - qd[i]) / dt``
    (``qdd_ref + jerk dt / 2`` on a jerk-limited reference), so that the zero-order hold does
    not lag the inertia feed-forward by half a cycle (M jerk dt / 2: 8 N on Z at 50 m/s³,
    1 µm over kp); the last cycle's is its ``qdd_ref``. With ``qd`` the plant's stepped
    velocity (`stepped_velocity`) it is the acceleration that keeps the plant's integrator on
    the reference: ``qdd_ref + jerk (dt - h) / 2`` (without it, 4 N on Z at 50 m/s³)."""
    velocity = np.asarray(refs.qd if qd is None else qd, dtype=float)
    qdd = np.array(refs.qdd, dtype=float)
    qdd[:-1] = np.diff(velocity, axis=0) / refs.dt_s
    return qdd


def stepped_velocity(refs: AxisReferences, h_s: float) -> np.ndarray:
    """The velocity state MuJoCo's semi-implicit Euler holds on the reference (N, 5), at the
    physics step ``h_s``: it advances the position with the step's end velocity, so a plant
    on the reference samples carries ``(q(t) - q(t - h)) / h = qd_ref - qdd_ref h / 2`` as its
    velocity. The ideal law's derivative term compares the plant with this, not with
    ``qd_ref``: otherwise it pushes against the integrator's bias, an error of
    ``(kd / kp) qdd h / 2`` (2.5 um per m/s² at 25 Hz, zeta 0.8, h = 0.5 ms)."""
    return np.asarray(refs.qd, dtype=float) - 0.5 * h_s * np.asarray(refs.qdd, dtype=float)


def exact_friction(settings: ServoSettings) -> bool:
    """Whether the law feeds the plant's own LuGre friction forward each physics substep
    (`machine_sim.control.lugre.friction_substep`): the PD law on an exactly sensed state
    knows the plant's bristles as well as its position. A law on a quantised, filtered or
    late state, and the cascade, feed the nominal friction along the reference instead."""
    return not settings.cascade and settings.exact_sensing


class _ServoLoop:
    """One simulation: the MuJoCo data, the servo law, the per-cycle records and their checks.

    `run` steps the cycles; `result` turns the first ``m`` records into a `SimResult`.

    ``window`` is (its cycles n, the global index of its first, the carry to continue from or
    None): the loop simulates the first n samples of ``refs``."""

    def __init__(
        self,
        machine: Machine,
        refs: AxisReferences,
        substeps: int,
        dt_s: float,
        settings: ServoSettings = IDEAL,
        window: tuple[int, int, ServoCarry | None] | None = None,
    ) -> None:
        n, self.offset, carry = (len(refs), 0, None) if window is None else window
        self.n, self.fresh = n, carry is None
        lugre = machine.friction_model == "lugre"
        if carry is None:
            model = cascade_model(machine, settings) if settings.cascade else machine.model
            model = plant_model(machine, model)
        else:
            model = carry.model
        self.model = model
        self.machine, self.refs, self.substeps, self.dt_s = machine, refs, substeps, dt_s
        self.settings = settings
        # The nominal friction's bristle along the reference, where the law integrates one.
        self.law_bristle = (
            None
            if not lugre or exact_friction(settings)
            else _carried_bristle(machine, refs, None if carry is None else carry.law_bristle)
        )
        self.law = _ServoLaw.of(machine, refs, settings, n, self.law_bristle)
        carried_cascade = None if carry is None else carry.cascade
        self.cascade = (
            Cascade(machine, model, refs, settings, substeps, n, carried_cascade)
            if settings.cascade
            else None
        )
        self.sensor = (
            None
            if (settings.exact_sensing and settings.gravity_feed_forward and not settings.disturbed)
            or settings.cascade  # senses on its own
            else Sensor(settings, machine.si_per_unit, dt_s)
        )
        _check_carry(carry, self)
        self.fe_limit_si = np.asarray(settings.following_error_limit) * machine.si_per_unit
        # The cascade lags by (1 - ff_v) qd_ref / Kv without full velocity feed-forward: a lag,
        # not a divergence; the bound grows by twice it (s, per axis).
        self.lag_s = (
            2.0 * np.clip(1.0 - self.cascade.ff_v, 0.0, None) / self.cascade.kv
            if self.cascade is not None
            else np.zeros(_N_AXES)
        )
        self.data = mujoco.MjData(model) if carry is None else carry.restored()
        if carry is None and self.offset:  # the clock of a run started at a later cycle
            self.data.time = self.offset * dt_s
        self.friction = self._friction(machine, settings, refs) if lugre else None
        if carry is not None:
            _restore(carry, self.friction, self.sensor)
        self.index = (
            _index(machine.qpos_adr),
            _index(machine.dof_adr),
            _index(machine.actuator_ids),
        )
        self.state = np.empty((n, 2 * _N_AXES))  # q, qd in SI, at the start of each cycle
        self.qdd_si = np.empty((n, _N_AXES))
        self.u_raw = np.empty((n, _N_AXES))  # servo law before clipping
        self.qd_sensed = np.full((n, _N_AXES), np.nan)  # SI; nan: exact (the state's)
        self.site_pos = np.empty((n, model.nsite, 3))
        self.site_mat = np.empty((n, model.nsite, 9))
        # MuJoCo resets the data (time back to 0) when the state blows up; before cycle i the
        # clock must read i * dt_s, so anything below (i - 1/2) dt_s means a reset.
        self.clock_floor = ((np.arange(self.offset, self.offset + n) - 0.5) * dt_s).tolist()
        self.kernel_args: tuple | None = None
        self.cascade_args: tuple | None = None
        si = np.ascontiguousarray(machine.si_per_unit, dtype=float)
        self.mark = np.zeros(2, dtype=np.int64)
        self.check_args = (
            self.law.q_ref,
            np.ascontiguousarray(refs.qd, dtype=float),
            self.state,
            self.u_raw,
            si,
            _DIVERGED_ERROR * si,
            np.ascontiguousarray(self.lag_s, dtype=float),
            np.ascontiguousarray(self.fe_limit_si, dtype=float),
        )
        self.warnings = self.data.warning.number  # MuJoCo's warning counters (a view)
        self.checks: tuple = ()
        # The loops' blocks as compiled calls, MuJoCo's steps in C (`mujoco_c`), if at hand.
        steps, clock = mujoco_c.stepping(), mujoco_c.clock_view(self.data)
        self.compiled = (
            (steps, (model._address, self.data._address), clock, np.asarray(self.clock_floor))
            if steps is not None and clock is not None and _COMPILED_LOOP
            else None
        )

    def _friction(
        self, machine: Machine, settings: ServoSettings, refs: AxisReferences
    ) -> Friction:
        """The run's LuGre friction (`machine_sim.control.lugre`): the exact feed-forward at
        ``ff_v (1 + friction_error)`` where the law knows the plant's state
        (`exact_friction`), none otherwise (the reference's nominal friction is in the law's
        base); the cascade resets ``qfrc_applied`` in its own substep."""
        law = self.law
        ff_v, _ = settings.fractions(machine.ff_velocity, machine.ff_acceleration)
        feed = (
            ff_v * (1.0 + settings.friction_error)
            if exact_friction(settings)
            else np.zeros(_N_AXES)
        )
        assert machine.friction is not None
        return Friction(
            machine.friction,
            self.model.nv,
            float(self.model.opt.timestep),
            refs.qd[0] * machine.si_per_unit,
            np.broadcast_to(feed, (_N_AXES,)),
            (law.ctrl_lo, law.ctrl_hi, law.clip_here),
            reset=not settings.cascade,
        )

    def run(self, n_run: int, progress: Callable[[int, int], object] | None) -> None:
        """Start on the reference state (the ideal law under LuGre: its velocity as the
        plant's integrator holds it, `stepped_velocity`), then step cycles 0 to ``n_run`` − 1
        in blocks, checking each block for divergence. A carried window continues from the
        carried state, in blocks on the whole run's grid."""
        n = self.n
        if n_run > 0 and self.fresh:
            qpos_i, qvel_i, _ = self.index
            self.data.qpos[qpos_i] = self.law.q_ref[0]
            qd0 = self.refs.qd[0]
            if self.machine.friction_model == "lugre" and exact_friction(self.settings):
                qd0 = qd0 - 0.5 * self.model.opt.timestep * self.refs.qdd[0]
            self.data.qvel[qvel_i] = qd0 * self.machine.si_per_unit
        block = _CHECK_EVERY + 1
        # The compiled loops check each block where it ends (`servo_kernel.block_done`);
        # mark: the first cycle of the block being stepped, and whether it failed.
        self.checks = (
            (self.offset, block, n_run), self.mark, self.check_args, self.warnings,
            _WARNING_INDEX,
        )  # fmt: skip
        start = 0
        while start < n_run:
            # In C, up to the next progress report, checking the blocks inside; from Python,
            # a block at a time, checked here.
            compiled = self._in_c(start) and not self.settings.disturbed
            stop = (
                min((start // _REPORT_EVERY + 1) * _REPORT_EVERY, n_run)
                if compiled
                else min(start + block - (start + self.offset) % block, n_run)
            )
            if self.cascade is not None:
                self._cascade_cycles(start, stop, progress)
            elif self.sensor is None:
                self._cycles(start, stop, progress)
            else:
                self._sensed_cycles(start, stop, progress)
            if not compiled:
                self._check_block(int(self.mark[0]), stop)
                self.mark[0] = stop
            if progress is not None and stop % _REPORT_EVERY == 0:
                progress(stop, n)
            start = stop

    def _cycles(self, start: int, stop: int, progress: Callable[[int, int], object] | None) -> None:
        """Step cycles ``start`` to ``stop`` − 1: the per-cycle kernel.

        This is the hot path (one servo-law evaluation and ``substeps`` MuJoCo steps a cycle).
        The records, the law and the drives' commands of a cycle are one compiled call
        (`servo_kernel.ideal_cycle`), reading and writing MjData's arrays at the axes'
        addresses: ten numpy calls on five-element arrays cost more than the physics. Where
        MuJoCo's C library is at hand (`mujoco_c`), every block after the first is one compiled
        call (`servo_kernel.ideal_block`) that calls MuJoCo's steps in C while MuJoCo's memory
        use leaves room (`_in_c`); otherwise the cycles step from Python, with the same
        results. Progress at the block's last cycle is reported by `run`, after the block's
        check."""
        if self.friction is not None:
            self._friction_cycles(start, stop, progress, sensed=False)
            return
        mj, index, law, out, qacc_out = self._kernel_args()
        if self._in_c(start):
            assert self.compiled is not None
            steps, addresses, clock, floor_s = self.compiled

            def block(i: int, chunk: int) -> int:
                cycles = (i, chunk, self.substeps - 1)
                return int(
                    ideal_block(
                        steps,
                        addresses,
                        clock,
                        cycles,
                        mj,
                        index,
                        law,
                        out,
                        qacc_out,
                        floor_s,
                        self.checks,
                    )
                )

            self._chunks(start, stop, progress, block)
            return
        model, data, n = self.model, self.data, self.n
        qacc, qdd_si = qacc_out
        clock_floor, qvel_i = self.clock_floor, self.index[1]
        step1, step2, step = mujoco.mj_step1, mujoco.mj_step2, mujoco.mj_step
        rest = self.substeps - 1
        for i in range(start, stop):
            if data.time < clock_floor[i]:
                raise self._unstable(i - 1)
            step1(model, data)  # kinematics, inertia and bias at the state of t_i
            ideal_cycle(i, mj, index, law, out)  # the servo law (module docstring)
            step2(model, data)
            qdd_si[i] = qacc[qvel_i]
            if rest:
                step(model, data, rest)
            if progress is not None and (i + 1) % _REPORT_EVERY == 0 and i + 1 < stop:
                progress(i + 1, n)

    def _in_c(self, start: int) -> bool:
        """Whether the block from cycle ``start`` steps in C: MuJoCo's library is at hand, the
        first block has stepped from Python (the cascade's state starts there, and MuJoCo's
        memory use is seen), and that use leaves room (`_C_STEPPING_MEMORY_SHARE`)."""
        if self.compiled is None or (start == 0 and self.fresh):
            return False
        data = self.data
        used = int(data.maxuse_stack) + int(data.maxuse_arena)
        return used <= _C_STEPPING_MEMORY_SHARE * int(data.narena)

    def _kernel_args(self) -> tuple:
        """The ideal kernels' arrays (`servo_kernel`): MjData's arrays (views valid for its
        lifetime), the axes' addresses as integers, the law, the records."""
        if self.kernel_args is None:
            data, m = self.data, self.machine
            _, base, acc_ff, gains, m_adr, ctrl_lo, ctrl_hi, clip_here = self.law
            mj = (
                data.qpos,
                data.qvel,
                data.qfrc_bias,
                data.M,
                data.ctrl,
                data.site_xpos,
                data.site_xmat,
            )
            index = _int_addresses(m, m_adr)
            law = (gains, base, acc_ff, ctrl_lo, ctrl_hi, bool(clip_here))
            out = (self.state, self.u_raw, self.site_pos, self.site_mat)
            self.kernel_args = (mj, index, law, out, (data.qacc, self.qdd_si))
        return self.kernel_args

    def _sensed_cycles(
        self, start: int, stop: int, progress: Callable[[int, int], object] | None
    ) -> None:
        """`_cycles` with the controller of `ServoSettings`: the law acts on the sensed state
        (quantised, estimated, delayed) and compensates gravity only if told to; one compiled
        call a cycle (`servo_kernel.sensed_cycle`), and without a disturbance a compiled block
        (`servo_kernel.sensed_block`, MuJoCo's steps in C) where `_in_c` allows."""
        if self.friction is not None:
            self._friction_cycles(start, stop, progress, sensed=True)
            return
        model, data, n = self.model, self.data, self.n
        sensor = self.sensor
        assert sensor is not None
        mj, index, _, out, qacc_out = self._kernel_args()
        _, base, acc_ff, gains, _, ctrl_lo, ctrl_hi, _ = self.law
        law = (gains, base, acc_ff, ctrl_lo, ctrl_hi, bool(self.settings.gravity_feed_forward))
        state, u_raw, site_pos, site_mat = out
        records = (state, u_raw, site_pos, site_mat, self.qd_sensed, sensor.scratch)
        disturbance = self._disturbance()
        if disturbance is None and self._in_c(start):
            assert self.compiled is not None
            steps, addresses, clock, floor_s = self.compiled
            args = (mj, index, law, sensor.state, records)

            def block(i: int, chunk: int) -> int:
                cycles = (i, chunk, self.substeps - 1)
                return int(
                    sensed_block(
                        steps, addresses, clock, cycles, args, qacc_out, floor_s, self.checks
                    )
                )

            self._chunks(start, stop, progress, block)
            return
        qacc, qdd_si = qacc_out
        qvel_i, rest = self.index[1], self.substeps - 1
        for i in range(start, stop):
            if data.time < self.clock_floor[i]:
                raise self._unstable(i - 1)
            mujoco.mj_step1(model, data)
            if disturbance is not None:
                disturbance(i)
            sensed_cycle(i, mj, index, law, sensor.state, records)
            mujoco.mj_step2(model, data)
            qdd_si[i] = qacc[qvel_i]
            if rest:
                mujoco.mj_step(model, data, rest)
            if progress is not None and (i + 1) % _REPORT_EVERY == 0 and i + 1 < stop:
                progress(i + 1, n)

    def _friction_cycles(
        self,
        start: int,
        stop: int,
        progress: Callable[[int, int], object] | None,
        *,
        sensed: bool,
    ) -> None:
        """`_cycles` (or `_sensed_cycles`) under LuGre friction: the law once a cycle, then
        every physics substep the friction force and, where the law knows it, its exact
        feed-forward (`servo_kernel.friction_rest`). Compiled blocks (MuJoCo's steps in C)
        where `_in_c` allows and no disturbance acts; otherwise from Python, with the same
        kernels."""
        friction = self.friction
        assert friction is not None
        data = self.data
        mj, index, law, out, qacc_out = self._kernel_args()
        qacc, qdd_si = qacc_out
        fmj = (data.qvel, data.qfrc_applied, data.ctrl, qacc)
        findex = (index[1], index[2])
        records = (self.u_raw, qdd_si)
        bundle = (fmj, friction.args, findex, records)
        disturbance = self._disturbance() if sensed else None
        sensor_state: tuple = ()
        if sensed:
            sensor = self.sensor
            assert sensor is not None
            sensor_state = sensor.state
            _, base, acc_ff, gains, _, ctrl_lo, ctrl_hi, _ = self.law
            flag = bool(self.settings.gravity_feed_forward)
            law = (gains, base, acc_ff, ctrl_lo, ctrl_hi, flag)
            state, u_raw, site_pos, site_mat = out
            sensed_out = (state, u_raw, site_pos, site_mat, self.qd_sensed, sensor.scratch)
        if disturbance is None and self._in_c(start):
            assert self.compiled is not None
            steps, addresses, clock, floor_s = self.compiled

            def block(i: int, chunk: int) -> int:
                cycles = (i, chunk, self.substeps)
                if sensed:
                    args = (mj, index, law, sensor_state, sensed_out)
                    return int(
                        sensed_friction_block(
                            steps, addresses, clock, cycles, args, bundle, floor_s, self.checks
                        )
                    )
                return int(
                    ideal_friction_block(
                        steps,
                        addresses,
                        clock,
                        cycles,
                        (mj, index, law, out),
                        bundle,
                        floor_s,
                        self.checks,
                    )
                )

            self._chunks(start, stop, progress, block)
            return

        def law_cycle(i: int) -> None:
            if sensed:
                sensed_cycle(i, mj, index, law, sensor_state, sensed_out)
            else:
                ideal_cycle(i, mj, index, law, out)

        self._friction_python(start, stop, progress, law_cycle, disturbance, findex)

    def _friction_python(
        self,
        start: int,
        stop: int,
        progress: Callable[[int, int], object] | None,
        law_cycle: Callable[[int], None],
        disturbance: Callable[[int], None] | None,
        findex: tuple[np.ndarray, np.ndarray],
    ) -> None:
        """`_friction_cycles` from Python: per cycle ``mj_step1``, the disturbance (held by
        the friction's substeps), the law (``law_cycle``), then the substeps as
        `servo_kernel.friction_rest` steps them."""
        friction = self.friction
        assert friction is not None
        model, data, n = self.model, self.data, self.n
        qacc, qdd_si = data.qacc, self.qdd_si
        fr, u, feed, force = friction.args, friction.u, friction.feed, friction.force
        qvel_i = self.index[1]
        for i in range(start, stop):
            if data.time < self.clock_floor[i]:
                raise self._unstable(i - 1)
            mujoco.mj_step1(model, data)
            if disturbance is not None:
                disturbance(i)
                np.copyto(friction.held, data.qfrc_applied)
            law_cycle(i)
            u[:] = self.u_raw[i]
            for sub in range(self.substeps):
                if sub:
                    mujoco.mj_step1(model, data)
                friction_substep(fr, data.qvel, data.qfrc_applied, data.ctrl, findex)
                if sub == 0:
                    self.u_raw[i] = u + feed * force
                mujoco.mj_step2(model, data)
                if sub == 0:
                    qdd_si[i] = qacc[qvel_i]
            if progress is not None and (i + 1) % _REPORT_EVERY == 0 and i + 1 < stop:
                progress(i + 1, n)

    def _cascade_cycles(
        self, start: int, stop: int, progress: Callable[[int, int], object] | None
    ) -> None:
        """`_cycles` with the cascade controller (`machine_sim.control.cascade`): the position
        loop here on the sensed position, the velocity and current loops in its substeps.
        Without a disturbance, the blocks after the first are compiled (`_cascade_blocks`)
        where `_in_c` allows; otherwise they step from Python."""
        cascade = self.cascade
        assert cascade is not None
        disturbance = self._disturbance()
        if disturbance is None and self._in_c(start):
            self._cascade_blocks(start, stop, progress)
            return
        self._cascade_cycles_python(start, stop, cascade, disturbance, progress)

    def _cascade_blocks(
        self, start: int, stop: int, progress: Callable[[int, int], object] | None
    ) -> None:
        """`_cascade_cycles` without a disturbance, as one compiled call a chunk
        (`cascade_kernel.cascade_block`, MuJoCo's steps in C): the same records bit for bit."""
        cascade, data = self.cascade, self.data
        assert cascade is not None and self.compiled is not None
        steps, addresses, clock, floor_s = self.compiled
        if self.cascade_args is None:  # the same arrays for every block
            mj = (
                data.qpos, data.qvel, data.qfrc_bias, data.M, data.ctrl, data.site_xpos,
                data.site_xmat, data.qacc, data.qfrc_applied,
            )  # fmt: skip
            law = (
                cascade.p, cascade.s, cascade.ring, cascade.held, cascade.q_ref, cascade.v_ff,
                cascade.u_losses, cascade.acc_ff, cascade.h, cascade.any_compliant,
            )  # fmt: skip
            records = (
                self.state, self.u_raw, self.qdd_si, self.qd_sensed, self.site_pos,
                self.site_mat,
            )  # fmt: skip
            index = _int_addresses(self.machine, cascade.m_diag_adr)
            on = self.friction is not None
            plant = (
                self.friction
                if self.friction is not None
                else idle_friction(_N_AXES, self.model.nv)
            )
            fr = plant.args
            self.cascade_args = (mj, index, law, records, (on, fr, (index[1], index[2])))
        mj, index, law, records, friction = self.cascade_args

        def block(i: int, chunk: int) -> int:
            assert cascade is not None
            cycles = (i, chunk, self.substeps, cascade.count)
            reached, cascade.count = cascade_block(
                steps,
                addresses,
                clock,
                cycles,
                mj,
                index,
                law,
                records,
                floor_s,
                friction,
                self.checks,
            )
            return int(reached)

        self._chunks(start, stop, progress, block)

    def _chunks(
        self,
        start: int,
        stop: int,
        progress: Callable[[int, int], object] | None,
        block: Callable[[int, int], int],
    ) -> None:
        """Cycles ``start`` to ``stop`` − 1 as compiled calls ``block(i, chunk)`` that end
        where progress is due; each returns the cycle it reached, short of ``chunk`` where
        MuJoCo reset the data (the cycle before it is named) or where a block failed its
        check (`_check_block` names the failure)."""
        i = start
        mark = self.mark
        while i < stop:
            chunk = min(stop, (i // _REPORT_EVERY + 1) * _REPORT_EVERY)
            reached = block(i, chunk)
            if mark[1]:  # a block failed its compiled check: the same check in numpy
                mark[1] = 0
                self._check_block(int(mark[0]), reached)
                mark[0] = i = reached
                continue
            if reached < chunk:
                raise self._unstable(reached - 1)
            i = chunk
            if progress is not None and i % _REPORT_EVERY == 0 and i < stop:
                progress(i, self.n)

    def _cascade_cycles_python(
        self,
        start: int,
        stop: int,
        cascade: Cascade,
        disturbance: Callable[[int], None] | None,
        progress: Callable[[int, int], object] | None = None,
    ) -> None:
        """`_cascade_cycles` stepped from Python: under a disturbance, in the first block, or
        where `_in_c` says no."""
        model, data, n = self.model, self.data, self.n
        qpos_i, qvel_i, _ = self.index
        step1 = mujoco.mj_step1
        state, site_pos, site_mat = self.state, self.site_pos, self.site_mat
        u_raw, qdd_si, qd_sensed = self.u_raw, self.qdd_si, self.qd_sensed
        for i in range(start, stop):
            if data.time < self.clock_floor[i]:
                raise self._unstable(i - 1)
            step1(model, data)
            if disturbance is not None:
                disturbance(i)
            row = state[i]
            row[:_N_AXES] = data.qpos[qpos_i]
            row[_N_AXES:] = data.qvel[qvel_i]
            site_pos[i] = data.site_xpos
            site_mat[i] = data.site_xmat
            if i == 0 and self.fresh:
                cascade.start(data)
            fr = None if self.friction is None else self.friction.args
            u_raw[i], qdd_si[i] = cascade.cycle(i, data, disturbance is not None, fr)
            qd_sensed[i] = cascade.sensed_velocity
            if progress is not None and (i + 1) % _REPORT_EVERY == 0 and i + 1 < stop:
                progress(i + 1, n)

    def _disturbance(self) -> Callable[[int], None] | None:
        """The per-cycle update of the force at the tool tip (`ServoSettings`), or None. It
        writes ``qfrc_applied`` after ``mj_step1`` (the tip's position is then current) and
        the force is held over the cycle's substeps, as the drive command is."""
        settings = self.settings
        if not settings.disturbed:
            return None
        model, data = self.model, self.data
        tool = int(model.site_bodyid[self.machine.tool_site_id])
        work = int(model.site_bodyid[self.machine.workpiece_site_id])
        force0 = np.asarray(settings.disturbance_n, dtype=float)
        omega = 2.0 * np.pi * settings.disturbance_hz
        zero = np.zeros(3)

        def apply(i: int) -> None:
            cycle = self.offset + i  # the run's cycle: its time
            force = force0 * (np.cos(omega * cycle * self.dt_s) if omega > 0.0 else 1.0)
            point = data.site_xpos[self.machine.tool_site_id].copy()
            data.qfrc_applied[:] = 0.0
            mujoco.mj_applyFT(model, data, force, zero, point, tool, data.qfrc_applied)
            mujoco.mj_applyFT(model, data, -force, zero, point, work, data.qfrc_applied)

        return apply

    def _check_block(self, start: int, stop: int) -> None:
        """Raise for the first cycle in ``[start, stop)`` that diverged or produced a NaN.

        A MuJoCo instability warning without a recorded symptom (a reset inside ``mj_step1``
        puts the model back to its reference pose) is reported for the block as a whole.
        """
        warned = bool(self.warnings[_WARNING_INDEX].any())
        if not warned and block_clear((start, stop), *self.check_args):
            return  # the common case, found in one compiled pass (the same tests as below)
        si = self.machine.si_per_unit
        error = self.law.q_ref[start:stop] - self.state[start:stop, :_N_AXES]
        u_raw = self.u_raw[start:stop]
        # NaN compares False, so one test catches a NaN state, a NaN command and a diverged error.
        bound = _DIVERGED_ERROR * si + self.lag_s * np.abs(self.refs.qd[start:stop] * si)
        bad = ~(np.abs(error) <= bound) | ~np.isfinite(u_raw)
        if warned:
            # The first symptom (a reset shows as a jump back to the model's reference pose) if
            # recorded, else the whole block.
            if bad.any():
                raise self._unstable(start + int(np.argwhere(bad)[0, 0]))
            raise self._unstable(start, stop - 1)
        if not bad.any():
            self._check_alarm(start, error)
            return
        row, axis = (int(k) for k in np.argwhere(bad)[0])
        cycle = start + row
        unit = axis_unit(self.machine, axis)
        q = float(self.state[cycle, axis] / si[axis])
        command = float(u_raw[row, axis])
        if not np.isfinite(command):
            what = f"the drive command is {command!r} (q = {q!r} {unit})"
        else:
            what = (
                f"the tracking error {float(error[row, axis] / si[axis]):.9g} {unit} exceeds the "
                f"divergence bound {float(_DIVERGED_ERROR[axis])} {unit} (q = {q:.9g} {unit})"
            )
        raise CycleError(
            _STAGE,
            cycle,
            cycle * self.dt_s,
            f"{what}; the simulation diverged",
            axis=self.machine.axis_names[axis],
            kept=cycle,
            partial=self.result(cycle),
        )

    def _check_alarm(self, start: int, error: np.ndarray) -> None:
        """The following-error alarm: the first cycle of the block where |reference - position|
        of an axis exceeds its limit stops the run, as a controller's alarm does."""
        over = np.abs(error) > self.fe_limit_si
        if not over.any():
            return
        row, axis = (int(k) for k in np.argwhere(over)[0])
        cycle = start + row
        si, unit = self.machine.si_per_unit[axis], axis_unit(self.machine, axis)
        raise FollowingErrorAlarm(
            _STAGE,
            cycle,
            cycle * self.dt_s,
            f"following error alarm: {float(error[row, axis] / si):+.6g} {unit} exceeds the "
            f"limit {float(self.fe_limit_si[axis] / si):.6g} {unit} ([servo] following error "
            "limit)",
            axis=self.machine.axis_names[axis],
            kept=cycle,
            partial=self.result(cycle),
        )

    def _unstable(self, cycle: int, last_cycle: int | None = None) -> CycleError:
        """The error for a MuJoCo reset (bad qpos / qvel / qacc / ctrl) in ``cycle`` (to last)."""
        warning = self.data.warning
        found = [w for w in _INSTABILITY_WARNINGS if warning[w].number]
        names = ", ".join(mujoco.mjtWarning(w).name for w in found) or "a reset of the data"
        dof = int(warning[found[0]].lastinfo) if found else -1
        dof_adr = self.machine.dof_adr
        axis = self.machine.axis_names[dof_adr.index(dof)] if dof in dof_adr else f"(dof {dof})"
        return CycleError(
            _STAGE,
            cycle,
            cycle * self.dt_s,
            f"MuJoCo reported {names} (a value that is not finite or too large: MuJoCo resets "
            "the state or zeroes the command); the simulation is unstable",
            axis=axis,
            cycle_end=last_cycle,
            kept=max(cycle, 0),
            partial=self.result(cycle),
        )

    def carry(self) -> ServoCarry:
        """The state after the last cycle stepped, for the next window (`ServoCarry`)."""
        friction, sensor, cascade = self.friction, self.sensor, self.cascade
        mj_state, mj_memory = ServoCarry.state_of(self.data, self.model)
        return ServoCarry(
            cycle=self.offset + self.n,
            mj_state=mj_state,
            mj_memory=mj_memory,
            model=self.model,
            law_bristle=None if self.law_bristle is None else self.law_bristle.copy(),
            plant_friction=(
                None if friction is None else (friction.z.copy(), friction.held.copy())
            ),
            sensor=(None if sensor is None else sensor.memory()),
            cascade=None if cascade is None else cascade.state(),
        )

    def result(self, m: int, carry: bool = False) -> SimResult:
        """The first ``m`` samples as a `SimResult`: SI to mm / rad, tool pose to the workpiece;
        with ``carry``, all the window's, with the state after them (`carry`)."""
        m = max(m, 0)
        machine, law = self.machine, self.law
        si = machine.si_per_unit
        tool, work = machine.tool_site_id, machine.workpiece_site_id
        tip_pos, work_pos = self.site_pos[:m, tool], self.site_pos[:m, work]
        tip_mat = self.site_mat[:m, tool].reshape(m, 3, 3)
        work_mat = self.site_mat[:m, work].reshape(m, 3, 3)
        # tip_W = R_W^T (p_tip - p_W); the tool axis is the z column of the tool site's frame.
        tool_tip_mm = np.einsum("nji,nj->ni", work_mat, tip_pos - work_pos) * MM_PER_M
        tool_axis = np.einsum("nji,nj->ni", work_mat, tip_mat[:, :, 2])
        u = self.u_raw[:m]
        return SimResult(
            t_s=self.refs.t_s[:m],
            q=self.state[:m, :_N_AXES] / si,
            qd=self.state[:m, _N_AXES:] / si,
            qdd=self.qdd_si[:m] / si,
            torque=np.clip(u, law.ctrl_lo, law.ctrl_hi),
            tool_tip_mm=tool_tip_mm,
            tool_axis=tool_axis,
            saturated=(u < law.ctrl_lo) | (u > law.ctrl_hi),
            dt_s=float(self.dt_s),
            axis_names=self.machine.axis_names,
            qd_sensed=np.where(
                np.isnan(self.qd_sensed[:m]), self.state[:m, _N_AXES:], self.qd_sensed[:m]
            )
            / si,
            carry=self.carry() if carry else None,
        )


def _carried_bristle(
    machine: Machine, refs: AxisReferences, carried: np.ndarray | None
) -> np.ndarray:
    """The law's nominal LuGre bristle to integrate from (`lugre.reference_friction`): a copy
    of the carried one, or at the run's start the steady bristle of the first reference
    velocity, as the whole run's integration starts."""
    if carried is not None:
        return np.array(carried, dtype=float)
    assert machine.friction is not None
    return np.ascontiguousarray(
        initial_bristle(machine.friction, refs.qd[0] * machine.si_per_unit), dtype=float
    )


def _check_carry(carry: ServoCarry | None, loop: _ServoLoop) -> None:
    """Refuse a carry from a simulation of another kind (structure, sensing, friction)."""
    if carry is None:
        return
    found = (carry.cascade, carry.sensor, carry.plant_friction)
    wanted = (loop.cascade, loop.sensor, loop.machine.friction_model == "lugre" or None)
    if [x is None for x in found] != [x is None for x in wanted]:
        found_kinds = tuple(x is not None for x in found)
        raise MachineSimError(
            "carry: the state of another kind of servo simulation (cascade, sensed law, LuGre "
            f"friction: {found_kinds}); expected one of these settings and machine"
        )
    if carry.model.nv != loop.machine.model.nv:
        raise MachineSimError(
            f"carry: the state of a model with {carry.model.nv} degrees of freedom; expected "
            f"this machine's {loop.machine.model.nv}"
        )


def _restore(carry: ServoCarry, friction: Friction | None, sensor: Sensor | None) -> None:
    """Put the carried plant friction and sensor states into this window's arrays (in place:
    the kernels hold views of them)."""
    if friction is not None and carry.plant_friction is not None:
        z, held = carry.plant_friction
        friction.z[:] = z
        friction.held[:] = held
    if sensor is not None and carry.sensor is not None:
        sensor.restore(carry.sensor)
