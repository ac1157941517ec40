"""The Coulomb friction of a joint as MuJoCo simulates it, and its feed-forward.

MuJoCo makes a joint's ``frictionloss`` a soft constraint (MuJoCo documentation, "Computation:
Soft constraints"): below the friction force the constraint behaves as a stiff viscous damper,
``f = -c v``, and it saturates at ``|f| = frictionloss``. So the friction law the plant has is

    f_friction(v) = -frictionloss clip(v / v_slip, -1, 1),   v_slip = frictionloss / c

with, from the constraint's reference acceleration ``a_ref = -b v`` and its regulariser
``R = (1 - d) / d * A`` at zero violation (``d = solimp[0]``, ``A`` the joint's
``dof_invweight0``), ``c = b d / ((1 - d) A)`` and ``b = 2 / (dmax timeconst)``
(``solref = (timeconst, dampratio)``, ``timeconst >= 2 timestep``) or ``b = damping / dmax``
(``solref = (-stiffness, -damping)``). For trunnion_ac's X axis this gives c = 6.1e5 N s/m,
v_slip = 0.25 mm/s; `tests/test_friction.py` holds it against the creep of a simulated axis.

A feed-forward of ``frictionloss sign(qd_ref)`` is this law only above ``v_slip``: on a
reference at rest but for rounding (``qd_ref`` ~ 1e-12) it pushes with the whole friction
force, and the axis creeps. The feed-forward here is the law itself.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["drive_losses", "friction_feed_forward", "slip_velocity"]


def slip_velocity(model: mujoco.MjModel, dofs: np.ndarray) -> np.ndarray:
    """``v_slip`` of each dof in ``dofs`` (m/s or rad/s; module docstring); inf without
    friction (no friction to feed forward)."""
    dofs = np.asarray(dofs, dtype=int)
    solref = model.dof_solref[dofs]
    d_min, d_max = model.dof_solimp[dofs, 0], model.dof_solimp[dofs, 1]
    timestep = float(model.opt.timestep)
    refsafe = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_REFSAFE
    timeconst = np.maximum(solref[:, 0], 2.0 * timestep) if refsafe else solref[:, 0]
    b = np.where(solref[:, 0] > 0.0, 2.0 / (d_max * timeconst), -solref[:, 1] / d_max)
    c = b * d_min / ((1.0 - d_min) * model.dof_invweight0[dofs])
    friction = model.dof_frictionloss[dofs]
    with np.errstate(divide="ignore"):
        return np.where(friction > 0.0, friction / c, np.inf)


def friction_feed_forward(
    qd: np.ndarray, frictionloss: np.ndarray, v_slip: np.ndarray
) -> np.ndarray:
    """The force that overcomes the friction law at velocity ``qd`` (..., n): ``frictionloss
    clip(qd / v_slip, -1, 1)`` in the model's units (N, N m)."""
    return frictionloss * np.clip(np.asarray(qd) / v_slip, -1.0, 1.0)


def drive_losses(model: mujoco.MjModel, dofs: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """What the joints ``dofs`` lose at velocities ``qd`` (..., n), SI: their viscous damping
    and the friction law (`friction_feed_forward`); the servos feed it forward."""
    dofs = np.asarray(dofs, dtype=int)
    return model.dof_damping[dofs] * qd + friction_feed_forward(
        qd, model.dof_frictionloss[dofs], slip_velocity(model, dofs)
    )
