"""Benchmarks: ``python -m machine_sim.bench NAME``.

Each benchmark measures ours against a baseline in the same run and prints ratios, because the
machines we run on are shared and noisy. Absolute times are printed for reference only.
"""

from __future__ import annotations

import argparse
import importlib

BENCHMARKS = {
    "feed": "the feed planner against the first release's schedule and the lower bound",
    "programs": "reading vs gcodeparser; a 4 500-move replay; 1 000 CAM shapes; blending",
    "kinematics": "vectorised IK against a per-pose loop; the general chain IK on every model",
    "table": "the 48-cell paper reproduction; nearest-point search against scipy.optimize",
    "run": "real-time factor of a 30 s scenario and per-cycle cost against bare mj_step+ruckig",
    "sweep": "machine and geometry sweeps on 1 and 2 workers and Dask, median of 3 runs",
    "smooth": "the C² pose spline against linear MI: cycle time, error, cost of building",
    "long": "whole production programs in windows: real time, peak memory, 2 h against 15 min",
    "split": "the 15-minute long program on 1 and 2 workers and Dask local 2 (end of `long`)",
    "cut": "material removal of a raster finish against the run's own time; cost vs resolution",
    "input_fuzz": "every input the CLI reads, mutated and seeded: exit 0/1/2, clear refusals",
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m machine_sim.bench",
        description="Benchmarks that print ratios against a baseline measured in the same run.",
        epilog="\n".join(f"  {k:<11} {v}" for k, v in BENCHMARKS.items()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("name", choices=sorted(BENCHMARKS), help="which benchmark to run")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    args = parser.parse_args(argv)
    module = importlib.import_module(f"machine_sim.bench.{args.name}")
    return int(module.run(quick=args.quick) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
