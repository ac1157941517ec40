"""Motions through poses: slerp (eq. 9), de Casteljau slerp (Table 1), the additive Bézier
combination (eq. 19), the order-3 piece through three poses (eq. 20) and composed motions
(§4.5).

All of them work on whole batches: poses of shape ``(...)`` and parameters ``t`` that broadcast
against them. Internally they run on the leading-order kernel `g4._dq`.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import comb
from typing import NamedTuple

import numpy as np

from g4 import _dq
from g4._element import Element
from g4._errors import G4Error

__all__ = [
    "InterpolatingControls",
    "QuadraticControl",
    "bernstein",
    "bezier_additive",
    "compose_motions",
    "de_casteljau",
    "interpolating_controls",
    "isclose",
    "quadratic_control",
    "slerp",
]


def _t(t: float | np.ndarray) -> np.ndarray:
    tt = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(tt)):
        raise G4Error("motion parameter t contains NaN or infinity")
    return tt


def motion_product(a: Element, b: Element) -> Element:
    """The product of two motions taken as rigid-body transforms: ``(a * b).leading()``, in the
    dual-quaternion kernel of `g4._dq` rather than the ε series, so many times faster. The
    ε-series terms beyond the leading form, which vanish as ε → 0 and do not move points, are
    not carried. Raises `G4Error` for an argument that is not a finite even element."""
    qa, pa = a._leading("motion_product")
    qb, pb = b._leading("motion_product")
    return Element.from_leading(*_dq.dq_mul(qa, pa, qb, pb))


def slerp(s0: Element, s1: Element, t: float | np.ndarray, *, shortest: bool = True) -> Element:
    """The slerp motion S(t) = S0 (S̄0 S1)^t of eq. (9).

    ``shortest=True`` applies the sign check of §5 (negate S1 when the scalar part of S̄0 S1 is
    negative). ``shortest=False`` keeps the signs as given, which can turn the long way round
    (Figure 9). ``t`` broadcasts against the batch shapes of ``s0`` and ``s1``.
    """
    q0, p0 = s0._leading("slerp")
    q1, p1 = s1._leading("slerp")
    q, p = _dq.dq_slerp(q0, p0, q1, p1, _t(t), shortest)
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
        # Each item's own leading (q, p), kept from its construction or an earlier operation.
        qp = [c._leading(what) for c in items]
        return tuple(np.stack([np.broadcast_to(x[j], (*shape, 4)) for x in qp]) for j in (0, 1))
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
        q, p = _dq.dq_slerp(q[:-1], p[:-1], q[1:], p[1:], tt, shortest)
    return Element.from_leading(q[0], p[0])


def bernstein(degree: int, t: float | np.ndarray) -> np.ndarray:
    """Bernstein weights B_j^degree(t), j = 0 … degree, shape ``(*t.shape, degree + 1)``."""
    tt = np.asarray(t, dtype=float)
    return np.stack(
        [comb(degree, j) * tt**j * (1 - tt) ** (degree - j) for j in range(degree + 1)], axis=-1
    )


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
    weights = bernstein(len(items) - 1, _t(t))
    total = items[0].scale(weights[..., 0])
    for i in range(1, len(items)):
        total = total + items[i].scale(weights[..., i])
    return total


class InterpolatingControls(NamedTuple):
    """Control poses of a de Casteljau motion through given poses, and how well they do it."""

    controls: Element  # (k, ...): axis 0 runs over the control poses
    residual_angle: np.ndarray  # (...): worst rotation angle (rad) from S(t_m) to the pose m
    residual_distance: np.ndarray  # (...): worst displacement of the origin (length units)
    iterations: int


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


def _screw6(qe: np.ndarray, pe: np.ndarray) -> np.ndarray:
    """Screw coordinates (A, B) ``(..., 6)`` of the motion (qe, pe), taken the short way."""
    qe, pe = _align(np.array([1.0, 0, 0, 0]), qe, pe)
    _, _, rot, tra = _dq.dq_log(qe, pe)
    return np.concatenate((rot, tra), axis=-1)


def _bernstein_matrix(k: int) -> np.ndarray:
    """B[m, j] = B_j^(k−1)(m/(k−1)): Bézier controls → values at t = m/(k−1)."""
    return bernstein(k - 1, np.arange(k) / (k - 1))


def _motion_at_interior(
    qc: np.ndarray, pc: np.ndarray, t_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The order-k de Casteljau motion of controls (qc, pc) at the k − 2 interior t_b."""
    k = qc.shape[0]
    qs = np.broadcast_to(qc[:, None], (k, k - 2, *qc.shape[1:]))
    ps = np.broadcast_to(pc[:, None], (k, k - 2, *pc.shape[1:]))
    while qs.shape[0] > 1:
        qs, ps = _dq.dq_slerp(qs[:-1], ps[:-1], qs[1:], ps[1:], t_b, True)
    return qs[0], ps[0]


def _misfit(
    qc: np.ndarray, pc: np.ndarray, q: np.ndarray, p: np.ndarray, t_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The motions (k − 2, ...) from S(t_m) to pose m, m interior."""
    qs, ps = _motion_at_interior(qc, pc, t_b)
    return _dq.dq_mul(*_dq.dq_conj(qs, ps), q[1:-1], p[1:-1])


def _residual(
    qc: np.ndarray, pc: np.ndarray, q: np.ndarray, p: np.ndarray, t_b: np.ndarray
) -> np.ndarray:
    """(..., 6(k−2)): screws from S(t_m) to pose m, m interior."""
    r = _screw6(*_misfit(qc, pc, q, p, t_b))  # (k−2, ..., 6)
    return np.moveaxis(r, 0, -2).reshape(*r.shape[1:-1], 6 * (q.shape[0] - 2))


def _times_exp(qc: np.ndarray, pc: np.ndarray, d6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C exp(δ) for screw coordinates δ ``(..., 6)``."""
    zero = np.zeros(qc.shape[:-1])
    dq_, dp_ = _dq.dq_exp(zero, zero, d6[..., :3], d6[..., 3:])
    return _dq.dq_mul(qc, pc, dq_, dp_)


def _newton_controls(
    qc: np.ndarray,
    pc: np.ndarray,
    q: np.ndarray,
    p: np.ndarray,
    t_b: np.ndarray,
    tol: float,
    max_iterations: int,
) -> int:
    """Refine the interior controls in place (C ← C exp(δ)) until the motion passes through
    every pose; a forward-difference Jacobian. Returns the iterations taken."""
    k = q.shape[0]
    n_free = 6 * (k - 2)
    step = 1e-7  # forward-difference step in screw coordinates (rad / length)
    batch = q.shape[1:-1]
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007
        r = _residual(qc, pc, q, p, t_b)
        if np.abs(r).max() <= tol:
            break
        cols = []
        for col in range(n_free):
            m, c6 = 1 + col // 6, col % 6
            d6 = np.zeros(6)
            d6[c6] = step
            qk, pk = qc.copy(), pc.copy()
            qk[m], pk[m] = _times_exp(qc[m], pc[m], np.broadcast_to(d6, (*batch, 6)))
            cols.append((_residual(qk, pk, q, p, t_b) - r) / step)
        jac = np.stack(cols, axis=-1)
        delta = np.linalg.solve(jac, -r[..., None])[..., 0]
        for m in range(1, k - 1):
            qc[m], pc[m] = _times_exp(qc[m], pc[m], delta[..., 6 * (m - 1) : 6 * m])
            _, _, qc[m], pc[m] = _dq.dq_normalize(qc[m], pc[m])
    return iterations


def interpolating_controls(
    poses: Element | Sequence[Element],
    *,
    solve: bool = True,
    tol: float = 1e-13,
    max_iterations: int = 20,
) -> InterpolatingControls:
    """Control poses C_0 … C_(k−1) of the order-k de Casteljau motion (Table 1) that passes
    through the k given poses at t = m/(k−1). C_0 and C_(k−1) are the end poses.

    The start is the additive solution: the Bézier controls that interpolate the poses as
    elements, C = B⁻¹ P (for k = 3 this is Q0 = −½S0 + 2S1 − ½S2, eq. 19). With ``solve``
    the interior controls are then refined by Newton's method on their screw coordinates
    (C ← C exp(δ)) until the motion passes through every pose (for k = 3, eq. 20), with a
    forward-difference Jacobian. Signs are aligned first, each pose with its predecessor (§5).
    """
    q, p = _stack_controls(poses, "interpolating_controls")
    k = q.shape[0]
    q, p = q.copy(), p.copy()
    for m in range(1, k):
        q[m], p[m] = _align(q[m - 1], q[m], p[m])
    binv = np.linalg.inv(_bernstein_matrix(k))
    qc = np.einsum("jm,m...->j...", binv, q)
    pc = np.einsum("jm,m...->j...", binv, p)
    _, _, qc, pc = _dq.dq_normalize(qc, pc)
    qc[0], pc[0], qc[-1], pc[-1] = q[0], p[0], q[-1], p[-1]
    if k <= 2:
        zero = np.zeros(q.shape[1:-1])
        return InterpolatingControls(Element.from_leading(qc, pc), zero, zero, 0)
    t_in = np.arange(1, k - 1) / (k - 1)
    t_b = t_in.reshape(-1, *([1] * (q.ndim - 2)))
    iterations = _newton_controls(qc, pc, q, p, t_b, tol, max_iterations) if solve else 0
    r = _residual(qc, pc, q, p, t_b).reshape(*q.shape[1:-1], k - 2, 6)
    angle = (2.0 * np.linalg.norm(r[..., :3], axis=-1)).max(axis=-1)
    err = Element.from_leading(*_misfit(qc, pc, q, p, t_b))
    distance = np.linalg.norm(err.as_matrix()[..., :3, 3], axis=-1).max(axis=0)
    return InterpolatingControls(Element.from_leading(qc, pc), angle, distance, iterations)


def quadratic_control(
    s0: Element,
    s1: Element,
    s2: Element,
    *,
    solve: bool = True,
    tol: float = 1e-13,
    max_iterations: int = 20,
) -> QuadraticControl:
    """The middle control pose Q of the order-3 de Casteljau piece S0 → S2 through S1 at
    t = ½: eq. (20), solved by Newton's method from the eq. (19) start Q0 as the paper
    recommends (``solve=False`` returns Q0 itself). The residual is the motion from S(½) to
    S1: its rotation angle (rad) and the displacement of the origin (length units).
    """
    shape = np.broadcast_shapes(s0.shape, s1.shape, s2.shape)
    stacked = [
        Element._wrap(np.broadcast_to(s.coeffs, (*shape, *s.coeffs.shape[-2:])).copy())
        for s in (s0, s1, s2)
    ]
    sol = interpolating_controls(stacked, solve=solve, tol=tol, max_iterations=max_iterations)
    return QuadraticControl(
        sol.controls[1], sol.residual_angle, sol.residual_distance, sol.iterations
    )


def compose_motions(*factors: Element, t: float | np.ndarray, shortest: bool = True) -> Element:
    """The composed motion [Q^t][R^t]… of §4.5: each factor raised to t, multiplied in order
    (so the first factor acts first, in the moving body's own frame).

    ``shortest=True`` applies the §5 sign check to each factor (a factor with negative scalar
    part is replaced by its negative, the same pose), so that each turns the short way.
    """
    if not factors:
        raise G4Error("compose_motions needs at least one factor")
    tt = _t(t)
    out = None
    for factor in factors:
        f = factor
        if shortest:
            q, p = factor._leading("compose_motions")
            sign = np.where(q[..., 0] < 0, -1.0, 1.0)
            f = Element.from_leading(q * sign[..., None], p * sign[..., None])
        term = f**tt
        out = term if out is None else out * term
    return out  # type: ignore[return-value]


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
