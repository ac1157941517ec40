"""Benchmark helper: many more generated programs than CI runs, each read, built and planned.

`machine_sim.programs.generate.property_program` for seeds the CI test does not use (from 1 000
on), in mode tcp, through the path a run takes before its servo loop (`run.build_path`,
`run.time_passes`). Counted: programs that end in a timed result, in a clear error (a
`MachineSimError` or `G4Error` naming the line or move, as the command prints it, exit 1 or 2)
and in anything else (a traceback: the target is none). CPU seconds per program are printed
for reference, and the first five errors.
"""

from __future__ import annotations

import re
import tempfile
import time
import traceback
from pathlib import Path

from g4 import G4Error
from machine_sim.errors import MachineSimError
from machine_sim.machine.model import load_machine
from machine_sim.programs import ProgramPath
from machine_sim.programs.generate import property_program
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

__all__ = ["run"]

FIRST_SEED = 1000
_DT_S = 1e-3
_NAMES_A_LINE = re.compile(r"\bline \d+|\bmove \d+")


def run(quick: bool = False) -> None:
    n = 100 if quick else 1000
    machine = load_machine()
    counts = {"result": 0, "clear error": 0, "unclear error": 0, "traceback": 0}
    first_bad: list[str] = []
    cpu0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(FIRST_SEED, FIRST_SEED + n):
            file = Path(tmp) / f"seed{seed}.ngc"
            file.write_text(property_program(seed))
            scenario = parse_scenario({"program": {"path": str(file), "mode": "tcp"}}, str(file))
            try:
                path, _, _ = build_path(scenario, machine)
                assert isinstance(path, ProgramPath)
                time_passes(scenario, path, path.poses.machine, _DT_S, lower_bound=False)
                counts["result"] += 1
            except (MachineSimError, G4Error) as exc:
                clear = _NAMES_A_LINE.search(str(exc)) is not None
                counts["clear error" if clear else "unclear error"] += 1
                first_bad.append(f"seed {seed}: {exc}")
            except Exception:
                counts["traceback"] += 1
                first_bad.append(f"seed {seed}: {traceback.format_exc(limit=3)}")
    cpu = time.process_time() - cpu0
    print(f"generated programs (mode tcp, seeds {FIRST_SEED} to {FIRST_SEED + n - 1}):")
    print("  " + ", ".join(f"{k} {v}" for k, v in counts.items()) + " (target: no traceback)")
    print(f"  {cpu / n:.2f} s CPU a program")
    for line in first_bad[:5]:  # errors of either kind, then tracebacks, as they came
        print("  " + line.replace("\n", "\n  "))
