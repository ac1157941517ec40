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

__all__ = ["SHAPES", "Cutter", "CutterShape"]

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
# samples of the circle (a lowest sample within 11.25 deg of the lowest point), then at most 16
# secant steps within a sample spacing of it, stopped once no point moves 1e-13 mm; where
# h''(θ) is not above 1e-9 mm/rad² (the circle level with the surface) the search stops.
_CIRCLE_SAMPLES = 16
_CLEARANCE_STEPS = 16
_CLEARANCE_ATOL_MM = 1e-13
_FLAT_CURVATURE = 1e-9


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
        """The cutter's signed clearance to ``surface`` near its contact ``(...)`` mm (+ clear
        of it, − into it) with tips ``(..., 3)`` and unit axes, and the surface parameters
        ``(..., 2)`` of the contact (docs/cutter_contact.md, "Point errors with a cutter").

        The clearance is the least of two distances: the tip's, and the corner torus's, the
        least signed distance h(θ) of its centre circle c(θ) = O + (R − r)(cos θ e1 + sin θ e2)
        minus r (O = tip + r a). h is sampled at `_CIRCLE_SAMPLES` angles, and its least
        sample refined by Newton-secant steps on h'(θ) = (R − r) n·t (n the surface normal at
        c's foot, t the circle's unit tangent; the first step with a plane's h''), kept
        within a sample spacing of it. Every point tried is a point of the cutter, and the
        least distance met is kept. For a ball
        (R = r) it is exact: the centre's distance minus r. For a bull and a flat end it is
        the clearance of the tip and of the whole corner circle (a flat bottom bridging a
        convex bump between them is not seen; the cut, `machine_sim.evaluate.cut`, sees it).
        At a CL pose of `tip_from_contact` it is 0."""
        tip = np.asarray(tip_mm, dtype=float)
        a = np.asarray(axis, dtype=float)
        big_r, r = self.radius_mm, self.corner_radius_mm
        centre = tip + r * a
        d, uv = surface.signed_distance_and_uv(centre, clamp, start_uv)
        if big_r == r:
            return d - r, uv
        best, best_uv = surface.signed_distance_and_uv(tip, clamp, uv)
        e1, e2 = _perpendiculars(a)
        k = _CIRCLE_SAMPLES
        spacing = 2.0 * np.pi / k
        theta_k = np.arange(k) * spacing  # (K,)

        def circle(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Points of the corner circle at ``theta`` and its radial unit vectors there."""
            t = theta[..., None]
            radial = np.cos(t) * e1 + np.sin(t) * e2
            return centre + (big_r - r) * radial, radial

        rim, _ = circle(np.moveaxis(np.broadcast_to(theta_k, (*d.shape, k)), -1, 0))  # (K, ..., 3)
        h_k, uv_k = surface.signed_distance_and_uv(rim, clamp, np.broadcast_to(uv, (k, *uv.shape)))
        low = np.argmin(h_k, axis=0)  # (...)
        theta = theta_k[low]
        uv = np.take_along_axis(uv_k, low[None, ..., None], axis=0)[0]
        lo, hi = theta - spacing, theta + spacing
        theta_old = slope_old = None
        for _ in range(_CLEARANCE_STEPS):
            point, radial = circle(theta)
            h, uv = surface.signed_distance_and_uv(point, clamp, uv)
            closer = h - r < best
            best = np.where(closer, h - r, best)
            best_uv = np.where(closer[..., None], uv, best_uv)
            n = surface.normal(uv[..., 0], uv[..., 1])
            tangent = np.cross(a, radial)
            slope = (big_r - r) * np.sum(n * tangent, axis=-1)  # h'(θ): ∇h = n
            if theta_old is None or slope_old is None:  # h''(θ) of a plane to start the secant
                curve = -(big_r - r) * np.sum(n * radial, axis=-1)
            else:
                curve = (slope - slope_old) / np.where(theta != theta_old, theta - theta_old, 1.0)
            usable = curve > _FLAT_CURVATURE
            step = np.where(usable, -slope / np.where(usable, curve, 1.0), 0.0)
            new = np.clip(theta + step, lo, hi)
            if float(np.max(np.abs(new - theta), initial=0.0)) * (big_r - r) < _CLEARANCE_ATOL_MM:
                break
            theta_old, slope_old, theta = theta, slope, new
        return best, best_uv

    def kernel_args(self) -> tuple[float, float, float]:
        """``(R, r, flute length)`` in mm: all a compiled kernel needs of any cutter."""
        return self.radius_mm, self.corner_radius_mm, self.flute_length_mm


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
