"""Scenario keys of the cutter: ``[tool]``, ``[toolpath] contact`` and the raster's keys; bad
input names the file, the key, the value and what was expected, and the CLI exits 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.raster import raster_lines
from machine_sim.machine.model import load_machine
from machine_sim.programs.apt import parse_apt
from machine_sim.run import build_path, run_scenario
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


# -- the wiring: a [tool] makes the run's precision poses CL poses, its errors clearances --------

_RASTER_RUN = """
name = "raster_cl"
[surface]
paper = "bicubic"
scale = 3.0            # an 18 x 18 mm part
[toolpath]
pattern = "raster"
stepover_mm = 6.0
pose_spacing_mm = 3.0
method = "mi"
order = 2
lead_deg = 5.0
{contact}
[machine]
feed_mm_min = 3000
part_offset_mm = [-9.0, -9.0, 0.0]
[tool]
shape = "bull"
diameter_mm = 4.0
corner_radius_mm = 1.0
[stock]
cut = false
"""


@pytest.fixture(scope="module")
def raster_runs(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The raster scenario run with contact = "cutter" (its default) and "tip"."""
    out = {}
    for contact in ("cutter", "tip"):
        path = tmp_path_factory.mktemp(contact) / "raster_cl.toml"
        path.write_text(_RASTER_RUN.format(contact=f'contact = "{contact}"'))
        out[contact] = run_scenario(load_scenario(path))
    return out


def test_a_raster_run_uses_cl_poses_and_measures_the_cutter(raster_runs: dict) -> None:
    """The run's precision poses are the raster's (5 passes of 8 poses on the 18 mm part) and,
    with contact = "cutter", CL poses: the bull touches the placed surface at every one of
    them (clearance <= 1e-9 mm, and 0 to 1e-9 mm at most), while with contact = "tip" its
    corner dips into it by about
    (R - r) sin(lead) + r (1 - cos(lead)) = 0.091 mm on a plane. The interpolation error is
    the commanded cutter's clearance with contact = "cutter", the tip's distance with "tip"
    (today's): within 5 um of 0 on both (the chords of linear MI between poses 3 mm apart)."""
    bull = Cutter.of("bull", 4.0, 1.0)
    lead = np.radians(5.0)
    dip = (2.0 - 1.0) * np.sin(lead) + 1.0 * (1.0 - np.cos(lead))
    gaps = {}
    for contact, result in raster_runs.items():
        frames = result.precision_poses
        raster = raster_lines(result.surface, 6.0, pose_spacing_mm=3.0)
        assert (len(raster.along), raster.n + 1) == (5, 8)
        assert frames.shape == (5 * 8, 4, 4)
        cc = raster.uv(np.broadcast_to(np.arange(8) / 7, (5, 8))).reshape(-1, 2)
        cc_mm = result.surface.position(cc[:, 0], cc[:, 1])
        n = result.surface.normal(cc[:, 0], cc[:, 1])
        expected = (
            bull.tip_from_contact(cc_mm, n, frames[:, :3, 2]) if contact == "cutter" else cc_mm
        )
        np.testing.assert_allclose(frames[:, :3, 3], expected, rtol=0, atol=1e-9)
        gap, _ = bull.clearance_mm(result.surface, frames[:, :3, 3], frames[:, :3, 2], clamp=True)
        gaps[contact] = gap
        e = result.errors["e_interp_mm"][result.cutting]
        assert np.all(np.isfinite(e))
        if contact == "cutter":
            # It touches at its CC point: never clear of the part. Near the edge pass 0 the
            # part is concave across the pass and the corner dips ~1 um into it beside the
            # contact (a brute-force sampling of the torus finds the same; see docs).
            assert gap.max() <= 1e-9 and np.median(np.abs(gap)) < 1e-9, gap
            assert gap.min() > -2e-3, gap.min()
            assert np.abs(e).max() < 5e-3, f"cutter: |e_interp| {np.abs(e).max():.3g} mm"
        else:
            # every pose but those whose dipping corner is beyond the patch's edge (the ends
            # of passes: there the tip itself, on the surface, is the lowest point over it)
            assert np.all(gap <= 1e-9) and gap.min() > -1.5 * dip, gap
            assert np.mean(gap < -0.8 * dip) > 0.8, gap
            # contact = "tip" keeps today's errors: the tip's distance (its chords, microns)
            assert np.abs(e).max() < 5e-3, f"tip: |e_interp| {np.abs(e).max():.3g} mm"
    assert gaps["tip"].mean() < gaps["cutter"].mean() - 0.8 * dip


# -- programs: APT CUTTER and the G-code tool table name the cutter; a [tool] must agree -------

_APT = """UNITS/MM
MULTAX/ON
{cutter}
FROM/0,0,20,0,0,1
FEDRAT/1000,MMPM
GOTO/0,0,2,0,0,1
GOTO/10,0,2,0,0,1
GOTO/10,10,2,0,0,1
FINI
"""
_NGC = "G21 G90 G94\nT{tool} M6\nG43.4 H{tool}\nG1 X0 Y0 Z2 A0 C0 F1000\nX10\nY10\nM2\n"


@pytest.mark.parametrize(
    ("statement", "label"),
    [
        ("CUTTER/6", "flat D6"),
        ("CUTTER/6, 3", "ball D6"),
        ("CUTTER/10.0, 2.0, 0, 0, 0, 0, 40", "bull D10 r2"),
        ("UNITS/INCHES\nCUTTER/0.25, 0.125", "ball D6.35"),
    ],
)
def test_apt_cutter_names_the_cutter(statement: str, label: str) -> None:
    text = _APT.format(cutter=statement)
    if statement.startswith("UNITS"):
        text = text.replace("UNITS/MM\n", "", 1)
    program = parse_apt(text)
    assert program.cutter is not None and program.cutter.label == label
    assert "CUTTER" not in program.no_effect
    if "40" in statement:
        assert program.cutter.flute_length_mm == 40.0  # h, the height


@pytest.mark.parametrize(
    ("statement", "match"),
    [
        ("CUTTER/6, 4", r"line 3: CUTTER/6, 4: corner_radius_mm = 4\.0: expected 0 < r < D/2 = 3"),
        ("CUTTER/0", r"line 3: CUTTER/0: diameter_mm = 0\.0: expected a size > 0 mm"),
        ("CUTTER/6, 1, 0, 0, 5", r"CUTTER/6, 1, 0, 0, 5: e, f, a, b \(a tapered or offset"),
        ("CUTTER/6, x", r"CUTTER: expected numbers separated by commas, found '6, x'"),
        ("CUTTER/6\nCUTTER/8", r"line 4: CUTTER/8: a second cutter \(flat D8\) after flat D6 on"),
    ],
)
def test_bad_apt_cutter_is_named(statement: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        parse_apt(_APT.format(cutter=statement), "p.cl")


def _program_scenario(tmp_path: Path, program: str, name: str, tool: str, table: str = "") -> Path:
    (tmp_path / name).write_text(program)
    return _write(
        tmp_path,
        f'name = "prog"\n[program]\npath = "{name}"\nmode = "tcp"\n{table}{tool}',
    )


def test_a_tool_that_disagrees_with_the_program_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """APT CUTTER/6, 1 (bull D6 r1) under a [tool] ball D6: exit 2 before any work, naming the
    file, the [tool]'s sizes and the program's cutter; the same for a G-code tool table entry."""
    apt = _APT.format(cutter="CUTTER/6, 1")
    ball = '[tool]\nshape = "ball"\ndiameter_mm = 6\n'
    path = _program_scenario(tmp_path, apt, "p.cl", ball)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "s.toml" in err and "[tool] diameter_mm = 6, corner_radius_mm = 3 (ball D6)" in err
    assert "names bull D6 r1 (its CUTTER)" in err
    table = "[program.tool_table_mm.4]\nlength_mm = 0\ndiameter_mm = 8\ncorner_radius_mm = 1\n"
    path = _program_scenario(tmp_path, _NGC.format(tool=4), "p.ngc", ball, table)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert "names bull D8 r1 (tool 4 of [program] tool_table_mm)" in err


def test_the_program_names_the_runs_cutter(tmp_path: Path) -> None:
    """Without a [tool] the program's cutter is the run's (on its ProgramPath); with an agreeing
    [tool] (flute length aside) the [tool]'s; a bare tool-table number names no cutter."""
    machine = load_machine()
    apt = _APT.format(cutter="CUTTER/6, 1")
    bull = '[tool]\nshape = "bull"\ndiameter_mm = 6\ncorner_radius_mm = 1\nflute_length_mm = 30\n'
    for tool, expected in (
        ("", Cutter.of("bull", 6.0, 1.0)),
        (bull, Cutter("bull", 3.0, 1.0, 30.0)),
    ):
        path, _, _ = build_path(
            load_scenario(_program_scenario(tmp_path, apt, "p.cl", tool)), machine
        )
        assert path.poses.program.cutter == expected  # type: ignore[union-attr]
    table = "[program.tool_table_mm.4]\nlength_mm = 0\ndiameter_mm = 8\ncorner_radius_mm = 4\n"
    scenario = load_scenario(_program_scenario(tmp_path, _NGC.format(tool=4), "p.ngc", "", table))
    assert scenario.program is not None and scenario.program.tool_lengths_mm() == {4: 0.0}
    path, _, _ = build_path(scenario, machine)
    assert path.poses.program.cutter == Cutter.of("ball", 8.0)  # type: ignore[union-attr]
    assert path.poses.program.tool_numbers == (4,)  # type: ignore[union-attr]
    bare = "[program.tool_table_mm]\n4 = 0.0\n"
    path, _, _ = build_path(
        load_scenario(_program_scenario(tmp_path, _NGC.format(tool=4), "p.ngc", "", bare)), machine
    )
    assert path.poses.program.cutter is None  # type: ignore[union-attr]


def test_bad_tool_table_entries_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = "[program.tool_table_mm.4]\nlength_mm = 0\ndiameter_mm = 8\ncorner_radius_mm = 5\n"
    path = _program_scenario(tmp_path, _NGC.format(tool=4), "p.ngc", "", bad)
    assert main(["run", str(path)]) == 2
    assert "corner_radius_mm = 5.0: expected 0 < r < D/2 = 4 mm" in capsys.readouterr().err
