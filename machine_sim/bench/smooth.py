"""``python -m machine_sim.bench smooth``: the C² pose spline against linear MI on the same
precision poses (issue 14).

On the bicubic patch of ``scenarios/machine_bicubic_mi.toml`` (n = 5, F3000) and of
``scenarios/machine_bicubic_spline.toml`` (the same poses, ``method = "spline"``), under the
same feed planner, in the same run:

* the cycle time and the cutting time of each, and their ratio (target: the spline's cycle at
  most half of linear MI's, with max |e_T| no worse);
* max |e_T| and max |e_I| of each;
* the cost of building the path: `build_pieces` for the spline (its control poses solved)
  against linear MI (target: at most 2x), best of several.
"""

from __future__ import annotations

import time
from typing import Any

from machine_sim._paths import SCENARIO_DIR
from machine_sim.bench.timing import best_of
from machine_sim.geometry.toolpath import build_pieces
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

SCENARIO = SCENARIO_DIR / "machine_bicubic_mi.toml"
TARGET_CYCLE_RATIO = 0.5
TARGET_BUILD_RATIO = 2.0


def _max_abs(result: Any, key: str) -> float:
    """The largest |value| of one error series of a run's report."""
    return float(result.report["errors"][key]["max_abs"])


def run(quick: bool = False) -> int:
    """Print the comparison (module docstring)."""
    base = load_scenario(SCENARIO)
    spline = load_scenario(SCENARIO_DIR / "machine_bicubic_spline.toml")
    rows: dict[str, dict[str, Any]] = {}
    blend = load_scenario(SCENARIO_DIR / "machine_bicubic_blend.toml")
    for label, scenario in (("linear MI", base), ("C² spline MI", spline), ("blended", blend)):
        start = time.perf_counter()
        result = run_scenario(scenario)
        wall = time.perf_counter() - start
        report: Any = result.report
        rows[label] = {
            "cycle_s": report["cycle_time_s"],
            "cutting_s": report["cutting_time_s"],
            "e_T": _max_abs(result, "e_total_mm"),
            "e_I": _max_abs(result, "e_interp_mm"),
            "stops": report["feed"].get("stops"),
            "wall_s": wall,
        }
    assert base.surface is not None
    surface = base.surface.build()
    n = base.toolpath.n
    repeats = 3 if quick else 7
    t_mi = best_of(repeats, lambda: build_pieces(surface, n, "mi", 2))
    t_spline = best_of(repeats, lambda: build_pieces(surface, n, "spline", 4))
    t_blend = best_of(repeats, lambda: build_pieces(surface, n, "blend", 2))
    print(f"bicubic patch, n = {n}, F{base.machine.feed_mm_min:g}, the same planner:")
    print(
        f"  {'path':<14}{'cycle s':>9}{'cutting s':>11}{'max|e_T| mm':>13}"
        f"{'max|e_I| mm':>13}{'stops':>7}"
    )
    for label, r in rows.items():
        print(
            f"  {label:<14}{r['cycle_s']:>9.3f}{r['cutting_s']:>11.3f}{r['e_T']:>13.6f}"
            f"{r['e_I']:>13.6f}{r['stops'] if r['stops'] is not None else '':>7}"
        )
    mi = rows["linear MI"]
    for label, build in (("C² spline MI", t_spline), ("blended", t_blend)):
        r = rows[label]
        print(
            f"  {label}: cycle / linear MI's {r['cycle_s'] / mi['cycle_s']:.3f} (target <= "
            f"{TARGET_CYCLE_RATIO}; cutting alone {r['cutting_s'] / mi['cutting_s']:.3f}), "
            f"max |e_T| / linear MI's {r['e_T'] / mi['e_T']:.3f} (target <= 1), building "
            f"{1e3 * build:.1f} ms = {build / t_mi:.1f}x linear MI's {1e3 * t_mi:.1f} ms "
            f"(target <= {TARGET_BUILD_RATIO})"
        )
    return 0
