"""The cone frustum test (NAS 979): the program generator, the flank's deviation, MI against
the chords of TCP interpolation, the scenario and its plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.evaluate.cone_frustum import cone_frustum
from machine_sim.programs.standard import cone_frustum_cl
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).parents[1]
CONE = ROOT / "scenarios" / "cone_frustum.toml"
SPEC = {
    "centre_mm": np.array([0.0, 0.0, 5.0]),
    "half_angle_deg": 15.0,
    "base_radius_mm": 40.0,
    "tool_radius_mm": 5.0,
    "flank_length_mm": 20.0,
}


def test_the_packaged_program_is_what_the_generator_writes() -> None:
    assert (ROOT / "scenarios" / "programs" / "cone_frustum.cl").read_text() == cone_frustum_cl()


def _ideal_tool(phi: np.ndarray, offset_mm: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    alpha = np.radians(15.0)
    radius = 40.0 + 5.0 / np.cos(alpha) + offset_mm / np.cos(alpha)
    tip = np.stack((radius * np.cos(phi), radius * np.sin(phi), np.full_like(phi, 5.0)), -1)
    axis = np.stack(
        (
            -np.sin(alpha) * np.cos(phi),
            -np.sin(alpha) * np.sin(phi),
            np.full_like(phi, np.cos(alpha)),
        ),
        -1,
    )
    return tip, axis


@pytest.mark.parametrize("offset_mm", [0.0, 0.01, -0.02])
def test_a_tool_on_the_cone_has_no_deviation_and_an_offset_one_its_offset(offset_mm: float) -> None:
    phi = np.linspace(0.0, 2 * np.pi, 721)
    tip, axis = _ideal_tool(phi, offset_mm)
    figures = cone_frustum(tip, axis, np.ones(len(phi), dtype=bool), tip, **SPEC)
    for point in ("tip", "top"):
        assert figures[point]["range_mm"] < 1e-12
        assert figures[point]["max_outside_mm"] == pytest.approx(offset_mm, abs=1e-12)


def test_motion_interpolation_holds_the_cone_better_than_tcp_chords() -> None:
    scenario = load_scenario(CONE)
    mi = run_scenario(scenario).report["cone_frustum"]
    data = scenario.model_dump()
    data["program"]["mode"] = "tcp"
    from machine_sim.scenario import parse_scenario

    tcp = run_scenario(parse_scenario(data, str(CONE))).report["cone_frustum"]
    assert mi["range_mm"] < 0.8 * tcp["range_mm"]


def test_the_cone_scenario_prints_its_table_and_writes_the_plot(tmp_path: Path, capsys) -> None:
    plot = tmp_path / "cone.png"
    code = main(["run", str(CONE), "--test-plot", str(plot)])
    out = capsys.readouterr().out
    assert code == 0 and "cone frustum (NAS 979), 15 deg" in out
    assert plot.stat().st_size > 10_000
