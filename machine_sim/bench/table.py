"""``python -m machine_sim.bench table``: the paper reproduction and the nearest-point search.

* the wall time of the full 48-cell reproduction of Tables 4 and 6 (both patches, n = 5 and
  10, the four methods), for reference;
* our vectorised nearest-point search against ``scipy.optimize.minimize`` started per point
  from the same guesses, on 10 000 points (ratio; target ≥ 50×).
"""

from __future__ import annotations

import time

from machine_sim.bench.table_nearest import bench_nearest, format_result
from machine_sim.scenario import load_scenario
from machine_sim.table import compute_table, paper_scenarios


def run(quick: bool = False) -> int:
    scenarios = [load_scenario(p) for p in paper_scenarios()]
    scenarios = [
        s.model_copy(update={"table": s.table.model_copy(update={"methods": s.table.methods[:4]})})
        for s in scenarios
    ]
    t0 = time.perf_counter()
    rows = [r for s in scenarios for r in compute_table(s)]
    wall = time.perf_counter() - t0
    n_points = sum(r.error.signed_mm.size for r in rows)
    cells = 3 * sum(r.paper is not None for r in rows)
    print(f"paper reproduction: {len(rows)} rows, {cells} cells, {n_points:,} tool points")
    print(f"  wall time of the reproduction      {wall:8.3f} s")
    result = bench_nearest(n_points=1_000 if quick else 10_000)
    print(format_result(result))
    return 0 if result["agree"] else 1
