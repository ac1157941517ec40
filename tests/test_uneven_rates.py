"""Where the length the feed planner averages along changes its rate by a large factor across
a corner (a joint-straight move that turns C by 1 287° next to one that turns it by 27°), the
corner keeps its stop ("uneven moves"), and where the cubic spline from that length to σ still
overshoots, only the stretch that overshot is made linear (`feed._monotone`).

Before, the whole segment went linear: σ̇ stepped at every fine node, each round of the
planner found new jerk excesses and lowered the plan again, and seed 1066 of the property
generator in mode axis (9 moves) grew from a 106 s plan to hours without finishing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from machine_sim.control.feasibility import FEASIBLE_RTOL, limit_ratios
from machine_sim.control.feed import _monotone
from machine_sim.control.timing import Limits
from machine_sim.machine.model import load_machine
from machine_sim.programs.generate import property_program
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

DT_S = 1e-3


def _jumping_length() -> tuple[np.ndarray, np.ndarray]:
    """Nodes σ (uniform) and a length whose rate per σ drops 25× within two nodes."""
    s = np.linspace(0.0, 4.0, 129)
    rate = np.where(s < 2.0, 25.0, 1.0)
    rate[64] = 13.0  # the blend: two nodes from one rate to the other
    length = np.concatenate(([0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(s))))
    return s, length


def test_only_the_stretch_that_overshot_is_linear() -> None:
    s, length = _jumping_length()
    u_t = np.linspace(0.0, length[-1], 20_001)
    spline = CubicSpline(length, s)(u_t)
    spline[0], spline[-1] = 0.0, s[-1]
    assert not np.all(np.diff(spline) > 0.0)  # the case: the spline overshoots
    sigma = _monotone(spline.copy(), u_t, length, s)
    assert np.all(np.diff(sigma) > 0.0)
    linear = np.interp(u_t, length, s)
    changed = sigma != spline
    # Linear where it changed; the spline's own values elsewhere: on most of the segment, and
    # on every sample more than a few nodes' length from the jump.
    np.testing.assert_allclose(sigma[changed], linear[changed], rtol=0.0, atol=1e-12)
    assert np.count_nonzero(changed) < 0.1 * len(u_t)
    far = np.abs(np.interp(u_t, length, s) - 2.0) > 5 * (s[1] - s[0])
    assert not np.any(changed & far)


def test_a_monotone_spline_is_returned_as_it_is() -> None:
    s = np.linspace(0.0, 4.0, 129)
    length = 3.0 * s + 0.1 * np.sin(s)
    u_t = np.linspace(0.0, length[-1], 5_001)
    spline = CubicSpline(length, s)(u_t)
    assert np.all(np.diff(spline) > 0.0)
    np.testing.assert_array_equal(_monotone(spline.copy(), u_t, length, s), spline)


@pytest.fixture(scope="module")
def timed_1066(tmp_path_factory):
    file = Path(tmp_path_factory.mktemp("uneven")) / "seed1066.ngc"
    file.write_text(property_program(1066))
    scenario = parse_scenario({"program": {"path": str(file), "mode": "axis"}}, str(file))
    path, _, _ = build_path(scenario, load_machine())
    held = path.poses.machine
    return path, held, time_passes(scenario, path, held, DT_S, lower_bound=True)


def test_a_corner_of_uneven_rates_in_the_planners_length_keeps_its_stop(timed_1066) -> None:
    path, _, _ = timed_1066
    # Moves 4-7: C by 1 287°, A C by 24° / 27°, C by 1 264°; their corners are uneven in
    # tip mm + rotary degrees (the chart's rad made them even). The summary's reasons say so
    # even though no corner of the program blends.
    assert path.mode_blends is None
    assert list(path.corner_reason[3:7]) == ["uneven moves"] * 4
    assert path.corner_reason[7] == "zero-length move"


def test_the_program_that_grew_without_end_is_planned(timed_1066) -> None:
    _, held, timed = timed_1066
    cycle = sum(tp.cycle_time_s for tp in timed)
    bound = sum(tp.cycle_time_lower_bound_s for tp in timed)
    # 20.24 s against a velocity-and-acceleration bound of 19.27 s (C at its limits)
    assert cycle <= 1.2 * bound, (cycle, bound)
    lim = Limits.of(held, (1.0, 1.0, 1.0)).as_tuple()
    for tp in timed:
        assert float(limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, lim).ratio.max()) <= 1 + FEASIBLE_RTOL
