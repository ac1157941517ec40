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


def _commanded_cone(mode: str) -> tuple[np.ndarray, np.ndarray]:
    """The commanded flank's deviation from the cone (tip row, mm) and its angle (deg) in a
    ``mode`` run of the cone scenario: the interpolation's own error, without the servo's."""
    from machine_sim.scenario import parse_scenario

    scenario = load_scenario(CONE)
    data = scenario.model_dump()
    data["program"]["mode"] = mode
    result = run_scenario(parse_scenario(data, str(CONE)))
    spec = scenario.cone_frustum
    cmd = result.tool_cmd
    figures = cone_frustum(
        cmd.tip_mm, cmd.tool_axis, result.cutting, cmd.tip_mm,
        centre_mm=np.asarray(spec.centre_mm), half_angle_deg=spec.half_angle_deg,
        base_radius_mm=spec.base_radius_mm, tool_radius_mm=spec.tool_radius_mm,
        flank_length_mm=spec.flank_length_mm,
    )  # fmt: skip
    return figures["deviation_mm"][:, 0], np.degrees(figures["theta_rad"])


def test_motion_interpolation_holds_the_cone_where_tcp_cuts_chords() -> None:
    """Commanded flank, 1 deg steps on a 45 mm radius: tcp's straight tip chords cut inside by
    R (1 - cos(0.5 deg)) = 1.7 um all round; MI's screw motions between rotated copies of a
    pose stay on the cone to 0.1 um (the CL file's 4-decimal rounding). Not on the first
    degree: there the tool frame's x turns from the plunge's direction to the cut's (the x of
    a program's point follows the moves into and out of it, programs/frames.py), and the
    screw motion of that piece leaves the cone by up to 4 um."""
    mi, theta_mi = _commanded_cone("mi")
    tcp, _ = _commanded_cone("tcp")
    chord_mm = 45.1764 * (1.0 - np.cos(np.radians(0.5))) * np.cos(np.radians(15.0))
    assert -tcp.min() == pytest.approx(chord_mm, rel=0.05)
    away = (theta_mi > 1.5) | (theta_mi < -1.5)  # off the first and last degree
    assert np.abs(mi[away]).max() < 1e-4
    assert -mi.min() < 5e-3


def test_the_cone_scenario_prints_its_table_and_writes_the_plot(tmp_path: Path, capsys) -> None:
    plot = tmp_path / "cone.png"
    code = main(["run", str(CONE), "--test-plot", str(plot)])
    out = capsys.readouterr().out
    assert code == 0 and "cone frustum (NAS 979), 15 deg" in out
    assert plot.stat().st_size > 10_000
