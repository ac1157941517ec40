"""The examples in the README and in docstrings run as written."""

from __future__ import annotations

import doctest
from pathlib import Path

import g4
import g4._construct
import machine_sim.errors

ROOT = Path(__file__).parents[1]


def test_readme_session() -> None:
    result = doctest.testfile(str(ROOT / "README.md"), module_relative=False)
    assert result.attempted > 0 and result.failed == 0


def test_docstring_examples() -> None:
    for module in (g4, g4._construct, machine_sim.errors):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0, module.__name__


def test_readme_main_job_prints_what_the_readme_shows(whole_runs) -> None:
    """The README quotes the main job's summary; the run is deterministic, so it must match.
    (The run is the session's run of the scenario as it stands, `whole_runs`.)"""
    from machine_sim.evaluate.report import format_summary

    readme = (ROOT / "README.md").read_text()
    block = readme.split("```\nmachine_bicubic_mi: ", 1)[1].split("\n...\n", 1)[0]
    quoted = ("machine_bicubic_mi: " + block).splitlines()
    report = whole_runs("machine_bicubic_mi.toml").report
    printed = format_summary(report).splitlines()
    assert printed[: len(quoted)] == quoted


def test_readme_python_api_runs(capsys) -> None:
    """The README's five-line Python example runs as written and prints an error figure."""
    readme = (ROOT / "README.md").read_text()
    block = readme.split("```python\nimport machine_sim as ms\n", 1)[1].split("```", 1)[0]
    exec(compile("import machine_sim as ms\n" + block, "README.md", "exec"), {})
    assert "max |e_T| = " in capsys.readouterr().out
