"""A dwell in the modes whose inverse kinematics needs σ strictly increasing (vector, mi): the
held samples step σ by two units in the last place each (control/dwell.py), also where σ
stands one ulp below a power of two and the steps cross into the next binade (NX's CLSF shape:
its DELAY/0.3 at σ = 2 - 2.2e-16, which crashed with "a dwell's σ steps reached the samples
after it" before)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.bench.cam_shapes import NX_CLSF, scenario_toml
from machine_sim.control.dwell import _strictly_increasing
from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, model_path, time_passes
from machine_sim.scenario import load_scenario

DT_S = 1e-3
DELAY_S = 0.3  # NX_CLSF's DELAY/0.3


@pytest.mark.parametrize(
    "sigma",
    [0.0, np.nextafter(1.0, 0.0), np.nextafter(2.0, 0.0), np.nextafter(4.0, 0.0), 100.0],
    ids=["zero", "below-1", "below-2", "below-4", "100"],
)
def test_held_samples_step_two_ulps_each_across_a_binade(sigma) -> None:
    hold = 300
    # The stop sample, then its held copies, then the pass moving on by 1e-7.
    before = np.r_[sigma - 1e-7 if sigma > 0 else [], sigma]
    held = np.r_[before, np.full(hold, sigma), sigma + 1e-7]
    out = _strictly_increasing(held, np.array([len(before) - 1]), np.array([hold]))
    assert np.all(np.diff(out) > 0.0)
    steps = out[len(before) : len(before) + hold]
    # Two ulps a sample, counted in the float's own steps (monotonic across binades).
    ulps = steps.view(np.int64) - np.float64(sigma).view(np.int64)
    np.testing.assert_array_equal(ulps, 2 * np.arange(1, hold + 1))
    assert float(steps[-1] - sigma) <= 2 * hold * np.spacing(2 * max(sigma, 1.0))


@pytest.mark.parametrize("mode", ["vector", "mi"])
def test_nx_clsf_dwell_holds_in_vector_and_mi(tmp_path: Path, mode: str) -> None:
    def timed(text: str):
        (tmp_path / "nx.cls").write_text(text, encoding="utf-8")
        toml = tmp_path / "nx.toml"
        toml.write_text(scenario_toml("nx.cls").replace('"tcp"', f'"{mode}"'), encoding="utf-8")
        scenario = load_scenario(toml)
        machine = load_machine(model_path(scenario.machine.model, scenario.path))
        path = build_path(scenario, machine)[0]
        return path, time_passes(scenario, path, path.poses.machine, DT_S, lower_bound=False)[0]

    path, tp = timed(NX_CLSF)
    _, plain = timed(NX_CLSF.replace("DELAY/0.3\n", ""))
    assert np.all(np.diff(tp.sigma) > 0.0)
    assert tp.n_samples == plain.n_samples + round(DELAY_S / DT_S)
    assert tp.cycle_time_s == pytest.approx(plain.cycle_time_s + DELAY_S, abs=1e-12)
    # The held samples: σ within 2 · 300 ulps of the stop, the tip still to 1e-9 mm.
    point = int(np.flatnonzero(path.program.dwell_s > 0)[0])
    stop = float(point * path.sub)
    at = np.flatnonzero(np.abs(tp.sigma - stop) <= 1e-9)
    assert len(at) >= round(DELAY_S / DT_S) + 1
    np.testing.assert_allclose(tp.tip_mm[at] - tp.tip_mm[at[0]], 0.0, rtol=0, atol=1e-9)
