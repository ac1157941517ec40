"""Fixtures shared by the test modules: runs that several modules need, made once a session
(once a pytest-xdist worker)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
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


# -- the compiled kernels, compiled once for both pytest-xdist workers -----------------------

# On a clean clone numba compiles each kernel at its first call and caches it; both workers
# start with runs that need every kernel, so each compiled them all (measured here: a run of a
# tiny cut scenario 52 s of CPU cold, 12 s warm). Before its first test each worker instead
# compiles one half, the halves at the same time: gw0 the cut's kernels (41 s cold), gw1 a
# tiny machine case's (the path's, planner's, servo's and errors'; 43 s cold); each then loads
# the other's half from numba's cache. Only for a session of the whole suite (a few tests
# under -n 2 compile what they need), and an optimisation only: an error here is ignored
# (the test that meets it reports it).
_WARM_FROM_ITEMS = 1000


@pytest.hookimpl(tryfirst=True)  # before the worker reports its collection to the controller
def pytest_collection_finish(session: pytest.Session) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker not in ("gw0", "gw1") or len(session.items) < _WARM_FROM_ITEMS:
        return
    try:
        if worker == "gw0":
            _warm_cut()
        else:
            _warm_machine()
    except Exception:  # an optimisation: the test that meets such an error reports it
        pass


def _warm_cut() -> None:
    """A ball-end slot swept over needles on a plane and its surface figures."""
    from machine_sim.evaluate.cut_kernel import needles_on_patch, sweep_needles
    from machine_sim.evaluate.cut_stats import surface_deviation
    from machine_sim.geometry.cutter import Cutter
    from machine_sim.geometry.surfaces import BezierPatch

    corners = np.array([[[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]], [[0.0, 4.0, 0.0], [4.0, 4.0, 0.0]]])
    needles = needles_on_patch(BezierPatch.from_cartesian(corners), 0.2, 1.0, 2.0)
    tip = np.linspace([1.0, 2.0, 0.5], [3.0, 2.0, 0.5], 5)
    up = np.tile([0.0, 0.0, 1.0], (5, 1))
    sweep = sweep_needles(needles, tip, up, Cutter.of("ball", 2.0), 0.2)
    surface_deviation(needles, sweep.height_mm)


def _warm_machine() -> None:
    """The sweep's machine case (`machine_sim.sweep.warm`): a 2-line pass of the paper's
    bicubic planned, simulated and measured."""
    from machine_sim.sweep.warm import warm

    warm("machine")
