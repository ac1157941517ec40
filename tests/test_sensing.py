"""The controller's sensing and nominal model ([servo]): the ideal limit, encoder quantisation,
delay, model mismatch and the following-error alarm, on a small ballbar circle."""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.machine.model import Machine, load_machine
from machine_sim.run import run_scenario
from machine_sim.scenario import parse_scenario

ROOT = Path(__file__).parents[1]
RADIUS_MM = 10.0


@pytest.fixture(scope="module")
def small_circle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ballbar program and scenario of scenarios/ at R = 10 mm (a fifth of the time)."""
    out = tmp_path_factory.mktemp("circle")
    program = (ROOT / "scenarios" / "programs" / "ballbar_xy.ngc").read_text()
    (out / "circle.ngc").write_text(program.replace("50", "10"))
    scenario = (ROOT / "scenarios" / "ballbar_xy.toml").read_text()
    scenario = scenario.replace('"programs/ballbar_xy.ngc"', '"circle.ngc"')
    scenario = scenario.replace("radius_mm = 50.0", f"radius_mm = {RADIUS_MM}")
    (out / "circle.toml").write_text(scenario)
    return out / "circle.toml"


def _run(scenario: Path, servo: dict, machine: Machine | None = None):
    data = tomllib.loads(scenario.read_text())
    if servo:
        data["servo"] = servo
    return run_scenario(parse_scenario(data, str(scenario)), machine=machine)


def _tracking_error(result) -> np.ndarray:
    return result.axes_ref.q[:, :2] - result.axes_sim.q[:, :2]  # X, Y (mm)


@pytest.fixture(scope="module")
def ideal(small_circle: Path):
    return _run(small_circle, {})


@pytest.fixture(scope="module")
def frictionloss() -> Machine:
    """The packaged machine on MuJoCo's friction (``friction_model = "mujoco"``): there the
    ideal and the sensed laws feed the same friction forward, so their difference is the
    sensing alone. Under LuGre the ideal law feeds the plant's own friction forward and a
    sensed one the nominal law along the reference (2.4 um apart at the circle's reversals
    with 1 nm counts)."""
    return dataclasses.replace(load_machine(), friction_model="mujoco")


@pytest.fixture(scope="module")
def ideal_frictionloss(small_circle: Path, frictionloss: Machine):
    return _run(small_circle, {}, frictionloss)


def test_default_servo_settings_are_the_ideal_loop_bit_for_bit(small_circle, ideal) -> None:
    explicit = _run(
        small_circle,
        {"delay_cycles": 0, "inertia_error": 0.0, "friction_error": 0.0, "axes": {}},
    )
    np.testing.assert_array_equal(explicit.axes_sim.q, ideal.axes_sim.q)


def test_a_fine_encoder_without_delay_reproduces_the_ideal_servo(
    small_circle, frictionloss, ideal_frictionloss
) -> None:
    """1 nm counts: the sensed loop (quantised positions, velocity by backward difference)
    tracks as the ideal one. What remains is the difference's half-cycle lag of the velocity,
    largest at the stops, where the axes accelerate hardest: 1.3 um at most, 0.1 um RMS
    (measured), against 14 um of servo error. On MuJoCo's friction (`frictionloss`)."""
    ideal = ideal_frictionloss
    counts = {"encoder_counts_per_mm": 1e6}
    fine = _run(small_circle, {"axes": {"X": counts, "Y": counts}}, frictionloss)
    diff = _tracking_error(fine) - _tracking_error(ideal)
    assert np.abs(diff).max() < 2e-3  # mm
    assert diff.std() < 2e-4  # mm
    assert fine.report["errors"]["e_servo_mm"]["max_abs"] == pytest.approx(
        ideal.report["errors"]["e_servo_mm"]["max_abs"], abs=2e-3
    )  # the largest contour error sits at a reversal, where the lag above is largest


def test_an_encoder_count_adds_quantisation_noise_of_q_over_root_12(
    small_circle, frictionloss, ideal_frictionloss
) -> None:
    """10 um counts with a 200 Hz velocity filter: the tracking error gains noise of about
    q / sqrt(12) = 2.89 um RMS on each moving axis. On MuJoCo's friction (`frictionloss`):
    under LuGre the difference also holds the two laws' friction feed-forward (2.0 um RMS)."""
    counts = {"encoder_counts_per_mm": 100.0}
    servo = {"axes": {"X": counts, "Y": counts}, "velocity_filter_hz": 200.0}
    coarse = _run(small_circle, servo, frictionloss)
    ideal = ideal_frictionloss
    noise = (_tracking_error(coarse) - _tracking_error(ideal)).std(axis=0)
    np.testing.assert_allclose(noise, 0.01 / np.sqrt(12.0), rtol=0.25)


def test_a_computation_delay_adds_lag_in_proportion(small_circle, ideal) -> None:
    lag = [
        (_tracking_error(_run(small_circle, {"delay_cycles": d})) - _tracking_error(ideal)).std()
        for d in (1, 3)
    ]
    assert lag[0] > 1e-3  # mm: one cycle of delay is visible
    assert 2.5 < lag[1] / lag[0] < 3.5


def test_an_inertia_mismatch_changes_the_tracking_and_gravity_off_is_nothing_on_x_y(
    small_circle, ideal
) -> None:
    heavier = _run(small_circle, {"inertia_error": 0.5})
    assert np.abs(_tracking_error(heavier) - _tracking_error(ideal)).max() > 1e-5
    level = _run(small_circle, {"gravity_feed_forward": False})
    # X and Y are level: their bias force is the Coriolis terms of the moving table alone,
    # which move them by picometres (measured 2e-11 mm).
    np.testing.assert_allclose(_tracking_error(level), _tracking_error(ideal), rtol=0, atol=1e-9)


def test_the_following_error_alarm_exits_1_naming_the_axis_and_keeps_the_partial_arrays(
    small_circle: Path, tmp_path: Path, capsys
) -> None:
    scenario = tmp_path / "alarm.toml"
    text = small_circle.read_text().replace("circle.ngc", str(small_circle.parent / "circle.ngc"))
    scenario.write_text(
        text + "\n[servo]\ndelay_cycles = 3\n[servo.axes.X]\nfollowing_error_limit_mm = 0.002\n"
    )
    report = tmp_path / "alarm.json"
    code = main(["run", str(scenario), "--report", str(report)])
    err = capsys.readouterr().err
    assert code == 1
    assert "axis X: following error alarm" in err and "exceeds the limit 0.002 mm" in err
    assert (tmp_path / "alarm.partial.npz").exists()


@pytest.mark.parametrize(
    ("servo", "match"),
    [
        (
            "[servo.axes.B]\nencoder_counts_per_rev = 1e6\n",
            r"\[servo.axes.B\].*an axis of trunnion_ac",
        ),
        ("[servo.axes.X]\nencoder_counts_per_rev = 1e6\n", r"encoder_counts_per_rev.*linear axis"),
        ("[servo.axes.C]\nfollowing_error_limit_mm = 1\n", r"following_error_limit_mm.*rotary"),
        ("[servo]\ndelay_cycles = -1\n", r"\[servo\] delay_cycles = -1: expected"),
        ("[servo]\nvelocity_filter = 100\n", r"\[servo\] velocity_filter: unknown key"),
    ],
)
def test_bad_servo_settings_exit_2_naming_the_key(
    small_circle: Path, tmp_path: Path, capsys, servo: str, match: str
) -> None:
    scenario = tmp_path / "bad.toml"
    text = small_circle.read_text().replace("circle.ngc", str(small_circle.parent / "circle.ngc"))
    scenario.write_text(text + "\n" + servo)
    code = main(["run", str(scenario)])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    import re

    assert re.search(match, err), err


def test_saturating_drives_show_in_the_report_and_the_recording(
    small_circle, ideal, tmp_path
) -> None:
    """X's drive cut to half the peak force the circle asks of it saturates; Y's does not."""
    import dataclasses

    from test_recording import Recording

    from machine_sim.evaluate.recording_stream import write_recording
    from machine_sim.machine.model import load_machine
    from machine_sim.scenario import load_scenario

    machine = load_machine()
    half = 0.5 * ideal.report["servo"]["axes"]["X"]["peak_drive_effort"]
    weak = dataclasses.replace(machine, force_max=machine.force_max * np.r_[half, 1, 1, 1, 1])
    result = run_scenario(load_scenario(small_circle), machine=weak)
    axes = result.report["servo"]["axes"]
    assert axes["X"]["saturated_cycles"] > 0 and axes["Y"]["saturated_cycles"] == 0
    assert axes["X"]["peak_drive_effort"] == pytest.approx(1.0, abs=1e-12)
    assert result.saturated is not None
    assert int(result.saturated[:, 0].sum()) == axes["X"]["saturated_cycles"]
    path = write_recording(result, tmp_path / "weak.rrd", machine=weak)
    _, effort = Recording(path).series("axes/X/effort", "Scalars:scalars")
    assert np.abs(effort).max() == pytest.approx(1.0, abs=1e-12)
    _, following = Recording(path).series("axes/X/following_error", "Scalars:scalars")
    assert np.abs(following).max() > 0.0


def test_the_machine_files_servo_is_the_default_and_a_scenario_overrides_it_key_by_key(
    small_circle: Path, tmp_path: Path
) -> None:
    import shutil

    from machine_sim.machine.model import load_machine

    models = ROOT / "models"
    model = tmp_path / "tuned.xml"
    shutil.copy(models / "trunnion_ac.xml", model)
    limits = (models / "trunnion_ac.toml").read_text()  # [servo] is its last table
    limits = limits.replace("delay_cycles = 0\n", "delay_cycles = 2\n", 1)
    limits += "\n[servo.axes.X]\nencoder_counts_per_mm = 1000.0\n"
    model.with_suffix(".toml").write_text(limits)
    machine = load_machine(model)
    assert machine.servo_defaults.delay_cycles == 2
    from machine_sim.machine.servo_schema import ServoSpec

    merged = ServoSpec.model_validate({"delay_cycles": 0}).over(machine.servo_defaults)
    assert merged.delay_cycles == 0 and merged.axes["X"].encoder_counts_per_mm == 1000.0
    data = tomllib.loads(small_circle.read_text())
    data["machine"] = {"model": str(model)}
    report = run_scenario(parse_scenario(data, str(small_circle))).report["servo"]
    assert report["delay_cycles"]["X"] == 2 and report["axes"]["X"]["encoder_count"] == 1e-3


def test_a_sweep_over_the_servo_plots_e_s_and_the_circular_deviation(
    small_circle: Path, tmp_path: Path
) -> None:
    import json

    sweep = tmp_path / "servo.toml"
    sweep.write_text(
        f'name = "servo"\nbase = "{small_circle}"\nstage = "machine"\n'
        "[parameters]\ndelay_cycles = [0, 4]\n"
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    by_delay = {r["delay_cycles"]: r for r in rows}
    assert set(by_delay) == {0, 4} and all(r["status"] == "ok" for r in rows)
    assert by_delay[4]["circular_deviation_mm"] > by_delay[0]["circular_deviation_mm"] > 0
    assert by_delay[0]["case_id"] != by_delay[4]["case_id"]
    assert (out / "servo.png").stat().st_size > 10_000


def test_a_cutting_force_at_tooth_passing_frequency_shakes_the_tip(small_circle, ideal) -> None:
    """200 N in X and Y at 40 Hz (a 4-tooth cutter at 600 rpm), unknown to the controller:
    the tracking error gains an oscillation near F / kp and the report still runs."""
    shaken = _run(small_circle, {"disturbance_n": [200.0, 200.0, 0.0], "disturbance_hz": 40.0})
    extra = (_tracking_error(shaken) - _tracking_error(ideal)).std(axis=0)
    assert np.all(extra > 1e-3)  # mm: 200 N over kp (10-16 N/um) is 12-19 um in amplitude
    assert shaken.report["servo"]["axes"]["X"]["peak_drive_effort"] > 0.0


def test_a_servo_sweep_plots_the_circle_against_kv_and_the_encoder(
    small_circle: Path, tmp_path: Path
) -> None:
    """The cascade's Kv and the encoder resolution as sweep parameters: four cases on the small
    circle; servo.png is written, each row has its circular deviation, and coarser counts
    (10 um) deviate more than fine ones (0.1 nm) at either gain."""
    from machine_sim.sweep import run_sweep

    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'base = "{small_circle}"\nstage = "machine"\n'
        "[parameters]\nposition_gain_per_s = [30.0, 60.0]\nencoder_counts_per_mm = [1e7, 100.0]\n"
        '[set]\nservo.structure = "cascade"\n'
    )
    out = tmp_path / "out"
    result = run_sweep(sweep, out, workers=2, quiet=True, log=lambda _: None)
    assert result.ran == 4
    assert (out / "servo.png").stat().st_size > 10_000
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    by = {(r["position_gain_per_s"], r["encoder_counts_per_mm"]): r for r in rows}
    for kv in (30.0, 60.0):
        fine, coarse = by[kv, 1e7], by[kv, 100.0]
        assert coarse["circular_deviation_mm"] > 2.0 * fine["circular_deviation_mm"]
