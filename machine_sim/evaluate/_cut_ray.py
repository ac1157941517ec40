"""The compiled arithmetic of the point-vector material removal: where a needle enters a
cutter, and the sweep of a cutter through a path of poses (numba).

The cutter solid, for any (R, r, L) with 0 <= r <= R and no branch on the shape. In the
cutter's frame a point has height h = (x - tip)·a along the unit axis a and radial distance
rho from the axis. With c = R - r (the radius of the corner torus's centre circle):

    K = M ∪ C,
    M = {x : dist(x, Disc) <= r},  Disc = {h = r, rho <= c}     (bottom flat, corner torus)
    C = {x : rho <= R, r <= h <= L}                              (the flutes' cylinder)

M is the flat disc of radius c at height r thickened by r (a Minkowski sum with a ball), so
its lower half is the flat bottom (h = 0, rho <= c) with the corner torus (centre circle c,
tube r) round it, and its upper half lies inside C. For a ball c = 0 and M is the sphere;
for a flat end r = 0 and M is the bottom disc, inside C. The profile radius of K,
c + sqrt(r² - (r - h)²) below h = r and R above, is concave in h, so K is convex: a needle
line p(s) = base + s n meets it in one interval, and the union's entry is the smaller of the
two parts' entries.

The entry into C is a quadratic (|q0 + s qn|² = R² for the radial part) cut by two half
lines (h >= r, h <= L). The entry into M is the root of g(s) = dist(p(s), Disc) - r, which
is convex in s (the distance to a convex set, composed with an affine map) and smooth where
dist > 0. Newton's method on a convex decreasing function started left of its root never
overshoots (the tangent lies below g) and converges monotonically, quadratically at a simple
root; where g' >= 0 first the line misses M. That is the "robust bracketed root" of the
torus quartic, without forming the quartic (whose coefficients lose half the digits near a
tangent ray). The step tolerance is 1e-13 mm; a graze, where the root is double, converges
linearly and is stopped after 64 steps (2⁻⁶⁴ of the first gap).

The shank above the flute length is not part of the solid: it is the same cylinder in shape,
but a contact above L is a holder or shank collision, not a cut, and the spatial index stays
bounded by L (docs/cut_method.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["needle_entries", "sweep_kernel"]

_NEWTON_STEP_MM = 1e-13  # the last Newton step; the error after it is ~step² / curvature
_NEWTON_MAX = 64  # a graze (double root) halves its gap each step: 2⁻⁶⁴ of it is left
_NO_ENTRY = math.inf


@njit(cache=True, nogil=True, inline="always")
def _dot(x0: float, x1: float, x2: float, y0: float, y1: float, y2: float) -> float:
    return x0 * y0 + x1 * y1 + x2 * y2


@njit(cache=True, nogil=True)
def _entry(
    d: np.ndarray, n: np.ndarray, a: np.ndarray, big_r: float, r: float, top: float,
    lo: float, hi: float,
) -> float:  # fmt: skip
    """The lowest s in [lo, hi) where the line ``tip + d + s n`` is inside the cutter of
    axis ``a`` and sizes (R, r, L = ``top``); +inf where there is none."""
    h0 = _dot(d[0], d[1], d[2], a[0], a[1], a[2])
    nh = _dot(n[0], n[1], n[2], a[0], a[1], a[2])
    q0x, q0y, q0z = d[0] - h0 * a[0], d[1] - h0 * a[1], d[2] - h0 * a[2]
    qnx, qny, qnz = n[0] - nh * a[0], n[1] - nh * a[1], n[2] - nh * a[2]
    # Every point of K has 0 <= h <= L and rho <= R: cut [lo, hi] to that slab and cylinder.
    if nh > 0.0:
        lo, hi = max(lo, -h0 / nh), min(hi, (top - h0) / nh)
    elif nh < 0.0:
        lo, hi = max(lo, (top - h0) / nh), min(hi, -h0 / nh)
    elif h0 < 0.0 or h0 > top:
        return _NO_ENTRY
    qa = _dot(qnx, qny, qnz, qnx, qny, qnz)
    qb = _dot(q0x, q0y, q0z, qnx, qny, qnz)
    qc = _dot(q0x, q0y, q0z, q0x, q0y, q0z) - big_r * big_r
    if qa > 1e-300:
        disc = qb * qb - qa * qc
        if disc < 0.0:
            return _NO_ENTRY
        # the roots of qa s² + 2 qb s + qc, the smaller-magnitude one by Vieta (no cancellation)
        root = -(qb + math.copysign(math.sqrt(disc), qb))
        s1, s2 = (root / qa, qc / root) if root != 0.0 else (0.0, 0.0)
        lo, hi = max(lo, min(s1, s2)), min(hi, max(s1, s2))
    elif qc > 0.0:  # the needle is parallel to the axis, outside the cylinder
        return _NO_ENTRY
    if lo >= hi:
        return _NO_ENTRY
    # C: the first s in [lo, hi] with h(s) >= r.
    best = _NO_ENTRY
    if h0 + lo * nh >= r:
        best = lo
    elif nh > 0.0 and (r - h0) / nh < hi:
        best = (r - h0) / nh
    if r <= 0.0 or best == lo:
        return best  # a flat end's M is its bottom disc, inside C
    return min(
        best, _entry_m(h0, nh, q0x, q0y, q0z, qnx, qny, qnz, big_r - r, r, lo, min(hi, best))
    )


@njit(cache=True, nogil=True)
def _entry_m(
    h0: float, nh: float, q0x: float, q0y: float, q0z: float, qnx: float, qny: float,
    qnz: float, c: float, r: float, lo: float, hi: float,
) -> float:  # fmt: skip
    """The root of g(s) = dist(p(s), Disc) - r in [lo, hi), by Newton from lo (module
    docstring); +inf where there is none."""
    s = lo
    for _ in range(_NEWTON_MAX):
        dh = h0 + s * nh - r
        qx, qy, qz = q0x + s * qnx, q0y + s * qny, q0z + s * qnz
        rho = math.sqrt(qx * qx + qy * qy + qz * qz)
        e = rho - c if rho > c else 0.0
        dist = math.sqrt(dh * dh + e * e)
        g = dist - r
        if g <= 0.0:
            return s  # only at the start: every later iterate stays left of the root
        slope = dh * nh
        if e > 0.0:
            slope += (e / rho) * _dot(qx, qy, qz, qnx, qny, qnz)
        slope /= dist
        if slope >= 0.0:
            return _NO_ENTRY  # past the minimum of g, still outside: the line misses M
        step = -g / slope
        s += step
        if s >= hi:
            return _NO_ENTRY
        if step <= _NEWTON_STEP_MM:
            return s
    return s


@njit(cache=True, nogil=True)
def needle_entries(
    base: np.ndarray, normal: np.ndarray, tip: np.ndarray, axis: np.ndarray,
    sizes: np.ndarray, lo: float, hi: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """For every needle k, ``out[k]`` = the entry s into one cutter (``sizes`` = R, r, L) in
    [lo, hi[k]), +inf where none: every needle tested, no index (for tests and checks)."""
    d = np.empty(3)
    for k in range(base.shape[0]):
        for j in range(3):
            d[j] = base[k, j] - tip[j]
        out[k] = _entry(d, normal[k], axis, sizes[0], sizes[1], sizes[2], lo, hi[k])


@njit(cache=True, nogil=True)
def _cut_instance(
    tip: np.ndarray, a: np.ndarray, sizes: np.ndarray, base: np.ndarray, normal: np.ndarray,
    height: np.ndarray, lo: float, reach: float, grid: np.ndarray, dims: np.ndarray,
    start: np.ndarray, order: np.ndarray, d: np.ndarray,
) -> int:  # fmt: skip
    """Cut every needle near one cutter instance; returns the number of ray tests made.

    ``grid`` = (origin x, y, z, cell size); ``start``/``order`` the needles of each cell
    (CSR). The instance lies within R of its axis segment [tip, tip + L a]; a needle can
    meet it only if its base is within R + ``reach`` (the needle's longest half) of it."""
    big_r, top = sizes[0], sizes[2]
    radius = big_r + reach
    cell = grid[3]
    lo_c = np.empty(3, np.int64)
    hi_c = np.empty(3, np.int64)
    for j in range(3):
        end = tip[j] + top * a[j]
        low, high = min(tip[j], end) - radius, max(tip[j], end) + radius
        lo_c[j] = max(0, math.floor((low - grid[j]) / cell))
        hi_c[j] = min(dims[j] - 1, math.floor((high - grid[j]) / cell))
    tests = 0
    for ix in range(lo_c[0], hi_c[0] + 1):
        for iy in range(lo_c[1], hi_c[1] + 1):
            for iz in range(lo_c[2], hi_c[2] + 1):
                c = (ix * dims[1] + iy) * dims[2] + iz
                for m in range(start[c], start[c + 1]):
                    k = order[m]
                    for j in range(3):
                        d[j] = base[k, j] - tip[j]
                    # quick reject: the base's distance to the axis segment
                    t = min(max(_dot(d[0], d[1], d[2], a[0], a[1], a[2]), 0.0), top)
                    ex, ey, ez = d[0] - t * a[0], d[1] - t * a[1], d[2] - t * a[2]
                    if ex * ex + ey * ey + ez * ez > radius * radius:
                        continue
                    tests += 1
                    s = _entry(d, normal[k], a, big_r, sizes[1], top, lo, height[k])
                    height[k] = min(height[k], s)
    return tests


@njit(cache=True, nogil=True)
def _parts(tip: np.ndarray, axis: np.ndarray, i: int, rule: np.ndarray, arm: float) -> int:
    """How many cutter instances between poses i and i + 1 (``rule`` = resolution, height
    tolerance, chordal steps of the corner and of the cylinder; cut_kernel.sub_step_rule).

    Enough that (1) no cutter point moves more than the resolution from one instance to
    the next: a point at distance rho <= ``arm`` from the tip moves by at most
    |Δtip| + rho |Δaxis| (|Δaxis| the chord of the axis's turn); and (2) the cusps the
    discrete instances leave along the path stay within the height tolerance: δ² / (8 r)
    behind a round corner of radius r, and behind a flat end's sharp edge the axial motion
    |Δtip·a| and the cylinder's δ² / (8 R)."""
    res, tol, chord_r, chord_big = rule[0], rule[1], rule[2], rule[3]
    dx, dy, dz = tip[i + 1, 0] - tip[i, 0], tip[i + 1, 1] - tip[i, 1], tip[i + 1, 2] - tip[i, 2]
    moved = math.sqrt(dx * dx + dy * dy + dz * dz)
    need = (moved + arm * math.sqrt(_sq(axis, i, i + 1))) / res
    if chord_r > 0.0:
        need = max(need, moved / chord_r)
    else:
        axial = abs(_dot(dx, dy, dz, axis[i, 0], axis[i, 1], axis[i, 2]))
        need = max(need, moved / chord_big, axial / tol)
    return max(1, math.ceil(need))


@njit(cache=True, nogil=True)
def sweep_kernel(
    tip: np.ndarray, axis: np.ndarray, sizes: np.ndarray, rule: np.ndarray, base: np.ndarray,
    normal: np.ndarray, height: np.ndarray, lo: float, reach: float, grid: np.ndarray,
    dims: np.ndarray, start: np.ndarray, order: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Sweep the cutter through the poses (``tip``, ``axis``: (M, 3)) into ``height``.

    Between poses i and i + 1 `_parts` instances are placed, the tip interpolated linearly
    and the axis normalised (every point of the cutter is within sqrt(L² + R²) of the
    tip). Returns (instances, ray tests)."""
    arm = math.sqrt(sizes[2] * sizes[2] + sizes[0] * sizes[0])
    t = np.empty(3)
    a = np.empty(3)
    d = np.empty(3)
    counts = np.zeros(2, np.int64)
    m = tip.shape[0]
    for i in range(m):
        parts = _parts(tip, axis, i, rule, arm) if i + 1 < m else 1
        for p in range(parts):
            w = p / parts
            for j in range(3):
                t[j] = tip[i, j] + (w * (tip[i + 1, j] - tip[i, j]) if w > 0.0 else 0.0)
                a[j] = axis[i, j] + (w * (axis[i + 1, j] - axis[i, j]) if w > 0.0 else 0.0)
            size = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
            for j in range(3):
                a[j] /= size
            counts[0] += 1
            counts[1] += _cut_instance(
                t, a, sizes, base, normal, height, lo, reach, grid, dims, start, order, d
            )
    return counts


@njit(cache=True, nogil=True, inline="always")
def _sq(x: np.ndarray, i: int, k: int) -> float:
    return (x[k, 0] - x[i, 0]) ** 2 + (x[k, 1] - x[i, 1]) ** 2 + (x[k, 2] - x[i, 2]) ** 2
