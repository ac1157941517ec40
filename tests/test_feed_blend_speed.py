"""The planner through a program's blends keeps the tip within F where F changes from move to
move and where the rotary axes' share of the path changes (`control.feed`, step 3 with
``smooth_by_feed``: the S-curve averages the speed along a length that counts the rotary
axes' degrees, and the feed's cap is the smallest within the average's reach)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, model_path, time_passes
from machine_sim.scenario import parse_scenario

DT_S = 1e-3
LIMIT_RTOL = 1e-6  # the bound: the tip within F, every joint within its limits


def _program(seed: int) -> str:
    """Short TCP moves (0.3-0.9 mm, seeded) along a gently curved row, the tool leaning and C
    turning at a rate that changes along it, F switching between 1500 and 500 mm/min every
    few moves: all corners blend under G64 P0.01."""
    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.3, 0.9, size=60)
    x = -20.0 + np.cumsum(steps)
    z = 5.0 + 0.5 * np.sin(x / 6.0)
    a = 15.0 + 8.0 * np.sin(x / 9.0)
    c = 20.0 * np.cos(x / 7.0)
    feed = np.where((np.arange(60) // 7) % 2 == 0, 1500.0, 500.0)
    lines = [
        "G21 G90 G94 G17",
        "G64 P0.01",
        "G0 Z-300.",
        "M428",
        f"G0 X-20.0000 Y0.0000 Z10.0000 A{a[0]:.4f} C{c[0]:.4f}",
        f"G1 Z{z[0]:.4f} F600",
    ]
    for k in range(60):
        lines.append(f"G1 X{x[k]:.4f} Y0.0000 Z{z[k]:.4f} A{a[k]:.4f} C{c[k]:.4f} F{feed[k]:.0f}")
    lines += ["G0 Z20.", "M429", "M30"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("model", ["trunnion_ac", "trunnion_ac_linuxcnc"])
def test_the_tip_keeps_within_each_moves_feed_through_the_blends(tmp_path: Path, model) -> None:
    file = tmp_path / "feeds.ngc"
    file.write_text(_program(4), encoding="utf-8")
    data = {"program": {"path": str(file), "mode": "tcp"}, "machine": {"model": model}}
    scenario = parse_scenario(data, str(file))
    path, _, _ = build_path(scenario, load_machine(model_path(model, str(file))))
    machine = path.poses.machine
    assert path.corner_reason is not None
    assert int(np.count_nonzero(np.asarray(path.corner_reason) == "")) >= 55  # blended
    tp = time_passes(scenario, path, machine, DT_S, lower_bound=False)[0]
    tip = forward_kinematics(machine, tp.q)[0]
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / DT_S
    feed = path.feed_mm_min(tp.sigma[1:]) / 60.0
    # Each servo interval against its move's F; an interval across a change of F (its two
    # ends in moves of different F) is held to the larger of the two.
    feed = np.maximum(feed, path.feed_mm_min(tp.sigma[:-1]) / 60.0)
    cut = ~path.rapid(tp.sigma[1:])
    assert (speed[cut] / feed[cut]).max() <= 1.0 + LIMIT_RTOL
    ratios = [
        np.abs(np.diff(tp.q, n=k, axis=0)) / DT_S**k / lim
        for k, lim in (
            (1, machine.velocity_max),
            (2, machine.acceleration_max),
            (3, machine.jerk_max),
        )
    ]
    assert max(float(r.max()) for r in ratios) <= 1.0 + LIMIT_RTOL


def test_the_sides_of_a_contour_with_arcs_keep_within_the_feed(tmp_path: Path) -> None:
    """A segment of G1 sides and tangent G3 corners, blended: the rate per σ changes about 6x
    from an arc to a side. Timed in σ, the speed in the averaged length interpolated between
    σ's node times covered less than the length, and the S-curve's scaling to the length ran
    the whole segment 0.11 % over F; now the node times are the length's
    (`feed._Planner._node_times`). Checked on the middle half of each side, away from the
    blends (where the cubic spline from the length to σ cannot resolve a rate that changes
    6x within three fine nodes: docs/blending.md, "Known limits")."""
    from machine_sim.programs.generate import contour_program

    file = tmp_path / "contour.ngc"
    file.write_text(contour_program(2, seed=0), encoding="utf-8")
    model = "trunnion_ac"
    data = {"program": {"path": str(file), "mode": "tcp"}, "machine": {"model": model}}
    scenario = parse_scenario(data, str(file))
    path, _, _ = build_path(scenario, load_machine(model_path(model, str(file))))
    machine = path.poses.machine
    tp = time_passes(scenario, path, machine, DT_S, lower_bound=False)[0]
    tip = forward_kinematics(machine, tp.q)[0]
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / DT_S
    feed = path.feed_mm_min(tp.sigma[1:]) / 60.0
    move = path.move_index(tp.sigma[1:])
    lines = file.read_text(encoding="utf-8").splitlines()
    sides = 0
    for k in np.unique(move):
        text = lines[int(path.program.line[k]) - 1]
        if not text.startswith("G1 ") or path.program.is_rapid[k] or "F" in text:
            continue
        at = np.flatnonzero(move == k)
        middle = at[len(at) // 4 : 3 * len(at) // 4]
        assert (speed[middle] / feed[middle]).max() <= 1.0 + LIMIT_RTOL, text
        sides += 1
    assert sides >= 8
