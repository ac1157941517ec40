"""Blends wider than half a move (`programs.blend_widen`, `programs.blend_sum`): the summed
chart against an independent ramp sum, C² where spans overlap, and on a finishing raster the
commanded path within P + 1 µm and 0.5° of the programmed one, within every joint limit, and
faster than with every blend held to half a move."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from test_path_blend import (
    AXIS_DEG,
    LIMIT_RTOL,
    TIP_SLACK_MM,
    _deviations,
    _fd_ratio,
    _gap,
    _scenario,
    _timed,
)

from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.programs import blend_widen
from machine_sim.programs.blend_sum import chart_sum
from machine_sim.programs.generate import finishing_program
from machine_sim.programs.standard import long_finishing_program


def _ramp(s: np.ndarray, lam: float) -> np.ndarray:
    """R_λ(s) written out: λ Σ_i c_i C(5, i) w^i (1 − w)^(5−i), c = (0, 0, 0, .2, .6, 1)."""
    w = np.clip((s + lam) / (2.0 * lam), 0.0, 1.0)
    c = (0.0, 0.0, 0.0, 0.2, 0.6, 1.0)
    r = lam * sum(ci * comb(5, i) * w**i * (1.0 - w) ** (5 - i) for i, ci in enumerate(c))
    return np.where(s >= lam, s, np.where(s <= -lam, 0.0, r))


def _random_chart(seed: int, n_moves: int, widest: float):
    rng = np.random.default_rng(seed)
    points = np.cumsum(rng.normal(size=(n_moves + 1, 6)), axis=0)
    x = points[1:-1]
    a, b = x - points[:-2], points[2:] - x
    lam = rng.uniform(0.05, widest, size=n_moves - 1)
    lam = np.minimum(lam, np.minimum(np.arange(1, n_moves), n_moves - np.arange(1, n_moves)))
    lam[rng.random(n_moves - 1) < 0.1] = 0.0  # a few corners kept
    for i in np.flatnonzero(lam == 0.0):  # no span crosses a kept corner
        for j in range(len(lam)):
            lam[j] = min(lam[j], abs(j - i))
    return points, x, a, b, lam


@pytest.mark.parametrize(("seed", "widest"), [(1, 0.5), (2, 1.5), (3, 1.5)])
def test_the_summed_chart_is_the_polyline_plus_every_corners_ramp(seed, widest) -> None:
    """x(σ) = x₀ + a₁ σ + Σ_k (b_k − a_k) R_λk(σ − k) on a seeded 6-D polyline of 40 moves,
    spans up to ``widest`` moves (overlapping for 1.5), within 1e-12 of that sum, and the
    rows outside every span exactly those the sum leaves on the polyline."""
    points, x, a, b, lam = _random_chart(seed, 40, widest)
    sigma = np.linspace(0.0, 40.0, 40 * 97 + 1)
    rows, values, _ = chart_sum(sigma, lam, x, a, b)
    k = np.arange(1, 40)
    s = sigma[:, None] - k
    expect = points[0] + sigma[:, None] * (points[1] - points[0])
    for j in range(39):
        ramp = _ramp(s[:, j], lam[j]) if lam[j] > 0 else np.maximum(s[:, j], 0.0)
        expect += (b[j] - a[j]) * ramp[:, None]
    np.testing.assert_allclose(values, expect[rows], rtol=0.0, atol=1e-12)
    inside = np.any(np.abs(s) < lam, axis=1)
    np.testing.assert_array_equal(rows, np.flatnonzero(inside))
    if widest > 0.5:
        assert np.sum(np.sum(np.abs(s) < lam, axis=1) > 1) > 100  # spans do overlap


def test_overlapping_spans_are_c2() -> None:
    """Second differences of the summed chart on a fine grid change by O(h) across every
    span's ends and between overlapping spans: no jump of the second derivative."""
    _, x, a, b, lam = _random_chart(4, 30, 1.5)
    h = 1e-4
    sigma = np.arange(1.0, 29.0, h)
    full = np.empty((len(sigma), 6))
    rows, values, _ = chart_sum(sigma, lam, x, a, b)
    full[rows] = values
    out = np.setdiff1d(np.arange(len(sigma)), rows)  # outside the spans: the polyline
    m = np.floor(sigma[out]).astype(int)
    full[out] = x[m - 1] + (sigma[out] - m)[:, None] * b[m - 1]
    keep = np.flatnonzero(lam == 0.0) + 1  # kept corners: C0 there, skip their neighbourhood
    far = (
        np.all(np.abs(sigma[:, None] - keep) > 3 * h, axis=1)
        if len(keep)
        else np.ones(len(sigma), bool)
    )
    second = np.diff(full, n=2, axis=0) / h**2
    jump = np.abs(np.diff(second, axis=0)).max(axis=1)
    ok = far[2:-1] & far[1:-2] & far[3:]
    assert rows.size > 0.5 * len(sigma)
    # |x'''| h bounds a C² function's change of x'' over a step: |a|, |b| ~ 1, λ ≥ 0.05.
    assert jump[ok].max() < 2e4 * h


def _assert_within_p001(path, tp) -> None:
    """The commanded path of a G64 P0.01 program, measured independently of the blend code
    (`test_path_blend`'s measures): the tip within P + 1 µm of the programmed path and of
    each blended corner, the tool axis within 0.5°, every joint within its limits."""
    tip_dev, axis_dev, sigma = _deviations(path, tp, path.poses.machine)
    assert tip_dev.max() <= 0.01 + TIP_SLACK_MM
    assert axis_dev.max() <= AXIS_DEG
    tip = forward_kinematics(path.poses.machine, tp.q)[0]
    blended = np.flatnonzero(path.corner_reason == "")
    gaps = [_gap(tip[np.abs(sigma - c - 1) < 0.5], path.poses.tip_mm[c + 1]) for c in blended]
    assert max(gaps) <= 0.01 + TIP_SLACK_MM
    assert _fd_ratio(path.poses.machine, tp.q) <= 1.0 + LIMIT_RTOL


@pytest.fixture(scope="module")
def machine():
    return load_machine()


@pytest.mark.parametrize("mode", ["tcp", "axis"])
def test_a_finishing_raster_widens_its_blends_within_the_tolerance(
    mode, machine, tmp_path, monkeypatch
) -> None:
    """finishing_program(300, seed=5), modes tcp and axis (its moves TCP off then: the tip
    follows the axes' straight lines), G64 P0.01: most corners blend over more than
    half a move with overlapping spans; the commanded tip within P + 1 µm of the programmed
    path and of each corner, the tool axis within 0.5°, every joint within its limits; the
    cycle at least 5 % under that with every blend held to half a move (finishing_program(400)
    in mode tcp: 22.28 s against 24.48 s when written)."""
    program = tmp_path / "finishing.ngc"
    program.write_text(finishing_program(300, seed=5), encoding="utf-8")
    path, tp = _timed(_scenario(mode, program), machine)
    lam = path.mode_blends.half_width
    assert np.mean(lam > 0.5) > 0.5
    assert np.sum(lam[:-1] + lam[1:] > 1.0) > 100
    _assert_within_p001(path, tp)
    monkeypatch.setattr(blend_widen, "WIDE_HALF_WIDTH_MAX", 0.5)
    narrow_path, narrow = _timed(_scenario(mode, program), machine)
    assert narrow_path.mode_blends.half_width.max() <= 0.5
    assert tp.cycle_time_s < 0.95 * narrow.cycle_time_s


@pytest.mark.parametrize(("kind", "seed"), [("flat", 1), ("tilted", 2), ("wavy", 1)])
def test_seeded_parts_blend_wide_within_the_tolerance(kind, seed, machine, tmp_path) -> None:
    """Zigzag rasters over seeded random parts (`long_finishing_program`, 0.3 min, G93, TCP,
    P0.01; on the wavy part the tool axis passes near the pole, C turning fast): most spans
    wider than half a move, and the commanded path within P + 1 µm of the programmed one and
    of each corner, the axis within 0.5°, every joint within its limits."""
    program = tmp_path / f"{kind}.ngc"
    program.write_text(long_finishing_program(0.3, seed=seed, kind=kind), encoding="utf-8")
    path, tp = _timed(_scenario("tcp", program), machine)
    assert np.mean(path.mode_blends.half_width > 0.5) > 0.5
    _assert_within_p001(path, tp)
