"""``python -m machine_sim.bench feed``: the feed planner against the first release's schedule.

On the paper's machine scenarios and three seeded random parts (flat, tilted, wavy), for the
same passes in the same run:

* the cutting time of the planner, of the first release's schedule (``feed_planner =
  "heuristic"``) and the velocity-and-acceleration lower bound, with the ratios new/old and
  new/bound;
* whether each command keeps within every limit (its largest ratio to a limit);
* the planning time of each, and the ratio new/old.

Targets (issue 13): planning at most 2× the old scheduler's time; cycle time within 1.3× of
the lower bound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from machine_sim._paths import SCENARIO_DIR
from machine_sim.control.feasibility import limit_ratios
from machine_sim.control.feed import lower_bound_s
from machine_sim.control.pass_geometry import sample_pass
from machine_sim.control.timing import Limits
from machine_sim.geometry.random_parts import PartKind, random_part
from machine_sim.machine.model import Machine, load_machine
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import Scenario, load_scenario, parse_scenario

SCENARIOS = ("machine_bicubic_mi", "machine_bicubic_ci", "machine_biquadratic_mi", "axis_baseline")
PARTS: tuple[tuple[PartKind, int], ...] = (("flat", 4), ("tilted", 5), ("wavy", 6))


@dataclass(frozen=True)
class _Timing:
    cutting_s: float
    bound_s: float
    worst_ratio: float
    plan_s: float


def _part_scenario(kind: PartKind, seed: int) -> Scenario:
    data = {
        "surface": {"control_points_h": random_part(seed, kind).to_homogeneous().tolist()},
        "toolpath": {"n": 4, "method": "mi", "direction": "u"},
        "machine": {"feed_mm_min": 2000.0},
    }
    return parse_scenario(data, f"random {kind} part (seed {seed})")


def _time_all(scenario: Scenario, machine: Machine, planner: str) -> _Timing:
    """Plan every pass with ``planner`` (timed), then compute the lower bound (not timed)."""
    scenario = scenario.model_copy(
        update={"machine": scenario.machine.model_copy(update={"feed_planner": planner})}
    )
    path, _, _ = build_path(scenario, machine)
    ms = scenario.machine
    dt_s = 1.0 / ms.servo_rate_hz
    lim = Limits.of(machine, (1.0, 1.0, 1.0))
    t0 = time.perf_counter()
    timed = time_passes(scenario, path, machine, dt_s, lower_bound=False)
    plan_s = time.perf_counter() - t0
    worst = max(limit_ratios(t.q, t.qd, t.qdd, dt_s, lim.as_tuple()).worst for t in timed)
    feed = ms.feed_mm_min / 60.0
    bound = 0.0
    for line, tp in enumerate(timed):
        geo = sample_pass(
            lambda s, ln=line: path.evaluate_line(ln, s),  # type: ignore[misc]
            path.lines.n,
            machine,
            pole_start_rad=float(tp.q[0, machine.pole_axis]),
            feed_mm_s=feed,
            j_max=lim.j,
            dt_s=dt_s,
        )
        bound += lower_bound_s(geo, lim, feed)
    return _Timing(sum(t.cycle_time_s for t in timed), bound, worst, plan_s)


def run(quick: bool = False) -> int:
    machine = load_machine()
    cases = [(name, load_scenario(SCENARIO_DIR / f"{name}.toml")) for name in SCENARIOS]
    cases += [(f"random {k} {s}", _part_scenario(k, s)) for k, s in PARTS]
    if quick:
        cases = cases[:1] + cases[-1:]
    head = f"{'case':<24}{'new s':>8}{'old s':>8}{'bound s':>9}{'new/old':>9}{'new/bound':>10}"
    head += f"{'worst new':>10}{'worst old':>10}{'plan new/old':>13}"
    print(head)
    to_bound, plan_ratio = [], []
    for name, scenario in cases:
        new = _time_all(scenario, machine, "optimal")
        old = _time_all(scenario, machine, "heuristic")
        to_bound.append(new.cutting_s / new.bound_s)
        plan_ratio.append(new.plan_s / old.plan_s)
        print(
            f"{name:<24}{new.cutting_s:8.2f}{old.cutting_s:8.2f}{new.bound_s:9.2f}"
            f"{new.cutting_s / old.cutting_s:9.2f}{to_bound[-1]:10.2f}"
            f"{new.worst_ratio:10.3f}{old.worst_ratio:10.1f}{plan_ratio[-1]:13.2f}"
        )
    print(
        f"median new/bound {np.median(to_bound):.2f} (target <= 1.3), worst {max(to_bound):.2f}; "
        f"median planning new/old {np.median(plan_ratio):.2f} (target <= 2), "
        f"worst {max(plan_ratio):.2f}"
    )
    print("'worst' is the command's largest ratio to a velocity, acceleration or jerk limit:")
    print("the old schedule's times above 1 are not times the axes can follow.")
    _pole_strategies(machine)
    return 0


POLE_STRATEGIES: tuple[tuple[str, dict[str, dict[str, Any]]], ...] = (
    ("none", {}),
    ("pole_tolerance_deg = 2", {"machine": {"pole_tolerance_deg": 2.0}}),
    ("pole_tolerance_deg = 5", {"machine": {"pole_tolerance_deg": 5.0}}),
    ("lead_deg = 5", {"toolpath": {"lead_deg": 5.0}}),
    ("tilt_deg = 5", {"toolpath": {"tilt_deg": 5.0}}),
    ("part_rotation_deg = [20, 0, 0]", {"machine": {"part_rotation_deg": [20.0, 0.0, 0.0]}}),
)


def _pole_strategies(machine: Machine) -> None:
    """scenarios/flat_part.toml under each pole strategy: cutting time and what it costs."""
    import tomllib  # noqa: PLC0415

    from machine_sim.run import run_scenario  # noqa: PLC0415

    base = tomllib.loads((SCENARIO_DIR / "flat_part.toml").read_text())
    base["machine"].pop("pole_tolerance_deg", None)
    base["expect"] = {}
    print("\nscenarios/flat_part.toml (a nearly flat part at the pole) under each strategy:")
    print(f"{'strategy':<34}{'cutting s':>10}{'/ F alone':>10}{'pole dev deg':>13}{'e_T um':>8}")
    for label, extra in POLE_STRATEGIES:
        data = {**base, **{k: {**base.get(k, {}), **v} for k, v in extra.items()}}
        report: dict[str, Any] = dict(
            run_scenario(parse_scenario(data, "flat_part"), machine=machine).report
        )
        cut, alone = report["cutting_time_s"], report["cutting_time_unscheduled_s"]
        pole = report["errors"]["e_pole_deg"]["max_abs"]
        e_t = 1e3 * report["errors"]["e_total_mm"]["max_abs"]
        print(f"{label:<34}{cut:10.2f}{cut / alone:10.2f}{pole:13.2f}{e_t:8.1f}")
