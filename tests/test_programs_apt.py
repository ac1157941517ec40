"""Tests of the APT CL reader: statements, units, continuation, one-shot RAPID, errors."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.errors import ScenarioError
from machine_sim.programs import parse_apt, read_program

ATOL = 1e-12

BASIC = """\
$$ a comment line
PARTNO/BRACKET, OP 20
UNITS/MM
MULTAX/ON
CUTTER/10.0,2.0
FROM/0,0,50,0,0,1
RAPID
GOTO/10,0,5,0,0,1
FEDRAT/600,MMPM
GOTO/10,10,5,0.0,0.6,$
0.8
GOTO/20,10,5   $$ the tool axis stays
FEDRAT/IPM,10
GOTO/20,20,5
FINI
GOTO/99,99,99
"""


def test_basic_statements() -> None:
    p = parse_apt(BASIC)
    np.testing.assert_allclose(
        p.tip_mm, [[0, 0, 50], [10, 0, 5], [10, 10, 5], [20, 10, 5], [20, 20, 5]], atol=ATOL
    )
    np.testing.assert_allclose(
        p.tool_axis,
        [[0, 0, 1], [0, 0, 1], [0, 0.6, 0.8], [0, 0.6, 0.8], [0, 0.6, 0.8]],
        atol=ATOL,
    )
    assert p.kind.tolist() == ["rapid", "feed", "feed", "feed"]
    np.testing.assert_allclose(p.feed[1:], [600.0, 600.0, 254.0], atol=ATOL)
    assert p.line.tolist() == [8, 10, 12, 14]
    assert p.tcp.all() and np.isnan(p.q).all()
    assert p.no_effect == ("FINI", "PARTNO")
    assert p.cutter is not None and p.cutter.label == "bull D10 r2"  # CUTTER/10.0,2.0


def test_inches_and_the_first_goto_as_start() -> None:
    p = parse_apt("UNITS/INCHES\nMULTAX\nFEDRAT/10\nGOTO/1,2,3,1,0,0\nGOTO/2,2,3\n")
    np.testing.assert_allclose(p.tip_mm, [[25.4, 50.8, 76.2], [50.8, 50.8, 76.2]], atol=ATOL)
    np.testing.assert_allclose(p.feed, [254.0], atol=ATOL)
    np.testing.assert_allclose(p.tool_axis[1], [1, 0, 0], atol=ATOL)


def test_tool_axes_are_normalised() -> None:
    p = parse_apt("MULTAX/ON\nFEDRAT/100\nGOTO/0,0,0,0,0.6,0.80004\nGOTO/1,0,0\n")
    np.testing.assert_allclose(np.linalg.norm(p.tool_axis, axis=1), 1.0, atol=ATOL)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("GOTO/0,0,0\nCIRCLE/0,0,0,0,0,1,5\n", r"part\.cl: line 2: CIRCLE: no GOTO after it"),
        (
            "GOTO/5,0,0\nFEDRAT/100\nCIRCLE/0,0,0,0,0,1,5\nGOTO/0,6,0\n",
            r"line 3: CIRCLE: the arc's end \(line 4 ends it\) is 6\.0000 mm from its axis",
        ),
        ("GOTO/5,0,0\nCIRCLE/0,0,0,0,0,1\n", r"line 2: CIRCLE: .*expected xc,yc,zc,i,j,k,r"),
        (
            "GOTO/5,0,0\nFEDRAT/9\nCIRCLE/0,0,0,0,0,1,5\nRAPID\nGOTO/0,5,0\n",
            r"line 5: GOTO: a RAPID ends the CIRCLE",
        ),
        ("GOTO/0,0,0\nTLAXIS/NORMPS\n", r"part\.cl: line 2: TLAXIS/NORMPS: expected TLAXIS/i,j,k"),
        ("GOTO/0,0,0\nTLAXIS/0,0,3\n", r"line 2: TLAXIS: tool axis length 3; expected a unit"),
        ("GOTO/0,0,0\nWOBBLE/3\n", r"line 2: WOBBLE: not supported; supported: GOTO FROM RAPID"),
        (
            "GOTO/0,0,0\nCYCLE/DRILL,5\n",
            r"line 2: CYCLE/DRILL,5: expected OFF \(canned cycles .* expand cycles",
        ),
        ("GOTO/0,0,0\nCUTCOM/LEFT\n", r"line 2: CUTCOM/LEFT: expected OFF .*CUTCOM/OFF"),
        ("GOTO/0,0,0\nROTABL/90,CLW\n", r"line 2: ROTABL: rotary indexing .* GOTO/x,y,z,i,j,k"),
        ("ORIGIN/0,0,5\n", r"line 1: ORIGIN: ORIGIN \(a post-processor offset\) .* MSYS"),
        ("MSYS/0,0,0,1,0,0\n", r"line 1: MSYS: 6 numbers; expected x0,y0,z0,xi"),
        ("MSYS/0,0,0,1,0,0,1,0,0\n", r"line 1: MSYS: its X and Y axes are not orthonormal"),
        ("GOTO/0,0,0\nDELAY/-1\n", r"line 2: DELAY/-1: expected DELAY/t"),
        ("TLDATA/DRILL,5,0\n", r"line 1: TLDATA/DRILL,5,0: expected TLDATA/MILL"),
        ("MULTAX/ON\nGOTO/0,0,0,0,0,2\n", r"line 2: GOTO: tool axis length 2; expected a unit"),
        ("GOTO/0,0\n", r"line 1: GOTO: 2 numbers; expected x,y,z\[,i,j,k\]"),
        ("GOTO/0,0,a\n", r"line 1: GOTO: expected numbers separated by commas, found '0,0,a'"),
        ("GOTO/0,0,0\nGOTO/1,0,0\n", r"line 2: GOTO: a feed move before any FEDRAT"),
        ("UNITS/FEET\n", r"line 1: UNITS/FEET: expected MM or INCHES"),
        ("FEDRAT/-5\n", r"line 1: FEDRAT: '-5': expected f\[,MMPM\|IPM\], f >= 0.001"),
        ("FEDRAT/1e-300\n", r"line 1: FEDRAT: '1e-300': expected .*f >= 0.001 \(a move of 1 mm"),
        ("FROM/0,0,0\nDELAY/1e308\n", r"line 2: DELAY/1e308: expected .* 0 <= t <= 86400 seconds"),
        ("GOTO/0,0,0\nFROM/1,1,1\n", r"line 2: FROM: must come before the first GOTO"),
        ("PARTNO/X\n", r"part\.cl: no GOTO: the program has no points"),
    ],
)
def test_errors_name_the_file_line_and_statement(text, pattern) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        parse_apt(text, "part.cl")


def test_read_program_chooses_the_reader_by_suffix(tmp_path) -> None:
    cl = tmp_path / "a.cl"
    cl.write_text("GOTO/0,0,0\nFEDRAT/100\nGOTO/1,0,0\n", encoding="utf-8")
    ngc = tmp_path / "a.ngc"
    ngc.write_text("G1 X1 F100\n", encoding="utf-8")
    assert read_program(cl).format == "apt"
    assert read_program(ngc).format == "ngc"
    assert read_program(cl, "apt").source == str(cl)
    with pytest.raises(ScenarioError, match=r"suffix '\.txt': expected one of \.ngc"):
        read_program(tmp_path / "a.txt")
    with pytest.raises(ScenarioError, match=r"missing\.ngc: no such program file"):
        read_program(tmp_path / "missing.ngc")
    (tmp_path / "d.cl").mkdir()
    with pytest.raises(ScenarioError, match=r"d\.cl: is a directory; expected a program file"):
        read_program(tmp_path / "d.cl")
    (tmp_path / "b.ngc").write_bytes(b"G1\x00X1")
    with pytest.raises(ScenarioError, match=r"b\.ngc: a binary file; expected a program file"):
        read_program(tmp_path / "b.ngc")


def test_godlta_moves_by_an_increment_or_along_the_tool_axis() -> None:
    # MSYS turns x' to the part's +Y and y' to -X; the axis (0, .6, .8) in it is (-.6, 0, .8).
    p = parse_apt(
        "MSYS/0,0,0,0,1,0,-1,0,0\nGOTO/0,0,10,0,0.6,0.8\nFEDRAT/100\nGODLTA/1,0,0\n"
        "GODLTA/-5\nRAPID\nGODLTA/0,0,3\n"
    )
    # (0, 0, 10) + R (1, 0, 0) = (0, 1, 10); then -5 (-.6, 0, .8) = (3, 0, -4); then +3 in z.
    np.testing.assert_allclose(p.tip_mm, [[0, 0, 10], [0, 1, 10], [3, 1, 6], [3, 1, 9]], atol=ATOL)
    assert p.kind.tolist() == ["feed", "feed", "rapid"]
    with pytest.raises(ScenarioError, match=r"line 1: GODLTA: a move by an increment before"):
        parse_apt("GODLTA/1,0,0\n")


def test_a_multi_point_goto_record_continues_its_rapid_and_its_circle() -> None:
    # PTC Creo's CL (its "CL Output for Circular Interpolation"): GOTO, CIRCLE, then a GOTO
    # whose record lists the points on the arc, one line each, the last the end: 45, 45 and
    # 90 degrees about +Z; the GOTO after it is straight. A RAPID GOTO's points are all rapid.
    p = parse_apt(
        "GOTO/10,0,0\nFEDRAT/100\nCIRCLE/0,0,0,0,0,1,10\nGOTO/7.0710678,7.0710678,0\n"
        "0,10,0\n-10,0,0\nGOTO/-10,-5,0\nRAPID\nGOTO/-10,-5,10\n-10,5,10\n"
    )
    assert p.kind.tolist() == ["arc", "arc", "arc", "feed", "rapid", "rapid"]
    np.testing.assert_allclose(np.degrees(p.arc_angle_rad[:3]), [45, 45, 90], atol=1e-6)
    np.testing.assert_allclose(p.tip_mm[-1], [-10, 5, 10], atol=ATOL)
    with pytest.raises(ScenarioError, match=r"line 2: 1,2,3: expected WORD or WORD/arg"):
        parse_apt("FEDRAT/100\n1,2,3\n")  # numbers alone, after no GOTO
