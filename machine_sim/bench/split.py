"""``python -m machine_sim.bench split`` (and the end of ``bench long``): a long program split
over workers (issue 25 item 3, `machine_sim.split`).

The long-program generator's 15-minute program (seed 1; ``--quick``: 3 minutes) runs in mode
tcp, report only, each in a fresh process (`machine_sim.bench.long_child`): sequential, split
on a process pool of 1 and of 2 workers, and on a Dask LocalCluster of 2. Printed, each
against its baseline in this run: the 2 workers' speed against 1 worker's (target >= 1.8x),
Dask's time against the pool's (target within 1.15x), and the planner's share of the
sequential run: were it serial, with a share p the 2 workers' ratio could not pass
1 / (p + (1 - p) / 2); a program longer than a plan window is planned on the workers too.
``bench long`` runs the same on the 2-hour program, the issue's own target (about 12 minutes:
its sequential run is the one ``bench long`` made already); ``bench split`` alone does not.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from machine_sim.bench.long_child import run_child
from machine_sim.programs.standard import long_finishing_program

MINUTES = 15.0


def _child(program: Path, *extra: str) -> dict[str, Any]:
    return run_child(program, keep=False, extra=extra)


def section(program: Path, minutes: float, sequential: dict[str, Any] | None = None) -> None:
    """Print the split's figures for ``program`` (the generator's ``minutes`` one;
    ``sequential``: its sequential run, made already)."""
    runs = {
        "sequential": sequential or _child(program),
        "pool of 1": _child(program, "--workers", "1"),
        "pool of 2": _child(program, "--workers", "2"),
        "Dask local 2": _child(program, "--dask", "local", "--workers", "2"),
    }
    seq = runs["sequential"]
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(
        f"the generator's {minutes:g}-minute program (seed 1, mode tcp, report only), split "
        f"over workers; {os.cpu_count()} cores, load average "
        f"{load} after the runs (other work on the cores lowers the 2-worker ratio):"
    )
    for label, got in runs.items():
        split = got.get("split") or {}
        how = (
            f"; {split['windows']} windows ({split['split_points_at_rest']} split at rest, "
            f"{split['split_points_moving']} moving), run-in {split['run_in_cycles']} cycles, "
            f"workers busy {split['worker_wall_s']:.1f} s; here: split points "
            f"{split['plan_s']:.1f} s, commands {split['command_s']:.1f} s"
            if split
            else ""
        )
        print(
            f"  {label:<13} {got['wall_s']:7.1f} s wall ({got['machine_s'] / got['wall_s']:.1f}x "
            f"real time), follow stage {got['follow_s']:.1f} s{how}"
        )
    serial = (seq["wall_s"] - seq["follow_s"]) / seq["wall_s"]
    ceiling = 1.0 / (serial + (1.0 - serial) / 2.0)
    one, two, dask = runs["pool of 1"], runs["pool of 2"], runs["Dask local 2"]
    print(
        f"  planner and path: {serial:.1%} of the sequential run's wall time: were they serial, "
        f"a 2-worker ratio could not pass {ceiling:.2f}x (a program longer than a plan window "
        "is planned on the workers too, `machine_sim.split.plan_on`; the path and the joins "
        "stay here)"
    )
    print(
        f"  2 workers against 1: {one['wall_s'] / two['wall_s']:.2f}x faster (target >= 1.8x); "
        f"the follow stage alone {one['follow_s'] / two['follow_s']:.2f}x"
    )
    print(f"  1 worker against sequential: {seq['wall_s'] / one['wall_s']:.2f}x")
    print(
        f"  Dask local 2 against the pool of 2: {dask['wall_s'] / two['wall_s']:.2f}x the time "
        "(target within 1.15x)"
    )


def run(quick: bool = False) -> int:
    minutes = 3.0 if quick else MINUTES
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"long_{minutes:g}.ngc"
        path.write_text(long_finishing_program(minutes, seed=1))
        section(path, minutes)
    return 0
