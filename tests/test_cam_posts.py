"""Programs in the shapes real CAM posts write, read and run end to end (issue 23, item 6).

Each program here (kept in `machine_sim.bench.cam_shapes`, which the input fuzz mutates too)
is machine-sim's own, written in the SHAPE of one post's output (header, tool change, 5-axis
body under TCP in G94 and G93, arcs, dwell, stops, ending), not copied from any: a LinuxCNC
post as Fusion 360 writes it (``%``, ``O1001``, ``G90 G94 G17 G91.1``, the safety line
``G17 G21 G40 G49 G80 G90``, ``G43 Z15. H1`` on a motion line, ``G28 G91 Z0.`` at the end), a
Fanuc-style Mastercam / hyperMILL / PowerMill shape (``G00``/``G01``, words without spaces,
``;`` comments, ``G90.1`` absolute arc centres, ``M01``, CRLF, no final newline, text after
``M30``), and APT CL data as Siemens NX's CLSF (``TOOL PATH/``, ``TLDATA``, ``MSYS``,
``PAINT``, ``CIRCLE``, ``END-OF-PATH``) and CATIA (``$$*``, ``MULTAX``, ``TLAXIS``,
``INDIRV``, 6-value GOTOs) write it. Every motion check is against values worked by hand in
the comments; every run is on ``trunnion_ac`` in mode tcp and kept within every joint limit
(ratio <= 1 + 1e-6, by finite differences of the command).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from machine_sim.bench.cam_shapes import (
    CATIA_APT,
    FANUC_KEYS,
    FANUC_STYLE,
    FUSION,
    NX_CLSF,
    scenario_toml,
)
from machine_sim.cli import main
from machine_sim.control.feasibility import FEASIBLE_RTOL, limit_ratios
from machine_sim.control.timing import Limits
from machine_sim.errors import ScenarioError
from machine_sim.machine.model import load_machine
from machine_sim.programs import parse_apt, parse_ngc, program_poses
from machine_sim.programs.chord import programmed_time
from machine_sim.run import build_path, model_path, run_scenario, time_passes
from machine_sim.scenario import load_scenario

DT_S = 1e-3
ATOL_MM = 1e-9

# FUSION's moves, by hand: 0 G53 G0 Z-300 (TCP off), 1 G0 to (-20, 0, ...) with TCP on, 2 G43 Z15,
# 3 G0 Z5, 4 G1 Z0 (5 mm at 300: 1 s), 5 G1 X0 (20 mm at 1200: 1 s), 6 the quarter circle
# from (0, 0) about (0, 10) to (10, 10) (r 10, 90 deg: 15.708 mm, 0.785 s), 7 G1 X20 (10 mm:
# 0.5 s), 8 the 5-axis move to (20, 20), A10 C30 (tip 10 mm: 0.5 s), 9 G93 (1 / 30 min: 2 s),
# 10 G1 X0 (10 mm: 0.5 s), 11 G0 Z15, 12 the G28 intermediate point (G91 Z0: where it is),
# 13 G28 to the stored position (machine zero) of Z alone.
FUSION_FEED_S = 1.0 + 1.0 + 10 * np.pi / 2 / 1200 * 60 + 0.5 + 0.5 + 2.0 + 0.5
DWELL_S = 0.5


def _scenario(tmp_path: Path, name: str, text: str, program_keys: str = "") -> Path:
    (tmp_path / name).write_text(text, encoding="utf-8", newline="")
    toml = tmp_path / f"{Path(name).stem}.toml"
    toml.write_text(scenario_toml(name, program_keys), encoding="utf-8")
    return toml


def _timed(toml: Path):
    scenario = load_scenario(toml)
    machine = load_machine(model_path(scenario.machine.model, scenario.path))
    path = build_path(scenario, machine)[0]
    return path, time_passes(scenario, path, path.poses.machine, DT_S, lower_bound=False)[0]


def _within_limits(tp, machine) -> float:
    lim = Limits.of(machine, (1.0, 1.0, 1.0)).as_tuple()
    ratio = float(limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, lim).ratio.max())
    assert ratio <= 1.0 + FEASIBLE_RTOL, ratio
    return ratio


def _move_time_s(tp, start: float, length: float) -> float:
    inside = (tp.sigma > start) & (tp.sigma < start + length)
    return float(inside.sum()) * DT_S


# --- G-code: Fusion 360's LinuxCNC post -------------------------------------------------------


def test_fusion_shape_reads_as_linuxcnc_reads_it() -> None:
    machine = load_machine()
    p = parse_ngc(FUSION, machine=machine, tool_table_mm={1: 0.0})
    assert p.kind.tolist() == [
        "rapid", "rapid", "rapid", "rapid", "feed", "feed", "arc", "feed", "feed", "feed",
        "feed", "rapid", "rapid", "rapid",
    ]  # fmt: skip
    # The quarter circle: G91.1, centre = start + (I, J) = (0, 10); 90 deg about +Z (G3).
    np.testing.assert_allclose(p.arc_center_mm[6], [0.0, 10.0, 0.0], atol=ATOL_MM)
    np.testing.assert_allclose(p.arc_normal[6], [0.0, 0.0, 1.0], atol=ATOL_MM)
    assert p.arc_angle_rad[6] == pytest.approx(np.pi / 2, abs=1e-12)
    np.testing.assert_allclose(p.tip_mm[7], [10.0, 10.0, 0.0], atol=ATOL_MM)
    # G4 P0.5 holds at the arc's end (point 7), before line 22's move; M0 stops after line 23's.
    assert np.flatnonzero(p.stop_at).tolist() == [7, 9]
    np.testing.assert_allclose(p.dwell_s[[7, 9]], [DWELL_S, 0.0], atol=0)
    assert p.inverse_time.tolist()[9] and p.feed[9] == 30.0
    # G28 G91 Z0: a zero-length rapid, then Z alone to the stored position (machine zero).
    q = program_poses(p, machine).q
    np.testing.assert_allclose(q[13], q[12], atol=1e-9)
    assert q[14, 2] == 0.0
    np.testing.assert_allclose(q[14, [0, 1, 3, 4]], q[13, [0, 1, 3, 4]], atol=1e-9)
    assert p.line[-2:].tolist() == [33, 33]
    for word in ("G80", "G91.1", "O", "M3", "M5", "M6", "M8", "M9", "S", "T", "G40", "M30"):
        assert word in p.no_effect, (word, p.no_effect)


def test_fusion_shape_runs_with_its_dwell_held_and_within_the_limits(tmp_path) -> None:
    toml = _scenario(tmp_path, "fusion.ngc", FUSION)
    path, tp = _timed(toml)
    _within_limits(tp, path.poses.machine)
    # The dwell: σ holds the arc's end (move 7's start, σ = 7 moves) for 0.5 s = 500 samples,
    # at rest, with the tip on the programmed point.
    sub = float(path.sub)  # σ runs `sub` pieces a move
    held = np.flatnonzero(tp.sigma == 7.0 * sub)
    assert len(held) >= round(DWELL_S / DT_S) + 1
    assert np.all(np.diff(held) == 1)
    np.testing.assert_allclose(tp.tip_mm[held], np.broadcast_to([10, 10, 0], (len(held), 3)),
                               atol=1e-9)  # fmt: skip
    # The axes stand still: the command's samples repeat exactly; the velocity of the cubic
    # spline through them (`timing.spline_commands`) rings at the stop's two ends by under
    # 5 µm/s (as at any stop), decaying 0.268× a sample, and is 0 to 1e-9 20 samples in.
    np.testing.assert_array_equal(tp.q[held], np.broadcast_to(tp.q[held[0]], tp.q[held].shape))
    np.testing.assert_allclose(tp.qd[held], 0.0, atol=5e-3)
    np.testing.assert_allclose(tp.qd[held[20:-20]], 0.0, atol=1e-9)
    # The same program without the G4 stops at the same corner (an arc's end) and is timed
    # the same, sample for sample, but for the 500 held ones.
    plain_path, plain = _timed(_scenario(tmp_path, "plain.ngc", FUSION.replace("G4 P0.5\n", "")))
    assert plain_path.sub == path.sub
    at = int(np.flatnonzero(plain.sigma == 7.0 * sub)[0])
    np.testing.assert_array_equal(tp.sigma, np.insert(plain.sigma, at, np.full(500, 7.0 * sub)))
    assert tp.cycle_time_s == pytest.approx(plain.cycle_time_s + DWELL_S, abs=1e-12)
    # The time the program asks for counts its dwell too (the report's programmed time).
    asked, asked_plain = (programmed_time(p.poses).total_s for p in (path, plain_path))
    assert asked == pytest.approx(asked_plain + DWELL_S, abs=1e-12)
    # M0 stops at the 5-axis move's end (σ = 9): the machine at rest there.
    assert 9.0 * sub in tp.sigma[tp.stop_samples]
    # G93 F30: the move takes at least its 2 s (the planner caps the rate at F).
    assert _move_time_s(tp, 9 * sub, sub) >= 2.0 - 2 * DT_S


@pytest.mark.parametrize("mode", ["axis", "vector", "mi"])
def test_the_dwell_holds_in_every_mode(tmp_path, mode) -> None:
    # In vector and mi the inverse kinematics needs σ strictly increasing: the held samples
    # step it by 2 ulps each (control/dwell.py), which moves the tip by under 1e-9 mm.
    def timed(name: str, text: str):
        toml = _scenario(tmp_path, name, text)
        toml.write_text(toml.read_text().replace('mode = "tcp"', f'mode = "{mode}"'))
        return _timed(toml)

    path, tp = timed("dwell.ngc", FUSION)
    _, plain = timed("plain.ngc", FUSION.replace("G4 P0.5\n", ""))
    _within_limits(tp, path.poses.machine)
    at = int(np.flatnonzero(tp.sigma == 7.0 * path.sub)[0])
    held = slice(at, at + round(DWELL_S / DT_S) + 1)
    for values in (tp.tip_mm[held], tp.q[held]):
        np.testing.assert_allclose(values - values[0], 0.0, rtol=0, atol=1e-9)
    assert tp.n_samples == plain.n_samples + 500
    assert tp.cycle_time_s == pytest.approx(plain.cycle_time_s + DWELL_S, abs=1e-12)


_TCP_START = "G21 G90 G94\nG0 Z-300.\nM428\nG0 X-20. Y0. Z5. A0 C0\n"


@pytest.mark.parametrize(
    ("text", "point", "seconds"),
    [
        ("G4 P0.2\n" + _TCP_START + "G1 Z0 F300\nM30\n", 0, 0.2),  # before any move
        (_TCP_START + "G1 Z0 F300\nG4 P0.3\nM30\n", 3, 0.3),  # after the last
        (_TCP_START + "G1 Z0 F300\nG1 Z0\nG4 P0.2\nG1 X0 F600\nM30\n", 4, 0.2),  # 0-length
        (_TCP_START + "G1 Z0 F300\nG4 P0.2\nG4 P0.1\nG1 X0 F600\nM30\n", 3, 0.3),  # two
        # G64 Q merges collinear moves, never across a dwell: X-20 -> -10 -> 0 -> 10 keeps
        # the point X-10 (the merged program's point 4).
        (_TCP_START + "G64 P0.01 Q0.01\nG1 Z0 F300\nG1 X-10 F600\nG4 P0.2\nG1 X0\nG1 X10\n",
         4, 0.2),
    ],
    ids=["at-the-start", "at-the-end", "after-a-zero-length-move", "two-add-up", "under-G64-Q"],
)  # fmt: skip
def test_dwells_anywhere_hold_their_time(tmp_path, text, point, seconds) -> None:
    path, tp = _timed(_scenario(tmp_path, "edge.ngc", text))
    _within_limits(tp, path.poses.machine)
    assert float(path.program.dwell_s[point]) == pytest.approx(seconds, abs=1e-12)
    # The planner lands a stop on its joint to rounding (after a zero-length move, 4 - 4e-16).
    at = np.abs(tp.sigma - point * path.sub) <= 1e-9
    assert int(np.sum(at)) >= round(seconds / DT_S) + 1
    assert np.ptp(tp.sigma[at]) == 0.0  # one value, held


def test_fusion_shape_runs_end_to_end(tmp_path) -> None:
    report = run_scenario(load_scenario(_scenario(tmp_path, "fusion.ngc", FUSION))).report
    assert report["feed"]["command_limit_ratio_max"] <= 1.0 + FEASIBLE_RTOL
    # At least the programmed feed time and the dwell (rapids and stops cost more).
    assert report["cycle_time_s"] >= FUSION_FEED_S + DWELL_S
    kept = report["corner_blends"]["kept"]
    assert kept.get("dwell") == 2, kept  # the G4 and the M0 points


# --- G-code: the Fanuc-style posts ------------------------------------------------------------


def test_fanuc_style_reads_like_the_fusion_shape() -> None:
    machine = load_machine()
    p = parse_ngc(FANUC_STYLE, machine=machine, tool_table_mm={1: 0.0})
    # G90.1: I0 J10 is the centre itself, (0, 10) - the same quarter circle as FUSION's.
    arc = int(np.flatnonzero(p.kind == "arc")[0])
    np.testing.assert_allclose(p.arc_center_mm[arc], [0.0, 10.0, 0.0], atol=ATOL_MM)
    assert p.arc_angle_rad[arc] == pytest.approx(np.pi / 2, abs=1e-12)
    # X+20. Y+1 0.: X 20, Y 10 (LinuxCNC reads the space in "1 0." as nothing); TCP off,
    # so these are the axis values.
    np.testing.assert_allclose(p.q[arc + 2], [20.0, 10.0, 0.0, 0.0, 0.0], atol=ATOL_MM)
    # M01 stops after line 11's move; G04 P0.25 dwells at the same point (line 12 starts there).
    assert np.flatnonzero(p.stop_at).tolist() == [arc + 2]
    assert p.dwell_s[arc + 2] == 0.25
    assert "G80" in p.no_effect and "G99" in p.no_effect and "O" in p.no_effect


def test_fanuc_style_runs_end_to_end(tmp_path) -> None:
    # TCP off: the words are axis values, and trunnion_ac's Z travels below 0: G54 at Z -300.
    toml = _scenario(tmp_path, "fanuc.nc", FANUC_STYLE, FANUC_KEYS)
    path, tp = _timed(toml)
    _within_limits(tp, path.poses.machine)
    arc = int(np.flatnonzero(path.program.kind == "arc")[0])
    assert int(np.sum(tp.sigma == float((arc + 2) * path.sub))) >= 251  # 0.25 s held
    # End to end: the run's cutting time is the timed pass's, the dwell held in it.
    report = run_scenario(load_scenario(toml)).report
    assert report["cutting_time_s"] == pytest.approx(tp.cycle_time_s, abs=1e-9)


@pytest.mark.parametrize(
    ("text", "line", "word"),
    [
        (FUSION.replace("G4 P0.5", "G4"), 21, "G4"),
        (FUSION.replace("G4 P0.5", "G4 P-2"), 21, "P-2"),
        (FUSION.replace("G1 X20.\n", "G81 X20. Z-3. R1.\n"), 22, "G81"),
        (FUSION.replace("G1 X20.\n", "G41 D1 X20.\n"), 22, "G41"),
        (FUSION.replace("G1 X20.\n", "O100 CALL\n"), 22, "O100CALL"),
        (FUSION.replace("G1 X20.\n", "G1 X#1\n"), 22, "G1X#1"),
        (FUSION.replace("G28 G91 Z0.", "G28 G0 Z0."), 33, "G28"),
    ],
    ids=["G4-without-P", "G4-negative", "G81", "G41", "O-call", "parameter", "G28-with-G0"],
)
def test_malformed_fusion_programs_exit_2_naming_the_line(tmp_path, capsys, text, line, word):
    toml = _scenario(tmp_path, "bad.ngc", text)
    assert main(["run", str(toml)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    # The file named once, by the scenario's key (tests/test_error_names.py).
    head = f"machine-sim: error: {toml}: [program] path = 'bad.ngc': line {line}: {word}"
    assert err.startswith(head) and err.count("bad.ngc") == 1, err
    assert "post" in err or "give" in err or "G4 needs P" in err, err  # what to do


# --- APT: Siemens NX CLSF and CATIA -----------------------------------------------------------


def test_nx_clsf_reads_with_its_msys_transform_and_circle() -> None:
    p = parse_apt(NX_CLSF, "nx.cls")
    # p_part = (10, -20, 5) + (-y', x', z'), by hand for every GOTO.
    np.testing.assert_allclose(
        p.tip_mm,
        [[10, 0, 20], [10, 0, 5], [0, 10, 5], [-10, 10, 5], [-10, 0, 5], [-10, 0, 20]],
        atol=ATOL_MM,
    )
    # The tool axis (0, sin 10°, cos 10°) in the MSYS frame is (-sin 10°, 0, cos 10°).
    s, c = np.sin(np.radians(10)), np.cos(np.radians(10))
    np.testing.assert_allclose(p.tool_axis[3], [-s, 0, c], atol=1e-7)
    # CIRCLE about (20, 10) (part (0, 0, 5)), +Z: counter-clockwise from (20, 0) to (30, 10),
    # i.e. part (10, 0) to (0, 10) about (0, 0): 90 deg.
    assert p.kind.tolist() == ["feed", "arc", "feed", "feed", "rapid"]
    np.testing.assert_allclose(p.arc_center_mm[1], [0, 0, 5], atol=ATOL_MM)
    assert p.arc_angle_rad[1] == pytest.approx(np.pi / 2, abs=1e-9)
    np.testing.assert_allclose(p.feed[:4], [600, 1200, 1200, 1200])
    assert np.flatnonzero(p.stop_at).tolist() == [2] and p.dwell_s[2] == pytest.approx(0.3)
    assert p.cutter is not None and p.cutter.label.startswith("ball D6")
    for word in ("TOOLPATH", "PAINT", "LOAD", "SELCTL", "AUTOPS", "OPSKIP", "ENDOFPATH"):
        assert word in p.no_effect, (word, p.no_effect)


def test_catia_apt_reads_with_its_clockwise_circle_and_tlaxis() -> None:
    p = parse_apt(CATIA_APT, "catia.apt")
    np.testing.assert_allclose(p.tip_mm[0], [-10, -20, 15], atol=ATOL_MM)
    np.testing.assert_allclose(p.tool_axis[0], [0, 0, 1], atol=ATOL_MM)
    # CIRCLE about -Z (clockwise seen from +Z) from (-10, -20) to (0, -10) about (0, -20):
    # from 180° to 90° clockwise: 90 deg, turning right-handed about (0, 0, -1).
    assert p.kind.tolist() == ["feed", "arc", "feed"]
    np.testing.assert_allclose(p.arc_normal[1], [0, 0, -1], atol=ATOL_MM)
    assert p.arc_angle_rad[1] == pytest.approx(np.pi / 2, abs=1e-9)
    assert np.flatnonzero(p.stop_at).tolist() == [2] and p.dwell_s[2] == 0.0
    assert "INDIRV" in p.no_effect and "TPRINT" in p.no_effect


@pytest.mark.parametrize(
    ("name", "text"), [("nx.cls", NX_CLSF), ("catia.apt", CATIA_APT)], ids=["nx", "catia"]
)
def test_apt_shapes_run_end_to_end(tmp_path, name, text) -> None:
    toml = _scenario(tmp_path, name, text)
    path, tp = _timed(toml)
    _within_limits(tp, path.poses.machine)
    # The arc's samples stay on its circle (radius 10 about its centre) to the chord
    # tolerance of the path: by hand, the tip at every sample of move 1.
    prog = path.program
    on_arc = (tp.sigma > path.sub) & (tp.sigma < 2.0 * path.sub)
    r = np.linalg.norm((tp.tip_mm[on_arc] - prog.arc_center_mm[1])[:, :2], axis=1)
    np.testing.assert_allclose(r, 10.0, atol=1e-6)
    report = run_scenario(load_scenario(toml)).report
    assert report["cutting_time_s"] == pytest.approx(tp.cycle_time_s, abs=1e-9)


@pytest.mark.parametrize(
    ("text", "line", "word"),
    [
        (NX_CLSF.replace("DELAY/0.3", "DELAY/REV,3"), 20, "DELAY/REV,3"),
        (NX_CLSF.replace("CUTCOM/OFF", "CUTCOM/LEFT"), 23, "CUTCOM/LEFT"),
        (NX_CLSF.replace("GOTO/30.0000,10.0000,0.0000\n", "GOTO/31.0000,10.0000,0.0000\n"),
         18, "CIRCLE"),
        (NX_CLSF.replace("AUTOPS", "CYCLE/DRILL,5"), 10, "CYCLE"),
    ],
    ids=["DELAY-REV", "CUTCOM-LEFT", "CIRCLE-off-radius", "CYCLE"],
)  # fmt: skip
def test_malformed_apt_exits_2_naming_the_line(tmp_path, capsys, text, line, word) -> None:
    toml = _scenario(tmp_path, "bad.cls", text)
    assert main(["run", str(toml)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    # The file named once, by the scenario's key (tests/test_error_names.py).
    head = f"machine-sim: error: {toml}: [program] path = 'bad.cls': line {line}: {word}"
    assert err.startswith(head) and err.count("bad.cls") == 1, err


# --- seeded: any mixture of what posts write reads to a Program or a clear error ----------

_NGC_WORDS = (
    "G0", "G1", "G2", "G3", "G4", "G4 P0.5", "G28", "G30", "G53", "G80", "G90", "G91", "G90.1",
    "G91.1", "G93", "G94", "G17", "G18", "G19", "G20", "G21", "G43 H1", "G49", "G54", "G61",
    "G64 P0.01", "M0", "M1", "M3", "M5", "M9", "M428", "M429", "M30", "X1", "Y-2.5", "Z.5",
    "A10", "C30", "I1", "J0", "K1", "R5", "F100", "F0", "P1", "%", "O1001", "(c)", "; c", "G81",
    "#1", "X", "G28 G91 Z0", "M60", "T1 M6", "S1000", "N10", "G98", "G99", "G15", "M101",
    "\ufeff", "X1e3", "G1 X1 Y1 F100", "G3 X1 Y1 R-1", "G2 X0 Y0 I1 J0",
)  # fmt: skip
_APT_STATEMENTS = (
    "GOTO/0,0,0", "GOTO/1,2,3,0,0,1", "GOTO/1,0,0,0.6,0,0.8", "FROM/0,0,5", "RAPID",
    "FEDRAT/100", "FEDRAT/MMPM,50", "CIRCLE/0,0,0,0,0,1,1", "CIRCLE/0,0,0,0,0,-1,5,0.1",
    "TLAXIS/0,0,1", "TLAXIS/NORMPS", "MSYS/0,0,0,1,0,0,0,1,0", "MSYS/1,2,3,0,1,0,-1,0,0",
    "DELAY/1", "STOP", "OPSTOP", "UNITS/INCHES", "UNITS/MM", "MULTAX/ON", "MULTAX/OFF",
    "CUTTER/6,3", "TLDATA/MILL,6,0,50,0,0", "TOOL PATH/A,TOOL,B", "END-OF-PATH", "PAINT/X",
    "CYCLE/OFF", "CYCLE/DRILL", "CUTCOM/OFF", "FINI", "$$ c", "GOTO/1,$", "GOTO/nan,0,0",
    "GOTO/1e400,0,0", "DELAY/", "CIRCLE/", "MSYS/", "TLAXIS/", "GOTO/", "FEDRAT/", "/", "", "X",
)  # fmt: skip


def test_seeded_post_mixtures_read_or_name_their_error() -> None:
    """300 seeded programs of each format, lines drawn from what posts write (and a few
    broken ones): each reads to a Program or raises `ScenarioError`, never anything else."""
    rng = np.random.default_rng(23)
    machine = load_machine()
    outcomes = {"read": 0, "error": 0}
    for i in range(300):
        lines = int(rng.integers(1, 12))
        ngc = "\n".join(
            " ".join(rng.choice(_NGC_WORDS, size=int(rng.integers(1, 4)))) for _ in range(lines)
        )
        apt = "\n".join(rng.choice(_APT_STATEMENTS) for _ in range(lines))
        kwargs = {"tool_table_mm": {1: 0.0}, "machine": machine if i % 2 else None}
        for reader, text, options in ((parse_ngc, ngc, kwargs), (parse_apt, apt, {})):
            try:
                reader(text, **options)
                outcomes["read"] += 1
            except ScenarioError as exc:
                assert "line" in str(exc) or "no GOTO" in str(exc), str(exc)
                outcomes["error"] += 1
    assert outcomes["read"] > 50 and outcomes["error"] > 50, outcomes


def test_catia_aptsource_runs_from_the_command_line(tmp_path, capsys) -> None:
    # CATIA names its APT output *.aptsource: read as APT CL by its suffix.
    program = tmp_path / "sweep.aptsource"
    program.write_text(CATIA_APT, encoding="utf-8")
    assert main(["run", str(program), "--quiet", "--report", str(tmp_path / "r.json")]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_a_scenario_gives_the_g59_1_to_g59_3_offsets(tmp_path) -> None:
    # LinuxCNC's work offsets 7-9 from [program] work_offsets_mm, TCP off: G59.1 X1 Z5 is axis
    # X 1 + 10, Z 5 - 300; G59.3 X1 Z5 is X 1 + 30.
    text = "G21 G90\nG59.1 G0 X1 Z5\nG59.3 X1 Z5\nM30\n"
    keys = 'work_offsets_mm = { "G59.1" = [10.0, 0.0, -300.0], "G59.3" = [30.0, 0.0, -300.0] }\n'
    toml = _scenario(tmp_path, "offsets.ngc", text, keys)
    scenario = load_scenario(toml)
    machine = load_machine(model_path(scenario.machine.model, scenario.path))
    q = build_path(scenario, machine)[0].poses.q
    np.testing.assert_allclose(q[1:, [0, 2]], [[11.0, -295.0], [31.0, -295.0]], atol=ATOL_MM)
