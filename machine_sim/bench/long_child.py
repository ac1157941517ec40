"""One program run for `machine_sim.bench.long`, in its own process: prints one JSON line
with its wall time, machine time and peak resident memory (and with ``--stages`` each
stage's seconds, from a profile of the run).

``python -m machine_sim.bench.long_child PROGRAM [--keep] [--stages] [--workers N] [--dask
local]``: mode tcp; with ``--keep`` every sample is kept (as a run with ``--arrays`` does), else
the report only; ``--workers`` / ``--dask`` split it (`machine_sim.split`). The line also
gives ``follow_s``, the wall time of the stages after the feed timing (the rest is the serial
planner and the path)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from machine_sim.bench._memory import peak_rss_bytes

# The stages' functions, by the module and name a profile shows them under.
_STAGES = {
    "path (read, blend)": ("run_path.py", "build_path"),
    "feed timing": ("run_timing.py", "time_passes"),
    "ruckig": ("jerk_limit.py", "jerk_limited_window"),
    "servo (MuJoCo)": ("servo.py", "simulate"),
    "errors": ("run.py", "errors"),
    "command windows": ("window.py", "take"),
    "report statistics": ("window.py", "window"),
}


def run_child(
    program: Path, *, keep: bool, stages: bool = False, extra: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Run this module on ``program`` in a fresh process (its peak memory its own) and return
    the figures it prints (``extra``: more ``machine-sim run`` flags, ``--workers 2``)."""
    command = [sys.executable, "-m", "machine_sim.bench.long_child", str(program)]
    command += ["--keep"] if keep else []
    command += ["--stages"] if stages else []
    command += list(extra)
    done = subprocess.run(command, check=True, capture_output=True, text=True)
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("program")
    parser.add_argument("--keep", action="store_true")
    parser.add_argument("--stages", action="store_true")
    parser.add_argument("--workers", type=int)
    parser.add_argument("--dask")
    args = parser.parse_args()
    from machine_sim import run as run_module  # noqa: PLC0415
    from machine_sim.run import run_scenario  # noqa: PLC0415
    from machine_sim.scenario import parse_scenario  # noqa: PLC0415
    from machine_sim.split import SplitSettings  # noqa: PLC0415

    split = None
    if args.workers or args.dask:
        split = SplitSettings(workers=args.workers, dask=args.dask)
    follow_s = [0.0]
    follow = run_module._follow

    def timed_follow(*a: Any, **k: Any) -> Any:
        t = time.perf_counter()
        try:
            return follow(*a, **k)
        finally:
            follow_s[0] += time.perf_counter() - t

    run_module._follow = timed_follow  # type: ignore[assignment]  # measured, not changed

    scenario = parse_scenario({"program": {"path": args.program, "mode": "tcp"}}, args.program)
    keep_for = ("--arrays",) if args.keep else ()
    t0 = time.perf_counter()
    if args.stages:
        import cProfile  # noqa: PLC0415
        import pstats  # noqa: PLC0415

        profile = cProfile.Profile()
        result = profile.runcall(run_scenario, scenario, keep_for=keep_for, split=split)
        wall = time.perf_counter() - t0
        stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
        stages: dict[str, float] = {}
        for (file, _, name), (_, _, _, cumulative, _) in stats.items():
            for stage, (module, function) in _STAGES.items():
                if file.endswith(module) and name == function:
                    stages[stage] = stages.get(stage, 0.0) + cumulative
        stages["other"] = max(0.0, wall - sum(stages.values()))
    else:
        result = run_scenario(scenario, keep_for=keep_for, split=split)
        wall = time.perf_counter() - t0
        stages = {}
    peak = peak_rss_bytes()  # this run's own (`_memory`: not the parent's, as ru_maxrss)
    report: dict[str, Any] = dict(result.report)
    out = {
        "wall_s": wall,
        "machine_s": float(report["cycle_time_s"]),
        "peak_bytes": peak,
        "samples": int(report["samples"]),
        "stages": stages,
        "follow_s": follow_s[0],
        "split": report.get("split"),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
