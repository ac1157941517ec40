"""Running a sweep: every case through one `concurrent.futures.Executor` code path.

Whatever runs the cases (a local `ProcessPoolExecutor`, an existing Dask cluster or a Dask
``LocalCluster`` on the loopback interface), `run_sweep` submits plain-data tasks, appends
each row to the `ResultFiles` as it arrives and writes the summary at the end. A case that
raises is written with its error (and not retried on resume); a case lost with its worker is
reported and retried by the next run; the rest go on.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from machine_sim.sweep.front import plot_front
from machine_sim.sweep.plots import plot_convergence, plot_servo
from machine_sim.sweep.pool import check_executor, default_workers, open_executor
from machine_sim.sweep.spec import Case, Sweep, load_sweep
from machine_sim.sweep.store import ResultFiles, check_out_dir
from machine_sim.sweep.summary import convergence_groups, write_summary
from machine_sim.sweep.worker import run_case

__all__ = [
    "CaseFn",
    "SweepOutcome",
    "check_executor",
    "default_workers",
    "open_executor",
    "run_sweep",
]

CaseFn = Callable[[dict[str, Any]], dict[str, Any]]
"""What a worker runs for one task (`run_case`); picklable, so a module-level function."""


@dataclass(frozen=True)
class SweepOutcome:
    """What a run did: counts, the rows of this sweep's cases, and the summary files."""

    sweep: Sweep
    ran: int = 0
    resumed: int = 0
    failed: tuple[dict[str, Any], ...] = ()
    lost: tuple[tuple[str, str], ...] = ()  # (case_id, why)
    rows: tuple[dict[str, Any], ...] = ()
    slopes: tuple[dict[str, Any], ...] = ()
    files: tuple[Path, ...] = ()
    summary_s: float = 0.0  # writing the plots and the summary after the last case


def _cost(case: Case) -> float:
    """A rough relative cost, to start the heaviest cases first (so the last to finish is a
    short one): pieces ∝ n², each of a cost that grows with the order."""
    p = case.params
    return float(p["n"]) ** 2 * p["order"]


def run_sweep(
    path: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    quiet: bool = False,
    case_fn: CaseFn = run_case,
    log: Callable[[str], None] = print,
) -> SweepOutcome:
    """Run every case of a sweep file not yet in ``out``, then write the summary files.

    Every input (the sweep file, the executor's options, the output directory) is checked
    before any case runs or any file is written. ``case_fn`` runs one task in a worker
    (default `run_case`); it must be picklable (a module-level function). KeyboardInterrupt
    stops the sweep with the files consistent."""
    sweep = load_sweep(path)
    check_executor(workers, dask)
    out = Path(out)
    check_out_dir(out)
    files = ResultFiles(out)
    try:
        for note in files.notes:
            log(note)
        todo = [c for c in sweep.cases if c.case_id not in files.rows]
        resumed = len(sweep.cases) - len(todo)
        _log_plan(sweep, resumed, files, log)
        ran = 0
        lost: list[tuple[str, str]] = []
        with contextlib.ExitStack() as stack:
            executor: cf.Executor | None = None
            if todo:
                executor, what = stack.enter_context(open_executor(workers, dask, sweep.stage))
                log(f"  running {len(todo)} on a {what}")
                ran, lost = _execute(executor, sweep, todo, files, resumed, quiet, case_fn, log)
            ids = {c.case_id for c in sweep.cases}
            rows = [r for cid, r in files.rows.items() if cid in ids]
            stale = len(files.rows) - len(rows)
            if stale:
                log(f"  {stale} rows in {files.jsonl} are not cases of this sweep; not summarised")
            summary_start = time.perf_counter()
            slopes = convergence_groups(sweep.stage, rows)
            plots = _draw_plots(executor, sweep, rows, slopes, out)
            written = [*plots, *write_summary(sweep, rows, slopes, out)]
            summary_s = time.perf_counter() - summary_start
    finally:
        files.close()
    return SweepOutcome(
        sweep,
        ran=ran,
        resumed=resumed,
        failed=tuple(r for r in rows if r.get("status") != "ok"),
        lost=tuple(lost),
        rows=tuple(rows),
        slopes=tuple(slopes),
        files=tuple(written),
        summary_s=summary_s,
    )


def _draw_plots(
    executor: cf.Executor | None,
    sweep: Sweep,
    rows: list[dict[str, Any]],
    slopes: list[dict[str, Any]],
    out: Path,
) -> list[Path]:
    """The summary's plots (convergence, and servo and front where the sweep has them),
    drawn at once in the executor's workers when one is open: they are idle after the last
    case, and their forkserver has matplotlib imported and its fonts loaded (`_PRELOAD`,
    `machine_sim.sweep.warm`). A plot a worker could not draw (it was lost, or the cluster
    lacks matplotlib) is drawn here instead, where its error, if it has one, is raised."""
    jobs: list[tuple[Callable[..., Path | None], tuple[Any, ...]]] = [
        (plot_front, (sweep, rows, out / "front.png")),
        (plot_convergence, (sweep, slopes, out / "convergence.png")),
        (plot_servo, (sweep, rows, out / "servo.png")),
    ]
    drawn: list[Path | None] = []
    if executor is None:
        drawn = [fn(*args) for fn, args in jobs]
    else:
        futures = [executor.submit(fn, *args) for fn, args in jobs]
        for fut, (fn, args) in zip(futures, jobs, strict=True):
            try:
                drawn.append(fut.result())
            except Exception:
                drawn.append(fn(*args))
    # The order the files are listed in: convergence first.
    convergence, front, servo = drawn[1], drawn[0], drawn[2]
    return [p for p in (convergence, servo, front) if p is not None]


def _log_plan(sweep: Sweep, resumed: int, files: ResultFiles, log: Callable[[str], None]) -> None:
    log(
        f"sweep {sweep.name} ({sweep.stage}): {len(sweep.cases)} cases, "
        f"{len(sweep.skipped)} skipped, {resumed} already in {files.jsonl}"
    )
    reasons: dict[str, int] = {}
    for s in sweep.skipped:
        reasons[s["reason"]] = reasons.get(s["reason"], 0) + 1
    for reason, count in reasons.items():
        log(f"  skipped {count}: {reason}")


def _execute(
    executor: cf.Executor,
    sweep: Sweep,
    todo: list[Case],
    files: ResultFiles,
    resumed: int,
    quiet: bool,
    case_fn: CaseFn,
    log: Callable[[str], None],
) -> tuple[int, list[tuple[str, str]]]:
    """Run ``todo`` on ``executor`` and append each row as it finishes; the number of rows
    written and the cases lost with their worker (retried on a rerun)."""
    from tqdm import tqdm  # noqa: PLC0415

    todo = sorted(todo, key=_cost, reverse=True)
    ran, failed = 0, 0
    lost: list[tuple[str, str]] = []
    futures = {executor.submit(case_fn, c.task(sweep)): c for c in todo}
    bar = tqdm(
        total=len(todo),
        unit="case",
        disable=quiet or not sys.stderr.isatty(),
        dynamic_ncols=True,
    )
    try:
        for fut in cf.as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:  # the worker, not the case: retried on a rerun
                lost.append((futures[fut].case_id, f"{type(exc).__name__}: {exc}"))
            else:
                files.append(row)
                ran += 1
                if row.get("status") != "ok":
                    failed += 1
                    bar.set_postfix(failed=failed)
            bar.update()
    except KeyboardInterrupt:
        bar.close()
        log(
            f"interrupted: {resumed + ran} of {len(sweep.cases)} cases are in "
            f"{files.jsonl}; rerun the same command to resume"
        )
        raise
    finally:
        for fut in futures:
            fut.cancel()
        bar.close()
    return ran, lost
