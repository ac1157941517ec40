"""Local corner blending of linear MI: at each joint between slerp pieces, a neighbourhood is
replaced by a G4 Bézier motion that is C² where it meets the slerps and stays within a tip and an
orientation tolerance of the corner (in the spirit of Beudaert, Lavernhe & Tournier 2013,
"5-axis local corner rounding of linear tool path discontinuities").

The construction
----------------
Along a line the linear MI path is ``S(σ)``, σ in [0, n]: piece j is the slerp
``P_j E_j^{σ − j}`` with ``E_j = P̄_j P_{j+1}`` (eq. 9). At an interior joint k the blend spans
σ in [k − λ, k + λ] (0 < λ ≤ ½) with parameter ``w = (σ − k + λ) / 2λ``, and is the de Casteljau
motion (Table 1) of degree 5 through the six control poses

    Q0 = S(k − λ),  Q1 = Q0 E_{k−1}^{2λ/5},  Q2 = Q0 E_{k−1}^{4λ/5},
    Q5 = S(k + λ),  Q4 = Q5 E_k^{−2λ/5},    Q3 = Q5 E_k^{−4λ/5}.

A Bézier curve's value, first and second derivative at an end depend on its first three control
points only; here they lie on the incoming slerp's own screw, equally spaced, so the blend
leaves Q0 with the slerp's velocity (5 log(Q̄0 Q1) per unit w is 2λ log E per unit w, i.e. log E
per unit σ) and its zero acceleration in the body frame (the bracket terms of a group Bézier's
second derivative vanish when the first relative screws are equal); the same at Q5 with the
outgoing slerp. So the path is C² in σ at both junctions, and C^∞ inside.

The tolerance. The deviation used at a corner is how far the blend cuts it: the distance from
the joint pose's tip to the nearest tip of the blend; and how far it turns the tool from linear
MI's: the largest angle between their tool axes at the same σ. λ is the largest in (0, ½] (by
bisection, all corners at once) keeping both within ``tip_tolerance_mm`` and
``axis_tolerance_deg``; `CornerBlends` records what each corner used.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

import g4

__all__ = ["CornerBlends", "blend_corners"]

_BISECTIONS = 10  # λ to 2^-10 of its range
_W_SAMPLES = 33  # where the blend's nearest tip to the corner is looked for, then refined
_AXIS_MARGIN = 0.98
_NO_BLEND = 1e-9  # λ of a corner kept: the blend covers no sample of the path
_REFINE = 24  # golden-section steps: the nearest w to 1e-5 of the sample spacing
_LAMBDA_MAX = 0.5


def _coeffs(x: g4.Element) -> np.ndarray:
    return np.asarray(x.coeffs)


_mul = g4.motion_product  # motions composed in the dual-quaternion kernel


class _Joints(NamedTuple):
    """What every bisection step needs of the interior joints, computed once: the poses
    before and at each joint, the slerps' relative screws into and out of it
    (``E_{k−1}``, ``E_k``) and the joint poses' matrices; each of shape ``(L, n − 1)``."""

    before: g4.Element
    at: g4.Element
    e_in: g4.Element
    e_out: g4.Element
    joint: np.ndarray

    @classmethod
    def of(cls, poses: g4.Element) -> _Joints:
        c = _coeffs(poses)
        before, at, after = g4.Element(c[:, :-2]), g4.Element(c[:, 1:-1]), g4.Element(c[:, 2:])
        return cls(before, at, _mul(~before, at), _mul(~at, after), at.as_matrix())


def _controls(joints: _Joints, lam: np.ndarray) -> g4.Element:
    """The six control poses ``(6, L, n − 1)`` of every interior joint for half-widths ``lam``
    ``(L, n − 1)`` (module docstring)."""
    e_in, e_out = joints.e_in, joints.e_out
    q0 = _mul(joints.before, e_in.power(1.0 - lam))
    q5 = _mul(joints.at, e_out.power(lam))
    q1, q2 = _mul(q0, e_in.power(0.4 * lam)), _mul(q0, e_in.power(0.8 * lam))
    q4, q3 = _mul(q5, e_out.power(-0.4 * lam)), _mul(q5, e_out.power(-0.8 * lam))
    return g4.Element(np.stack([_coeffs(q) for q in (q0, q1, q2, q3, q4, q5)])).leading()


def _deviation(
    joints: _Joints, lam: np.ndarray, refine: int = _REFINE
) -> tuple[np.ndarray, np.ndarray]:
    """What each blend changes. The tip: the distance (mm) from the joint pose's tip to the
    blend's nearest tip, found on `_W_SAMPLES` values of w and then by ``refine``
    golden-section steps between the nearest sample's neighbours; it is a distance the blend
    attains, never less than the true nearest. The tool axis: the largest angle (rad) between
    the blend's and linear MI's at the same σ, on the samples."""
    controls = _controls(joints, lam)
    before, at_joint, e_in, e_out, joint = joints

    def blend_at(w: np.ndarray) -> np.ndarray:
        return g4.de_casteljau(controls, w).as_matrix()

    grid = np.linspace(0.0, 1.0, _W_SAMPLES).reshape(-1, 1, 1)
    m = blend_at(grid)
    distance = np.linalg.norm(m[..., :3, 3] - joint[..., :3, 3], axis=-1)
    # Linear MI at the same σ = k − λ + 2λw: piece k − 1 before the joint, piece k after.
    offset = (2.0 * grid - 1.0) * lam  # σ − k
    mi_in = _mul(before, e_in.power(np.clip(1.0 + offset, 0.0, 1.0))).as_matrix()
    mi_out = _mul(at_joint, e_out.power(np.clip(offset, 0.0, 1.0))).as_matrix()
    mi_axis = np.where((offset < 0.0)[..., None], mi_in[..., :3, 2], mi_out[..., :3, 2])
    cos = np.clip(np.einsum("...i,...i->...", m[..., :3, 2], mi_axis), -1.0, 1.0)
    axis = np.arccos(cos).max(axis=0)
    nearest = np.argmin(distance, axis=0)
    tip = np.min(distance, axis=0)
    if refine:
        step = 1.0 / (_W_SAMPLES - 1)
        flat = grid.ravel()
        a = np.clip(flat[nearest] - step, 0.0, 1.0)
        b = np.clip(flat[nearest] + step, 0.0, 1.0)
        ratio = (np.sqrt(5.0) - 1.0) / 2.0

        def dist(w: np.ndarray) -> np.ndarray:
            return np.linalg.norm(blend_at(w)[..., :3, 3] - joint[..., :3, 3], axis=-1)

        for _ in range(refine):
            u, v = b - ratio * (b - a), a + ratio * (b - a)
            closer = dist(u) < dist(v)
            a, b = np.where(closer, a, u), np.where(closer, v, b)
        tip = np.minimum(tip, dist(0.5 * (a + b)))
    return tip, axis


@dataclass(frozen=True)
class CornerBlends:
    """The blended corners of ``L`` lines of ``n`` linear MI pieces.

    Attributes
    ----------
    poses : g4.Element, shape (L, n + 1)
        The precision poses (signed for the shortest slerps).
    half_width : ndarray, shape (L, n − 1)
        λ of each interior joint, in pieces.
    controls : g4.Element, shape (6, L, n − 1)
        Each blend's de Casteljau control poses.
    tip_deviation_mm, axis_deviation_deg : ndarray, shape (L, n − 1)
        What each corner used of its tolerances: how close the blend passes the joint's tip,
        and its largest tool-axis angle from linear MI's at the same σ.
    """

    poses: g4.Element
    half_width: np.ndarray
    controls: g4.Element
    tip_deviation_mm: np.ndarray
    axis_deviation_deg: np.ndarray

    @property
    def n(self) -> int:
        return int(self.poses.shape[1]) - 1

    def at(self, line: np.ndarray, sigma: np.ndarray) -> g4.Element:
        """The blended path on lines ``line`` at path parameters ``sigma`` in [0, n], both of
        one shape; an Element of that shape."""
        shape = np.broadcast_shapes(np.shape(line), np.shape(sigma))
        line = np.broadcast_to(np.asarray(line, dtype=int), shape).ravel()
        sig = np.clip(np.broadcast_to(np.asarray(sigma, dtype=float), shape).ravel(), 0.0, self.n)
        c = _coeffs(self.poses)
        # Linear MI everywhere first: piece j = ⌊σ⌋.
        j = np.clip(np.floor(sig).astype(int), 0, self.n - 1)
        out = _coeffs(g4.slerp(g4.Element(c[line, j]), g4.Element(c[line, j + 1]), sig - j))
        out = out.copy()
        # Then the blends: the nearest interior joint k, where |σ − k| < λ_k.
        k = np.clip(np.rint(sig).astype(int), 1, self.n - 1)
        lam = self.half_width[line, k - 1]
        inside = np.abs(sig - k) < lam
        if inside.any():
            li, ki = line[inside], k[inside] - 1
            w = (sig[inside] - k[inside] + lam[inside]) / (2.0 * lam[inside])
            ctrl = g4.Element(_coeffs(self.controls)[:, li, ki])
            out[inside] = _coeffs(g4.de_casteljau(ctrl, w))
        return g4.Element(out.reshape(*shape, *out.shape[-2:]))


def blend_corners(
    poses: g4.Element,
    tip_tolerance_mm: float,
    axis_tolerance_deg: float,
    blendable: np.ndarray | None = None,
) -> CornerBlends:
    """The blended corners of the linear MI path through ``poses`` ``(L, n + 1)``, n ≥ 2.
    ``blendable`` ``(L, n − 1)``, optional, says which interior joints may be blended (a
    program's joints between two slerped moves); the others keep their corner."""
    if poses.ndim != 2 or poses.shape[1] < 3:
        raise g4.G4Error(f"blend_corners needs poses (L, n + 1) with n >= 2; got {poses.shape}")
    signed = g4.continuous_signs(poses)  # §5: each slerp takes the short way
    joints = _Joints.of(signed)
    axis_tol = _AXIS_MARGIN * np.radians(axis_tolerance_deg)
    shape = (poses.shape[0], poses.shape[1] - 2)
    lo, hi = np.zeros(shape), np.full(shape, _LAMBDA_MAX)
    # The search measures on the samples alone: a distance the blend attains, never below the
    # nearest, so a λ it accepts is within the tip tolerance; the axis's largest angle on the
    # samples keeps `_AXIS_MARGIN` of its tolerance for what falls between them.
    tip, axis = _deviation(joints, hi, refine=0)
    lo = np.where((tip <= tip_tolerance_mm) & (axis <= axis_tol), hi, lo)  # the widest fits
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        tip, axis = _deviation(joints, np.maximum(mid, 1e-12), refine=0)
        ok = (tip <= tip_tolerance_mm) & (axis <= axis_tol)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    lam = np.maximum(lo, _NO_BLEND)  # a corner that fits no blend keeps a vanishing one
    if blendable is not None:
        lam = np.where(np.asarray(blendable, dtype=bool), lam, _NO_BLEND)
    tip, axis = _deviation(joints, lam)
    return CornerBlends(signed, lam, _controls(joints, lam), tip, np.degrees(axis))
