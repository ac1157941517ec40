"""Milling cutters as one value type: ball, flat and bull-nose (torus), and the CL offset.

Every cutter here is a solid of revolution about its axis, described by two radii: the
cutter radius R (half the diameter) and the corner radius r, with 0 <= r <= R.

- ball: r = R (the corner torus closes to a sphere);
- flat: r = 0 (the corner torus degenerates to the bottom edge circle);
- bull: 0 < r < R.

So every question the testbed asks of a cutter (its profile, the CL offset of a contact
point, the intersection of a ray with it) is written once against (R, r), with no branch on
the shape (opencamlib's `BullCutter` is the same idea; see shared/STYLE.md).

Frames and names. The *tip* is the lowest point of the cutter on its axis (the tool point of
the machine's kinematics: the centre of the tool's base in the paper's §6); the unit *axis*
points from the tip up into the spindle. The corner torus's centre circle has radius R - r
and lies at height r above the tip, in the plane normal to the axis. The *cutter-contact*
(CC) point is a point of the design surface with unit normal n pointing out of the material,
towards the tool.

The CL offset (docs/cutter_contact.md). The cutter touches the surface at CC when the
cutter's outward normal there is -n. On the torus the outward normal at a point is the unit
vector from the nearest point of the centre circle, so that point is CC + r n; the centre
circle's point lies at (R - r) f from the corner centre O = tip + r a, where f is the unit
component of n normal to the axis a (the side of the tool that leans towards the part):

    O   = CC + r n + (R - r) f,     f = (n - (n·a) a) / |n - (n·a) a|
    tip = O - r a

For a ball (R - r = 0) f drops out: tip = CC + r (n - a). Where n is parallel to a, the flat
part of the bottom (radius R - r) touches the surface, f is undefined and taken as 0: the tip
is the CC point itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from machine_sim.errors import PoseInputError, ScenarioError

if TYPE_CHECKING:
    from machine_sim.geometry.surfaces import BezierPatch

__all__ = ["SHAPES", "Clearance", "Cutter", "CutterShape"]

CutterShape = Literal["ball", "flat", "bull"]
SHAPES: tuple[CutterShape, ...] = ("ball", "flat", "bull")

# Below this |n - (n·a) a| the normal is taken as parallel to the axis (the flat of the
# bottom touches): 1e-12 is far below any lead or tilt a CAM system writes (1e-12 rad) and
# far above the rounding of a unit vector's components (~1e-16).
_PARALLEL = 1e-12
# The contact must be on the cutter's lower side: the tool axis may not lean past the
# surface's tangent plane (n·a > 0). 1e-9 keeps a pose 1e-9 rad short of that.
_MIN_COS = 1e-9
# The clearance's search for the corner circle's lowest point (`Cutter.clearance_mm`): 16
# samples of the circle (a lowest sample within 11.25 deg of the lowest point), then at most
# 24 secant steps (or halvings, at the patch's edge) within a sample spacing of it, stopped
# once no point moves 1e-13 mm; where h''(θ) is not above 1e-9 mm/rad² (the circle level
# with the surface) the search stops.
_CIRCLE_SAMPLES = 16
_CLEARANCE_STEPS = 24
_CLEARANCE_ATOL_MM = 1e-13
_FLAT_CURVATURE = 1e-9
# A cutter point counts towards the clearance where its foot is within 1e-3 of the patch's uv
# square. A contact on an edge or at a corner lands there to Newton's tolerance, and between
# poses the interpolated motion lets it drift past the edge by the chord error (microns, a
# few 1e-4 of an 18 mm part); the extension within 1e-3 of an edge is the patch's smooth
# continuation, off its tangent continuation by |r_uu| (1e-3)² / 2 (1e-5 mm at |r_uu| = 20 mm).
_UV_EDGE = 1e-3
# Where the corner circle crosses the patch's edge: at most 16 false-position (Illinois) steps,
# stopped once the crossing is bracketed to 1e-9 mm along the circle.
_EDGE_STEPS = 16
# The samples' searches start within 0.5 of the patch's square in (u, v): a tangent-plane step
# from a foot near an edge can land far beyond it, where the extension folds.
_START_REACH = 0.5
_EDGE_ATOL_MM = 1e-9


@dataclass(frozen=True)
class Clearance:
    """`Cutter.clearance` of ``(...)`` poses: the signed clearance (mm; + clear, − into the
    part), the surface parameters of the least point's foot ``(..., 2)``, and the angle of
    that point on the corner circle (rad; NaN where the tip is the least point)."""

    gap_mm: np.ndarray
    uv: np.ndarray
    theta_rad: np.ndarray


@dataclass(frozen=True)
class Cutter:
    """A milling cutter: ``shape``, cutter radius ``radius_mm`` (R), corner radius
    ``corner_radius_mm`` (r; R for a ball, 0 for a flat end) and ``flute_length_mm``, the
    length of the cutting part above the tip.

    Build it with `Cutter.of`, which checks the sizes and names what it refuses."""

    shape: CutterShape
    radius_mm: float
    corner_radius_mm: float
    flute_length_mm: float

    @classmethod
    def of(
        cls,
        shape: str,
        diameter_mm: float,
        corner_radius_mm: float | None = None,
        flute_length_mm: float | None = None,
    ) -> Cutter:
        """A cutter from the sizes a tool table gives. ``corner_radius_mm`` is needed for a
        bull-nose cutter only (a ball's is D/2, a flat end's 0; giving another is an error);
        ``flute_length_mm`` defaults to 3 D. Raises `ScenarioError` naming the size."""
        if shape not in SHAPES:
            raise ScenarioError(f"shape = {shape!r}: expected one of {', '.join(SHAPES)}")
        d = _positive("diameter_mm", diameter_mm)
        big_r = d / 2.0
        implied = {"ball": big_r, "flat": 0.0}.get(shape)
        if corner_radius_mm is None:
            if implied is None:
                raise ScenarioError(
                    "corner_radius_mm: a bull-nose cutter needs its corner radius "
                    f"(0 < r < D/2 = {big_r:g} mm)"
                )
            r = implied
        else:
            r = _finite("corner_radius_mm", corner_radius_mm)
            if implied is not None and not math.isclose(r, implied, rel_tol=0.0, abs_tol=1e-12):
                raise ScenarioError(
                    f"corner_radius_mm = {r!r}: a {shape} cutter's corner radius is "
                    f"{implied:g} mm (D/2 for a ball, 0 for a flat end)"
                )
            if implied is None and not 0.0 < r < big_r:
                raise ScenarioError(
                    f"corner_radius_mm = {r!r}: expected 0 < r < D/2 = {big_r:g} mm for a "
                    "bull-nose cutter (r = D/2 is a ball, r = 0 a flat end)"
                )
        length = 3.0 * d if flute_length_mm is None else flute_length_mm
        length = _positive("flute_length_mm", length)
        if length < r:
            raise ScenarioError(
                f"flute_length_mm = {length!r}: expected at least the corner radius {r:g} mm"
            )
        return cls(shape, big_r, float(r), float(length))  # type: ignore[arg-type]

    @property
    def diameter_mm(self) -> float:
        return 2.0 * self.radius_mm

    @property
    def label(self) -> str:
        """``"bull D10 r2"``, ``"ball D6"``, ``"flat D8"``."""
        text = f"{self.shape} D{self.diameter_mm:g}"
        return f"{text} r{self.corner_radius_mm:g}" if self.shape == "bull" else text

    def sizes(self) -> dict[str, str | float]:
        """The cutter as a tool table states it (plain JSON): shape and sizes in mm."""
        return {
            "shape": self.shape,
            "diameter_mm": self.diameter_mm,
            "corner_radius_mm": self.corner_radius_mm,
            "flute_length_mm": self.flute_length_mm,
        }

    def profile_radius(self, height_mm: np.ndarray) -> np.ndarray:
        """The cutter's radius at ``height_mm`` above the tip along its axis (any shape):
        (R - r) + sqrt(r² - (r - h)²) in the corner (h < r), R above it up to the flute
        length; NaN below the tip or above the flutes."""
        h = np.asarray(height_mm, dtype=float)
        big_r, r = self.radius_mm, self.corner_radius_mm
        inside = (h >= 0.0) & (h <= self.flute_length_mm)
        corner = (big_r - r) + np.sqrt(np.clip(r * r - (r - h) ** 2, 0.0, None))
        rho = np.where(h < r, corner, big_r)
        return np.where(inside, rho, np.nan)

    def tip_from_contact(
        self, contact_mm: np.ndarray, normal: np.ndarray, axis: np.ndarray
    ) -> np.ndarray:
        """The tip ``(..., 3)`` of the cutter that touches the surface at ``contact_mm``
        (CC points, ``(..., 3)``) with unit surface ``normal`` and unit tool ``axis``
        (module docstring). Raises `PoseInputError` naming the first pose whose axis leans
        past the surface's tangent plane (n·a <= 0), where the cutter's bottom cannot touch."""
        cc = np.asarray(contact_mm, dtype=float)
        n = np.asarray(normal, dtype=float)
        a = np.asarray(axis, dtype=float)
        cos_na = np.sum(n * a, axis=-1, keepdims=True)
        bad = ~(cos_na[..., 0] > _MIN_COS)
        if np.any(bad):
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            raise PoseInputError(
                f"pose {index[0] if len(index) == 1 else index}: the tool axis makes "
                f"{math.degrees(math.acos(float(np.clip(cos_na[..., 0][index], -1, 1)))):.6g} deg "
                "with the surface normal: expected under 90 deg, so that the cutter's "
                "bottom can touch the surface"
            )
        f = _lean(n, a, cos_na)
        big_r, r = self.radius_mm, self.corner_radius_mm
        return cc + r * n + (big_r - r) * f - r * a

    def clearance_mm(
        self,
        surface: BezierPatch,
        tip_mm: np.ndarray,
        axis: np.ndarray,
        *,
        clamp: bool = False,
        start_uv: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """`clearance`'s ``(gap_mm, uv)``."""
        c = self.clearance(surface, tip_mm, axis, clamp=clamp, start_uv=start_uv)
        return c.gap_mm, c.uv

    def clearance(
        self,
        surface: BezierPatch,
        tip_mm: np.ndarray,
        axis: np.ndarray,
        *,
        clamp: bool = False,
        start_uv: np.ndarray | None = None,
    ) -> Clearance:
        """The cutter's signed clearance to ``surface`` near its contact ``(...)`` mm (+ clear
        of it, − into it) with tips ``(..., 3)`` and unit axes, and the surface parameters
        ``(..., 2)`` of the contact (docs/cutter_contact.md, "Point errors with a cutter").

        The clearance is the least of two distances: the tip's, and the corner torus's, the
        least signed distance h(θ) of its centre circle c(θ) = O + (R − r)(cos θ e1 + sin θ e2)
        minus r (O = tip + r a). h is sampled at `_CIRCLE_SAMPLES` angles; two samples (the
        least over the patch, and the least of all) are refined by Newton-secant steps on
        h'(θ) = (R − r) n·t (n the surface normal at c's foot, t the circle's unit tangent;
        the first step with a plane's h''), kept within a sample spacing of each, and where
        the circle crosses the patch's edge the crossing is found by false position. Every
        point tried is a point of the cutter; the least distance met is kept, of the points
        over the patch (their feet on the untrimmed surface within its uv square, to
        `_UV_EDGE`: beyond an edge there is no design surface to gouge, and the patch's
        polynomial extension there is not the part; ``clamp`` applies to the tip's and the
        centre's distances, as for a tip's error).

        For a ball (R = r) it is exact: the centre's distance minus r. For a bull and a flat
        end it is the clearance of the tip and of the corner circle, to features of h wider
        than the samples' 22.5 deg (a flat bottom bridging a convex bump between them is not
        seen, nor a wave on the part shorter than that across the cutter; the cut,
        `machine_sim.evaluate.cut`, sees both). At a CL pose of `tip_from_contact` it is 0.

        Far beyond a small patch the nearest-point search need not converge (the extension
        folds, or a rational patch meets a pole): such cutter points do not count, and a pose
        none of whose points is found over the patch (a cutter wider than the part) gets NaN."""
        tip = np.asarray(tip_mm, dtype=float)
        a = np.asarray(axis, dtype=float)
        r = self.corner_radius_mm
        lead = tip.shape[:-1]
        if self.radius_mm == r:
            d, uv = surface.signed_distance_and_uv(tip + r * a, clamp, start_uv)
            return Clearance(d - r, uv, np.full(lead, np.nan))
        tip, a = tip.reshape(-1, 3), np.broadcast_to(a, tip.shape).reshape(-1, 3)
        start = None if start_uv is None else np.asarray(start_uv, dtype=float).reshape(-1, 2)
        # A wide cutter's tip can lie far beyond a small patch's edge, where the search for
        # its foot need not converge: it then does not count (+inf), its corner still does.
        best, best_uv = surface.signed_distance_and_uv(tip, clamp, start, strict=False)
        lost = np.isnan(best)
        if lost.any():
            best = np.where(lost, np.inf, best)
            best_uv = np.where(lost[:, None], 0.5, best_uv)
        ring = _CornerCircle(surface, tip + r * a, a, *_perpendiculars(a), self.radius_mm - r, r)
        # (u, v, θ) of each pose's least point; θ NaN: the tip
        at = np.concatenate((best_uv, np.full((len(best), 1), np.nan)), axis=-1)
        best, at = ring.least(best, at)
        best = np.where(np.isfinite(best), best, np.nan)  # no point of it over the patch found
        return Clearance(best.reshape(lead), at[:, :2].reshape((*lead, 2)), at[:, 2].reshape(lead))

    def kernel_args(self) -> tuple[float, float, float]:
        """``(R, r, flute length)`` in mm: all a compiled kernel needs of any cutter."""
        return self.radius_mm, self.corner_radius_mm, self.flute_length_mm


@dataclass(frozen=True)
class _CornerCircle:
    """The corner circles of P cutter poses on ``surface``: centres O ``(P, 3)``, axes and
    in-plane unit vectors e1, e2, radius R − r (``rho``) and the corner radius r; h(θ) is
    the signed distance of c(θ) = O + rho (cos θ e1 + sin θ e2) (`Cutter.clearance_mm`)."""

    surface: BezierPatch
    centre: np.ndarray
    axis: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    rho: float
    r: float

    def at(self, theta: np.ndarray, rows: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Points c(θ) and radial unit vectors ``(..., P', 3)`` (``rows`` picks poses)."""
        t = theta[..., None]
        e1, e2, centre = (x if rows is None else x[rows] for x in (self.e1, self.e2, self.centre))
        radial = np.cos(t) * e1 + np.sin(t) * e2
        return centre + self.rho * radial, radial

    def slope(
        self, theta: np.ndarray, uv: np.ndarray, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """h'(θ) = rho n·t (∇h = n at c's foot ``uv``) and a plane's h''(θ) = −rho n·radial."""
        lost = np.isnan(uv[..., 0])  # a foot not found: its slope is NaN
        safe = np.where(lost[..., None], 0.5, uv)
        n = np.where(lost[..., None], np.nan, self.surface.normal(safe[..., 0], safe[..., 1]))
        radial = self.at(theta, rows)[1]
        tangent = np.cross(self.axis if rows is None else self.axis[rows], radial)
        return self.rho * np.sum(n * tangent, -1), -self.rho * np.sum(n * radial, -1)

    def least(self, best: np.ndarray, best_at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``best`` ``(P,)`` lowered by h − r over the patch: samples, edge crossings, and
        the searches from the least sample over the patch and the least of all."""
        k = _CIRCLE_SAMPLES
        theta_k = np.arange(k) * (2.0 * np.pi / k)  # (K,)
        theta_kp = np.broadcast_to(theta_k[:, None], (k, len(best)))
        rim = self.at(theta_kp)[0]  # (K, P, 3)
        h_k, uv_k = self.surface.signed_distance_and_uv(
            rim, False, self._starts(rim, best_at), strict=False
        )
        over = _over_patch(uv_k)
        sample_gap = np.where(over, h_k - self.r, np.inf)
        best, best_at = _least(best, best_at, sample_gap, _with(uv_k, theta_kp))
        best, best_at = self.edge_crossings(theta_k, (h_k, uv_k, over), best, best_at)
        # Two starts: the least sample over the patch, whose search stays over it (a step
        # leaving it is halved), and the least of all (near an edge the contact's
        # neighbours fall beyond it; that search crosses back to the contact).
        found = np.isfinite(h_k)  # the searches that converged (far beyond an edge some don't)
        low = np.stack(
            (np.argmin(sample_gap, axis=0), np.argmin(np.where(found, h_k, np.inf), axis=0))
        )  # (2, P)
        uv_k = np.where(found[..., None], uv_k, best_at[:, :2])  # finite starts
        uv = np.take_along_axis(uv_k, low[..., None], axis=0)
        return self.search(theta_k[low], uv, 2.0 * np.pi / k, best, best_at)

    def _starts(self, points: np.ndarray, at: np.ndarray) -> np.ndarray:
        """Starts ``(K, P, 2)`` of the nearest-point search for ``points`` ``(K, P, 3)`` near
        the feet ``uv`` ``(P, 2)``: one Gauss-Newton step on the tangent plane there (the
        feet of circle points a cutter radius away, in a Newton step or two fewer)."""
        uv = at[:, :2]
        r, r_u, r_v = self.surface.derivatives(uv[:, 0], uv[:, 1])
        d = points - r
        g11, g12, g22 = (np.sum(x * y, -1) for x, y in ((r_u, r_u), (r_u, r_v), (r_v, r_v)))
        b1, b2 = np.sum(d * r_u, -1), np.sum(d * r_v, -1)
        det = g11 * g22 - g12 * g12
        ok = det > 0.0
        det = np.where(ok, det, 1.0)
        du = np.where(ok, (g22 * b1 - g12 * b2) / det, 0.0)
        dv = np.where(ok, (g11 * b2 - g12 * b1) / det, 0.0)
        return np.clip(uv + np.stack((du, dv), axis=-1), -_START_REACH, 1.0 + _START_REACH)

    def search(
        self,
        theta: np.ndarray,
        uv: np.ndarray,
        spacing: float,
        best: np.ndarray,
        best_at: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Newton-secant steps on h' from ``theta`` ``(2, P)`` within ``spacing`` of it; the
        first row's steps that leave the patch are halved. Poses drop out of the steps once
        both rows have converged (their step moves no point `_CLEARANCE_ATOL_MM`)."""
        stays = np.array([[True], [False]])
        lo, hi = theta - spacing, theta + spacing
        slope, curve = self.slope(theta, uv)
        step = np.where(curve > _FLAT_CURVATURE, -slope / np.where(curve > 0, curve, 1.0), 0.0)
        act = np.arange(theta.shape[1])  # the poses still searching
        for _ in range(_CLEARANCE_STEPS):
            keep = np.max(np.abs(step), axis=0) * self.rho >= _CLEARANCE_ATOL_MM
            act, theta, slope, step, uv, lo, hi = (
                x[:, keep] if x.ndim > 1 else x[keep] for x in (act, theta, slope, step, uv, lo, hi)
            )
            if len(act) == 0:
                break
            trial = np.clip(theta + step, lo, hi)
            point = self.at(trial, act)[0]
            h, uv_t = self.surface.signed_distance_and_uv(point, False, uv, strict=False)
            over_t = _over_patch(uv_t)
            gap = np.where(over_t, h - self.r, np.inf)
            best[act], best_at[act] = _least(best[act], best_at[act], gap, _with(uv_t, trial))
            slope_t, plane = self.slope(trial, uv_t, act)
            moved = trial != theta
            curve = np.where(moved, (slope_t - slope) / np.where(moved, trial - theta, 1.0), plane)
            accept = (over_t | ~stays) & np.isfinite(h)
            usable = curve > _FLAT_CURVATURE
            newton = np.where(usable, -slope_t / np.where(usable, curve, 1.0), 0.0)
            step = np.where(accept, newton, 0.5 * (trial - theta))
            theta = np.where(accept, trial, theta)
            slope = np.where(accept, slope_t, slope)
            uv = np.where(accept[..., None], uv_t, uv)
        return best, best_at

    def edge_crossings(
        self,
        theta_k: np.ndarray,
        samples: tuple[np.ndarray, np.ndarray, np.ndarray],
        best: np.ndarray,
        best_at: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``best`` lowered by the circle's points where it crosses the patch's edge (between
        neighbouring samples ``(K, P)``, one over the patch and one not): the point over it,
        bracketed by false position (`_EDGE_STEPS`). Near an edge the lowest point over
        the patch is often there, at the end of the arc over it."""
        h_k, uv_k, over = samples  # (K, P) distances, feet, whether over the patch
        k = len(theta_k)
        j, p = np.nonzero(over != np.roll(over, -1, axis=0))  # samples j and j + 1 (mod K)
        if len(j) == 0:
            return best, best_at
        first_over = over[j, p]
        inside = theta_k[j] + np.where(first_over, 0.0, 2.0 * np.pi / k)
        outside = theta_k[j] + np.where(first_over, 2.0 * np.pi / k, 0.0)
        j_in, j_out = np.where(first_over, j, (j + 1) % k), np.where(first_over, (j + 1) % k, j)
        uv, h_in = uv_k[j_in, p], h_k[j_in, p]
        f_in, f_out = _past_edge(uv), _past_edge(uv_k[j_out, p])  # <= 0 over, > 0 beyond
        side = np.zeros(len(j))  # Illinois: which end was kept last (-1 inside, +1 outside)
        for _ in range(_EDGE_STEPS):
            # false position on the foot's distance past the edge, halving a stuck end's value
            mid = inside + (outside - inside) * f_in / np.where(f_in != f_out, f_in - f_out, 1.0)
            mid = np.where(np.isfinite(mid), mid, 0.5 * (inside + outside))
            h_mid, uv_mid = self.surface.signed_distance_and_uv(
                self.at(mid, p)[0], False, uv, strict=False
            )
            f_mid = _past_edge(uv_mid)
            is_over = f_mid <= 0.0
            h_in = np.where(is_over, h_mid, h_in)
            inside, f_in = np.where(is_over, mid, inside), np.where(is_over, f_mid, f_in)
            outside, f_out = np.where(is_over, outside, mid), np.where(is_over, f_out, f_mid)
            f_out = np.where(is_over & (side > 0), 0.5 * f_out, f_out)
            f_in = np.where(~is_over & (side < 0), 0.5 * f_in, f_in)
            side = np.where(is_over, 1.0, -1.0)
            uv = np.where(is_over[:, None], uv_mid, uv)
            if float(np.max(np.abs(outside - inside), initial=0.0)) * self.rho < _EDGE_ATOL_MM:
                break
        gap = h_in - self.r  # the last point found over the patch
        out, out_at = best.copy(), best_at.copy()
        np.minimum.at(out, p, gap)
        lowered = (out[p] == gap) & (gap < best[p])
        out_at[p[lowered]] = _with(uv, inside)[lowered]
        return out, out_at


def _with(uv: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``(..., 3)``: surface parameters ``(..., 2)`` and circle angles ``(...)`` side by side."""
    return np.concatenate((uv, np.broadcast_to(theta, uv.shape[:-1])[..., None]), axis=-1)


def _least(
    best: np.ndarray, best_uv: np.ndarray, gap: np.ndarray, uv: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``best`` ``(...)`` and its ``best_uv`` (any trailing size: (u, v, θ) here) lowered to
    the least of ``gap`` ``(K, ...)`` with theirs ``uv`` ``(K, ..., C)``."""
    pick = np.argmin(gap, axis=0)[None]
    least = np.take_along_axis(gap, pick, axis=0)[0]
    closer = least < best
    least_uv = np.take_along_axis(uv, pick[..., None], axis=0)[0]
    return np.where(closer, least, best), np.where(closer[..., None], least_uv, best_uv)


def _past_edge(uv: np.ndarray) -> np.ndarray:
    """How far parameters ``(..., 2)`` lie past the patch's square, less `_UV_EDGE` (> 0:
    beyond it; a piecewise smooth function for the false position at an edge)."""
    return np.max(np.concatenate((-uv, uv - 1.0), axis=-1), axis=-1) - _UV_EDGE


def _over_patch(uv: np.ndarray) -> np.ndarray:
    """Whether parameters ``(..., 2)`` lie in the patch's square (within `_UV_EDGE`)."""
    return np.all((uv >= -_UV_EDGE) & (uv <= 1.0 + _UV_EDGE), axis=-1)


def _perpendiculars(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors e1, e2 ``(..., 3)`` with (e1, e2, a) right-handed and orthonormal."""
    helper = np.where(np.abs(a[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = np.cross(helper, a)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    return e1, np.cross(a, e1)


def _lean(n: np.ndarray, a: np.ndarray, cos_na: np.ndarray) -> np.ndarray:
    """f: the unit component of ``n`` normal to ``a`` (0 where n is parallel to a)."""
    n_perp = n - cos_na * a
    size = np.linalg.norm(n_perp, axis=-1, keepdims=True)
    return np.where(size > _PARALLEL, n_perp / np.where(size > _PARALLEL, size, 1.0), 0.0)


def _finite(key: str, value: float) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{key} = {value!r}: expected a number in mm") from None
    if not math.isfinite(number):
        raise ScenarioError(f"{key} = {value!r}: expected a finite size in mm")
    return number


def _positive(key: str, value: float) -> float:
    number = _finite(key, value)
    if number <= 0.0:
        raise ScenarioError(f"{key} = {value!r}: expected a size > 0 mm")
    return number
