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
MI's: the largest angle between their tool axes at the same σ. λ is (nearly) the largest in
(0, ½] keeping both within ``tip_tolerance_mm`` and ``axis_tolerance_deg``; `CornerBlends`
records what each corner used.

Finding λ. Where the legs are straight (the slerps' tips on lines, their tool axes turning at
constant rates), the blend is the Euclidean Bézier of its control tips and scales with λ about
the corner: with δ the change of the legs' tip velocity (and of the axis's rate) across the
joint, per unit σ, the blend at w = ½ is (3/16) λ δ from the corner, and that is its largest
departure from linear MI at the same σ (the control points sit at ±(1, 0.6, 0.2) λ along the
legs: Σ C(5, i) 2⁻⁵ |p_i| = 3/8, less the polyline's 0). So λ₀ = min(½, tol / ((3/16) |δ|))
for each tolerance. The legs of a screw motion are not straight, so λ₀ is only the first
guess: each round measures the blend at λ on the samples and scales λ by 0.99 / (the largest
fraction of a tolerance used), keeping the widest λ measured within both; a corner still over
after `_ROUNDS` is bisected as before.

One search, two kinds of leg. `scaled_search` and `refine_tip` take the corners (anything
with the joints' ``turn`` and a ``subset``) and a ``measure`` of the blends at λ; mode ``mi``
passes its G4 blends (`_measure`), the modes that interpolate in coordinates (axis, tcp,
vector) their blends in a chart where both legs are straight
(`machine_sim.programs.mode_blend`): the same control points, the same tolerances, the same
search. Two or three rounds are typical, against eleven
bisections.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

import g4

__all__ = [
    "AXIS_MARGIN",
    "LAMBDA_MAX",
    "NO_BLEND",
    "RESOLVED_STEPS",
    "W_SAMPLES",
    "CornerBlends",
    "Measure",
    "blend_corners",
    "refine_tip",
    "scaled_search",
]

_BISECTIONS = 10  # λ to 2^-10 of its range, where the scaling rounds did not settle a corner
_ROUNDS = 4  # λ scaled by what the blend measures: settles in two or three
_AIM = 0.99  # of the tightest tolerance, the fraction a scaled λ aims at
_GOOD = 0.95  # a corner using less than this of its tightest tolerance (and λ < ½) is widened
W_SAMPLES = 33  # where the blend's nearest tip to the corner is looked for, then refined
AXIS_MARGIN = 0.98
NO_BLEND = 1e-9  # λ of a corner kept: the blend covers no sample of the path
_REFINE = 4  # parabola steps from the nearest sample to the nearest w (step 1/32 → 1/16384)
LAMBDA_MAX = 0.5
RESOLVED_STEPS = 2  # fine samples each side a blend must span for the schedule to pass it
_CHUNK = 16_384  # samples `CornerBlends.matrices` evaluates at a time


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
    turn: np.ndarray  # (L, n − 1, 2): |δ| of the tip (mm) and of the tool axis (rad), per σ

    @classmethod
    def of(cls, poses: g4.Element) -> _Joints:
        c = _coeffs(poses)
        before, at, after = g4.Element(c[:, :-2]), g4.Element(c[:, 1:-1]), g4.Element(c[:, 2:])
        m = poses.as_matrix()
        tip, axis = m[..., :3, 3], m[..., :3, 2]
        # The change across each joint of the legs' chords (tip) and axis turns, per unit σ.
        turn = np.stack(
            [np.linalg.norm(np.diff(x, n=2, axis=1), axis=-1) for x in (tip, axis)], axis=-1
        )
        return cls(before, at, _mul(~before, at), _mul(~at, after), m[:, 1:-1], turn)

    def subset(self, mask: np.ndarray) -> _Joints:
        """The joints where ``mask`` (L, n − 1) holds, flat."""
        before, at, e_in, e_out, joint, turn = self
        return _Joints(before[mask], at[mask], e_in[mask], e_out[mask], joint[mask], turn[mask])


def _controls(joints: _Joints, lam: np.ndarray) -> g4.Element:
    """The six control poses ``(6, L, n − 1)`` of every interior joint for half-widths ``lam``
    ``(L, n − 1)`` (module docstring)."""
    e_in, e_out = joints.e_in, joints.e_out
    q0 = _mul(joints.before, e_in.power(1.0 - lam))
    q5 = _mul(joints.at, e_out.power(lam))
    q1, q2 = _mul(q0, e_in.power(0.4 * lam)), _mul(q0, e_in.power(0.8 * lam))
    q4, q3 = _mul(q5, e_out.power(-0.4 * lam)), _mul(q5, e_out.power(-0.8 * lam))
    return g4.Element(np.stack([_coeffs(q) for q in (q0, q1, q2, q3, q4, q5)])).leading()


class _Searched(Protocol):
    """What `scaled_search` needs of the corners: each one's turn ``(…, 2)`` (|δ| of the tip,
    mm, and of the tool axis, rad, per unit σ) and a subset of them."""

    @property
    def turn(self) -> np.ndarray: ...

    def subset(self, mask: np.ndarray) -> Any: ...


class Measure(NamedTuple):
    """What a blend changes, on the samples (`_measure`), each ``(L, n − 1)``: the tip's
    nearest distance to the joint's (mm), the tool axis's largest angle from linear MI's at
    the same σ (rad), and the w of the nearest sample."""

    tip: np.ndarray
    axis: np.ndarray
    w_near: np.ndarray

    def where(self, take: np.ndarray, other: Measure) -> Measure:
        return Measure(*(np.where(take, a, b) for a, b in zip(self, other, strict=True)))

    def put(self, mask: np.ndarray, sub: Measure) -> Measure:
        """These measures with the corners where ``mask`` holds replaced by ``sub`` (flat)."""
        out = Measure(*(a.copy() for a in self))
        for a, b in zip(out, sub, strict=True):
            a[mask] = b
        return out


def _blend_tips(controls: g4.Element, w: np.ndarray) -> np.ndarray:
    return np.asarray(g4.de_casteljau(controls, w).as_matrix())[..., :3, 3]


def _measure(joints: _Joints, lam: np.ndarray) -> Measure:
    """What each blend of half-width ``lam`` changes, on `W_SAMPLES` values of w: a tip
    distance the blend attains (never less than the nearest), and the axis's largest angle
    on the samples."""
    controls = _controls(joints, lam)
    before, at_joint, e_in, e_out, joint, _ = joints
    grid = np.linspace(0.0, 1.0, W_SAMPLES).reshape((-1,) + (1,) * lam.ndim)
    m = g4.de_casteljau(controls, grid).as_matrix()
    distance = np.linalg.norm(m[..., :3, 3] - joint[..., :3, 3], axis=-1)
    # Linear MI at the same σ = k − λ + 2λw: piece k − 1 before the joint, piece k after.
    offset = (2.0 * grid - 1.0) * lam  # σ − k
    mi_in = _mul(before, e_in.power(np.clip(1.0 + offset, 0.0, 1.0))).as_matrix()
    mi_out = _mul(at_joint, e_out.power(np.clip(offset, 0.0, 1.0))).as_matrix()
    mi_axis = np.where((offset < 0.0)[..., None], mi_in[..., :3, 2], mi_out[..., :3, 2])
    cos = np.clip(np.einsum("...i,...i->...", m[..., :3, 2], mi_axis), -1.0, 1.0)
    nearest = np.argmin(distance, axis=0)
    return Measure(distance.min(axis=0), np.arccos(cos).max(axis=0), grid.ravel()[nearest])


def refine_tip(
    joint_tip: np.ndarray, tips_at: Callable[[np.ndarray], np.ndarray], measured: Measure
) -> np.ndarray:
    """The tip's nearest distance to the joint's, refined from the nearest sample: `_REFINE`
    steps, each the vertex of the parabola through the squared distance at w − h, w, w + h
    (the squared distance is smooth, and a parabola near its minimum even where the blend
    nearly passes the corner and the distance is a V), h an eighth of the last step's. The
    least distance evaluated: one the blend attains, never less than the true nearest.
    ``joint_tip`` ``(…, 3)``: the corners' tips; ``tips_at(ws)`` the blends' tips ``(S, …, 3)``
    at parameters ``ws`` ``(S, …)`` (the G4 blends' here, `machine_sim.programs.mode_blend`'s
    in a chart)."""
    tip, w, h = measured.tip, measured.w_near, 1.0 / (W_SAMPLES - 1)
    steps = np.array([-1.0, 0.0, 1.0]).reshape((-1,) + (1,) * tip.ndim)
    for _ in range(_REFINE):
        ws = np.clip(w + steps * h, 0.0, 1.0)
        f = np.sum((tips_at(ws) - joint_tip) ** 2, axis=-1)
        tip = np.minimum(tip, np.sqrt(f.min(axis=0)))
        curvature = f[0] - 2.0 * f[1] + f[2]
        safe = np.where(curvature > 0.0, curvature, 1.0)
        least = np.take_along_axis(ws, np.argmin(f, axis=0)[None], 0)[0]
        vertex = np.where(curvature > 0.0, w + 0.5 * h * (f[0] - f[2]) / safe, least)
        w, h = np.clip(vertex, np.maximum(w - h, 0.0), np.minimum(w + h, 1.0)), h / 8.0
    last = np.linalg.norm(tips_at(w[None]) - joint_tip, axis=-1)[0]
    return np.minimum(tip, last)


def _refine_tip(joints: _Joints, controls: g4.Element, measured: Measure) -> np.ndarray:
    """`refine_tip` of the G4 blends with ``controls`` (`_controls`)."""
    return refine_tip(joints.joint[..., :3, 3], lambda ws: _blend_tips(controls, ws), measured)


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

    def _flat(
        self, line: np.ndarray, sigma: np.ndarray
    ) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
        """``line`` and ``sigma`` broadcast together: their shape, and both flat, σ clipped
        to [0, n]."""
        shape = np.broadcast_shapes(np.shape(line), np.shape(sigma))
        flat_line = np.broadcast_to(np.asarray(line, dtype=int), shape).ravel()
        sig = np.broadcast_to(np.asarray(sigma, dtype=float), shape).ravel()
        return shape, flat_line, np.clip(sig, 0.0, self.n)

    def _locate(self, line: np.ndarray, sig: np.ndarray) -> tuple[np.ndarray, ...]:
        """Where flat ``sig`` lies: the linear MI piece j = ⌊σ⌋ of each, which of them lie in
        the blend of their nearest interior joint k (|σ − k| < λ_k), and for those the joint's
        index k − 1 and the blend's parameter w."""
        j = np.clip(np.floor(sig).astype(int), 0, self.n - 1)
        k = np.clip(np.rint(sig).astype(int), 1, self.n - 1)
        lam = self.half_width[line, k - 1]
        inside = np.abs(sig - k) < lam
        w = (sig[inside] - k[inside] + lam[inside]) / (2.0 * lam[inside])
        return j, inside, k[inside] - 1, w

    def at(self, line: np.ndarray, sigma: np.ndarray) -> g4.Element:
        """The blended path on lines ``line`` at path parameters ``sigma`` in [0, n], both of
        one shape; an Element of that shape."""
        shape, line, sig = self._flat(line, sigma)
        j, inside, joint, w = self._locate(line, sig)
        c = _coeffs(self.poses)
        # Linear MI everywhere first, then the blends.
        out = _coeffs(g4.slerp(g4.Element(c[line, j]), g4.Element(c[line, j + 1]), sig - j))
        out = out.copy()
        if inside.any():
            ctrl = g4.Element(_coeffs(self.controls)[:, line[inside], joint])
            out[inside] = _coeffs(g4.de_casteljau(ctrl, w))
        return g4.Element(out.reshape(*shape, *out.shape[-2:]))

    def resolved(self, per_piece: int) -> CornerBlends:
        """These blends with each one narrower than a schedule sampled ``per_piece`` times a
        piece resolves (`smooth_joints`) given back its corner (λ = `NO_BLEND`). The schedule
        stops at such a joint either way; a blend there adds its curvature, which the fine
        grid does not see and the servo-rate check then slows for around it, so the kept
        corner is the quicker and the surer (on the demo program 25.20 s against 27.61 s)."""
        narrow = ~self._resolvable(per_piece) & (self.half_width > NO_BLEND)
        if not narrow.any():
            return self
        joints = _Joints.of(self.poses)
        lam = np.where(narrow, NO_BLEND, self.half_width)
        controls = _controls(joints, lam)
        kept = joints.subset(narrow)
        measured = _measure(kept, lam[narrow])
        tip, axis = self.tip_deviation_mm.copy(), self.axis_deviation_deg.copy()
        tip[narrow] = _refine_tip(kept, controls[:, narrow], measured)
        axis[narrow] = np.degrees(measured.axis)
        return CornerBlends(self.poses, lam, controls, tip, axis)

    def _resolvable(self, per_piece: int) -> np.ndarray:
        """Which joints are blended over at least `RESOLVED_STEPS` of ``per_piece`` samples
        a piece each side."""
        return self.half_width >= RESOLVED_STEPS / per_piece

    def smooth_joints(self, line: int, per_piece: int) -> np.ndarray:
        """Which interior joints ``(n − 1,)`` of ``line`` a schedule sampled ``per_piece``
        times a piece may pass as C²: those blended over at least `RESOLVED_STEPS` samples
        each side. The path is C² across every blend, but a narrower one is a corner at the
        grid's resolution, and the schedule stops there as at an unblended one."""
        return self._resolvable(per_piece)[line]

    def matrices(self, line: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """`at` as 4×4 homogeneous matrices ``(..., 4, 4)``, `_CHUNK` samples at a time: a G4
        element is 48 coefficients and a blend's six controls gathered per sample six of them,
        so a program's servo-rate samples at once would hold gigabytes."""
        shape, line, sig = self._flat(line, sigma)
        out = np.empty((line.size, 4, 4))
        for start in range(0, line.size, _CHUNK):
            part = slice(start, start + _CHUNK)
            out[part] = self._matrices(line[part], sig[part])
        return out.reshape(*shape, 4, 4)

    def _matrices(self, line: np.ndarray, sig: np.ndarray) -> np.ndarray:
        """`at`'s arithmetic on flat ``line``, ``sig``, straight to matrices: the indexed
        elements keep their leading form, so nothing is scanned or copied out again."""
        j, inside, joint, w = self._locate(line, sig)
        out = g4.slerp(self.poses[line, j], self.poses[line, j + 1], sig - j).as_matrix()
        if inside.any():
            ctrl = self.controls[:, line[inside], joint]
            out[inside] = g4.de_casteljau(ctrl, w).as_matrix()
        return out


def scaled_search(
    joints: _Searched,
    tip_tol: float | np.ndarray,
    axis_tol: float | np.ndarray,
    measure: Callable[[Any, np.ndarray], Measure],
) -> tuple[np.ndarray, Measure]:
    """λ of every corner (module docstring, "Finding λ"), the widest measured within both
    tolerances, and what it measured. The search measures on the samples alone: a tip
    distance the blend attains, never below the nearest, so a λ it accepts is within the tip
    tolerance; the axis's largest angle on the samples keeps `AXIS_MARGIN` of its tolerance
    for what falls between them. A corner that fits no blend has λ = 0. The tolerances are
    one for all corners or one per corner (the shape of ``joints.turn[..., 0]``); ``measure``
    of the corners (or a ``subset``) at their λ."""
    tol = np.stack(np.broadcast_arrays(np.asarray(tip_tol), np.asarray(axis_tol)), axis=-1)
    with np.errstate(divide="ignore"):
        lam = np.min(np.minimum(LAMBDA_MAX, tol / (3.0 / 16.0 * joints.turn)), axis=-1)
    lam = np.maximum(lam, 1e-12)
    best = np.zeros_like(lam)  # the widest λ measured within both tolerances
    failed = np.full_like(lam, np.inf)  # the narrowest measured outside them
    measured = measure(joints, lam)
    kept = measured
    for round_ in range(_ROUNDS):
        used = np.maximum(measured.tip / tip_tol, measured.axis / axis_tol)
        ok = used <= 1.0
        wider = ok & (lam > best)
        kept = measured.where(wider, kept)
        best = np.where(wider, lam, best)
        failed = np.where(ok, failed, np.minimum(failed, lam))
        scaled = np.minimum(LAMBDA_MAX, lam * _AIM / np.maximum(used, 1e-300))
        scaled = np.where(scaled < failed, scaled, 0.5 * (best + failed))  # never back over
        again = (~ok | ((used < _GOOD) & (lam < LAMBDA_MAX))) & (scaled > best)
        if not again.any() or round_ == _ROUNDS - 1:
            break
        # Only the corners still moving are measured again.
        lam = np.where(again, np.maximum(scaled, 1e-12), lam)
        measured = measured.put(again, measure(joints.subset(again), lam[again]))
    if (best > 0.0).all():  # every corner measured within its tolerances at some λ
        return best, kept
    # A corner the rounds did not settle: bisection between what was measured either side.
    lo, hi = best, np.where(best > 0.0, best, np.minimum(failed, LAMBDA_MAX))
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        measured = measure(joints, np.maximum(mid, 1e-12))
        fits = (measured.tip <= tip_tol) & (measured.axis <= axis_tol)
        kept = measured.where(fits & (mid > lo), kept)
        lo, hi = np.where(fits, mid, lo), np.where(fits, hi, mid)
    return lo, kept


def blend_corners(
    poses: g4.Element,
    tip_tolerance_mm: float | np.ndarray,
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
    axis_tol = AXIS_MARGIN * np.radians(axis_tolerance_deg)
    found, measured = scaled_search(joints, tip_tolerance_mm, axis_tol, _measure)
    lam = np.maximum(found, NO_BLEND)  # a corner that fits no blend keeps a vanishing one
    if blendable is not None:
        lam = np.where(np.asarray(blendable, dtype=bool), lam, NO_BLEND)
    if np.any(lam != found):  # a corner kept: measure the vanishing blend it has
        measured = measured.where(lam == found, _measure(joints, lam))
    controls = _controls(joints, lam)
    tip = _refine_tip(joints, controls, measured)
    return CornerBlends(signed, lam, controls, tip, np.degrees(measured.axis))
