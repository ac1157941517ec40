"""Where lowering the plan leaves its worst excess where it was, or makes it worse (a path no
feed follows), the planner's rounds end in a clear InfeasibleScheduleError that says so.
Property seed 2116 in mode mi, whose tool axis crosses the pole within one move while C turns
775°, went from 1e4 to 7e5 times C's jerk limit in two rounds while the plan grew from 6 s to
an hour, and ran on for hours; seed 2092 held 7 414 times it while the plan grew from 58 s to
2 100 s."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim.control.feed import _diverged
from machine_sim.errors import InfeasibleScheduleError
from machine_sim.machine.model import load_machine
from machine_sim.programs.generate import property_program
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

DT_S = 1e-3


def _timed(seed: int, mode: str, tmp_path: Path):
    program = tmp_path / f"p{seed}.ngc"
    program.write_text(property_program(seed), encoding="utf-8")
    scenario = parse_scenario({"program": {"path": str(program), "mode": mode}}, str(program))
    path, _, _ = build_path(scenario, load_machine())
    return path, time_passes(scenario, path, path.poses.machine, DT_S)


def test_a_path_no_feed_follows_ends_in_a_clear_error(tmp_path: Path) -> None:
    """Seed 2116, mode mi: an InfeasibleScheduleError naming the line, the axis and how much
    the excess grew when the feed was lowered."""
    with pytest.raises(InfeasibleScheduleError) as caught:
        _timed(2116, "mi", tmp_path)
    error = caught.value
    assert error.grew is not None and error.grew >= 0.5
    assert error.axis == "C" and error.kind == "jerk"
    assert "line " in str(error) and "cannot follow this path at any feed" in str(error)


def test_divergence_is_the_same_excess_not_falling_in_place() -> None:
    """`_diverged`: the same axis and kind, within one σ, over 100 and at least half the last
    ratio; anything else is an ordinary round (a lowering that halves it or more)."""
    last = ((10, 4, 2, 7414.7), 6.915)
    assert _diverged((20, 4, 2, 7414.9), 6.915, last)  # seed 2092: not falling
    assert _diverged((20, 4, 2, 6e5), 6.5, last)  # grown
    assert not _diverged((20, 4, 2, 3000.0), 6.915, last)  # fell by more than half
    assert not _diverged((20, 3, 2, 7414.9), 6.915, last)  # another axis
    assert not _diverged((20, 4, 1, 7414.9), 6.915, last)  # another kind
    assert not _diverged((20, 4, 2, 7414.9), 8.0, last)  # elsewhere on the path
    assert not _diverged((20, 4, 2, 90.0), 6.915, ((10, 4, 2, 95.0), 6.915))  # under 100
