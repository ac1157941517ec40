"""The reproduction of Tables 4 and 6, computed in the test run, and the `table` command."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from machine_sim.cli import main
from machine_sim.scenario import load_scenario
from machine_sim.table import compute_table, paper_scenarios

# The paper's printed tables, copied once more here so that the scenario files cannot drift
# from the paper unnoticed: (method, n): (max −, max +, range).
TABLE_4 = {
    ("linear CI", 5): (0.147447, 0.000000, 0.147447),
    ("linear MI", 5): (0.001229, 0.001974, 0.003203),
    ("quadratic CI", 5): (0.006902, 0.005086, 0.011989),
    ("quadratic MI", 5): (0.000939, 0.000704, 0.001643),
    ("linear CI", 10): (0.038839, 0.000000, 0.038839),
    ("linear MI", 10): (0.000269, 0.000348, 0.000617),
    ("quadratic CI", 10): (0.000826, 0.000732, 0.001558),
    ("quadratic MI", 10): (0.000166, 0.000145, 0.000311),
}
TABLE_6 = {
    ("linear CI", 5): (0.050771, 0.046342, 0.097113),
    ("linear MI", 5): (0.001993, 0.001992, 0.003986),
    ("quadratic CI", 5): (0.001483, 0.001531, 0.003015),
    ("quadratic MI", 5): (0.000994, 0.000953, 0.001947),
    ("linear CI", 10): (0.014178, 0.013439, 0.027617),
    ("linear MI", 10): (0.000256, 0.000246, 0.000502),
    ("quadratic CI", 10): (0.000196, 0.000198, 0.000394),
    ("quadratic MI", 10): (0.000124, 0.000126, 0.000250),
}
RTOL, ATOL = 0.002, 1e-6  # the target: |ours − paper| ≤ 1e-6 + 0.2 % of the value


@pytest.fixture(scope="module")
def rows() -> dict[str, list]:
    return {p.stem: compute_table(load_scenario(p)) for p in paper_scenarios()}


@pytest.mark.parametrize(
    ("stem", "table"), [("paper_biquadratic", TABLE_4), ("paper_bicubic", TABLE_6)]
)
def test_scenario_files_hold_the_printed_tables(stem: str, table: dict) -> None:
    scenario = load_scenario(Path(__file__).parents[1] / "scenarios" / f"{stem}.toml")
    held = {(c.method, c.n): (c.max_neg_mm, c.max_pos_mm, c.range_mm) for c in scenario.expect.cell}
    assert held == table
    assert (scenario.expect.cell_rtol, scenario.expect.cell_atol_mm) == (RTOL, ATOL)


@pytest.mark.parametrize(
    ("stem", "table"), [("paper_biquadratic", TABLE_4), ("paper_bicubic", TABLE_6)]
)
def test_all_cells_reproduce_the_paper(rows: dict, stem: str, table: dict) -> None:
    got = {(r.method, r.n): r.ours for r in rows[stem]}
    for key, printed in table.items():
        ours = got[key]
        for value, ref in zip((ours.max_neg, ours.max_pos, ours.range), printed, strict=True):
            assert abs(value - ref) <= ATOL + RTOL * ref, (stem, key, value, ref)


def test_eq20_variant_moves_n5_quadratic_mi_by_about_half_a_percent(rows: dict) -> None:
    for stem, table_rows in rows.items():
        by = {(r.method, r.n): r.ours for r in table_rows}
        paper_way, solved = by[("quadratic MI", 5)], by[("quadratic MI (eq. 20)", 5)]
        change = solved.range / paper_way.range - 1
        assert 0.001 < change < 0.01, (stem, change)


def test_table_command_prints_both_tables_and_writes_json_and_plots(tmp_path: Path, capsys) -> None:
    out_json = tmp_path / "t.json"
    code = main(["table", "--json", str(out_json), "--plots", str(tmp_path / "fig")])
    text = capsys.readouterr().out
    assert code == 0
    assert (
        "16 of 16 rows agree with their expected values (48 cells, tolerance 1e-06 mm + 0.2 %)"
        in text
    )
    assert "0.147447 | 0.147447" in text
    data = json.loads(out_json.read_text())
    row = next(
        r for r in data if r["surface"] == "bicubic" and r["method"] == "linear MI" and r["n"] == 5
    )
    assert row["paper"] == {"max_neg": 0.001993, "max_pos": 0.001992, "range": 0.003986}
    for name in (
        "paper_bicubic_errors.png",
        "paper_bicubic_grid.png",
        "paper_biquadratic_errors.png",
    ):
        assert (tmp_path / "fig" / name).stat().st_size > 10_000


def test_table_of_a_user_scenario_has_no_paper_column(tmp_path: Path, capsys) -> None:
    sc = tmp_path / "mine.toml"
    sc.write_text(
        "[surface]\ncontrol_points_mm = [[[0,0,0],[1,0,0.5],[2,0,0]],[[0,1,0],[1,1,0.5],[2,1,0]]]\n"
        '[table]\nn = [3]\nmethods = ["linear CI", "linear MI", "cubic MI"]\n'
    )
    assert main(["table", str(sc)]) == 0
    text = capsys.readouterr().out
    assert "cubic MI" in text and "paper |" not in text


def test_a_differing_cell_exits_1(tmp_path: Path, capsys) -> None:
    sc = tmp_path / "wrong.toml"
    sc.write_text(
        '[surface]\npaper = "bicubic"\n[table]\nn = [5]\nmethods = ["linear CI"]\n'
        '[[expect.cell]]\nmethod = "linear CI"\nn = 5\nmax_neg_mm = 0.06\nmax_pos_mm = 0.046342\n'
        "range_mm = 0.097113\n"
    )
    assert main(["table", str(sc)]) == 1
    assert "expectation failed: " in capsys.readouterr().err


def test_an_expected_cell_that_is_not_computed_is_an_error(tmp_path: Path) -> None:
    from machine_sim.errors import ScenarioError

    sc = tmp_path / "unchecked.toml"
    sc.write_text(
        '[surface]\npaper = "bicubic"\n[table]\nn = [5]\nmethods = ["linear CI"]\n'
        '[[expect.cell]]\nmethod = "linear CI"\nn = 7\nmax_neg_mm = 0.1\nmax_pos_mm = 0.1\n'
        "range_mm = 0.2\n"
    )
    with pytest.raises(ScenarioError, match=r"\[\[expect.cell\]\] 0 .*n = 7\) is not computed"):
        load_scenario(sc)
