"""Where the planner lowers its plan around a sample over a limit, for a program: the nodes
along the length the S-curve averages (the tip's mm at the feed), not along σ, which runs one
move a unit (`machine_sim.control.feed._Planner._reach`)."""

from __future__ import annotations

import functools
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from machine_sim.bench.program_blending import plan_program
from machine_sim.control import feed
from machine_sim.programs.generate import contour_program


def test_the_reach_is_the_dense_table_along_the_averaged_length() -> None:
    """On seeded segments whose nodes' length rate changes 50-fold from move to move (as a
    program's σ does), `_reach` gives each sample the nodes whose averaged length lies within
    the reach of the sample's, w cycles at the segment's fastest speed in that length, and the
    nearest node beyond it either side: as a (nodes × samples) table finds them."""
    rng = np.random.default_rng(1210)
    for _ in range(40):
        m = int(rng.integers(3, 1500))
        s = np.linspace(0.0, rng.uniform(1.0, 40.0), m)
        rate_per_move = rng.uniform(0.2, 10.0, int(np.ceil(s[-1])) + 1)  # mm per σ, per move
        step = rate_per_move[np.floor(s[:-1]).astype(int)] * np.diff(s)
        total = np.concatenate(([0.0], np.cumsum(step)))
        x = rng.uniform(0.01, 100.0, m)
        seg = SimpleNamespace(
            s=s, x=x, nodes=slice(0, m), length_kind=0, width_max=int(rng.integers(1, 120))
        )
        plan = SimpleNamespace(dt_s=1e-3, lengths=(total, total))
        plan._averaged_length = functools.partial(feed._Planner._averaged_length, plan)
        n_bad = int(rng.integers(1, 200))
        s_bad = np.sort(rng.uniform(0.0, s[-1], n_bad))
        lo, count = feed._Planner._reach(plan, seg, s_bad)  # type: ignore[arg-type]
        along, rate = feed._segment_length(total, slice(0, m), s)
        reach = float(np.max(rate * np.sqrt(x))) * seg.width_max * 1e-3
        at = np.interp(s_bad, s, along)
        for i in range(n_bad):
            inside = np.abs(along - at[i]) <= reach
            below = np.flatnonzero(along < at[i] - reach)
            above = np.flatnonzero(along > at[i] + reach)
            want = set(np.flatnonzero(inside).tolist())
            want |= {int(below[-1])} if len(below) else set()
            want |= {int(above[0])} if len(above) else set()
            got = set(range(int(lo[i]), int(lo[i] + count[i])))
            assert got == want, (i, at[i], reach)


def test_a_blended_contour_is_faster_than_its_exact_stops(tmp_path: Path) -> None:
    """Two loops of the seeded contour (12 mm links carrying on into 58 mm sides, tangent
    arcs of 2-8 mm; trunnion_ac, G64 P0.01): blended, the cycle is within 1.10x of the
    programmed time (rapids at their joint-limited optimum) and below the exact stops', with
    every joint within its limits. With the lowering's reach in σ, each link's blend held
    40 mm of the side after it at half its feed: 25.50 s blended against 25.44 s in exact
    stops (now 24.56 s; programmed 23.26 s)."""
    file = tmp_path / "contour.ngc"
    file.write_text(contour_program(2, seed=0))
    blended = plan_program(file, "trunnion_ac", exact_stops=False)
    exact = plan_program(file, "trunnion_ac", exact_stops=True)
    assert blended["cycle_s"] <= 1.10 * blended["programmed_rapid_optimum_s"]
    assert blended["cycle_s"] < 0.98 * exact["cycle_s"]
    assert blended["max_ratio"] <= 1.0 + 1e-6
    assert exact["max_ratio"] <= 1.0 + 1e-6
