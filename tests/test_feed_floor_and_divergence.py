"""Two ends of the planner's lowering rounds, on generated programs (`property_program`):

* the floor: a plan is lowered to at most 1 mm/min of the tip and 1 deg/min of the rotary
  axes. Property seed 2061 in mode vector turns C by degrees for micrometres of the tip near
  the pole; at the tip's floor alone C stayed 1.02 times over its velocity limit and the run
  ended in an InfeasibleScheduleError. It now gives a result within every limit.
* divergence: where lowering leaves the worst excess where it was, or makes it worse (a path
  no feed follows), the rounds end in a clear InfeasibleScheduleError that says so. Property
  seed 2116 in mode mi, whose tool axis crosses the pole within one move while C turns 775°,
  went from 1e4 to 7e5 times C's jerk limit in two rounds while the plan grew from 6 s to an
  hour, and ran on for hours.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.control.feed import _diverged
from machine_sim.errors import InfeasibleScheduleError
from machine_sim.machine.model import load_machine
from machine_sim.programs.generate import property_program
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

DT_S = 1e-3
LIMIT_RTOL = 1e-6  # the bound on the ratio to any joint limit


def _timed(seed: int, mode: str, tmp_path: Path):
    program = tmp_path / f"p{seed}.ngc"
    program.write_text(property_program(seed), encoding="utf-8")
    scenario = parse_scenario({"program": {"path": str(program), "mode": mode}}, str(program))
    path, _, _ = build_path(scenario, load_machine())
    return path, time_passes(scenario, path, path.poses.machine, DT_S)


def test_the_floor_holds_the_rotary_axes_too(tmp_path: Path) -> None:
    """Seed 2061, mode vector: a result, every joint within its limits by finite differences."""
    path, timed = _timed(2061, "vector", tmp_path)
    m = path.poses.machine
    for tp in timed:
        q = np.asarray(tp.q)
        for k, lim in ((1, m.velocity_max), (2, m.acceleration_max), (3, m.jerk_max)):
            assert (np.abs(np.diff(q, n=k, axis=0)) / DT_S**k / lim).max() <= 1.0 + LIMIT_RTOL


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
