"""The finishing raster (`machine_sim.geometry.raster`): step-over and pose spacing in arc
length on the part, each checked here against lengths summed on dense samples of the patch
(not the raster's tables), zig-zag and one-way order, every method's pieces on a raster, and
its refusals naming the key and value."""

from __future__ import annotations

import math

import numpy as np
import pytest

from machine_sim.control.axis_path import build_axis_pieces
from machine_sim.errors import ScenarioError
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.random_parts import random_part
from machine_sim.geometry.raster import MAX_RASTER_POSES, RasterLines, raster_lines
from machine_sim.geometry.surfaces import BezierPatch, paper_surface
from machine_sim.geometry.toolpath import build_pieces
from machine_sim.machine.model import load_machine

DENSE = 20_001  # samples of a curve for the lengths here: chord error ~ (h kappa)^2 / 24
LENGTH_RTOL = 2e-5  # the raster's 513-sample tables against these


def _parts() -> list[BezierPatch]:
    return [paper_surface("bicubic"), paper_surface("biquadratic"), random_part(3, "wavy")]


def _length(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length ``(..., M)`` of ``(..., M, 3)``."""
    step = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    return np.concatenate((np.zeros((*step.shape[:-1], 1)), np.cumsum(step, axis=-1)), axis=-1)


def _cross_curve(part: BezierPatch, along: str, a: float) -> np.ndarray:
    """The cross curve at along-parameter ``a``, ``(DENSE, 3)`` from cross parameter 0 to 1."""
    c = np.linspace(0.0, 1.0, DENSE)
    a_full = np.full(DENSE, a)
    return part.position(a_full, c) if along == "u" else part.position(c, a_full)


@pytest.mark.parametrize("along", ["u", "v"])
@pytest.mark.parametrize("part", _parts(), ids=lambda p: p.name)
def test_passes_are_at_equal_arc_length_fractions_of_every_cross_curve(
    part: BezierPatch, along: str
) -> None:
    """Pass i of N + 1 crosses every cross curve at i / N of its length (the step-over W / N
    <= stepover_mm, N = ceil(max W / stepover_mm)), both edges are passes; at 7 seeded
    along-parameters, measured on that cross curve's dense samples."""
    stepover = 0.4 if part.name != "random wavy part (seed 3)" else 2.0
    raster = raster_lines(part, stepover, pose_spacing_mm=1.0, along=along)  # type: ignore[arg-type]
    n_gaps = len(raster.along) - 1
    a_samples = np.random.default_rng(4).uniform(0.0, 1.0, 7)
    widths = []
    for a in a_samples:
        cum = _length(_cross_curve(part, along, float(a)))
        widths.append(cum[-1])
        # where each pass crosses this curve: the pass's (u, v) at that along parameter
        cross = np.array([np.interp(a, raster.uv_table[i, :, 0 if along == "u" else 1],
                                    raster.uv_table[i, :, 1 if along == "u" else 0])
                          for i in range(n_gaps + 1)])  # fmt: skip
        at = np.interp(cross, np.linspace(0.0, 1.0, DENSE), cum) / cum[-1]
        np.testing.assert_allclose(at, np.arange(n_gaps + 1) / n_gaps, rtol=0, atol=LENGTH_RTOL)
    w_max = float(raster.width_mm.max())
    assert max(widths) <= w_max * (1 + LENGTH_RTOL)
    assert n_gaps == math.ceil(w_max / stepover - 1e-9)
    assert np.all(raster.stepover_mm <= stepover * (1 + 1e-12))
    assert raster.stepover_mm.max() > stepover * (n_gaps - 1) / n_gaps  # not one pass too many


@pytest.mark.parametrize("part", _parts(), ids=lambda p: p.name)
def test_poses_are_at_equal_arc_length_along_each_pass(part: BezierPatch) -> None:
    """The n + 1 poses of each pass sit at j / n of its length, measured on the pass's dense
    samples; n = ceil(longest pass / pose_spacing_mm); with poses_per_line, n = that - 1."""
    spacing = 0.3 if part.name != "random wavy part (seed 3)" else 1.5
    raster = raster_lines(part, 4 * spacing, pose_spacing_mm=spacing, zigzag=False)
    assert raster.n == math.ceil(float(raster.length_mm.max()) / spacing - 1e-9)
    lines = len(raster.along)
    dense = raster.uv(np.broadcast_to(np.linspace(0.0, 1.0, DENSE), (lines, DENSE)))
    cum = _length(part.position(dense[..., 0], dense[..., 1]))
    np.testing.assert_allclose(cum[:, -1], raster.length_mm, rtol=LENGTH_RTOL)
    s = np.arange(raster.n + 1) / raster.n
    # the length from each pass's start to each pose, on DENSE // 10 samples of that stretch
    upto = s[:, None] * np.linspace(0.0, 1.0, DENSE // 10)  # (n + 1, M)
    uv = raster.uv(np.broadcast_to(upto, (lines, *upto.shape)))
    to_pose = _length(part.position(uv[..., 0], uv[..., 1]))[..., -1]  # (L, n + 1)
    np.testing.assert_allclose(to_pose / cum[:, -1:], np.broadcast_to(s, to_pose.shape),
                               rtol=0, atol=LENGTH_RTOL)  # fmt: skip
    assert np.all(raster.length_mm / raster.n <= spacing * (1 + 1e-12))
    fixed = raster_lines(part, 4 * spacing, poses_per_line=7)
    assert fixed.n == 6


def test_zigzag_reverses_every_other_pass_and_oneway_none() -> None:
    """Zig-zag: pass i starts where the one-way pass i ends when i is odd; the motion
    direction is the pass's tangent in the order it is run (finite differences, cos > 1 -
    1e-6) on both."""
    part = paper_surface("bicubic")
    zig = raster_lines(part, 0.5, poses_per_line=30)
    one = raster_lines(part, 0.5, poses_per_line=30, zigzag=False)
    assert list(zig.backward) == [i % 2 == 1 for i in range(len(zig.along))]
    assert not one.backward.any()
    s = np.broadcast_to(np.linspace(0.0, 1.0, 30), (len(zig.along), 30))
    uv_zig, uv_one = zig.uv(s), one.uv(s)
    np.testing.assert_allclose(uv_zig[0::2], uv_one[0::2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(uv_zig[1::2], uv_one[1::2, ::-1], rtol=0, atol=1e-12)
    for raster, uv in ((zig, uv_zig), (one, uv_one)):
        r, r_u, r_v = part.derivatives(uv[..., 0], uv[..., 1])
        x = raster.motion(r_u, r_v, s)
        chord = np.diff(r, axis=1)
        mid = 0.5 * (x[:, 1:] + x[:, :-1])
        cos = (
            np.sum(chord * mid, -1) / np.linalg.norm(chord, axis=-1) / np.linalg.norm(mid, axis=-1)
        )
        assert cos.min() > 1 - 1e-6


@pytest.mark.parametrize(
    "method", [("ci", 2), ("ci", 3), ("mi", 2), ("mi", 3), ("mi", 4), ("spline", 4), ("blend", 2)]
)
def test_every_method_runs_on_a_raster(method: tuple[str, int]) -> None:
    """build_pieces on a raster (tip contact and a bull's CL poses): the pieces' precision
    points are the raster's surface points (the CC points with the cutter) and each piece
    starts and ends at them to 1e-9 mm."""
    part = paper_surface("bicubic")
    raster = raster_lines(part, 0.75, pose_spacing_mm=0.8)
    n = raster.n
    uv = raster.uv(np.broadcast_to(np.arange(n + 1) / n, (len(raster.along), n + 1)))
    on_pass = part.position(uv[..., 0], uv[..., 1])
    bull = Cutter.of("bull", 2.0, 0.4)
    for cutter in (None, bull):
        pieces = build_pieces(part, 1, *method, lines=raster, cutter=cutter, control="solved",
                              lead_rad=np.radians(8.0))  # fmt: skip
        assert pieces.lines is raster and pieces.shape[:2] == (len(raster.along), n)
        assert pieces.contact_points is not None
        np.testing.assert_allclose(pieces.contact_points[:, :, 0], on_pass[:, :-1], atol=1e-12)
        np.testing.assert_allclose(pieces.contact_points[:, -1, -1], on_pass[:, -1], atol=1e-12)
        if method[0] != "blend":  # a blend leaves its corners by its tolerance
            ends, _ = pieces.evaluate(np.array([0.0, 1.0]))
            first, last = pieces.precision_points[:, :, 0], pieces.precision_points[:, :, -1]
            np.testing.assert_allclose(ends[:, :, 0], first, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ends[:, :, 1], last, rtol=0, atol=1e-9)


def test_axis_pieces_on_a_raster() -> None:
    """The axis-space method on a raster: its precision points are the raster's CL points."""
    part = paper_surface("bicubic")
    raster = raster_lines(part, 1.5, poses_per_line=8)
    ball = Cutter.of("ball", 2.0)
    axis = build_axis_pieces(part, 1, load_machine(), lines=raster, cutter=ball)
    ref = build_pieces(part, 1, "mi", 2, lines=raster, cutter=ball)
    assert axis.precision_points.shape == (len(raster.along), raster.n + 1, 3)
    np.testing.assert_allclose(axis.precision_points[:, :-1], ref.precision_points[:, :, 0],
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"stepover_mm": 0.0, "pose_spacing_mm": 1.0}, r"stepover_mm = 0\.0: expected a finite"),
        ({"stepover_mm": math.nan, "pose_spacing_mm": 1.0}, r"stepover_mm = nan: expected"),
        ({"stepover_mm": 1.0}, r"expected exactly one of pose_spacing_mm and poses_per_line"),
        ({"stepover_mm": 1.0, "pose_spacing_mm": 1.0, "poses_per_line": 4}, r"exactly one of"),
        ({"stepover_mm": 1.0, "pose_spacing_mm": -1.0}, r"pose_spacing_mm = -1\.0: expected"),
        ({"stepover_mm": 1.0, "poses_per_line": 1}, r"poses_per_line = 1: expected >= 2"),
        ({"stepover_mm": 1.0, "poses_per_line": 4, "along": "w"}, r"raster_direction = 'w'"),
        (
            {"stepover_mm": 1e-4, "poses_per_line": 4},
            r"stepover_mm = 0\.0001, poses_per_line = 4: the raster would have 65,867 passes",
        ),
        (
            {"stepover_mm": 0.01, "pose_spacing_mm": 1e-3},
            r"stepover_mm = 0\.01, pose_spacing_mm = 0\.001: the raster",
        ),
    ],
)
def test_bad_raster_keys_are_named(kwargs: dict, match: str) -> None:
    part = paper_surface("bicubic")
    stepover = kwargs.pop("stepover_mm")
    with pytest.raises(ScenarioError, match=match):
        raster_lines(part, stepover, **kwargs)


def test_the_pose_bound_is_stated() -> None:
    with pytest.raises(ScenarioError, match=f"expected at most {MAX_RASTER_POSES:,}"):
        raster_lines(paper_surface("bicubic"), 0.01, pose_spacing_mm=0.01)
    assert isinstance(raster_lines(paper_surface("bicubic"), 1.0, poses_per_line=2), RasterLines)
