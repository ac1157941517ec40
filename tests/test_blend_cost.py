"""A blended corner the planner would run slower than its stop keeps the stop
(`programs.blend_cost`): a zigzag raster's row ends (two 90° corners a short step-over apart,
within G64 P0.01) stop and the program runs faster for it; five_axis_demo's chamfer corners
still blend; the model's closed forms are the blend's own derivatives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.bench.program_blending import DEMO, plan_program
from machine_sim.control import feed
from machine_sim.machine.model import load_machine
from machine_sim.programs import blend_cost, mode_blend
from machine_sim.programs.blend_sum import legs
from machine_sim.run import build_path, model_path
from machine_sim.scenario import parse_scenario

LIMIT_RTOL = 1e-6


def test_the_model_takes_the_planners_shares() -> None:
    assert blend_cost.ETA == feed._ETA
    assert blend_cost.GAMMA == feed._GAMMA
    assert blend_cost.LIGHT_FROM_S == feed._LIGHT_FROM_S


def test_the_blends_largest_derivatives_are_the_closed_forms() -> None:
    """x(σ) = x_k + λ (−α a + β b), w = (σ − k + λ) / 2λ: its largest second and third
    derivatives per σ, by finite differences of `legs`, against 0.75 δ / λ and 1.5 δ / λ²."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        lam = float(rng.uniform(0.01, 0.5))
        a, b = rng.normal(size=3), rng.normal(size=3)
        w = np.linspace(0.0, 1.0, 2001)  # the blend's span, not beyond it
        h = 2.0 * lam / (len(w) - 1)  # in σ
        alpha, beta = legs(w)
        x = lam * (-alpha[:, None] * a + beta[:, None] * b)
        second = np.abs(np.diff(x, n=2, axis=0)).max(axis=0) / h**2
        third = np.abs(np.diff(x, n=3, axis=0)).max(axis=0) / h**3
        delta = np.abs(b - a)
        np.testing.assert_allclose(second, 0.75 * delta / lam, rtol=1e-5)
        np.testing.assert_allclose(third, 1.5 * delta / lam**2, rtol=5e-3)


def _zigzag(rows: int = 6, moves: int = 24, step_mm: float = 0.556) -> str:
    """A zigzag raster in mode tcp: rows of 0.8 mm moves at F1236 (G94) joined at each end
    by a G1 step-over of ``step_mm``, the tool tilted 20°; G64 P0.01 Q0 (no move merged)."""
    lines = ["G21 G90 G94 G17", "G64 P0.01 Q0", "G0 Z-300.", "M428"]
    x0, dx = -10.0, 0.8
    lines.append(f"G0 X{x0:.4f} Y0.0000 Z10.0000 A20.0000 C0.0000")
    lines.append("G1 Z0.0000 F600")
    x = x0
    for row in range(rows):
        sign = 1.0 if row % 2 == 0 else -1.0
        for k in range(moves):
            x += sign * dx
            z = 0.2 * np.sin(x / 3.0)
            feed_word = " F1236" if row == 0 and k == 0 else ""
            lines.append(f"G1 X{x:.4f} Y{row * step_mm:.4f} Z{z:.4f}{feed_word}")
        if row < rows - 1:
            lines.append(f"G1 Y{(row + 1) * step_mm:.4f}")
    lines += ["G0 Z20.", "M429", "M30"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("model", ["trunnion_ac", "trunnion_ac_linuxcnc"])
def test_a_zigzag_rasters_row_ends_stop_and_run_faster(tmp_path: Path, monkeypatch, model) -> None:
    file = tmp_path / "zigzag.ngc"
    file.write_text(_zigzag(), encoding="utf-8")
    data = {"program": {"path": str(file), "mode": "tcp"}, "machine": {"model": model}}
    scenario = parse_scenario(data, str(file))
    path, _, _ = build_path(scenario, load_machine(model_path(model, str(file))))
    reason = list(path.corner_reason)
    # Both corners of each of the 5 row ends; the rows' own corners blend.
    assert reason.count("slower than a stop") == 10, reason
    assert reason.count("") >= 6 * 23
    stopped = plan_program(file, model, exact_stops=False)
    monkeypatch.setattr(mode_blend, "slower_than_stop", lambda *a: np.zeros(len(a[4]), bool))
    blended = plan_program(file, model, exact_stops=False)
    assert blended["corners_blended"] == stopped["corners_blended"] + 10
    assert stopped["cycle_s"] < blended["cycle_s"]
    assert max(stopped["max_ratio"], blended["max_ratio"]) <= 1.0 + LIMIT_RTOL


@pytest.mark.parametrize("model", ["trunnion_ac", "trunnion_ac_linuxcnc"])
def test_the_demos_chamfer_corners_still_blend(model) -> None:
    data = {"program": {"path": str(DEMO), "mode": "tcp"}, "machine": {"model": model}}
    scenario = parse_scenario(data, str(DEMO))
    path, _, _ = build_path(scenario, load_machine(model_path(model, str(DEMO))))
    reason = list(path.corner_reason)
    # The 14 chamfer corners (N160-N300: 30° each, r ≈ 0.3 on trunnion_ac) blend; the
    # corners beside the 90° turns that keep their stop were "narrow" before this rule.
    assert reason[9:23] == [""] * 14


def test_stop_slow_blends_false_blends_every_corner_the_tolerance_allows(tmp_path: Path) -> None:
    file = tmp_path / "zigzag.ngc"
    file.write_text(_zigzag(), encoding="utf-8")
    reasons = []
    for stop_slow in (True, False):
        program = {"path": str(file), "mode": "tcp", "stop_slow_blends": stop_slow}
        scenario = parse_scenario({"program": program}, str(file))
        path, _, _ = build_path(scenario, load_machine(model_path("trunnion_ac", str(file))))
        reasons.append(list(path.corner_reason))
    kept = [k for k, r in enumerate(reasons[0]) if r == "slower than a stop"]
    assert len(kept) == 10
    assert all(reasons[1][k] == "" for k in kept)
    assert [r for k, r in enumerate(reasons[1]) if k not in kept] == [
        r for k, r in enumerate(reasons[0]) if k not in kept
    ]


def test_stop_slow_blends_must_be_a_boolean(tmp_path: Path) -> None:
    from machine_sim.errors import ScenarioError

    data = {"program": {"path": "x.ngc", "stop_slow_blends": "sometimes"}}
    with pytest.raises(ScenarioError, match="stop_slow_blends"):
        parse_scenario(data, str(tmp_path / "s.toml"))
