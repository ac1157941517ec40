"""The feed-drive friction of each axis, ``[axes.<axis>.friction]`` in a machine's limits file.

The parameters of the LuGre model (Canudas de Wit, Olsson, Åström & Lischinsky, "A new model
for control of systems with friction", IEEE TAC 40(3), 1995, eqs. (1)-(4);
`machine_sim.control.lugre` integrates it, ``docs/friction.md`` explains it): Coulomb level
``Fc``, static level ``Fs`` (>= ``Fc``), viscous coefficient ``σ2``, Stribeck velocity ``vs``,
bristle stiffness ``σ0`` and bristle damping ``σ1``.

A linear axis takes ``coulomb_N``, ``static_N``, ``viscous_N_s_per_m``,
``stribeck_velocity_mm_s``, ``bristle_stiffness_N_per_m``, ``bristle_damping_N_s_per_m``; a
rotary one ``coulomb_N_m``, ``static_N_m``, ``viscous_N_m_s_per_rad``,
``stribeck_velocity_deg_s``, ``bristle_stiffness_N_m_per_rad``,
``bristle_damping_N_m_s_per_rad``. An axis without the table takes `default_friction` (its
MJCF ``frictionloss`` as the Coulomb level, its ``damping`` as the viscous term and the
ratios assumed below).

The top-level key ``friction_model`` of the limits file picks the plant's friction:
``"lugre"`` (this model, applied as a force in the physics substeps) or ``"mujoco"`` (the
joints' ``frictionloss`` soft constraint and ``damping``, as before; the tables are then not
used).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import mujoco
import numpy as np
from pydantic import model_validator

from machine_sim._arrays import freeze_fields
from machine_sim._validate import NonNegative, Positive, Strict
from machine_sim.errors import ScenarioError

if TYPE_CHECKING:
    from machine_sim.machine.chain import Chain

__all__ = [
    "FRICTION_MODELS",
    "FrictionParams",
    "LinearFriction",
    "RotaryFriction",
    "axis_friction",
    "axis_inertia",
    "default_friction",
    "rows_of",
]

FRICTION_MODELS = ("lugre", "mujoco")
_DEG = math.pi / 180.0
# The assumed defaults of an axis without a friction table (docs/friction.md):
# - static 1.2 x Coulomb (the figure; Armstrong-Hélouvry, Dupont & Canudas de Wit 1994,
#   Automatica 30(7), report static / Coulomb ratios of about 1.1-1.5 for lubricated contacts);
# - a Stribeck velocity of 1 mm/s (1 deg/s on a rotary axis);
# - a pre-sliding deflection Fc / σ0 of 1 µm (a preloaded linear guide and ball screw) and
#   10 µrad (2 arcsec) on a rotary axis, but never a bristle mode sqrt(σ0 / M) faster than
#   `BRISTLE_OMEGA_H` / h at the physics step h (the force is applied explicitly, once a step);
# - σ1 = 2 sqrt(σ0 M): the bristle critically damped against the axis inertia M.
STATIC_RATIO = 1.2
STRIBECK_LINEAR_M_S = 1e-3
STRIBECK_ROTARY_RAD_S = 1.0 * _DEG
PRESLIDING_LINEAR_M = 1e-6
PRESLIDING_ROTARY_RAD = 1e-5
BRISTLE_DAMPING_RATIO = 1.0
BRISTLE_OMEGA_H = 0.5  # the assumed σ0's bristle mode times the physics step, at most
# A given table's bristle mode must stay within a tenth of the physics rate (the cascade's rule
# for its loops, `machine_sim.control.cascade`): omega h <= 2 pi / 10.
BRISTLE_OMEGA_H_MAX = 0.2 * math.pi


def _check_levels(coulomb: float, static: float, unit: str) -> None:
    if static < coulomb:
        raise ValueError(
            f"static_{unit} = {static:g} is below coulomb_{unit} = {coulomb:g}: expected the "
            "static friction level at or above the Coulomb level"
        )


class LinearFriction(Strict):
    """``[axes.X.friction]`` of a linear axis (N, N s/m, mm/s, N/m, N s/m)."""

    KIND: ClassVar[str] = "linear"
    STIFFNESS_KEY: ClassVar[str] = "bristle_stiffness_N_per_m"
    coulomb_N: NonNegative
    static_N: NonNegative
    viscous_N_s_per_m: NonNegative
    stribeck_velocity_mm_s: Positive
    bristle_stiffness_N_per_m: NonNegative
    bristle_damping_N_s_per_m: NonNegative

    @model_validator(mode="after")
    def _consistent(self) -> LinearFriction:
        _check_levels(self.coulomb_N, self.static_N, "N")
        return self

    def si(self) -> tuple[float, float, float, float, float, float]:
        """(Fc, Fs, vs, σ0, σ1, σ2) in N, m/s, N/m, N s/m."""
        return (
            self.coulomb_N,
            self.static_N,
            self.stribeck_velocity_mm_s * 1e-3,
            self.bristle_stiffness_N_per_m,
            self.bristle_damping_N_s_per_m,
            self.viscous_N_s_per_m,
        )


class RotaryFriction(Strict):
    """``[axes.C.friction]`` of a rotary axis (N m, N m s/rad, deg/s, N m/rad, N m s/rad)."""

    KIND: ClassVar[str] = "rotary"
    STIFFNESS_KEY: ClassVar[str] = "bristle_stiffness_N_m_per_rad"
    coulomb_N_m: NonNegative
    static_N_m: NonNegative
    viscous_N_m_s_per_rad: NonNegative
    stribeck_velocity_deg_s: Positive
    bristle_stiffness_N_m_per_rad: NonNegative
    bristle_damping_N_m_s_per_rad: NonNegative

    @model_validator(mode="after")
    def _consistent(self) -> RotaryFriction:
        _check_levels(self.coulomb_N_m, self.static_N_m, "N_m")
        return self

    def si(self) -> tuple[float, float, float, float, float, float]:
        """(Fc, Fs, vs, σ0, σ1, σ2) in N m, rad/s, N m/rad, N m s/rad."""
        return (
            self.coulomb_N_m,
            self.static_N_m,
            self.stribeck_velocity_deg_s * _DEG,
            self.bristle_stiffness_N_m_per_rad,
            self.bristle_damping_N_m_s_per_rad,
            self.viscous_N_m_s_per_rad,
        )


@dataclass(frozen=True, eq=False)
class FrictionParams:
    """The LuGre parameters of the five axes, SI (N or N m; m/s or rad/s; per m or per rad),
    each a read-only ``(5,)`` array in the machine's axis order. ``given`` marks the axes
    whose limits file has a friction table (the others have `default_friction`'s)."""

    coulomb: np.ndarray
    static: np.ndarray
    stribeck_velocity: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    viscous: np.ndarray
    given: np.ndarray

    def __post_init__(self) -> None:
        freeze_fields(self, ("coulomb", "static", "stribeck_velocity", "stiffness", "damping"))
        freeze_fields(self, ("viscous",))
        freeze_fields(self, ("given",), dtype=None)

    def scaled(self, factor: float) -> FrictionParams:
        """The same friction with its force levels (Fc, Fs, σ0, σ1, σ2) times ``factor``: a
        nominal model ``(1 + friction_error)`` times the true one (the Stribeck velocity and
        so the pre-sliding deflection Fc / σ0 unchanged)."""
        return FrictionParams(
            self.coulomb * factor, self.static * factor, self.stribeck_velocity,
            self.stiffness * factor, self.damping * factor, self.viscous * factor, self.given,
        )  # fmt: skip


def rows_of(params: FrictionParams) -> np.ndarray:
    """``(5, 5)``: rows Fc, Fs, vs, σ0, σ1 (the compiled kernels' layout,
    `machine_sim.control.lugre`), one column per axis."""
    rows = (params.coulomb, params.static, params.stribeck_velocity, params.stiffness)
    return np.ascontiguousarray(np.stack((*rows, params.damping)), dtype=float)


def default_friction(
    frictionloss: np.ndarray,
    damping: np.ndarray,
    inertia: np.ndarray,
    is_linear: np.ndarray,
    timestep_s: float,
) -> FrictionParams:
    """The assumed LuGre parameters (module constants) of axes with Coulomb level
    ``frictionloss`` (N, N m), viscous ``damping``, inertia ``inertia`` (kg, kg m²), simulated
    at the physics step ``timestep_s``."""
    fc = np.asarray(frictionloss, dtype=float)
    mass = np.asarray(inertia, dtype=float)
    linear = np.asarray(is_linear, dtype=bool)
    deflection = np.where(linear, PRESLIDING_LINEAR_M, PRESLIDING_ROTARY_RAD)
    # A joint without friction still gets a bristle: the stiffness of 1 N (N m) per deflection.
    sigma0 = np.minimum(
        np.maximum(fc, 1.0) / deflection, mass * (BRISTLE_OMEGA_H / timestep_s) ** 2
    )
    return FrictionParams(
        coulomb=fc,
        static=STATIC_RATIO * fc,
        stribeck_velocity=np.where(linear, STRIBECK_LINEAR_M_S, STRIBECK_ROTARY_RAD_S),
        stiffness=sigma0,
        damping=2.0 * BRISTLE_DAMPING_RATIO * np.sqrt(sigma0 * mass),
        viscous=np.asarray(damping, dtype=float).copy(),
        given=np.zeros(len(fc), dtype=bool),
    )


def axis_inertia(model: mujoco.MjModel, dofs: Sequence[int]) -> np.ndarray:
    """Each dof's diagonal joint-space inertia (armature included) at the model's reference
    pose: ``M``'s diagonal (sparse CSR, lower-triangular: each row's last entry)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dof = np.asarray(dofs, dtype=int)
    return np.asarray(data.M[(model.M_rowadr + model.M_rownnz - 1)[dof]], dtype=float)


def axis_friction(
    model: mujoco.MjModel,
    chain: Chain,
    tables: Sequence[LinearFriction | RotaryFriction | None],
    where: str,
    lugre: bool,
) -> FrictionParams:
    """The axes' LuGre parameters: each axis's table where the limits file ``where`` has one,
    else `default_friction` from its joint's ``frictionloss`` and ``damping``.

    Under LuGre (``lugre``) a table's bristle must be stiff (σ0 > 0) and its mode
    ``sqrt(σ0 / M)`` within `BRISTLE_OMEGA_H_MAX` / h; otherwise a `ScenarioError` names the
    file, the axis and the key."""
    dofs = [int(model.jnt_dofadr[j]) for j in chain.joint_ids]
    inertia = axis_inertia(model, dofs)
    h = float(model.opt.timestep)
    params = default_friction(
        model.dof_frictionloss[dofs], model.dof_damping[dofs], inertia, chain.is_linear, h
    )
    fields = ("coulomb", "static", "stribeck_velocity", "stiffness", "damping", "viscous")
    columns = {name: np.array(getattr(params, name)) for name in fields}
    given = np.zeros(len(dofs), dtype=bool)
    for k, table in enumerate(tables):
        if table is None:
            continue
        values = table.si()
        if lugre:
            key = f"{where}: [axes.{chain.axis_names[k]}.friction] {table.STIFFNESS_KEY}"
            sigma0 = values[3]
            if sigma0 <= 0.0:
                raise ScenarioError(
                    f'{key} = {sigma0:g}: expected > 0 under friction_model = "lugre" (the '
                    "bristle stiffness sets the pre-sliding deflection Fc / σ0)"
                )
            top = inertia[k] * (BRISTLE_OMEGA_H_MAX / h) ** 2
            if sigma0 > top:
                raise ScenarioError(
                    f"{key} = {sigma0:g}: expected at most {top:.4g}: the bristle mode "
                    f"sqrt(σ0 / M) on the axis inertia M = {inertia[k]:.4g} must stay within a "
                    f"tenth of the {1.0 / h:g} Hz physics rate at which the force is applied"
                )
        for name, value in zip(fields, values, strict=True):
            columns[name][k] = value
        given[k] = True
    return FrictionParams(**columns, given=given)
