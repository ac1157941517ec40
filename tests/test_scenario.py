"""Scenario files: strict keys, clear errors naming file, key and value, exit code 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError
from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, model_path
from machine_sim.scenario import load_scenario


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            '[surface]\npaper = "bicubic"\nspeed = 3\n',
            r"s.toml: \[surface\] speed: unknown key \(valid keys here: paper,",
        ),
        (
            '[surface]\npaper = "torus"\n',
            r"\[surface\] paper = 'torus': expected 'biquadratic' or 'bicubic'",
        ),
        (
            '[surface]\npaper = "bicubic"\n[toolpath]\nn = 0\n',
            r"\[toolpath\] n = 0: expected greater than or equal to 1",
        ),
        (
            '[surface]\npaper = "bicubic"\n[toolpath]\nmethod = "ci"\norder = 5\n',
            r"\[toolpath\] order = 5: expected one of \(2, 3\) for method 'ci'",
        ),
        (
            '[surface]\npaper = "bicubic"\n[machine]\nfeed_mm_min = -5\n',
            r"\[machine\] feed_mm_min = -5: expected greater than",
        ),
        ('[surface]\npaper = "bicubic"\n[machine]\nfeed = 5\n', r"\[machine\] feed: unknown key"),
        ("[surface]\n", r"s.toml: \[surface\]: expected exactly one of paper"),
        ("[surface\n", r"not valid TOML"),
        (
            '[surface]\npaper = "bicubic"\nclamp = "yes"\n',
            r"\[surface\] clamp = 'yes': expected a valid boolean",
        ),
        (
            '[surface]\npaper = "bicubic"\n[table]\nmethods = []\n',
            r"\[table\] methods = \[\]: expected a list of at least 1 item",
        ),
        ("[surface]\ncontrol_points_mm = [[[0,0,0]]]\n", r"\[surface\]"),
        (
            '[surface]\npaper = "bicubic"\n[table]\nmethods = ["best MI"]\n',
            r"unknown method 'best MI'",
        ),
        (
            '[surface]\npaper = "bicubic"\n[[expect.cell]]\nmethod = "linear CI"\nn = 5\n'
            "max_neg_mm = 1\n",
            r"\[expect.cell\] max_pos_mm: missing",
        ),
    ],
)
def test_bad_scenarios_name_the_problem(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_write(tmp_path, text))


def test_missing_file() -> None:
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario("does/not/exist.toml")


def test_bad_scenario_exits_2_without_traceback(tmp_path: Path, capsys) -> None:
    p = _write(tmp_path, '[surface]\npaper = "bicubic"\n[toolpath]\nn = "five"\n')
    assert main(["table", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("machine-sim: error: ")
    assert "[toolpath] n = 'five'" in err and "Traceback" not in err


def test_paper_scenarios_load() -> None:
    for name in ("paper_biquadratic", "paper_bicubic"):
        sc = load_scenario(Path(__file__).parents[1] / "scenarios" / f"{name}.toml")
        assert sc.name == name and len(sc.expect.cell) == 8


_G28_G30 = """\
G21 G90 G94 G17
G54 G0 X0 Y0 Z0
G28 Z5
G30
G1 X-90 F600
G28
M30
"""


def test_a_scenario_gives_the_g28_and_g30_stored_positions(tmp_path: Path) -> None:
    # By hand, TCP off (the words are axis values), G54 at (10, 0, -300):
    #   line 2: G54 X0 Y0 Z0                      -> machine (10, 0, -300, 0, 0)
    #   line 3: G28 Z5: Z5 in G54 first            -> (10, 0, -295, 0, 0)
    #           then Z alone to G28's stored Z     -> (10, 0, -20, 0, 0)
    #   line 4: G30, no words: every axis to G30's -> (-100, 50, -50, 10 deg, 90 deg)
    #   line 5: G1 X-90 in G54 (machine -80)       -> (-80, 50, -50, 10 deg, 90 deg)
    #   line 6: G28, no words: every axis to G28's -> (5, -5, -20, 0, 45 deg)
    # LinuxCNC keeps these positions in parameters 5161-5166 and 5181-5186; without the key
    # they are the machine zero.
    (tmp_path / "home.ngc").write_text(_G28_G30)
    scenario = _write(
        tmp_path,
        '[program]\npath = "home.ngc"\nmode = "axis"\n'
        "work_offsets_mm = { G54 = [10.0, 0.0, -300.0] }\n"
        "reference_positions = { G28 = [5.0, -5.0, -20.0, 0.0, 45.0], "
        "G30 = [-100.0, 50.0, -50.0, 10.0, 90.0] }\n",
    )
    sc = load_scenario(scenario)
    path = build_path(sc, load_machine(model_path(sc.machine.model, sc.path)))[0]
    q = path.poses.q.copy()
    q[:, 3:] = np.degrees(q[:, 3:])
    expected = [
        [0, 0, 0, 0, 0],  # the start: the machine zero
        [10, 0, -300, 0, 0],
        [10, 0, -295, 0, 0],
        [10, 0, -20, 0, 0],
        [-100, 50, -50, 10, 90],
        [-80, 50, -50, 10, 90],
        [5, -5, -20, 0, 45],
    ]
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-9)
    assert path.program.line.tolist() == [2, 3, 3, 4, 5, 6]
    assert path.program.kind.tolist() == ["rapid"] * 4 + ["feed", "rapid"]
    # Without the key: G30 goes to the machine zero.
    (tmp_path / "zero.ngc").write_text("G21 G90\nG0 X10 Y5 Z-300 A5 C5\nG30\nM30\n")
    (tmp_path / "zero.toml").write_text('[program]\npath = "zero.ngc"\nmode = "axis"\n')
    zero = load_scenario(tmp_path / "zero.toml")
    q0 = build_path(zero, load_machine(model_path(zero.machine.model, zero.path)))[0].poses.q
    np.testing.assert_allclose(q0[2], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("{ G29 = [0.0, 0.0, 0.0, 0.0, 0.0] }", r"\]: expected keys G28 and G30; found \['G29'\]"),
        ("{ G28 = [0.0, 0.0, 0.0] }", r"\] G28 = \[0.0, 0.0, 0.0\]: expected a list of at least 5"),
        ("{ G28 = [0.0, 0.0, nan, 0.0, 0.0] }", r"\] G28\[2\] = nan: expected a finite number"),
        ("{ G30 = [0.0, 0.0, 1e308, 0.0, 0.0] }", r"\] G30\[2\] = 1e\+308: expected less than or"),
    ],
    ids=["G29", "three-values", "nan", "huge"],
)
def test_bad_reference_positions_name_the_key(tmp_path: Path, value: str, match: str) -> None:
    (tmp_path / "home.ngc").write_text(_G28_G30)
    text = f'[program]\npath = "home.ngc"\nreference_positions = {value}\n'
    with pytest.raises(ScenarioError, match=r"s\.toml: \[program\.reference_positions" + match):
        load_scenario(_write(tmp_path, text))


def test_an_unknown_key_in_a_keyed_table_lists_the_valid_ones(tmp_path: Path) -> None:
    # [servo.axes.X] is a table of tables by axis name: its valid keys were listed as "?".
    text = '[surface]\npaper = "bicubic"\n[servo.axes.X]\nfoo = 1\n'
    with pytest.raises(ScenarioError, match=r"\[servo\.axes\.X\] foo: unknown key \(valid keys "
                       r"here: encoder_counts_per_mm, encoder_counts_per_rev,"):  # fmt: skip
        load_scenario(_write(tmp_path, text))
