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
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from machine_sim.errors import MachineSimError, ScenarioError
from machine_sim.sweep.front import plot_front
from machine_sim.sweep.plots import plot_convergence, plot_servo
from machine_sim.sweep.spec import Case, Sweep, load_sweep
from machine_sim.sweep.store import ResultFiles, check_out_dir
from machine_sim.sweep.summary import convergence_groups, write_summary
from machine_sim.sweep.warm import STAGE_VARIABLE
from machine_sim.sweep.worker import run_case

__all__ = [
    "CaseFn",
    "SweepOutcome",
    "check_executor",
    "default_workers",
    "open_executor",
    "run_sweep",
]

# Each worker is one core's worth of work: numerical libraries that start a thread per core
# in every worker (OpenBLAS, OpenMP, MKL, numba's pool) would have the workers' threads
# compete for the same cores. Dask's nanny sets the first three for its workers already.
_ONE_THREAD = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}
# What a worker imports before its first case: numpy, scipy, MuJoCo, ruckig and the compiled
# kernels of the pipeline (about 1.5 s a worker), once in the forkserver instead.
_PRELOAD = [
    "machine_sim.evaluate.metrics",
    "machine_sim.geometry.toolpath",
    "machine_sim.run",
    "machine_sim.sweep.worker",
    "machine_sim.sweep.warm",  # a tiny case of the stage, run once there (`warm`)
]

CaseFn = Callable[[dict[str, Any]], dict[str, Any]]
"""What a worker runs for one task (`run_case`); picklable, so a module-level function."""
_DASK_SCHEMES = ("tcp://", "tls://", "ucx://", "inproc://")


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def check_executor(workers: int | None, dask: str | None) -> None:
    """The executor's options, checked before any work (and any file) is started."""
    if workers is not None and workers < 1:
        raise ScenarioError(f"--workers {workers}: expected a whole number >= 1")
    if dask is not None and dask != "local" and not dask.startswith(_DASK_SCHEMES):
        raise ScenarioError(f"--dask {dask!r}: expected 'local' or an address tcp://host:port")


@contextlib.contextmanager
def open_executor(
    workers: int | None, dask: str | None, stage: str = "", *, connect_timeout_s: float = 30.0
) -> Iterator[tuple[cf.Executor, str]]:
    """The executor every case goes through, and a description of it.

    * ``dask=None``: a local `ProcessPoolExecutor` of ``workers`` processes (default: the
      cores this process may use), started by forkserver so no thread of the parent (the
      progress bar's monitor) is forked.
    * ``dask="local"``: a Dask ``LocalCluster`` of ``workers`` single-threaded worker
      processes on 127.0.0.1, no dashboard; shut down on exit.
    * ``dask="tcp://host:port"``: an existing Dask scheduler; ``workers`` is not used.

    ``stage`` ("geometry", "machine"): the forkserver the local workers fork from runs a tiny
    case of it first (`machine_sim.sweep.warm`), if this process has not started one yet.
    ``connect_timeout_s``: how long to try an existing scheduler before giving up.
    """
    check_executor(workers, dask)
    n = workers or default_workers()
    if dask is None:
        with _process_pool(n, stage) as pool:
            yield pool, f"local process pool of {n}"
    else:
        with _dask(n, dask, stage, connect_timeout_s) as (executor, what):
            yield executor, what


@contextlib.contextmanager
def _worker_environment(stage: str) -> Iterator[None]:
    """`_ONE_THREAD` in the environment the workers start with (read by the libraries when
    a worker imports them), and the stage to warm; the parent's own environment as it was
    afterwards."""
    settings = {**_ONE_THREAD, STAGE_VARIABLE: stage}
    saved = {k: os.environ.get(k) for k in settings}
    os.environ.update(settings)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _process_pool(n: int, stage: str) -> Iterator[cf.Executor]:
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if ctx.get_start_method() == "forkserver":
        # Workers fork from a server that has imported the pipeline once, instead of each
        # importing it on its first case.
        ctx.set_forkserver_preload(_PRELOAD)
    with _worker_environment(stage):
        pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
        # Start the workers (and the forkserver) now, inside the environment.
        for f in [pool.submit(os.getpid) for _ in range(n)]:
            f.result()
    try:
        yield pool
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _dask_worker_config() -> dict[str, object]:
    """What a local Dask worker is told, against a worker's defaults that slowed the cases
    by 15-35 % on 2 cores (measured: the cases' own times, against the local pool's):

    * the statistical profiler (every thread's stack every 10 ms, holding the GIL) is off:
      it feeds the dashboard, which is off;
    * the event-loop tick (20 ms), the system monitor (500 ms) and the memory monitor
      (100 ms, in the worker and its nanny) wake every second or so instead: each wake-up
      takes the GIL or a core from the case;
    * the nanny does not put ``MALLOC_TRIM_THRESHOLD_=65536`` in the environment it starts
      the worker (or the forkserver) in: a fixed trim threshold also fixes glibc's mmap
      threshold, so every numpy temporary over 128 KiB is mapped and unmapped afresh, and a
      machine case ran 10-20 % slower with it (0.27-0.30 s against 0.24-0.25 s). It returns
      memory to the system sooner, which matters for workers holding gigabytes between
      tasks; a case holds tens of megabytes, and only while it runs;
    * the worker processes fork from the forkserver that has the pipeline imported
      (`_PRELOAD`), as the local pool's do (`_forkserver_for_dask`).
    """
    config: dict[str, object] = {
        "distributed.worker.profile.enabled": False,
        "distributed.admin.tick.interval": "2s",
        "distributed.admin.system-monitor.interval": "5s",
        "distributed.worker.memory.monitor-interval": "2s",
        # None unsets a variable of the nanny's pre-spawn environment (distributed's docs).
        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    }
    if "forkserver" in multiprocessing.get_all_start_methods():
        config["distributed.worker.multiprocessing-method"] = "forkserver"
    return config


def _forkserver_for_dask() -> None:
    """Within `_dask_worker_config`: the forkserver's preload is `_PRELOAD` and distributed.

    distributed sets the forkserver's preload itself the first time it asks for its start
    context (`distributed.utils.get_mp_context`: distributed and the packages it knows), over
    whatever was set before. The workers then forked from a server without the pipeline and
    each imported it and warmed its kernels on its own: a 2-worker cluster took about 1 s to
    start instead of 0.25 s. Asking for the context first and setting the preload after keeps
    ours (set_forkserver_preload only records the list until the server starts)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return
    try:
        from distributed.utils import get_mp_context  # noqa: PLC0415

        get_mp_context()
    except ImportError:  # a distributed without it: the start method is all it reads
        pass
    multiprocessing.get_context("forkserver").set_forkserver_preload([*_PRELOAD, "distributed"])


@contextlib.contextmanager
def _dask(
    n: int, dask: str, stage: str, connect_timeout_s: float = 30.0
) -> Iterator[tuple[cf.Executor, str]]:
    try:
        from distributed import Client, LocalCluster  # noqa: PLC0415
    except ImportError:
        raise MachineSimError(
            "--dask needs dask.distributed: pip install 'machine-sim[dask]'"
        ) from None
    from dask import config as dask_config  # noqa: PLC0415 (with distributed)

    cluster = None
    if dask == "local":
        with _worker_environment(stage), dask_config.set(_dask_worker_config()):
            _forkserver_for_dask()
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                preload=_PRELOAD,
            )
        client = Client(cluster)
        what = f"Dask LocalCluster of {n} on 127.0.0.1"
    else:
        try:
            client = Client(dask, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as exc:
            raise ScenarioError(
                f"--dask {dask}: cannot reach the scheduler within {connect_timeout_s:g} s: {exc}"
            ) from None
        n_workers = len(client.scheduler_info().get("workers", {}))
        what = f"Dask cluster at {dask} ({n_workers} workers)"
    # pure=False: a task is not hashed into a key (tokenising a plot's rows took 22 ms of the
    # parent's time a plot) and two equal tasks are two runs, as in the local pool.
    executor = client.get_executor(pure=False)
    try:
        yield executor, what
    finally:
        executor.shutdown(wait=False)
        client.close()
        if cluster is not None:
            cluster.close()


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
