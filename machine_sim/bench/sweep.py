"""``python -m machine_sim.bench sweep``: sweeps on three executors, median of 3 runs each.

Two sweeps, each on a local pool of 1 process, a local pool of 2 and a 2-worker Dask
``LocalCluster`` on 127.0.0.1, each run into a fresh results directory and timed end to end
(reading the file, starting the workers, every case, writing rows and the summary):

* **machine**: 16 cases on the machine (``scenarios/machine_bicubic_mi.toml``: linear CI and
  MI at n = 4 … 11, feed timing, ruckig, MuJoCo servos, errors), 0.5-2 s each;
* **geometry**: 36 cases of the paper's bicubic patch (linear and quadratic CI, linear to
  quartic MI; n = 6, 8, … 16) with dense sampling, 0.05-0.6 s each: about 7 s on one
  worker, as the first 24 of them took before the dense search was made twice as fast, so
  that starting the workers and writing the summary stay the small parts of the sweep they
  are in a real one.

Runs are interleaved (round r runs every executor once, in alternating order), so a noisy
neighbour slows all alike, and the median of 3 is printed with the spread. "case s" is the sum
of the cases' own times: if the wall time of 2 workers is more than half of 1 worker's while
its case time is the same, the loss is in starting the workers and handing out the cases; if
the case time grows, the workers run the cases slower.

Targets (issue 15), on a 2-core machine: 2 workers at least 1.85x as fast as 1, Dask within
1.15x of the local pool of 2; and the machine cases a minute on 2 workers.
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from machine_sim.sweep import load_sweep, open_executor, run_sweep
from machine_sim.table import SCENARIO_DIR

_GEOMETRY = """\
name = "bench_sweep_geometry"
base = "{scenarios}/paper_bicubic.toml"
stage = "geometry"

[set]
toolpath.samples = "{samples}"

[parameters]
n = {n}
method = ["ci", "mi"]
order = [2, 3, 4, 5]
"""

_MACHINE = """\
name = "bench_sweep_machine"
base = "{scenarios}/machine_bicubic_mi.toml"
stage = "machine"

[parameters]
n = {n}
method = ["ci", "mi"]
"""

_EXECUTORS: list[tuple[str, int, str | None]] = [
    ("local pool, 1 worker", 1, None),
    ("local pool, 2 workers", 2, None),
    ("Dask LocalCluster, 2 workers", 2, "local"),
]
TARGET_TWO = 1.85
TARGET_DASK = 1.15
# One sweep run: wall s, the cases' own s, the cases, the summary's s after the last case.
_Run = tuple[float, float, int, float]


def _time(path: Path, out: Path, workers: int, dask: str | None) -> _Run:
    """Wall seconds of one sweep run, the sum of its cases' own seconds, its cases, and the
    seconds of its plots and summary after the last case."""
    t0 = time.perf_counter()
    o = run_sweep(path, out, workers=workers, dask=dask, quiet=True, log=lambda _: None)
    wall = time.perf_counter() - t0
    if o.failed or o.lost or len(o.rows) != len(o.sweep.cases):
        raise RuntimeError(f"benchmark sweep did not finish cleanly: {o.failed} {o.lost}")
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    return wall, sum(r["wall_s"] for r in rows), len(rows), o.summary_s


def _measure(
    text: str, tmp: Path, executors: list[tuple[str, int, str | None]], rounds: int
) -> dict[str, list[_Run]]:
    path = tmp / f"{len(list(tmp.iterdir()))}.toml"
    path.write_text(text)
    # Untimed: start the forkserver every executor's workers fork from (once per process: it
    # imports the pipeline and warms the first sweep's stage, whose kernels include most of
    # the other's), so no timed run pays for it. Where Dask is timed, through a 1-worker
    # cluster, so the server has distributed imported too, as a Dask sweep's own server has.
    dask = "local" if any(d for _, _, d in executors) else None
    with open_executor(1, dask, load_sweep(path).stage):
        pass
    runs: dict[str, list[_Run]] = {label: [] for label, _, _ in executors}
    for r in range(rounds):
        for label, workers, dask in executors if r % 2 == 0 else executors[::-1]:
            out = tmp / f"{path.stem}_{r}_{workers}_{dask}"
            runs[label].append(_time(path, out, workers, dask))
    return runs


def _median(runs: list[_Run], k: int) -> float:
    return statistics.median(r[k] for r in runs)


def _report(title: str, runs: dict[str, list[_Run]], machine: bool) -> None:
    n_runs = len(next(iter(runs.values())))
    cases = next(iter(runs.values()))[0][2]
    print(f"{title}: {cases} cases, median of {n_runs} run(s)")
    print(
        f"  {'executor':<30}{'wall s':>9}{'spread':>14}{'case s':>9}{'summary s':>11}"
        f"{'speed-up':>10}"
    )
    one = _median(runs["local pool, 1 worker"], 0)
    for label, rs in runs.items():
        walls = [r[0] for r in rs]
        spread = f"{min(walls):.2f}-{max(walls):.2f}"
        wall = _median(rs, 0)
        print(
            f"  {label:<30}{wall:9.2f}{spread:>14}{_median(rs, 1):9.2f}{_median(rs, 3):11.2f}"
            f"{one / wall:9.2f}x"
        )
    two = _median(runs["local pool, 2 workers"], 0)
    verdict = "met" if one / two >= TARGET_TWO else "NOT met"
    print(f"  2 workers against 1: {one / two:.2f}x (target >= {TARGET_TWO}x: {verdict})")
    # Without the plots and summary, written once after the last case by the parent.
    one_c = statistics.median(r[0] - r[3] for r in runs["local pool, 1 worker"])
    two_c = statistics.median(r[0] - r[3] for r in runs["local pool, 2 workers"])
    print(f"  the same without the summary after the last case: {one_c / two_c:.2f}x")
    if "Dask LocalCluster, 2 workers" in runs:
        ratio = _median(runs["Dask LocalCluster, 2 workers"], 0) / two
        verdict = "met" if ratio <= TARGET_DASK else "NOT met"
        print(
            f"  Dask against the local pool of 2: {ratio:.2f}x its time, cluster start "
            f"included (target <= {TARGET_DASK}x: {verdict})"
        )
    if machine:
        print(f"  machine cases a minute on 2 workers: {60.0 * cases / two:.1f}")


def run(quick: bool = False) -> int:
    try:
        import distributed  # noqa: F401, PLC0415

        executors = _EXECUTORS
    except ImportError:
        executors = _EXECUTORS[:2]
        print("Dask: not installed (pip install 'machine-sim[dask]'); skipped")
    rounds = 1 if quick else 3
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"load average before: {load:.2f}"
        f"{'; --quick: one run each, ratios not meaningful' if quick else ''}"
    )
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        machine = _MACHINE.format(
            scenarios=SCENARIO_DIR, n="[4, 5]" if quick else "[4, 5, 6, 7, 8, 9, 10, 11]"
        )
        _report("machine sweep", _measure(machine, tmp, executors, rounds), machine=True)
        geometry = _GEOMETRY.format(
            scenarios=SCENARIO_DIR,
            samples="paper" if quick else "dense",
            n="[5, 7]" if quick else "[6, 8, 10, 12, 14, 16]",
        )
        _report("geometry sweep", _measure(geometry, tmp, executors, rounds), machine=False)
    print(
        "  case s: the sum of the cases' own times; wall includes starting the workers; "
        "summary s: the plots and summary files, written after the last case."
    )
    return 0
