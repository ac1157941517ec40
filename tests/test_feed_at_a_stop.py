"""A move's F bounds its own intervals, not the last one of the move before a stop: the stop's
node holds the next move's F, and the planner once took it for the interval ending there too
(`_Planner._feed_speed`). After a stop a move at F0.6 then slowed the last fine interval of
the F600 move before it to 0.01 mm/s: this program took 233.4 s against a bound of 105.3 s;
property seed 1554 in mode axis, 39 000 s."""

from __future__ import annotations

import pytest

from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

# Blended corners (G64 P) put the planner in its program mode (the averaged feed); G61.1 ends
# move 3 in a stop; then F drops 1 000-fold.
PROGRAM = """G21 G90 G94 G17
G0 Z-300
M428
G0 X0 Y0 Z5 A0 C0
G64 P0.01
G1 X10 F600
G1 X20 Y1
G61.1
G1 X30 Y1
G64 P0.01
G1 X30.01 F0.6
G1 X30.02 Y1.01
M429
M30
"""


@pytest.mark.parametrize("mode", ["tcp", "axis", "vector"])
def test_a_slow_move_after_a_stop_does_not_slow_the_move_before(tmp_path, mode) -> None:
    file = tmp_path / "slow_after_stop.ngc"
    file.write_text(PROGRAM)
    scenario = parse_scenario({"program": {"path": str(file), "mode": mode}}, str(file))
    path, _, _ = build_path(scenario, load_machine())
    assert "" in set(path.corner_reason)  # some corner blends: the program mode's planner
    timed = time_passes(scenario, path, path.poses.machine, 1e-3, lower_bound=True)
    cycle = sum(tp.cycle_time_s for tp in timed)
    bound = sum(tp.cycle_time_lower_bound_s for tp in timed)
    # The two slow moves take 2.4 s at F0.6; the rest ~2.4 s.
    assert cycle <= 1.05 * bound, (cycle, bound)
