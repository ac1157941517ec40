"""Benchmark helper: programs blended within their G64 P against the same programs in exact stops.

For each program (``five_axis_demo.ngc`` and a long generated finishing program,
`machine_sim.programs.generate.finishing_program`, both under G64 P0.01) in mode ``tcp``, on the
AC trunnion and on its LinuxCNC-like limits preset (``trunnion_ac_linuxcnc``), the planner's
cycle (the scheduled passes, without the servo loop: the cycle is the command's) is printed
against:

* the programmed time (its F words; rapids at each axis's velocity limit): at most 1.10x where
  the limits allow the programmed feed (issue 23);
* the same program with every corner an exact stop (``[program] exact_stops``): the speed-up;
* the largest ratio of the command to any joint limit (velocity, acceleration, jerk by finite
  differences, `machine_sim.control.feasibility.limit_ratios`): at most 1 + 1e-6.

Both runs are planned in the same process, one after the other, so the ratios hold on a shared
machine; the seconds are for reference.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from machine_sim._paths import REPO_ROOT
from machine_sim.control.feasibility import limit_ratios
from machine_sim.control.timing import Limits
from machine_sim.machine.model import load_machine
from machine_sim.programs import ProgramPath, programmed_time
from machine_sim.programs.generate import finishing_program
from machine_sim.run import build_path, model_path, time_passes
from machine_sim.scenario import parse_scenario

__all__ = ["MACHINES", "plan_program", "run"]

MACHINES = ("trunnion_ac", "trunnion_ac_linuxcnc")
DEMO = REPO_ROOT / "scenarios" / "programs" / "five_axis_demo.ngc"
_DT_S = 1e-3


def plan_program(file: Path, model: str, *, exact_stops: bool) -> dict[str, Any]:
    """The program in mode tcp on ``model``, planned: cycle, programmed time, the largest
    ratio to a joint limit, corners blended and kept, and the planning's wall time."""
    program: dict[str, Any] = {"path": str(file), "mode": "tcp"}
    if exact_stops:
        program["exact_stops"] = True
    scenario = parse_scenario({"program": program, "machine": {"model": model}}, str(file))
    machine = load_machine(model_path(model, str(file)))
    t0 = time.perf_counter()
    path, _, _ = build_path(scenario, machine)
    assert isinstance(path, ProgramPath)  # a [program] scenario
    held = path.poses.machine
    timed = time_passes(scenario, path, held, _DT_S, lower_bound=False)
    wall = time.perf_counter() - t0
    lim = Limits.of(held, (1.0, 1.0, 1.0)).as_tuple()
    ratio = max(float(limit_ratios(tp.q, tp.qd, tp.qdd, _DT_S, lim).ratio.max()) for tp in timed)
    reason = getattr(path, "corner_reason", None)  # PA's blending: "" where a corner blends
    blended = None if reason is None else int(np.count_nonzero(np.asarray(reason) == ""))
    return {
        "cycle_s": float(sum(tp.cycle_time_s for tp in timed)),
        "programmed_s": float(programmed_time(path.poses).total_s),
        "max_ratio": ratio,
        "corners_blended": blended,
        "wall_s": wall,
    }


def run(quick: bool = False) -> None:
    text = finishing_program(500 if quick else 5000, seed=0)
    n_moves = text.count("\nG1 X")  # whole rows: a few more than asked
    print(f"blending (mode tcp, planner's cycle; finishing program of {n_moves} moves):")
    print(
        f"  {'program':<16} {'machine':<21} {'programmed':>10} {'exact':>9} {'blended':>9} "
        f"{'bl/prog':>7} {'speed-up':>8} {'max ratio':>12} {'blended':>8}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        with_long = Path(tmp) / "finishing.ngc"
        with_long.write_text(text)
        for label, file in (("five_axis_demo", DEMO), (f"finishing {n_moves}", with_long)):
            for model in MACHINES:
                exact = plan_program(file, model, exact_stops=True)
                blend = plan_program(file, model, exact_stops=False)
                ratio = max(exact["max_ratio"], blend["max_ratio"])
                print(
                    f"  {label:<16} {model:<21} {blend['programmed_s']:>9.2f}s "
                    f"{exact['cycle_s']:>8.2f}s {blend['cycle_s']:>8.2f}s "
                    f"{blend['cycle_s'] / blend['programmed_s']:>6.3f}x "
                    f"{exact['cycle_s'] / blend['cycle_s']:>7.2f}x {ratio:>12.9f} "
                    f"{blend['corners_blended']!s:>8}",
                    flush=True,
                )
    print("  targets: bl/prog <= 1.10 where the limits allow the programmed feed;")
    print("           max ratio <= 1 + 1e-6 (every joint within velocity, acceleration, jerk)")
