"""The executors a run's tasks go through: a local process pool or a Dask cluster.

`open_executor` is shared by the sweeps (`machine_sim.sweep.executors.run_sweep`) and by a
run split over workers (`machine_sim.split`). It imports neither, so both may use it.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
from collections.abc import Iterator

from machine_sim.errors import MachineSimError, ScenarioError

__all__ = ["STAGE_VARIABLE", "check_executor", "default_workers", "open_executor"]

STAGE_VARIABLE = "MACHINE_SIM_WARM_STAGE"
"""The environment variable naming the stage a worker warms (`machine_sim.sweep.warm`)."""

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
