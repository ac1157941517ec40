"""Benchmark: vectorised inverse kinematics of 1 000 000 poses against per-pose Python loops.

Two baselines, timed in the same run on a subset and scaled per pose:

- ``loop``: `inverse_kinematics` called once per pose (the same function, one pose at a time);
- ``scalar``: the same closed-form IK written with the ``math`` module, one pose at a time
  (the fastest a per-pose Python loop can be; a harder baseline).

Both baselines are checked to give the same axis values as the vectorised call.
"""

from __future__ import annotations

import math

import numpy as np

from machine_sim.bench.timing import best_of
from machine_sim.machine.ac_kinematics import offsets_mm
from machine_sim.machine.kinematics import inverse_kinematics, inverse_kinematics_path
from machine_sim.machine.model import Machine, load_machine

TARGET_RATIO = 50.0


def _poses(n: int, seed: int = 2016) -> tuple[np.ndarray, np.ndarray]:
    """Reachable poses: tips within 40 mm of the work offset, axes tilted up to 100 deg."""
    rng = np.random.default_rng(seed)
    tip_mm = rng.uniform(-40.0, 40.0, size=(n, 3))
    tilt = np.arccos(rng.uniform(math.cos(math.radians(100.0)), 1.0, size=n))
    azimuth = rng.uniform(-math.pi, math.pi, size=n)
    axis = np.stack(
        (np.sin(tilt) * np.sin(azimuth), np.sin(tilt) * np.cos(azimuth), np.cos(tilt)), -1
    )
    return tip_mm, axis


Offsets = tuple[list[float], list[float], list[float], list[float]]


def _scalar_offsets(machine: Machine) -> Offsets:
    """The model's offsets as Python lists, read once (A pivot, C pivot, work offset, tool tip)."""
    a, a_to_c, c_to_w, tip = offsets_mm(machine)
    c = a + a_to_c
    return a.tolist(), c.tolist(), (c + c_to_w).tolist(), tip.tolist()


def _ik_scalar(offsets: Offsets, tip: list[float], axis: list[float]) -> list[float]:
    """The + branch of `inverse_kinematics` for one pose, in plain Python (c_near = 0)."""
    a, c_pivot, work, home = offsets
    kx, ky, kz = axis
    angle_a = math.atan2(math.hypot(kx, ky), kz)
    angle_c = math.atan2(kx, ky)
    # tip in the C-table frame, rotated by +C about z, then by +A about x (module docstring).
    u = [tip[i] + work[i] - c_pivot[i] for i in range(3)]
    cc, sc = math.cos(angle_c), math.sin(angle_c)
    u = [cc * u[0] - sc * u[1], sc * u[0] + cc * u[1], u[2]]
    v = [u[i] + c_pivot[i] - a[i] for i in range(3)]
    ca, sa = math.cos(angle_a), math.sin(angle_a)
    v = [v[0], ca * v[1] - sa * v[2], sa * v[1] + ca * v[2]]
    return [a[i] + v[i] - home[i] for i in range(3)] + [angle_a, angle_c]


def run(quick: bool) -> int:
    """Print poses/s and ratios; return 0, or 1 if a baseline disagrees with the vectorised IK."""
    machine = load_machine()
    n = 100_000 if quick else 1_000_000
    n_loop = 2_000 if quick else 20_000
    tip_mm, axis = _poses(n)
    subset_tip, subset_axis = tip_mm[:n_loop].tolist(), axis[:n_loop].tolist()
    offsets = _scalar_offsets(machine)

    inverse_kinematics(machine, tip_mm[:1000], axis[:1000])  # warm-up
    t_vector = best_of(3, lambda: inverse_kinematics(machine, tip_mm, axis))
    t_path = best_of(3, lambda: inverse_kinematics_path(machine, tip_mm, axis))
    t_loop = best_of(
        1,
        lambda: [
            inverse_kinematics(machine, p, k)
            for p, k in zip(tip_mm[:n_loop], axis[:n_loop], strict=True)
        ],
    )
    t_scalar = best_of(
        1, lambda: [_ik_scalar(offsets, p, k) for p, k in zip(subset_tip, subset_axis, strict=True)]
    )

    q = inverse_kinematics(machine, tip_mm, axis)
    q_loop = np.array(
        [inverse_kinematics(machine, p, k) for p, k in zip(tip_mm[:200], axis[:200], strict=True)]
    )
    q_scalar = np.array(
        [
            _ik_scalar(offsets, p, k)
            for p, k in zip(subset_tip[:200], subset_axis[:200], strict=True)
        ]
    )
    disagreement = max(np.abs(q_loop - q[:200]).max(), np.abs(q_scalar - q[:200]).max())

    per_pose = {
        "vectorised inverse_kinematics": t_vector / n,
        "vectorised inverse_kinematics_path": t_path / n,
        "loop: inverse_kinematics per pose": t_loop / n_loop,
        "loop: scalar math IK per pose": t_scalar / n_loop,
    }
    print(f"IK of {n:,} poses (loops timed on {n_loop:,} poses, scaled per pose)")
    for name, seconds in per_pose.items():
        print(f"  {name:<36} {seconds * 1e9:10.1f} ns/pose  {1.0 / seconds:14,.0f} poses/s")
    ratio_loop = (
        per_pose["loop: inverse_kinematics per pose"] / per_pose["vectorised inverse_kinematics"]
    )
    ratio_scalar = (
        per_pose["loop: scalar math IK per pose"] / per_pose["vectorised inverse_kinematics"]
    )
    verdict = "met" if ratio_loop >= TARGET_RATIO else "NOT met"
    print(
        f"  ratio vectorised / per-pose loop of the same IK: {ratio_loop:8.1f}x"
        f"  (target >= {TARGET_RATIO:.0f}x: {verdict})"
    )
    print(f"  ratio vectorised / scalar math loop:             {ratio_scalar:8.1f}x")
    print(f"  largest disagreement between the three: {disagreement:.1e} (mm or rad)")
    if disagreement > 1e-9:
        print("  FAIL: the baselines disagree with the vectorised IK")
        return 1
    # The general solver of any 5-axis chain (issue 11), on every model, against this one.
    from machine_sim.bench.chain_kinematics import run as run_general  # noqa: PLC0415

    print()
    return run_general(quick)
