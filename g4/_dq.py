"""The leading-order kernel of even elements: closed-form exp, log and products (paper §3–5).

As ε → 0 an even element S of G4 with rotation part at ε⁰ and e0-blades at ε¹ is

    S = q + I p,   I = ε ω = ε e0123,

with q = s + a23 i + a13 j + a12 k and p = w − t1 i + t2 j − t3 k, where i = e23, j = e13,
k = e12 multiply as Hamilton's quaternions, t_m is the ε¹ coefficient of e0m and w that of ω.
I commutes with every even element and I² = ε → 0, so this is the dual-quaternion algebra. The
reverse S̄ conjugates q and p. The pseudo-scalars α + εβω of §2 are α + βI.

Exp and log are computed here in closed form:

* A non-zero even element factors as S = (a + bI)·R with a = |q| > 0, b = p·q/|q| and R a unit
  rigid transform (R R̄ = 1). The pseudo-scalar factor acts as the identity (§3).
* log R = A + I B, with A = h n and B = h m + ½δ n the screw of eq. (18): rotation 2h about the
  axis with direction n and moment m, translation −δ along it. In terms of q = c + s n
  (c = cos h, s = sin h) and p = p0 + p_v:
      A = (h / s) v,   B = (h / s) p_v + (c (v·p_v) − s² p0) f(h) v,   f(h) = (s − h c) / s³.
* exp(A + I B) = cos h + sinc(h) A + I [−sinc(h)(A·B) + sinc(h) B + g(h)(A·B) A],
  g(h) = (cos h − sinc h) / h².

f and g are evaluated from their Taylor series below h = 0.1, where the closed forms lose
digits to cancellation (f's numerator is ~h³/3); the series are truncated where the next term
is below 1e-15 at h = 0.1, so both stay accurate to ~1e-15 near the identity.

The arithmetic runs element by element in the compiled `g4._dq_kernel`; the functions here
broadcast their arguments to contiguous rows, call it and give the batch shape back.
"""

from __future__ import annotations

import numpy as np

from g4 import _dq_kernel as _k
from g4._errors import G4Error

__all__ = [
    "dq_conj",
    "dq_exp",
    "dq_log",
    "dq_mul",
    "dq_normalize",
    "dq_power",
    "dq_slerp",
    "qmul",
]

_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _rows4(x: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``x`` broadcast to ``(*shape, 4)`` as contiguous rows ``(N, 4)`` (a view when it is
    one already)."""
    if x.shape[:-1] != shape:
        x = np.broadcast_to(x, (*shape, 4))
    if x.dtype != np.float64 or not x.flags.c_contiguous:
        x = np.ascontiguousarray(x, dtype=float)
    return x.reshape(-1, 4)


def _rows1(x: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    x = np.asarray(x)
    if x.shape != shape:
        x = np.broadcast_to(x, shape)
    return np.ascontiguousarray(x, dtype=float).reshape(-1)


def _batch(*quaternions: np.ndarray, scalars: tuple[np.ndarray, ...] = ()) -> tuple[int, ...]:
    shapes = [np.shape(x)[:-1] for x in quaternions] + [np.shape(s) for s in scalars]
    first = shapes[0]
    if all(s == first for s in shapes):  # the common case, without numpy's general rule
        return first
    return np.broadcast_shapes(*shapes)


def _full_turn(first: int, shape: tuple[int, ...]) -> None:
    """Raise for the log of a full turn (scalar part −|S|, rotation through 2π), found first
    at flat row ``first`` (≥ 0) of a batch of ``shape``."""
    if first < 0:
        return
    where = f" at index {tuple(int(i) for i in np.unravel_index(first, shape))}" if shape else ""
    raise G4Error(
        f"log of a full turn (scalar part −|S|, rotation through 2π){where}: the screw axis is "
        "undetermined; negate the element (the same transform) to take the short way"
    )


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions ``(..., 4)`` as (scalar, i, j, k)."""
    shape = _batch(a, b)
    out = np.empty((*shape, 4))
    _k.qmul_rows(_rows4(a, shape), _rows4(b, shape), out.reshape(-1, 4))
    return out


def dq_conj(q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reverse S̄ (eq. under (5)): conjugates both parts; I is its own reverse."""
    return q * _CONJ, p * _CONJ


def dq_mul(
    q1: np.ndarray, p1: np.ndarray, q2: np.ndarray, p2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(q1 + I p1)(q2 + I p2) = q1 q2 + I (q1 p2 + p1 q2), dropping I² = ε → 0."""
    shape = _batch(q1, p1, q2, p2)
    oq, op = np.empty((*shape, 4)), np.empty((*shape, 4))
    a, b, c, e = (_rows4(x, shape) for x in (q1, p1, q2, p2))
    _k.mul_rows(a, b, c, e, oq.reshape(-1, 4), op.reshape(-1, 4))
    return oq, op


def dq_normalize(
    q: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split S = (a + bI)·R. Returns ``(a, b, qR, pR)`` with R unit (|qR| = 1, qR·pR = 0).

    The caller guarantees |q| > 0.
    """
    a = np.sqrt(np.einsum("...i,...i->...", q, q))
    qr = q / a[..., None]
    b = np.einsum("...i,...i->...", p, qr)
    pr = (p - b[..., None] * qr) / a[..., None]
    return a, b, qr, pr


def _log8(q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    shape = _batch(q, p)
    out = np.empty((*shape, 8))
    _full_turn(_k.log_rows(_rows4(q, shape), _rows4(p, shape), out.reshape(-1, 8)), shape)
    return out, shape


def dq_log(q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Log of S = q + I p (|q| > 0, no full turn). Returns ``(ln a, b/a, A, B)``.

    ``ln a`` and ``b/a`` are the scalar and pseudo-scalar (I) parts of the log; ``A`` and ``B``
    are the pure-quaternion rotation and translation parts (eq. 18).
    """
    out, _ = _log8(q, p)
    return out[..., 0], out[..., 4], out[..., 1:4], out[..., 5:8]


def dq_log8(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """`dq_log` as one array ``(..., 8)``: (ln a, A, b/a, B)."""
    return _log8(q, p)[0]


def dq_exp8(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`dq_exp` of logs ``(..., 8)`` laid out as `dq_log8` gives them."""
    shape = np.shape(x)[:-1]
    oq, op = np.empty((*shape, 4)), np.empty((*shape, 4))
    rows = np.ascontiguousarray(x, dtype=float).reshape(-1, 8)
    _k.exp_rows(rows, oq.reshape(-1, 4), op.reshape(-1, 4))
    return oq, op


def dq_exp(
    ln_a: np.ndarray, beta: np.ndarray, rot: np.ndarray, tra: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """exp(ln a + β I + A + I B) = a (1 + β I) exp(A + I B), returned as ``(q, p)``."""
    shape = np.broadcast_shapes(
        np.shape(rot)[:-1], np.shape(tra)[:-1], *map(np.shape, (ln_a, beta))
    )
    x = np.empty((*shape, 8))
    x[..., 0], x[..., 1:4], x[..., 4], x[..., 5:8] = ln_a, rot, beta, tra
    return dq_exp8(x)


def dq_power(q: np.ndarray, p: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q + I p)^t = exp(t log(q + I p)) (§3); ``t`` broadcasts against the batch."""
    shape = _batch(q, p, scalars=(t,))
    oq, op = np.empty((*shape, 4)), np.empty((*shape, 4))
    first = _k.power_rows(
        _rows4(q, shape), _rows4(p, shape), _rows1(t, shape), oq.reshape(-1, 4), op.reshape(-1, 4)
    )
    _full_turn(first, shape)
    return oq, op


def dq_slerp(
    q0: np.ndarray,
    p0: np.ndarray,
    q1: np.ndarray,
    p1: np.ndarray,
    t: np.ndarray,
    shortest: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """S0 (S̄0 S1)^t (eq. 9), with the §5 sign check when ``shortest``: where the scalar part
    of U = S̄0 S1 (cos ½θ) is negative the screw would turn the long way round (Figure 9), so
    −S1, the same pose, is used."""
    shape = _batch(q0, p0, q1, p1, scalars=(t,))
    oq, op = np.empty((*shape, 4)), np.empty((*shape, 4))
    a, b, c, e = (_rows4(x, shape) for x in (q0, p0, q1, p1))
    first = _k.slerp_rows(
        a, b, c, e, _rows1(t, shape), bool(shortest), oq.reshape(-1, 4), op.reshape(-1, 4)
    )
    _full_turn(first, shape)
    return oq, op
