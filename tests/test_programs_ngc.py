"""Tests of the RS274NGC reader: modal state, spellings, arcs, offsets, TCP switches, errors."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.programs import (
    arc_points,
    parse_ngc,
    program_poses,
    programmed_time,
    tool_axis_of_ac,
)

ATOL_MM = 1e-12
ATOL_RAD = 1e-12


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def _xyz(program):
    """X Y Z of every point, from q (TCP off) or the tip (TCP on)."""
    return np.where(program.tcp[:, None], program.tip_mm, program.q[:, :3])


# --- modal state -----------------------------------------------------------------------------


def test_modal_motion_axis_words_and_feed() -> None:
    p = parse_ngc("G1 X10 Y5 F300\nX20\nY7 F500\nG0 Z3\nX1\n")
    assert p.kind.tolist() == ["feed", "feed", "feed", "rapid", "rapid"]
    np.testing.assert_allclose(
        _xyz(p)[1:], [[10, 5, 0], [20, 5, 0], [20, 7, 0], [20, 7, 3], [1, 7, 3]], atol=ATOL_MM
    )
    np.testing.assert_allclose(p.feed[:3], [300, 300, 500], atol=ATOL_MM)
    assert np.isnan(p.feed[3:]).all()
    assert p.line.tolist() == [1, 2, 3, 4, 5]


def test_incremental_and_absolute_distance_modes() -> None:
    p = parse_ngc("G0 X10 Y10 Z10\nG91 G0 X1 Y-2\nX1\nG90 X5\nG91 Z-4 C90\n")
    np.testing.assert_allclose(
        _xyz(p)[1:], [[10, 10, 10], [11, 8, 10], [12, 8, 10], [5, 8, 10], [5, 8, 6]], atol=ATOL_MM
    )
    np.testing.assert_allclose(p.q[-1, 4], np.pi / 2, atol=ATOL_RAD)


def test_inch_units_scale_lengths_offsets_and_feed() -> None:
    p = parse_ngc("G20 G1 X1 Y-0.5 F10\nG2 X2 Y-0.5 I0.5 J0\nG21 G1 X1\n")
    np.testing.assert_allclose(_xyz(p)[1, :2], [25.4, -12.7], atol=ATOL_MM)
    np.testing.assert_allclose(p.feed[0], 254.0, atol=ATOL_MM)
    np.testing.assert_allclose(p.arc_center_mm[1], [38.1, -12.7, 0.0], atol=1e-9)
    np.testing.assert_allclose(_xyz(p)[3], [1.0, -12.7, 0.0], atol=ATOL_MM)


def test_inverse_time_needs_f_on_every_line_and_a_new_f_after_the_switch() -> None:
    p = parse_ngc("G1 X1 F100\nG93 G1 X2 F10\nX3 F4\nG94 X4 F200\n")
    assert p.inverse_time.tolist() == [False, True, True, False]
    np.testing.assert_allclose(p.feed, [100, 10, 4, 200], atol=ATOL_MM)
    with pytest.raises(ScenarioError, match=r"line 3: F: G93 .* needs F on every"):
        parse_ngc("G1 X1 F100\nG93 G1 X2 F10\nX3\n")
    with pytest.raises(ScenarioError, match=r"line 3: F: no F in force"):
        parse_ngc("G93 G1 X2 F10\nG94\nG1 X3\n")


def test_g93_timing_is_one_over_f_minutes(machine) -> None:
    text = "M428\nG0 X0 Y0 Z20 A10 C0\nG93 G1 X30 F2\nX30 Y30 F0.5\nA30 C90 F12\n"
    poses = program_poses(parse_ngc(text, machine=machine), machine)
    time = programmed_time(poses)
    np.testing.assert_allclose(time.time_s[1:], [30.0, 120.0, 5.0], rtol=0, atol=1e-12)


def test_g94_timing_length_over_f_and_rotary_only_in_degrees_per_minute(machine) -> None:
    text = "M428\nG0 X0 Y0 Z20 A10 C0\nG1 X30 Y40 F600\nA40 F900\nG0 X0\n"
    poses = program_poses(parse_ngc(text, machine=machine), machine)
    time = programmed_time(poses, rapid_mm_min=6000.0, rapid_deg_min=3600.0)
    np.testing.assert_allclose(time.time_s[1:3], [5.0, 2.0], rtol=0, atol=1e-12)
    dq = np.abs(np.diff(poses.q[-2:], axis=0))[0]
    expected = max(dq[:3].max() / 6000.0, np.degrees(dq[3:]).max() / 3600.0) * 60.0
    np.testing.assert_allclose(time.time_s[3], expected, rtol=1e-12, atol=0)


# --- spellings, comments, framing ---------------------------------------------------------------


def test_spaces_anywhere_leading_zeros_trailing_dots_and_lower_case() -> None:
    p = parse_ngc("G1  X  6.302  Y -11.560 F 1 0 0\ng01 x-.5 A0. c 1 0 .\nN0030G0Z+2.\n")
    np.testing.assert_allclose(
        _xyz(p)[1:], [[6.302, -11.56, 0], [-0.5, -11.56, 0], [-0.5, -11.56, 2]]
    )
    assert p.feed[0] == 100.0
    np.testing.assert_allclose(p.q[2, 3:], [0.0, np.radians(10.0)], atol=ATOL_RAD)
    assert p.kind.tolist() == ["feed", "feed", "rapid"]


def test_comments_percent_and_block_delete() -> None:
    text = (
        "%\n"
        "(header: G81 in a comment is not read)\n"
        "G1 X1 F100 (cut; here) ; and a rest-of-line comment M0\n"
        "/G1 X99\n"
        "  / G1 X98\n"
        "G1 X2 (two) Y(split)3\n"
        "%\n"
        "G81 not read: after the closing percent\n"
    )
    p = parse_ngc(text)
    np.testing.assert_allclose(_xyz(p)[1:, :2], [[1, 0], [2, 3]], atol=ATOL_MM)
    assert p.line.tolist() == [3, 6]
    kept = parse_ngc(text.split("%\n", 1)[1].split("%", maxsplit=1)[0], block_delete=False)
    np.testing.assert_allclose(_xyz(kept)[1:, 0], [1, 99, 98, 2], atol=ATOL_MM)


def test_program_ends_at_m30_and_lists_the_words_without_effect() -> None:
    p = parse_ngc("G17 G40 G64 P0.01 T1 M6\nS9000 M3 M8\nG1 X1 F10\nM5 M9\nM30\nG81 X5\n")
    assert p.n_moves == 1
    # G64 P blends and its Q merges collinear runs (programs/naive_cam.py): both have an effect.
    assert p.no_effect == ("G17", "G40", "M3", "M5", "M6", "M8", "M9", "M30", "S", "T")
    q = parse_ngc("G64 P0.01 Q0.005\nG1 X1 F10\nM30\n")
    assert q.no_effect == ("M30",)


def test_program_arrays_are_read_only() -> None:
    p = parse_ngc("G1 X1 F10\n")
    for name in ("tip_mm", "q", "kind", "feed", "line", "tcp", "arc_center_mm"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(p, name)[...] = 0


# --- arcs against their analytic circle -----------------------------------------------------


@pytest.mark.parametrize(
    ("text", "center", "normal", "sweep_deg"),
    [
        ("G17 G0 X10 Y0\nG3 X0 Y10 I-10 J0 F100\n", [0, 0, 0], [0, 0, 1], 90.0),
        ("G17 G0 X10 Y0\nG2 X0 Y10 I-10 J0 F100\n", [0, 0, 0], [0, 0, -1], 270.0),
        ("G17 G0 X10 Y0\nG3 X0 Y10 R10 F100\n", [0, 0, 0], [0, 0, 1], 90.0),
        ("G17 G0 X10 Y0\nG3 X0 Y10 R-10 F100\n", [10, 10, 0], [0, 0, 1], 270.0),
        ("G17 G0 X10 Y0\nG2 X0 Y10 R10 F100\n", [10, 10, 0], [0, 0, -1], 90.0),
        ("G18 G0 X10 Z0\nG3 X0 Z-10 I-10 K0 F100\n", [0, 0, 0], [0, 1, 0], 90.0),
        ("G19 G0 Y10 Z0\nG3 Y0 Z10 J-10 K0 F100\n", [0, 0, 0], [1, 0, 0], 90.0),
        ("G17 G0 X10 Y0\nG3 X10 Y0 I-10 J0 F100\n", [0, 0, 0], [0, 0, 1], 360.0),
    ],
)
def test_arcs_follow_their_analytic_circle(text, center, normal, sweep_deg) -> None:
    p = parse_ngc(text)
    np.testing.assert_allclose(p.arc_center_mm[1], center, atol=1e-9)
    np.testing.assert_allclose(p.arc_normal[1], normal, atol=0)
    np.testing.assert_allclose(np.degrees(p.arc_angle_rad[1]), sweep_deg, atol=1e-9)
    p0, p1 = _xyz(p)[1], _xyz(p)[2]
    t = np.linspace(0.0, 1.0, 101)
    pts = arc_points(
        np.tile(p0, (101, 1)),
        np.tile(p1, (101, 1)),
        np.tile(p.arc_center_mm[1], (101, 1)),
        np.tile(p.arc_normal[1], (101, 1)),
        np.full(101, p.arc_angle_rad[1]),
        t,
    )
    rel = pts - center
    n = np.asarray(normal, dtype=float)
    np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 10.0, atol=1e-9)
    np.testing.assert_allclose(rel @ n, 0.0, atol=1e-9)
    # The angle turned right-handed about the normal grows linearly with t.
    u0 = (p0 - center) / 10.0
    v0 = np.cross(n, u0)
    phi = np.unwrap(np.arctan2(rel @ v0, rel @ u0))
    np.testing.assert_allclose(phi, np.radians(sweep_deg) * t, atol=1e-9)
    np.testing.assert_allclose(pts[[0, -1]], [p0, p1], atol=1e-9)


def test_helical_arc_rises_linearly() -> None:
    p = parse_ngc("G0 X10 Y0 Z0\nG3 X-10 Y0 Z6 I-10 J0 F100\n")
    t = np.linspace(0, 1, 11)
    pts = arc_points(
        np.tile(_xyz(p)[1], (11, 1)),
        np.tile(_xyz(p)[2], (11, 1)),
        np.tile(p.arc_center_mm[1], (11, 1)),
        np.tile(p.arc_normal[1], (11, 1)),
        np.full(11, p.arc_angle_rad[1]),
        t,
    )
    np.testing.assert_allclose(pts[:, 2], 6.0 * t, atol=1e-12)
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), 10.0, atol=1e-12)


def test_arc_errors_name_the_line() -> None:
    with pytest.raises(ScenarioError, match=r"line 2: R1: smaller than half the chord"):
        parse_ngc("G0 X10\nG2 X-10 R1 F10\n")
    with pytest.raises(ScenarioError, match=r"line 2: G2/G3: the end is 11\.0000 mm"):
        parse_ngc("G0 X10\nG2 X-11 I-10 F10\n")
    with pytest.raises(ScenarioError, match=r"line 2: G2/G3: an I J K offset along the plane"):
        parse_ngc("G0 X10\nG17 G2 X-10 I-10 K1 F10\n")
    with pytest.raises(ScenarioError, match=r"line 1: I J K R: supported only on G2 / G3"):
        parse_ngc("G1 X10 I5 F10\n")


# --- offsets and machine coordinates ------------------------------------------------------------


def test_work_offsets_and_tool_length_with_tcp_off() -> None:
    offsets = {"G54": [1.0, 2.0, 3.0], "G55": [-10.0, 0.0, 0.0]}
    p = parse_ngc(
        "G54 G0 X0 Y0 Z0\nG55 X0\nG43 H2 Z0\nY1\nG49 Z0\n",
        work_offsets_mm=offsets,
        tool_table_mm={2: 25.0},
    )
    np.testing.assert_allclose(
        p.q[1:, :3],
        [[1, 2, 3], [-10, 2, 3], [-10, 2, 25], [-10, 1, 25], [-10, 1, 0]],
        atol=ATOL_MM,
    )


def test_g53_is_machine_coordinates_for_one_block_only() -> None:
    p = parse_ngc(
        "G0 X0 Y0 Z0\nG53 G0 Z-5\nX1\nG53 X7\n",
        work_offsets_mm={"G54": [100.0, 200.0, 300.0]},
    )
    np.testing.assert_allclose(
        p.q[1:, :3], [[100, 200, 300], [100, 200, -5], [101, 200, -5], [7, 200, -5]], atol=ATOL_MM
    )
    with pytest.raises(ScenarioError, match=r"line 1: G53: needs axis words with G0 or G1 in G90"):
        parse_ngc("G91 G53 G0 Z5\n")


def test_g43_tool_numbers_not_in_the_table_are_named() -> None:
    with pytest.raises(
        ScenarioError, match=r"line 2: H7: tool 7 is not in the tool table \(tools: 1, 2\)"
    ):
        parse_ngc("G0 X0\nG43 H7 Z5\n", tool_table_mm={1: 10.0, 2: 20.0})
    p = parse_ngc("G0 X0\nT3 M6\nG43 Z5\n", tool_table_mm={3: 40.0})
    np.testing.assert_allclose(p.q[2, 2], 45.0, atol=ATOL_MM)


# --- TCP on and off ---------------------------------------------------------------------------


def test_tcp_on_words_are_tip_and_rotary_axes() -> None:
    p = parse_ngc("M428\nG1 X1 Y2 Z3 A30 C45 F100\nM429\nG1 X4 Y5 Z6 A0 C0\n")
    assert p.tcp.tolist() == [False, True, False]
    np.testing.assert_allclose(p.tip_mm[1], [1, 2, 3], atol=ATOL_MM)
    np.testing.assert_allclose(p.tool_axis[1], tool_axis_of_ac(np.radians(30), np.radians(45)))
    assert np.isnan(p.q[1, :3]).all() and np.isnan(p.tip_mm[2]).all()
    np.testing.assert_allclose(p.q[2], [4, 5, 6, 0, 0], atol=ATOL_MM)


def test_g43_4_and_g49_are_the_fanuc_spelling() -> None:
    p = parse_ngc("G43.4 H1 G1 X1 Y2 Z3 A30 C45 F100\nG49 G1 X0 Y0 Z0\n", tool_table_mm={1: 0.0})
    assert p.tcp.tolist() == [False, True, False]


def test_switching_tcp_keeps_the_machine_where_it_is(machine) -> None:
    q0 = [10.0, -20.0, -400.0, np.radians(20.0), np.radians(30.0)]
    text = "G0 X10 Y-20 Z-400 A20 C30\nM428\nG1 X5 F100\nM429\nG1 Z-390\n"
    p = parse_ngc(text, machine=machine)
    tip0 = forward_kinematics(machine, np.array(q0))[0]
    np.testing.assert_allclose(p.tip_mm[2], [5.0, tip0[1], tip0[2]], atol=1e-9)
    poses = program_poses(p, machine)
    np.testing.assert_allclose(poses.q[3], [*poses.q[2, :2], -390.0, *poses.q[2, 3:]], atol=1e-9)
    with pytest.raises(ScenarioError, match=r"line 3: Y: not known after the switch of TCP"):
        parse_ngc(text)


def test_conventional_dialect_negates_the_rotary_words() -> None:
    a = parse_ngc("G0 A10 C-20\n")
    b = parse_ngc("G0 A10 C-20\n", dialect="conventional")
    np.testing.assert_allclose(b.q[1, 3:], -a.q[1, 3:], atol=ATOL_RAD)
    np.testing.assert_allclose(a.q[1, 3:], np.radians([10.0, -20.0]), atol=ATOL_RAD)


# --- what is not supported --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (
            "G0 X1\nG81 X1 Y1 Z-3 R1\n",
            r"prog\.ngc: line 2: G81: canned cycles with motion .* post the program with the "
            r"cycles expanded .*; "
            r"supported G codes: G0 G1 G2 G3",
        ),
        ("G0 X1\n\n#<depth> = 3\n", r"prog\.ngc: line 3: .*parameters \(#1, #<name>\)"),
        ("G1 X[1+2]\n", r"prog\.ngc: line 1: .*expressions"),
        ("o100 sub\n", r"prog\.ngc: line 1: O100SUB: O-words \(subroutines"),
        ("G0 X1\nO2\n", r"prog\.ngc: line 2: O2: O-words .*; supported words: X Y Z"),
        ("G1 X1 F10\nM10\n", r"prog\.ngc: line 2: M10: not supported; supported M codes: M0 M1"),
        ("G1 X1 F10\nM98 P1000\n", r"line 2: M98: subprogram calls .* subprograms expanded"),
        ("G1 X1 F10\nG1 E5\n", r"prog\.ngc: line 2: E5: the letter E is not supported"),
        ("G1 X1 X2 F10\n", r"prog\.ngc: line 1: X: given twice on one line"),
        ("G0 G1 X1 F10\n", r"prog\.ngc: line 1: G words of one modal group \(motion\)"),
        ("G1 X1 (unclosed F10\n", r"prog\.ngc: line 1: .*must be closed on its line"),
        ("G1 X1.2.3 F10\n", r"prog\.ngc: line 1: \.3F10: '\.' where a word"),
        ("G1 X F10\n", r"prog\.ngc: line 1: XF10: a letter without a number"),
        ("X1\n", r"prog\.ngc: line 1: axis words before any G0, G1, G2 or G3"),
        ("G0 B5\n", r"prog\.ngc: line 1: B5: the machine has no B axis \(its axes are X Y Z A C\)"),
        ("G4\n", r"prog\.ngc: line 1: G4: G4 needs P, the dwell in seconds"),
        ("G4 P-1\n", r"prog\.ngc: line 1: P-1: G4 needs P, the dwell in seconds"),
        ("0 BEGIN PGM T MM\n", r"line 1: 0BEGINPGMTMM: this reads as Heidenhain conversational"),
        ("G21\nTRAORI\n", r"line 2: TRAORI: this reads as Siemens Sinumerik code"),
        ("G1 X=10 F100\n", r"line 1: G1X=10F100: this reads as Siemens Sinumerik code"),
        ("G4 P86401\n", r"prog\.ngc: line 1: P86401: G4 needs P, .*\(0 <= P <= 86400, a day\)"),
        ("G1 X1 F0.0009\n", r"prog\.ngc: line 1: F: F below 0.001 \(mm/min; 1/min under G93\)"),
        ("G1 X1" + "0" * 400 + " F1\n", r"line 1: X10000000000\.\.\.: a number of 401 digits"),
        ("G28 G0 Z0\n", r"prog\.ngc: line 1: G28: with G0 on one line"),
        ("G4 G64 P1\n", r"prog\.ngc: line 1: P1: G4 and G64 on one line"),
        ("G41 D1\n", r"prog\.ngc: line 1: .*(G41: cutter radius|D1)"),
        ("G1 X1 F10 P3\n", r"prog\.ngc: line 1: P3: supported only with G64 or G4"),
        ("G1 X1 F0\n", r"prog\.ngc: line 1: F: F must be greater than 0"),
    ],
)
def test_unsupported_words_name_the_file_line_and_word(text, pattern) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        parse_ngc(text, "prog.ngc")


def test_options_are_checked() -> None:
    with pytest.raises(ScenarioError, match=r"dialect = 'siemens': expected one of"):
        parse_ngc("G0 X1\n", dialect="siemens")
    with pytest.raises(ScenarioError, match=r"work offset 'G92': expected one of G54"):
        parse_ngc("G0 X1\n", work_offsets_mm={"G92": [0, 0, 0]})
    with pytest.raises(ScenarioError, match=r"tcp_at_start = True: .* needs machine="):
        parse_ngc("G0 X1\n", tcp_at_start=True)


def test_the_package_docstring_example_runs() -> None:
    import doctest

    import machine_sim.programs

    result = doctest.testmod(machine_sim.programs)
    assert result.attempted > 0 and result.failed == 0


# --- what real posts write (issue 23, item 6; tests/test_cam_posts.py runs whole programs) ---

ATOL = 1e-12
_ONE_MOVE = "G21 G90\nG1 X1. Y2. F100\n"


@pytest.mark.parametrize(
    "text",
    [
        "\ufeff" + _ONE_MOVE + "M30\n",  # a byte order mark
        _ONE_MOVE.replace("\n", "\r\n") + "M30\r\n",  # CRLF
        _ONE_MOVE.replace("\n", "\r") + "M30\r",  # CR alone
        _ONE_MOVE + "M30",  # no final newline
        _ONE_MOVE.lower() + "m30\n",  # lower case
        "%\nO1001 (PART)\n" + _ONE_MOVE + "M30\n%\n",  # a program number after the %
        "(O1001)\n" + _ONE_MOVE + "M30\n",  # a program number in a comment
        "G21G90\nG01X1.Y2.F100.\nM30\n",  # no spaces, G01
        "G21 G90\nG1 X+1. Y+2 F1 00 ; spaces inside a number, leading +\nM30\n",
        "G21 G90 " + " " * 4000 + "\nG1 X1. Y2. F100 (" + "x" * 4000 + ")\nM30\n",  # long lines
        _ONE_MOVE + "M30 (end)\n%\nanything at all after the end: # [ O100 sub\n",
        _ONE_MOVE + "M 3 0\nG81 X5\n",  # M30 spelt with spaces ends it too
    ],
    ids=["bom", "crlf", "cr", "no-final-newline", "lower", "O-number", "O-comment", "no-spaces",
         "spaces-in-numbers", "long-lines", "text-after-M30", "M-3-0"],
)  # fmt: skip
def test_post_spellings_read_as_one_move(text) -> None:
    p = parse_ngc(text)
    np.testing.assert_allclose(p.q[-1], [1.0, 2.0, 0.0, 0.0, 0.0], atol=ATOL)
    assert p.n_moves == 1 and p.feed[0] == 100.0


def test_safety_lines_are_accepted_without_effect() -> None:
    p = parse_ngc(
        "G90 G94 G17 G91.1\nG17 G21 G40 G49 G80 G90\nG0 G80 X1\nG98\nG99 G15 G97 M101\nX2\nM30\n"
    )
    # G80 keeps the motion mode (no cycle is in force): "X2" continues the G0.
    assert p.kind.tolist() == ["rapid", "rapid"]
    np.testing.assert_allclose(p.q[:, 0], [0.0, 1.0, 2.0], atol=ATOL)
    for word in ("G80", "G91.1", "G98", "G99", "G15", "G97", "M101"):
        assert word in p.no_effect, (word, p.no_effect)


def test_g90_1_takes_i_j_k_as_the_centre_with_the_work_offset() -> None:
    # G55 at (100, 0, 0): the start X10 Y0 is at 110, 0; the centre I0 J0 at 100, 0 (absolute,
    # offset added); a half circle to X-10 (90, 0) counter-clockwise.
    p = parse_ngc(
        "G55 G0 X10 Y0\nG90.1 G3 X-10 Y0 I0 J0 F100\nG91.1 G3 X10 Y0 I10 J0\n",
        work_offsets_mm={"G55": [100.0, 0.0, 0.0]},
    )
    np.testing.assert_allclose(p.arc_center_mm[1], [100.0, 0.0, 0.0], atol=ATOL)
    assert p.arc_angle_rad[1] == pytest.approx(np.pi, abs=1e-12)
    # Back under G91.1, I10 from the start (90, 0) is the same centre.
    np.testing.assert_allclose(p.arc_center_mm[2], [100.0, 0.0, 0.0], atol=ATOL)


def test_g28_and_g30_go_through_the_intermediate_point_to_the_stored_one() -> None:
    # G54 at (5, 5, -100): G28 X10 goes to X10 in G54 (machine 15), then X alone to the stored
    # G28 position's X (machine -50); G30 without words takes every axis to the G30 position;
    # G28 G91 Z0 moves Z nowhere, then to the stored Z (machine -20).
    stored = {"G28": [-50.0, 0.0, -20.0, 0.0, 0.0], "G30": [1.0, 2.0, -3.0, 4.0, 5.0]}
    p = parse_ngc(
        "G54 G0 X0 Y0 Z0\nG28 X10\nG30\nG1 X1 F100\nG28 G91 Z0\nG90\nM30\n",
        work_offsets_mm={"G54": [5.0, 5.0, -100.0]},
        reference_positions=stored,
    )
    q = p.q
    np.testing.assert_allclose(q[1], [5, 5, -100, 0, 0], atol=ATOL)
    np.testing.assert_allclose(q[2], [15, 5, -100, 0, 0], atol=ATOL)  # the intermediate point
    np.testing.assert_allclose(q[3], [-50, 5, -100, 0, 0], atol=ATOL)  # X alone to G28's
    np.testing.assert_allclose(q[4, :3], [1, 2, -3], atol=ATOL)  # every axis to G30's
    np.testing.assert_allclose(np.degrees(q[4, 3:]), [4, 5], atol=1e-12)
    np.testing.assert_allclose(q[5, 0], 1 + 5, atol=ATOL)  # back in G54: X1 is machine 6
    np.testing.assert_allclose(q[6], q[5], atol=ATOL)  # G91 Z0: where it is
    np.testing.assert_allclose(q[7], [6, 2, -20, q[5, 3], q[5, 4]], atol=ATOL)
    assert p.kind.tolist() == ["rapid", "rapid", "rapid", "rapid", "feed", "rapid", "rapid"]
    assert p.line.tolist() == [1, 2, 2, 3, 4, 5, 5]
    with pytest.raises(ScenarioError, match=r"reference position 'G29': expected G28 or G30"):
        parse_ngc("G28\n", reference_positions={"G29": [0, 0, 0, 0, 0]})


def test_dwells_and_stops_hold_the_machine_at_their_points() -> None:
    # G4 before the line's motion, M0 / M1 after it (LinuxCNC's order of execution); two at
    # one point add up; a G4 before any move holds at the start.
    p = parse_ngc("G4 P1\nG1 X1 F100\nG4 P0.5\nG1 X2 G4 P0.25\nM1\nG1 X3\nM0\nM30\n")
    assert np.flatnonzero(p.stop_at).tolist() == [0, 1, 2, 3]
    np.testing.assert_allclose(p.dwell_s, [1.0, 0.75, 0.0, 0.0], atol=0)
    assert "M0" not in p.no_effect and "M1" not in p.no_effect


def test_g43_h_without_any_tool_table_takes_the_models_tool() -> None:
    # A post's program run on its own (no scenario tool table): G43 H1 holds the model's own
    # tool (length 0 relative to it) and names H1 among the words without effect; with a
    # table, a tool missing from it still exits 2 (test above).
    p = parse_ngc("G0 X0 Z0\nG43 Z15. H1 D1\nT2 M6\nG43 Z5.\nM30\n")
    assert p.tool_offset_mm == 0.0
    np.testing.assert_allclose(p.q[2:, 2], [15.0, 5.0], atol=ATOL)
    assert "H1" in p.no_effect and "H2" in p.no_effect
    assert "D" in p.no_effect  # D1 (a Fanuc post's radius register) without G41 / G42


def test_arc_end_rounding_is_accepted_as_linuxcnc_accepts_it() -> None:
    # LinuxCNC's CENTER_ARC_RADIUS_TOLERANCE_MM = 2 · 0.01 · √2 = 0.0283 mm (or 0.1 % of the
    # radius): a quarter circle of r 10 whose end is 0.02 mm long reads (a spiral from r 10 to
    # 10.02); 0.05 mm long exits 2.
    p = parse_ngc("G0 X10 Y0\nG3 X0 Y10.02 I-10 J0 F100\n")
    assert p.arc_angle_rad[1] == pytest.approx(np.pi / 2, abs=1e-12)
    with pytest.raises(ScenarioError, match=r"line 2: G2/G3: the end is 10\.0500 mm from"):
        parse_ngc("G0 X10 Y0\nG3 X0 Y10.05 I-10 J0 F100\n")


def test_g90_1_reads_an_omitted_word_as_the_coordinate_0() -> None:
    # G90.1 with J omitted: the centre's Y is 0 (LinuxCNC passes 0 for a word not given), not
    # the start's: from (10, 5) about (0, 0) to (-5, 10) is r = √125 either end.
    p = parse_ngc("G0 X10 Y5\nG90.1 G3 X-5 Y10 I0 F100\n")
    np.testing.assert_allclose(p.arc_center_mm[1], [0.0, 0.0, 0.0], atol=ATOL)


def test_g59_1_to_g59_3_are_work_offsets_as_in_linuxcnc() -> None:
    p = parse_ngc(
        "G59.2 G0 X1\nG59.3 X1\nG54 X1\nM30\n",
        work_offsets_mm={"G59.2": [10.0, 0.0, 0.0], "G59.3": [20.0, 0.0, 0.0]},
    )
    np.testing.assert_allclose(p.q[1:, 0], [11.0, 21.0, 1.0], atol=ATOL)
