"""Where a scenario run spends its time, stage by stage (issue 15's first step).

`stage_breakdown` runs the scenario once under `cProfile` and reads each stage's cumulative
time from the functions of the pipeline (`machine_sim.run.run_scenario`) that are the stages,
in its order: the machine (model and limits), the path (read, interpolated, posed), the feed
timing, the link moves between passes, each window's commands evaluated from the plan, the jerk
limits (ruckig), the servo simulation (MuJoCo), the stretch's signals and its errors, the sinks
(statistics, arrays, recording), the cut, the report's statistics and the report.

Each stage names its functions by module and qualified name (`Stage`); they are looked up
before the run, so a stage whose function is gone fails at once instead of printing 0 s, and
a stage the run did not go through (a cut without a ``[stock]``) is not printed. The stages
are disjoint: a stage nested in another is taken out of it (``without``), or read only from
its one caller (``called_from``). The profiler slows pure-Python code more than compiled
code, so the shares are what to read, not the absolute times.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import inspect
import pstats
from typing import Any, NamedTuple

from machine_sim._paths import SCENARIO_DIR
from machine_sim.run import run_scenario
from machine_sim.scenario import Scenario, load_scenario

__all__ = ["STAGES", "Stage", "format_stages", "main", "profile_key", "stage_breakdown"]

# A profile's key of a function: its file, first line and name (what `cProfile` records).
Key = tuple[str, int, str]


class Stage(NamedTuple):
    """A stage's functions (``"module:Qualified.name"``), summed; ``called_from``: only the
    calls from that function count (the others are inside another stage); ``without``: the
    stages nested in this one, their time taken out of it."""

    functions: tuple[str, ...]
    called_from: str | None = None
    without: tuple[str, ...] = ()


STAGES: dict[str, Stage] = {
    "machine (model, limits)": Stage(("machine_sim.run:_scenario_machine",)),
    "path (read, interpolation, poses)": Stage(("machine_sim.run_path:build_path",)),
    "feed timing and schedule": Stage(("machine_sim.run_timing:time_passes",)),
    "link moves between passes": Stage(("machine_sim.blocks:run_blocks",)),
    # ruckig's look-ahead reads the next window's commands too: inside its own stage.
    "window commands (from the plan)": Stage(
        ("machine_sim.window:BlockCommand.take",), called_from="machine_sim.window:produce_block"
    ),
    "jerk limits (ruckig)": Stage(("machine_sim.control.jerk_limit:jerk_limited_window",)),
    "servo simulation (MuJoCo)": Stage(("machine_sim.control.servo:simulate",)),
    "signals (jerk, effort)": Stage(("machine_sim.window:_stretch",), without=("errors",)),
    "errors": Stage(("machine_sim.run:_StretchErrors.__call__",)),
    "sinks (statistics, arrays, recording)": Stage(
        (
            "machine_sim.window:KeepSignals.window",
            "machine_sim.window:SummarySink.window",
            "machine_sim.evaluate.arrays:ParquetRows.window",
            "machine_sim.evaluate.recording_stream:RecordingSink.window",
        )
    ),
    "cut (material removal)": Stage(("machine_sim.evaluate.cut:cut_run",)),
    "report statistics": Stage(
        ("machine_sim.run:_whole_parts", "machine_sim.window:SummarySink.parts")
    ),
    "report": Stage(("machine_sim.run_report:run_report",)),
}
_RUN = "machine_sim.run:run_scenario"


def profile_key(name: str) -> Key:
    """The profile's key of ``"module:Qualified.name"``; a name that is not a function of
    the package (a stage left behind by a refactoring) raises `LookupError`."""
    module_name, _, qualname = name.partition(":")
    obj: Any = importlib.import_module(module_name)
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise LookupError(f"stage function {name}: {module_name} has no {qualname}")
    code = getattr(inspect.unwrap(obj), "__code__", None)
    if code is None:
        raise LookupError(f"stage function {name}: not a Python function")
    return code.co_filename, code.co_firstlineno, code.co_name


def _seconds(stats: dict[Key, Any], stage: Stage) -> tuple[float, bool]:
    """A stage's cumulative seconds before ``without``, and whether the run called it."""
    total, called = 0.0, False
    caller = None if stage.called_from is None else profile_key(stage.called_from)
    for name in stage.functions:
        entry = stats.get(profile_key(name))
        if entry is None:
            continue
        if caller is None:
            total += entry[3]
            called = True
        elif caller in entry[4]:  # the edge from that caller: (calls, primitive calls, tt, ct)
            total += entry[4][caller][3]
            called = True
    return total, called


def stage_breakdown(scenario: Scenario) -> dict[str, Any]:
    """Seconds per stage (profiled) and the whole run's, for one run: ``seconds`` has every
    stage (0 where not run), ``measured`` the stages the run went through, in order."""
    for stage in STAGES.values():  # a stale stage fails here, before the run
        for name in (*stage.functions, *filter(None, [stage.called_from])):
            profile_key(name)
    profile = cProfile.Profile()
    profile.enable()
    run_scenario(scenario, progress=False)
    profile.disable()
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    raw = {name: _seconds(stats, stage) for name, stage in STAGES.items()}
    seconds = {
        name: raw[name][0] - sum(raw[inner][0] for inner in stage.without)
        for name, stage in STAGES.items()
    }
    run = stats.get(profile_key(_RUN))
    return {
        "seconds": seconds,
        "measured": [name for name in STAGES if raw[name][1]],
        "run_s": 0.0 if run is None else float(run[3]),
    }


def format_stages(figures: dict[str, Any]) -> str:
    """The breakdown as a table of seconds and shares of the run: the stages the run went
    through, then the rest (the run's own lines, forward kinematics of the references)."""
    run_s = figures["run_s"] or 1.0
    rows = ["stages of one run (profiled; read the shares):"]
    measured = figures["measured"]
    for stage in measured:
        s = figures["seconds"][stage]
        rows.append(f"  {stage:<38} {s:8.3f} s   {100 * s / run_s:5.1f} %")
    rest = run_s - sum(figures["seconds"][stage] for stage in measured)
    rows.append(f"  {'the rest':<38} {rest:8.3f} s   {100 * rest / run_s:5.1f} %")
    skipped = [stage for stage in figures["seconds"] if stage not in measured]
    if skipped:
        rows.append(f"  (not in this run: {', '.join(skipped)})")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """``python -m machine_sim.bench.run_stages [SCENARIO]``: the breakdown of one run (by
    default `machine_sim.bench.run`'s scenario), after a first run that pays for first calls."""
    parser = argparse.ArgumentParser(prog="python -m machine_sim.bench.run_stages")
    parser.add_argument(
        "scenario", nargs="?", default=str(SCENARIO_DIR / "machine_bicubic_mi.toml")
    )
    scenario = load_scenario(parser.parse_args(argv).scenario)
    stage_breakdown(scenario)
    print(f"{scenario.name}: " + format_stages(stage_breakdown(scenario)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
