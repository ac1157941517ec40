"""A finishing raster: passes across a patch at a step-over, poses along each at a spacing, both
in arc length on the surface and independent of each other (issue 22, item 3).

The paper's n-grid is an interpolation test: its lines are isoparametric at equal parameter
steps, so their distance apart on the part, and with it the scallop a cutter leaves, follows the
parametrisation. A finish is planned the other way round, from the distances on the part.

The lines. With ``along = "u"`` the passes run in the direction of u and step across in v (and
the other way round with ``"v"``). Each cross curve u = const is cut at equal arc lengths: pass i
of N + 1 lies at the fraction i / N of that curve's length W(u), measured along it, so both edges
of the patch are passes and neighbouring passes are W(u) / N apart along every cross curve, with
N = ⌈max_u W(u) / stepover⌉. The step-over is therefore exactly ``stepover_mm`` where the part is
widest when that width is a whole number of step-overs, and below it everywhere else: a raster
of constant step-over between two edges of unequal length cannot exist, and the scallop is
bounded from above by the requested one. (A pass is a curve on the part, not an isoparametric
line, unless the part's cross curves all have the same length distribution.)

The poses. Every pass is parametrised by its normalised arc length s ∈ [0, 1], so the grid's
machinery (`machine_sim.geometry.toolpath`: precision poses at s = j / n, the CI, MI, spline,
blend and axis pieces between them, the feed, the rest of the pipeline) runs on a raster
unchanged. The pieces' array shapes need one n for all passes: n = ``poses_per_line`` − 1, or
⌈longest pass / ``pose_spacing_mm``⌉, each pass then spaced its own length / n (at most the
spacing asked for). A zig-zag raster runs every other pass backwards; a one-way raster runs
every pass the same way, with the machine's link move between passes either way.

The tables. A pass is sampled at `_ALONG` parameters, its cross coordinate found on `_CROSS`
samples of each cross curve (chord sums: the relative error of a length is about
(h κ)² / 24 for a chord h and curvature κ, below 1e-5 on the test parts) and interpolated
linearly in s between them; the surface point of any s is the patch's exact point at the
interpolated (u, v), so only the spacing, never the contact, carries the table's error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from machine_sim.errors import ScenarioError
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.geometry.toolpath import LineSet

__all__ = ["MAX_RASTER_POSES", "RasterLines", "raster_lines"]

# Samples of a pass along its direction and of a cross curve: 513 each keeps every length
# within 1e-5 relative on parts of tens of mm and builds a raster in tens of ms.
_ALONG = 513
_CROSS = 513
MAX_RASTER_POSES = 250_000
"""The most precision poses a raster may have (passes × poses a pass): a run far past what a
run can hold in memory (`machine_sim.run_size.PLAN_BYTES_PER_CYCLE`) at any feed the machines
reach."""


@dataclass(frozen=True)
class RasterLines(LineSet):
    """The passes of a raster as a `LineSet`: line parameter s is the normalised arc length
    along the pass (reversed on a zig-zag's backward passes). ``level[l]`` is the pass's
    fraction i / N across the patch.

    ``s_table`` ``(L, M)`` holds increasing arc-length fractions of the forward pass at the
    surface parameters ``uv_table`` ``(L, M, 2)``; ``backward`` ``(L,)`` marks the passes run
    from s = 1 to 0 of their table; ``length_mm`` ``(L,)`` each pass's length, ``width_mm``
    ``(M,)`` the cross curves' lengths W and ``stepover_mm`` (M,) the step-over W / N along
    them."""

    s_table: np.ndarray
    uv_table: np.ndarray
    duv_table: np.ndarray
    backward: np.ndarray
    length_mm: np.ndarray
    width_mm: np.ndarray
    stepover_mm: np.ndarray

    def _table(self, table: np.ndarray, s: np.ndarray) -> np.ndarray:
        out = np.empty((*s.shape, 2))
        for line in range(len(self.along)):
            s_fwd = 1.0 - s[line] if self.backward[line] else s[line]
            for c in range(2):
                out[line, ..., c] = np.interp(s_fwd, self.s_table[line], table[line, :, c])
        return out

    def uv(self, s: np.ndarray) -> np.ndarray:
        """Surface parameters ``(L, ..., 2)`` at arc-length fractions ``s`` ``(L, ...)``."""
        return self._table(self.uv_table, np.asarray(s, dtype=float))

    def motion(self, r_u: np.ndarray, r_v: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The pass's tangent r_u du/ds + r_v dv/ds ``(L, ..., 3)`` (forward on every pass,
        backward ones included)."""
        duv = self._table(self.duv_table, np.asarray(s, dtype=float))
        sign = np.where(self.backward, -1.0, 1.0).reshape(-1, *([1] * (duv.ndim - 1)))
        duv = sign * duv
        return r_u * duv[..., 0:1] + r_v * duv[..., 1:2]


def raster_lines(
    surface: BezierPatch,
    stepover_mm: float,
    *,
    pose_spacing_mm: float | None = None,
    poses_per_line: int | None = None,
    zigzag: bool = True,
    along: Literal["u", "v"] = "u",
) -> RasterLines:
    """The raster's passes on ``surface`` (module docstring): at most ``stepover_mm`` apart,
    with ``poses_per_line`` poses each or poses at most ``pose_spacing_mm`` apart (exactly one
    of the two). Raises `ScenarioError` naming the key whose value is refused."""
    _check_positive("[toolpath] stepover_mm", stepover_mm)
    if (pose_spacing_mm is None) == (poses_per_line is None):
        raise ScenarioError(
            "[toolpath]: expected exactly one of pose_spacing_mm and poses_per_line for a raster"
        )
    if along not in ("u", "v"):
        raise ScenarioError(f"[toolpath] raster_direction = {along!r}: expected 'u' or 'v'")
    if poses_per_line is not None:
        if int(poses_per_line) < 2:
            raise ScenarioError(f"[toolpath] poses_per_line = {poses_per_line!r}: expected >= 2")
        keys = f"stepover_mm = {stepover_mm!r}, poses_per_line = {poses_per_line!r}"
    else:
        assert pose_spacing_mm is not None
        _check_positive("[toolpath] pose_spacing_mm", pose_spacing_mm)
        keys = f"stepover_mm = {stepover_mm!r}, pose_spacing_mm = {pose_spacing_mm!r}"

    def poses_a_pass(longest_mm: float) -> int:
        """n: the pieces a pass, from poses_per_line or the longest pass and the spacing."""
        if poses_per_line is not None:
            return int(poses_per_line) - 1
        assert pose_spacing_mm is not None
        return max(1, math.ceil(longest_mm / pose_spacing_mm - 1e-9))

    a = np.linspace(0.0, 1.0, _ALONG)
    c = np.linspace(0.0, 1.0, _CROSS)
    cross_len = _cumulative_length(_points(surface, along, a[:, None], c[None, :]))  # (A, C)
    width = cross_len[:, -1]
    n_gaps = max(1, math.ceil(float(width.max()) / stepover_mm - 1e-9))
    fractions = np.arange(n_gaps + 1) / n_gaps
    # Before the passes are built: the two edges are passes, so n is at least theirs.
    edges = _cumulative_length(_points(surface, along, a[None, :], np.array([[0.0], [1.0]])))
    _check_count(n_gaps + 1, poses_a_pass(float(edges[:, -1].max())), keys)
    # The cross coordinate of pass i at each along sample: where that cross curve reaches i/N
    # of its length.
    cross = np.empty((n_gaps + 1, _ALONG))
    for m in range(_ALONG):
        cross[:, m] = np.interp(fractions * width[m], cross_len[m], c)
    cross[:, :] = np.clip(cross, 0.0, 1.0)
    cross[0], cross[-1] = 0.0, 1.0  # the edges exactly
    along_grid = np.broadcast_to(a, cross.shape)
    pass_len = _cumulative_length(_points(surface, along, along_grid, cross))  # (L, A)
    length = pass_len[:, -1]
    if np.any(length <= 0.0):
        raise ScenarioError(f"[surface]: a raster pass has zero length ({along} edge degenerate)")
    s_table = pass_len / length[:, None]
    uv = (
        np.stack((along_grid, cross), axis=-1)
        if along == "u"
        else np.stack((cross, along_grid), -1)
    )
    duv = np.stack([np.gradient(uv[line], s_table[line], axis=0) for line in range(len(uv))])
    n = poses_a_pass(float(length.max()))
    _check_count(n_gaps + 1, n, keys)
    backward = (np.arange(n_gaps + 1) % 2 == 1) if zigzag else np.zeros(n_gaps + 1, dtype=bool)
    return RasterLines(
        n=n,
        along=np.full(n_gaps + 1, along),
        level=fractions,
        s_table=s_table,
        uv_table=uv,
        duv_table=duv,
        backward=backward,
        length_mm=length,
        width_mm=width,
        stepover_mm=width / n_gaps,
    )


def _points(surface: BezierPatch, along: str, a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Surface points at along parameter ``a`` and cross parameter ``c`` (broadcast)."""
    a, c = np.broadcast_arrays(a, c)
    return surface.position(a, c) if along == "u" else surface.position(c, a)


def _cumulative_length(points: np.ndarray) -> np.ndarray:
    """Chord-sum arc length from the first point along the last sample axis ``(..., M, 3)``."""
    step = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    return np.concatenate((np.zeros((*step.shape[:-1], 1)), np.cumsum(step, axis=-1)), axis=-1)


def _check_positive(key: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
        raise ScenarioError(f"{key} = {value!r}: expected a finite distance > 0 mm")


def _check_count(lines: int, n: int, keys: str) -> None:
    """Refuse a raster of more than `MAX_RASTER_POSES` poses (``lines`` passes of n + 1)."""
    poses = n + 1
    if lines * poses <= MAX_RASTER_POSES:
        return
    raise ScenarioError(
        f"[toolpath] {keys}: the raster would have {lines:,} passes of {poses:,} poses "
        f"({lines * poses:,}); expected at most {MAX_RASTER_POSES:,}: raise stepover_mm or "
        "pose_spacing_mm"
    )
