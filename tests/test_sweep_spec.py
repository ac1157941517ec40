"""Sweep files: the cases they expand to, the combinations skipped, and every error path.

Nothing here runs a case; `tests/test_sweep_run.py` runs them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from machine_sim.errors import ScenarioError
from machine_sim.sweep import PARAMETERS, load_sweep
from machine_sim.sweep.spec import Parameters

BASE = Path(__file__).resolve().parents[1] / "scenarios" / "paper_bicubic.toml"
SMALL = 'n = [3, 5]\nmethod = ["ci", "mi"]\norder = [2, 3, 4]'


def write_sweep(
    tmp_path: Path, parameters: str, *, stage: str = "geometry", extra: str = ""
) -> Path:
    """``tmp_path/sweep.toml`` over the paper's bicubic patch, with these ``[parameters]``."""
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{BASE}"\nstage = "{stage}"\n{extra}\n[parameters]\n{parameters}\n')
    return path


def test_cases_and_skipped_combinations(tmp_path: Path) -> None:
    sweep = load_sweep(write_sweep(tmp_path, SMALL))
    assert len(sweep.cases) == 2 * 5  # ci 2, 3 and mi 2, 3, 4, at each n
    assert [s["params"] for s in sweep.skipped] == [
        {"n": 3, "method": "ci", "order": 4},
        {"n": 5, "method": "ci", "order": 4},
    ]
    assert all("not available for method 'ci'" in s["reason"] for s in sweep.skipped)
    assert len({c.case_id for c in sweep.cases}) == len(sweep.cases)
    # The id depends on what determines the result, not on the file: the same case read again
    # from a renamed sweep has the same id.
    again = tmp_path / "again"
    again.mkdir()
    renamed = load_sweep(write_sweep(again, SMALL, extra='name = "other"'))
    assert [c.case_id for c in renamed.cases] == [c.case_id for c in sweep.cases]


def test_the_product_follows_the_order_of_the_file(tmp_path: Path) -> None:
    sweep = load_sweep(write_sweep(tmp_path, 'method = ["ci", "mi"]\nn = [3, 5]'))
    assert list(sweep.parameters) == ["method", "n"]
    assert [(c.params["method"], c.params["n"]) for c in sweep.cases] == [
        ("ci", 3),
        ("ci", 5),
        ("mi", 3),
        ("mi", 5),
    ]


def test_axis_method_is_skipped_on_the_geometry_stage(tmp_path: Path) -> None:
    sweep = load_sweep(write_sweep(tmp_path, 'n = [3]\nmethod = ["mi", "axis"]'))
    assert [c.params["method"] for c in sweep.cases] == ["mi"]
    assert "only exists on the machine stage" in sweep.skipped[0]["reason"]


def test_a_sweep_is_frozen(tmp_path: Path) -> None:
    sweep = load_sweep(write_sweep(tmp_path, SMALL))
    with pytest.raises(dataclasses.FrozenInstanceError):
        sweep.stage = "machine"  # type: ignore[misc]
    assert isinstance(sweep.cases, tuple)
    assert isinstance(sweep.skipped, tuple)
    assert all(isinstance(v, tuple) for v in sweep.parameters.values())
    renamed = dataclasses.replace(sweep, name="other")
    assert (renamed.name, sweep.name) == ("other", "sweep")
    assert renamed.cases is sweep.cases


def test_the_schema_has_a_field_for_every_parameter() -> None:
    assert tuple(Parameters.model_fields) == tuple(PARAMETERS)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        # Unknown keys list the valid ones.
        (
            'colour = "red"\n[parameters]\nn = [3]',
            r"sweep\.toml: colour: unknown key \(valid keys here: name, description, base, stage,"
            r" parameters, set\)",
        ),
        (
            "[parameters]\nrpm = [3]",
            r"sweep\.toml: \[parameters\] rpm: unknown key \(valid keys here: surface, n,",
        ),
        ("[set]\ntoolpath.colour = 1\n[parameters]\nn = [3]", r"sweep\.toml: \[set\]: .*colour"),
        # The old name of [parameters].
        (
            "[axes]\nn = [3]",
            r"sweep\.toml: \[axes\]: renamed to \[parameters\] \(the sweep's parameters\)",
        ),
        # Missing or empty.
        ("", r"sweep\.toml: parameters: missing \(required\)"),
        (
            "[parameters]",
            r"sweep\.toml: \[parameters\]: expected at least one parameter "
            r"\(valid keys here: surface,",
        ),
        (
            "[parameters]\nn = []",
            r"sweep\.toml: \[parameters\] n = \[\]: expected a non-empty list",
        ),
        (
            "[parameters]\nn = [3, 3]",
            r"sweep\.toml: \[parameters\] n = \[3, 3\]: 3 is listed twice",
        ),
        # Wrong types, named with the value's place in its list.
        (
            '[parameters]\nn = [3, "five"]',
            r"sweep\.toml: \[parameters\] n\[1\] = 'five': expected a valid integer",
        ),
        ("[parameters]\nn = 3", r"sweep\.toml: \[parameters\] n = 3: expected a valid list"),
        (
            "[parameters]\norder = [2.5]",
            r"sweep\.toml: \[parameters\] order\[0\] = 2\.5: expected a valid integer",
        ),
        ("parameters = 3", r"sweep\.toml: parameters = 3: expected a table"),
        ('set = "dense"\n[parameters]\nn = [3]', r"sweep\.toml: set = 'dense': expected a table"),
        # Values out of their range: the scenario's own checks, named by the parameter.
        ("[parameters]\nn = [0, 3]", r"sweep\.toml: \[parameters\] n: \[toolpath\] n = 0"),
        ("[parameters]\nn = [201]", r"sweep\.toml: \[parameters\] n: \[toolpath\] n = 201: .*200"),
        (
            '[parameters]\nmethod = ["ci", "nurbs"]',
            r"sweep\.toml: \[parameters\] method: .*'nurbs'",
        ),
        (
            '[parameters]\nsurface = ["bicubic", "torus"]',
            r"sweep\.toml: \[parameters\] surface: .*'torus'",
        ),
        (
            "[parameters]\norder = [2, 7]",
            r"sweep\.toml: \[parameters\] order: \[toolpath\] order = 7",
        ),
        # A parameter that cannot change the stage's result.
        (
            "[parameters]\nfeed_mm_min = [1000]",
            r"\[parameters\] feed_mm_min: does not change the result of a geometry sweep",
        ),
    ],
)
def test_bad_sweep_files_name_the_file_and_key(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{BASE}"\nstage = "geometry"\n{text}\n')
    with pytest.raises(ScenarioError, match=match):
        load_sweep(path)


@pytest.mark.parametrize(
    ("parameters", "match"),
    [
        # Out of range: the scenario's check, after the sweep file and the parameter.
        (
            "feed_mm_min = [1000, -1]",
            r"\[parameters\] feed_mm_min: \[machine\] feed_mm_min = -1(\.0)?: expected",
        ),
        (
            "feed_mm_min = [0]",
            r"\[parameters\] feed_mm_min: \[machine\] feed_mm_min = 0(\.0)?: expected",
        ),
        (
            "servo_rate_hz = [-1000]",
            r"\[parameters\] servo_rate_hz: \[machine\] servo_rate_hz = -1000(\.0)?: expected",
        ),
        (
            "velocity_scale = [0]",
            r"\[parameters\] velocity_scale: \[machine\.limits\] velocity_scale = 0(\.0)?: "
            r"expected",
        ),
        # Of the wrong type: the sweep file's own schema.
        ("feed_mm_min = [inf]", r"\[parameters\] feed_mm_min\[0\] = inf: expected a finite number"),
        (
            "feed_scheduling = [1]",
            r"\[parameters\] feed_scheduling\[0\] = 1: expected a valid bool",
        ),
        # Irrelevant to the machine stage.
        ('samples = ["dense"]', r"\[parameters\] samples: does not change the result of a machine"),
    ],
)
def test_bad_machine_parameters_name_the_file_and_parameter(
    tmp_path: Path, parameters: str, match: str
) -> None:
    path = write_sweep(tmp_path, f'method = ["mi"]\n{parameters}', stage="machine")
    with pytest.raises(ScenarioError, match=r"sweep\.toml: " + match):
        load_sweep(path)


def test_bad_header_keys(tmp_path: Path) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text('base = "missing.toml"\nstage = "geometry"\n[parameters]\nn = [3]\n')
    with pytest.raises(ScenarioError, match=r"sweep\.toml: base = 'missing\.toml': no such"):
        load_sweep(path)
    path.write_text(f'base = "{BASE}"\nstage = "cnc"\n[parameters]\nn = [3]\n')
    with pytest.raises(ScenarioError, match=r"sweep\.toml: stage = 'cnc': expected one of"):
        load_sweep(path)
    path.write_text('base = 3\nstage = "geometry"\n[parameters]\nn = [3]\n')
    with pytest.raises(ScenarioError, match=r"sweep\.toml: base = 3: expected a valid string"):
        load_sweep(path)
    path.write_text('stage = "geometry"\n[parameters]\nn = [3]\n')
    with pytest.raises(ScenarioError, match=r"sweep\.toml: base: missing \(required\)"):
        load_sweep(path)


def test_a_missing_or_broken_sweep_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"nowhere\.toml: no such sweep file"):
        load_sweep(tmp_path / "nowhere.toml")
    path = tmp_path / "sweep.toml"
    path.write_text("[parameters\n")
    with pytest.raises(ScenarioError, match=r"sweep\.toml: not valid TOML"):
        load_sweep(path)


def test_a_bad_base_scenario_is_named(tmp_path: Path) -> None:
    base = tmp_path / "base.toml"
    base.write_text('[surface]\npaper = "bicubic"\n[toolpath]\nn = -3\n')
    path = tmp_path / "sweep.toml"
    path.write_text('base = "base.toml"\nstage = "geometry"\n[parameters]\nn = [3]\n')
    with pytest.raises(ScenarioError, match=r"base\.toml: \[toolpath\] n = -3"):
        load_sweep(path)


def test_the_shipped_sweep_files_read() -> None:
    scenarios = BASE.parent
    convergence = load_sweep(scenarios / "sweep_convergence.toml")
    assert (len(convergence.cases), len(convergence.skipped)) == (36, 12)  # CI has no order 4, 5
    assert {c.params["samples"] for c in convergence.cases} == {"dense"}
    machine = load_sweep(scenarios / "sweep_machine.toml")
    assert machine.stage == "machine"
    assert {c.params["direction"] for c in machine.cases} == {"u"}


def test_every_text_parameter_reads_back_from_the_csv_as_text() -> None:
    """A parameter whose values are strings (structure, model, ...) is a text column of the
    store, so that results.csv reads back (a float column would fail on "cascade")."""
    from machine_sim.sweep import store
    from machine_sim.sweep.spec import Parameters

    for name, field in Parameters.model_fields.items():
        if "str" in str(field.annotation):
            assert name in store._STR_COLUMNS, name
