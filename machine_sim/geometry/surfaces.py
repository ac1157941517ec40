"""Rational Bézier patches in homogeneous control points (Cripps & Mullineux 2016, §6).

A patch of degree (nu, nv) has control points ``P[j, i] = (X, Y, Z, W)``, ``0 <= i <= nu``,
``0 <= j <= nv``. As in the paper's Tables 3 and 5, a row of the table runs along u and
successive rows step in v, so ``P[j, i]`` multiplies ``B_i(u) B_j(v)``:

    H(u, v) = Σ_j Σ_i B_i^nu(u) B_j^nv(v) P[j, i]          (homogeneous point, 4-vector)
    r(u, v) = (H_X, H_Y, H_Z) / H_W                        (cartesian point, mm)

A control point with W ≠ 0 stands for the cartesian point (X/W, Y/W, Z/W) with weight W; one
with W = 0 is a point at infinity, contributing the direction (X, Y, Z) with weight 0 (the
middle column of Table 3, which makes the v = 0 row an exact semicircle).

Derivatives come from the quotient rule on H (exact, no differencing). The nearest-point search
is a vectorised Newton iteration on ½|r − p|² started from the best point of a coarse parameter
grid. By default it runs on the patch's polynomials continued beyond [0, 1]², which is what the
paper's error tables need (tool points near a boundary have their foot just outside the patch);
``clamp=True`` restricts it to the trimmed patch with a projected Newton method.
"""

from __future__ import annotations

import functools
import types
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from machine_sim.errors import SurfaceError
from machine_sim.geometry.patch_kernel import (
    CONVERGED,
    POLE,
    nearest_newton,
    patch_jet,
)

__all__ = [
    "NORMAL_SIN_MIN",
    "PAPER_SURFACES",
    "BezierPatch",
    "NearestPoints",
    "paper_surface",
]

# The normal r_u × r_v is degenerate when sin(angle(r_u, r_v)) falls below this. Rounding in the
# cross product is about eps·|r_u||r_v|, so the unit normal's direction carries an error of about
# eps / sin(angle); at 1e-8 that is ~1e-8 rad, the most we accept. Zero r_u or r_v also fails.
NORMAL_SIN_MIN = 1e-8

# H_W at or below this (relative to the largest |W|) is a pole of the rational patch: the point
# is at infinity or the patch is continued so far beyond [0, 1]² that its weight changed sign.
_WEIGHT_RTOL = 1e-12

# The Newton search stops once a parameter step is this small: the iteration is then quadratic,
# so the remaining error is ~step², far below the 1e-13 target.
_STEP_TOL = 1e-13
# ... or once the gradient of ½|r − p|² is zero to within its own rounding (eps times the terms
# that form it), where further steps are noise (e.g. a point near a centre of curvature).
_GRAD_ROUNDING = 64 * np.finfo(float).eps
# Steps longer than this (in parameter) are cut back: the grid start lies within one grid cell of
# the answer, so a longer step means Newton's model is poor there. It also bounds line searches.
_MAX_STEP = 0.5
# A full step this short is inside Newton's quadratic region; the decrease in f it brings is
# below f's rounding, so the line search accepts it without testing.
_TINY_STEP = 1e-8
_ARMIJO = 1e-4  # sufficient-decrease constant of the backtracking line search (Nocedal–Wright)
_MAX_HALVINGS = 30  # 0.5 · 2⁻³⁰ < _TINY_STEP, so every line search ends
_MAX_ITER = 100
_LOOPS = (_MAX_HALVINGS, _MAX_ITER)
# The coarse start grid has this many parameter values per direction (spacing 1/24): finer than
# any bulge of the paper's patches, so the best grid point is in the basin of the nearest foot.
_GRID_SIZE = 25


def _check_finite_array(name: str, values: ArrayLike) -> NDArray[np.float64]:
    """Return ``values`` as a float array; raise `SurfaceError` if any entry is NaN or inf."""
    array = np.asarray(values, dtype=float)
    bad = ~np.isfinite(array)
    if bad.any():
        first = tuple(int(k) for k in np.argwhere(bad)[0])
        raise SurfaceError(
            f"{name}: expected finite numbers, found {array[first]} at index {first} "
            f"({int(bad.sum())} non-finite of {array.size})"
        )
    return array


def _check_control_points(values: ArrayLike, coords: int, kind: str) -> NDArray[np.float64]:
    """Check a control-point array of shape (nv+1, nu+1, coords): one helper for every message."""
    expected = f"{kind} control points of shape (nv+1, nu+1, {coords}) with nu, nv >= 1"
    array = np.asarray(values, dtype=float)
    if array.ndim != 3 or array.shape[2] != coords:
        raise SurfaceError(f"expected {expected}, found shape {array.shape}")
    if array.shape[0] < 2 or array.shape[1] < 2:
        raise SurfaceError(
            f"expected {expected}, found shape {array.shape}: "
            f"{array.shape[0]} row(s) and {array.shape[1]} column(s), at least 2 of each needed"
        )
    return _check_finite_array(f"{kind} control points", array)


class NearestPoints(NamedTuple):
    """Result of `BezierPatch.nearest`: parameters (..., 2) as (u, v) and foot points (..., 3)."""

    uv: NDArray[np.float64]
    points_mm: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class BezierPatch:
    """A rational tensor-product Bézier patch, immutable.

    Attributes
    ----------
    control_points_h : (nv+1, nu+1, 4) read-only array
        Homogeneous control points (X, Y, Z, W) in mm; ``[j, i]`` multiplies B_i(u) B_j(v).
    name : str
        A label for messages and tables.
    """

    control_points_h: NDArray[np.float64]
    name: str = "patch"

    def __post_init__(self) -> None:
        points = _check_control_points(self.control_points_h, 4, "homogeneous").copy()
        weights = points[..., 3]
        if not np.any(weights):
            raise SurfaceError(
                f"homogeneous control points: expected at least one weight W != 0, "
                f"found all {weights.size} weights zero"
            )
        points.setflags(write=False)
        object.__setattr__(self, "control_points_h", points)

    # -- constructors and converters -------------------------------------------------------

    @classmethod
    def from_homogeneous(cls, points_h: ArrayLike, name: str = "patch") -> BezierPatch:
        """Patch from homogeneous control points (nv+1, nu+1, 4); W = 0 is a point at infinity."""
        return cls(np.asarray(points_h, dtype=float), name)

    @classmethod
    def from_cartesian(cls, points_mm: ArrayLike, name: str = "patch") -> BezierPatch:
        """Non-rational patch from cartesian control points (nv+1, nu+1, 3), all weights 1."""
        points = _check_control_points(points_mm, 3, "cartesian")
        weights = np.ones((*points.shape[:2], 1))
        return cls(np.concatenate([points, weights], axis=-1), name)

    def to_homogeneous(self) -> NDArray[np.float64]:
        """Writable copy of the homogeneous control points, shape (nv+1, nu+1, 4)."""
        return self.control_points_h.copy()

    @property
    def degree_u(self) -> int:
        """Degree nu along u (a table row)."""
        return self.control_points_h.shape[1] - 1

    @property
    def degree_v(self) -> int:
        """Degree nv along v (down the table)."""
        return self.control_points_h.shape[0] - 1

    # -- evaluation ------------------------------------------------------------------------

    def _jet(
        self, u: NDArray[np.float64], v: NDArray[np.float64], order: int, poles: str = "raise"
    ) -> list[NDArray[np.float64]]:
        """Cartesian point and derivatives at flat (N,) parameters, by the quotient rule.

        Returns [r, r_u, r_v] for ``order`` 1 and [r, r_u, r_v, r_uu, r_uv, r_vv] for 2, each
        (N, 3). Where the weight H_W vanishes (a pole) this raises `SurfaceError`, or with
        ``poles="nan"`` gives NaN there (the line search then rejects the trial point).
        """
        u = np.ascontiguousarray(u, dtype=float)
        v = np.ascontiguousarray(v, dtype=float)
        out = np.empty((3 * order, u.size, 3))
        w = np.empty(u.size)
        patch_jet(self.control_points_h, u, v, order, self._work(), out, w)
        w_scale = np.abs(self.control_points_h[..., 3]).max()
        pole = w <= _WEIGHT_RTOL * w_scale
        if pole.any():
            if poles != "nan":
                k = int(np.flatnonzero(pole)[0])
                raise SurfaceError(
                    f"{self.name}: weight H_W = {w[k]:.3g} <= 0 at (u, v) = ({u[k]:.6g}, "
                    f"{v[k]:.6g}): a pole of the rational patch ({int(pole.sum())} such points)"
                )
            out[:, pole] = np.nan
        return list(out)

    def _work(self) -> NDArray[np.float64]:
        """Scratch for the kernels' Bernstein recurrence: one value per degree."""
        return np.empty(max(self.degree_u, self.degree_v) + 1)

    def _evaluate(self, u: ArrayLike, v: ArrayLike, order: int) -> list[NDArray[np.float64]]:
        u_arr = _check_finite_array("u", u)
        v_arr = _check_finite_array("v", v)
        u_arr, v_arr = np.broadcast_arrays(u_arr, v_arr)
        shape = u_arr.shape
        jet = self._jet(u_arr.ravel(), v_arr.ravel(), order)
        return [x.reshape((*shape, 3)) for x in jet]

    def position(self, u: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """Surface point r(u, v).

        Parameters
        ----------
        u, v : array_like, broadcastable to a common shape (...); any real values.

        Returns
        -------
        (..., 3) array, mm.
        """
        return self._evaluate(u, v, 1)[0]

    def derivatives(
        self, u: ArrayLike, v: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Point and exact first derivatives (r, r_u, r_v), each (..., 3), by the quotient rule."""
        r, r_u, r_v = self._evaluate(u, v, 1)
        return r, r_u, r_v

    def second_derivatives(self, u: ArrayLike, v: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """Exact (r, r_u, r_v, r_uu, r_uv, r_vv), each (..., 3)."""
        return tuple(self._evaluate(u, v, 2))

    def normal(self, u: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """Unit normal r_u × r_v / |r_u × r_v|, shape (..., 3) (the paper's §6 tool axis).

        Raises
        ------
        SurfaceError
            Where sin(angle(r_u, r_v)) <= `NORMAL_SIN_MIN` (a collapsed edge, a cusp), naming
            the first such (u, v).
        """
        _, r_u, r_v = self._evaluate(u, v, 1)
        return self._unit_normal(r_u, r_v, np.broadcast_arrays(np.asarray(u), np.asarray(v)))

    def _unit_normal(
        self,
        r_u: NDArray[np.float64],
        r_v: NDArray[np.float64],
        uv: tuple[NDArray[np.float64], ...] | NDArray[np.float64],
    ) -> NDArray[np.float64]:
        cross = np.cross(r_u, r_v)
        cross_norm = np.linalg.norm(cross, axis=-1)
        bound = NORMAL_SIN_MIN * np.linalg.norm(r_u, axis=-1) * np.linalg.norm(r_v, axis=-1)
        degenerate = cross_norm <= bound
        if degenerate.any():
            k = tuple(np.argwhere(degenerate)[0])
            u_bad, v_bad = (float(np.asarray(c)[k]) for c in uv)
            raise SurfaceError(
                f"{self.name}: normal undefined at (u, v) = ({u_bad:.6g}, {v_bad:.6g}): "
                f"|r_u × r_v| = {cross_norm[k]:.3g} <= {NORMAL_SIN_MIN:g}·|r_u||r_v| = "
                f"{bound[k]:.3g} ({int(degenerate.sum())} such points)"
            )
        return cross / cross_norm[..., None]

    # -- nearest point ---------------------------------------------------------------------

    @functools.cached_property
    def _start_grid(self) -> tuple[NDArray[np.float64], cKDTree]:
        """Parameters (G², 2) of the coarse start grid over [0, 1]² and a k-d tree of its points."""
        t = np.linspace(0.0, 1.0, _GRID_SIZE)
        uu, vv = np.meshgrid(t, t, indexing="xy")
        uv = np.stack([uu.ravel(), vv.ravel()], axis=-1)
        return uv, cKDTree(self._jet(uv[:, 0], uv[:, 1], 1)[0])

    def start_guesses(self, points_mm: ArrayLike) -> NDArray[np.float64]:
        """Parameters (..., 2) of the nearest point of the coarse start grid to each point."""
        points = self._check_points(points_mm)
        grid_uv, tree = self._start_grid
        _, index = tree.query(points.reshape(-1, 3))
        return grid_uv[index].reshape((*points.shape[:-1], 2))

    @staticmethod
    def _check_points(points_mm: ArrayLike) -> NDArray[np.float64]:
        points = _check_finite_array("points_mm", points_mm)
        if points.ndim < 1 or points.shape[-1] != 3:
            raise SurfaceError(f"points_mm: expected shape (..., 3), found shape {points.shape}")
        return points

    def nearest(
        self, points_mm: ArrayLike, clamp: bool = False, start_uv: ArrayLike | None = None
    ) -> NearestPoints:
        """Nearest surface point to each point, by vectorised Newton from a grid start.

        Newton's method on f(u, v) = ½|r(u, v) − p|² with the exact gradient
        g = (r_u·d, r_v·d), d = r − p, and Hessian r_a·r_b + r_ab·d; where that Hessian is not
        positive definite the Gauss–Newton matrix r_a·r_b is used. A backtracking line search
        keeps f decreasing. The start is the nearest point of a 25 × 25 parameter grid on
        [0, 1]², so the result is the global nearest point unless two feet lie within a grid
        cell of each other.

        Parameters
        ----------
        points_mm : (..., 3) array_like
        clamp : bool
            False (default): search the patch's polynomials continued beyond [0, 1]², as the
            paper's §6 error measure needs. True: the trimmed patch, by projected Newton
            (variables at a bound whose gradient points outward are held there).
        start_uv : (..., 2) array_like, optional
            Where Newton starts instead of the grid: the feet of points known to lie near
            these (a simulated tip near its commanded one). The global-nearest argument of the
            grid start then rests on those feet.

        Returns
        -------
        NearestPoints
            ``uv`` (..., 2) and ``points_mm`` (..., 3), the foot points.

        Raises
        ------
        SurfaceError
            NaN input, a pole met by the continued patch, or no convergence in 100 iterations.
        """
        points = self._check_points(points_mm)
        uv, foot, _, _ = self._nearest_jet(points, clamp, start_uv)
        return NearestPoints(uv, foot)

    def _nearest_jet(
        self,
        points: NDArray[np.float64],
        clamp: bool,
        start_uv: ArrayLike | None,
        strict: bool = True,
    ) -> tuple[NDArray[np.float64], ...]:
        """`nearest` of checked points, with the tangents there: (uv, r, r_u, r_v)."""
        flat = points.reshape(-1, 3)
        if start_uv is None:
            uv0 = self.start_guesses(flat)
        else:
            uv0 = np.asarray(start_uv, dtype=float).reshape(-1, 2)
            if uv0.shape != (len(flat), 2) or not np.all(np.isfinite(uv0)):
                raise SurfaceError(
                    f"start_uv: expected finite parameters of shape {(*points.shape[:-1], 2)}, "
                    f"found {np.shape(start_uv)}"
                )
        bound = 1.0 if clamp else np.inf
        uv = self._newton(flat, uv0, lower=0.0 if clamp else -np.inf, upper=bound, strict=strict)
        # Not strict: where the search failed (uv NaN) the jet is the patch centre's, a
        # finite placeholder that the NaN parameters mark.
        safe = np.where(np.isnan(uv), 0.5, uv)
        r, r_u, r_v = self._jet(safe[:, 0], safe[:, 1], 1)
        lead = points.shape[:-1]
        return uv.reshape((*lead, 2)), *(x.reshape((*lead, 3)) for x in (r, r_u, r_v))

    def _newton(
        self,
        points: NDArray[np.float64],
        uv0: NDArray[np.float64],
        lower: float,
        upper: float,
        strict: bool = True,
    ) -> NDArray[np.float64]:
        """(Projected) Newton on ½|r − p|² for flat (N, 3) points from (N, 2) starts, point
        by point in `patch_kernel.nearest_newton`. Not ``strict``: a point that does not
        converge (or meets a pole) gets NaN parameters instead of an error."""
        uv = np.ascontiguousarray(uv0, dtype=float).copy()
        status = np.empty(len(points), dtype=np.int64)
        w_pole = _WEIGHT_RTOL * np.abs(self.control_points_h[..., 3]).max()
        tol = np.array(
            [w_pole, _STEP_TOL, _GRAD_ROUNDING, _MAX_STEP, _TINY_STEP, _ARMIJO, *_LOOPS],
            dtype=float,
        )
        flat = np.ascontiguousarray(points, dtype=float)
        nearest_newton(self.control_points_h, self._work(), flat, uv, lower, upper, tol, status)
        if not strict:
            return np.where((status == CONVERGED)[:, None], uv, np.nan)
        if np.any(status == POLE):
            self._jet(uv[status == POLE, 0], uv[status == POLE, 1], 1)  # raises, naming it
        todo = np.flatnonzero(status != CONVERGED)
        if todo.size:
            k = int(todo[0])
            raise SurfaceError(
                f"{self.name}: nearest-point search did not converge in {_MAX_ITER} iterations "
                f"for {todo.size} point(s), the first {points[k].tolist()} (index {k}, "
                f"at (u, v) = {uv[k].tolist()})"
            )
        return uv

    def signed_distance(
        self, points_mm: ArrayLike, clamp: bool = False, start_uv: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Distance to the nearest surface point, positive on the side of r_u × r_v.

        Parameters
        ----------
        points_mm : (..., 3) array_like
        clamp, start_uv
            As in `nearest`.

        Returns
        -------
        (...) array, mm: ±|p − r| with the sign of (p − r)·n, + when that is zero (a point
        beyond a boundary edge, in the tangent plane there, with ``clamp=True``).
        """
        return self.signed_distance_and_uv(points_mm, clamp, start_uv)[0]

    def signed_distance_and_uv(
        self,
        points_mm: ArrayLike,
        clamp: bool = False,
        start_uv: ArrayLike | None = None,
        *,
        strict: bool = True,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """`signed_distance` and the parameters (..., 2) of the nearest points, which can
        start the search for points near these (``start_uv``). Not ``strict``: points whose
        search does not converge (far beyond the patch, where its extension folds or meets a
        pole) get NaN distance and parameters instead of a `SurfaceError`."""
        points = self._check_points(points_mm)
        uv, foot, r_u, r_v = self._nearest_jet(points, clamp, start_uv, strict)
        failed = np.isnan(uv[..., 0])
        safe = np.where(failed[..., None], 0.5, uv)
        n = self._unit_normal(r_u, r_v, (safe[..., 0], safe[..., 1]))
        offset = points - foot
        side = np.where(np.einsum("...k,...k->...", offset, n) >= 0, 1.0, -1.0)
        d = side * np.linalg.norm(offset, axis=-1)
        return np.where(failed, np.nan, d), uv


# -- the paper's two patches, exactly as printed ---------------------------------------------

# Table 3: homogeneous (X, Y, Z, W); row v = 0 is a semicircle (0,0,0) → (4,0,0) of radius 2 in
# y = 0 (its middle point is the direction (0, 0, 2) at infinity), row v = 1 the line y = 4.
_TABLE_3 = [
    [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 2.0, 0.0], [4.0, 0.0, 0.0, 1.0]],
    [[0.0, 2.0, 0.0, 1.0], [0.0, 0.0, 2.0, 0.0], [4.0, 2.0, 0.0, 1.0]],
    [[0.0, 4.0, 0.0, 1.0], [2.0, 4.0, 0.0, 1.0], [4.0, 4.0, 0.0, 1.0]],
]

# Table 5: cartesian (x, y, z), weights 1.
_TABLE_5 = [
    [[0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [4.0, 0.0, 1.0], [6.0, 0.0, 1.0]],
    [[0.0, 2.0, 1.0], [2.0, 2.0, 1.0], [4.0, 2.0, 2.0], [6.0, 2.0, 2.0]],
    [[0.0, 4.0, 3.0], [2.0, 4.0, 3.0], [4.0, 4.0, 2.0], [6.0, 4.0, 2.0]],
    [[0.0, 6.0, 3.0], [2.0, 6.0, 2.0], [4.0, 6.0, 1.0], [6.0, 6.0, 0.0]],
]

PAPER_SURFACES: types.MappingProxyType[str, BezierPatch] = types.MappingProxyType(
    {
        "biquadratic": BezierPatch.from_homogeneous(_TABLE_3, name="biquadratic"),
        "bicubic": BezierPatch.from_cartesian(_TABLE_5, name="bicubic"),
    }
)
"""The paper's §6.1 (Table 3) and §6.2 (Table 5) patches, by name (read-only mapping)."""


def paper_surface(name: str) -> BezierPatch:
    """One of `PAPER_SURFACES` by name; an unknown name raises `SurfaceError` listing the valid."""
    try:
        return PAPER_SURFACES[name]
    except KeyError:
        valid = ", ".join(repr(k) for k in PAPER_SURFACES)
        raise SurfaceError(f"unknown surface {name!r}: expected one of {valid}") from None
