"""The circular test of ISO 230-4: the fit, the ellipse a servo mismatch draws, the reversal
spikes of friction, the scenario and its polar plot."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.evaluate.circular_test import circular_test, fit_ellipse
from machine_sim.machine.model import Machine, load_machine
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).parents[1]
BALLBAR = ROOT / "scenarios" / "ballbar_xy.toml"
FEED_MM_S = 1000.0 / 60.0


def test_the_fit_recovers_an_ellipse_and_a_centre_offset() -> None:
    rng = np.random.default_rng(230)
    theta = rng.uniform(-np.pi, np.pi, 4000)
    dr = 2e-3 + 3e-3 * np.cos(2 * (theta - np.radians(30.0))) + 1e-3 * np.cos(theta - 1.0)
    figures, residual = fit_ellipse(theta, dr)
    assert figures["ellipse_amplitude_mm"] == pytest.approx(6e-3, abs=1e-12)
    assert figures["ellipse_axis_deg"] == pytest.approx(30.0, abs=1e-9)
    assert figures["centre_offset_mm"] == pytest.approx(1e-3, abs=1e-12)
    assert figures["mean_mm"] == pytest.approx(2e-3, abs=1e-12)
    np.testing.assert_allclose(residual, 0.0, rtol=0, atol=1e-12)


def test_a_perfect_circle_has_no_deviation() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    theta = 2.0 * np.pi * t / 2.0
    tip = np.stack((50 * np.cos(theta), 50 * np.sin(theta), np.full_like(t, 10.0)), -1)
    runs = circular_test(
        tip, tip, 1e-3, centre_mm=np.array([0.0, 0.0, 10.0]), radius_mm=50.0, plane="XY",
        feed_mm_min=60.0 * 50.0 * np.pi / 1e3 * 1e3,
    )  # fmt: skip
    assert set(runs) == {"ccw"}
    assert runs["ccw"]["circular_deviation_mm"] < 1e-12
    assert runs["ccw"]["covered_deg"] > 355.0


def _without(machine: Machine, *, damping: bool = True, friction: bool = True) -> Machine:
    """The machine with its joints' damping and / or friction loss taken out of the model (on
    MuJoCo's joints, ``friction_model = "mujoco"``, whose damping and frictionloss these are)."""
    model = copy.deepcopy(machine.model)
    if not damping:
        model.dof_damping[:] = 0.0
    if not friction:
        model.dof_frictionloss[:] = 0.0
    return dataclasses.replace(machine, model=model, friction_model="mujoco")


def _ballbar(machine: Machine, servo: str = "", tmp_path: Path | None = None) -> dict:
    """The ballbar scenario's circular test on ``machine``, with ``servo`` (TOML lines) as
    its ``[servo]`` section."""
    scenario = load_scenario(BALLBAR)
    if servo:
        assert tmp_path is not None
        text = BALLBAR.read_text().replace(
            'path = "programs/', f'path = "{BALLBAR.parent}/programs/'
        )
        path = tmp_path / "ballbar.toml"
        path.write_text(text + "\n[servo]\n" + servo)
        scenario = load_scenario(path)
    return run_scenario(scenario, machine=machine).report["circular_test"]


def test_a_gain_mismatch_without_velocity_feed_forward_draws_a_45_degree_ellipse() -> None:
    """Ideal servo, velocity feed-forward off: each axis lags by v c / kp (c its viscous
    damping), so with Ky = 2 Kx the circle becomes an ellipse along ±45° of half-amplitude
    (v/2)|1/Kx - 1/Ky|."""
    base = _without(load_machine(), friction=False)
    kp, kd = np.array(base.kp), np.array(base.kd)
    kp[1], kd[1] = 2.0 * kp[1], np.sqrt(2.0) * kd[1]
    machine = dataclasses.replace(base, kp=kp, kd=kd, ff_velocity=np.zeros(5))
    dofs = list(machine.dof_adr)
    gain = machine.kp[:2] * 1e3 / machine.model.dof_damping[dofs][:2]  # 1/s
    expected = 0.5 * FEED_MM_S * abs(1.0 / gain[0] - 1.0 / gain[1])
    test = _ballbar(machine)
    for direction, axis in (("ccw", 45.0), ("cw", -45.0)):
        run = test[direction]
        assert run["ellipse_axis_deg"] == pytest.approx(axis, abs=5.0)
        assert 0.5 * run["ellipse_amplitude_mm"] == pytest.approx(expected, rel=0.10)


def test_the_cascade_with_kx_not_ky_draws_the_first_order_ellipse(tmp_path: Path) -> None:
    """Cascade servo, velocity feed-forward off, position gains Kx = 30 /s, Ky = 60 /s: each
    axis lags by v / K, the ellipse lies along ±45° (5°) with half-amplitude
    (v/2)|1/Kx - 1/Ky| (10 %): the ballbar's textbook gain mismatch."""
    kx, ky = 30.0, 60.0
    servo = (
        'structure = "cascade"\nvelocity_feed_forward = 0.0\n'
        f"[servo.axes.X]\nposition_gain_per_s = {kx}\n[servo.axes.Y]\nposition_gain_per_s = {ky}\n"
    )
    test = _ballbar(_without(load_machine(), friction=False), servo, tmp_path)
    expected = 0.5 * FEED_MM_S * abs(1.0 / kx - 1.0 / ky)
    for direction, axis in (("ccw", 45.0), ("cw", -45.0)):
        run = test[direction]
        assert run["ellipse_axis_deg"] == pytest.approx(axis, abs=5.0)
        assert 0.5 * run["ellipse_amplitude_mm"] == pytest.approx(expected, rel=0.10)


def test_reversal_spikes_are_friction_and_friction_feed_forward_shrinks_them(
    tmp_path: Path,
) -> None:
    """Cascade servo without friction feed-forward: every quadrant crossing, where one axis
    reverses against its friction, spikes (the velocity loop's integral must turn the
    friction over), far above a frictionless machine's. Feeding the friction law forward
    shrinks every spike to less than half."""
    cascade = 'structure = "cascade"\n'
    bare = _ballbar(load_machine(), cascade + "friction_feed_forward = 0.0\n", tmp_path)
    fed = _ballbar(load_machine(), cascade, tmp_path)
    frictionless = _ballbar(_without(load_machine(), friction=False), cascade, tmp_path)
    for direction in ("ccw", "cw"):
        spikes = bare[direction]["reversal_spikes_mm"]
        assert min(spikes.values()) > 1e-3  # X reverses at 90 and 270 deg, Y at 0 and 180
        assert frictionless[direction]["reversal_spike_max_mm"] < 0.1 * min(spikes.values())
        for crossing, spike in fed[direction]["reversal_spikes_mm"].items():
            assert spike < 0.5 * spikes[crossing], (direction, crossing)


def test_the_ballbar_scenario_prints_its_figures_and_writes_the_polar_plot(
    tmp_path: Path, capsys
) -> None:
    plot, report = tmp_path / "ballbar.png", tmp_path / "ballbar.json"
    code = main(["run", str(BALLBAR), "--test-plot", str(plot), "--report", str(report)])
    out = capsys.readouterr().out
    assert code == 0
    assert "circular test (ISO 230-4), R 50 mm in XY" in out and "test plot: " in out
    from PIL import Image

    assert Image.open(plot).size[0] > 400
    figures = json.loads(report.read_text())["circular_test"]
    assert figures["ccw"]["covered_deg"] > 350.0 and figures["cw"]["covered_deg"] > 350.0


def test_a_test_plot_without_a_circular_test_exits_2(tmp_path: Path, capsys) -> None:
    code = main(["run", str(ROOT / "scenarios" / "pole_pass.toml"), "--test-plot", "x.png"])
    err = capsys.readouterr().err
    assert code == 2 and "--test-plot" in err and "[circular_test]" in err


def test_a_circular_expectation_without_the_test_exits_2(tmp_path: Path, capsys) -> None:
    text = (ROOT / "scenarios" / "pole_pass.toml").read_text()
    scenario = tmp_path / "s.toml"
    scenario.write_text(text.replace("[expect]\n", "[expect]\nmax_circular_deviation_mm = 0.01\n"))
    code = main(["run", str(scenario)])
    err = capsys.readouterr().err
    assert code == 2 and "max_circular_deviation_mm" in err and "[circular_test]" in err
