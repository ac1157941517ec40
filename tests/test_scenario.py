"""Scenario files: strict keys, clear errors naming file, key and value, exit code 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError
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
