"""Fixtures shared by the test modules: runs that several modules need, made once a session
(once a pytest-xdist worker)."""

from __future__ import annotations

from pathlib import Path

import pytest

from machine_sim.evaluate.results import RunResult
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).parents[1]
R_TEST = ROOT / "scenarios" / "r_test.toml"


@pytest.fixture(scope="session")
def r_test_run() -> RunResult:
    """scenarios/r_test.toml run as it stands, all at once (the default machine, friction
    on): the contour kernel's test on the R-test's tips and the windowed run's comparison
    (tests/test_window.py) read it."""
    return run_scenario(load_scenario(R_TEST))
