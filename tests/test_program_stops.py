"""A program's stops held 0 s (M0 / M1 / M60, APT STOP / OPSTOP, at a point with no dwell):
counted in the report (``program_stops``), since the cycle time counts no operator time at
them (docs/programs.md, "Program stops")."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim.bench.cam_shapes import CATIA_APT, FANUC_KEYS, FANUC_STYLE, FUSION, scenario_toml
from machine_sim.cli import main
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

SCENARIOS = Path(__file__).parents[1] / "scenarios"


def _report(folder: Path, name: str, text: str, keys: str = "") -> dict:
    (folder / name).write_text(text, encoding="utf-8", newline="")
    toml = folder / "stops.toml"
    toml.write_text(scenario_toml(name, keys), encoding="utf-8")
    return dict(run_scenario(load_scenario(toml), progress=False).report)


@pytest.mark.parametrize(
    ("name", "text", "keys", "stops"),
    [
        ("fusion.ngc", FUSION, "", 1),  # its M0 (the G4 P0.5 beside it is a dwell, not a stop)
        ("fusion_m1.ngc", FUSION.replace("M30\n", "M1\nM30\n"), "", 2),  # and an M1 at the end
        ("plain.ngc", FUSION.replace("M0\n", ""), "", 0),
        # Its M01 shares its point with a G04 P0.25: held 0.25 s there, counted as the dwell
        # (a Program keeps one hold a point, `Program.stop_at` and `dwell_s`).
        ("fanuc.nc", FANUC_STYLE, FANUC_KEYS, 0),
        ("fanuc_m01.nc", FANUC_STYLE.replace("N120G04P0.25\r\n", ""), FANUC_KEYS, 1),
        ("catia.apt", CATIA_APT, "", 1),  # its OPSTOP
    ],
    ids=["M0", "M0-and-M1", "none", "fanuc-M01-with-G04", "fanuc-M01", "apt-OPSTOP"],
)
def test_the_report_counts_the_program_stops(tmp_path, name, text, keys, stops) -> None:
    report = _report(tmp_path, name, text, keys)
    assert report["program_stops"] == stops


def test_a_path_that_is_not_a_program_has_no_stops_to_count(whole_runs) -> None:
    report = whole_runs("pole_pass.toml").report  # the session's run of it as it stands
    assert report["program_stops"] is None


def test_the_summary_names_the_stops_when_there_are_any(tmp_path, capsys) -> None:
    line = (
        "program stops (M0 / M1 / M60, APT STOP / OPSTOP): {}, held 0 s: the cycle time counts "
        "no operator time there (LinuxCNC waits for cycle start)"
    )
    for name, text, stops in (
        ("fusion.ngc", FUSION, 1),
        ("two.ngc", FUSION.replace("M30\n", "M1\nM30\n"), 2),
        ("plain.ngc", FUSION.replace("M0\n", ""), 0),
    ):
        (tmp_path / name).write_text(text, encoding="utf-8")
        assert main(["run", str(tmp_path / name)]) == 0
        out = capsys.readouterr().out.splitlines()
        shown = [row for row in out if row.startswith("program stops")]
        assert shown == ([line.format(stops)] if stops else []), out
