"""The pole cone's blend when the tool axis dwells in the cone for several moves: each end's
slope and curvature are met within a layer of the cone (`pole_blend.layer_widths`), not across
all of it, so that C does not swing by w × C' or w² × C'' (docs/kinematics.md, the blend).

Before, a program whose tool axis stayed within 0.3° of the pole for five moves and then
tilted away took C through 44 turns in mode vector (553 s against 12.9 s in mode tcp)."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.machine.model import load_machine
from machine_sim.machine.pole_blend import (
    _LAYER_TURN_RAD,
    best_change,
    layer_widths,
    quintic_blend,
)
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

RNG = np.random.default_rng(20261224)


def _states(k: int, scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    width = RNG.uniform(0.5, 8.0, k)
    left = RNG.normal(size=(k, 3)) * (1.0, scale, scale**2)
    right = RNG.normal(size=(k, 3)) * (1.0, scale, scale**2)
    return width, left, right


def test_layers_as_wide_as_the_cone_give_the_old_blend_bit_for_bit() -> None:
    width, left, right = _states(200, 0.05)  # gentle ends: no layer is capped
    layers = layer_widths(width, left, right)
    assert np.array_equal(layers[0], width) and np.array_equal(layers[1], width)
    t = RNG.uniform(0.0, 1.0, 200)
    np.testing.assert_array_equal(
        quintic_blend(t, width, left, right, layers), quintic_blend(t, width, left, right)
    )
    old = width * (0.15 * (left[:, 1] + right[:, 1]) + width * (left[:, 2] - right[:, 2]) / 120.0)
    np.testing.assert_array_equal(best_change(width, left, right, layers), old)


def _blend_on(width: float, left: np.ndarray, right: np.ndarray, lam: np.ndarray) -> np.ndarray:
    w = np.array([width])
    layers = layer_widths(w, left[None], right[None])
    t = lam / width
    n = len(t)
    return quintic_blend(
        t,
        np.full(n, width),
        np.broadcast_to(left, (n, 3)),
        np.broadcast_to(right, (n, 3)),
        (np.full(n, layers[0][0]), np.full(n, layers[1][0])),
    )


@pytest.mark.parametrize("seed", range(6))
def test_a_layered_blend_meets_both_ends_and_is_c2(seed: int) -> None:
    rng = np.random.default_rng(seed)
    width = 8.0
    left = rng.normal(size=3) * (1.0, 40.0, 400.0)  # steep ends: layers much narrower
    right = rng.normal(size=3) * (1.0, 40.0, 400.0)
    b_left, b_right = layer_widths(np.array([width]), left[None], right[None])
    assert b_left[0] < width and b_right[0] < width
    # Each end's state, by differences a micro-step from it (the layers are steep: C's third
    # derivative there is ~1e4, so a step of 1e-6 reads the second to ~0.05).
    e = 1e-6
    probe = np.array([0.0, e, 2 * e, width - 2 * e, width - e, width])
    ends = _blend_on(width, left, right, probe)
    np.testing.assert_allclose(ends[[0, -1]], [left[0], right[0]], atol=1e-12)
    slope = [(ends[1] - ends[0]) / e, (ends[-1] - ends[-2]) / e]
    np.testing.assert_allclose(slope, [left[1], right[1]], rtol=1e-4, atol=1e-3)
    curve = [(ends[2] - 2 * ends[1] + ends[0]) / e**2, (ends[-1] - 2 * ends[-2] + ends[-3]) / e**2]
    np.testing.assert_allclose(curve, [left[2], right[2]], rtol=2e-3, atol=0.5)

    # C²: the largest step of the second difference halves with the step (a jump in C''
    # would not shrink), the layers' ends included; the one-sided ends of np.gradient left out.
    def largest_step(h: float) -> float:
        lam = np.arange(0.0, width + h / 2, h)
        d2 = np.gradient(np.gradient(_blend_on(width, left, right, lam), h), h)
        return float(np.abs(np.diff(d2[4:-4])).max())

    assert largest_step(0.5e-4) <= 0.6 * largest_step(1e-4)
    lam = np.arange(0.0, width + 0.5e-4, 1e-4)
    c = _blend_on(width, left, right, lam)
    # Each layer turns C by at most `_LAYER_TURN_RAD` from the H5 transition, per term.
    base = left[0] + (right[0] - left[0]) * (lam / width) ** 3 * (
        10 - 15 * lam / width + 6 * (lam / width) ** 2
    )
    assert np.max(np.abs(c - base)) <= 4.0 * _LAYER_TURN_RAD + 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_the_best_change_minimises_the_layered_blends_squared_rate(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    width = 6.0
    left = rng.normal(size=3) * (1.0, 30.0, 300.0)
    right = rng.normal(size=3) * (1.0, 30.0, 300.0)
    layers = layer_widths(np.array([width]), left[None], right[None])
    change = best_change(np.array([width]), left[None], right[None], layers)[0]
    lam = np.linspace(0.0, width, 60_001)

    def energy(delta: float) -> float:
        r = right.copy()
        r[0] = left[0] + delta
        rate = np.gradient(_blend_on(width, left, r, lam), lam)
        return float(np.trapezoid(rate**2, lam))

    e0 = energy(change)
    # A quadratic in Δ: its minimum is at Δ*, checked against neighbours 1e-3 rad away.
    assert e0 <= energy(change + 1e-3) and e0 <= energy(change - 1e-3)


# The tool axis within 0.3° of the pole (the cone is 0.5°) for five moves, then tilted away.
DWELL = """G21 G90 G94 G17
G0 Z-300
M428
G0 X0 Y0 Z5 A0.3 C0
G1 Z0 F600
G1 X10 C-40
G1 X10 Y10 C-40
G1 X0 Y10 A-0.3 C-176
G1 X0 Y0
G1 X5 Y0 A-25 C1417
G1 X10 Y0 A-20 C1417
M429
M30
"""


@pytest.mark.parametrize("mode", ["vector", "mi"])
def test_a_tool_axis_dwelling_in_the_pole_cone_does_not_spin_c(tmp_path, mode: str) -> None:
    file = tmp_path / "dwell_at_pole.ngc"
    file.write_text(DWELL)
    scenario = parse_scenario({"program": {"path": str(file), "mode": mode}}, str(file))
    path, _, _ = build_path(scenario, load_machine())
    timed = time_passes(scenario, path, path.poses.machine, 1e-3, lower_bound=True)
    c_deg = np.degrees(np.concatenate([np.asarray(tp.q)[:, 4] for tp in timed]))
    # C needs about 40° from the first pose to the tilted ones (mod 360); it used to swing
    # through 16 000°.
    assert np.ptp(c_deg) <= 360.0, np.ptp(c_deg)
    cycle = sum(tp.cycle_time_s for tp in timed)
    assert cycle <= 20.0, cycle  # 11.0 s (vector), 9.4 s (mi); 12.9 s in mode tcp
