"""A program's errors name its file once (issue 23): ``x.ngc: line 3: ...`` when the program
is run directly, ``s.toml: [program] path = 'x.ngc': line 3: ...`` when a scenario names it,
for G-code and APT, through ``run`` and ``compare``; exit code 2, never a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError

HEAD = "machine-sim: error: "
BAD_NGC = "G21 G90 G94\nG1 X0 Y0 Z5 F1000\nG1 X1 Y2 Z3 Q!\nM2\n"
BAD_NGC_WHAT = "line 3: Q!: a letter without a number (found 'Q!')"
BAD_APT = "FROM/0,0,50\nFEDRAT/1000\nGOTO/1,2,3,0,0,1\nGOTO/1,2\n"
BAD_APT_WHAT = "line 4: GOTO: 2 numbers; expected x,y,z[,i,j,k]"
# Z = 5 mm is above trunnion_ac's Z travel (its top is 0 mm): the first point outside it.
FAR_NGC = "G21 G90 G94\nG1 X0 Y0 Z5 F1000\nG1 X10 Y0 Z5\nM2\n"
FAR_WHAT = "program point 1, line 2: pose 1: axis Z = +5.000000 mm is above its travel limit"
# The bad programs: file name, text, the message after the file's name.
PROGRAMS = pytest.mark.parametrize(
    ("name", "text", "what"),
    [
        ("part7.ngc", BAD_NGC, BAD_NGC_WHAT),
        ("part7.cl", BAD_APT, BAD_APT_WHAT),
        ("far7.ngc", FAR_NGC, FAR_WHAT),
    ],
    ids=["gcode-line", "apt-line", "gcode-travel"],
)


def _error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The one error line ``argv`` prints, with exit code 2."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    assert err.startswith(HEAD) and err.count("\n") == 1, err
    return err[len(HEAD) :].rstrip("\n")


def _scenario(folder: Path, program: str) -> str:
    (folder / "s.toml").write_text(f'[program]\npath = "{program}"\n', encoding="utf-8")
    return "s.toml"


@PROGRAMS
@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_program_run_directly_is_named_once(
    tmp_path, monkeypatch, capsys, name, text, what, command
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).write_text(text, encoding="utf-8")
    message = _error([command, name], capsys)
    assert message.startswith(f"{name}: {what}"), message
    assert message.count(Path(name).stem) == 1, message
    assert "[program]" not in message, message


@PROGRAMS
def test_a_program_of_a_scenario_is_named_by_its_key(
    tmp_path, monkeypatch, capsys, name, text, what
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).write_text(text, encoding="utf-8")
    message = _error(["run", _scenario(tmp_path, name)], capsys)
    assert message.startswith(f"s.toml: [program] path = '{name}': {what}"), message
    assert message.count(Path(name).stem) == 1, message


def test_an_absolute_program_path_is_named_as_the_scenario_writes_it(tmp_path, capsys):
    program = tmp_path / "part7.ngc"
    program.write_text(BAD_NGC, encoding="utf-8")
    toml = tmp_path / _scenario(tmp_path, str(program))
    message = _error(["run", str(toml)], capsys)
    assert message.startswith(f"{toml}: [program] path = '{program}': {BAD_NGC_WHAT}"), message
    assert message.count("part7.ngc") == 1, message


@pytest.mark.parametrize(
    ("make", "what"),
    [
        (lambda p: None, "no such program file; expected a G-code or APT program file"),
        (lambda p: p.mkdir(), "is a directory; expected a G-code or APT program file"),
        (lambda p: p.write_bytes(b"G1 X0\x00\n"), "a binary file; expected a program file"),
    ],
    ids=["missing", "directory", "binary"],
)
def test_an_unreadable_program_run_directly_is_named_once(
    tmp_path, monkeypatch, capsys, make, what
):
    monkeypatch.chdir(tmp_path)
    make(tmp_path / "part7.ngc")
    message = _error(["run", "part7.ngc"], capsys)
    assert message.startswith(f"part7.ngc: {what}"), message
    assert message.count("part7.ngc") == 1, message


@pytest.mark.parametrize("direct", [True, False], ids=["direct", "scenario"])
def test_a_program_too_long_to_hold_is_named_once(tmp_path, monkeypatch, capsys, direct):
    # 100 mm at F0.001 mm/min: 6e6 s of programmed time, refused before any stage allocates.
    monkeypatch.chdir(tmp_path)
    text = "G21 G90 G94\nG1 X0 Y0 Z-50 F1000\nG1 X100 F0.001\nM2\n"
    (tmp_path / "slow7.ngc").write_text(text, encoding="utf-8")
    file = "slow7.ngc" if direct else _scenario(tmp_path, "slow7.ngc")
    head = "slow7.ngc" if direct else "s.toml: [program] path = 'slow7.ngc'"
    message = _error(["run", file], capsys)
    assert message.startswith(f"{head}: its F words ask for 6e+06 s: at least "), message
    assert message.count("slow7") == 1, message


@pytest.mark.parametrize(
    ("context", "places", "expected"),
    [
        ((), ("s.toml", "[machine]"), "s.toml: [machine]: x"),
        # Raised naming the scenario already: the section goes after it (was "[machine]: s.toml").
        (("s.toml",), ("s.toml", "[machine]"), "s.toml: [machine]: x"),
        (
            ("in.ini",),
            ("s.toml", "[machine] limits_file"),
            "s.toml: [machine] limits_file: in.ini: x",
        ),
        (("s.toml", "[machine]"), ("s.toml", "[machine]"), "s.toml: [machine]: x"),
    ],
)
def test_places_are_added_outermost_first_each_once(context, places, expected):
    assert str(ScenarioError("x", context=context).locate(*places)) == expected
