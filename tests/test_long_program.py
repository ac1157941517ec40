"""The long finishing program's generator (issue 25, `machine_sim.programs.standard`): its
programmed time is the minutes asked, it reads, it is seeded, it is posted with TCP and G93,
and a bad number of minutes is a clear error."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.errors import ScenarioError
from machine_sim.machine.model import load_machine
from machine_sim.programs import parse_ngc, program_poses, programmed_time
from machine_sim.programs.standard import long_finishing_program

ROOT = Path(__file__).parents[1]
COMMITTED = ROOT / "scenarios" / "programs" / "long_finish.ngc"
TIME_TOLERANCE = 0.02  # of the minutes asked, rapids included: from 1 minute on
RAPIDS_S = 1.0  # the three rapids (to Z-300 with TCP off, over the start, out) on the trunnion


@pytest.fixture(scope="module")
def machine():
    return load_machine()


@pytest.mark.parametrize(("minutes", "seed"), [(1.0, 0), (1.0, 1), (12.0, 7)])
def test_the_programmed_time_is_the_minutes_asked(machine, minutes: float, seed: int) -> None:
    """From the program's own moves as the reader sees them (`programmed_time`: 1/F min per
    G93 move, the rapids at the axes' velocity limits): the whole program within 2 % of the
    minutes, its feed moves alone within 1e-6 (the F words' 4 decimals), the rapids < 1 s."""
    program = parse_ngc(long_finishing_program(minutes, seed), "long", machine=machine)
    time = programmed_time(program_poses(program, machine))
    assert time.total_s == pytest.approx(60.0 * minutes, rel=TIME_TOLERANCE)
    feed = ~program.is_rapid
    assert float(np.sum(time.time_s[feed])) == pytest.approx(60.0 * minutes, rel=1e-6)
    assert 0.0 < float(np.sum(time.time_s[~feed])) < RAPIDS_S
    assert np.all(program.inverse_time[feed])  # every feed move in G93
    assert np.all(program.tcp[2:])  # TCP on from the first move on the part


def test_the_length_comes_from_rows_and_passes_at_a_finishing_feed(machine) -> None:
    """A longer program makes more rows (then passes), not a slower feed: the tip speed of
    the feed moves stays near 1 200 mm/min (within 10 %) from half a minute to 12 minutes,
    and the moves stay 0.5 to 1.5 mm long."""
    for minutes in (0.5, 12.0):
        program = parse_ngc(long_finishing_program(minutes, 3), "long", machine=machine)
        time = programmed_time(program_poses(program, machine))
        cut = ~program.is_rapid
        cut[0] = False  # the plunge
        feed = time.tip_feed_mm_min[cut]
        assert np.all(np.abs(feed / 1200.0 - 1.0) < 0.10), (minutes, feed.min(), feed.max())
        step = time.tip_length_mm[cut]
        assert 0.5 < np.median(step) < 1.5, (minutes, np.median(step))
    assert long_finishing_program(12.0, 3).count("\nG1 ") > 10 * long_finishing_program(
        0.5, 3
    ).count("\nG1 ")


def test_it_is_posted_with_tcp_and_g93_off_the_pole(machine) -> None:
    text = long_finishing_program(1.0, 2)
    lines = text.splitlines()
    assert "M428" in lines and "G93" in lines
    assert lines.index("M428") < lines.index("G93")
    assert lines[-2:] == ["M429", "M30"]
    program = parse_ngc(text, "long", machine=machine)
    a_deg = np.degrees(program_poses(program, machine).q[2:, 3])
    assert a_deg.min() > 15.0  # the 20 deg side tilt keeps the axis off the pole (C defined)


def test_it_is_seeded() -> None:
    assert long_finishing_program(1.0, 4) == long_finishing_program(1.0, 4)
    assert long_finishing_program(1.0, 4) != long_finishing_program(1.0, 5)


def test_the_committed_scenario_program_is_what_the_generator_writes() -> None:
    assert COMMITTED.read_text(encoding="utf-8") == long_finishing_program(1.0, 1)


@pytest.mark.parametrize("minutes", [0.0, -3.0, math.nan, math.inf])
def test_a_bad_number_of_minutes_is_a_clear_error(minutes: float) -> None:
    with pytest.raises(ScenarioError, match=r"minutes = .*expected a finite number of minutes > 0"):
        long_finishing_program(minutes)


def test_the_command_line_writes_the_program_and_exits_2_on_bad_minutes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sub" / "long.ngc"
    assert main(["generate", "long", "--minutes", "0.5", "--seed", "3", "--out", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == long_finishing_program(0.5, 3)
    assert main(["generate", "long", "--minutes", "-1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--minutes" in err and "-1" in err and "Traceback" not in err


def test_python_m_shows_help() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "machine_sim.cli", "generate", "long", "--help"],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    assert done.returncode == 0
    assert "--minutes" in done.stdout and "G93" in done.stdout
