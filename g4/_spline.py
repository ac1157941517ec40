"""A C² motion through poses: the cumulative cubic B-spline of screws in G4, its
control poses solved so that it interpolates.

Why this construction
---------------------
Linear MI (eq. 9) joins its pieces with C⁰ orientation, so the axes must all but stop at every
precision pose. A de Casteljau cubic per piece (Table 1) can be made C¹ across a pose by placing
the neighbouring control poses symmetrically, but C² of de Casteljau slerps in a group has no
closed-form condition (the second derivative carries commutator terms of the controls). The
*cumulative* B-spline (Kim, Kim & Shin 1995, "A general construction scheme for unit quaternion
curves"; on SE(3) in Sophus and manif) is C² by construction, for any control poses: with
``D_j = C̄_{j−1} C_j`` the relative screw of neighbouring control poses, segment ``i`` at
``u ∈ [0, 1]`` is

    S_i(u) = C_{i−1} D_i^{b1(u)} D_{i+1}^{b2(u)} D_{i+2}^{b3(u)}                       (1)

    b1 = (5 + 3u − 3u² + u³) / 6,  b2 = (1 + 3u + 3u² − 2u³) / 6,  b3 = u³ / 6,

the cumulative basis of the uniform cubic B-spline. Each factor is a screw motion raised to a
power, ``U^t = exp(t log U)`` (§3), so every piece is a product of the paper's screw motions;
where the control poses differ by pure translations it is the Euclidean cubic B-spline, and where
all of them lie on one screw it is that screw's motion.

Interpolation. At a knot, ``S_i(0) = C_{i−1} D_i^{5/6} D_{i+1}^{1/6}``, the group's version of
``(C_{i−1} + 4 C_i + C_{i+1}) / 6``. The control poses solving ``S_i(0) = P_i`` for the n + 1
precision poses of a line come from Newton-like steps: the residual screws
``r_i = log(S̄_i(0) P_i)`` are distributed by the Euclidean system's tridiagonal inverse
(rows 1/6, 4/6, 1/6) and applied as ``C_i ← C_i exp(δ_i)``, until every pose is met to
`INTERPOLATION_TOL_MM` (a dozen steps; compiled, line by line, in
`g4._dq_kernel.spline_solve`). The ends are not-a-knot: the outer control poses make the third
derivative continuous across the first and last interior knots, ``ξ_out = −6 ξ_1 + 4 ξ_2 − ξ_3``
in the screw coordinates ``ξ_j = log(C̄_k0 C_kj)`` about the end pose (the Euclidean
4 C_0 − 6 C_1 + 4 C_2 − C_3; `g4._dq_kernel._outer8`). Natural ends (zero end acceleration)
would cost the whole spline its order: their O(h²) error at the ends, measured at 3.9 um on the
bicubic patch at n = 5 against linear MI's 2.0 um.

The signs of §5 are kept: each precision pose is negated where needed so that neighbouring poses
have a non-negative scalar part of ``P̄_{i−1} P_i`` (the shortest screw between them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from g4 import _dq
from g4 import _dq_kernel as _kernel
from g4._element import Element, _matrix_from_leading
from g4._errors import G4Error

__all__ = [
    "INTERPOLATION_TOL",
    "PoseSpline",
    "continuous_signs",
    "cumulative_basis",
    "interpolating_spline",
]

INTERPOLATION_TOL = 1e-10
"""The solved spline meets each pose to this: the distance of the frame origins (the poses'
length unit) and the rotation matrices' difference to 1e-13."""
_ROTATION_TOL = 1e-13
_MAX_STEPS = 60


def cumulative_basis(u: np.ndarray) -> np.ndarray:
    """``(b1, b2, b3)`` of eq. (1) at ``u``, stacked on a last axis of 3."""
    u = np.asarray(u, dtype=float)
    u2, u3 = u * u, u * u * u
    return np.stack(((5 + 3 * u - 3 * u2 + u3) / 6, (1 + 3 * u + 3 * u2 - 2 * u3) / 6, u3 / 6), -1)


# Screws ("logs") as 8-vectors (ln a, A, β, B) of `g4._dq.dq_log8`, so that the linear steps of
# the solve act on one array.
_log8, _exp8 = _dq.dq_log8, _dq.dq_exp8


def _mul(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]):
    return _dq.dq_mul(a[0], a[1], b[0], b[1])


def continuous_signs(poses: Element) -> Element:
    """The poses ``(L, m)`` with the sign check of §5 along axis 1, in leading form: each one
    negated (the same transform) where the scalar part of P̄_{i−1} P_i, against the previous,
    already signed one, is negative, so that every slerp between neighbours is the short one."""
    return Element.from_leading(*_signed(*poses._leading("continuous_signs")))


def _signed(q: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`continuous_signs` on the kernel's (q, p)."""
    q, p = q.copy(), p.copy()
    for i in range(1, q.shape[1]):
        scalar = np.einsum("...i,...i->...", q[:, i - 1], q[:, i])  # of q̄_{i-1} q_i
        flip = scalar < 0.0
        q[flip, i], p[flip, i] = -q[flip, i], -p[flip, i]
    return q, p


@dataclass(frozen=True)
class PoseSpline:
    """The cumulative B-spline motion of eq. (1) on ``L`` lines of ``n`` segments.

    Attributes
    ----------
    q, p : ndarray, shape (L, n + 3, 4)
        Control poses C_{−1} … C_{n+1} of each line, in the leading form of `g4._dq`.
    log_relative : ndarray, shape (L, n + 3, 8)
        At index k ≥ 1 the screw ``log(C̄_{k−2} C_{k−1})`` between padded controls k − 1 and
        k, as (ln a, A, β, B); index 0 is unused.
    residual : float
        The largest distance of the spline at a knot from its pose (origins; poses' units).
    steps : int
        Newton-like steps the interpolation took.
    """

    q: np.ndarray
    p: np.ndarray
    log_relative: np.ndarray
    residual: float
    steps: int

    @property
    def n(self) -> int:
        """Segments per line."""
        return int(self.q.shape[1]) - 3

    @property
    def controls(self) -> Element:
        """The control poses C_{−1} … C_{n+1}, shape ``(L, n + 3)``."""
        return Element.from_leading(self.q, self.p)

    def _at(self, line: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        seg = np.clip(np.floor(sigma).astype(int), 0, self.n - 1)
        b = cumulative_basis(sigma - seg)
        # S_i(u) = C_{i−1} D_i^{b1} D_{i+1}^{b2} D_{i+2}^{b3}: C_{i−1} is padded control i and
        # D_{i+j−1} is log_relative[i + j].
        out = (self.q[line, seg], self.p[line, seg])
        for j in range(3):
            out = _mul(out, _exp8(self.log_relative[line, seg + j + 1] * b[..., j, None]))
        return out

    def at(self, line: np.ndarray, sigma: np.ndarray) -> Element:
        """The motion on lines ``line`` at parameters ``sigma`` in [0, n] (segment ⌊σ⌋,
        u = σ − ⌊σ⌋), both of one shape; an Element of that shape."""
        line = np.asarray(line, dtype=int)
        sigma = np.asarray(sigma, dtype=float)
        return Element.from_leading(*self._at(line, sigma))

    def matrices(self, line: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """`at` as 4×4 homogeneous matrices, without building Elements."""
        line = np.asarray(line, dtype=int)
        return _matrix_from_leading(*self._at(line, np.asarray(sigma, dtype=float)))


def _knot_system_inverse(n1: int) -> np.ndarray:
    """Inverse of the Euclidean knot system: interior rows (1, 4, 1) / 6; with the not-a-knot
    ends S_0 = (8 C_0 − 5 C_1 + 4 C_2 − C_3) / 6 and its mirror at the last knot."""
    t = np.zeros((n1, n1))
    t[0, :4] = np.array([8.0, -5.0, 4.0, -1.0]) / 6.0
    t[-1, -4:] = np.array([-1.0, 4.0, -5.0, 8.0]) / 6.0
    for i in range(1, n1 - 1):
        t[i, i - 1 : i + 2] = (1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0)
    return np.linalg.inv(t)


def interpolating_spline(poses: Element) -> PoseSpline:
    """The C² spline of eq. (1) through ``poses`` of shape ``(L, n + 1)``, n ≥ 3: line ``l``
    passes through ``poses[l, i]`` at σ = i."""
    if poses.ndim != 2 or poses.shape[1] < 4:
        raise G4Error(
            f"interpolating_spline needs poses of shape (L, n + 1) with n >= 3 (the not-a-knot "
            f"ends take four poses); got {poses.shape}"
        )
    q0, p0 = poses._leading("interpolating_spline")
    # Unit motors: the spline moves rigidly (a scale or pseudo-scalar part is not a motion).
    _, _, tq, tp = _dq.dq_normalize(q0, p0)
    target = _signed(tq, tp)
    n1 = int(poses.shape[1])
    spread = _knot_system_inverse(n1)
    n_lines = target[0].shape[0]
    padded = np.empty((n_lines, n1 + 2, 8))
    logs = np.empty((n_lines, n1 + 2, 8))
    # Newton-like steps, line by line, compiled (g4._dq_kernel.spline_solve): the residual
    # screws r_i = log(S̄_i(0) P_i) at each knot's own frame (|A| is half the rotation angle,
    # 2|B| about the origin's displacement; a tenth of the tolerances on both is met with
    # room) are distributed by the Euclidean system's inverse and applied as C_i exp(δ_i).
    steps, residual = _kernel.spline_solve(
        np.ascontiguousarray(np.concatenate(target, axis=-1)),
        spread,
        0.1 * _ROTATION_TOL,
        0.1 * INTERPOLATION_TOL,
        _MAX_STEPS,
        padded,
        logs,
    )
    pq, pp = np.ascontiguousarray(padded[..., :4]), np.ascontiguousarray(padded[..., 4:])
    return PoseSpline(pq, pp, logs, float(residual), int(steps))
