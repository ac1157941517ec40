"""What each servo structure costs per cycle, on the same references in the same run.

The ideal servo (PD with feed-forward at the servo rate), the cascade with exact sensing, and
the cascade as a machine has it: encoders quantising position (0.1 um linear, 2^24 counts per
revolution rotary), a velocity estimate through a 500 Hz filter, one cycle of computation
delay; and the ideal law acting on that sensed state. Target (issue 12): the realistic cascade
costs at most 1.5x the ideal servo per cycle.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from machine_sim.control.jerk_limit import AxisReferences
from machine_sim.control.sensing import IDEAL, ServoSettings
from machine_sim.control.servo import simulate
from machine_sim.machine.model import Machine

__all__ = ["REALISTIC", "measure_servo_cost"]

REALISTIC = ServoSettings(
    structure="cascade",
    resolution=np.array([1e-4, 1e-4, 1e-4, 2 * np.pi / 2**24, 2 * np.pi / 2**24]),
    velocity_filter_hz=500.0,
    delay_cycles=np.ones(5, dtype=int),
)
"""The cascade with quantisation, a filtered velocity estimate and one cycle of delay."""
TARGET_RATIO = 1.5


def measure_servo_cost(machine: Machine, refs: AxisReferences, repeats: int = 3) -> dict:
    """Best-of-``repeats`` wall seconds of `simulate` per structure, and the ratios to the
    ideal servo's, interleaved so that a noisy neighbour hits all alike."""
    cases = {
        "ideal": IDEAL,
        "ideal, quantised, delayed": dataclasses.replace(REALISTIC, structure="ideal"),
        "cascade": ServoSettings(structure="cascade"),
        "cascade, quantised, delayed": REALISTIC,
    }
    best = dict.fromkeys(cases, np.inf)
    for _ in range(repeats):
        for name, settings in cases.items():
            start = time.perf_counter()
            simulate(machine, refs, refs.dt_s, settings=settings)
            best[name] = min(best[name], time.perf_counter() - start)
    n = len(refs)
    return {
        "n_cycles": n,
        "seconds": best,
        "us_per_cycle": {k: 1e6 * v / n for k, v in best.items()},
        "ratio_to_ideal": {k: v / best["ideal"] for k, v in best.items()},
        "target_ratio": TARGET_RATIO,
    }


def format_servo_cost(figures: dict) -> str:
    rows = [f"servo structures on the same {figures['n_cycles']:,} cycles (best of 3):"]
    for name, us in figures["us_per_cycle"].items():
        ratio = figures["ratio_to_ideal"][name]
        rows.append(f"  {name:<30} {us:7.1f} us/cycle   {ratio:5.2f}x the ideal servo")
    rows.append(
        f"  target: the quantised, delayed cascade <= {figures['target_ratio']:.1f}x the ideal"
    )
    return "\n".join(rows)
