"""Scenario keys of the cutter: ``[tool]``, ``[toolpath] contact`` and the raster's keys; bad
input names the file, the key, the value and what was expected, and the CLI exits 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError
from machine_sim.geometry.cutter import Cutter
from machine_sim.scenario import load_scenario

_SURFACE = '[surface]\npaper = "bicubic"\n'


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_tool_sets_the_cutter_and_contact_defaults(tmp_path: Path) -> None:
    bull = load_scenario(
        _write(
            tmp_path,
            _SURFACE + '[tool]\nshape = "bull"\ndiameter_mm = 10\ncorner_radius_mm = 2\n'
            "flute_length_mm = 25\n",
        )
    )
    assert bull.cutter() == Cutter("bull", 5.0, 2.0, 25.0)
    assert bull.contact == "cutter"  # the default with a [tool]
    ball = load_scenario(_write(tmp_path, _SURFACE + '[tool]\nshape = "ball"\ndiameter_mm = 6\n'))
    assert ball.cutter() == Cutter("ball", 3.0, 3.0, 18.0)
    tip = load_scenario(
        _write(
            tmp_path,
            _SURFACE + '[toolpath]\ncontact = "tip"\n[tool]\nshape = "flat"\ndiameter_mm = 8\n',
        )
    )
    assert tip.contact == "tip" and tip.cutter() == Cutter("flat", 4.0, 0.0, 24.0)
    paper = load_scenario(Path(__file__).parents[1] / "scenarios" / "paper_bicubic.toml")
    assert paper.cutter() is None and paper.contact == "tip"
    assert paper.toolpath.pattern == "grid"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            '[tool]\nshape = "bull"\ndiameter_mm = 10\ncorner_radius_mm = 6\n',
            r"s.toml: \[tool\]: corner_radius_mm = 6.0: expected 0 < r < D/2 = 5 mm",
        ),
        (
            '[tool]\nshape = "bull"\ndiameter_mm = 10\n',
            r"\[tool\]: corner_radius_mm: a bull-nose cutter needs its corner radius",
        ),
        (
            '[tool]\nshape = "ball"\ndiameter_mm = 0\n',
            r"\[tool\] diameter_mm = 0: expected greater than or equal to 0.1",
        ),
        (
            '[tool]\nshape = "flat"\ndiameter_mm = -4\n',
            r"\[tool\] diameter_mm = -4: expected greater than",
        ),
        (
            '[tool]\nshape = "bull"\ndiameter_mm = 10\ncorner_radius_mm = -1\n',
            r"\[tool\] corner_radius_mm = -1: expected greater than or equal to 0",
        ),
        (
            '[tool]\nshape = "ball"\ndiameter_mm = 6\nflute_length_mm = 0\n',
            r"\[tool\] flute_length_mm = 0: expected greater than 0",
        ),
        (
            '[tool]\nshape = "ball"\ndiameter_mm = 6\ncorner_radius_mm = 2\n',
            r"\[tool\]: corner_radius_mm = 2.0: a ball cutter's corner radius is 3 mm",
        ),
        (
            '[tool]\nshape = "cone"\ndiameter_mm = 6\n',
            r"\[tool\] shape = 'cone': expected 'ball', 'flat' or 'bull'",
        ),
        (
            '[toolpath]\ncontact = "cutter"\n',
            r"\[toolpath\] contact = 'cutter': expected a \[tool\] to offset by",
        ),
        (
            "[toolpath]\nstepover_mm = 1\n",
            r"stepover_mm: a raster's keys; expected pattern = \"raster\"",
        ),
        (
            '[toolpath]\npattern = "raster"\npose_spacing_mm = 1\n',
            r"pattern = \"raster\" needs stepover_mm",
        ),
        (
            '[toolpath]\npattern = "raster"\nstepover_mm = 1\n',
            r"needs exactly one of pose_spacing_mm .* and poses_per_line",
        ),
        (
            '[toolpath]\npattern = "raster"\nstepover_mm = 1\npose_spacing_mm = 1\nn = 4\n',
            r"n and direction are the grid's",
        ),
        (
            '[toolpath]\npattern = "raster"\nstepover_mm = 0\npose_spacing_mm = 1\n',
            r"\[toolpath\] stepover_mm = 0: expected greater than or equal to 0.001",
        ),
    ],
)
def test_bad_cutter_keys_name_the_problem(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_write(tmp_path, _SURFACE + text))


def test_bad_tool_exits_2_without_traceback(tmp_path: Path, capsys) -> None:
    tool = '[tool]\nshape = "bull"\ndiameter_mm = 8\ncorner_radius_mm = 5\n'
    p = _write(tmp_path, _SURFACE + tool)
    assert main(["run", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("machine-sim: error: ")
    assert "[tool]: corner_radius_mm = 5.0: expected 0 < r < D/2 = 4 mm" in err
    assert "Traceback" not in err


def test_raster_keys(tmp_path: Path) -> None:
    sc = load_scenario(
        _write(
            tmp_path,
            _SURFACE + '[toolpath]\npattern = "raster"\nstepover_mm = 2.5\nposes_per_line = 12\n'
            'raster = "oneway"\nraster_direction = "v"\n',
        )
    )
    tp = sc.toolpath
    assert (tp.pattern, tp.stepover_mm, tp.poses_per_line, tp.pose_spacing_mm) == (
        "raster",
        2.5,
        12,
        None,
    )
    assert (tp.raster, tp.raster_direction) == ("oneway", "v")
