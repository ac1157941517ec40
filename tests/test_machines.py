"""Every packaged machine end to end: one part and the §4 motions on all five models, the CLI's
--machine, a sweep over machine.model, the tool length, programs in a BC machine's words."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import forward_kinematics, inverse_kinematics
from machine_sim.machine.model import MODEL_NAMES, load_machine
from machine_sim.programs import program_poses, read_program
from machine_sim.run import run_scenario
from machine_sim.scenario import parse_scenario

ROOT = Path(__file__).parents[1]
SCENARIOS = ROOT / "scenarios"
# The §4 motions, the pole pass and the flat part; trunnion_ac runs them in test_run.py.
MOTIONS = [*sorted(p.stem for p in SCENARIOS.glob("motion_*.toml")), "pole_pass", "flat_part"]
# The screw motion turns the tool axis to 90 deg: the rim of a 45-deg nutating table's cone.
AT_THE_RIM = {("motion_screw", "nutating_b45")}


def _report(tmp_path: Path, scenario: str, model: str) -> tuple[int, dict]:
    out = tmp_path / "report.json"
    code = main(
        ["run", str(SCENARIOS / scenario), "--machine", model, "--quiet", "--report", str(out)]
    )
    return code, json.loads(out.read_text())


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_one_part_on_every_machine_meets_its_expectations(tmp_path: Path, model: str) -> None:
    code, report = _report(tmp_path, "five_machines.toml", model)
    failed = [e for e in report["expectations"] if not e["ok"]]
    assert code == 0 and not failed, failed
    machine = load_machine(model)
    assert report["machine"]["model"] == model
    assert tuple(report["machine"]["axes"]) == machine.axis_names
    assert set(report["axes"]) == set(machine.axis_names)
    assert report["feed"]["command_limit_ratio_max"] <= 1.0 + 1e-6


@pytest.mark.parametrize(
    ("scenario", "model"),
    [
        (s, m)
        for s in MOTIONS
        for m in MODEL_NAMES
        if m != "trunnion_ac" and (s, m) not in AT_THE_RIM
    ],
)
def test_the_motions_run_on_every_machine(tmp_path: Path, scenario: str, model: str) -> None:
    code, report = _report(tmp_path, f"{scenario}.toml", model)
    failed = [e for e in report["expectations"] if not e["ok"]]
    assert code == 0 and not failed, failed


def test_the_rim_of_a_nutating_tables_cone_is_named(capsys) -> None:
    code = main(["run", str(SCENARIOS / "motion_screw.toml"), "--machine", "nutating_b45"])
    err = capsys.readouterr().err
    assert code == 1
    assert "axis B: the jerk is" in err and "even at the floor feed" in err


def test_an_unknown_machine_name_exits_2_listing_the_models(capsys) -> None:
    code = main(["run", str(SCENARIOS / "five_machines.toml"), "--machine", "trunion_ac"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "trunion_ac" in err and "head_head" in err


def test_a_sweep_over_the_machine_model(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'name = "two"\nbase = "{SCENARIOS / "five_machines.toml"}"\nstage = "machine"\n'
        '[parameters]\nmodel = ["trunnion_bc", "head_head"]\n'
    )
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    rows = [
        json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()
    ]
    assert sorted(r["model"] for r in rows) == ["head_head", "trunnion_bc"]
    assert all(r["status"] == "ok" for r in rows)
    # The head machine's rotary servo errors reach the tip on its 260 mm arm.
    by_model = {r["model"]: r for r in rows}
    assert (
        by_model["head_head"]["e_servo_mm_max_abs"] > by_model["trunnion_bc"]["e_servo_mm_max_abs"]
    )
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "| head_head |" in summary and "| trunnion_bc |" in summary


# --- the tool length ------------------------------------------------------------------------


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_a_longer_tool_moves_the_tip_and_the_drawing_along_the_tool_axis(model: str) -> None:
    machine = load_machine(model)
    longer = load_machine(model, tool_length_mm=machine.tool_length_mm + 35.0)
    assert longer.tool_length_mm == pytest.approx(machine.tool_length_mm + 35.0, abs=1e-9)
    rng = np.random.default_rng(40)
    lo = np.where(np.isfinite(machine.travel_min), machine.travel_min, -np.pi)
    hi = np.where(np.isfinite(machine.travel_max), machine.travel_max, np.pi)
    q = rng.uniform(0.5 * lo, 0.5 * hi, size=(50, 5))
    tip, axis = forward_kinematics(machine, q)
    tip_long, axis_long = forward_kinematics(longer, q)
    np.testing.assert_allclose(tip_long, tip - 35.0 * axis, rtol=0, atol=1e-9)
    np.testing.assert_allclose(axis_long, axis, rtol=0, atol=1e-12)
    # MuJoCo's own model follows: the tool_tip site, and the tool geom's tip end with it.
    data = mujoco.MjData(longer.model)
    data.qpos[list(longer.qpos_adr)] = longer.q_to_si(q[0])
    mujoco.mj_kinematics(longer.model, data)
    work_rot = data.site_xmat[longer.workpiece_site_id].reshape(3, 3)
    site_mm = data.site_xpos[longer.tool_site_id] * 1e3
    work_mm = data.site_xpos[longer.workpiece_site_id] * 1e3
    np.testing.assert_allclose(work_rot.T @ (site_mm - work_mm), tip_long[0], rtol=0, atol=1e-9)
    geom = longer.model.geom("tool").id
    tool_z = data.geom_xmat[geom].reshape(3, 3)[:, 2]
    end_mm = (data.geom_xpos[geom] - longer.model.geom_size[geom, 1] * tool_z) * 1e3
    np.testing.assert_allclose(end_mm, site_mm, rtol=0, atol=1e-9)
    # The machine loaded without the override is untouched.
    assert (
        machine.model.site_pos[machine.tool_site_id][2]
        != longer.model.site_pos[longer.tool_site_id][2]
    )


def test_tool_length_in_a_scenario_reaches_the_report_and_the_kinematics() -> None:
    data = tomllib.loads((SCENARIOS / "five_machines.toml").read_text())
    data["machine"]["tool_length_mm"] = 140.0
    data["toolpath"]["n"] = 3
    result = run_scenario(parse_scenario(data, "tool_length"))
    assert result.report["machine"]["tool_length_mm"] == pytest.approx(140.0, abs=1e-12)
    assert result.tool_length_mm == pytest.approx(140.0, abs=1e-12)
    machine = load_machine(tool_length_mm=140.0)
    tip, _ = forward_kinematics(machine, result.axes_cmd.q[result.cutting])
    np.testing.assert_allclose(tip, result.tool_cmd.tip_mm[result.cutting], rtol=0, atol=1e-6)


@pytest.mark.parametrize("value", [0.0, -5.0, 2000.0, float("nan")])
def test_a_bad_tool_length_is_named(value: float) -> None:
    data = tomllib.loads((SCENARIOS / "five_machines.toml").read_text())
    data["machine"]["tool_length_mm"] = value
    with pytest.raises(ScenarioError, match=r"\[machine\] tool_length_mm"):
        parse_scenario(data, "bad.toml")


# --- programs on a BC machine ---------------------------------------------------------------


def test_a_program_posted_for_a_head_table_bc_machine_reads_back(tmp_path: Path) -> None:
    data = (SCENARIOS / "five_machines.toml").read_text()
    scenario = tmp_path / "bc.toml"
    scenario.write_text(data.replace('model = "trunnion_ac"', 'model = "head_table_bc"'))
    program = tmp_path / "bc.ngc"
    assert main(["post", str(scenario), "--out", str(program)]) == 0
    text = program.read_text()
    assert " B" in text and " A" not in text.split("M428", 1)[1]
    assert "the machine's B' C'" in text
    machine = load_machine("head_table_bc")
    poses = program_poses(read_program(program, machine=machine), machine)
    expected = inverse_kinematics(machine, poses.tip_mm, poses.tool_axis, branch=None)
    # The rotary words are printed to 1e-4 deg: the tool axis read back is within that.
    _, axis = forward_kinematics(machine, expected)
    np.testing.assert_allclose(poses.tool_axis, axis, rtol=0, atol=1e-5)
    with pytest.raises(ScenarioError, match=r"B-?[0-9.]+: the machine has no B axis"):
        read_program(program, machine=load_machine("trunnion_ac"))


def test_the_report_names_the_pole_axis_and_the_conditioning_near_it(tmp_path: Path) -> None:
    """pole_pass misses the pole by 2 deg: the Jacobian is worst conditioned there, not
    singular; the report names the pole axis of the machine."""
    code, report = _report(tmp_path, "pole_pass.toml", "head_head")
    feed = report["feed"]
    assert code == 0 and feed["pole_axis"] == "C" and not feed["jacobian_singular"]
    assert 100.0 < feed["jacobian_condition_max"] < 1e6
    assert feed["jacobian_condition_at_pole_deg"] == pytest.approx(2.0, abs=0.1)


def test_g43_h_puts_the_tables_tool_in_the_spindle() -> None:
    """TCP off, G43 H1 adds the tool's length to Z; the machine holds that longer tool, so the
    tip lands where the same program without G43 puts the model's own tool."""
    from machine_sim.programs import parse_ngc

    body = "G0 X0 Y0 Z-300 A0 C0\nG1 X20 Y5 Z-310 A20 C30 F600\nG1 X-10 Y8 Z-305 A-15 C90\n"
    machine = load_machine()
    with_h = parse_ngc("G43 H1\n" + body, tool_table_mm={1: 30.0}, machine=machine)
    without = parse_ngc(body, machine=machine)
    assert with_h.tool_offset_mm == 30.0 and without.tool_offset_mm == 0.0
    longer = machine.with_tool_length(machine.model_tool_length_mm + 30.0)
    tips_h = program_poses(with_h, longer).tip_mm
    tips = program_poses(without, machine).tip_mm
    # Point 0 is the start, machine zero before any G43: there the longer tool reaches lower.
    np.testing.assert_allclose(tips_h[1:], tips[1:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(tips_h[0] - tips[0], [0.0, 0.0, -30.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(with_h.q[1:, 2] - without.q[1:, 2], 30.0, rtol=0, atol=1e-12)


def test_g43_h_sets_the_runs_tool_and_conflicts_with_tool_length_mm(tmp_path: Path) -> None:
    (tmp_path / "p.ngc").write_text(
        "G43.4 H1\nG0 X0 Y0 Z10 A0 C0\nG1 X20 Y0 Z10 A20 C30 F1200\nG1 X20 Y20 Z12 A10 C60\n"
    )
    text = '[program]\npath = "p.ngc"\nmode = "mi"\ntool_table_mm = { 1 = 30.0 }\n'
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    result = run_scenario(parse_scenario(tomllib.loads(text), str(scenario)))
    assert result.tool_length_mm == pytest.approx(130.0, abs=1e-12)
    assert result.report["machine"]["tool_length_mm"] == pytest.approx(130.0, abs=1e-12)
    scenario.write_text(text + "[machine]\ntool_length_mm = 120.0\n")
    code = main(["run", str(scenario)])
    assert code == 2


def test_a_bc_machine_is_recorded_with_its_own_axes_and_geoms(tmp_path: Path) -> None:
    from test_recording import Recording

    from machine_sim.evaluate.recording_stream import write_recording

    data = tomllib.loads((SCENARIOS / "five_machines.toml").read_text())
    data["machine"]["model"] = "trunnion_bc"
    data["toolpath"]["n"] = 3
    result = run_scenario(parse_scenario(data, "five_machines_bc"))
    assert result.axis_names == ("X", "Y", "Z", "B", "C")
    rec = Recording(write_recording(result, tmp_path / "bc.rrd"))
    _, b_sim = rec.series("axes/B/position/sim", "Scalars:scalars")
    np.testing.assert_allclose(
        b_sim[:, 0], np.degrees(result.axes_sim.q[:, 3]), rtol=0, atol=1e-4
    )  # stored as float32 degrees
    assert not any(e.startswith("axes/A/") for e in rec.temporal)
    machine = load_machine("trunnion_bc")
    drawn = {e.rsplit("/", 1)[-1] for e in rec.static if e.startswith("world/machine/")}
    model = machine.model
    cradle = int(model.jnt_bodyid[machine.joint_ids[3]])  # the body the B joint turns
    on_cradle = {model.geom(g).name for g in range(model.ngeom) if model.geom_bodyid[g] == cradle}
    assert on_cradle and on_cradle <= drawn  # B's cradle, drawn from the model's own geoms
    assert "tool" in drawn
