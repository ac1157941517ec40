"""Benchmark helper: many more generated programs than CI runs, each read, built and planned.

`machine_sim.programs.generate.property_program` for seeds the CI test does not use (from 1 000
on), in mode tcp, through the path a run takes before its servo loop (`run.build_path`,
`run.time_passes`). Counted: programs that end in a timed result, in a clear error (a
`MachineSimError` or `G4Error` naming the line or move, as the command prints it, exit 1 or 2)
and in anything else (a traceback: the target is none). CPU seconds per program are printed
for reference, and the first five errors.

Then the other modes (axis, vector, mi) on other seeds, each program within a budget of
`_BUDGET_S` of wall time: counted as above, and besides those over the budget and those whose
cycle is more than `_SLOW` times the planner's own velocity-and-acceleration bound (a plan
the rounds lowered far below what the limits allow), with the slowest three named.
"""

from __future__ import annotations

import re
import signal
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
OTHER_FIRST_SEED = 2000
_OTHER_MODES = ("axis", "vector", "mi")
_BUDGET_S = 30
_SLOW = 5.0


class _OverBudget(BaseException):  # not an Exception: `_planned` lets it through
    pass


def _alarm(signum: int, frame: object) -> None:
    raise _OverBudget


def _planned(
    seed: int, mode: str, machine, tmp: str, *, lower_bound: bool
) -> tuple[str, float, str]:
    """(outcome, cycle / bound, message) of one generated program read, built and planned in
    ``mode``: "result", "clear error" (naming the line or move), "unclear error" or
    "traceback"; the ratio NaN without ``lower_bound`` or a result."""
    file = Path(tmp) / f"seed{seed}_{mode}.ngc"
    file.write_text(property_program(seed))
    scenario = parse_scenario({"program": {"path": str(file), "mode": mode}}, str(file))
    try:
        path, _, _ = build_path(scenario, machine)
        assert isinstance(path, ProgramPath)
        timed = time_passes(scenario, path, path.poses.machine, _DT_S, lower_bound=lower_bound)
    except (MachineSimError, G4Error) as exc:
        clear = _NAMES_A_LINE.search(str(exc)) is not None
        return ("clear error" if clear else "unclear error"), float("nan"), str(exc)
    except Exception:
        return "traceback", float("nan"), traceback.format_exc(limit=3)
    if not lower_bound:
        return "result", float("nan"), ""
    cycle = sum(tp.cycle_time_s for tp in timed)
    bound = sum(tp.cycle_time_lower_bound_s for tp in timed)
    return "result", cycle / max(bound, 1e-9), ""


def _other_mode(seed: int, mode: str, machine, tmp: str) -> tuple[str, float, float, str]:
    """(outcome, wall s, cycle / bound, message) of one program in ``mode`` within the budget
    (`_planned`, or "over budget")."""
    t0 = time.perf_counter()
    signal.alarm(_BUDGET_S)
    try:
        outcome, ratio, message = _planned(seed, mode, machine, tmp, lower_bound=True)
    except _OverBudget:
        outcome, ratio, message = "over budget", float("nan"), ""
    finally:
        signal.alarm(0)
    return outcome, time.perf_counter() - t0, ratio, message


def _run_other_modes(quick: bool, machine) -> None:
    n = 20 if quick else 100
    last = OTHER_FIRST_SEED + n - 1
    if not hasattr(signal, "SIGALRM"):
        print("  (the other modes need SIGALRM for their budget: skipped)")
        return
    previous = signal.signal(signal.SIGALRM, _alarm)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for mode in _OTHER_MODES:
                counts = dict.fromkeys(
                    ("result", "clear error", "unclear error", "traceback", "over budget"), 0
                )
                slow, rows, bad = 0, [], []
                for seed in range(OTHER_FIRST_SEED, last + 1):
                    outcome, wall, ratio, message = _other_mode(seed, mode, machine, tmp)
                    counts[outcome] += 1
                    slow += int(outcome == "result" and ratio > _SLOW)
                    rows.append((wall, seed, outcome, ratio))
                    if outcome in ("unclear error", "traceback"):
                        bad.append(f"seed {seed}: {message}")
                print(
                    f"generated programs (mode {mode}, seeds {OTHER_FIRST_SEED} to {last}, "
                    f"{_BUDGET_S} s each):"
                )
                print(
                    "  "
                    + ", ".join(f"{k} {v}" for k, v in counts.items())
                    + f", cycle over {_SLOW:g}x its bound {slow}"
                    + " (targets: no traceback, none over budget)"
                )
                slowest = sorted(rows, reverse=True)[:3]
                print(
                    "  slowest: "
                    + ", ".join(
                        f"seed {s} {w:.1f} s ({o}, {r:.2f}x bound)" for w, s, o, r in slowest
                    )
                )
                for line in bad[:3]:
                    print("  " + line.replace("\n", "\n  "))
    finally:
        signal.signal(signal.SIGALRM, previous)


def run(quick: bool = False) -> None:
    n = 100 if quick else 1000
    machine = load_machine()
    counts = {"result": 0, "clear error": 0, "unclear error": 0, "traceback": 0}
    first_bad: list[str] = []
    cpu0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(FIRST_SEED, FIRST_SEED + n):
            outcome, _, message = _planned(seed, "tcp", machine, tmp, lower_bound=False)
            counts[outcome] += 1
            if outcome != "result":
                first_bad.append(f"seed {seed}: {message}")
    cpu = time.process_time() - cpu0
    print(f"generated programs (mode tcp, seeds {FIRST_SEED} to {FIRST_SEED + n - 1}):")
    print("  " + ", ".join(f"{k} {v}" for k, v in counts.items()) + " (target: no traceback)")
    print(f"  {cpu / n:.2f} s CPU a program")
    for line in first_bad[:5]:  # errors of either kind, then tracebacks, as they came
        print("  " + line.replace("\n", "\n  "))
    _run_other_modes(quick, machine)
