"""The machined surface's figures from the needles' heights: gouge, excess, scallop, volume.

A needle's height s (`evaluate.cut_kernel`) is the signed deviation of the machined surface
from the design surface along the design normal: + excess (material left), − gouge (cut
into the part). A needle whose height is still the stock's top (``above_mm``) was never
reached by the cutter: it is *uncut* and counts in no figure but `cut_fraction`.

- ``max_gouge_mm``: the deepest cut below the surface, as a positive depth (0 if none);
- ``gouge_area_mm2``: the area of the needles cut deeper than ``gouge_tol_mm``;
- ``max_excess_mm``: the most material left on any cut needle;
- ``scallop_max_mm``, ``scallop_p95_mm``: the largest and the 95th-percentile (by area)
  material height max(s, 0) over the cut needles at least ``edge_margin_mm`` inside the
  patch's edge (a raster's outer rim is the flank of its last pass, not a scallop);
- ``removed_volume_mm3``: Σ (above − s) · area over the needles, the material removed from
  the stock between the design surface offset by the allowance and the machined surface
  (the prism rule: exact on a plane; on a surface of principal curvatures κ it is off by
  the factor (1 + κ s) of the offset surface's area, |κ s| <~ allowance / radius);
- ``cut_fraction``: the area fraction of the needles the cutter reached.

`check_stock_memory` refuses, before any work, a resolution whose needles would not fit the
memory budget, and says the estimate.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from machine_sim.errors import ScenarioError, SurfaceError
from machine_sim.evaluate.cut_kernel import Needles
from machine_sim.geometry.surfaces import BezierPatch

__all__ = [
    "BYTES_PER_NEEDLE",
    "STOCK_MEMORY_LIMIT_MIB",
    "SurfaceDeviation",
    "check_stock_memory",
    "patch_area_mm2",
    "surface_deviation",
]

# What one needle holds at the peak of a run's cut: its base, normal, uv and area (72 B),
# the transients of building them (derivatives, cross products, grids: ~150 B), the spatial
# index (cell ids, order, sort: ~50 B) and three stages' heights, their copies and masks
# (~80 B). Rounded up: an estimate for refusing, not an accounting.
BYTES_PER_NEEDLE = 400
# The needles' memory budget, MiB: a quarter of a 16 GiB workstation, so that a cut never
# pushes a run into swap. At 400 B a needle this is ~10.7 million needles: a 60 x 60 mm
# patch at 0.018 mm.
STOCK_MEMORY_LIMIT_MIB = 4096
# A needle counts as cut when its height is this far under the stock's top (rounding of
# the top itself is exact: an uncut needle keeps the value above_mm bit for bit).
_UNCUT_TOL_MM = 0.0
# Gauss–Legendre nodes per cell and cells per direction of the area quadrature: a bicubic
# patch's |r_u x r_v| is smooth, and 8 x 8 cells of 4-point rules give 1e-12 relative.
_GAUSS_NODES = 4
_AREA_CELLS = 8
_SCALLOP_QUANTILE = 0.95


@dataclass(frozen=True)
class SurfaceDeviation:
    """The figures of one machined surface (module docstring), mm, mm² and mm³."""

    max_gouge_mm: float
    gouge_area_mm2: float
    max_excess_mm: float
    scallop_max_mm: float
    scallop_p95_mm: float
    removed_volume_mm3: float
    cut_fraction: float
    needles_cut: int

    def as_dict(self) -> dict[str, float | int]:
        """The figures as plain JSON values, keyed by the field names."""
        return asdict(self)


def _weighted_quantile(
    values: NDArray[np.float64], weights: NDArray[np.float64], q: float
) -> float:
    """The smallest value v with at least the fraction ``q`` of the weight at or below v."""
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(weights[order])
    if cum[-1] <= 0.0:
        return float(np.quantile(values, q))
    k = int(np.searchsorted(cum, q * cum[-1], side="left"))
    return float(values[order[min(k, len(order) - 1)]])


def edge_distance_mm(needles: Needles) -> NDArray[np.float64]:
    """Each needle's distance to the edge of its grid, in arc length along the grid's
    lines: the smaller of the four distances, along its u line and its v line, from the
    needle to the line's ends (half a cell past the first and last needle)."""
    if needles.grid_shape is None:
        raise SurfaceError("surface_deviation: edge_margin_mm needs needles on a grid")
    nu, nv = needles.grid_shape
    base = needles.base_mm.reshape(nu, nv, 3)
    out = np.full((nu, nv), np.inf)
    for axis, count in ((0, nu), (1, nv)):
        gaps = np.linalg.norm(np.diff(base, axis=axis), axis=-1)
        if count > 1:
            first = np.take(gaps, [0], axis=axis) / 2.0
            last = np.take(gaps, [count - 2], axis=axis) / 2.0
        else:
            first = last = np.zeros((1, nv) if axis == 0 else (nu, 1))
        run = np.concatenate([first, np.cumsum(gaps, axis=axis) + first], axis=axis)
        total = np.take(run, [count - 1], axis=axis) + last
        out = np.minimum(out, np.minimum(run, total - run))
    return out.ravel()


def surface_deviation(
    needles: Needles,
    height_mm: NDArray[np.float64],
    gouge_tol_mm: float = 1e-4,
    edge_margin_mm: float = 0.0,
) -> SurfaceDeviation:
    """The figures of the machined surface left on ``needles`` at heights ``height_mm``
    (N,), + excess, − gouge (module docstring). ``gouge_tol_mm`` is the depth below which a
    needle counts in the gouge area (its depth counts in ``max_gouge_mm`` regardless);
    ``edge_margin_mm`` keeps the rim of that width out of the scallop figures."""
    s = np.asarray(height_mm, dtype=float)
    if s.shape != (len(needles),):
        raise SurfaceError(
            f"surface_deviation: height_mm: expected shape ({len(needles)},), found {s.shape}"
        )
    if not np.all(np.isfinite(s)):
        raise SurfaceError("surface_deviation: height_mm: expected finite heights")
    for name, value in (("gouge_tol_mm", gouge_tol_mm), ("edge_margin_mm", edge_margin_mm)):
        if not (math.isfinite(value) and value >= 0.0):
            raise SurfaceError(f"surface_deviation: {name} = {value!r}: expected >= 0 mm")
    area = needles.area_mm2
    cut = s < needles.above_mm - _UNCUT_TOL_MM
    removed = float(np.sum((needles.above_mm - s) * area))
    total_area = float(area.sum())
    fraction = float(area[cut].sum() / total_area) if total_area > 0.0 else 0.0
    if not cut.any():
        return SurfaceDeviation(0.0, 0.0, 0.0, 0.0, 0.0, removed, fraction, 0)
    sc = s[cut]
    gouge = float(max(-sc.min(), 0.0)) + 0.0  # + 0.0: no "-0.0"
    gouge_area = float(area[cut & (s < -gouge_tol_mm)].sum())
    excess = float(max(sc.max(), 0.0)) + 0.0
    inner = cut
    if edge_margin_mm > 0.0:
        inner = cut & (edge_distance_mm(needles) >= edge_margin_mm)
    if inner.any():
        left = np.maximum(s[inner], 0.0)
        scallop_max = float(left.max())
        scallop_p95 = _weighted_quantile(left, area[inner], _SCALLOP_QUANTILE)
    else:
        scallop_max = scallop_p95 = 0.0
    return SurfaceDeviation(
        gouge, gouge_area, excess, scallop_max, scallop_p95, removed, fraction, int(cut.sum())
    )


def patch_area_mm2(patch: BezierPatch) -> float:
    """The area of ``patch`` over [0, 1]²: ∫∫ |r_u × r_v| du dv by composite Gauss–Legendre
    (`_AREA_CELLS`² cells of `_GAUSS_NODES`² nodes)."""
    x, w = np.polynomial.legendre.leggauss(_GAUSS_NODES)
    edges = np.arange(_AREA_CELLS) / _AREA_CELLS
    t = (edges[:, None] + (x[None, :] + 1.0) / (2.0 * _AREA_CELLS)).ravel()
    wt = np.tile(w / (2.0 * _AREA_CELLS), _AREA_CELLS)
    uu, vv = np.meshgrid(t, t, indexing="ij")
    _, r_u, r_v = patch.derivatives(uu.ravel(), vv.ravel())
    jac = np.linalg.norm(np.cross(r_u, r_v), axis=-1).reshape(uu.shape)
    return float(wt @ jac @ wt)


def check_stock_memory(
    area_mm2: float, resolution_mm: float, key: str = "[stock] resolution_mm"
) -> int:
    """The estimated needle count of a surface of ``area_mm2`` at ``resolution_mm``
    (area / resolution²). Raises `ScenarioError` naming ``key`` and its value, with the
    memory estimate in MiB, when the needles would exceed `STOCK_MEMORY_LIMIT_MIB`, or when
    the resolution is not a length > 0."""
    res = float(resolution_mm)
    if not (math.isfinite(res) and res > 0.0):
        raise ScenarioError(f"{key} = {resolution_mm!r}: expected a length > 0 mm")
    area = float(area_mm2)
    if not (math.isfinite(area) and area >= 0.0):
        raise ScenarioError(f"{key}: the surface's area {area_mm2!r} mm² is not a size")
    needles = math.ceil(area / (res * res))
    mib = needles * BYTES_PER_NEEDLE / 2.0**20
    if mib > STOCK_MEMORY_LIMIT_MIB:
        coarsest = math.sqrt(area * BYTES_PER_NEEDLE / (STOCK_MEMORY_LIMIT_MIB * 2.0**20))
        raise ScenarioError(
            f"{key} = {resolution_mm!r}: {needles:,} needles on {area:.6g} mm² would need "
            f"about {mib:,.0f} MiB ({BYTES_PER_NEEDLE} B a needle): expected at most "
            f"{STOCK_MEMORY_LIMIT_MIB} MiB, a resolution of at least {coarsest:.3g} mm"
        )
    return needles
