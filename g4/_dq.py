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
"""

from __future__ import annotations

import numpy as np

from g4._errors import G4Error

__all__ = [
    "dq_conj",
    "dq_exp",
    "dq_log",
    "dq_mul",
    "dq_normalize",
    "qmul",
]

# Below this rotation half-angle the series forms of f and g are used (see module docstring).
_SERIES_BELOW = 0.1


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions ``(..., 4)`` as (scalar, i, j, k).

    The arithmetic runs on contiguous component arrays (one copy in, one out): on strided
    columns of ``(N, 4)`` arrays it is several times slower.
    """
    shape = np.broadcast_shapes(a.shape, b.shape)
    a0, a1, a2, a3 = np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, 4).T)
    b0, b1, b2, b3 = np.ascontiguousarray(np.broadcast_to(b, shape).reshape(-1, 4).T)
    out = np.empty((4, a0.size))
    np.subtract(a0 * b0 - a1 * b1, a2 * b2 + a3 * b3, out=out[0])
    np.add(a0 * b1 + a1 * b0, a2 * b3 - a3 * b2, out=out[1])
    np.add(a0 * b2 - a1 * b3, a2 * b0 + a3 * b1, out=out[2])
    np.add(a0 * b3 + a1 * b2, a3 * b0 - a2 * b1, out=out[3])
    return out.T.reshape(shape)


def _conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def dq_conj(q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reverse S̄ (eq. under (5)): conjugates both parts; I is its own reverse."""
    return _conj(q), _conj(p)


def dq_mul(
    q1: np.ndarray, p1: np.ndarray, q2: np.ndarray, p2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(q1 + I p1)(q2 + I p2) = q1 q2 + I (q1 p2 + p1 q2), dropping I² = ε → 0."""
    return qmul(q1, q2), qmul(q1, p2) + qmul(p1, q2)


def dq_normalize(
    q: np.ndarray, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Split S = (a + bI)·R. Returns ``(a, b, qR, pR)`` with R unit (|qR| = 1, qR·pR = 0).

    The caller guarantees |q| > 0.
    """
    a = _norm(q)
    qr = q / a[..., None]
    b = np.einsum("...i,...i->...", p, qr)
    pr = (p - b[..., None] * qr) / a[..., None]
    return a, b, qr, pr


def _norm(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", x, x))


def _h_over_sin(h: np.ndarray) -> np.ndarray:
    return 1.0 / np.sinc(h / np.pi)


def _f(h: np.ndarray, s: np.ndarray, c: np.ndarray) -> np.ndarray:
    """f(h) = (sin h − h cos h) / sin³ h."""
    h2 = h * h
    series = 1 / 3 + h2 * (2 / 15 + h2 * (2 / 63 + h2 * (4 / 675 + h2 * (2 / 2079))))
    with np.errstate(divide="ignore", invalid="ignore"):
        exact = (s - h * c) / (s * s * s)
    return np.where(h < _SERIES_BELOW, series, exact)


def _g(h: np.ndarray) -> np.ndarray:
    """g(h) = (cos h − sin h / h) / h²."""
    h2 = h * h
    series = -1 / 3 + h2 * (1 / 30 + h2 * (-1 / 840 + h2 * (1 / 45360 - h2 / 3991680)))
    with np.errstate(divide="ignore", invalid="ignore"):
        exact = (np.cos(h) - np.sinc(h / np.pi)) / h2
    return np.where(h < _SERIES_BELOW, series, exact)


def dq_log(q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Log of S = q + I p (|q| > 0, no full turn). Returns ``(ln a, b/a, A, B)``.

    ``ln a`` and ``b/a`` are the scalar and pseudo-scalar (I) parts of the log; ``A`` and ``B``
    are the pure-quaternion rotation and translation parts (eq. 18).
    """
    a, b, qr, pr = dq_normalize(q, p)
    c = qr[..., 0]
    v = qr[..., 1:]
    s = _norm(v)
    # A full turn (q = −|q|): the rotation is the identity but its axis, and so the screw, is
    # undetermined; f(h) below has a pole there. 1e-9 is far above round-off in s.
    if np.any((c < 0) & (s < 1e-9)):
        raise G4Error(
            "log of a full turn (scalar part −|S|, rotation through 2π): the screw axis is "
            "undetermined; negate the element (the same transform) to take the short way"
        )
    h = np.arctan2(s, c)
    k = _h_over_sin(h)
    p0 = pr[..., 0]
    pv = pr[..., 1:]
    coef = (c * np.einsum("...i,...i->...", v, pv) - s * s * p0) * _f(h, s, c)
    rot = k[..., None] * v
    tra = k[..., None] * pv + coef[..., None] * v
    return np.log(a), b / a, rot, tra


def dq_exp(
    ln_a: np.ndarray, beta: np.ndarray, rot: np.ndarray, tra: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """exp(ln a + β I + A + I B) = a (1 + β I) exp(A + I B), returned as ``(q, p)``."""
    h = _norm(rot)
    sinc = np.sinc(h / np.pi)
    ab = np.einsum("...i,...i->...", rot, tra)
    shape = np.broadcast_shapes(h.shape, tra.shape[:-1], ln_a.shape, beta.shape)
    scale = np.exp(ln_a)
    q = np.empty((*shape, 4))
    p = np.empty((*shape, 4))
    q[..., 0] = scale * np.cos(h)
    q[..., 1:] = (scale * sinc)[..., None] * rot
    p[..., 0] = -scale * sinc * ab
    p[..., 1:] = (scale * sinc)[..., None] * tra + (scale * _g(h) * ab)[..., None] * rot
    p += beta[..., None] * q
    return q, p
