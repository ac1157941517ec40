"""A feed move whose programmed feed is above an axis's velocity limit runs on a plateau at
that limit: the planner plans it at `RAPID_LIMIT_FRACTION` of the limit, so that the command
spline stays within it where the S-curve meets the plateau. Planned at the limit itself, a
62 mm G1 at F1500 against the LinuxCNC-like X limit of 20 mm/s came out 2-4e-6 over it at one
sample a round, each round's lowering moved that sample on by 34 cycles, and the program ended
in an InfeasibleScheduleError ("the velocity is 1 times its limit ... even at the floor feed")
when the rounds ran out."""

from __future__ import annotations

from pathlib import Path

from machine_sim.bench.program_blending import plan_program
from machine_sim.programs.generate import contour_program

LIMIT_RTOL = 1e-6  # the bound on the ratio to any joint limit


def test_a_side_above_the_velocity_limit_plans_within_it(tmp_path: Path) -> None:
    """Contour seed 0 (6 loops) with a dwell either side of each arc, so that each side is a
    segment of its own between stops, the other corners blended (G64 P0.01), at the
    LinuxCNC-like limits: a result, every joint within its limits, and a cycle within 1.25x
    the velocity-and-acceleration bound (94.85 s against 91.72 s when written)."""
    lines = []
    for line in contour_program(6, seed=0).splitlines():
        lines += ["G4 P0", line, "G4 P0"] if line.startswith(("G2", "G3")) else [line]
    program = tmp_path / "contour_dwells.ngc"
    program.write_text("\n".join(lines) + "\n", encoding="utf-8")
    planned = plan_program(program, "trunnion_ac_linuxcnc", exact_stops=False)
    assert planned["max_ratio"] <= 1.0 + LIMIT_RTOL
    assert planned["corners_blended"] >= 5
    assert planned["cycle_s"] <= 1.25 * planned["bound_s"]
