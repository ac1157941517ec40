"""The leading-order kernel's per-element arithmetic, compiled (numba).

The formulas are those of `g4._dq` (its module docstring: the dual-quaternion limit of G4,
closed-form exp and log of eq. 18, their series below h = 0.1); this module only evaluates
them element by element on contiguous rows, ``(N, 4)`` quaternions and ``(N,)`` scalars, so
that a product, a log, an exp, a power or a slerp is one pass over memory instead of a few
dozen numpy temporaries. `g4._dq` broadcasts its arguments to rows and calls these.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SERIES_BELOW = 0.1  # the half-angle below which f and g are their series (g4._dq)
FULL_TURN_SIN = 1e-9  # |sin h| below which a scalar part of −|q| is a full turn


@njit(cache=True, nogil=True, error_model="numpy")
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product (scalar, i, j, k)."""
    return (
        (a0 * b0 - a1 * b1) - (a2 * b2 + a3 * b3),
        (a0 * b1 + a1 * b0) + (a2 * b3 - a3 * b2),
        (a0 * b2 - a1 * b3) + (a2 * b0 + a3 * b1),
        (a0 * b3 + a1 * b2) + (a3 * b0 - a2 * b1),
    )


@njit(cache=True, nogil=True, error_model="numpy")
def _f(h: float, s: float, c: float) -> float:
    """f(h) = (sin h − h cos h) / sin³ h (its series below `SERIES_BELOW`)."""
    if h < SERIES_BELOW:
        h2 = h * h
        return 1 / 3 + h2 * (2 / 15 + h2 * (2 / 63 + h2 * (4 / 675 + h2 * (2 / 2079))))
    return (s - h * c) / (s * s * s)


@njit(cache=True, nogil=True, error_model="numpy")
def _g(h: float) -> float:
    """g(h) = (cos h − sin h / h) / h² (its series below `SERIES_BELOW`)."""
    h2 = h * h
    if h < SERIES_BELOW:
        return -1 / 3 + h2 * (1 / 30 + h2 * (-1 / 840 + h2 * (1 / 45360 - h2 / 3991680)))
    return (math.cos(h) - math.sin(h) / h) / h2


@njit(cache=True, nogil=True, error_model="numpy")
def _log(q0, q1, q2, q3, p0, p1, p2, p3):
    """log(q + I p) = (ln a, b/a, A, B) of `g4._dq.dq_log`, and whether it is a full turn."""
    a = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    r0, r1, r2, r3 = q0 / a, q1 / a, q2 / a, q3 / a
    b = p0 * r0 + p1 * r1 + p2 * r2 + p3 * r3
    u0, u1, u2, u3 = (p0 - b * r0) / a, (p1 - b * r1) / a, (p2 - b * r2) / a, (p3 - b * r3) / a
    s = math.sqrt(r1 * r1 + r2 * r2 + r3 * r3)
    full_turn = r0 < 0.0 and s < FULL_TURN_SIN
    h = math.atan2(s, r0)
    k = h / math.sin(h) if h > 0.0 else 1.0
    coef = (r0 * (r1 * u1 + r2 * u2 + r3 * u3) - s * s * u0) * _f(h, s, r0)
    return (
        math.log(a),
        b / a,
        k * r1,
        k * r2,
        k * r3,
        k * u1 + coef * r1,
        k * u2 + coef * r2,
        k * u3 + coef * r3,
        full_turn,
    )


@njit(cache=True, nogil=True, error_model="numpy")
def _exp(ln_a, beta, x1, x2, x3, y1, y2, y3):
    """exp(ln a + β I + A + I B) as (q, p) (`g4._dq.dq_exp`)."""
    h = math.sqrt(x1 * x1 + x2 * x2 + x3 * x3)
    sinc = math.sin(h) / h if h > 0.0 else 1.0
    ab = x1 * y1 + x2 * y2 + x3 * y3
    scale = math.exp(ln_a)
    ss = scale * sinc
    gg = scale * _g(h) * ab
    q0, q1, q2, q3 = scale * math.cos(h), ss * x1, ss * x2, ss * x3
    p0 = -ss * ab + beta * q0
    p1 = ss * y1 + gg * x1 + beta * q1
    p2 = ss * y2 + gg * x2 + beta * q2
    p3 = ss * y3 + gg * x3 + beta * q3
    return q0, q1, q2, q3, p0, p1, p2, p3


@njit(cache=True, nogil=True, error_model="numpy")
def _power(q0, q1, q2, q3, p0, p1, p2, p3, t):
    """(q + I p)^t = exp(t log(q + I p)) (§3), and whether the log was a full turn."""
    la, be, x1, x2, x3, y1, y2, y3, bad = _log(q0, q1, q2, q3, p0, p1, p2, p3)
    out = _exp(t * la, t * be, t * x1, t * x2, t * x3, t * y1, t * y2, t * y3)
    return out, bad


@njit(cache=True, nogil=True, error_model="numpy")
def qmul_rows(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = a[i] b[i]``, quaternions of shape ``(N, 4)``."""
    for i in range(a.shape[0]):
        r = _qmul(a[i, 0], a[i, 1], a[i, 2], a[i, 3], b[i, 0], b[i, 1], b[i, 2], b[i, 3])
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = r


@njit(cache=True, nogil=True, error_model="numpy")
def mul_rows(
    q1: np.ndarray, p1: np.ndarray, q2: np.ndarray, p2: np.ndarray, oq: np.ndarray, op: np.ndarray
) -> None:
    """(q1 + I p1)(q2 + I p2) = q1 q2 + I (q1 p2 + p1 q2), row by row."""
    for i in range(q1.shape[0]):
        a0, a1, a2, a3 = q1[i, 0], q1[i, 1], q1[i, 2], q1[i, 3]
        b0, b1, b2, b3 = q2[i, 0], q2[i, 1], q2[i, 2], q2[i, 3]
        r = _qmul(a0, a1, a2, a3, b0, b1, b2, b3)
        u = _qmul(a0, a1, a2, a3, p2[i, 0], p2[i, 1], p2[i, 2], p2[i, 3])
        v = _qmul(p1[i, 0], p1[i, 1], p1[i, 2], p1[i, 3], b0, b1, b2, b3)
        for k in range(4):
            oq[i, k] = r[k]
            op[i, k] = u[k] + v[k]


@njit(cache=True, nogil=True, error_model="numpy")
def log_rows(q: np.ndarray, p: np.ndarray, out: np.ndarray) -> int:
    """Row by row the log as ``(ln a, A, b/a, B)`` in ``out`` ``(N, 8)``; the index of the
    first full turn, or −1."""
    first = -1
    for i in range(q.shape[0]):
        r = _log(q[i, 0], q[i, 1], q[i, 2], q[i, 3], p[i, 0], p[i, 1], p[i, 2], p[i, 3])
        out[i, 0], out[i, 4] = r[0], r[1]
        out[i, 1], out[i, 2], out[i, 3] = r[2], r[3], r[4]
        out[i, 5], out[i, 6], out[i, 7] = r[5], r[6], r[7]
        if r[8] and first < 0:
            first = i
    return first


@njit(cache=True, nogil=True, error_model="numpy")
def exp_rows(x: np.ndarray, oq: np.ndarray, op: np.ndarray) -> None:
    """Row by row exp of logs ``(ln a, A, β, B)`` of shape ``(N, 8)``."""
    for i in range(x.shape[0]):
        r = _exp(x[i, 0], x[i, 4], x[i, 1], x[i, 2], x[i, 3], x[i, 5], x[i, 6], x[i, 7])
        for k in range(4):
            oq[i, k] = r[k]
            op[i, k] = r[4 + k]


@njit(cache=True, nogil=True, error_model="numpy")
def power_rows(q: np.ndarray, p: np.ndarray, t: np.ndarray, oq: np.ndarray, op: np.ndarray) -> int:
    """Row by row (q + I p)^t; the index of the first full turn, or −1."""
    first = -1
    for i in range(q.shape[0]):
        r, bad = _power(
            q[i, 0], q[i, 1], q[i, 2], q[i, 3], p[i, 0], p[i, 1], p[i, 2], p[i, 3], t[i]
        )
        for k in range(4):
            oq[i, k] = r[k]
            op[i, k] = r[4 + k]
        if bad and first < 0:
            first = i
    return first


@njit(cache=True, nogil=True, error_model="numpy")
def slerp_rows(
    q0: np.ndarray,
    p0: np.ndarray,
    q1: np.ndarray,
    p1: np.ndarray,
    t: np.ndarray,
    shortest: bool,
    oq: np.ndarray,
    op: np.ndarray,
) -> int:
    """Row by row S0 (S̄0 S1)^t (eq. 9), with the §5 sign check when ``shortest``; the index
    of the first relative motion that is a full turn, or −1."""
    first = -1
    for i in range(q0.shape[0]):
        a0, a1, a2, a3 = q0[i, 0], -q0[i, 1], -q0[i, 2], -q0[i, 3]  # S̄0
        c0, c1, c2, c3 = p0[i, 0], -p0[i, 1], -p0[i, 2], -p0[i, 3]
        b0, b1, b2, b3 = q1[i, 0], q1[i, 1], q1[i, 2], q1[i, 3]
        u = _qmul(a0, a1, a2, a3, b0, b1, b2, b3)
        v = _qmul(a0, a1, a2, a3, p1[i, 0], p1[i, 1], p1[i, 2], p1[i, 3])
        w = _qmul(c0, c1, c2, c3, b0, b1, b2, b3)
        sign = -1.0 if shortest and u[0] < 0.0 else 1.0  # §5: −S1, the same pose
        r, bad = _power(
            sign * u[0],
            sign * u[1],
            sign * u[2],
            sign * u[3],
            sign * (v[0] + w[0]),
            sign * (v[1] + w[1]),
            sign * (v[2] + w[2]),
            sign * (v[3] + w[3]),
            t[i],
        )
        s0, s1, s2, s3 = q0[i, 0], q0[i, 1], q0[i, 2], q0[i, 3]
        x = _qmul(s0, s1, s2, s3, r[0], r[1], r[2], r[3])
        y = _qmul(s0, s1, s2, s3, r[4], r[5], r[6], r[7])
        z = _qmul(p0[i, 0], p0[i, 1], p0[i, 2], p0[i, 3], r[0], r[1], r[2], r[3])
        for k in range(4):
            oq[i, k] = x[k]
            op[i, k] = y[k] + z[k]
        if bad and first < 0:
            first = i
    return first


@njit(cache=True, nogil=True, error_model="numpy")
def leading_rows(
    flat: np.ndarray,
    q_slot: np.ndarray,
    p_slot: np.ndarray,
    p_sign: np.ndarray,
    bad_slot: np.ndarray,
    rtol_sq: float,
    oq: np.ndarray,
    op: np.ndarray,
) -> int:
    """Gather ``(q, p)`` out of flattened coefficients ``(N, 16 K)`` (slots ``q_slot``,
    ``p_slot``, the signs ``p_sign``) and check the leading form in the same pass: the squared
    size of the slots flagged in ``bad_slot`` must be at most ``rtol_sq`` of q's and p's, and q
    must not vanish. Returns the first row that fails, or −1."""
    first = -1
    for i in range(flat.shape[0]):
        good = 0.0
        q_sq = 0.0
        for k in range(4):
            x = flat[i, q_slot[k]]
            y = flat[i, p_slot[k]] * p_sign[k]
            oq[i, k] = x
            op[i, k] = y
            q_sq += x * x
            good += y * y
        good += q_sq
        bad = 0.0
        for j in range(bad_slot.shape[0]):
            if bad_slot[j]:
                bad += flat[i, j] * flat[i, j]
        if first < 0 and (q_sq == 0.0 or bad > rtol_sq * max(good, 1e-300)):
            first = i
    return first


@njit(cache=True, nogil=True, error_model="numpy")
def scan_rows(
    flat: np.ndarray,
    q_slot: np.ndarray,
    p_slot: np.ndarray,
    p_sign: np.ndarray,
    bad_slot: np.ndarray,
    rtol_sq: float,
    oq: np.ndarray,
    op: np.ndarray,
) -> tuple[int, int]:
    """The finiteness of every coefficient, then (if all are finite) `leading_rows`, in one
    call: the first row that is not in leading form (or −1) and the first row with a NaN or an
    infinity (or −1)."""
    first_nonfinite = -1
    for i in range(flat.shape[0]):
        for j in range(flat.shape[1]):
            if not math.isfinite(flat[i, j]):
                first_nonfinite = i
                break
        if first_nonfinite >= 0:
            break
    if first_nonfinite >= 0:
        return -1, first_nonfinite
    return leading_rows(flat, q_slot, p_slot, p_sign, bad_slot, rtol_sq, oq, op), -1


@njit(cache=True, nogil=True, error_model="numpy")
def write_leading(
    q: np.ndarray,
    p: np.ndarray,
    q_slot: np.ndarray,
    p_slot: np.ndarray,
    p_sign: np.ndarray,
    flat: np.ndarray,
) -> None:
    """The coefficients ``(N, 16 K)`` of the even elements q + I p, zero elsewhere."""
    for i in range(flat.shape[0]):
        for j in range(flat.shape[1]):
            flat[i, j] = 0.0
        for k in range(4):
            flat[i, q_slot[k]] = q[i, k]
            flat[i, p_slot[k]] = p[i, k] * p_sign[k]


@njit(cache=True, nogil=True, error_model="numpy")
def apply_matrix(m: np.ndarray, points: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = R points[i] + t`` for the homogeneous matrix ``m`` = [R t; 0 1]."""
    r00, r01, r02, t0 = m[0, 0], m[0, 1], m[0, 2], m[0, 3]
    r10, r11, r12, t1 = m[1, 0], m[1, 1], m[1, 2], m[1, 3]
    r20, r21, r22, t2 = m[2, 0], m[2, 1], m[2, 2], m[2, 3]
    for i in range(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        out[i, 0] = r00 * x + r01 * y + r02 * z + t0
        out[i, 1] = r10 * x + r11 * y + r12 * z + t1
        out[i, 2] = r20 * x + r21 * y + r22 * z + t2


# -- the interpolating spline's solve (g4._spline), on 8-vectors (q, p) and logs
# (ln a, A, β, B) --------------------------------------------------------------------------


@njit(cache=True, nogil=True, error_model="numpy")
def _mul8(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    r = _qmul(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])
    u = _qmul(a[0], a[1], a[2], a[3], b[4], b[5], b[6], b[7])
    v = _qmul(a[4], a[5], a[6], a[7], b[0], b[1], b[2], b[3])
    for k in range(4):
        out[k] = r[k]
        out[4 + k] = u[k] + v[k]


@njit(cache=True, nogil=True, error_model="numpy")
def _rev_mul8(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """ā b."""
    c = np.empty(8)
    c[0], c[4] = a[0], a[4]
    for k in range(1, 4):
        c[k], c[4 + k] = -a[k], -a[4 + k]
    _mul8(c, b, out)


@njit(cache=True, nogil=True, error_model="numpy")
def _log_into(x: np.ndarray, out: np.ndarray) -> None:
    r = _log(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7])
    out[0], out[1], out[2], out[3] = r[0], r[2], r[3], r[4]
    out[4], out[5], out[6], out[7] = r[1], r[5], r[6], r[7]


@njit(cache=True, nogil=True, error_model="numpy")
def _exp_into(y: np.ndarray, scale: float, out: np.ndarray) -> None:
    """exp(scale · y) for a log y laid out (ln a, A, β, B)."""
    r = _exp(
        scale * y[0],
        scale * y[4],
        scale * y[1],
        scale * y[2],
        scale * y[3],
        scale * y[5],
        scale * y[6],
        scale * y[7],
    )
    for k in range(8):
        out[k] = r[k]


@njit(cache=True, nogil=True, error_model="numpy")
def _outer8(c: np.ndarray, k0: int, k1: int, k2: int, k3: int, out: np.ndarray) -> None:
    """The not-a-knot outer control beyond ``c[k0]``: C_k0 exp(−6 ξ_1 + 4 ξ_2 − ξ_3),
    ξ_j = log(C̄_k0 C_kj) (g4._spline._outer)."""
    rel = np.empty(8)
    xi = np.empty(8)
    acc = np.zeros(8)
    for kj, w in ((k1, -6.0), (k2, 4.0), (k3, -1.0)):
        _rev_mul8(c[k0], c[kj], rel)
        _log_into(rel, xi)
        for m in range(8):
            acc[m] += w * xi[m]
    _exp_into(acc, 1.0, rel)
    _mul8(c[k0], rel, out)


@njit(cache=True, nogil=True, error_model="numpy")
def _pad_and_logs(c: np.ndarray, padded: np.ndarray, logs: np.ndarray) -> None:
    """C_{−1} … C_{n+1} (the not-a-knot ends) and log(C̄_{k−1} C_k) at k ≥ 1."""
    n1 = c.shape[0]
    for i in range(n1):
        padded[i + 1] = c[i]
    _outer8(c, 0, 1, 2, 3, padded[0])
    _outer8(c, n1 - 1, n1 - 2, n1 - 3, n1 - 4, padded[n1 + 1])
    rel = np.empty(8)
    logs[0] = 0.0
    for k in range(1, n1 + 2):
        _rev_mul8(padded[k - 1], padded[k], rel)
        _log_into(rel, logs[k])


@njit(cache=True, nogil=True, error_model="numpy")
def _origin(x: np.ndarray) -> tuple[float, float, float]:
    """Where q + I p takes the origin: 2 vec(q̄ p) / |q|² with the signs (−, +, −) of the
    kernel's translation slots (`g4._element._matrix_from_leading`)."""
    n2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]
    r = _qmul(x[0], -x[1], -x[2], -x[3], x[4], x[5], x[6], x[7])
    return -2.0 * r[1] / n2, 2.0 * r[2] / n2, -2.0 * r[3] / n2


@njit(cache=True, nogil=True, error_model="numpy")
def _knot_miss(padded: np.ndarray, logs: np.ndarray, target: np.ndarray) -> float:
    """The largest distance between a knot's S_i(0) and its pose, origin to origin."""
    value, part, step = np.empty(8), np.empty(8), np.empty(8)
    worst = 0.0
    for i in range(target.shape[0]):
        _exp_into(logs[i + 1], 5.0 / 6.0, step)
        _mul8(padded[i], step, part)
        _exp_into(logs[i + 2], 1.0 / 6.0, step)
        _mul8(part, step, value)
        a, b = _origin(value), _origin(target[i])
        worst = max(worst, math.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2))
    return worst


@njit(cache=True, nogil=True, error_model="numpy")
def spline_solve(
    target: np.ndarray,
    spread: np.ndarray,
    rot_tol: float,
    tra_tol: float,
    max_steps: int,
    padded_out: np.ndarray,
    logs_out: np.ndarray,
) -> tuple[int, float]:
    """The control poses of the interpolating cumulative B-spline of each line (the solve of
    `g4._spline.interpolating_spline`, line by line): ``target`` (L, n + 1, 8) as (q, p);
    ``padded_out`` (L, n + 3, 8) receives C_{−1} … C_{n+1}, ``logs_out`` (L, n + 3, 8) the
    relative logs. Returns the most Newton-like steps a line took and the largest distance of
    a knot's spline pose from its target (origins)."""
    n_lines, n1 = target.shape[0], target.shape[1]
    most = 0
    miss = 0.0
    c = np.empty((n1, 8))
    r = np.empty((n1, 8))
    value = np.empty(8)
    part = np.empty(8)
    step = np.empty(8)
    for line in range(n_lines):
        padded, logs = padded_out[line], logs_out[line]
        c[:, :] = target[line]
        steps = 0
        for steps in range(1, max_steps + 1):  # noqa: B007
            _pad_and_logs(c, padded, logs)
            worst_rot, worst_tra = 0.0, 0.0
            for i in range(n1):  # S_i(0) = C_{i−1} D_i^{5/6} D_{i+1}^{1/6}, and its miss
                _exp_into(logs[i + 1], 5.0 / 6.0, step)
                _mul8(padded[i], step, part)
                _exp_into(logs[i + 2], 1.0 / 6.0, step)
                _mul8(part, step, value)
                _rev_mul8(value, target[line, i], part)
                _log_into(part, r[i])
                for m in range(1, 4):
                    worst_rot = max(worst_rot, abs(r[i, m]))
                    worst_tra = max(worst_tra, abs(r[i, 4 + m]))
            if worst_rot <= rot_tol and worst_tra <= tra_tol:
                break
            for i in range(n1):  # C_i ← C_i exp(δ_i), δ = the Euclidean inverse · residuals
                for m in range(8):
                    acc = 0.0
                    for j in range(n1):
                        acc += spread[i, j] * r[j, m]
                    step[m] = acc
                _exp_into(step, 1.0, part)
                _mul8(c[i].copy(), part, c[i])
        _pad_and_logs(c, padded, logs)
        most = max(most, steps)
        miss = max(miss, _knot_miss(padded, logs, target[line]))
    return most, miss
