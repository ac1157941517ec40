"""Benchmark helper: programs blended within their G64 P against the same programs in exact stops.

For each program (``five_axis_demo.ngc``; a long generated finishing program,
`machine_sim.programs.generate.finishing_program`; a contour program of G1 sides and tangent
G3 corners, `machine_sim.programs.generate.contour_program`; and the long-program generator's
G93 zigzag raster of 2 minutes, `programs.standard.long_finishing_program`; all under G64
P0.01) in mode ``tcp``, on the
AC trunnion and on its LinuxCNC-like limits preset (``trunnion_ac_linuxcnc``), the planner's
cycle (the scheduled passes, without the servo loop: the cycle is the command's) is printed
against:

* the programmed time (``prog``): the feed moves at their F words, each rapid at the velocity
  limit of its slowest axis with no acceleration (`programs.programmed_time`, as the issue's
  figures count it). No axis can follow that (a rapid from rest at full speed), so it is
  printed again (``prog*``) with each rapid at its own joint-limited optimum, the
  time-optimal rest-to-rest motion under the velocity, acceleration and jerk limits that
  the planner runs it by (`control.rapid.rapid_sigma`), the feed moves as before. The cycle
  is printed against both (``bl/prog``, ``bl/prog*``), and the blended cycle's time in the
  feed moves (the samples whose path parameter lies in a G1, G2 or G3, their stops
  included) against their programmed time (``feed``): the issue's target, at most 1.10x
  where the limits allow the programmed feed. Whether they do is what ``bound`` says: the
  velocity-and-acceleration optimum without a jerk limit between the same stops
  (`feed.lower_bound_s`, the phase plane on the planner's fine nodes: not a strict bound,
  the S-curve's plan can come in a little below it); where it is well above ``prog*`` the
  joints cannot follow the F words;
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
from machine_sim.control.rapid import rapid_sigma
from machine_sim.control.timing import Limits
from machine_sim.machine.model import load_machine
from machine_sim.programs import ProgramPath, programmed_time
from machine_sim.programs.generate import contour_program, finishing_program
from machine_sim.programs.standard import long_finishing_program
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
    timed = time_passes(scenario, path, held, _DT_S, lower_bound=True)
    wall = time.perf_counter() - t0
    lim = Limits.of(held, (1.0, 1.0, 1.0)).as_tuple()
    ratio = max(float(limit_ratios(tp.q, tp.qd, tp.qdd, _DT_S, lim).ratio.max()) for tp in timed)
    reason = getattr(path, "corner_reason", None)  # PA's blending: "" where a corner blends
    blended = None if reason is None else int(np.count_nonzero(np.asarray(reason) == ""))
    programmed = programmed_time(path.poses)
    rapid = np.asarray(path.program.is_rapid)
    # Each rapid at its own joint-limited optimum (module docstring), in servo cycles.
    step = np.diff(path.poses.q, axis=0)[rapid]
    rapid_s = sum((len(rapid_sigma(1.0, q, lim, _DT_S)) - 1) * _DT_S for q in step)
    feed_moves_s = float(np.sum(programmed.time_s[~rapid]))
    # The cycle's samples in the feed moves (each sample's move by its path parameter).
    in_feed = sum(int(np.count_nonzero(~rapid[path.move_index(tp.sigma)])) for tp in timed)
    return {
        "cycle_s": float(sum(tp.cycle_time_s for tp in timed)),
        "programmed_s": float(programmed.total_s),
        "programmed_rapid_optimum_s": float(programmed.total_s - np.sum(programmed.time_s[rapid]))
        + rapid_s,
        "feed_moves_s": feed_moves_s,
        "cycle_feed_moves_s": in_feed * _DT_S,
        "bound_s": float(sum(tp.cycle_time_lower_bound_s for tp in timed)),
        "max_ratio": ratio,
        "corners_blended": blended,
        "wall_s": wall,
    }


def run(quick: bool = False) -> None:
    text = finishing_program(500 if quick else 5000, seed=0)
    n_moves = text.count("\nG1 X")  # whole rows: a few more than asked
    print(f"blending (mode tcp, planner's cycle; finishing program of {n_moves} moves):")
    print(
        f"  {'program':<16} {'machine':<21} {'prog':>8} {'prog*':>8} {'bound':>8} "
        f"{'exact':>8} {'blended':>8} {'bl/prog':>7} {'bl/prog*':>8} {'feed':>6} "
        f"{'speed-up':>8} {'max ratio':>12} {'blended':>8}"
    )
    n_loops = 6 if quick else 50
    with tempfile.TemporaryDirectory() as tmp:
        with_long = Path(tmp) / "finishing.ngc"
        with_long.write_text(text)
        contour = Path(tmp) / "contour.ngc"
        contour.write_text(contour_program(n_loops, seed=0))
        # The long-program generator's G93 zigzag (the shape of a real impeller's finishing
        # program: TCP, inverse time, rows joined by 90° step-overs).
        zigzag_min = 0.5 if quick else 2.0
        zigzag = Path(tmp) / "zigzag.ngc"
        zigzag.write_text(long_finishing_program(zigzag_min, seed=1))
        programs = (
            ("five_axis_demo", DEMO),
            (f"finishing {n_moves}", with_long),
            (f"contour {8 * n_loops + n_loops}", contour),
            (f"zigzag {zigzag_min:g} min", zigzag),
        )
        for label, file in programs:
            for model in MACHINES:
                exact = plan_program(file, model, exact_stops=True)
                blend = plan_program(file, model, exact_stops=False)
                ratio = max(exact["max_ratio"], blend["max_ratio"])
                print(
                    f"  {label:<16} {model:<21} {blend['programmed_s']:>7.2f}s "
                    f"{blend['programmed_rapid_optimum_s']:>7.2f}s {blend['bound_s']:>7.2f}s "
                    f"{exact['cycle_s']:>7.2f}s {blend['cycle_s']:>7.2f}s "
                    f"{blend['cycle_s'] / blend['programmed_s']:>6.3f}x "
                    f"{blend['cycle_s'] / blend['programmed_rapid_optimum_s']:>7.3f}x "
                    f"{blend['cycle_feed_moves_s'] / blend['feed_moves_s']:>5.3f}x "
                    f"{exact['cycle_s'] / blend['cycle_s']:>7.2f}x {ratio:>12.9f} "
                    f"{blend['corners_blended']!s:>8}",
                    flush=True,
                )
    print("  prog: rapids at the velocity limit, no acceleration; prog*: each rapid at its")
    print("        joint-limited optimum; bound: the velocity-and-acceleration optimum (no jerk)")
    print("  feed: the blended cycle's time in the feed moves against their programmed time")
    print("  targets: feed <= 1.10 where the limits allow the programmed feed (bound ~ prog*);")
    print("           max ratio <= 1 + 1e-6 (every joint within velocity, acceleration, jerk)")
