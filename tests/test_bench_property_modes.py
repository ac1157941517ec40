"""The property benchmark's other modes: one generated program in each of modes axis, vector
and mi, planned within its budget, its cycle against the planner's own lower bound."""

from __future__ import annotations

import math

import pytest

from machine_sim.bench.program_property import OTHER_FIRST_SEED, _other_mode
from machine_sim.machine.model import load_machine


@pytest.mark.parametrize("mode", ["axis", "vector", "mi"])
def test_a_generated_program_in_another_mode_is_timed_against_its_bound(tmp_path, mode) -> None:
    outcome, wall_s, ratio, message = _other_mode(
        OTHER_FIRST_SEED, mode, load_machine(), str(tmp_path)
    )
    assert outcome == "result", message
    assert wall_s > 0.0
    # The bound is the velocity-and-acceleration optimum: no plan is faster (1e-9 of rounding).
    assert math.isfinite(ratio) and 1.0 - 1e-9 <= ratio <= 5.0, ratio
