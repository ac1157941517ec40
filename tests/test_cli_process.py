"""The warmed command-line runner (`cli_process`) answers as a fresh ``python -m`` process
does: the same exit code, stdout and stderr for a bad input, a help page and a run; an
uncaught exception still shows as a traceback with exit 1; a hang is killed at the timeout."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from cli_process import CliProcesses
from test_bad_input import CASES, Case, _run_plain, _write_files

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def cli() -> Iterator[CliProcesses]:
    processes = CliProcesses()
    yield processes
    processes.close()


def _no_wall_time(text: str) -> str:
    """The run's closing "wall time 4.1 s" differs from run to run: the rest may not."""
    return re.sub(r"wall time [\d.]+ s", "wall time", text)


def _case(case_id: str) -> Case:
    return next(c for c in CASES if c.id == case_id)


@pytest.mark.parametrize("case_id", ["toml-syntax", "unknown-machine", "unreachable-pose"])
def test_a_bad_input_answers_as_in_a_fresh_process(
    cli: CliProcesses, tmp_path: Path, case_id: str
) -> None:
    """(The fresh process is given 120 s: its start alone, 1.7 s of CPU, takes over 10 s of
    wall time on this 2-core machine when other jobs share it.)"""
    case = _case(case_id)
    plain = _run_plain(case, tmp_path / "plain", 120.0)
    _write_files(case, tmp_path / "forked")
    forked = cli.run(case.args, tmp_path / "forked", 10.0)
    assert plain.returncode == forked.returncode == 2
    assert plain.stdout == forked.stdout
    assert plain.stderr.replace("plain", "forked") == forked.stderr


def test_a_help_page_and_a_run_answer_as_in_a_fresh_process(cli: CliProcesses, tmp_path: Path):
    """``--help`` ends in SystemExit(0); a small run prints its report: both the same."""
    (tmp_path / "s.toml").write_text(
        '[surface]\npaper = "bicubic"\n[toolpath]\nn = 2\ndirection = "u"\n'
        "[machine]\npart_offset_mm = [-30.0, -30.0, 0.0]\n"
    )
    for args in (["run", "--help"], ["run", "s.toml"]):
        plain = subprocess.run(
            [sys.executable, "-m", "machine_sim.cli", *args],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        forked = cli.run(args, tmp_path, 120.0)
        assert (plain.returncode, _no_wall_time(plain.stdout), plain.stderr) == (
            forked.returncode,
            _no_wall_time(forked.stdout),
            forked.stderr,
        ), args
        assert plain.stdout  # each prints something to compare


def test_an_uncaught_exception_is_a_traceback_and_exit_1(cli: CliProcesses, tmp_path: Path):
    """A module of the working directory (``sys.path[0]``, as for ``python -m``) that raises:
    the traceback and exit 1 a fresh interpreter gives, so the corpus's "no traceback" holds
    the command line, not the runner."""
    (tmp_path / "boom.py").write_text('raise ValueError("boom from the test")\n')
    plain = subprocess.run(
        [sys.executable, "-m", "boom"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    forked = cli.run([], tmp_path, 60.0, module="boom")
    for proc in (plain, forked):
        assert proc.returncode == 1
        assert proc.stderr.startswith("Traceback (most recent call last):")
        assert proc.stderr.splitlines()[-1] == "ValueError: boom from the test"


def test_a_command_that_hangs_is_killed_at_the_timeout(cli: CliProcesses, tmp_path: Path):
    (tmp_path / "hang.py").write_text("import time\ntime.sleep(60)\n")
    with pytest.raises(subprocess.TimeoutExpired):
        cli.run([], tmp_path, 0.5, module="hang")
    # The runner goes on with the next command.
    (tmp_path / "ok.py").write_text("print('ok')\n")
    assert cli.run([], tmp_path, 30.0, module="ok").stdout == "ok\n"
