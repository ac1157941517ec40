"""The cascade servo's per-cycle and per-substep arithmetic, compiled (numba).

The equations are those of `machine_sim.control.cascade` (its docstring); this module only
evaluates them on scalars, axis by axis, because a handful of numpy calls on 5-element arrays
costs more than the physics step they control. Rows of the parameter array ``p`` and the state
array ``s`` (each ``(rows, 5)``, one column per axis) are named by the constants below.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from machine_sim.control.lugre import friction_substep
from machine_sim.control.servo_kernel import block_done, copy_sites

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
    writes the command (``ctrl``, and ``qfrc_applied`` for two-mass axes) for `mj_step2`.
    With ``any_compliant`` (a two-mass axis, or LuGre friction to apply after it) the
    substep first sets ``qfrc_applied`` to ``held``."""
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


@njit(cache=True)
def cascade_block(
    steps: tuple,  # (mj_step1, mj_step2, mj_step), ctypes functions of (model, data) addresses
    addresses: tuple[int, int],
    clock: np.ndarray,
    cycles: tuple[int, int, int, int],
    mj: tuple,
    index: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    law: tuple,
    records: tuple,
    clock_floor: np.ndarray,
    friction: tuple,
    checks: tuple,
) -> tuple[int, int]:
    """Cycles ``start`` to ``stop`` − 1 of the cascade (no disturbance), MuJoCo's steps
    called in C, in the order of `Cascade.cycle` and the servo loop's Python cycle: per cycle
    ``mj_step1``, the records, `position_loop`, then per substep (``mj_step1`` after the
    first) `velocity_loop` and ``mj_step2``.

    ``cycles`` is (start, stop, substeps, the cascade's cycle count); ``mj`` MjData's (qpos,
    qvel, qfrc_bias, M, ctrl, site_xpos, site_xmat, qacc, qfrc_applied); ``index`` the axes'
    (qpos, dof, actuator) addresses and M's diagonal; ``law`` the cascade's (p, s, ring, held,
    q_ref, v_ff, u_losses, acc_ff, h, any_compliant); ``records`` (state, u_raw, qdd_si,
    qd_sensed, site_pos, site_mat); ``friction`` (on, fr, (dofs, actuators)): under LuGre
    friction (on) every substep applies its force after `velocity_loop`
    (`lugre.friction_substep`; ``velocity_loop`` has reset ``qfrc_applied``); ``checks``
    those of `servo_kernel.block_done`, each check block checked where it ends. Returns
    (``stop``, the first cycle whose clock reads below ``clock_floor`` or the end of a block
    that failed its check, the count after the last cycle run)."""
    step1, step2, _ = steps
    model, data = addresses
    start, stop, substeps, count = cycles
    qpos, qvel, bias, mass, ctrl, site_xpos, site_xmat, qacc, applied = mj
    qpos_adr, dofs, actuators, m_diag_adr = index
    p, s, ring, held, q_ref, v_ff, u_losses, acc_ff, h, any_compliant = law
    state, u_raw, qdd_si, qd_sensed, site_pos, site_mat = records
    lugre, fr, findex = friction
    reset = any_compliant or lugre
    n_axes = dofs.shape[0]
    q_si = np.empty(n_axes)
    for i in range(start, stop):
        if clock[0] < clock_floor[i]:
            return i, count
        step1(model, data)
        for k in range(n_axes):
            q_si[k] = qpos[qpos_adr[k]]
            state[i, k] = q_si[k]
            state[i, n_axes + k] = qvel[dofs[k]]
        copy_sites(i, site_xpos, site_xmat, site_pos, site_mat)
        position_loop(
            p, s, ring, count, q_si, q_ref[i], v_ff[i], u_losses[i], acc_ff[i], mass,
            m_diag_adr, bias, dofs,
        )  # fmt: skip
        count += 1
        for sub in range(substeps):
            if sub:
                step1(model, data)
            velocity_loop(
                p, s, h, sub == 0, qpos, qvel, ctrl, applied, held, qpos_adr, dofs,
                actuators, reset,
            )  # fmt: skip
            if lugre:
                friction_substep(fr, qvel, applied, ctrl, findex)
            step2(model, data)
            if sub == 0:
                for k in range(n_axes):
                    qdd_si[i, k] = qacc[dofs[k]]
        for k in range(n_axes):
            u_raw[i, k] = s[LARGEST, k]
            qd_sensed[i, k] = s[SENSED_VELOCITY, k]
        if not block_done(i + 1, checks):
            return i + 1, count
    return stop, count
