"""Where a scenario run spends its time, stage by stage (issue 15's first step).

`stage_breakdown` runs the scenario once under `cProfile` and reads each stage's cumulative
time from the functions of `machine_sim.run` that are the stages: the path (interpolation and
precision poses), the feed timing (which includes the inverse kinematics of the schedule), the
blocks of commanded axes (IK of the timed path, links), the jerk limits (ruckig), the servo
simulation (MuJoCo), the signals and errors, and the report. The profiler slows pure-Python
code more than compiled code, so the shares are what to read, not the absolute times.
"""

from __future__ import annotations

import cProfile
import pstats
from typing import Any

from machine_sim.run import run_scenario
from machine_sim.scenario import Scenario

__all__ = ["STAGES", "format_stages", "stage_breakdown"]

# Stage name -> (module file suffix, function name) of the function that is the stage.
STAGES: dict[str, tuple[str, str]] = {
    "path (interpolation, poses)": ("machine_sim/run_path.py", "build_path"),
    "feed timing and schedule": ("machine_sim/run_timing.py", "time_passes"),
    "axis commands (IK, links)": ("machine_sim/run.py", "_blocks"),
    "jerk limits (ruckig)": ("machine_sim/control/jerk_limit.py", "jerk_limited_references"),
    "servo simulation (MuJoCo)": ("machine_sim/control/servo.py", "simulate"),
    "signals": ("machine_sim/run.py", "_signals"),
    "errors": ("machine_sim/evaluate/error_split.py", "split_errors"),
    "report": ("machine_sim/run_report.py", "run_report"),
}


def stage_breakdown(scenario: Scenario) -> dict[str, Any]:
    """Seconds per stage (profiled), their total and the whole run's, for one run."""
    profile = cProfile.Profile()
    profile.enable()
    run_scenario(scenario, progress=False)
    profile.disable()
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    seconds = dict.fromkeys(STAGES, 0.0)
    total = 0.0
    for (file, _line, name), (_cc, _nc, _tt, cumulative, _callers) in stats.items():
        if name == "run_scenario" and file.endswith("machine_sim/run.py"):
            total = max(total, cumulative)
        for stage, (suffix, function) in STAGES.items():
            if name == function and file.replace("\\", "/").endswith(suffix):
                seconds[stage] += cumulative
    return {"seconds": seconds, "run_s": total}


def format_stages(figures: dict[str, Any]) -> str:
    """The breakdown as a table of seconds and shares of the run."""
    run_s = figures["run_s"] or 1.0
    rows = ["stages of one run (profiled; read the shares):"]
    for stage, s in figures["seconds"].items():
        rows.append(f"  {stage:<30} {s:7.2f} s   {100 * s / run_s:5.1f} %")
    rest = run_s - sum(figures["seconds"].values())
    rows.append(f"  {'the rest':<30} {rest:7.2f} s   {100 * rest / run_s:5.1f} %")
    return "\n".join(rows)
