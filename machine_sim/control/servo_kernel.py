"""The ideal servo law's per-cycle arithmetic and its loops, compiled (numba).

The law is `machine_sim.control.servo`'s (its module docstring): from the state at the start
of cycle i, ``u = G [q; qd] + base_i + acc_ff_i M_kk(q) + bias(q, qd)``, clipped to the
drive's peak; on a sensed state (`sense`) as `ServoSettings` says. In numpy it was ten calls
on five-element arrays a cycle, costing more than MuJoCo's two physics steps beside it; here
a cycle is one call (`ideal_cycle`, `sensed_cycle`), and a block of cycles with MuJoCo's steps
called in C (`mujoco_c`) is one call too (`ideal_block`, `sensed_block`). The servo loop's
block check has its compiled common case here (`block_clear`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from machine_sim.control.lugre import friction_substep

N_AXES = 5
# MjData's (qpos, qvel, qfrc_bias, M, ctrl, site_xpos, site_xmat).
MjArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
# The axes' (qpos, dof, actuator) addresses and M's diagonal addresses.
AxisIndex = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
# The gains (5, 10), base (N, 5), acc_ff (N, 5), the drive's bounds and a flag (the ideal law's
# clip, the sensed law's gravity feed-forward).
LawArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]


@njit(cache=True, nogil=True)
def copy_sites(
    i: int, xpos: np.ndarray, xmat: np.ndarray, site_pos: np.ndarray, site_mat: np.ndarray
) -> None:
    """The sites' frames into record i, element by element: an array assignment would compile
    numba's shape-mismatch error with its string formatting, seconds on first use."""
    for s in range(xpos.shape[0]):
        for j in range(3):
            site_pos[i, s, j] = xpos[s, j]
        for j in range(9):
            site_mat[i, s, j] = xmat[s, j]


@njit(cache=True, nogil=True)
def _record(i: int, mj: MjArrays, index: AxisIndex, state: np.ndarray, sites: tuple) -> None:
    """Record i of the axes' state (q, qd in SI) and of the sites' frames."""
    qpos, qvel, _, _, _, site_xpos, site_xmat = mj
    qpos_i, qvel_i, _, _ = index
    for k in range(N_AXES):
        state[i, k] = qpos[qpos_i[k]]
        state[i, N_AXES + k] = qvel[qvel_i[k]]
    copy_sites(i, site_xpos, site_xmat, sites[0], sites[1])


@njit(cache=True, nogil=True)
def _command(
    i: int, x: np.ndarray, mj: MjArrays, index: AxisIndex, law: LawArrays, flags: tuple
) -> None:
    """The law on the state ``x`` (10,) at cycle i into ``u_raw[i]`` and the drives' commands:
    ``G x + base_i + sum_j M_kj acc_ff_ij`` (``index[3]`` the (5, 5) addresses of M's
    entries, -1 where not fed forward), plus the bias force if ``flags`` (bias, clip, u_raw)
    says so, clipped to the drive's bounds if it says so (by comparisons, so that a NaN passes
    to the divergence check as numpy's did)."""
    _, _, bias, mass, ctrl, _, _ = mj
    _, qvel_i, ctrl_i, m_adr = index
    gains, base, acc_ff, lo, hi, _ = law
    add_bias, clip, u_raw = flags
    for k in range(N_AXES):
        u = 0.0
        for j in range(2 * N_AXES):
            u += gains[k, j] * x[j]
        u = u + base[i, k]
        for j in range(N_AXES):  # sum_j M_kj acc_j over the entries fed forward (m_adr >= 0)
            if m_adr[k, j] >= 0:
                u = u + acc_ff[i, j] * mass[m_adr[k, j]]
        if add_bias:
            u = u + bias[qvel_i[k]]
        u_raw[i, k] = u
        if clip:
            if u < lo[k]:
                u = lo[k]
            elif u > hi[k]:
                u = hi[k]
        ctrl[ctrl_i[k]] = u


@njit(cache=True, nogil=True)
def ideal_cycle(
    i: int,
    mj: MjArrays,
    index: AxisIndex,
    law: LawArrays,
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Cycle i after ``mj_step1``: record the state and the sites, evaluate the law, write
    the drives' commands.

    ``mj`` is MjData's (qpos, qvel, qfrc_bias, M, ctrl, site_xpos, site_xmat); ``index`` the
    axes' (qpos, dof, actuator) addresses and M's diagonal addresses; ``law`` the gains
    (5, 10), base (N, 5), acc_ff (N, 5), the drive's bounds and whether to clip; ``out`` the
    records state (N, 10), u_raw (N, 5), site_pos (N, S, 3) and site_mat (N, S, 9)."""
    state, u_raw, site_pos, site_mat = out
    _record(i, mj, index, state, (site_pos, site_mat))
    _command(i, state[i], mj, index, law, (True, law[5], u_raw))


@njit(cache=True, nogil=True)
def _finish_cycle(
    steps: tuple,
    addresses: tuple[int, int],
    cycle: tuple[int, int],
    qacc_out: tuple[np.ndarray, np.ndarray],
    qvel_i: np.ndarray,
) -> None:
    """The rest of cycle i after its law: ``mj_step2``, the axes' qacc into ``qdd_si[i]``,
    then ``mj_step`` of the remaining substeps (``cycle`` is (i, remaining substeps))."""
    _, step2, step = steps
    model, data = addresses
    i, rest = cycle
    qacc, qdd_si = qacc_out
    step2(model, data)
    for k in range(N_AXES):
        qdd_si[i, k] = qacc[qvel_i[k]]
    for _ in range(rest):
        step(model, data)


@njit(cache=True)
def ideal_block(
    steps: tuple,  # (mj_step1, mj_step2, mj_step), ctypes functions of (model, data) addresses
    addresses: tuple[int, int],
    clock: np.ndarray,
    cycles: tuple[int, int, int],
    mj: MjArrays,
    index: AxisIndex,
    law: LawArrays,
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    qacc_out: tuple[np.ndarray, np.ndarray],
    clock_floor: np.ndarray,
    checks: tuple,
) -> int:
    """Cycles ``start`` to ``stop`` − 1 of the ideal loop, MuJoCo's steps called in C: per
    cycle ``mj_step1``, `ideal_cycle`, ``mj_step2``, the axes' qacc into ``qdd_si[i]``, then
    ``mj_step`` of the remaining substeps; each check block checked where it ends
    (`block_done`). ``cycles`` is (start, stop, remaining substeps); ``clock`` is a view on
    ``mjData.time``; ``qacc_out`` is (MjData's qacc, qdd_si).

    Returns ``stop``, the first cycle whose clock reads below ``clock_floor`` (MuJoCo reset
    the data in the cycle before it), as the Python loop checks, or the end of a block that
    failed its check (``checks``' mark says so)."""
    start, stop, rest = cycles
    for i in range(start, stop):
        if clock[0] < clock_floor[i]:
            return i
        steps[0](addresses[0], addresses[1])  # mj_step1
        ideal_cycle(i, mj, index, law, out)
        _finish_cycle(steps, addresses, (i, rest), qacc_out, index[1])
        if not block_done(i + 1, checks):
            return i + 1
    return stop


@njit(cache=True, nogil=True)
def sense(row: np.ndarray, sensor: tuple, now: np.ndarray, out: np.ndarray) -> None:
    """The state the controller acts on (`sensing.Sensor`) from the true state ``row``
    (q, qd; 10,) into ``out`` (10,), ``now`` a scratch row: each position quantised to its
    encoder's count (``r rint(q / r)``, numpy's rounding), the velocity estimated from the
    quantised positions by a first-order filter (from the true velocity on the first call),
    and each axis's sensed state taken ``delay`` cycles back in the ring.

    ``sensor`` is (resolution (5,), estimate, alpha, dt_s, delay (5,), ring (depth, 10),
    counters (2,): the cycle count and whether a position was sensed before, velocity (5,),
    previous (5,))."""
    resolution, estimate, alpha, dt_s, delay, ring, counters, velocity, previous = sensor
    for k in range(N_AXES):
        q = row[k]
        r = resolution[k]
        if r > 0.0:
            q = r * np.rint(q / r)
        qd = row[N_AXES + k]
        if estimate:
            if counters[1]:
                raw = (q - previous[k]) / dt_s
                velocity[k] = velocity[k] + alpha * (raw - velocity[k])
            else:
                velocity[k] = qd  # started on the reference state: its velocity
            previous[k] = q
            qd = velocity[k]
        now[k] = q
        now[N_AXES + k] = qd
    counters[1] = 1
    depth = ring.shape[0]
    if depth == 1:
        for j in range(2 * N_AXES):
            out[j] = now[j]
        return
    count = counters[0]
    for j in range(2 * N_AXES):
        ring[count % depth, j] = now[j]
    for k in range(N_AXES):
        back = max(count - delay[k], 0) % depth  # the first sensed state before that
        out[k] = ring[back, k]
        out[N_AXES + k] = ring[back, N_AXES + k]
    counters[0] = count + 1


@njit(cache=True, nogil=True)
def sensed_cycle(
    i: int,
    mj: MjArrays,
    index: AxisIndex,
    law: LawArrays,
    sensor: tuple,
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """`ideal_cycle` with the law on the sensed state (`sense`): gravity compensated only if
    ``law[5]`` says so, the command always clipped. ``out`` is (state, u_raw, site_pos,
    site_mat, qd_sensed, scratch (2, 10))."""
    state, u_raw, site_pos, site_mat, qd_sensed, scratch = out
    _record(i, mj, index, state, (site_pos, site_mat))
    sensed = scratch[1]
    sense(state[i], sensor, scratch[0], sensed)
    for k in range(N_AXES):
        qd_sensed[i, k] = sensed[N_AXES + k]
    _command(i, sensed, mj, index, law, (law[5], True, u_raw))


@njit(cache=True)
def sensed_block(
    steps: tuple,
    addresses: tuple[int, int],
    clock: np.ndarray,
    cycles: tuple[int, int, int],
    args: tuple,
    qacc_out: tuple[np.ndarray, np.ndarray],
    clock_floor: np.ndarray,
    checks: tuple,
) -> int:
    """`ideal_block` with `sensed_cycle` (``args`` its (mj, index, law, sensor, out))."""
    start, stop, rest = cycles
    mj, index, law, sensor, out = args
    for i in range(start, stop):
        if clock[0] < clock_floor[i]:
            return i
        steps[0](addresses[0], addresses[1])  # mj_step1
        sensed_cycle(i, mj, index, law, sensor, out)
        _finish_cycle(steps, addresses, (i, rest), qacc_out, index[1])
        if not block_done(i + 1, checks):
            return i + 1
    return stop


@njit(cache=True, nogil=True)
def block_clear(
    cycles: tuple[int, int],
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    state: np.ndarray,
    u_raw: np.ndarray,
    si: np.ndarray,
    diverged_si: np.ndarray,
    lag_s: np.ndarray,
    alarm_si: np.ndarray,
) -> bool:
    """Whether cycles ``start`` to ``stop`` − 1 pass the servo loop's block check with
    nothing to report: every tracking error within its divergence bound
    ``diverged_si + lag_s |qd_ref si|`` and its following-error limit ``alarm_si``, every
    command finite. The same operations as the check's numpy, so a False sends the block to
    it and a True is what it would find."""
    start, stop = cycles
    for i in range(start, stop):
        for k in range(N_AXES):
            error = abs(q_ref[i, k] - state[i, k])
            if not error <= diverged_si[k] + lag_s[k] * abs(qd_ref[i, k] * si[k]):
                return False
            if error > alarm_si[k] or not math.isfinite(u_raw[i, k]):
                return False
    return True


@njit(cache=True, nogil=True)
def block_done(i_next: int, checks: tuple) -> bool:
    """The servo loop's block check inside a compiled loop, after the cycle before
    ``i_next``: where a check block ends (on the run's grid of ``every`` cycles, or at the
    last cycle to run), whether its cycles passed (`block_clear`, and MuJoCo counted no
    instability warning); True where no block ends.

    ``checks`` is ((grid offset, every, last), mark, `block_clear`'s arrays, MjData's warning
    counters, the instability warnings' indices); ``mark`` (2,) holds the first cycle of the
    block being stepped (advanced past each block that passes) and a flag set where one
    fails, for the Python check to name its failure."""
    grid, mark, clear, warnings, which = checks
    offset, every, last = grid
    if (i_next + offset) % every != 0 and i_next != last:
        return True
    passed = True
    for w in which:
        if warnings[w] != 0:
            passed = False
    q_ref, qd_ref, state, u_raw, si, diverged_si, lag_s, alarm_si = clear
    if passed:
        passed = block_clear(
            (mark[0], i_next), q_ref, qd_ref, state, u_raw, si, diverged_si, lag_s, alarm_si
        )
    if passed:
        mark[0] = i_next
    else:
        mark[1] = 1
    return passed


@njit(cache=True, nogil=True)
def friction_rest(
    steps: tuple,
    addresses: tuple[int, int],
    cycle: tuple[int, int],
    fmj: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    fr: tuple,
    findex: tuple[np.ndarray, np.ndarray],
    records: tuple[np.ndarray, np.ndarray],
) -> None:
    """The substeps of cycle i after its law under LuGre friction (`machine_sim.control.lugre`):
    each substep (``mj_step1`` after the first) the friction force and its exact feed-forward
    (`lugre.friction_substep`) and ``mj_step2``; the first substep's feed-forward joins
    ``u_raw[i]`` and its qacc ``qdd_si[i]``. ``cycle`` is (i, substeps); ``fmj`` MjData's
    (qvel, qfrc_applied, ctrl, qacc); ``findex`` the axes' (dof, actuator) addresses;
    ``records`` (u_raw, qdd_si)."""
    step1, step2, _ = steps
    model, data = addresses
    i, substeps = cycle
    qvel, applied, ctrl, qacc = fmj
    u_raw, qdd_si = records
    dofs = findex[0]
    force, feed, u = fr[4], fr[5], fr[6]
    for k in range(N_AXES):
        u[k] = u_raw[i, k]
    for sub in range(substeps):
        if sub:
            step1(model, data)
        friction_substep(fr, qvel, applied, ctrl, findex)
        if sub == 0:
            for k in range(N_AXES):
                u_raw[i, k] = u[k] + feed[k] * force[k]
        step2(model, data)
        if sub == 0:
            for k in range(N_AXES):
                qdd_si[i, k] = qacc[dofs[k]]


@njit(cache=True)
def ideal_friction_block(
    steps: tuple,
    addresses: tuple[int, int],
    clock: np.ndarray,
    cycles: tuple[int, int, int],
    args: tuple,
    friction: tuple,
    clock_floor: np.ndarray,
    checks: tuple,
) -> int:
    """`ideal_block` under LuGre friction: per cycle ``mj_step1``, `ideal_cycle`, then
    `friction_rest` (``cycles`` is (start, stop, substeps); ``args`` (mj, index, law, out);
    ``friction`` (fmj, fr, findex, (u_raw, qdd_si)))."""
    start, stop, substeps = cycles
    mj, index, law, out = args
    fmj, fr, findex, records = friction
    for i in range(start, stop):
        if clock[0] < clock_floor[i]:
            return i
        steps[0](addresses[0], addresses[1])  # mj_step1
        ideal_cycle(i, mj, index, law, out)
        friction_rest(steps, addresses, (i, substeps), fmj, fr, findex, records)
        if not block_done(i + 1, checks):
            return i + 1
    return stop


@njit(cache=True)
def sensed_friction_block(
    steps: tuple,
    addresses: tuple[int, int],
    clock: np.ndarray,
    cycles: tuple[int, int, int],
    args: tuple,
    friction: tuple,
    clock_floor: np.ndarray,
    checks: tuple,
) -> int:
    """`sensed_block` under LuGre friction (`ideal_friction_block` with `sensed_cycle`;
    ``args`` its (mj, index, law, sensor, out))."""
    start, stop, substeps = cycles
    mj, index, law, sensor, out = args
    fmj, fr, findex, records = friction
    for i in range(start, stop):
        if clock[0] < clock_floor[i]:
            return i
        steps[0](addresses[0], addresses[1])  # mj_step1
        sensed_cycle(i, mj, index, law, sensor, out)
        friction_rest(steps, addresses, (i, substeps), fmj, fr, findex, records)
        if not block_done(i + 1, checks):
            return i + 1
    return stop
