"""Kernels that interpolate one move at many parameters, one row per sample.

Each takes the move's end values per sample (``(N, ...)``, gathered by the caller) and the
parameters ``t`` (N,) in [0, 1]:

* `joint_linear`: straight in the machine's axis values (a controller without TCP, and every
  rapid);
* `tcp_linear`: the tip straight in the workpiece frame and A, C linear (LinuxCNC's TCP
  kinematics, Fanuc G43.4), the linear axes solved for the tip at each A, C;
* `great_circle`: unit vectors on the great circle between two (ORIVECT-like tool vectors).
"""

from __future__ import annotations

import numpy as np

from machine_sim.machine.model import Machine
from machine_sim.machine.subproblems import rotate
from machine_sim.programs.poses import linear_axes_mm

__all__ = ["great_circle", "great_circle_angle", "joint_linear", "tcp_linear", "tool_axis"]

# Below this angle between the end vectors (rad) the great circle is replaced by the
# normalised chord: sin(Ω) / Ω = 1 - Ω²/6, so the two differ by < 1e-17 in direction.
_SMALL_ANGLE = 1e-8


def joint_linear(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Axis values ``(N, 5)`` on the straight line from ``q0`` to ``q1`` ``(N, 5)``."""
    tt = np.asarray(t, dtype=float)[:, None]
    return (1.0 - tt) * q0 + tt * q1


def tcp_linear(
    machine: Machine,
    tip0: np.ndarray,
    tip1: np.ndarray,
    ac0: np.ndarray,
    ac1: np.ndarray,
    t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tip ``(N, 3)`` straight from ``tip0`` to ``tip1``, A and C ``(N, 2)`` linear from ``ac0``
    to ``ac1``; returns the tip, the tool axis and the axis values ``(N, 5)``."""
    tt = np.asarray(t, dtype=float)[:, None]
    tip = (1.0 - tt) * tip0 + tt * tip1
    ac = (1.0 - tt) * ac0 + tt * ac1
    q = np.concatenate((linear_axes_mm(machine, tip, ac), ac), axis=1)
    return tip, tool_axis(machine, q), q


def tool_axis(machine: Machine, q: np.ndarray) -> np.ndarray:
    """The unit tool axis ``(N, 3)`` in the workpiece frame at axis values ``q`` ``(N, 5)``:
    the tool axis of `machine_sim.machine.kinematics.forward_kinematics`, by the same
    rotations in the same order (the chain's rotary factors, right to left, applied to the
    home axis), without carrying the tip: the same values, bit for bit (tested)."""
    chain = machine.chain
    axis = np.broadcast_to(chain.tool_axis_home, (*q.shape[:-1], 3))
    for i in reversed(range(5)):
        a = chain.order[i]
        if not chain.is_linear[a]:
            axis = rotate(chain.direction[i], q[..., a], axis)
    return np.asarray(axis)


def great_circle_angle(k0: np.ndarray, k1: np.ndarray) -> np.ndarray:
    """Angle ``(N,)`` between unit vectors, accurate near 0 and pi (atan2 of |×| and ·)."""
    return np.arctan2(np.linalg.norm(np.cross(k0, k1), axis=-1), np.sum(k0 * k1, axis=-1))


def great_circle(k0: np.ndarray, k1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Unit vectors ``(N, 3)`` at ``t`` on the shorter great circle from ``k0`` to ``k1``.

    ``sin((1 - t) Ω) / sin Ω k0 + sin(t Ω) / sin Ω k1`` (the slerp of unit vectors); the ends
    must not be antipodal (the caller checks: the circle is then not defined)."""
    tt = np.asarray(t, dtype=float)
    omega = great_circle_angle(k0, k1)
    small = omega < _SMALL_ANGLE
    safe = np.where(small, 1.0, omega)
    w0 = np.where(small, 1.0 - tt, np.sin((1.0 - tt) * safe) / np.sin(safe))
    w1 = np.where(small, tt, np.sin(tt * safe) / np.sin(safe))
    k = w0[:, None] * k0 + w1[:, None] * k1
    return k / np.linalg.norm(k, axis=-1, keepdims=True)
