"""``machine-sim cut-table`` (`machine_sim.cut_table`): the machined surface of CI against MI at
equal pose counts, cutter by cutter, and its bad input.

The runs use a tiny raster (the paper's bicubic patch scaled to 12 mm, passes 1.5 mm apart,
five poses a pass, needles 0.2 mm apart): each takes seconds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.cut_table import CutRow, equal_pose_n, format_cut_table, part_data
from machine_sim.errors import ScenarioError
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

RASTER = """
name = "tiny_raster"
[surface]
paper = "bicubic"
scale = 2.0            # a 12 x 12 mm part
[toolpath]
method = "mi"
order = 2
pattern = "raster"
stepover_mm = 1.5
poses_per_line = 5
lead_deg = 5.0
[machine]
feed_mm_min = 3000
part_offset_mm = [-6.0, -6.0, 0.0]
[tool]
shape = "bull"
diameter_mm = 4.0
corner_radius_mm = 1.0
[stock]
resolution_mm = 0.2
"""


@pytest.mark.parametrize(
    ("n", "order", "expected"),
    [(6, 2, 6), (6, 3, 3), (6, 4, 2), (6, 5, None), (5, 3, None), (2, 3, 1), (12, 5, 3)],
)
def test_equal_pose_counts(n: int, order: int, expected: int | None) -> None:
    """Order k's pieces hold k poses (k - 1 intervals): n / (k - 1) of them give the same
    n + 1 poses a pass as n linear pieces, and no whole number of them may not."""
    assert equal_pose_n(n, order) == expected
    if expected is not None:
        assert expected * (order - 1) + 1 == n + 1


def test_parts_by_name() -> None:
    own = {"paper": "bicubic", "scale": 3.0}
    assert part_data("own", own) == ("own", own, None)
    assert part_data("bicubic", own) == ("bicubic x3", {"paper": "bicubic", "scale": 3.0},
                                         [-9.0, -9.0, 0.0])  # fmt: skip
    plain = {"control_points_h": [[[0.0, 0.0, 0.0, 1.0]] * 2] * 2}
    assert part_data("biquadratic", plain) == (
        "biquadratic x10",
        {"paper": "biquadratic", "scale": 10.0},
        [-20.0, -20.0, 0.0],
    )
    label, surface, offset = part_data("wavy:7", own)
    assert label == "wavy seed 7" and offset == [0.0, 0.0, 0.0]
    assert np.asarray(surface["control_points_h"]).shape == (4, 4, 4)
    for bad in ("cone", "wavy:x", "wavy"):
        with pytest.raises(ScenarioError, match="--parts"):
            part_data(bad, own)


def _tiny(tmp_path: Path, text: str = RASTER) -> Path:
    path = tmp_path / "tiny_raster.toml"
    path.write_text(text)
    return path


def test_the_rows_are_the_runs_they_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two methods at equal pose counts on the same passes (linear MI on 4 pieces a pass,
    quadratic MI on 2 pieces of the same 5 poses), one cutter: two rows; the linear MI row's
    figures are those of the scenario run directly with a ball D4 at its lead, commanded and
    simulated."""
    tiny = _tiny(tmp_path)
    out_json = tmp_path / "table.json"
    args = ["cut-table", str(tiny), "--parts", "own", "--cutters", "ball", "--quiet"]
    args += ["--methods", "linear MI,quadratic MI", "--markdown", "--json", str(out_json)]
    assert main(args) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| own")]
    assert len(rows) == 2
    assert "| ball D4 | linear MI | 5 |" in rows[0] and "| ball D4 | quadratic MI | 5 |" in rows[1]
    cells = [float(x) for x in rows[0].strip("| ").split(" | ")[4:]]
    assert len(cells) == 7 and all(np.isfinite(cells))
    table = json.loads(out_json.read_text())
    assert [r["method"] for r in table] == ["linear MI", "quadratic MI"]

    ball = RASTER.replace('shape = "bull"', 'shape = "ball"').replace(
        "corner_radius_mm = 1.0\n", ""
    )
    ball += 'stages = ["cmd", "sim"]\n'
    direct = run_scenario(load_scenario(_tiny(tmp_path, ball))).cut
    assert direct is not None
    for stage, key in (("cmd", "commanded"), ("sim", "simulated")):
        d = direct.stages[stage].deviation
        assert table[0][key] == pytest.approx(
            {"max_gouge_mm": d.max_gouge_mm, "max_excess_mm": d.max_excess_mm,
             "scallop_max_mm": d.scallop_max_mm}, rel=0, abs=1e-12,
        )  # fmt: skip


def test_the_plain_table_lists_every_row() -> None:
    figures = {"max_gouge_mm": 0.0012, "max_excess_mm": 0.0345, "scallop_max_mm": 0.0301}
    rows = [CutRow("own", "ball D4", m, 3, figures, figures, 4.5) for m in ("a", "b")]
    text = format_cut_table("title", rows)
    lines = text.splitlines()
    assert lines[0] == "title" and len(lines) == 4
    assert "1.2" in lines[2] and "34.5" in lines[2] and "30.1" in lines[2] and "4.50" in lines[2]


@pytest.mark.parametrize(
    ("edit", "args", "expected"),
    [
        (lambda t: t.split("[tool]", maxsplit=1)[0], [], "needs a [surface] and a [tool]"),
        (
            lambda t: t.replace(
                'pattern = "raster"\nstepover_mm = 1.5\nposes_per_line = 5\n', "n = 4\n"
            ),
            [],
            'expected pattern = "raster"',
        ),
        (lambda t: t, ["--cutters", "ball,drill"], "--cutters 'drill'"),
        (lambda t: t, ["--parts", "cone"], "--parts 'cone'"),
        (lambda t: t, ["--methods", "linear XI"], "linear XI"),
    ],
)
def test_bad_input_exits_2_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
    edit, args: list[str], expected: str,
) -> None:  # fmt: skip
    import machine_sim.run as run_module

    def no_run(*a, **k):
        raise AssertionError("a run started before the input was checked")

    monkeypatch.setattr(run_module, "run_scenario", no_run)
    path = _tiny(tmp_path, edit(RASTER))
    assert main(["cut-table", str(path), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err


def test_a_failed_case_is_a_row_and_the_rows_before_it_are_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run that raises (here a stand-in for the runs: the second case fails) leaves its
    message in its row, the table goes on, --json holds every row, and the command exits 2
    naming the case."""
    from types import SimpleNamespace

    import machine_sim.run as run_module
    from machine_sim.errors import MachineSimError
    from machine_sim.evaluate.cut_stats import SurfaceDeviation

    calls: list[str] = []

    def fake_run(scenario):
        calls.append(scenario.toolpath.method)
        if len(calls) == 2:
            raise MachineSimError("nearest-point search did not converge")
        d = SurfaceDeviation(0.001, 0.0, 0.002, 0.003, 0.002, 1.0, 1.0, 10)
        stages = {s: SimpleNamespace(deviation=d) for s in ("cmd", "sim")}
        return SimpleNamespace(cut=SimpleNamespace(stages=stages), report={"cycle_time_s": 2.5})

    monkeypatch.setattr(run_module, "run_scenario", fake_run)
    out_json = tmp_path / "t.json"
    args = ["cut-table", str(_tiny(tmp_path)), "--parts", "own", "--cutters", "ball", "--quiet"]
    args += ["--methods", "linear CI,linear MI,quadratic MI", "--json", str(out_json)]
    assert main(args) == 2
    captured = capsys.readouterr()
    assert len(calls) == 3
    assert "failed: nearest-point search did not converge" in captured.out
    assert "1 of 3 cases failed" in captured.err and "own, ball D4, linear MI" in captured.err
    rows = json.loads(out_json.read_text())
    assert [r["error"] for r in rows] == [None, "nearest-point search did not converge", None]
    assert rows[0]["simulated"]["scallop_max_mm"] == 0.003
