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

The sweep (`sweep_kernel`) does not ray-test every needle near every cutter instance:
`_clearance` bounds a needle segment's distance to the instance from below (the convexity
of K again), and a needle that far away sleeps until the cutter can have moved that far
(every cutter point moves at most |Δtip| + sqrt(L² + R²) |Δaxis| from one instance to the
next, and the path coordinate sums that bound). A grid cell whose needles have all come out
clear keeps a separating plane (a direction m and the largest m·p over its needle
segments), and an instance whose support in -m (`_support_below`) stays beyond that plane
skips the whole cell: that test is exact at every instance and sees the direction of the
motion, so the cells behind and beside the cutter, which it leaves, stay skipped. The
instances are cut in blocks of `_BLOCK`, each block backwards: a cutter advancing into the
stock cuts each needle under its leading edge deeper at every instance, so the block's last
instance is ray-tested first and the others then find the needle already below them
(screened, not tested). A needle
keeps the lowest of its entries, so neither the order nor the screen changes a height: the
result is bit for bit that of testing every needle at every instance in order
(tests/test_cut_kernel.py).

The shank above the flute length is not part of the solid: it is the same cylinder in shape,
but a contact above L is a holder or shank collision, not a cut, and the spatial index stays
bounded by L (docs/cut_method.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["needle_entries", "sweep_kernel"]

_NEWTON_STEP_MM = 1e-13  # the last Newton step; the error after it is ~step² / curvature
_NEWTON_MAX = 64  # a graze (double root) halves its gap each step: 2⁻⁶⁴ of it is left
_NO_ENTRY = math.inf
# The screen passes a needle this close to the cutter on to the exact entry (rounding).
_SCREEN_MARGIN_MM = 1e-9
# The sweep cuts its instances in blocks of this many, each block backwards (sweep_kernel).
_BLOCK = 16
# A cell's separating plane is set again at most once in this many cell sizes of the path
# coordinate (`_cut_instance`): it scans all the cell's needles.
_PLANE_HOLD = 0.5
_HALF_DIAGONAL = 0.5 * math.sqrt(3.0) * (1.0 + 1e-12)  # of a unit cube, rounded up


@njit(cache=True, nogil=True, inline="always")
def _dot(x0: float, x1: float, x2: float, y0: float, y1: float, y2: float) -> float:
    return x0 * y0 + x1 * y1 + x2 * y2


@njit(cache=True, nogil=True)
def _entry(
    dx: float, dy: float, dz: float, nx: float, ny: float, nz: float, ax: float, ay: float,
    az: float, big_r: float, r: float, top: float, lo: float, hi: float,
) -> float:  # fmt: skip
    """The lowest s in [lo, hi) where the line ``tip + d + s n`` is inside the cutter of
    axis ``a`` and sizes (R, r, L = ``top``); +inf where there is none. (Scalars, not
    array rows: a row view passed to a compiled call costs reference counting.)"""
    h0 = _dot(dx, dy, dz, ax, ay, az)
    nh = _dot(nx, ny, nz, ax, ay, az)
    q0x, q0y, q0z = dx - h0 * ax, dy - h0 * ay, dz - h0 * az
    qnx, qny, qnz = nx - nh * ax, ny - nh * ay, nz - nh * az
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
    if big_r - r <= 0.0:  # a ball: M is the sphere of centre tip + r a
        m = _entry_ball(h0 - r, nh, q0x, q0y, q0z, qnx, qny, qnz, r, lo, hi)
    else:
        m = _entry_m(h0, nh, q0x, q0y, q0z, qnx, qny, qnz, big_r - r, r, lo, min(hi, best))
    return min(best, m)


@njit(cache=True, nogil=True, inline="always")
def _entry_ball(
    w0: float, nh: float, q0x: float, q0y: float, q0z: float, qnx: float, qny: float,
    qnz: float, r: float, lo: float, hi: float,
) -> float:  # fmt: skip
    """The first s in [lo, hi) inside the sphere of radius r about the centre, the line
    being (w0 + s nh) a + q0 + s qn relative to it: |p(s)|² = r² is s² + 2 b s + k = 0 (a
    unit needle), its roots by Vieta's stable pair; +inf where the line misses."""
    b = w0 * nh + _dot(q0x, q0y, q0z, qnx, qny, qnz)
    k = w0 * w0 + _dot(q0x, q0y, q0z, q0x, q0y, q0z) - r * r
    disc = b * b - k
    if disc < 0.0:
        return _NO_ENTRY
    root = -(b + math.copysign(math.sqrt(disc), b))
    if root == 0.0:
        s1 = s2 = 0.0
    else:
        s1, s2 = min(root, k / root), max(root, k / root)
    if s2 < lo or s1 >= hi:
        return _NO_ENTRY
    return max(s1, lo)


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


@njit(cache=True, nogil=True, inline="always")
def _clearance(
    dx: float, dy: float, dz: float, nx: float, ny: float, nz: float, ax: float, ay: float,
    az: float, big_r: float, r: float, top: float, lo: float, hi: float,
) -> float:  # fmt: skip
    """A lower bound on the distance from the needle segment ``tip + d + s n``, s in
    [lo, hi], to the cutter K; <= 0 where the segment may meet K (test it with `_entry`).

    f(s) = dist(p(s), K) is convex in s (K is convex), so below the top point p(hi)
    f(s) >= f(hi) - f'(hi) (hi - s): over the segment f >= f(hi) when f'(hi) <= 0 (the
    distance grows down the needle), else f >= f(hi) - f'(hi) (hi - lo). K is a solid of
    revolution, so f(hi) and its gradient come from the meridian plane (height h, radius
    rho) of p(hi): the distance to the profile region {0 <= h <= L, rho <= R, the corner
    disc of centre (h, rho) = (r, c) and radius r below h = r}. That distance is one
    formula, |(eh, er)| - sub: beside the corner (h < r, rho > c) the offset (h - r,
    rho - c) from the corner's centre less its radius, elsewhere the offset to the rectangle
    [0, L] x [0, R] (each part clamped to 0 inside it); its gradient in (h, rho) is
    (eh, er) / |(eh, er)|, and along n (dh/ds = n·a, drho/ds = q·n / rho) the slope is
    (eh n·a + er q·n / rho) / |(eh, er)|. Written without branches (selects), so that the
    screen does not stall on mispredicted jumps. `_SCREEN_MARGIN_MM` is taken off for
    rounding."""
    px, py, pz = dx + hi * nx, dy + hi * ny, dz + hi * nz
    h = _dot(px, py, pz, ax, ay, az)
    qx, qy, qz = px - h * ax, py - h * ay, pz - h * az
    rho = math.sqrt(_dot(qx, qy, qz, qx, qy, qz))
    c = big_r - r
    nh = _dot(nx, ny, nz, ax, ay, az)
    qn = _dot(qx, qy, qz, nx, ny, nz)
    corner = (h < r) & (rho > c)
    eh = h - r if corner else min(h, 0.0) + max(h - top, 0.0)
    er = rho - c if corner else max(rho - big_r, 0.0)
    e = math.sqrt(eh * eh + er * er)
    dist = e - r if corner else e
    num = eh * nh * rho + er * qn
    slope = max(num, 0.0) / max(e * rho, 1e-300)
    gap = dist - slope * (hi - lo) - _SCREEN_MARGIN_MM
    return gap if dist > 0.0 else 0.0


@njit(cache=True, nogil=True)
def needle_entries(
    base: np.ndarray, normal: np.ndarray, tip: np.ndarray, axis: np.ndarray,
    sizes: np.ndarray, lo: float, hi: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """For every needle k, ``out[k]`` = the entry s into one cutter (``sizes`` = R, r, L) in
    [lo, hi[k]), +inf where none: every needle tested, no index (for tests and checks)."""
    ax, ay, az = axis[0], axis[1], axis[2]
    for k in range(base.shape[0]):
        out[k] = _entry(
            base[k, 0] - tip[0], base[k, 1] - tip[1], base[k, 2] - tip[2], normal[k, 0],
            normal[k, 1], normal[k, 2], ax, ay, az, sizes[0], sizes[1], sizes[2], lo, hi[k],
        )  # fmt: skip


@njit(cache=True, nogil=True, inline="always")
def _segment_gap(
    grid: np.ndarray, ix: int, iy: int, iz: int, tip: np.ndarray, ax: float, ay: float,
    az: float, top: float,
) -> float:  # fmt: skip
    """A lower bound on the distance from the points of cell (ix, iy, iz) to the axis
    segment [tip, tip + L a]: its centre's distance minus the half diagonal."""
    cell = grid[3]
    dx = grid[0] + (ix + 0.5) * cell - tip[0]
    dy = grid[1] + (iy + 0.5) * cell - tip[1]
    dz = grid[2] + (iz + 0.5) * cell - tip[2]
    t = min(max(_dot(dx, dy, dz, ax, ay, az), 0.0), top)
    ex, ey, ez = dx - t * ax, dy - t * ay, dz - t * az
    return math.sqrt(ex * ex + ey * ey + ez * ez) - _HALF_DIAGONAL * cell


@njit(cache=True, nogil=True, inline="always")
def _cut_cell(
    k0: int, k1: int, tip: np.ndarray, a: np.ndarray, sizes: np.ndarray, base: np.ndarray,
    normal: np.ndarray, height: np.ndarray, lo: float, counts: np.ndarray, moved: float,
    wake: np.ndarray, awake: np.ndarray,
) -> tuple[float, float, int]:  # fmt: skip
    """Cut needles k0 to k1 - 1 (one cell) by one instance, screened (`_cut_instance`);
    returns the interval of the path coordinate over which all of them sleep (empty: some
    are awake) and the number of needles ray-tested. Three passes, each nearly free of
    branches: the needles awake are listed in ``awake`` (scratch, at least k1 - k0 long),
    their clearances computed and their sleeps set, and the ones that may meet the cutter
    ray-tested."""
    big_r, r, top = sizes[0], sizes[1], sizes[2]
    ax, ay, az = a[0], a[1], a[2]
    tx, ty, tz = tip[0], tip[1], tip[2]  # locals: the writes to height[] may alias arrays
    sleep_lo, sleep_hi = -math.inf, math.inf
    n = 0
    for k in range(k0, k1):
        w0, w1 = wake[k, 0], wake[k, 1]
        asleep = (w0 < moved) & (moved < w1)
        sleep_lo = max(sleep_lo, w0) if asleep else sleep_lo
        sleep_hi = min(sleep_hi, w1) if asleep else sleep_hi
        awake[n] = k
        n += 0 if asleep else 1
    near = 0
    for j in range(n):
        k = awake[j]
        gap = _clearance(
            base[k, 0] - tx, base[k, 1] - ty, base[k, 2] - tz, normal[k, 0], normal[k, 1],
            normal[k, 2], ax, ay, az, big_r, r, top, lo, height[k],
        )  # fmt: skip
        sure = max(gap, 0.0)
        w0, w1 = moved - sure, moved + sure
        wake[k, 0], wake[k, 1] = w0, w1
        sleep_lo, sleep_hi = max(sleep_lo, w0), min(sleep_hi, w1)
        awake[near] = k
        near += 0 if gap > 0.0 else 1
    for j in range(near):
        k = awake[j]
        hi = height[k]
        s = _entry(
            base[k, 0] - tx, base[k, 1] - ty, base[k, 2] - tz, normal[k, 0], normal[k, 1],
            normal[k, 2], ax, ay, az, big_r, r, top, lo, hi,
        )  # fmt: skip
        height[k] = min(hi, s)
    counts[1] += near
    counts[2] += n
    return sleep_lo, sleep_hi, near


@njit(cache=True, nogil=True, inline="always")
def _support_below(
    mx: float, my: float, mz: float, ax: float, ay: float, az: float, big_r: float, r: float,
    top: float,
) -> float:  # fmt: skip
    """max of -m·(y - tip) over the points y of the cutter (axis a, sizes R, r, L): how far
    the cutter reaches from its tip against the unit direction m (its support function at
    -m). With u = -m, u_a = u·a and u_p = sqrt(1 - u_a²) the weights of height and radius
    in the meridian plane: for u_a >= 0 the top rim (L, R); for u_a < 0 the corner's point
    (r, c) + r (u_a, u_p), whose value u_a r + u_p c + r is at least the flank's
    (u_a r + u_p R) and the bottom's (u_p c). A ball (c = 0) gives its sphere's, a flat end
    (r = 0) its bottom rim's."""
    ua = -_dot(mx, my, mz, ax, ay, az)
    up = math.sqrt(max(1.0 - ua * ua, 0.0))
    return ua * top + up * big_r if ua >= 0.0 else ua * r + up * (big_r - r) + r


@njit(cache=True, nogil=True, inline="always")
def _set_plane(
    k0: int, k1: int, cx: float, cy: float, cz: float, ax: float, ay: float, az: float,
    sizes: np.ndarray, base: np.ndarray, normal: np.ndarray, height: np.ndarray, lo: float,
    plane: np.ndarray, c: int, moved: float,
) -> None:  # fmt: skip
    """A separating plane for cell c's needles (k0 to k1 - 1): the unit direction m from the
    cell's centre (``cx, cy, cz`` from the tip) towards its nearest point of the instance
    (the gradient of the distance in the meridian plane, as `_clearance`), and alpha, the
    largest m·p over the cell's needle segments p = base + s n, s in [lo, height] (at an
    end). ``plane[c]`` = (m, alpha, the path coordinate it was set at)."""
    big_r, r, top = sizes[0], sizes[1], sizes[2]
    h = _dot(cx, cy, cz, ax, ay, az)
    qx, qy, qz = cx - h * ax, cy - h * ay, cz - h * az
    rho = math.sqrt(_dot(qx, qy, qz, qx, qy, qz))
    c_ = big_r - r
    corner = (h < r) & (rho > c_)
    eh = h - r if corner else min(h, 0.0) + max(h - top, 0.0)
    er = rho - c_ if corner else max(rho - big_r, 0.0)
    if eh * eh + er * er <= 0.0:
        return  # the centre is inside the cutter's bounding profile: no direction
    ratio = er / max(rho, 1e-300)
    mx, my, mz = -(eh * ax + ratio * qx), -(eh * ay + ratio * qy), -(eh * az + ratio * qz)
    size = math.sqrt(_dot(mx, my, mz, mx, my, mz))
    mx, my, mz = mx / size, my / size, mz / size
    alpha = -math.inf
    for k in range(k0, k1):
        mb = _dot(base[k, 0], base[k, 1], base[k, 2], mx, my, mz)
        mn = _dot(normal[k, 0], normal[k, 1], normal[k, 2], mx, my, mz)
        alpha = max(alpha, mb + max(height[k] * mn, lo * mn))
    plane[c, 0], plane[c, 1], plane[c, 2], plane[c, 3], plane[c, 4] = mx, my, mz, alpha, moved


@njit(cache=True, nogil=True, inline="always")
def _cut_cell_all(
    k0: int, k1: int, tip: np.ndarray, a: np.ndarray, sizes: np.ndarray, base: np.ndarray,
    normal: np.ndarray, height: np.ndarray, lo: float, radius: float, counts: np.ndarray,
) -> None:  # fmt: skip
    """Cut needles k0 to k1 - 1 (one cell) by one instance, unscreened: every needle whose
    base is within ``radius`` of the axis segment is ray-tested (the baseline)."""
    big_r, r, top = sizes[0], sizes[1], sizes[2]
    ax, ay, az = a[0], a[1], a[2]
    tx, ty, tz = tip[0], tip[1], tip[2]
    tested = 0
    for k in range(k0, k1):
        dx, dy, dz = base[k, 0] - tx, base[k, 1] - ty, base[k, 2] - tz
        t = min(max(_dot(dx, dy, dz, ax, ay, az), 0.0), top)
        ex, ey, ez = dx - t * ax, dy - t * ay, dz - t * az
        if ex * ex + ey * ey + ez * ez > radius * radius:
            continue
        tested += 1
        hi = height[k]
        s = _entry(dx, dy, dz, normal[k, 0], normal[k, 1], normal[k, 2], ax, ay, az, big_r,
                   r, top, lo, hi)  # fmt: skip
        height[k] = min(hi, s)
    counts[1] += tested


@njit(cache=True, nogil=True)
def _cut_instance(
    tip: np.ndarray, a: np.ndarray, sizes: np.ndarray, base: np.ndarray, normal: np.ndarray,
    height: np.ndarray, lo: float, reach: float, grid: np.ndarray, dims: np.ndarray,
    start: np.ndarray, columns: np.ndarray, screen: bool, counts: np.ndarray, moved: float,
    wake: np.ndarray, cell_wake: np.ndarray, owner: np.ndarray, part: int, awake: np.ndarray,
    plane: np.ndarray,
) -> None:  # fmt: skip
    """Cut every needle near one cutter instance in the columns of ``part`` (``owner[ix *
    ny + iy]``, `sweep_kernel`); adds the needles screened (`_clearance`)
    and the ray tests made (`_entry`) to ``counts[2]`` and ``counts[1]``.

    ``grid`` = (origin x, y, z, cell size); the needles are sorted by cell, cell c holding
    needles ``start[c]`` to ``start[c + 1] - 1`` (CSR: each cell's needles are contiguous
    in memory); ``columns[ix * ny + iy]`` is the first and last iz of a non-empty cell in
    that column, so that the cells of a surface's thin shell are all that is looked up. The
    instance lies within R of its axis segment [tip, tip + L a]; a needle can
    meet it only if its base is within R + ``reach`` (the needle's longest half) of it.

    With ``screen``, a needle found at least a distance b from the instance (`_clearance`; a
    cell: its ball against the axis segment's reach) is not looked at again by an instance
    less than b away: ``moved`` is the instance's path coordinate P (`sweep_kernel`: no
    cutter point moves more than |P' - P| between two instances), and the needle sleeps
    while P' is in ``wake[k]`` = (P - b, P + b), a cell while P' is in the intersection of
    its needles' intervals (``cell_wake``). A needle's segment only shortens meanwhile, so
    the bound holds: the heights are those of testing every needle (``screen`` = False).

    A cell also keeps a plane, ``plane[c]`` = (unit m, alpha, the path coordinate it was set
    at; alpha = +inf: none): every point p of its needle segments has m·p <= alpha
    (`_set_plane`, after an instance that ray-tested none of its needles, at most once in
    `_PLANE_HOLD` cells of the path coordinate). Every point y of the instance has
    m·y >= m·tip - `_support_below`, so where that exceeds alpha (by a rounding margin)
    the plane separates the cell from the instance and the cell is skipped. The segments
    only shorten, so alpha stays an upper bound."""
    big_r, r, top = sizes[0], sizes[1], sizes[2]
    ax, ay, az = a[0], a[1], a[2]
    radius = big_r + reach
    cell = grid[3]
    hold = _PLANE_HOLD * cell
    margin = _SCREEN_MARGIN_MM * (1.0 + abs(tip[0]) + abs(tip[1]) + abs(tip[2]))
    lo_c = np.empty(3, np.int64)
    hi_c = np.empty(3, np.int64)
    for j in range(3):
        end = tip[j] + top * a[j]
        low, high = min(tip[j], end) - radius, max(tip[j], end) + radius
        lo_c[j] = max(0, math.floor((low - grid[j]) / cell))
        hi_c[j] = min(dims[j] - 1, math.floor((high - grid[j]) / cell))
    for ix in range(lo_c[0], hi_c[0] + 1):
        for iy in range(lo_c[1], hi_c[1] + 1):
            column = ix * dims[1] + iy
            if owner[column] != part:
                continue
            z0, z1 = max(lo_c[2], columns[column, 0]), min(hi_c[2], columns[column, 1])
            for iz in range(z0, z1 + 1):
                c = column * dims[2] + iz
                if start[c] == start[c + 1] or (
                    screen and cell_wake[c, 0] < moved < cell_wake[c, 1]
                ):
                    continue
                if screen:  # the cell's ball (centre, half diagonal) against the reach
                    gap = _segment_gap(grid, ix, iy, iz, tip, ax, ay, az, top) - radius
                    if gap > 0.0:
                        cell_wake[c, 0], cell_wake[c, 1] = moved - gap, moved + gap
                        continue
                if screen:  # the cell's separating plane (m, alpha) against the instance
                    mx, my, mz = plane[c, 0], plane[c, 1], plane[c, 2]
                    apart = _dot(mx, my, mz, tip[0], tip[1], tip[2]) - plane[c, 3]
                    if apart - _support_below(mx, my, mz, ax, ay, az, big_r, r, top) > margin:
                        continue
                    sleep_lo, sleep_hi, near = _cut_cell(
                        start[c], start[c + 1], tip, a, sizes, base, normal, height, lo,
                        counts, moved, wake, awake,
                    )  # fmt: skip
                    cell_wake[c, 0], cell_wake[c, 1] = sleep_lo, sleep_hi
                    if near == 0 and abs(moved - plane[c, 4]) > hold:
                        _set_plane(
                            start[c], start[c + 1], grid[0] + (ix + 0.5) * cell - tip[0],
                            grid[1] + (iy + 0.5) * cell - tip[1],
                            grid[2] + (iz + 0.5) * cell - tip[2], ax, ay, az, sizes, base,
                            normal, height, lo, plane, c, moved,
                        )  # fmt: skip
                else:
                    _cut_cell_all(
                        start[c], start[c + 1], tip, a, sizes, base, normal, height, lo,
                        radius, counts,
                    )  # fmt: skip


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


@njit(cache=True, nogil=True, inline="always")
def _advance(
    motion: np.ndarray, last: np.ndarray, t: np.ndarray, a: np.ndarray, arm: float
) -> None:  # fmt: skip
    """Add to the running bound ``motion[0]`` how far any cutter point moves from the
    instance ``last`` (tip, axis) to (``t``, ``a``), compensated in ``motion[1]``."""
    step = _moved(last, t, a, arm) - motion[1]
    total = motion[0] + step
    motion[1] = (total - motion[0]) - step
    motion[0] = total


@njit(cache=True, nogil=True, inline="always")
def _moved(last: np.ndarray, t: np.ndarray, a: np.ndarray, arm: float) -> float:
    """How far any cutter point moves from the instance ``last`` (tip, axis) to (t, a)."""
    dt = math.sqrt((t[0] - last[0]) ** 2 + (t[1] - last[1]) ** 2 + (t[2] - last[2]) ** 2)
    da = math.sqrt((a[0] - last[3]) ** 2 + (a[1] - last[4]) ** 2 + (a[2] - last[5]) ** 2)
    return dt + arm * da


@njit(cache=True, nogil=True)
def _sweep_part(
    tip: np.ndarray, axis: np.ndarray, sizes: np.ndarray, rule: np.ndarray, base: np.ndarray,
    normal: np.ndarray, height: np.ndarray, lo: float, reach: float, grid: np.ndarray,
    dims: np.ndarray, start: np.ndarray, columns: np.ndarray, screen: bool,
    owner: np.ndarray, part: int, wake: np.ndarray, cell_wake: np.ndarray, plane: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Sweep the cutter through the poses (``tip``, ``axis``: (M, 3)) into the ``height``
    of the needles in the grid columns of ``part`` (`sweep_kernel`).

    Between poses i and i + 1 `_parts` instances are placed, the tip interpolated linearly
    and the axis normalised; an instance within the height tolerance (``rule[1]``, every
    cutter point moved less than it) of the last one placed is left out, but never the
    path's last (a machine standing still at a stop is one instance, not hundreds). From one
    instance to the next no cutter point moves more than |Δtip| + sqrt(L² + R²) |Δaxis| (the
    cutter is a solid of revolution: the turn taking a to a' moves a point at distance rho
    from the tip by at most rho |a' - a|); the running sum of that bound (compensated, so
    that its rounding stays ~1e-12 mm) is the path coordinate P that ``screen`` lets
    needles sleep against (`_cut_instance`): no cutter point moves more than |P_j - P_i|
    between instances i and j. The instances are cut in blocks of `_BLOCK`, each backwards
    (module docstring). ``screen`` = False ray-tests every candidate, the same heights (the
    benchmark's baseline). Returns (instances, ray tests, screened)."""
    arm = math.sqrt(sizes[2] * sizes[2] + sizes[0] * sizes[0])
    block_t = np.empty((_BLOCK, 3))
    block_a = np.empty((_BLOCK, 3))
    last = np.empty(6)  # the previous instance along the path: tip, axis
    counts = np.zeros(3, np.int64)
    awake = np.empty(max(1, np.max(start[1:] - start[:-1])), np.int64)  # _cut_cell's list
    block_p = np.empty(_BLOCK)
    motion = np.zeros(2)  # the running motion bound and its Kahan compensation
    m = tip.shape[0]
    filled = 0
    for i in range(m):
        parts = _parts(tip, axis, i, rule, arm) if i + 1 < m else 1
        for p in range(parts):
            w = p / parts
            for j in range(3):
                block_t[filled, j] = tip[i, j] + (
                    w * (tip[i + 1, j] - tip[i, j]) if w > 0.0 else 0.0
                )
                block_a[filled, j] = axis[i, j] + (
                    w * (axis[i + 1, j] - axis[i, j]) if w > 0.0 else 0.0
                )
            size = math.sqrt(
                block_a[filled, 0] ** 2 + block_a[filled, 1] ** 2 + block_a[filled, 2] ** 2
            )
            for j in range(3):
                block_a[filled, j] /= size
            t, a = block_t[filled], block_a[filled]
            final = i + 1 == m and p + 1 == parts
            if i + p > 0:
                if not final and _moved(last, t, a, arm) < rule[1]:
                    continue  # within the height tolerance of the last instance placed
                _advance(motion, last, t, a, arm)
            for j in range(3):
                last[j], last[3 + j] = t[j], a[j]
            block_p[filled] = motion[0]
            filled += 1
            if filled == _BLOCK or final:
                for b in range(filled - 1, -1, -1):  # the block backwards (docstring)
                    counts[0] += 1
                    _cut_instance(
                        block_t[b], block_a[b], sizes, base, normal, height, lo, reach, grid,
                        dims, start, columns, screen, counts, block_p[b], wake, cell_wake,
                        owner, part, awake, plane,
                    )  # fmt: skip
                filled = 0
    return counts


@njit(cache=True, parallel=True)
def sweep_kernel(
    tip: np.ndarray, axis: np.ndarray, sizes: np.ndarray, rule: np.ndarray, base: np.ndarray,
    normal: np.ndarray, height: np.ndarray, lo: float, reach: float, grid: np.ndarray,
    dims: np.ndarray, start: np.ndarray, columns: np.ndarray, screen: bool,
    owner: np.ndarray, parts: int,
) -> np.ndarray:  # fmt: skip
    """Sweep the cutter through the poses into ``height``, the grid's columns split into
    ``parts`` partitions (``owner[ix * ny + iy]`` in 0 .. parts - 1), each swept by its own
    thread (`_sweep_part`, numba's threads: NUMBA_NUM_THREADS). A needle's height is the
    lowest of its entries, and every piece of the screen's bookkeeping (a needle's sleep,
    a cell's) belongs to one needle or one cell: each partition places the same instances
    in the same order and does to its cells exactly what one sweep of all of them does.
    So the heights, and the ray tests and screens counted, do not depend on ``parts``.
    Returns (instances, ray tests, screened)."""
    wake = np.zeros((base.shape[0], 2))
    cell_wake = np.zeros((start.shape[0] - 1, 2))
    plane = np.zeros((start.shape[0] - 1, 5))  # no plane yet: alpha = +inf, set at -inf
    plane[:, 3] = math.inf
    plane[:, 4] = -math.inf
    counts = np.zeros((parts, 3), np.int64)
    for part in prange(parts):
        done = _sweep_part(
            tip, axis, sizes, rule, base, normal, height, lo, reach, grid, dims, start,
            columns, screen, owner, part, wake, cell_wake, plane,
        )  # fmt: skip
        for j in range(3):
            counts[part, j] = done[j]
    total = np.zeros(3, np.int64)
    total[0] = counts[0, 0]  # every partition places the same instances
    for part in range(parts):
        total[1] += counts[part, 1]
        total[2] += counts[part, 2]
    return total


@njit(cache=True, nogil=True, inline="always")
def _sq(x: np.ndarray, i: int, k: int) -> float:
    return (x[k, 0] - x[i, 0]) ** 2 + (x[k, 1] - x[i, 1]) ** 2 + (x[k, 2] - x[i, 2]) ** 2
