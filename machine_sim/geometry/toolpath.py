"""Precision points and poses on an n-grid of a patch, and the CI or MI pieces between them
(paper §6).

The grid: isoparametric lines u = i/n (moving along v) and v = i/n (moving along u),
0 ≤ i ≤ n. Each line has n pieces. A piece of order k passes through k precision items at
equally spaced parameters along its grid interval; order 2 uses the interval's ends and order 3
adds the parametric midpoint, as in §6.

Poses: origin at the surface point (the centre of the tool's base), local z along the unit
normal r_u × r_v / |r_u × r_v|, local x along the direction of motion (r_u on lines of constant
v, r_v on lines of constant u), made orthogonal to z; built as the rotation about the origin
followed by the translation (`g4.from_frame`).

Methods:
* ``ci``, order 2: (1 − t) r0 + t r1.  Order 3: (1 − t)² r0 + 2t(1 − t) q + t² r2 with
  q = −½ r0 + 2 r1 − ½ r2 (§6, "Quadratic CI").
* ``spline`` (order 4, beyond the paper): the C² cumulative B-spline of screws through every
  precision pose of a line (`g4.interpolating_spline`); piece j is its segment j.
* ``mi``, order 2: slerp, eq. (9). Order 3: de Casteljau slerp through [S0, Q, S2] with Q0 of
  eq. (19) used directly (``control = "additive"``, what the paper did) or Q solved from
  eq. (20) (``control = "solved"``). Orders 4 and 5: the de Casteljau motion through k
  consecutive poses at t = j/(k − 1), its interior control poses solved (a generalisation).

The tool axis of a CI path, which the curve itself does not carry, is the precision normals
interpolated the same way as the points and normalised, as a 5-axis CAM system would send it.

Cutter contact (docs/cutter_contact.md). With a ``cutter`` the surface point is the cutter-contact
(CC) point and the pose's origin is the cutter location (CL) that touches the surface there,
`Cutter.tip_from_contact`; every method then interpolates CL poses. Without one (``contact =
"tip"``, the paper's) the origin is the surface point itself, bit for bit as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

import g4
from machine_sim.errors import ScenarioError
from machine_sim.geometry.corner_blend import CornerBlends, blend_corners
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import BezierPatch

__all__ = [
    "METHODS",
    "ORDERS",
    "Pieces",
    "build_pieces",
    "contact_poses",
    "inclined_axis",
    "method_label",
    "parse_method_label",
    "precision_params",
]

METHODS = ("ci", "mi", "spline", "blend")
ORDERS = {"ci": (2, 3), "mi": (2, 3, 4, 5), "spline": (4,), "blend": (2,)}
_ORDER_NAMES = {2: "linear", 3: "quadratic", 4: "cubic", 5: "quartic"}
SPLINE_LABEL = "C² spline MI"
"""The name of the C² pose spline (`g4.interpolating_spline`): beyond the paper."""
BLEND_LABEL = "linear MI, blended corners"
"""The name of linear MI with its corners blended (`machine_sim.geometry.corner_blend`)."""
Direction = Literal["u", "v", "both"]
Control = Literal["additive", "solved"]


def method_label(method: str, order: int) -> str:
    """The paper's name of a method: ``("mi", 3)`` → ``"quadratic MI"``; the spline's is
    `SPLINE_LABEL`."""
    if method == "spline":
        return SPLINE_LABEL
    if method == "blend":
        return BLEND_LABEL
    return f"{_ORDER_NAMES[order]} {method.upper()}"


def parse_method_label(label: str) -> tuple[str, int]:
    """Inverse of `method_label`; raises `ScenarioError` listing the valid names."""
    valid = {method_label(m, k): (m, k) for m in METHODS for k in ORDERS[m]}
    if label not in valid:
        raise ScenarioError(f"unknown method {label!r}: expected one of {', '.join(valid)}")
    return valid[label]


def check_method(method: str, order: int, where: str = "toolpath") -> None:
    if method not in METHODS:
        raise ScenarioError(f"[{where}] method = {method!r}: expected one of {METHODS}")
    if order not in ORDERS[method]:
        raise ScenarioError(
            f"[{where}] order = {order} for method {method!r}: expected one of {ORDERS[method]}"
        )


@dataclass(frozen=True)
class LineSet:
    """The grid lines: ``along[l]`` is 'u' or 'v', ``level[l]`` the fixed parameter."""

    n: int
    along: np.ndarray  # (L,) of 'u' / 'v'
    level: np.ndarray  # (L,) the constant parameter of each line

    def uv(self, s: np.ndarray) -> np.ndarray:
        """Surface parameters ``(L, ..., 2)`` at line parameters ``s`` of shape ``(L, ...)``."""
        lev = np.broadcast_to(self.level.reshape(-1, *([1] * (s.ndim - 1))), s.shape)
        along_u = (self.along == "u").reshape(-1, *([1] * (s.ndim - 1)))
        u = np.where(along_u, s, lev)
        v = np.where(along_u, lev, s)
        return np.stack((u, v), axis=-1)

    def motion(self, r_u: np.ndarray, r_v: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The direction of motion ``(L, ..., 3)`` at line parameters ``s`` ``(L, ...)`` from the
        surface's partial derivatives there: r_u on lines along u, r_v on lines along v."""
        along_u = (self.along == "u").reshape(-1, *([1] * (s.ndim - 1)), 1)
        return np.where(along_u, r_u, r_v)


def grid_lines(n: int, direction: Direction = "both") -> LineSet:
    """The 2(n + 1) isoparametric lines of §6 (or the n + 1 of one direction)."""
    if not isinstance(n, int | np.integer) or isinstance(n, bool) or n < 1:
        raise ScenarioError(f"[toolpath] n = {n!r}: expected a whole number ≥ 1")
    if direction not in ("u", "v", "both"):
        raise ScenarioError(f"[toolpath] direction = {direction!r}: expected 'u', 'v' or 'both'")
    levels = np.arange(n + 1) / n
    dirs = ["u", "v"] if direction == "both" else [direction]
    along = np.repeat(np.array(dirs), n + 1)
    return LineSet(n, along, np.tile(levels, len(dirs)))


def precision_params(n: int, order: int) -> np.ndarray:
    """Line parameters ``(n, order)`` of the precision items of each piece."""
    j = np.arange(n)[:, None]
    m = np.arange(order)[None, :] / (order - 1)
    return (j + m) / n


def inclined_axis(
    normal: np.ndarray, motion: np.ndarray, lead_rad: float, tilt_rad: float
) -> np.ndarray:
    """The tool axis ``(..., 3)`` inclined from the unit surface ``normal`` by a lead angle in
    the direction of ``motion`` and a tilt angle across it.

    In the frame x̂ (motion, made orthogonal to the normal n), ŷ = n × x̂, n, the axis is
    k = (cos τ sin λ, sin τ, cos τ cos λ): λ = atan2(k·x̂, k·n) leans the tool forward
    along the motion, τ = asin(k·ŷ) sideways to its left, and the angle between k and n is
    arccos(cos λ cos τ). CAM systems' sign conventions for lead and tilt vary; these are
    the testbed's."""
    x_perp = motion - np.sum(motion * normal, axis=-1, keepdims=True) * normal
    x_hat = x_perp / np.linalg.norm(x_perp, axis=-1, keepdims=True)
    y_hat = np.cross(normal, x_hat)
    cl, sl, ct, st = np.cos(lead_rad), np.sin(lead_rad), np.cos(tilt_rad), np.sin(tilt_rad)
    return ct * sl * x_hat + st * y_hat + ct * cl * normal


@dataclass(frozen=True)
class ContactPoses:
    """Precision poses at their contact points, every array ``(L, ..., 3)``: the CC points on
    the surface and its unit normals there, the pose origins (the tips: the CC points
    themselves without a cutter, the CL points with one) and the unit tool axes; ``poses``
    the tool frames (``Element`` of shape ``(L, ...)``)."""

    contact_mm: np.ndarray
    normal: np.ndarray
    tip_mm: np.ndarray
    axis: np.ndarray
    poses: g4.Element


def contact_poses(
    surface: BezierPatch,
    lines: LineSet,
    s: np.ndarray,
    *,
    lead_rad: float = 0.0,
    tilt_rad: float = 0.0,
    cutter: Cutter | None = None,
) -> ContactPoses:
    """The precision poses at line parameters ``s`` ``(L, ...)`` with their CC points and
    design normals (`precision_poses`, which returns the poses alone)."""
    uv = lines.uv(s)
    r, r_u, r_v = surface.derivatives(uv[..., 0], uv[..., 1])
    normal = surface.normal(uv[..., 0], uv[..., 1])
    x = lines.motion(r_u, r_v, s)
    z = inclined_axis(normal, x, lead_rad, tilt_rad) if lead_rad or tilt_rad else normal
    tip = r if cutter is None else cutter.tip_from_contact(r, normal, z)
    return ContactPoses(r, normal, tip, z, g4.from_frame(tip, x, z))


def precision_poses(
    surface: BezierPatch,
    lines: LineSet,
    s: np.ndarray,
    *,
    lead_rad: float = 0.0,
    tilt_rad: float = 0.0,
    cutter: Cutter | None = None,
) -> tuple[np.ndarray, np.ndarray, g4.Element]:
    """Pose origins ``(L, ..., 3)``, unit tool axes and poses (``Element`` of shape
    ``(L, ...)``) at line parameters ``s`` of shape ``(L, ...)``. The tool axis is the
    surface normal, or with ``lead_rad`` / ``tilt_rad`` inclined from it (`inclined_axis`);
    local x stays along the motion, made orthogonal to the tool axis. The origin is the
    surface point, or with a ``cutter`` the CL point that touches the surface there
    (`Cutter.tip_from_contact`; `contact_poses` keeps the CC points too)."""
    c = contact_poses(surface, lines, s, lead_rad=lead_rad, tilt_rad=tilt_rad, cutter=cutter)
    return c.tip_mm, c.axis, c.poses


@dataclass(frozen=True)
class Pieces:
    """Interpolated pieces over the grid: ``L`` lines × ``n`` pieces, each of order ``k``."""

    surface: BezierPatch
    lines: LineSet
    method: str
    order: int
    control: str
    precision_s: np.ndarray  # (n, k) line parameters of the precision items
    precision_points: np.ndarray  # (L, n, k, 3)
    precision_normals: np.ndarray  # (L, n, k, 3) tool axes: the normals, inclined by lead/tilt
    controls_ci: np.ndarray | None  # (L, n, k, 3) Bézier control points (ci)
    normals_ci: np.ndarray | None  # (L, n, k, 3) Bézier controls of the tool axis (ci)
    controls_mi: g4.Element | None  # (k, L, n) de Casteljau control poses (mi)
    control_residual_mm: float  # worst miss of a precision pose by the motion (mi, solved)
    spline: g4.PoseSpline | None = None  # the C² spline of each line (spline)
    blends: CornerBlends | None = None  # linear MI with blended corners (blend)
    # The CC points on the design surface and its unit normals there, (L, n, k, 3): with
    # contact = "tip" (no cutter) the precision points themselves and the untilted normals.
    contact_points: np.ndarray | None = None
    contact_normals: np.ndarray | None = None
    cutter: Cutter | None = None  # the cutter the precision poses are CL poses of

    @property
    def label(self) -> str:
        if self.spline is not None:
            return SPLINE_LABEL
        if self.blends is not None:
            return BLEND_LABEL
        eq20 = self.method == "mi" and self.order == 3 and self.control == "solved"
        return method_label(self.method, self.order) + (" (eq. 20)" if eq20 else "")

    @property
    def shape(self) -> tuple[int, int]:
        return self.precision_points.shape[0], self.precision_points.shape[1]

    def line_s(self, t: np.ndarray) -> np.ndarray:
        """Line parameters ``(n, S)`` of piece parameters ``t`` (S,): for plotting along lines."""
        j = np.arange(self.lines.n)[:, None]
        return (j + np.asarray(t)[None, :]) / self.lines.n

    def _t_full(self, t: np.ndarray, per_piece: bool) -> np.ndarray:
        tt = np.asarray(t, dtype=float)
        if per_piece:
            if tt.shape[:2] != self.shape:
                raise ScenarioError(f"per-piece t has shape {tt.shape}; expected {self.shape}")
            return tt
        return tt.reshape(1, 1, *tt.shape)

    def evaluate(self, t: np.ndarray, per_piece: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Tool point and unit tool axis, each ``(L, n, ..., 3)``.

        ``t`` holds piece parameters: the same for every piece (shape ``(S...)``, giving
        ``(L, n, S..., 3)``), or with ``per_piece`` one set per piece (shape ``(L, n, ...)``).
        """
        tt = self._t_full(t, per_piece)
        if self.controls_ci is not None and self.normals_ci is not None:
            pts = _bezier(self.controls_ci, tt)
            ax = _bezier(self.normals_ci, tt)
            return pts, ax / np.linalg.norm(ax, axis=-1, keepdims=True)
        m = self.poses(t, per_piece).as_matrix()
        return m[..., :3, 3], m[..., :3, 2]

    def evaluate_line(self, line: int, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, None]:
        """Tool tip and axis ``(M, 3)`` along grid line ``line`` at path parameters ``sigma``
        in [0, n] (piece ⌊σ⌋, parameter σ − ⌊σ⌋): the pass a machine follows."""
        n = self.lines.n
        sig = np.asarray(sigma, dtype=float)
        j = np.clip(np.floor(sig).astype(int), 0, n - 1)
        t = sig - j
        if self.controls_ci is not None and self.normals_ci is not None:
            k = self.order
            b = g4.bernstein(k - 1, t)
            tip = np.einsum("nk,nkc->nc", b, self.controls_ci[line, j])
            ax = np.einsum("nk,nkc->nc", b, self.normals_ci[line, j])
            return tip, ax / np.linalg.norm(ax, axis=-1, keepdims=True), None
        if self.spline is not None:
            m = self.spline.matrices(np.full(sig.shape, line), np.clip(sig, 0.0, n))
            return m[..., :3, 3], m[..., :3, 2], None
        if self.blends is not None:
            m = self.blends.matrices(np.full(sig.shape, line), sig)
            return m[..., :3, 3], m[..., :3, 2], None
        if self.controls_mi is None:  # pragma: no cover - every Pieces has one or the other
            raise ScenarioError("pieces without controls")
        ctrl = g4.Element(self.controls_mi.coeffs[:, line, j])
        m = g4.de_casteljau(ctrl, t).as_matrix()
        return m[:, :3, 3], m[:, :3, 2], None

    def smooth_joints(self, line: int, per_piece: int) -> np.ndarray | None:
        """The interior joints ``(n − 1,)`` of ``line`` across which the path is C² at a
        schedule's ``per_piece`` samples a piece: every one of the spline's, the blends' wide
        enough ones (`CornerBlends.smooth_joints`); None for pieces that meet at corners."""
        if self.spline is not None:
            return np.ones(self.shape[1] - 1, dtype=bool)
        if self.blends is not None:
            return self.blends.smooth_joints(line, per_piece)
        return None

    def poses(self, t: np.ndarray, per_piece: bool = False) -> g4.Element:
        """The MI motion ``(L, n, ...)`` at piece parameters ``t`` (as in `evaluate`)."""
        if self.controls_mi is None and self.spline is None and self.blends is None:
            raise ScenarioError(f"{self.label} is a curve: it has no poses, only points")
        tt = self._t_full(t, per_piece)
        whole = self.spline if self.spline is not None else self.blends
        if whole is not None:  # one motion along each whole line: σ = piece + t
            n_lines, n = self.shape
            shape = np.broadcast_shapes((n_lines, n, *([1] * (tt.ndim - 2))), tt.shape)
            line = np.broadcast_to(np.arange(n_lines).reshape(-1, *([1] * (len(shape) - 1))), shape)
            piece = np.broadcast_to(np.arange(n).reshape(1, -1, *([1] * (len(shape) - 2))), shape)
            return whole.at(line, piece + np.broadcast_to(tt, shape))
        assert self.controls_mi is not None
        c = self.controls_mi.coeffs  # (k, L, n, 16, K)
        ctrl = c.reshape(*c.shape[:3], *([1] * (tt.ndim - 2)), *c.shape[-2:])
        return g4.de_casteljau(g4.Element(ctrl), tt)


def _bezier(controls: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Bézier curves with controls ``(L, n, k, 3)`` at ``t`` of shape ``(L or 1, n or 1, ...)``
    → ``(L, n, ..., 3)``."""
    k = controls.shape[2]
    weights = g4.bernstein(k - 1, t)  # (L or 1, n or 1, ..., k)
    out = np.zeros(())
    for j in range(k):
        cj = controls[:, :, j].reshape(*controls.shape[:2], *([1] * (t.ndim - 2)), 3)
        out = out + weights[..., j, None] * cj
    return out


def build_pieces(
    surface: BezierPatch,
    n: int,
    method: str,
    order: int,
    *,
    direction: Direction = "both",
    control: Control = "additive",
    lead_rad: float = 0.0,
    tilt_rad: float = 0.0,
    corner_tolerance: tuple[float, float] = (0.02, 0.5),
    cutter: Cutter | None = None,
    lines: LineSet | None = None,
) -> Pieces:
    """The CI or MI pieces of order ``order`` on the n-grid of ``surface``; the tool axes of
    the precision poses inclined by ``lead_rad`` and ``tilt_rad`` (`precision_poses`), their
    origins the CL points of ``cutter`` (None: the surface points).
    ``corner_tolerance`` is (tip mm, tool axis deg) of the blended corners (``blend``).
    ``lines`` replaces the grid (``n`` and ``direction`` then unused): a raster's
    (`machine_sim.geometry.raster`)."""
    if lines is None:
        lines = grid_lines(n, direction)
    at = _At(surface, lines, lead_rad, tilt_rad, cutter)
    if method == "spline":  # its order is the cubic's whatever a default says
        return _spline_pieces(at)
    if method == "blend":
        return _blended_pieces(at, corner_tolerance)
    check_method(method, order)
    if control not in ("additive", "solved"):
        raise ScenarioError(
            f"[toolpath] quadratic_control = {control!r}: expected 'additive' (eq. 19) "
            "or 'solved' (eq. 20)"
        )
    s = precision_params(lines.n, order)
    s_l = np.broadcast_to(s, (len(lines.along), *s.shape))
    c = at.poses(s_l)
    pts, normals, poses = c.tip_mm, c.axis, c.poses
    controls_ci = normals_ci = None
    controls_mi = None
    residual = 0.0
    if method == "ci":
        control = "additive"
        binv = np.linalg.inv(g4.bernstein(order - 1, np.arange(order) / (order - 1)))
        # Order 3: q = −½ r0 + 2 r1 − ½ r2 (§6), the middle row of B⁻¹.
        controls_ci = np.einsum("jm,lnmc->lnjc", binv, pts)
        normals_ci = np.einsum("jm,lnmc->lnjc", binv, normals)
    else:
        solve = order > 3 or control == "solved"
        items = [poses[:, :, m] for m in range(order)]
        sol = g4.interpolating_controls(items, solve=solve)
        controls_mi = sol.controls
        residual = float(np.max(sol.residual_distance)) if solve else 0.0
    return Pieces(
        surface=surface,
        lines=lines,
        method=method,
        order=order,
        control=control if order == 3 else ("solved" if order > 3 else "additive"),
        precision_s=s,
        precision_points=pts,
        precision_normals=normals,
        controls_ci=controls_ci,
        normals_ci=normals_ci,
        controls_mi=controls_mi,
        control_residual_mm=residual,
        contact_points=c.contact_mm,
        contact_normals=c.normal,
        cutter=at.cutter,
    )


@dataclass(frozen=True)
class _At:
    """Where the precision poses are: the surface, its lines, the incline and the cutter."""

    surface: BezierPatch
    lines: LineSet
    lead_rad: float
    tilt_rad: float
    cutter: Cutter | None

    def poses(self, s: np.ndarray) -> ContactPoses:
        incline = {"lead_rad": self.lead_rad, "tilt_rad": self.tilt_rad}
        return contact_poses(self.surface, self.lines, s, cutter=self.cutter, **incline)

    def knots(self) -> ContactPoses:
        """The n + 1 precision poses of every line."""
        n = self.lines.n
        return self.poses(np.broadcast_to(np.arange(n + 1) / n, (len(self.lines.along), n + 1)))


def _whole_line_pieces(
    at: _At,
    knots: ContactPoses,
    method: str,
    order: int,
    residual: float,
    **motion: object,
) -> Pieces:
    """Pieces of a motion along each whole line (the spline, the blended corners): piece j is
    σ in [j, j + 1], its precision items the two end poses."""
    lines, surface = at.lines, at.surface
    n = lines.n
    ends = np.stack((np.arange(n), np.arange(1, n + 1)), axis=-1)  # (n, 2) knot indices
    return Pieces(
        surface=surface,
        lines=lines,
        method=method,
        order=order,
        control="solved" if method == "spline" else "additive",
        precision_s=precision_params(n, 2),
        precision_points=knots.tip_mm[:, ends],
        precision_normals=knots.axis[:, ends],
        controls_ci=None,
        normals_ci=None,
        controls_mi=None,
        control_residual_mm=residual,
        contact_points=knots.contact_mm[:, ends],
        contact_normals=knots.normal[:, ends],
        cutter=at.cutter,
        **motion,  # type: ignore[arg-type]
    )


def _spline_pieces(at: _At) -> Pieces:
    """The C² spline through the n + 1 precision poses of each line (`g4.interpolating_spline`)."""
    n = at.lines.n
    if n < 3:
        raise ScenarioError(
            f"[toolpath] n = {n}: the {SPLINE_LABEL} needs n >= 3 (its not-a-knot ends take "
            "four poses a line)"
        )
    knots = at.knots()
    spline = g4.interpolating_spline(knots.poses)
    return _whole_line_pieces(at, knots, "spline", 4, spline.residual, spline=spline)


def _blended_pieces(at: _At, corner_tolerance: tuple[float, float]) -> Pieces:
    """Linear MI through the n + 1 precision poses of each line, its interior corners blended
    within ``corner_tolerance`` (`machine_sim.geometry.corner_blend`)."""
    n = at.lines.n
    if n < 2:
        raise ScenarioError(f"[toolpath] n = {n}: the {BLEND_LABEL} need n >= 2 (a corner)")
    knots = at.knots()
    blends = blend_corners(knots.poses, *corner_tolerance)
    return _whole_line_pieces(at, knots, "blend", 2, 0.0, blends=blends)
