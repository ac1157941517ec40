"""The cascade servo: position P at the servo rate, velocity PI in the physics substeps, the
current loop as a first-order lag, and optionally a two-mass drive with backlash.

This is the structure of a machine-tool drive (e.g. Ellis, *Control System Design Guide*, 4th
ed., ch. 17; the "Kv factor" of CNC position loops). Per axis, in SI (m or rad, N or N m):

Position loop, once per servo cycle ``i`` (period ``dt``), on the sensed position ``p``
(quantised and ``delay_cycles`` late, `machine_sim.control.sensing`)::

    v_cmd = Kv (q_ref - p) + ff_v qd_ref

Feed-forward torque, once per cycle, from the nominal model (inertia ``(1 + inertia_error)``
times the true one, losses ``(1 + friction_error)`` times the true ones; ``f_friction`` is the
joint's friction law as MuJoCo simulates it, `machine_sim.control.friction`)::

    u_ff = ff_a (1 + inertia_error) J(q) qdd_ref
         + ff_f (1 + friction_error) (damping qd_ref + f_friction(qd_ref))
         + qfrc_bias(q, qd)                         (only with gravity_feed_forward)

Velocity loop, every physics substep ``h`` (the model's timestep), on the estimated velocity
``w`` (exact, or the backward difference of the quantised position through a first-order
low-pass; of the motor where the drive is two-mass)::

    e = v_cmd - w
    u_cmd = kvp e + I + u_ff,       I += ki e h   (not while u_cmd saturates the same way)
    kvp = J0 (1 + inertia_error) 2 pi f_v,   ki = kvp 2 pi f_i

with ``J0`` the axis's inertia at the start pose (a drive's gains are fixed). The current
loop lags the clipped command by its bandwidth ``f_c``::

    u += (clip(u_cmd, -force_max, force_max) - u) (1 - exp(-2 pi f_c h))

Two-mass drive (``resonance_hz`` > 0 or backlash on an axis): the joint's armature (the
reflected inertia of motor and screw, ``J_m``) is taken off the MuJoCo joint and becomes a
motor state integrated here, driven by ``u`` and coupled to the axis body by a spring-damper
across a backlash gap ``b``::

    d = theta_m - q;   s = sign(d) max(|d| - b/2, 0)
    f = k s + c (omega_m - qd) [|d| > b/2]        on the axis body (qfrc_applied)
    J_m omega_m' = u - f                           (semi-implicit Euler at h)
    k = w_r^2 / (1/J_m + 1/J_L),   c = 2 zeta w_r J_m J_L / (J_m + J_L),   w_r = 2 pi f_r

``J_L`` the axis body's inertia at the start pose. The velocity loop then senses the motor,
the position loop the axis (a linear scale or an angle encoder on the axis: a full closed
loop). A rigid drive applies ``u`` through the model's actuator.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import mujoco
import numpy as np

from machine_sim.control import cascade_kernel as kernel
from machine_sim.control.friction import drive_losses
from machine_sim.control.jerk_limit import AxisReferences
from machine_sim.control.lugre import drive_losses_lugre, friction_substep, initial_bristle
from machine_sim.control.sensing import ServoSettings
from machine_sim.errors import MachineSimError
from machine_sim.machine.model import Machine

__all__ = ["Cascade", "CascadeState", "cascade_model", "check_rates"]

_N_AXES = 5
# The velocity loop and the two-mass drive are sampled at the model's timestep h; a loop
# crossover or a resonance above a tenth of that rate is not resolved by the discretisation
# (2 kHz at h = 0.5 ms: 200 Hz allowed).
_RATE_SHARE = 0.1
# The transmission's stiffness when only backlash is set: a stiff screw (Hz).
_STIFF_HZ = 150.0


def cascade_model(machine: Machine, settings: ServoSettings) -> mujoco.MjModel:
    """The model the cascade simulates: the machine's, with the armature of every two-mass
    axis taken off its joint (it becomes the motor state of `Cascade`)."""
    if not settings.compliant.any():
        return machine.model
    model = copy.deepcopy(machine.model)
    for k in np.flatnonzero(settings.compliant):
        model.dof_armature[machine.dof_adr[k]] = 0.0
    return model


def _axis_inertia(model: mujoco.MjModel, machine: Machine, q0_si: np.ndarray) -> np.ndarray:
    """Each axis's diagonal joint-space inertia (armature included) at ``q0_si``."""
    data = mujoco.MjData(model)
    data.qpos[list(machine.qpos_adr)] = q0_si
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dofs = list(machine.dof_adr)
    return np.asarray(full[dofs, dofs], dtype=float)


def check_rates(machine: Machine, settings: ServoSettings, timestep_s: float) -> None:
    """Refuse a velocity-loop crossover or a resonance the physics rate cannot resolve."""
    top = _RATE_SHARE / timestep_s
    for key, values in (
        ("velocity_bandwidth_hz", settings.velocity_bandwidth_hz),
        ("resonance_hz", settings.resonance_hz),
    ):
        for k, value in enumerate(np.asarray(values)):
            if value > top:
                raise MachineSimError(
                    f"[servo] {key} = {value:g} on axis {machine.axis_names[k]}: expected at "
                    f"most {top:g} Hz, a tenth of the {1.0 / timestep_s:g} Hz physics rate "
                    "at which the velocity loop and the drive are sampled"
                )


def _reference_terms(
    machine: Machine,
    refs: AxisReferences,
    settings: ServoSettings,
    n_out: int,
    bristle: np.ndarray | None,
) -> tuple[np.ndarray, ...]:
    """What depends only on the references, over their first ``n_out`` samples (SI): the
    velocity feed-forward fractions, ``q_ref``, ``ff_v qd_ref``, the nominal losses and
    ``ff_a qdd_ref`` (times the inertia each cycle). Under LuGre the nominal friction is
    integrated from ``bristle``, advanced in place (`lugre.reference_friction`)."""
    si = machine.si_per_unit
    ff_v, ff_a = settings.fractions(machine.ff_velocity, machine.ff_acceleration)
    qd_ref = refs.qd[:n_out] * si
    if machine.friction_model == "lugre":  # the nominal friction along the reference
        losses = drive_losses_lugre(machine, qd_ref, refs.dt_s, exact=False, bristle=bristle)
    else:
        losses = drive_losses(machine.model, np.array(machine.dof_adr), qd_ref)
    scale = settings.friction_feed_forward * (1.0 + settings.friction_error)
    acc_ff = ff_a * (1.0 + settings.inertia_error) * refs.qdd[:n_out] * si
    return tuple(
        np.ascontiguousarray(x, dtype=float)
        for x in (ff_v, refs.q[:n_out] * si, ff_v * qd_ref, scale * losses, acc_ff)
    )


def _parameters(
    machine: Machine, settings: ServoSettings, total: np.ndarray, motor: np.ndarray, h: float
) -> np.ndarray:
    """The kernel's parameter array (rows named in `machine_sim.control.cascade_kernel`):
    gains from the nominal inertia, the current lag, the encoders and the two-mass drives'
    stiffness and damping from their resonance and inertia split (module docstring)."""
    si, two_pi = machine.si_per_unit, 2.0 * np.pi
    compliant = np.asarray(settings.compliant)
    kvp = (1.0 + settings.inertia_error) * total * two_pi * settings.velocity_bandwidth_hz
    resolution = np.asarray(settings.resolution) * si
    hz = settings.velocity_filter_hz
    j_m = np.where(compliant, motor, 1.0)
    j_l = np.where(compliant, total - motor, 1.0)
    resonance = np.asarray(settings.resonance_hz)
    w_r = two_pi * np.where(resonance > 0.0, resonance, _STIFF_HZ)
    damping = 2.0 * settings.resonance_damping_ratio * w_r * j_m * j_l / (j_m + j_l)
    p = np.zeros((kernel.N_PARAMS, _N_AXES))
    p[kernel.KV] = settings.position_gain_per_s
    p[kernel.KVP] = kvp
    p[kernel.KI_H] = kvp * two_pi * np.asarray(settings.velocity_integral_hz) * h
    p[kernel.CURRENT_ALPHA] = 1.0 - np.exp(-two_pi * settings.current_bandwidth_hz * h)
    p[kernel.FORCE_MAX] = np.asarray(machine.force_max, dtype=float)
    p[kernel.MOTOR_J] = motor
    p[kernel.RESOLUTION] = resolution
    p[kernel.COMPLIANT] = compliant
    p[kernel.SPRING] = np.where(compliant, w_r**2 / (1.0 / j_m + 1.0 / j_l), 0.0)
    p[kernel.SPRING_DAMPING] = np.where(compliant, damping, 0.0)
    p[kernel.HALF_GAP] = 0.5 * np.asarray(settings.backlash) * si
    p[kernel.INV_MOTOR] = np.where(compliant, 1.0 / j_m, 0.0)
    p[kernel.FILTER_ALPHA] = 1.0 if hz <= 0.0 else h / (h + 1.0 / (two_pi * hz))
    p[kernel.ESTIMATE] = float(bool(np.any(resolution > 0.0)) or hz > 0.0)
    p[kernel.GRAVITY] = float(settings.gravity_feed_forward)
    p[kernel.DELAY] = np.asarray(settings.delay_cycles, dtype=float)
    return p


class CascadeState(NamedTuple):
    """What a `Cascade` carries from one window of cycles to the next (its own copies): the
    parameters (the gains come from the inertia at the run's first pose), the states, the
    position delay line, the force held at the joints, the cycle count, and the nominal
    friction's bristle along the reference (LuGre; else None)."""

    p: np.ndarray
    s: np.ndarray
    ring: np.ndarray
    held: np.ndarray
    cycles: int
    bristle: np.ndarray | None


class Cascade:
    """One run's cascade controller (module docstring) over the whole reference path.

    `start` sets its state on the first cycle; `cycle` runs one servo cycle: it senses the
    positions (quantised, ``delay_cycles`` late), runs the position loop and the substeps on
    ``data`` (whose `mj_step1` for the first substep the caller has done), and returns the
    current command of that cycle with the largest magnitude per axis (N, N m) and the
    accelerations of its first substep. The arithmetic is compiled
    (`machine_sim.control.cascade_kernel`); this class holds its arrays.

    Over a window of cycles: ``n_out`` (default all) of ``refs``'s samples are the window's,
    and ``carried`` (`state` of the cascade of the window before) continues that cascade;
    then `start` is not called."""

    def __init__(
        self,
        machine: Machine,
        model: mujoco.MjModel,
        refs: AxisReferences,
        settings: ServoSettings,
        substeps: int,
        n_out: int | None = None,
        carried: CascadeState | None = None,
    ) -> None:
        h = float(model.opt.timestep)
        check_rates(machine, settings, h)
        dofs = np.array(machine.dof_adr)
        self.machine, self.model, self.substeps, self.h = machine, model, substeps, h
        compliant = np.asarray(settings.compliant)
        self.any_compliant = bool(compliant.any())
        n_out = len(refs) if n_out is None else n_out
        lugre = machine.friction_model == "lugre"
        if carried is None:
            # Inertia of each axis at the start pose: total (armature included), motor part.
            total = _axis_inertia(machine.model, machine, refs.q[0] * machine.si_per_unit)
            motor = np.where(compliant, machine.model.dof_armature[dofs], 0.0)
            if np.any(compliant & (motor <= 0.0)):
                k = int(np.flatnonzero(compliant & (motor <= 0.0))[0])
                raise MachineSimError(
                    f"[servo.axes.{machine.axis_names[k]}]: a two-mass drive needs the joint's "
                    "armature (the motor's reflected inertia) > 0 in the model"
                )
            assert machine.friction is not None or not lugre
            self.bristle = (
                initial_bristle(machine.friction, refs.qd[0] * machine.si_per_unit)
                if lugre and machine.friction is not None
                else None
            )
            self.p = _parameters(machine, settings, total, motor, h)
            self.s = np.zeros((kernel.N_STATES, _N_AXES))
            self.ring = np.zeros((int(np.max(settings.delay_cycles)) + 1, _N_AXES))
            self.held = np.zeros(model.nv)
            self.count = 0
        else:
            self.p, self.s, self.ring, self.held = (np.array(x, dtype=float) for x in carried[:4])
            self.count = int(carried.cycles)
            self.bristle = None if carried.bristle is None else np.array(carried.bristle)
        self.ff_v, self.q_ref, self.v_ff, self.u_losses, self.acc_ff = _reference_terms(
            machine, refs, settings, n_out, self.bristle
        )
        self.kv = np.asarray(settings.position_gain_per_s, dtype=float)
        self.m_diag_adr = np.ascontiguousarray((model.M_rowadr + model.M_rownnz - 1)[dofs])
        self.dofs = np.ascontiguousarray(dofs, dtype=np.int64)
        self.qpos_adr = np.array(machine.qpos_adr)
        self.actuators = np.ascontiguousarray(machine.actuator_ids, dtype=np.int64)

    def state(self) -> CascadeState:
        """A copy of what the next window's cascade continues from (`CascadeState`)."""
        bristle = None if self.bristle is None else self.bristle.copy()
        return CascadeState(
            self.p.copy(), self.s.copy(), self.ring.copy(), self.held.copy(), self.count, bristle
        )

    @property
    def sensed_velocity(self) -> np.ndarray:
        """The velocity loop's measurement at the last cycle's first substep (SI)."""
        return self.s[kernel.SENSED_VELOCITY]

    def start(self, data: mujoco.MjData) -> None:
        """The state at the first cycle: the current at its feed-forward, the integral at
        zero, the motors where their springs carry that current (at rest on the reference)."""
        p, s = self.p, self.s
        qpos = np.asarray(data.qpos[self.qpos_adr], dtype=float)
        qvel = np.asarray(data.qvel[self.dofs], dtype=float)
        s[:] = 0.0
        self._position_loop(0, data)  # cycle 0's feed-forward (cycle 0 repeats it as is)
        s[kernel.CURRENT] = np.clip(s[kernel.U_FF], -p[kernel.FORCE_MAX], p[kernel.FORCE_MAX])
        compliant = p[kernel.COMPLIANT] > 0.0
        offset = np.divide(
            s[kernel.CURRENT], p[kernel.SPRING], out=np.zeros(_N_AXES), where=compliant
        )
        s[kernel.THETA_M] = np.where(
            compliant, qpos + offset + np.sign(offset) * p[kernel.HALF_GAP], 0.0
        )
        s[kernel.OMEGA_M] = np.where(compliant, qvel, 0.0)
        r = p[kernel.RESOLUTION]
        encoder = np.where(compliant, s[kernel.THETA_M], qpos)
        safe = np.where(r > 0.0, r, 1.0)
        s[kernel.ENC_POSITION] = np.where(r > 0.0, safe * np.round(encoder / safe), encoder)
        s[kernel.VELOCITY] = qvel
        self.count = 0

    def _position_loop(self, i: int, data: mujoco.MjData) -> None:
        kernel.position_loop(
            self.p, self.s, self.ring, self.count, data.qpos[self.qpos_adr], self.q_ref[i],
            self.v_ff[i], self.u_losses[i], self.acc_ff[i], data.M, self.m_diag_adr,
            data.qfrc_bias, self.dofs,
        )  # fmt: skip

    def cycle(
        self, i: int, data: mujoco.MjData, disturbed: bool, friction: tuple | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Servo cycle ``i`` on ``data`` after the first substep's `mj_step1`; ``disturbed``:
        ``qfrc_applied`` holds this cycle's disturbance on the joints, to be held;
        ``friction``: the LuGre arrays (`machine_sim.control.lugre.Friction.args`) to apply
        each substep after the velocity loop, or None."""
        model, h, p, s = self.model, self.h, self.p, self.s
        qpos, qvel, ctrl, applied = data.qpos, data.qvel, data.ctrl, data.qfrc_applied
        self._position_loop(i, data)
        self.count += 1
        if disturbed:
            np.copyto(self.held, applied)
        hold = self.held
        reset = self.any_compliant or friction is not None
        findex = (self.dofs, self.actuators)
        qacc = np.empty(_N_AXES)
        for sub in range(self.substeps):
            if sub:
                mujoco.mj_step1(model, data)
            kernel.velocity_loop(
                p, s, h, sub == 0, qpos, qvel, ctrl, applied, hold,
                self.qpos_adr, self.dofs, self.actuators, reset,
            )  # fmt: skip
            if friction is not None:
                friction_substep(friction, qvel, applied, ctrl, findex)
            mujoco.mj_step2(model, data)
            if not sub:
                qacc[:] = data.qacc[self.dofs]
        return s[kernel.LARGEST].copy(), qacc
