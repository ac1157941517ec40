"""End to end: scenarios on the machine, the error split, the recording, exit codes."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
from test_recording import Recording, _unstrip

from machine_sim.cli import main
from machine_sim.evaluate.recording_stream import write_recording
from machine_sim.machine.model import load_machine
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).parents[1]
MACHINE_SCENARIOS = sorted(
    str(p.relative_to(ROOT / "scenarios"))
    for p in [*(ROOT / "scenarios").glob("*.toml"), *(ROOT / "scenarios").glob("programs/*.toml")]
    if not p.name.startswith(("paper_", "sweep_"))
)
SMALL = """
name = "small"
[surface]
paper = "bicubic"
scale = 10.0
[toolpath]
n = 3
method = "mi"
order = 3
direction = "u"
[machine]
feed_mm_min = 3000
part_offset_mm = [-30.0, -30.0, 0.0]
"""


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# Per machine scenario, what `reports` found comparing its servo simulated both ways.
BOTH_WAYS: dict[str, list[str]] = {}


def _simulate_both_ways(name: str):
    """`simulate` that runs the servo loops twice, MuJoCo's steps called in C from the
    compiled loops and from Python, and records under ``name`` every array that differs."""
    from machine_sim.control import servo
    from machine_sim.control.servo import simulate

    def both_ways(*args, **kwargs):
        results = []
        for compiled in (True, False):
            servo._COMPILED_LOOP = compiled
            try:
                results.append(simulate(*args, **{**kwargs, "progress": None}))
            finally:
                servo._COMPILED_LOOP = True
        fast, slow = results
        differ = BOTH_WAYS.setdefault(name, [])
        for field in dataclasses.fields(fast):
            a, b = getattr(fast, field.name), getattr(slow, field.name)
            same = np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b
            if not same:
                differ.append(field.name)
        return fast

    return both_ways


class _Reports:
    """The machine scenarios' command-line reports, each scenario run when a test first reads
    it (its servo simulated both ways, `_simulate_both_ways`). Under pytest-xdist the workers
    share them: a scenario is run by the first worker to read it, under a lock, and its report
    and `BOTH_WAYS` entry written to the session's directory for the others to read; so the
    scenarios' tests spread over the workers and no scenario is run twice."""

    def __init__(self, out: Path, shared: Path | None) -> None:
        self._out, self._shared, self._got = out, shared, {}

    def __getitem__(self, name: str) -> dict:
        if name not in self._got:
            self._got[name] = self._run(name) if self._shared is None else self._read(name)
        return self._got[name]

    def _run(self, name: str) -> dict:
        from machine_sim import window

        report = self._out / f"{name.replace('/', '_')}.json"
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(window, "simulate", _simulate_both_ways(name))
            scenario = str(ROOT / "scenarios" / name)
            code = main(["run", scenario, "--quiet", "--report", str(report)])
        return {"exit": code, **json.loads(report.read_text())}

    def _read(self, name: str) -> dict:
        import fcntl

        assert self._shared is not None
        stem = self._shared / name.replace("/", "_")
        done = stem.with_suffix(".json")
        with stem.with_suffix(".lock").open("w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released on close
            if not done.exists():
                got = {"report": self._run(name), "both_ways": BOTH_WAYS.get(name)}
                partial = stem.with_suffix(".partial")
                partial.write_text(json.dumps(got))
                partial.replace(done)
            got = json.loads(done.read_text())
        if got["both_ways"] is not None:
            BOTH_WAYS[name] = got["both_ways"]
        return got["report"]


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> _Reports:
    """Every machine scenario in scenarios/, run once through the command line (`_Reports`);
    its servo is simulated both ways (`_simulate_both_ways`, read by the test of that name)."""
    shared = None
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # The workers' base directories share a parent that is this session's alone.
        shared = tmp_path_factory.getbasetemp().parent / "machine_scenario_reports"
        shared.mkdir(exist_ok=True)
    return _Reports(tmp_path_factory.mktemp("reports"), shared)


@pytest.mark.parametrize("name", MACHINE_SCENARIOS)
def test_every_machine_scenario_simulates_the_same_in_c_and_from_python(
    reports: _Reports, name: str
) -> None:
    """Every machine scenario's servo (ideal, sensed, cascade, disturbed; programs and the
    machine tests), simulated with MuJoCo's steps called in C from the compiled loops and from
    Python: every array of every simulation the same, bit for bit. (One test a scenario, so
    that the workers share the scenarios out.)"""
    assert reports[name]["exit"] in (0, 1)  # run to its report
    assert name in BOTH_WAYS, "its servo was simulated"
    assert BOTH_WAYS[name] == []


@pytest.mark.parametrize("name", MACHINE_SCENARIOS)
def test_scenario_meets_its_expectations(reports: _Reports, name: str) -> None:
    report = reports[name]
    failed = [e for e in report["expectations"] if not e["ok"]]
    assert report["exit"] == 0, failed
    assert report["expectations"], "every machine scenario states what it expects"


@pytest.mark.parametrize("name", MACHINE_SCENARIOS)
def test_a_scheduled_command_is_within_every_limit(reports: _Reports, name: str) -> None:
    """With feed scheduling on, the commanded path keeps every axis within its velocity,
    acceleration and jerk limits on every sample, so ruckig has nothing to fix: e_J < 1 µm,
    and the cycle is never shorter than the velocity-and-acceleration lower bound."""
    report = reports[name]
    if not report["feed_scheduling"]:
        pytest.skip("feed scheduling is off in this scenario (it shows the jerk-limit error)")
    feed = report["feed"]
    assert feed["command_limit_ratio_max"] <= 1.0 + 1e-6
    assert report["errors"]["e_jerk_mm"]["max_abs"] < 1e-3
    assert report["cutting_time_s"] >= feed["cutting_time_lower_bound_s"]


def test_mi_beats_ci_on_the_machine(reports: _Reports) -> None:
    """The paper's claim survives the machine: interpolation and total error, both patches."""
    for patch in ("bicubic", "biquadratic"):
        mi = reports[f"machine_{patch}_mi.toml"]["errors"]
        ci = reports[f"machine_{patch}_ci.toml"]["errors"]
        assert ci["e_interp_mm"]["max_abs"] > 10 * mi["e_interp_mm"]["max_abs"]
        assert ci["e_total_mm"]["max_abs"] > mi["e_total_mm"]["max_abs"]


def test_axis_linear_shows_the_nonlinearity_error_mi_avoids(reports: _Reports) -> None:
    axis = reports["axis_baseline.toml"]["errors"]["e_interp_mm"]["max_abs"]
    mi = reports["machine_bicubic_mi.toml"]["errors"]["e_interp_mm"]["max_abs"]
    assert axis > 100 * mi


def test_the_split_separates(tmp_path: Path) -> None:
    """Generous limits and stiff servos: e_J and e_S vanish and e_T = e_I. Tight jerk limits:
    e_J grows while e_I does not change (the interpolation does not know the machine)."""
    base = load_scenario(_write(tmp_path, SMALL))
    machine = load_machine()
    # Servo gains ×16 in stiffness and ×4 in damping: the natural frequency ×4, same damping.
    stiff = dataclasses.replace(machine, kp=machine.kp * 16, kd=machine.kd * 4)
    generous = base.model_copy(
        update={
            "machine": base.machine.model_copy(
                update={
                    "limits": base.machine.limits.model_copy(
                        update={
                            "velocity_scale": 10.0,
                            "acceleration_scale": 10.0,
                            "jerk_scale": 10.0,
                        }
                    )
                }
            )
        }
    )
    easy = run_scenario(generous, machine=stiff).report["errors"]
    # Measured 1.2 µm, 3.4 µm and 1.1 µm: the servo floor is MuJoCo's integrator bias
    # (a·h/2 in velocity) and the friction feed-forward at reversals (tests/test_sim.py).
    assert easy["e_jerk_mm"]["max_abs"] < 0.002
    assert easy["e_servo_mm"]["max_abs"] < 0.005
    assert abs(easy["e_total_mm"]["max_abs"] - easy["e_interp_mm"]["max_abs"]) < 0.002
    tight = base.model_copy(
        update={
            "machine": base.machine.model_copy(
                update={
                    "feed_scheduling": False,
                    "limits": base.machine.limits.model_copy(update={"jerk_scale": 0.2}),
                }
            )
        }
    )
    hard = run_scenario(tight).report["errors"]
    normal = run_scenario(base).report["errors"]
    assert hard["e_jerk_mm"]["max_abs"] > 10 * normal["e_jerk_mm"]["max_abs"]
    assert hard["e_interp_mm"]["max_abs"] == pytest.approx(
        normal["e_interp_mm"]["max_abs"], rel=0.05
    )


def test_recording_equals_the_result(tmp_path: Path) -> None:
    result = run_scenario(load_scenario(_write(tmp_path, SMALL)))
    path = write_recording(result, tmp_path / "run.rrd")
    rec = Recording(path)
    assert "sim_time" in rec.timelines
    for entity in ("world/workpiece/surface", "world/workpiece/poses"):
        assert entity in rec.static
    for signal in ("cmd", "ref", "sim"):
        strips = rec.static_value(f"world/workpiece/path/{signal}", "LineStrips3D:strips")
        tip = getattr(result, f"tool_{signal}").tip_mm
        # Stored as float32: 1e-4 mm is far below every error measured.
        np.testing.assert_allclose(_unstrip(strips), tip, rtol=0, atol=1e-4)
    t_ns, e_total = rec.series("errors/e_total_mm", "Scalars:scalars")
    np.testing.assert_allclose(t_ns, np.round(result.t_s * 1e9), rtol=0, atol=1)
    np.testing.assert_allclose(e_total[:, 0], result.errors["e_total_mm"], rtol=0, atol=1e-12)


def test_run_command_writes_report_and_recording(tmp_path: Path, capsys) -> None:
    sc = _write(tmp_path, SMALL)
    rrd = tmp_path / "out" / "run.rrd"
    assert main(["run", str(sc), "--rrd", str(rrd)]) == 0
    text = capsys.readouterr().out
    assert "interpolation" in text and "servo" in text and f"rerun {rrd}" in text
    report = json.loads(rrd.with_suffix(".json").read_text())
    assert report["method"] == "quadratic MI" and report["passes"] == 4
    assert rrd.stat().st_size > 100_000


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (("[machine]", "[machine]\nspeed = 3"), r"\[machine\] speed: unknown key"),
        (("feed_mm_min = 3000", "feed_mm_s = 50"), r"\[machine\] feed_mm_s: unknown key"),
        (
            ("feed_mm_min = 3000", "feed_mm_min = -5"),
            r"feed_mm_min = -5: expected greater than or equal to 1",
        ),
        (("\nn = 3\n", "\nn = 0\n"), r"\[toolpath\] n = 0"),
        (
            ("part_offset_mm = [-30.0, -30.0, 0.0]", "part_offset_mm = [-30.0, 400.0, 0.0]"),
            r"pass 0 .*axis Y = .* is (above|below) its travel limit",
        ),
        (
            ("part_offset_mm = [-30.0, -30.0, 0.0]", "part_offset_mm = [inf, 0.0, 0.0]"),
            r"\[machine\] part_offset_mm",
        ),
        (
            ("feed_mm_min = 3000", 'feed_mm_min = "3000"'),
            r"feed_mm_min = '3000': expected a valid number",
        ),
        (
            ("[machine]", '[machine]\nmodel = "nonexistent.xml"'),
            r"model = 'nonexistent.xml': .*nonexistent.xml: no such machine model file",
        ),
        (
            ('paper = "bicubic"', "control_points_mm = [[[0,0,0],[1,0,0]],[[0,0,0],[1,0,0]]]"),
            r"\[toolpath\]: .*normal",
        ),
    ],
)
def test_bad_scenarios_exit_2_naming_the_problem(
    tmp_path: Path, capsys, edit: tuple[str, str], match: str
) -> None:
    sc = _write(tmp_path, SMALL.replace(*edit))
    assert main(["run", str(sc), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert str(sc) in err
    assert __import__("re").search(match, err), err


def test_a_motion_that_does_not_move_the_tip_is_named(tmp_path: Path, capsys) -> None:
    sc = _write(
        tmp_path,
        '[motion]\nposes = ["1", "0.965926 - 0.258819e23"]\nscale = 5.0\norigin_mm = [0, 0, 10]\n',
    )
    assert main(["run", str(sc), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(sc) in err and "pass 0" in err and "does not move" in err


def test_failing_expectation_exits_1_and_names_it(tmp_path: Path, capsys) -> None:
    sc = _write(tmp_path, SMALL + "[expect]\nmax_total_error_mm = 1e-9\n")
    assert main(["run", str(sc), "--quiet"]) == 1
    assert f"{sc}: expectation failed: [expect] max_total_error_mm" in capsys.readouterr().err


def test_motion_scenario_has_no_interpolation_error(tmp_path: Path) -> None:
    sc = parse_scenario(
        {"motion": {"poses": ["1", "1 + 4εe01"], "scale": 5.0, "origin_mm": [0, 0, 10]}},
        "inline",
    )
    report = run_scenario(sc).report
    assert report["errors"]["e_interp_mm"] is None
    assert report["errors"]["e_total_mm"]["max_abs"] < 0.05


def test_a_failing_simulation_keeps_its_partial_results(tmp_path: Path, monkeypatch, capsys):
    """A stage that fails (here the servo simulation, made to raise half way) exits 2 with
    the cycle named, and what it computed is saved beside the report."""
    import machine_sim.window as run_module
    from machine_sim.errors import SimulationError

    real = run_module.simulate

    def failing(machine, refs, dt_s, progress=None, settings=None, **window):
        sim = real(machine, refs, dt_s)
        raise SimulationError("servo simulation: cycle 100, axis X diverged", sim)

    monkeypatch.setattr(run_module, "simulate", failing)
    sc = _write(tmp_path, SMALL)
    report = tmp_path / "out" / "r.json"
    assert main(["run", str(sc), "--quiet", "--report", str(report)]) == 2
    err = capsys.readouterr().err
    assert "cycle 100, axis X" in err and "partial results:" in err
    saved = np.load(report.with_suffix(".partial.npz"))
    assert saved["q"].shape[1] == 5 and len(saved["q"]) > 100
    assert "cycle 100" in json.loads(report.read_text())["error"]


def test_an_output_that_fails_at_the_end_loses_none_of_the_others(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    """The recording (written as the run goes) fails as it is finished: the report and the
    arrays are still written, the error names the path, the run exits 2 and no half-written
    file is left."""
    from machine_sim.errors import OutputPathError
    from machine_sim.evaluate import recording_stream

    def failing(sink, result):
        raise OutputPathError("--rrd", str(sink.path), "cannot write: disk full")

    monkeypatch.setattr(recording_stream.RecordingSink, "finish", failing)
    sc = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    args = ["run", str(sc), "--quiet", "--rrd", str(out / "r.rrd")]
    assert main([*args, "--arrays", str(out / "a.npz")]) == 2
    err = capsys.readouterr().err
    assert "--rrd" in err and "r.rrd" in err and "disk full" in err
    assert json.loads((out / "r.json").read_text())["samples"] > 0
    assert np.load(out / "a.npz")["t_s"].size > 0
    assert sorted(p.name for p in out.iterdir()) == ["a.npz", "r.json"]


def test_each_pole_strategy_shortens_the_flat_part_and_the_tolerance_is_kept() -> None:
    """The nearly flat part at the pole (scenarios/flat_part.toml): a pole tolerance keeps the
    tool axis within it of the commanded one, and it, a lead angle or a turned setup each cut
    the cutting time below the plain run's; the command stays within every limit."""
    import tomllib

    base = tomllib.loads((ROOT / "scenarios" / "flat_part.toml").read_text())
    base["machine"].pop("pole_tolerance_deg")
    base["expect"] = {}

    def run(**sections: dict) -> dict:
        data = {**base, **{k: {**base.get(k, {}), **v} for k, v in sections.items()}}
        return run_scenario(parse_scenario(data, "flat_part")).report

    plain = run()
    for tolerance in (2.0, 5.0):
        report = run(machine={"pole_tolerance_deg": tolerance})
        assert report["errors"]["e_pole_deg"]["max_abs"] <= tolerance + 1e-9
        assert report["cutting_time_s"] < plain["cutting_time_s"]
        assert report["feed"]["command_limit_ratio_max"] <= 1.0 + 1e-6
    for strategy in (
        {"toolpath": {"lead_deg": 5.0}},
        {"machine": {"part_rotation_deg": [20, 0, 0]}},
    ):
        report = run(**strategy)
        assert report["cutting_time_s"] < plain["cutting_time_s"]
        assert report["errors"]["e_pole_deg"]["max_abs"] < 1e-6  # away from the pole: exact


@pytest.mark.parametrize(("kind", "seed"), [("flat", 11), ("tilted", 5), ("wavy", 12)])
def test_random_parts_run_on_the_machine_with_no_jerk_limit_error(kind: str, seed: int) -> None:
    """Seeded random parts, each on its own, through the whole chain: with scheduling on the
    command is within every limit, ruckig copies it (e_J < 1 µm), and the servos follow."""
    from machine_sim.geometry.random_parts import random_part

    data = {
        "surface": {"control_points_h": random_part(seed, kind).to_homogeneous().tolist()},  # type: ignore[arg-type]
        "toolpath": {"n": 3, "method": "mi", "direction": "u"},
        "machine": {"feed_mm_min": 2500.0},
    }
    report = run_scenario(parse_scenario(data, f"random {kind} {seed}")).report
    assert report["feed"]["command_limit_ratio_max"] <= 1.0 + 1e-6
    assert report["errors"]["e_jerk_mm"]["max_abs"] < 1e-3
    assert report["errors"]["e_servo_mm"]["max_abs"] < 0.05


def test_a_program_runs_directly_in_each_mode_and_compares(tmp_path: Path, capsys) -> None:
    """`machine-sim run PROGRAM --mode M` and `machine-sim compare PROGRAM`: the modes side by
    side; tcp and vector keep the tip on the programmed polyline (within the program's G64
    P0.01 + 1 µm at the corners it blends), axis leaves it."""
    program = ROOT / "scenarios" / "programs" / "five_axis_demo.ngc"
    report = tmp_path / "r.json"
    assert main(["run", str(program), "--mode", "vector", "--quiet", "--report", str(report)]) == 0
    assert json.loads(report.read_text())["errors"]["e_chord_mm"]["max_abs"] <= 0.011
    table, plot = tmp_path / "modes.json", tmp_path / "modes.png"
    args = ["compare", str(program), "--modes", "axis,tcp", "--json", str(table)]
    assert main([*args, "--plot", str(plot)]) == 0
    rows = json.loads(table.read_text())
    assert rows["tcp"]["e_chord_mm"] <= 0.011
    assert rows["axis"]["e_chord_mm"] > 1.0
    assert plot.stat().st_size > 10_000
    assert "every mode on one machine" in capsys.readouterr().out


def test_post_then_read_gives_the_same_poses(tmp_path: Path) -> None:
    """`machine-sim post` writes a scenario's precision poses as G-code; reading it back gives
    them again within the printed precision (1e-4 mm, 1e-4 deg)."""
    from machine_sim.machine.model import load_machine
    from machine_sim.programs import program_poses, read_program
    from machine_sim.run import build_path

    out = tmp_path / "bicubic.ngc"
    scenario = load_scenario(ROOT / "scenarios" / "machine_bicubic_mi.toml")
    assert main(["post", str(scenario.path), "--out", str(out)]) == 0
    machine = load_machine()
    _, _, frames = build_path(scenario, machine)
    back = program_poses(read_program(out, machine=machine), machine)
    # Every precision pose is a programmed point (each pass's first reached by a rapid
    # approach), with its tool axis.
    gap = np.linalg.norm(back.tip_mm[:, None, :] - frames[None, :, :3, 3], axis=-1)
    nearest = gap.argmin(axis=0)
    assert gap.min(axis=0).max() < 1e-4
    cos = np.sum(back.tool_axis[nearest] * frames[:, :3, 2], axis=-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-4
    assert int((~back.program.is_rapid).sum()) == len(frames) - 6  # 6 passes of 5 cuts
