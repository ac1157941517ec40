"""``machine-sim sweep``: run a sweep file, print its slopes and failures, return the exit code.

Plain arguments in (the CLI owns argparse), lines on stdout, an exit code out.
"""

from __future__ import annotations

import time
from pathlib import Path

from machine_sim.sweep.executors import CaseFn, SweepOutcome, run_sweep
from machine_sim.sweep.worker import run_case

__all__ = ["main_sweep"]


def main_sweep(
    sweep_path: str | Path,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    fail_on_error: bool = False,
    quiet: bool = False,
    case_fn: CaseFn = run_case,
) -> int:
    """Run the sweep file ``sweep_path`` into ``out_dir`` (see `run_sweep`) and report it.

    Returns 0 when done; 1 with ``fail_on_error`` when a case failed, or when cases were lost
    with their worker (rerun to retry them). Bad input raises a `MachineSimError`
    (`ScenarioError` for the sweep file, `OutputPathError` for ``out_dir``), exit 2 on the
    command line. ``case_fn`` replaces `run_case` in tests."""
    t0 = time.perf_counter()
    o = run_sweep(sweep_path, out_dir, workers=workers, dask=dask, quiet=quiet, case_fn=case_fn)
    _print_outcome(o, time.perf_counter() - t0)
    if o.lost:
        print("some cases were lost with their worker; rerun the same command to retry them")
        return 1
    if o.failed and fail_on_error:
        return 1
    return 0


def _print_outcome(o: SweepOutcome, wall_s: float) -> None:
    for s in o.slopes:
        if s["p"] is not None:
            print(f"  {s['label']:<32} p = {s['p']:.2f}  (n = {s['n'][0]}..{s['n'][-1]})")
    for r in o.failed:
        first = "".join(str(r.get("error") or "").splitlines()[:1])
        print(f"  failed {r['case_id']} {r['label']} n={r['n']}: {first}")
    for cid, why in o.lost:
        print(f"  lost {cid}: {why}")
    print(
        f"{len(o.rows)} of {len(o.sweep.cases)} cases done ({o.ran} now, {o.resumed} before), "
        f"{len(o.failed)} failed, {len(o.lost)} lost, in {wall_s:.1f} s; "
        f"wrote {', '.join(str(f) for f in o.files)}"
    )
