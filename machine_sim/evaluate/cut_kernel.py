"""Point-vector (N-buffer) material removal: needles on the design surface, cut back by the
real cutter swept through the tool poses (docs/cut_method.md).

A *needle* stands on a design-surface point ``base`` along the unit design normal ``n`` (out
of the material). Its remaining material height s runs from ``above_mm`` (the stock's top:
the allowance) down to ``-below_mm`` (the deepest gouge still measured); each cutter
instance that the needle line ``base + s n`` meets lowers s to the line's entry into the
cutter solid (the exact ray–cutter intersection of `machine_sim.evaluate._cut_ray`). What is
left is the signed deviation of the machined surface: + excess, − gouge.

The sweep is continuous in the sense of the sub-step rule `sub_step_rule`: between two poses
the cutter is placed often enough that no cutter point moves more than the resolution and
the cusps left between instances stay within a height tolerance (1 µm by default). A
uniform grid of the needles' base points (cells a quarter of the cutter radius + needle
reach) gives each instance only the needles near its axis segment, and a screen lets the
needles an instance cannot reach sleep until the cutter has moved far enough to reach them,
without changing any height (`machine_sim.evaluate._cut_ray`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from machine_sim.errors import SurfaceError
from machine_sim.evaluate._cut_ray import needle_entries, sweep_kernel
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import BezierPatch

__all__ = [
    "HEIGHT_TOL_MM",
    "Needles",
    "Sweep",
    "cut_needles",
    "entry_heights",
    "needles_on_patch",
    "sub_step_rule",
    "sweep_needles",
]

# The default height tolerance of the sweep between cutter instances (sub_step_rule): 1 µm,
# a tenth of a typical finishing tolerance and below the servo errors the cut is to show.
HEIGHT_TOL_MM = 1e-3
# Arc lengths of the patch are estimated on this many parameter lines each way.
_LENGTH_SAMPLES = 33
# The index's cell, as a fraction of the reach of a cutter instance (R + the needle's longest
# half): the instance visits the cells its reach's bounding box overlaps.
_CELL_FRACTION = 0.25
# The index has at most this many cells per needle (a small cutter on a large part would
# otherwise ask for a huge, nearly empty 3-D grid); the cell grows to keep to it.
_CELLS_PER_NEEDLE = 8
# The partitions of a parallel sweep are stripes of this many grid columns (`_owners`).
_STRIPE_CELLS = 1


def _frozen(values: ArrayLike, name: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
    array = np.array(values, dtype=float)
    if array.shape != shape:
        raise SurfaceError(f"needles: {name}: expected shape {shape}, found {array.shape}")
    if not np.all(np.isfinite(array)):
        raise SurfaceError(f"needles: {name}: expected finite numbers, found NaN or inf")
    array.setflags(write=False)
    return array


def _positive(name: str, value: float) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise SurfaceError(f"needles: {name} = {value!r}: expected a length > 0 mm")
    return number


@dataclass(frozen=True, eq=False)
class Needles:
    """Point-vector needles on a design surface, in the workpiece frame (read-only arrays).

    ``base_mm`` (N, 3) surface points, ``normal`` (N, 3) unit design normals out of the
    material, ``area_mm2`` (N,) the surface area each needle stands for, ``above_mm`` the
    stock allowance above the surface, ``below_mm`` the deepest gouge measured. When the
    needles form a parameter grid, ``grid_shape`` is (nu, nv) and needle k sits at
    ``uv[k]``, so ``height.reshape(grid_shape)`` is the map indexed [i_u, j_v]."""

    base_mm: NDArray[np.float64]
    normal: NDArray[np.float64]
    area_mm2: NDArray[np.float64]
    above_mm: float
    below_mm: float
    grid_shape: tuple[int, int] | None = None
    uv: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = np.shape(self.base_mm)[0] if np.ndim(self.base_mm) == 2 else -1
        set_ = object.__setattr__
        set_(self, "base_mm", _frozen(self.base_mm, "base_mm", (max(n, 0), 3)))
        set_(self, "normal", _frozen(self.normal, "normal", (n, 3)))
        set_(self, "area_mm2", _frozen(self.area_mm2, "area_mm2", (n,)))
        size = np.linalg.norm(self.normal, axis=-1)
        if n and np.max(np.abs(size - 1.0)) > 1e-9:
            k = int(np.argmax(np.abs(size - 1.0)))
            raise SurfaceError(f"needles: normal[{k}] has length {size[k]:.12g}: expected 1")
        if np.any(self.area_mm2 < 0.0):
            raise SurfaceError("needles: area_mm2: expected areas >= 0 mm²")
        set_(self, "above_mm", _positive("above_mm", self.above_mm))
        set_(self, "below_mm", _positive("below_mm", self.below_mm))
        if self.grid_shape is not None:
            shape = (int(self.grid_shape[0]), int(self.grid_shape[1]))
            if shape[0] * shape[1] != n:
                raise SurfaceError(f"needles: grid_shape {shape}: expected {n} needles")
            set_(self, "grid_shape", shape)
        if self.uv is not None:
            set_(self, "uv", _frozen(self.uv, "uv", (n, 2)))

    def __len__(self) -> int:
        return int(self.base_mm.shape[0])

    def stock_height(self) -> NDArray[np.float64]:
        """A fresh, writable height array: every needle at the stock's top."""
        return np.full(len(self), self.above_mm)


def needles_on_patch(
    patch: BezierPatch,
    resolution_mm: float,
    above_mm: float,
    below_mm: float,
    uv_box: tuple[float, float, float, float] | None = None,
) -> Needles:
    """Needles at the centres of a (u, v) grid on ``patch`` over ``uv_box`` = (u0, u1, v0, v1)
    (default the whole patch), at most ``resolution_mm`` apart in arc length along the
    longest parameter line each way. Each stands for |r_u × r_v| Δu Δv of area (the midpoint
    rule, exact to O(Δ²)); its normal is the patch's r_u × r_v, unit."""
    res = _positive("resolution_mm", resolution_mm)
    u0, u1, v0, v1 = (0.0, 1.0, 0.0, 1.0) if uv_box is None else map(float, uv_box)
    if not (u1 > u0 and v1 > v0):
        raise SurfaceError(f"uv_box = {uv_box!r}: expected u0 < u1 and v0 < v1")
    t = np.linspace(0.0, 1.0, _LENGTH_SAMPLES)
    uu, vv = np.meshgrid(u0 + (u1 - u0) * t, v0 + (v1 - v0) * t, indexing="ij")
    r = patch.position(uu, vv)
    length_u = np.linalg.norm(np.diff(r, axis=0), axis=-1).sum(axis=0).max()
    length_v = np.linalg.norm(np.diff(r, axis=1), axis=-1).sum(axis=1).max()
    nu, nv = (max(2, math.ceil(length / res)) for length in (length_u, length_v))
    du, dv = (u1 - u0) / nu, (v1 - v0) / nv
    uu, vv = np.meshgrid(
        u0 + du * (np.arange(nu) + 0.5), v0 + dv * (np.arange(nv) + 0.5), indexing="ij"
    )
    base, r_u, r_v = patch.derivatives(uu.ravel(), vv.ravel())
    # `BezierPatch.normal` is this unit cross product, with its check of a collapsed edge,
    # on the same derivatives evaluated a second time: the same bits from the ones at hand
    # (0.55 s of CPU saved at 1.8 M needles).
    normal = patch._unit_normal(r_u, r_v, (uu.ravel(), vv.ravel()))
    area = np.linalg.norm(np.cross(r_u, r_v), axis=-1) * du * dv
    uv = np.stack([uu.ravel(), vv.ravel()], axis=-1)
    return Needles(base, normal, area, above_mm, below_mm, (nu, nv), uv)


def sub_step_rule(
    cutter: Cutter, resolution_mm: float, height_tol_mm: float = HEIGHT_TOL_MM
) -> NDArray[np.float64]:
    """The sub-step rule of the sweep: (resolution, height tolerance, chordal step of the
    corner, chordal step of the cylinder), mm; the kernel's `_parts` applies it.

    Between two poses the cutter is placed often enough that

    1. no cutter point moves more than the resolution from one instance to the next (the
       issue's rule: the swept volume resolved as finely as the needles sample it), and
    2. the cusps that discrete instances leave along the path stay within
       ``height_tol_mm``: about δ² / (8 r) behind a round corner of radius r (the chordal
       error of a circle; a ball's r = R), so steps of sqrt(8 r tol); but behind a flat
       end's sharp bottom edge at a lead angle λ its bottom face rises by up to the axial
       motion |δ·a| = δ sin λ, so there axial steps of tol (and the cylinder's
       sqrt(8 R tol)).

    For a ball or a bull cutter at resolutions under sqrt(8 r tol) (0.155 mm for r = 3 mm
    and 1 µm) rule 1 decides; for a flat end at a lead angle, rule 2. The tolerance is a
    height, fixed in mm: on a path sampled more densely than the resolution (a servo
    run's samples) neither rule adds instances, so the cost is quadratic in
    1/resolution for a fixed surface (docs/cut_method.md)."""
    res = _positive("resolution_mm", resolution_mm)
    tol = _positive("height_tol_mm", height_tol_mm)
    chord_r = math.sqrt(8.0 * cutter.corner_radius_mm * tol)
    chord_big = math.sqrt(8.0 * cutter.radius_mm * tol)
    return np.array([res, tol, chord_r, chord_big])


class Sweep(NamedTuple):
    """What `sweep_needles` did: the heights, the cutter instances placed, the needle–cutter
    ray tests made and the needles screened before them (`_cut_ray._misses`; the quick
    distance rejections to the axis are not counted)."""

    height_mm: NDArray[np.float64]
    instances: int
    ray_tests: int
    screened: int = 0


def _index(
    base: NDArray[np.float64], cell: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """A uniform grid of the base points: (origin x, y, z, cell), dims, CSR start, order
    (`_columns` adds each column's occupied cells)."""
    low = base.min(axis=0) if len(base) else np.zeros(3)
    extent = (base.max(axis=0) - low) if len(base) else np.zeros(3)
    while np.prod(np.floor(extent / cell) + 1) > max(1000, _CELLS_PER_NEEDLE * len(base)):
        cell *= 1.5
    dims = (np.floor(extent / cell) + 1).astype(np.int64)
    ijk = np.minimum(np.floor((base - low) / cell).astype(np.int64), dims - 1)
    ids = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    order = np.argsort(ids, kind="stable").astype(np.int64)
    start = np.searchsorted(ids[order], np.arange(int(np.prod(dims)) + 1)).astype(np.int64)
    return np.array([*low, cell]), dims, start, order


def _columns(dims: NDArray[np.int64], start: NDArray[np.int64]) -> NDArray[np.int64]:
    """For each (ix, iy) column of the grid, the first and the last iz of a cell holding
    needles ((nz, -1) for an empty column): the cells a sweep looks up."""
    full = (np.diff(start) > 0).reshape(int(dims[0] * dims[1]), int(dims[2]))
    first = np.where(full.any(axis=1), np.argmax(full, axis=1), dims[2])
    last = np.where(full.any(axis=1), dims[2] - 1 - np.argmax(full[:, ::-1], axis=1), -1)
    return np.ascontiguousarray(np.stack([first, last], axis=1), dtype=np.int64)


def _owners(dims: NDArray[np.int64], parts: int) -> NDArray[np.int64]:
    """The partition of each (ix, iy) column of the grid: stripes `_STRIPE_CELLS` wide across
    the longer of x and y, dealt out to the ``parts`` partitions in turn, so that each
    partition holds about its share of any part of the surface a path covers."""
    ix, iy = np.meshgrid(np.arange(dims[0]), np.arange(dims[1]), indexing="ij")
    across = ix if dims[0] >= dims[1] else iy
    return np.ascontiguousarray(((across // _STRIPE_CELLS) % parts).ravel(), dtype=np.int64)


def _poses(tip_mm: ArrayLike, axis: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    tip = np.ascontiguousarray(tip_mm, dtype=float)
    a = np.ascontiguousarray(axis, dtype=float)
    if tip.ndim != 2 or tip.shape[1] != 3 or a.shape != tip.shape:
        raise SurfaceError(
            f"cut: expected tip_mm and axis of shape (M, 3), found {tip.shape}, {a.shape}"
        )
    bad = ~(np.all(np.isfinite(tip), axis=1) & np.all(np.isfinite(a), axis=1))
    if bad.any():
        raise SurfaceError(f"cut: pose {int(np.argmax(bad))}: expected a finite tip and axis")
    size = np.linalg.norm(a, axis=1)
    if np.any(np.abs(size - 1.0) > 1e-6):
        k = int(np.argmax(np.abs(size - 1.0)))
        raise SurfaceError(f"cut: pose {k}: axis of length {size[k]:.9g}: expected a unit vector")
    return tip, a / size[:, None]


def sweep_needles(
    needles: Needles,
    tip_mm: ArrayLike,
    axis: ArrayLike,
    cutter: Cutter,
    resolution_mm: float,
    height_tol_mm: float = HEIGHT_TOL_MM,
    height_mm: NDArray[np.float64] | None = None,
    *,
    screen: bool = True,
    threads: int | None = None,
) -> Sweep:
    """Sweep ``cutter`` through the M consecutive poses (``tip_mm``, unit ``axis``: (M, 3),
    workpiece frame) and cut the needles, sub-stepped by `sub_step_rule`;
    ``height_mm`` continues from an earlier window's heights (it is not changed).
    ``screen = False`` ray-tests every needle near each instance instead of screening
    them first: the same heights, bit for bit, slower (the benchmark's baseline).

    The needles are swept in ``threads`` partitions at once (default numba's thread count,
    `numba.get_num_threads`: NUMBA_NUM_THREADS or `numba.set_num_threads`), stripes of the
    index's columns dealt out in turn (`_owners`); the heights and the counts do not depend
    on it (`_cut_ray.sweep_kernel`)."""
    tip, a = _poses(tip_mm, axis)
    rule = sub_step_rule(cutter, resolution_mm, height_tol_mm)
    height = needles.stock_height() if height_mm is None else np.array(height_mm, dtype=float)
    if height.shape != (len(needles),):
        raise SurfaceError(
            f"cut: height_mm: expected shape ({len(needles)},), found {height.shape}"
        )
    if len(tip) == 0 or len(needles) == 0:
        return Sweep(height, 0, 0)
    sizes = np.array(cutter.kernel_args(), dtype=float)
    reach = max(needles.above_mm, needles.below_mm)
    grid, dims, start, order = _index(needles.base_mm, _CELL_FRACTION * (sizes[0] + reach))
    # the kernel walks each cell's needles in memory order: sorted copies, scattered back
    sorted_height = height[order]
    parts = numba.get_num_threads() if threads is None else int(threads)
    if parts < 1:
        raise SurfaceError(f"cut: threads = {threads!r}: expected a whole number >= 1")
    counts = sweep_kernel(
        tip, a, sizes, rule, needles.base_mm[order], needles.normal[order], sorted_height,
        -needles.below_mm, reach, grid, dims, start, _columns(dims, start), screen,
        _owners(dims, parts), parts,
    )  # fmt: skip
    height[order] = sorted_height
    return Sweep(height, int(counts[0]), int(counts[1]), int(counts[2]))


def cut_needles(
    needles: Needles,
    tip_mm: ArrayLike,
    axis: ArrayLike,
    cutter: Cutter,
    resolution_mm: float,
    height_tol_mm: float = HEIGHT_TOL_MM,
) -> NDArray[np.float64]:
    """The remaining material height (N,) along each needle, in [-below_mm, above_mm]
    (+ excess, − gouge, relative to the design surface) after sweeping ``cutter`` through
    the poses; see `sweep_needles`."""
    return sweep_needles(needles, tip_mm, axis, cutter, resolution_mm, height_tol_mm).height_mm


def entry_heights(
    needles: Needles, tip_mm: ArrayLike, axis: ArrayLike, cutter: Cutter
) -> NDArray[np.float64]:
    """Each needle's entry s into ONE cutter instance, tested against every needle with no
    index and no sub-steps; +inf where the needle segment [-below, above) misses it."""
    tip, a = _poses(np.reshape(tip_mm, (1, 3)), np.reshape(axis, (1, 3)))
    out = np.empty(len(needles))
    hi = needles.stock_height()
    sizes = np.array(cutter.kernel_args(), dtype=float)
    needle_entries(needles.base_mm, needles.normal, tip[0], a[0], sizes, -needles.below_mm, hi, out)
    return out
