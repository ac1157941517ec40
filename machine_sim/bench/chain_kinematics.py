"""Benchmark: general inverse kinematics (`general_ik`) over 1 000 000 poses on every model.

On the AC trunnion the general solver is timed against the specialised one
(`machine_sim.machine.ac_kinematics`) in the same run, on the same poses, and checked to give
the same axis values; the target is a ratio general / specialised of at most 1.5. Timing is
never asserted in a test: this prints ratios measured side by side. Run by
``python -m machine_sim.bench kinematics``.
"""

from __future__ import annotations

import numpy as np

from machine_sim.bench.timing import best_of
from machine_sim.machine.ac_kinematics import inverse_kinematics as ac_inverse_kinematics
from machine_sim.machine.ac_kinematics import (
    inverse_kinematics_path as ac_inverse_kinematics_path,
)
from machine_sim.machine.chain import MODEL_NAMES, Chain, load_chain, tool_pose_vector
from machine_sim.machine.general_ik import inverse_kinematics, inverse_kinematics_path
from machine_sim.machine.model import load_machine

__all__ = ["TARGET_RATIO", "run"]

TARGET_RATIO = 1.5
"""The general solver may take at most this many times the specialised AC solver's time."""


def _poses(chain: Chain, n: int, seed: int = 2016) -> tuple[np.ndarray, np.ndarray]:
    """Reachable poses: FK of axis values within 60 % of travel (continuous axes: any angle),
    the tilt axis on branch +1, as one smooth-free random batch."""
    rng = np.random.default_rng(seed)
    finite = np.isfinite(chain.travel_min)
    low, high = np.where(finite, chain.travel_min, 0.0), np.where(finite, chain.travel_max, 0.0)
    middle = 0.5 * (low + high)
    half = np.where(finite, 0.3 * (high - low), np.pi)
    q = rng.uniform(middle - half, middle + half, size=(n, 5))
    q[:, chain.tilt_axis] = np.abs(q[:, chain.tilt_axis])
    return tool_pose_vector(chain, q)


def _general(chain: Chain, n: int) -> dict[str, float]:
    tip, axis = _poses(chain, n)
    return {
        "inverse_kinematics": best_of(3, lambda: inverse_kinematics(chain, tip, axis)) / n,
        "inverse_kinematics_path": best_of(
            3, lambda: inverse_kinematics_path(chain, tip, axis, check_limits=False)
        )
        / n,
    }


def _smooth_path(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A servo-rate path: the tool axis swings through and past the pole cone 20 times while
    it turns about the table normal; the tip winds through a 40 mm box."""
    s = np.linspace(0.0, 1.0, n)
    tilt = np.radians(30.0) * np.sin(40.0 * np.pi * s) + np.radians(0.2)
    azimuth = 3.0 * np.pi * s
    axis = np.stack(
        (np.sin(tilt) * np.sin(azimuth), np.sin(tilt) * np.cos(azimuth), np.cos(tilt)), -1
    )
    tip = 40.0 * np.stack((np.sin(6 * np.pi * s), np.cos(4 * np.pi * s), s - 0.5), -1)
    return tip, axis


def _against_ac(n: int) -> tuple[dict[str, float], float]:
    """Seconds per pose of the general and the specialised solver on the same AC poses (random
    poses for independent IK, a smooth path for path IK), and their largest disagreement."""
    machine, chain = load_machine(), load_chain("trunnion_ac")
    tip, axis = _poses(chain, n)
    path_tip, path_axis = _smooth_path(n)
    times = {
        "general inverse_kinematics": best_of(3, lambda: inverse_kinematics(chain, tip, axis)),
        "specialised inverse_kinematics": best_of(
            3, lambda: ac_inverse_kinematics(machine, tip, axis)
        ),
        "general inverse_kinematics_path": best_of(
            3, lambda: inverse_kinematics_path(chain, path_tip, path_axis)
        ),
        "specialised inverse_kinematics_path": best_of(
            3, lambda: ac_inverse_kinematics_path(machine, path_tip, path_axis)
        ),
    }
    independent = inverse_kinematics(chain, tip, axis) - ac_inverse_kinematics(machine, tip, axis)
    path = inverse_kinematics_path(chain, path_tip, path_axis) - ac_inverse_kinematics_path(
        machine, path_tip, path_axis
    )
    disagreement = max(float(np.abs(independent).max()), float(np.abs(path).max()))
    return {k: v / n for k, v in times.items()}, disagreement


def run(quick: bool = False) -> int:
    """Print poses/s on every model and the AC ratios; 1 if the solvers disagree or the
    independent-pose ratio misses `TARGET_RATIO`, else 0."""
    n = 100_000 if quick else 1_000_000
    print(f"general IK of {n:,} poses per model")
    for name in MODEL_NAMES:
        for kind, seconds in _general(load_chain(name), n).items():
            print(
                f"  {name:<14} {kind:<24} {seconds * 1e9:8.1f} ns/pose {1 / seconds:14,.0f} poses/s"
            )
    per_pose, disagreement = _against_ac(n)
    print("AC trunnion, same poses, same run:")
    for kind, seconds in per_pose.items():
        print(f"  {kind:<36} {seconds * 1e9:8.1f} ns/pose {1 / seconds:14,.0f} poses/s")
    ratios = {
        kind: per_pose[f"general {kind}"] / per_pose[f"specialised {kind}"]
        for kind in ("inverse_kinematics", "inverse_kinematics_path")
    }
    for kind, ratio in ratios.items():
        verdict = "met" if ratio <= TARGET_RATIO else "NOT met"
        print(
            f"  ratio general / specialised {kind:<24} {ratio:5.2f}x "
            f"(target <= {TARGET_RATIO}x: {verdict})"
        )
    print(f"  largest disagreement: {disagreement:.1e} (mm or rad)")
    if disagreement > 1e-9:
        print("  FAIL: the general solver disagrees with the specialised one")
        return 1
    return 0 if ratios["inverse_kinematics"] <= TARGET_RATIO else 1


if __name__ == "__main__":
    raise SystemExit(run())
