"""The C² pose spline (`g4.interpolating_spline`, `g4._spline`): it passes through every precision
pose, it is C² across every joint (tip velocity, acceleration and angular velocity), it is one
screw motion where the poses lie on one, and its interpolation error converges at the order of
a cubic on the paper's patches and on seeded random parts."""

from __future__ import annotations

import numpy as np
import pytest

import g4
from machine_sim.evaluate.metrics import interpolation_error
from machine_sim.geometry.random_parts import random_part
from machine_sim.geometry.surfaces import BezierPatch, paper_surface
from machine_sim.geometry.toolpath import build_pieces, grid_lines, precision_poses

PARTS = [
    ("paper", "bicubic"),
    ("paper", "biquadratic"),
    ("random", "flat"),
    ("random", "tilted"),
    ("random", "wavy"),
]


def _surface(kind: str, name: str) -> BezierPatch:
    return paper_surface(name) if kind == "paper" else random_part(12, name)  # type: ignore[arg-type]


def _line_poses(surface: BezierPatch, n: int) -> g4.Element:
    lines = grid_lines(n)
    knots = np.broadcast_to(np.arange(n + 1) / n, (len(lines.along), n + 1))
    return precision_poses(surface, lines, knots)[2]


def _frames(spline, line: int, sigma: np.ndarray) -> np.ndarray:
    return spline.matrices(np.full(sigma.shape, line), sigma)


@pytest.mark.parametrize(("kind", "name"), PARTS)
def test_the_spline_passes_through_every_precision_pose(kind: str, name: str) -> None:
    surface = _surface(kind, name)
    for n in (3, 5, 10):
        poses = _line_poses(surface, n)
        spline = g4.interpolating_spline(poses)
        knots = np.tile(np.arange(n + 1.0), (poses.shape[0], 1))
        lines = np.repeat(np.arange(poses.shape[0]), n + 1).reshape(knots.shape)
        got, want = spline.at(lines, knots).as_matrix(), poses.as_matrix()
        np.testing.assert_allclose(got[..., :3, 3], want[..., :3, 3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got[..., :3, :3], want[..., :3, :3], rtol=0, atol=1e-11)
        assert spline.residual <= 1e-9 and spline.steps < 30


def _one_sided(f, sigma: float, side: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivative of ``f`` at ``sigma`` from one side (side = -1: left), by
    second-order one-sided differences on the samples sigma, sigma ± h, sigma ± 2h, ± 3h."""
    s = sigma + side * h * np.arange(4)
    y = f(s)
    d1 = side * (-11 * y[0] + 18 * y[1] - 9 * y[2] + 2 * y[3]) / (6 * h)
    d2 = (2 * y[0] - 5 * y[1] + 4 * y[2] - y[3]) / h**2
    return d1, d2


@pytest.mark.parametrize(("kind", "name"), PARTS)
def test_the_spline_is_c2_across_every_joint(kind: str, name: str) -> None:
    """At every interior knot of a seeded choice of lines: the tip velocity and acceleration,
    and the angular velocity (from the tool frame's rotation), are the same from the left and
    the right, to what one-sided differences resolve (h = 1e-3 of a segment); the same
    estimates across a linear MI joint differ by the corner itself."""
    surface = _surface(kind, name)
    n = 6
    poses = _line_poses(surface, n)
    spline = g4.interpolating_spline(poses)
    rng = np.random.default_rng(2026)
    h = 1e-3
    for line in rng.choice(poses.shape[0], size=3, replace=False):

        def tip(s, line=line):
            return _frames(spline, int(line), s)[:, :3, 3]

        def rotation(s, line=line):
            return _frames(spline, int(line), s)[:, :3, :3].reshape(len(s), 9)

        for knot in range(1, n):
            scale_v = np.linalg.norm(_one_sided(tip, knot, 1, h)[0])
            (vl, al), (vr, ar) = _one_sided(tip, knot, -1, h), _one_sided(tip, knot, 1, h)
            assert np.linalg.norm(vl - vr) <= 1e-5 * scale_v + 1e-9
            assert np.linalg.norm(al - ar) <= 1e-2 * scale_v + 1e-6
            (wl, _), (wr, _) = _one_sided(rotation, knot, -1, h), _one_sided(rotation, knot, 1, h)
            assert np.linalg.norm(wl - wr) <= 1e-6


def test_linear_mi_is_not_c1_at_its_joints_by_the_same_measure() -> None:
    """The check above has teeth: linear MI on the bicubic patch turns its tool axis at every
    joint, by far more than the spline's left and right estimates differ."""
    pieces = build_pieces(paper_surface("bicubic"), 6, "mi", 2)
    h = 1e-3
    line = 8

    def rotation(s):
        return pieces.evaluate_line(line, s)[1]

    (wl, _), (wr, _) = _one_sided(rotation, 3.0, -1, h), _one_sided(rotation, 3.0, 1, h)
    assert np.linalg.norm(wl - wr) > 1e-3


def test_poses_on_one_screw_give_that_screw_motion() -> None:
    """Poses P_k = P_0 E^k on one screw motion E: the spline is P_0 E^σ everywhere, exactly
    (its control poses are the poses themselves and eq. (1)'s powers add up to σ)."""
    screw = g4.rotation(0.2, [1.0, 2.0, 0.0], [0.3, 0.4, 0.866]) * g4.translation(
        2.3, [2.0, -1.0, 0.5]
    )
    start = g4.from_frame([10.0, 0.0, 5.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    n = 6
    poses = g4.Element(np.stack([(start * screw.power(k)).coeffs for k in range(n + 1)])[None])
    spline = g4.interpolating_spline(poses)
    sigma = np.linspace(0.0, n, 61)
    got = spline.at(np.zeros(sigma.shape, int), sigma).as_matrix()
    want = (start * screw.power(sigma)).as_matrix()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def _error(surface: BezierPatch, method: str, order: int, n: int) -> float:
    stats = interpolation_error(build_pieces(surface, n, method, order), "dense").stats
    return max(abs(stats.max_neg), abs(stats.max_pos))


@pytest.mark.parametrize(("kind", "name"), [PARTS[0], PARTS[1], PARTS[4]])
def test_the_spline_converges_at_a_higher_order_than_linear_mi(kind: str, name: str) -> None:
    """The largest interpolation error between n = 20 and n = 40: linear MI halves it 2^3 times
    (its order 3 on the paper's patches), the spline at least 2^3.3 times (measured 3.71 and
    3.45 on the paper's patches: a cubic's 4 once n is large), and at n = 40 it is the smaller
    of the two."""
    surface = _surface(kind, name)
    mi = [_error(surface, "mi", 2, n) for n in (20, 40)]
    spline = [_error(surface, "spline", 4, n) for n in (20, 40)]
    order_mi = np.log2(mi[0] / mi[1])
    order_spline = np.log2(spline[0] / spline[1])
    assert order_mi == pytest.approx(3.0, abs=0.3)
    assert order_spline >= 3.3
    assert spline[1] < mi[1]


def test_too_few_poses_for_the_not_a_knot_ends_are_refused() -> None:
    poses = _line_poses(paper_surface("bicubic"), 2)
    with pytest.raises(g4.G4Error, match="n >= 3"):
        g4.interpolating_spline(poses)


def test_the_spline_runs_on_the_machine_within_every_limit_on_a_random_part() -> None:
    """The flat random part of scenarios/flat_part.toml (rational, at the pole) by the spline:
    the feed planner keeps the command within every axis limit, the run meets flat_part's
    expectations, and the cycle is shorter than linear MI's (measured 8.9 s against 11.1 s)."""
    from pathlib import Path

    from utils import reports_with

    path = Path(__file__).parents[1] / "scenarios" / "flat_part.toml"
    mi, spline = reports_with(path, "toolpath", "method", "spline")
    assert spline["feed"]["command_limit_ratio_max"] <= 1.0 + 1e-6
    assert spline["expectations"] and all(e["ok"] for e in spline["expectations"])
    assert spline["cycle_time_s"] < mi["cycle_time_s"]
