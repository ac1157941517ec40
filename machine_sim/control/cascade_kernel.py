"""The cascade servo's per-cycle and per-substep arithmetic, compiled (numba).

The equations are those of `machine_sim.control.cascade` (its docstring); this module only
evaluates them on scalars, axis by axis, because a handful of numpy calls on 5-element arrays
costs more than the physics step they control. Rows of the parameter array ``p`` and the state
array ``s`` (each ``(rows, 5)``, one column per axis) are named by the constants below.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Rows of the parameter array p.
KV, KVP, KI_H, CURRENT_ALPHA, FORCE_MAX, MOTOR_J, RESOLUTION, COMPLIANT = range(8)
SPRING, SPRING_DAMPING, HALF_GAP, INV_MOTOR, FILTER_ALPHA, ESTIMATE, GRAVITY = range(8, 15)
DELAY = 15
N_PARAMS = 16
# Rows of the state array s.
INTEGRAL, CURRENT, ENC_POSITION, VELOCITY, THETA_M, OMEGA_M, V_CMD, U_FF = range(8)
LARGEST, SENSED_VELOCITY, SENSED_Q = range(8, 11)
N_STATES = 11


@njit(cache=True, nogil=True)
def _quantise(x: float, r: float) -> float:
    if r > 0.0:
        return r * np.round(x / r)
    return x


@njit(cache=True, nogil=True)
def position_loop(
    p: np.ndarray,
    s: np.ndarray,
    ring: np.ndarray,
    count: int,
    q_si: np.ndarray,
    q_ref: np.ndarray,
    v_ff: np.ndarray,
    u_losses: np.ndarray,
    acc_ff: np.ndarray,
    mass: np.ndarray,
    m_diag_adr: np.ndarray,
    bias: np.ndarray,
    dofs: np.ndarray,
) -> None:
    """Cycle ``count``: sense the axis positions ``q_si`` (quantised, into the delay line
    ``ring`` of shape ``(depth, 5)``), then the velocity command and the feed-forward."""
    depth = ring.shape[0]
    for k in range(q_si.shape[0]):
        ring[count % depth, k] = _quantise(q_si[k], p[RESOLUTION, k])
        back = count - int(p[DELAY, k])
        back = max(back, 0)
        sensed = ring[back % depth, k]
        s[SENSED_Q, k] = sensed
        s[V_CMD, k] = p[KV, k] * (q_ref[k] - sensed) + v_ff[k]
        inertia = mass[m_diag_adr[k]] + p[MOTOR_J, k]
        u = u_losses[k] + acc_ff[k] * inertia
        if p[GRAVITY, k] > 0.0:
            u += bias[dofs[k]]
        s[U_FF, k] = u
        s[LARGEST, k] = 0.0


@njit(cache=True, nogil=True)
def velocity_loop(
    p: np.ndarray,
    s: np.ndarray,
    h: float,
    first: bool,
    qpos: np.ndarray,
    qvel: np.ndarray,
    ctrl: np.ndarray,
    qfrc_applied: np.ndarray,
    held: np.ndarray,
    qpos_adr: np.ndarray,
    dofs: np.ndarray,
    actuators: np.ndarray,
    any_compliant: bool,
) -> None:
    """One physics substep of the velocity PI, the current lag and the two-mass drives;
    writes the command (``ctrl``, and ``qfrc_applied`` for two-mass axes) for `mj_step2`."""
    if any_compliant:
        qfrc_applied[:] = held
    for k in range(dofs.shape[0]):
        compliant = p[COMPLIANT, k] > 0.0
        q = qpos[qpos_adr[k]]
        qd = qvel[dofs[k]]
        # The velocity loop's measurement: of the motor on a two-mass drive.
        x = s[THETA_M, k] if compliant else q
        if p[ESTIMATE, k] > 0.0:
            now = _quantise(x, p[RESOLUTION, k])
            raw = (now - s[ENC_POSITION, k]) / h
            s[VELOCITY, k] += p[FILTER_ALPHA, k] * (raw - s[VELOCITY, k])
            s[ENC_POSITION, k] = now
            w = s[VELOCITY, k]
        else:
            w = s[OMEGA_M, k] if compliant else qd
        if first:
            s[SENSED_VELOCITY, k] = w
        error = s[V_CMD, k] - w
        u_cmd = p[KVP, k] * error + s[INTEGRAL, k] + s[U_FF, k]
        f_max = p[FORCE_MAX, k]
        # Conditional integration (anti-windup).
        if not (abs(u_cmd) > f_max and np.sign(u_cmd) == np.sign(error)):
            s[INTEGRAL, k] += p[KI_H, k] * error
        if abs(u_cmd) > abs(s[LARGEST, k]):
            s[LARGEST, k] = u_cmd
        clipped = min(max(u_cmd, -f_max), f_max)
        s[CURRENT, k] += p[CURRENT_ALPHA, k] * (clipped - s[CURRENT, k])
        if compliant:
            d = s[THETA_M, k] - q
            gap = p[HALF_GAP, k]
            stretch = 0.0
            f = 0.0
            if d > gap:
                stretch = d - gap
            elif d < -gap:
                stretch = d + gap
            if stretch != 0.0:
                f = p[SPRING, k] * stretch + p[SPRING_DAMPING, k] * (s[OMEGA_M, k] - qd)
            qfrc_applied[dofs[k]] += f
            ctrl[actuators[k]] = 0.0
            # Motor: J_m omega' = u - f, semi-implicit Euler over this substep.
            s[OMEGA_M, k] += h * (s[CURRENT, k] - f) * p[INV_MOTOR, k]
            s[THETA_M, k] += h * s[OMEGA_M, k]
        else:
            ctrl[actuators[k]] = s[CURRENT, k]
