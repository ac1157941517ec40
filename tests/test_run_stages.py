"""`bench.run_stages`: the stages are the pipeline's functions as they are now (a stage whose
function is gone fails instead of printing 0 s), and a stage the run does not go through is
not printed."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim.bench.run_stages import STAGES, format_stages, profile_key, stage_breakdown
from machine_sim.scenario import load_scenario

PACKAGE = Path(__file__).parents[1] / "machine_sim"


@pytest.mark.parametrize("stage", list(STAGES))
def test_every_stage_names_functions_of_the_package(stage):
    spec = STAGES[stage]
    names = [*spec.functions, *([spec.called_from] if spec.called_from else [])]
    for name in names:
        file, line, _ = profile_key(name)
        assert Path(file).resolve().is_relative_to(PACKAGE.resolve()), (name, file)
        assert line > 0
    assert set(spec.without) <= set(STAGES) - {stage}


def test_a_function_that_is_gone_is_refused():
    with pytest.raises(LookupError, match=r"machine_sim.run has no _signals"):
        profile_key("machine_sim.run:_signals")
    with pytest.raises(LookupError, match=r"machine_sim.window has no BlockCommand.gone"):
        profile_key("machine_sim.window:BlockCommand.gone")


def test_a_run_is_shared_among_the_stages_it_went_through():
    scenario = load_scenario(Path(__file__).parents[1] / "scenarios" / "pole_pass.toml")
    figures = stage_breakdown(scenario)
    measured, seconds = figures["measured"], figures["seconds"]
    # pole_pass has no [stock]: every stage but the cut.
    assert measured == [s for s in STAGES if s != "cut (material removal)"]
    assert seconds["cut (material removal)"] == 0.0
    for stage in measured:
        assert seconds[stage] > 0.0, stage  # every call costs profiled time
    # Disjoint stages: together no more than the run (1e-9 relative: float sums).
    assert sum(seconds.values()) <= figures["run_s"] * (1 + 1e-9)
    text = format_stages(figures)
    rows = [line.strip() for line in text.splitlines()[1:]]
    assert [r.split("  ")[0] for r in rows[: len(measured)]] == measured
    assert rows[len(measured)].startswith("the rest")
    assert rows[-1] == "(not in this run: cut (material removal))"
