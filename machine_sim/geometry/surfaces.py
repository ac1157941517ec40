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
import math
import types
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from machine_sim.errors import SurfaceError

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


@functools.lru_cache(maxsize=32)
def _binomials(degree: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exponents i and binomials C(n, i) of the degree-n Bernstein basis, read-only."""
    exponents = np.arange(degree + 1, dtype=float)
    binom = np.array([math.comb(degree, k) for k in range(degree + 1)], dtype=float)
    for table in (exponents, binom):
        table.setflags(write=False)
    return exponents, binom


@functools.lru_cache(maxsize=32)
def _difference_matrices(degree: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``D1`` (n, n+1) and ``D2`` (n−1, n+1): the Bernstein bases of degree n−1 and n−2 times
    these give the first and second derivatives of the degree-n basis, from
    d/dt B_i^n = n (B_{i-1}^{n-1} − B_i^{n-1}) applied once and twice."""
    n = degree
    d1 = np.zeros((max(n, 0), n + 1))
    rows = np.arange(n)
    d1[rows, rows], d1[rows, rows + 1] = -n, n
    d2 = np.zeros((max(n - 1, 0), n + 1))
    rows = np.arange(max(n - 1, 0))
    d2[rows, rows], d2[rows, rows + 1], d2[rows, rows + 2] = 1.0, -2.0, 1.0
    d2 *= n * (n - 1)
    for table in (d1, d2):
        table.setflags(write=False)
    return d1, d2


def _bernstein(degree: int, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Bernstein basis B_i^n(t), (N, n+1), for any real t (the polynomials continued)."""
    if degree < 0:
        return np.zeros((t.size, 0))
    exponents, binom = _binomials(degree)
    tc = t[:, None]
    return binom * tc**exponents * (1.0 - tc) ** (degree - exponents)


def _bernstein_jet(degree: int, t: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Bernstein basis of ``degree`` and its derivatives up to ``order`` (1 or 2) at ``t``.

    Parameters
    ----------
    degree : int
    t : (N,) array, any real values.
    order : int

    Returns
    -------
    (order+1, N, degree+1) array: B_i, B_i' (and B_i'').
    """
    d1, d2 = _difference_matrices(degree)
    jet = [_bernstein(degree, t), _bernstein(degree - 1, t) @ d1]
    if order >= 2:
        jet.append(_bernstein(degree - 2, t) @ d2)
    return np.stack(jet)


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
        bu = _bernstein_jet(self.degree_u, u, order)  # (order+1, N, nu+1)
        bv = _bernstein_jet(self.degree_v, v, order)  # (order+1, N, nv+1)
        # rows[a] = Σ_i B_i^(a)(u) P[j, i]  (a matrix product), then H_ab = Σ_j B_j^(b)(v) rows[a]
        nv1, nu1, _ = self.control_points_h.shape
        by_column = self.control_points_h.transpose(1, 0, 2).reshape(nu1, nv1 * 4)
        rows = (bu @ by_column).reshape(order + 1, -1, nv1, 4)

        def h(a: int, b: int) -> NDArray[np.float64]:
            return np.einsum("nj,njk->nk", bv[b], rows[a])

        h00, h10, h01 = h(0, 0), h(1, 0), h(0, 1)
        w = h00[:, 3:]
        w_scale = np.abs(self.control_points_h[..., 3]).max()
        pole = w[:, 0] <= _WEIGHT_RTOL * w_scale
        if poles == "nan":
            w = np.where(pole[:, None], np.nan, w)
        elif pole.any():
            k = int(np.flatnonzero(pole)[0])
            raise SurfaceError(
                f"{self.name}: weight H_W = {w[k, 0]:.3g} <= 0 at (u, v) = ({u[k]:.6g}, "
                f"{v[k]:.6g}): a pole of the rational patch ({int(pole.sum())} such points)"
            )
        r = h00[:, :3] / w
        # quotient rule: w r = X  ⇒  w r_u + w_u r = X_u
        r_u = (h10[:, :3] - h10[:, 3:] * r) / w
        r_v = (h01[:, :3] - h01[:, 3:] * r) / w
        if order == 1:
            return [r, r_u, r_v]
        h20, h11, h02 = h(2, 0), h(1, 1), h(0, 2)
        # differentiate again: w r_uu + 2 w_u r_u + w_uu r = X_uu, etc.
        r_uu = (h20[:, :3] - 2 * h10[:, 3:] * r_u - h20[:, 3:] * r) / w
        r_uv = (h11[:, :3] - h10[:, 3:] * r_v - h01[:, 3:] * r_u - h11[:, 3:] * r) / w
        r_vv = (h02[:, :3] - 2 * h01[:, 3:] * r_v - h02[:, 3:] * r) / w
        return [r, r_u, r_v, r_uu, r_uv, r_vv]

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

    def nearest(self, points_mm: ArrayLike, clamp: bool = False) -> NearestPoints:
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
        flat = points.reshape(-1, 3)
        uv0 = self.start_guesses(flat)
        bound = 1.0 if clamp else np.inf
        uv = self._newton(flat, uv0, lower=0.0 if clamp else -np.inf, upper=bound)
        foot = self._jet(uv[:, 0], uv[:, 1], 1)[0]
        lead = points.shape[:-1]
        return NearestPoints(uv.reshape((*lead, 2)), foot.reshape((*lead, 3)))

    def _newton(
        self,
        points: NDArray[np.float64],
        uv0: NDArray[np.float64],
        lower: float,
        upper: float,
    ) -> NDArray[np.float64]:
        """(Projected) Newton on ½|r − p|² for flat (N, 3) points from (N, 2) starts."""
        uv = uv0.copy()
        todo = np.arange(len(points))
        for _ in range(_MAX_ITER):
            if todo.size == 0:
                return uv
            p, x = points[todo], uv[todo]
            r, r_u, r_v, r_uu, r_uv, r_vv = self._jet(x[:, 0], x[:, 1], 2)
            d = r - p
            f0 = 0.5 * np.einsum("nk,nk->n", d, d)
            jac = np.stack([r_u, r_v], axis=1)  # (n, 2, 3)
            grad = np.einsum("nak,nk->na", jac, d)
            gauss_newton = np.einsum("nak,nbk->nab", jac, jac)
            second = np.stack(
                [np.stack([r_uu, r_uv], axis=1), np.stack([r_uv, r_vv], axis=1)], axis=1
            )
            hess = gauss_newton + np.einsum("nabk,nk->nab", second, d)
            # projected Newton (Bertsekas 1982): a variable on a bound with the gradient pushing
            # outwards is held; its row and column of the Hessian become the identity
            held = ((x <= lower) & (grad > 0)) | ((x >= upper) & (grad < 0))
            free = ~held
            grad_free = np.where(free, grad, 0.0)
            mask = free[:, :, None] & free[:, None, :]
            eye = np.broadcast_to(np.eye(2), hess.shape) * held[:, :, None]
            hess = np.where(mask, hess, 0.0) + eye
            gauss_newton = np.where(mask, gauss_newton, 0.0) + eye
            positive = (hess[:, 0, 0] > 0) & (np.linalg.det(hess) > 0)
            model = np.where(positive[:, None, None], hess, gauss_newton)
            step = -np.linalg.solve(model, grad_free[:, :, None])[:, :, 0]
            length = np.abs(step).max(axis=1)
            step *= np.minimum(1.0, _MAX_STEP / np.maximum(length, 1e-300))[:, None]

            # gradient zero to within its rounding: eps times |r_a| (|d| + |r|)
            grad_noise = (
                _GRAD_ROUNDING
                * np.linalg.norm(jac, axis=2)
                * (np.linalg.norm(d, axis=1) + np.linalg.norm(r, axis=1))[:, None]
            )
            stalled = np.all(np.abs(grad_free) <= grad_noise, axis=1)

            x_new = self._line_search(p, x, step, grad_free, f0, lower=lower, upper=upper)
            moved = np.abs(x_new - x).max(axis=1)
            uv[todo] = x_new
            done = stalled | (moved <= _STEP_TOL)
            todo = todo[~done]
        if todo.size:
            k = int(todo[0])
            raise SurfaceError(
                f"{self.name}: nearest-point search did not converge in {_MAX_ITER} iterations "
                f"for {todo.size} point(s), the first {points[k].tolist()} (index {k}, "
                f"at (u, v) = {uv[k].tolist()})"
            )
        return uv

    def _line_search(
        self,
        p: NDArray[np.float64],
        x: NDArray[np.float64],
        step: NDArray[np.float64],
        grad: NDArray[np.float64],
        f0: NDArray[np.float64],
        *,
        lower: float,
        upper: float,
    ) -> NDArray[np.float64]:
        """Backtracking along the projected arc clip(x + α step), α = 1, ½, ¼, … (Armijo)."""
        x_new = x.copy()
        alpha = 1.0
        pending = np.arange(len(x))
        for _ in range(_MAX_HALVINGS + 1):
            trial = np.clip(x[pending] + alpha * step[pending], lower, upper)
            delta = trial - x[pending]
            d = self._jet(trial[:, 0], trial[:, 1], 1, poles="nan")[0] - p[pending]
            f_trial = 0.5 * np.einsum("nk,nk->n", d, d)  # NaN beyond a pole: never accepted
            slope = np.einsum("na,na->n", grad[pending], delta)
            ok = (f_trial <= f0[pending] + _ARMIJO * slope) | (
                (np.abs(delta).max(axis=1) <= _TINY_STEP) & np.isfinite(f_trial)
            )
            x_new[pending[ok]] = trial[ok]
            pending = pending[~ok]
            if pending.size == 0:
                break
            alpha *= 0.5
        return x_new

    def signed_distance(self, points_mm: ArrayLike, clamp: bool = False) -> NDArray[np.float64]:
        """Distance to the nearest surface point, positive on the side of r_u × r_v.

        Parameters
        ----------
        points_mm : (..., 3) array_like
        clamp : bool
            As in `nearest`.

        Returns
        -------
        (...) array, mm: ±|p − r| with the sign of (p − r)·n, + when that is zero (a point
        beyond a boundary edge, in the tangent plane there, with ``clamp=True``).
        """
        points = self._check_points(points_mm)
        uv, foot = self.nearest(points, clamp=clamp)
        _, r_u, r_v = self._evaluate(uv[..., 0], uv[..., 1], 1)
        n = self._unit_normal(r_u, r_v, (uv[..., 0], uv[..., 1]))
        offset = points - foot
        side = np.where(np.einsum("...k,...k->...", offset, n) >= 0, 1.0, -1.0)
        return side * np.linalg.norm(offset, axis=-1)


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
