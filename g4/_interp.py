"""Motions through poses: slerp (eq. 9), de Casteljau slerp (Table 1), the additive Bézier
combination (eq. 19), the order-3 piece through three poses (eq. 20) and composed motions
(§4.5).

All of them work on whole batches: poses of shape ``(...)`` and parameters ``t`` that broadcast
against them. Internally they run on the leading-order kernel `g4._dq`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from g4 import _dq
from g4._element import Element, power_leading
from g4._errors import G4Error

__all__ = [
    "QuadraticControl",
    "bezier_additive",
    "compose_motions",
    "de_casteljau",
    "isclose",
    "quadratic_control",
    "slerp",
]


def _t(t: float | np.ndarray) -> np.ndarray:
    tt = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(tt)):
        raise G4Error("motion parameter t contains NaN or infinity")
    return tt


def _slerp_dq(
    q0: np.ndarray,
    p0: np.ndarray,
    q1: np.ndarray,
    p1: np.ndarray,
    t: np.ndarray,
    shortest: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """S0 (S̄0 S1)^t in the kernel, with the §5 sign check when ``shortest``."""
    qu, pu = _dq.dq_mul(*_dq.dq_conj(q0, p0), q1, p1)
    if shortest:
        # §5: the scalar part of U = S̄0 S1 is cos ½θ; if it is negative the screw would turn
        # the long way round (Figure 9), so use −S1, the same pose.
        sign = np.where(qu[..., :1] < 0, -1.0, 1.0)
        qu, pu = qu * sign, pu * sign
    qt, pt = power_leading(qu, pu, t)
    return _dq.dq_mul(q0, p0, qt, pt)


def slerp(s0: Element, s1: Element, t: float | np.ndarray, *, shortest: bool = True) -> Element:
    """The slerp motion S(t) = S0 (S̄0 S1)^t of eq. (9).

    ``shortest=True`` applies the sign check of §5 (negate S1 when the scalar part of S̄0 S1 is
    negative). ``shortest=False`` keeps the signs as given, which can turn the long way round
    (Figure 9). ``t`` broadcasts against the batch shapes of ``s0`` and ``s1``.
    """
    q0, p0 = s0._leading("slerp")
    q1, p1 = s1._leading("slerp")
    q, p = _slerp_dq(q0, p0, q1, p1, _t(t), shortest)
    return Element.from_leading(q, p)


def _stack_controls(controls: Element | Sequence[Element], what: str) -> tuple[np.ndarray, ...]:
    if isinstance(controls, Element):
        if controls.ndim < 1 or controls.shape[0] < 2:
            raise G4Error(f"{what} needs at least 2 control poses along axis 0")
        stacked = controls
    else:
        items = list(controls)
        if len(items) < 2:
            raise G4Error(f"{what} needs at least 2 control poses; got {len(items)}")
        shape = np.broadcast_shapes(*(c.shape for c in items))
        stacked = Element._wrap(
            np.stack([np.broadcast_to(c.coeffs, (*shape, *c.coeffs.shape[-2:])) for c in items])
        )
    return stacked._leading(what)


def de_casteljau(
    controls: Element | Sequence[Element], t: float | np.ndarray, *, shortest: bool = True
) -> Element:
    """De Casteljau slerp of any order (Table 1): repeated slerps between neighbouring control
    poses. ``controls`` is a sequence of elements, or one element whose axis 0 runs over the
    control poses. Two controls give eq. (9); three give the order-3 piece of §6.
    """
    q, p = _stack_controls(controls, "de_casteljau")
    tt = _t(t)
    # t broadcasts against the batch shape, not against the axis of control poses.
    batch = np.broadcast_shapes(q.shape[1:-1], tt.shape)
    extra = (slice(None),) + (None,) * (len(batch) - (q.ndim - 2))
    q, p = q[extra], p[extra]
    q = np.broadcast_to(q, (q.shape[0], *batch, 4))
    p = np.broadcast_to(p, (p.shape[0], *batch, 4))
    tt = np.broadcast_to(tt, batch)
    while q.shape[0] > 1:
        q, p = _slerp_dq(q[:-1], p[:-1], q[1:], p[1:], tt, shortest)
    return Element.from_leading(q[0], p[0])


def bezier_additive(controls: Element | Sequence[Element], t: float | np.ndarray) -> Element:
    """Additive Bézier combination Σ B_i^n(t) P_i of elements (eq. 19 for three controls).

    Any non-zero result is a rigid transform (Appendix A), but the signs of the controls
    matter: give them consistent signs (neighbours' S̄_i S_(i+1) with positive scalar part).
    """
    if isinstance(controls, Element):
        items = [controls[i] for i in range(controls.shape[0])]
    else:
        items = list(controls)
    if len(items) < 2:
        raise G4Error(f"bezier_additive needs at least 2 control poses; got {len(items)}")
    tt = _t(t)
    n = len(items) - 1
    from math import comb  # noqa: PLC0415

    total = items[0].scale(comb(n, 0) * (1 - tt) ** n)
    for i in range(1, n + 1):
        total = total + items[i].scale(comb(n, i) * tt**i * (1 - tt) ** (n - i))
    return total


class QuadraticControl(NamedTuple):
    """The middle control pose Q of eq. (20) and how well it solves it."""

    control: Element
    residual_angle: np.ndarray
    residual_distance: np.ndarray
    iterations: int


def _align(q_ref: np.ndarray, q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Negate (q, p) where its rotation part points away from ``q_ref`` (the §5 check)."""
    sign = np.where(np.sum(q_ref * q, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    return q * sign, p * sign


def _residual(qf: np.ndarray, pf: np.ndarray, q1: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Screw (A, B) of the motion from S(½) to S1, as a 6-vector ``(..., 6)``."""
    qe, pe = _dq.dq_mul(*_dq.dq_conj(qf, pf), q1, p1)
    qe, pe = _align(np.array([1.0, 0, 0, 0]), qe, pe)
    _, _, rot, tra = _dq.dq_log(qe, pe)
    return np.concatenate((rot, tra), axis=-1)


def quadratic_control(
    s0: Element,
    s1: Element,
    s2: Element,
    *,
    tol: float = 1e-13,
    max_iterations: int = 20,
) -> QuadraticControl:
    """Solve eq. (20) for the middle control pose Q of the order-3 de Casteljau piece
    S0 → S2 that passes through S1 at t = ½.

    Newton's method on the six screw coordinates of Q (Q ← Q exp(δ)), started from the
    additive Q0 of eq. (19) as the paper recommends, with a forward-difference Jacobian. Signs
    of S1 and S2 are first aligned with S0 (§5). The residual is the motion from S(½) to S1:
    its rotation angle (rad) and the displacement of the origin (length units).
    """
    q0, p0 = s0._leading("quadratic_control")
    q1, p1 = s1._leading("quadratic_control")
    q2, p2 = s2._leading("quadratic_control")
    q1, p1 = _align(q0, q1, p1)
    q2, p2 = _align(q1, q2, p2)
    # Eq. (19): Q0 = −½ S0 + 2 S1 − ½ S2 (an additive combination of elements).
    qq = -0.5 * q0 + 2.0 * q1 - 0.5 * q2
    pq = -0.5 * p0 + 2.0 * p1 - 0.5 * p2
    _, _, qq, pq = _dq.dq_normalize(qq, pq)
    half = np.asarray(0.5)

    def midpoint(qc: np.ndarray, pc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qa, pa = _slerp_dq(q0, p0, qc, pc, half, True)
        qb, pb = _slerp_dq(qc, pc, q2, p2, half, True)
        return _slerp_dq(qa, pa, qb, pb, half, True)

    step = 1e-7  # forward-difference step in screw coordinates (rad / length)
    eye = np.eye(6) * step
    zero = np.zeros(qq.shape[:-1])
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007
        r = _residual(*midpoint(qq, pq), q1, p1)
        if np.abs(r).max() <= tol:
            break
        cols = []
        for k in range(6):
            dq_, dp_ = _dq.dq_exp(
                zero, zero, eye[k, :3] + 0 * qq[..., 1:], eye[k, 3:] + 0 * qq[..., 1:]
            )
            qk, pk = _dq.dq_mul(qq, pq, dq_, dp_)
            cols.append((_residual(*midpoint(qk, pk), q1, p1) - r) / step)
        jac = np.stack(cols, axis=-1)
        delta = np.linalg.solve(jac, -r[..., None])[..., 0]
        dq_, dp_ = _dq.dq_exp(zero, zero, delta[..., :3], delta[..., 3:])
        qq, pq = _dq.dq_mul(qq, pq, dq_, dp_)
        _, _, qq, pq = _dq.dq_normalize(qq, pq)
    qf, pf = midpoint(qq, pq)
    err = Element.from_leading(*_dq.dq_mul(*_dq.dq_conj(qf, pf), q1, p1))
    m = err.as_matrix()
    r = _residual(qf, pf, q1, p1)
    angle = 2.0 * np.linalg.norm(r[..., :3], axis=-1)
    distance = np.linalg.norm(m[..., :3, 3], axis=-1)
    return QuadraticControl(Element.from_leading(qq, pq), angle, distance, iterations)


def compose_motions(*factors: Element, t: float | np.ndarray) -> Element:
    """The composed motion [Q^t][R^t]… of §4.5: each factor raised to t, multiplied in order
    (so the first factor acts first, in the moving body's own frame)."""
    if not factors:
        raise G4Error("compose_motions needs at least one factor")
    tt = _t(t)
    out = factors[0] ** tt
    for f in factors[1:]:
        out = out * f**tt
    return out


def isclose(
    a: Element, b: Element, *, atol: float = 1e-12, as_transform: bool = False
) -> np.ndarray:
    """Element-wise closeness over the batch shape.

    ``as_transform=False`` compares every coefficient (|a − b| ≤ atol). ``as_transform=True``
    compares the transforms the elements represent (their 4×4 matrices), so S, −S and λS are
    all close.
    """
    if as_transform:
        d = np.abs(a.as_matrix() - b.as_matrix())
        return np.asarray(d.max(axis=(-2, -1)) <= atol)
    d = np.abs(a.coeffs - b.coeffs)
    return np.asarray(d.max(axis=(-2, -1)) <= atol)
