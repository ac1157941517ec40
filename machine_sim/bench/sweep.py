"""``python -m machine_sim.bench sweep``: one 24-case geometry sweep on three executors.

The same sweep (the paper's bicubic patch; linear and quadratic CI, linear to quartic MI;
n = 6, 8, 10, 12) runs on a local pool of 1 process, a local pool of 2, and a 2-worker Dask
``LocalCluster`` on 127.0.0.1, each into a fresh results directory, timed end to end (reading
the file, starting the workers, every case, writing rows and the summary).

The cases use dense sampling (64 samples a piece, then golden-section refinement of each
piece's extremes), about 0.5-3 s each, so that the fixed costs (starting processes, importing
numpy and scipy in each worker, about 1 s, pickling tasks, fsync of each row, the plot) are
small beside the work and the ratios measure the executors. With the paper's sampling a case
takes milliseconds and a sweep of 24 is all overhead. Targets on a 2-core machine: 2 workers
≥ 1.7× faster than 1, and Dask within 15 % of the local pool of 2.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from machine_sim.sweep import run_sweep
from machine_sim.table import SCENARIO_DIR

_SWEEP = """\
name = "bench_sweep"
base = "{base}"
stage = "geometry"

[set]
toolpath.samples = "{samples}"

[parameters]
n = {n}
method = ["ci", "mi"]
order = [2, 3, 4, 5]
"""


def _time(path: Path, out: Path, workers: int, dask: str | None) -> tuple[float, float, int]:
    t0 = time.perf_counter()
    o = run_sweep(path, out, workers=workers, dask=dask, quiet=True, log=lambda _: None)
    wall = time.perf_counter() - t0
    if o.failed or o.lost or len(o.rows) != len(o.sweep.cases):
        raise RuntimeError(f"benchmark sweep did not finish cleanly: {o.failed} {o.lost}")
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    return wall, sum(r["wall_s"] for r in rows), len(rows)


def run(quick: bool = False) -> int:
    try:
        import distributed  # noqa: F401, PLC0415

        have_dask = True
    except ImportError:
        have_dask = False
    runs: list[tuple[str, int, str | None]] = [
        ("local pool, 1 worker", 1, None),
        ("local pool, 2 workers", 2, None),
    ]
    if have_dask:
        runs.append(("Dask LocalCluster, 2 workers", 2, "local"))
    # Rounds in alternating order, best of each: other processes on a shared machine slow
    # whichever run they overlap, and the minimum is the least disturbed.
    rounds = 1 if quick else 2
    order = [runs if r % 2 == 0 else runs[::-1] for r in range(rounds)]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    best: dict[str, tuple[float, float, int]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_sweep.toml"
        path.write_text(
            _SWEEP.format(
                base=SCENARIO_DIR / "paper_bicubic.toml",
                samples="paper" if quick else "dense",
                n="[5, 7, 10, 14]" if quick else "[6, 8, 10, 12]",
            )
        )
        for r, round_runs in enumerate(order):
            for label, workers, dask in round_runs:
                res = _time(path, Path(tmp) / f"out{r}_{workers}_{dask}", workers, dask)
                if label not in best or res[0] < best[label][0]:
                    best[label] = res
    cases = best["local pool, 1 worker"][2]
    print(
        f"geometry sweep: {cases} cases, {'paper' if quick else 'dense'} sampling, "
        f"best of {rounds} round(s); load average before: {load:.2f}"
        f"{' (--quick: overheads dominate, ratios not meaningful)' if quick else ''}"
    )
    print(f"  {'executor':<30}{'wall s':>9}{'case s':>9}{'speed-up':>10}")
    one = best["local pool, 1 worker"][0]
    for label, (wall, case_s, _) in best.items():
        print(f"  {label:<30}{wall:9.2f}{case_s:9.2f}{one / wall:9.2f}×")
    two = best["local pool, 2 workers"][0]
    verdict = "ok" if one / two >= 1.7 else "MISSED"
    print(f"  2 workers against 1: {one / two:.2f}× (target ≥ 1.7×: {verdict})")
    if not have_dask:
        print("  Dask: not installed (pip install 'machine-sim[dask]'); skipped")
    else:
        ratio = best["Dask LocalCluster, 2 workers"][0] / two
        verdict = "ok" if ratio <= 1.15 else "MISSED"
        print(
            f"  Dask against the local pool of 2: {ratio:.2f}× its time, cluster start "
            f"included (target ≤ 1.15×: {verdict})"
        )
    print("  case s: the sum of the cases' own times; wall includes starting the workers.")
    return 0
