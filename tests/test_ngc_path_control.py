"""The reader's path control: G61 (exact path), G61.1 (exact stop) and G64 P Q (blending
within a tolerance), modal and carried by every move; bad tolerances named with their line."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError
from machine_sim.programs import parse_ngc
from machine_sim.programs.program import PATH_MODE_NAMES

ATOL_MM = 1e-12


def test_each_move_carries_the_mode_and_tolerances_in_force() -> None:
    p = parse_ngc(
        "G1 X1 F100\n"  # 1: nothing said
        "G64 P0.05 Q0.01\n"  # 2: blend, P and Q
        "X2\n"  # 3
        "G61 X3\n"  # 4: exact path on its own line's move
        "G64 X4\n"  # 5: best speed: no bound (P = inf, no Q)
        "G64 P0.02 X5\n"  # 6: Q takes P
        "G0 Y1\n"  # 7: a rapid carries the mode too
        "G61.1 G1 X6\n"  # 8: exact stop
        "X7\n"  # 9
        "G20 G64 P0.001 X0.3\n"  # 10: inch
    )
    assert p.line.tolist() == [1, 3, 4, 5, 6, 7, 8, 9, 10]
    assert p.path_mode.tolist() == [
        "unset",
        "blend",
        "exact_path",
        "blend",
        "blend",
        "blend",
        "exact_stop",
        "exact_stop",
        "blend",
    ]
    nan, inf = np.nan, np.inf
    np.testing.assert_allclose(
        p.path_tolerance_mm, [nan, 0.05, nan, inf, 0.02, 0.02, nan, nan, 0.0254], atol=ATOL_MM
    )
    np.testing.assert_allclose(
        p.naive_cam_tolerance_mm,
        [nan, 0.01, nan, nan, 0.02, 0.02, nan, nan, 0.0254],
        atol=ATOL_MM,
    )
    assert set(p.path_mode.tolist()) <= set(PATH_MODE_NAMES)


def test_the_fields_are_read_only_and_default_to_unset() -> None:
    p = parse_ngc("G1 X1 F10\nX2\n")
    assert p.path_mode.tolist() == ["unset", "unset"]
    assert np.all(np.isnan(p.path_tolerance_mm)) and np.all(np.isnan(p.naive_cam_tolerance_mm))
    for name in ("path_mode", "path_tolerance_mm", "naive_cam_tolerance_mm"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(p, name)[0] = getattr(p, name)[1]


def test_q0_turns_the_naive_cam_detector_off() -> None:
    p = parse_ngc("G64 P0.1 Q0\nG1 X1 F10\n")
    assert p.path_tolerance_mm.tolist() == [0.1] and p.naive_cam_tolerance_mm.tolist() == [0.0]


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("G64 P0\nG1 X1 F10\n", r"prog\.ngc: line 1: P0: G64 P = 0 mm: expected a tolerance"),
        ("G1 X1 F10\nG64 P-0.1\n", r"prog\.ngc: line 2: P-0\.1: G64 P = -0\.1 mm: expected"),
        ("G64 P12\n", r"prog\.ngc: line 1: P12: G64 P = 12 mm: .* at most 10 mm"),
        ("G20\nG64 P0.5\n", r"prog\.ngc: line 2: P0\.5: G64 P = 12\.7 mm: .* at most 10 mm"),
        ("G64 P0.1 Q-1\n", r"prog\.ngc: line 1: Q-1: G64 Q = -1 mm: expected a tolerance at"),
        ("G64 P0.1 Q11\n", r"prog\.ngc: line 1: Q11: G64 Q = 11 mm"),
        ("G64 Q0.1\n", r"prog\.ngc: line 1: Q0\.1: G64 Q needs P"),
        ("G61 P0.1\n", r"prog\.ngc: line 1: P0\.1: supported only with G64"),
        ("G61.1 Q0.1\n", r"prog\.ngc: line 1: Q0\.1: supported only with G64"),
        ("G61 G64 P0.1\n", r"prog\.ngc: line 1: G words of one modal group \(path\)"),
        ("G61.2\n", r"prog\.ngc: line 1: G61\.2: not supported; supported G codes: .*G61 G61\.1"),
    ],
)
def test_bad_path_control_names_the_line_word_and_value(text, pattern) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        parse_ngc(text, "prog.ngc")


def test_the_cli_exits_2_naming_the_file_line_and_value(tmp_path, capsys) -> None:
    program = tmp_path / "bad.ngc"
    program.write_text("G21 G90\nG64 P25\nG1 X1 F100\n")
    scenario = tmp_path / "bad.toml"
    scenario.write_text('name = "bad"\n[program]\npath = "bad.ngc"\nmode = "axis"\n')
    assert main(["run", str(scenario)]) == 2
    err = capsys.readouterr().err
    assert "bad.ngc" in err and "line 2: P25: G64 P = 25 mm" in err
    assert "Traceback" not in err
