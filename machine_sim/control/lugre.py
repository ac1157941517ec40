"""The LuGre friction of the feed drives, applied as a force in MuJoCo's physics substeps.

The model (Canudas de Wit, Olsson, Åström & Lischinsky, IEEE TAC 40(3), 1995, eqs. (1)-(4);
``docs/friction.md``): per axis, with the bristle deflection ``z`` and the velocity ``v``,

    dz/dt = v - σ0 |v| z / g(v),         g(v) = Fc + (Fs - Fc) exp(-(v / vs)²)
    F     = σ0 z + σ1 dz/dt + σ2 v

``σ2 v`` is the joint's ``damping`` in the plant model (`plant_model`), which MuJoCo's
implicit integrator integrates; this module applies ``σ0 z + σ1 dz/dt``.

The bristle's ODE is stiff while sliding (its rate ``σ0 |v| / g`` is 1e5 /s at 0.1 m/s on a
preloaded guide, against a physics step of 0.5 ms), so it is not stepped by Euler. Over one
physics step ``h`` at the velocity ``v`` of the step's start (held, as MuJoCo holds the
applied force), the ODE is linear in ``z`` and its exact solution is

    z1 = z0 exp(-a h) + v h φ(a h),   a = σ0 |v| / g(v),   φ(x) = (1 - exp(-x)) / x

(`lugre_step`): unconditionally stable, ``z1`` never overshoots the sliding value
``g(v) sign(v) / σ0``, and at ``a h → 0`` (pre-sliding, at rest) it is ``z0 + v h``. The
force of the step is ``σ0 z1 + σ1 (z1 - z0) / h``: the bristle at the step's end and its mean
rate over the step, so that steady sliding gives exactly the Stribeck curve ``g(v) sign(v)``.

`Friction` holds one run's arrays; the servo loops call `friction_substep` every physics
substep, in C-stepped blocks (`machine_sim.control.servo_kernel`,
`machine_sim.control.cascade_kernel`) and in Python alike.
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numba import njit

from machine_sim.machine.friction_params import FrictionParams, rows_of

if TYPE_CHECKING:
    from machine_sim.machine.model import Machine

__all__ = [
    "Friction",
    "drive_losses_lugre",
    "friction_substep",
    "idle_friction",
    "initial_bristle",
    "lugre_step",
    "plant_model",
    "reference_friction",
    "steady_force",
]

# Rows of the parameter array (`rows_of`).
FC, FS, VS, SIGMA0, SIGMA1 = range(5)
_SMALL_AH = 1e-8  # below it φ(x) = 1 - x / 2 to rounding


@njit(cache=True, nogil=True)
def lugre_step(p: np.ndarray, k: int, z: np.ndarray, v: float, h: float) -> float:
    """The friction force ``σ0 z1 + σ1 (z1 - z0) / h`` of axis ``k`` over one step ``h`` at
    velocity ``v`` held (module docstring); advances ``z[k]`` to ``z1``. ``p`` is the
    ``(5, n)`` parameter array (rows Fc, Fs, vs, σ0, σ1)."""
    fc, fs = p[FC, k], p[FS, k]
    r = v / p[VS, k]
    g = fc + (fs - fc) * math.exp(-r * r)
    z0 = z[k]
    if g <= 0.0:  # no friction on this axis: the bristle rests at zero
        z[k] = 0.0
        return 0.0
    x = p[SIGMA0, k] * abs(v) / g * h
    phi = 1.0 - 0.5 * x if x < _SMALL_AH else -math.expm1(-x) / x
    z1 = z0 * math.exp(-x) + v * h * phi
    z[k] = z1
    return p[SIGMA0, k] * z1 + p[SIGMA1, k] * (z1 - z0) / h


@njit(cache=True, nogil=True)
def friction_substep(
    fr: tuple, qvel: np.ndarray, applied: np.ndarray, ctrl: np.ndarray, index: tuple
) -> None:
    """One physics substep of every axis's friction, after ``mj_step1`` (its ``qvel``): the
    force into ``force``, ``qfrc_applied`` at the axis dofs set to ``held - force``, and where
    the law feeds friction forward exactly (``feed`` > 0), the drive command ``ctrl`` set to
    ``clip(u + feed force)`` with ``u`` the cycle's law (the current loop follows the force
    within the cycle).

    ``fr`` is (p (5, 5), z (5,), h, held (nv,), force (5,), feed (5,), u (5,), lo (5,),
    hi (5,), clip, reset); with ``reset`` the whole of ``qfrc_applied`` is first set to
    ``held`` (otherwise the caller has). ``index`` is the axes' (dof, actuator) addresses."""
    p, z, h, held, force, feed, u, lo, hi, clip, reset = fr
    dofs, actuators = index
    if reset:
        for j in range(applied.shape[0]):
            applied[j] = held[j]
    for k in range(dofs.shape[0]):
        f = lugre_step(p, k, z, qvel[dofs[k]], h)
        force[k] = f
        applied[dofs[k]] -= f
        if feed[k] != 0.0:
            command = u[k] + feed[k] * f
            if clip:
                if command < lo[k]:
                    command = lo[k]
                elif command > hi[k]:
                    command = hi[k]
            ctrl[actuators[k]] = command


@njit(cache=True, nogil=True)
def _reference_forces(p: np.ndarray, z: np.ndarray, qd: np.ndarray, h: float) -> np.ndarray:
    out = np.empty(qd.shape)
    for i in range(qd.shape[0]):
        for k in range(qd.shape[1]):
            out[i, k] = lugre_step(p, k, z, qd[i, k], h)
    return out


def steady_force(params: FrictionParams, v: np.ndarray) -> np.ndarray:
    """The steady-sliding friction ``g(v) sign(v)`` (the Stribeck curve without ``σ2 v``) at
    velocities ``v`` (..., 5), SI."""
    v = np.asarray(v, dtype=float)
    g = params.coulomb + (params.static - params.coulomb) * np.exp(
        -((v / params.stribeck_velocity) ** 2)
    )
    return g * np.sign(v)


def initial_bristle(params: FrictionParams, v0: np.ndarray) -> np.ndarray:
    """The bristle of an axis in steady motion at ``v0`` (5,): ``g(v0) sign(v0) / σ0``, zero at
    rest (and without friction)."""
    force = steady_force(params, v0)
    sigma0 = np.asarray(params.stiffness, dtype=float)
    return np.divide(force, sigma0, out=np.zeros(len(sigma0)), where=sigma0 > 0.0)


def reference_friction(
    params: FrictionParams,
    qd_ref_si: np.ndarray,
    dt_s: float,
    bristle: np.ndarray | None = None,
) -> np.ndarray:
    """The friction ``σ0 z + σ1 dz/dt`` of ``params`` along the reference velocities
    ``qd_ref_si`` (N, 5), integrated cycle by cycle (`lugre_step`, step ``dt_s``) from the
    steady bristle of the first: a nominal model's feed-forward, which knows the reference
    and not the plant's state (the cascade's, the sensed law's). Without the viscous term.

    ``bristle`` (5,), optional: the nominal bristle before the first sample (a window's
    carried state) instead of the steady one; it is advanced in place to the bristle after
    the last sample, so that windows integrated one after another give the forces of the
    whole path bit for bit."""
    qd = np.ascontiguousarray(qd_ref_si, dtype=float)
    if bristle is None:
        z = initial_bristle(params, qd[0])
    else:
        if not (bristle.flags.c_contiguous and bristle.dtype == np.float64):
            raise ValueError("bristle: expected a contiguous float64 array, advanced in place")
        z = bristle
    return _reference_forces(rows_of(params), z, qd, float(dt_s))


def drive_losses_lugre(
    machine: Machine,
    qd_ref_si: np.ndarray,
    dt_s: float,
    exact: bool,
    bristle: np.ndarray | None = None,
) -> np.ndarray:
    """What a feed-forward from the references makes up under LuGre friction (N, 5), SI:
    the viscous ``σ2 qd_ref`` and, unless the law feeds the plant's own friction forward each
    substep (``exact``, `friction_substep`), the nominal `reference_friction` (from
    ``bristle``, advanced in place, where given)."""
    params = machine.friction
    assert params is not None
    qd = np.asarray(qd_ref_si, dtype=float)
    losses = params.viscous * qd
    if not exact:
        losses = losses + reference_friction(params, qd, dt_s, bristle)
    return losses


def plant_model(machine: Machine, model: mujoco.MjModel) -> mujoco.MjModel:
    """The model the servo loop steps: ``model`` (the machine's, or the cascade's) under
    ``friction_model = "lugre"`` with the axes' ``frictionloss`` at 0 and their ``damping`` at
    the tables' viscous ``σ2`` (a copy; ``model`` itself under ``"mujoco"``)."""
    if machine.friction_model != "lugre":
        return model
    params = machine.friction
    assert params is not None
    plant = copy.deepcopy(model)
    dofs = list(machine.dof_adr)
    plant.dof_frictionloss[dofs] = 0.0
    plant.dof_damping[dofs] = params.viscous
    return plant


class Friction:
    """One run's LuGre arrays for `friction_substep`: the parameters, the bristles (started
    steady at the reference's first velocity), the force held at the axis dofs by
    disturbance or drive (``held``), this substep's forces, and the exact feed-forward
    (``feed`` per axis, 0: none) with the cycle's law ``u`` and its bounds."""

    def __init__(
        self,
        params: FrictionParams,
        nv: int,
        h: float,
        v0_si: np.ndarray,
        feed: np.ndarray,
        bounds: tuple[np.ndarray, np.ndarray, bool],
        reset: bool,
    ) -> None:
        self.params = params
        self.z = np.ascontiguousarray(initial_bristle(params, v0_si), dtype=float)
        self.held = np.zeros(nv)
        self.force = np.zeros(len(self.z))
        self.u = np.zeros(len(self.z))
        lo, hi, clip = bounds
        self.feed = np.ascontiguousarray(feed, dtype=float)
        self.args = (
            rows_of(params), self.z, float(h), self.held, self.force, self.feed, self.u,
            np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float),
            bool(clip), bool(reset),
        )  # fmt: skip


def idle_friction(n_axes: int, nv: int) -> Friction:
    """A `Friction` without friction (every level 0, no feed-forward): the arrays a compiled
    kernel takes, of the right types, where ``friction_model = "mujoco"`` leaves it unused."""
    zeros = np.zeros(n_axes)
    params = FrictionParams(
        zeros, zeros, np.ones(n_axes), zeros, zeros, zeros, np.zeros(n_axes, dtype=bool)
    )
    return Friction(params, nv, 1.0, zeros, zeros, (zeros, zeros, False), reset=False)
