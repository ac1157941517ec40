"""Which blended corners the feed planner runs slower than it would run their stop.

Within a tight tolerance a sharp corner's blend is short and tightly curved: the tip must
crawl through it, and a jerk-limited plan loses more there than it would by stopping. A
zigzag raster's row end (two 90° corners a 0.56 mm step-over apart, G64 P0.01) crawled at
about 1.1 mm/s through each blend: 0.29 s a row end against 0.13 s with both corners
stopped (`programs.standard.long_finishing_program(2, seed=1)`, trunnion_ac: 137.7 s
blended, 131.3 s with its row ends stopped, 121.5 s programmed). A controller runs such a
corner as a stop; so does this one, with the reason "slower than a stop".

The estimate, per corner, from the blend's shape and the limits the planner shares out
(`control.feed`: η = `ETA` of each axis's acceleration, γ = `GAMMA` of its jerk to the
path's own third derivative):

* the blend x(σ) = x_k + λ (−α(w) a + β(w) b) over σ ∈ [k − λ, k + λ], w = (σ − k + λ) / 2λ
  (`blend_sum.legs`: the quintic Bernstein weights (1, 0.6, 0.2, 0, 0, 0) and
  (0, 0, 0, 0.2, 0.6, 1)). Its control points' second differences are 0, 0.2 λ δ, 0.2 λ δ, 0
  and third differences 0.2 λ δ, 0, −0.2 λ δ (δ = b − a, the jump of the legs' velocity per
  σ), so per σ its largest second derivative is 20 · 0.2 λ δ · 3/4 / (2λ)² = 0.75 δ / λ (at
  w = ½) and its largest third derivative 60 · 0.2 λ δ / (2λ)³ = 1.5 δ / λ² (at its ends);
* per unit of the length the planner averages along (hypot of the tip's mm and the angles'
  degrees; each leg's rate ρ per σ), not per σ: σ runs one move a unit, and where two moves'
  rates differ σ̇ changes through the blend while the speed does not, so δ is taken between
  the legs' unit directions a / ρ_a and b / ρ_b and λ is λ (ρ_a + ρ_b) / 2 of that length;
* the speed through it, v_b, is the largest at which every chart component c keeps
  0.75 |δ_c| / λ v² ≤ η A_c and 1.5 |δ_c| / λ² v³ ≤ γ J_c (tip components against the
  linear axes' smallest limits, angles against the rotary axes');
* the speed at the feed, v_f: each move's length over its programmed time T (the smaller of
  the two moves'), within each axis's velocity limit on both legs;
* the costs against cruising at v_f, with r = v_b / v_f < 1: the blend's crawl over its
  span, 2 λ (1 / v_b − 1 / v_f), and its dip, w (1 − r) + t_a (1 − r)²; the stop's,
  w + t_a. Here w is the planner's S-curve width (max A / J: each change of speed is
  averaged over it, whatever its size) and t_a = v_f / a the time to stop at the share of
  the acceleration limits the planner's plans use (η where w is long, the whole limit where
  it is short, as `control.feed._other_share` chooses; two ramps each lose half their time:
  Δv² / (a v) for a dip of Δv).

The corner keeps its stop where the blend costs more: 2 λ (1 / v_b − 1 / v_f) >
w r + t_a r (2 − r). It is a model, not the plan: tested on the programs above, on
five_axis_demo.ngc (its 30° chamfer corners blend on trunnion_ac, r ≈ 0.3, and at the
LinuxCNC-like limits) and on the benchmark's raster and contour (`docs/blending.md`). The
charts q (mode axis, TCP off) and tcp are estimated; the vector chart is not (its angles are
the tool axis's, not the rotary joints' the planner's length counts)."""

from __future__ import annotations

import numpy as np

from machine_sim.machine.model import Machine
from machine_sim.programs.blend_chart import CHARTS, TCP, VECTOR, Q

__all__ = ["ETA", "GAMMA", "LIGHT_FROM_S", "slower_than_stop"]

# The planner's shares (`control.feed._ETA`, `_GAMMA`; tests/test_blend_cost.py holds them
# equal): of each axis's acceleration limit for the phase-plane profile, and of its jerk limit
# for the path's own third derivative.
ETA = 0.5
GAMMA = 0.3
# ... and the S-curve width (max A / J) above which its second plan keeps η (`_LIGHT_FROM_S`).
LIGHT_FROM_S = 0.02
# The largest second and third derivatives per σ of a blend of half-width λ whose legs'
# velocities jump by δ (module docstring): 0.75 δ / λ and 1.5 δ / λ².
_SECOND = 0.75
_THIRD = 1.5


def _component_limits(machine: Machine, chart: np.ndarray, which: str) -> np.ndarray:
    """``(K, 6)``: each chart component's limit (``which`` "velocity", "acceleration" or
    "jerk") for the corners' charts ``chart`` (`blend_chart.CHARTS`' codes)."""
    lim = np.asarray(getattr(machine, f"{which}_max"), dtype=float)
    linear, rotary = float(np.min(lim[:3])), float(np.min(lim[3:]))
    q_chart = np.append(lim, np.inf)  # X Y Z and the rotary axes; the sixth unused
    tcp = np.array([linear] * 3 + [lim[3], lim[4], np.inf])
    vector = np.array([linear] * 3 + [rotary] * 3)  # the tool axis's log: an angle
    table = np.full((len(CHARTS), 6), np.inf)  # "none": no limit
    table[Q], table[TCP], table[VECTOR] = q_chart, tcp, vector
    return table[np.asarray(chart, dtype=np.int64)]


def _length_rate(leg: np.ndarray) -> np.ndarray:
    """``(K,)``: a leg's rate per σ in the averaged length: hypot of its first three chart
    components (mm) and the rest in degrees."""
    tip, angles = np.linalg.norm(leg[:, :3], axis=1), np.linalg.norm(leg[:, 3:], axis=1)
    return np.hypot(tip, np.degrees(angles))


def slower_than_stop(
    machine: Machine,
    chart: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    lam: np.ndarray,
    time_before_s: np.ndarray,
    time_after_s: np.ndarray,
) -> np.ndarray:
    """``(K,)``: which corners' blends (half-width ``lam`` in σ, the legs' velocities per σ
    ``a``, ``b`` ``(K, 6)`` in chart ``chart``) cost more than their stop (module docstring),
    between moves of programmed times ``time_before_s`` and ``time_after_s``. A corner with
    no blend (λ ≤ 0) or no finite time is never one."""
    lam = np.asarray(lam, dtype=float)
    width_s = float(np.max(np.asarray(machine.acceleration_max) / np.asarray(machine.jerk_max)))
    # Per unit of the length the planner averages along (the tip's mm and the angles'
    # degrees, `control.feed._smoothing_length`), not per σ: σ runs one move a unit, and
    # where two moves' rates differ, σ̇ changes with them through the blend while the speed
    # does not; the blend's own curvature is the change of the legs' directions.
    rate_a, rate_b = _length_rate(a), _length_rate(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        unit_a, unit_b = a / rate_a[:, None], b / rate_b[:, None]
        span = (lam * 0.5 * (rate_a + rate_b))[:, None]  # λ in that length
        delta = np.abs(unit_b - unit_a)
        acc = ETA * _component_limits(machine, chart, "acceleration")
        jerk = GAMMA * _component_limits(machine, chart, "jerk")
        vel = _component_limits(machine, chart, "velocity")
        by_acc = np.sqrt(acc * span / (_SECOND * delta))
        by_jerk = np.cbrt(jerk * span**2 / (_THIRD * delta))
        speed_blend = np.min(np.fmin(by_acc, by_jerk), axis=1)
        legs = np.maximum(np.abs(unit_a), np.abs(unit_b))
        speed_feed = np.fmin(
            np.fmin(rate_a / time_before_s, rate_b / time_after_s),
            np.min(vel / legs, axis=1),
        )
        # t_a: to rest at the share of the acceleration limits the planner's plans use
        # (`control.feed._other_share`: η where A / J is long, the whole limit where short).
        share = ETA if width_s > LIGHT_FROM_S else 1.0
        stop_s = speed_feed / np.min(acc * (share / ETA) / legs, axis=1)
        r = speed_blend / speed_feed
        crawl_s = 2.0 * span[:, 0] * (1.0 / speed_blend - 1.0 / speed_feed)
        saved_s = width_s * r + stop_s * r * (2.0 - r)  # NaN where no rate: not usable
    # The vector chart's angles are the tool axis's, not the rotary joints' the planner's
    # length counts (at A 20° C turns three times the axis's angle): not estimated there
    # (five_axis_demo in mode vector stopped 3 of its chamfer corners, 25.49 -> 25.66 s).
    usable = (lam > 0.0) & (np.asarray(chart) != VECTOR)
    usable &= (rate_a > 0.0) & (rate_b > 0.0) & np.isfinite(speed_feed)
    usable &= (speed_feed > 0.0) & np.isfinite(stop_s)
    return usable & (r < 1.0) & (crawl_s > saved_s)
