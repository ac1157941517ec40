"""Fixtures shared by the test modules: runs that several modules need, made once a session
(under pytest-xdist, once for both workers: `WholeRuns`)."""

from __future__ import annotations

import collections
import dataclasses
import fcntl
import gc
import os
import pickle
from pathlib import Path
from types import MappingProxyType

import pytest
import warm_kernels

from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).parents[1]


class WholeRuns:
    """Scenarios of scenarios/ run as they stand, all at once (``run_scenario(load_scenario(
    path))``, the default machine): each made once a session and read by every test that
    asks for it (tests/test_window.py's all-at-once run, tests/test_friction_scenarios.py's
    ideal servo, the R-test's contour kernel). Under pytest-xdist the workers share them: the
    first worker to ask for a scenario runs it, under a lock, and writes it (pickled) to the
    session's directory; the other reads it there, the same arrays bit for bit. A worker
    keeps the last few in memory, the others on disk (a whole run of long_finish is ~70 MB)."""

    _IN_MEMORY = 3

    def __init__(self, directory: Path) -> None:
        self._dir, self._got = directory, collections.OrderedDict[str, RunResult]()

    def __call__(self, name: str) -> RunResult:
        if name in self._got:
            self._got.move_to_end(name)
            return self._got[name]
        stem = self._dir / name.replace("/", "_")
        done = stem.with_suffix(".pickle")
        with stem.with_suffix(".lock").open("w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released on close
            if done.exists():
                result = _rebuilt(pickle.loads(done.read_bytes()))
            else:
                result = run_scenario(load_scenario(ROOT / "scenarios" / name))
                partial = stem.with_suffix(".partial")
                with partial.open("wb") as f:
                    _ResultPickler(f, protocol=pickle.HIGHEST_PROTOCOL).dump(result)
                partial.replace(done)
        self._got[name] = result
        while len(self._got) > self._IN_MEMORY:
            self._got.popitem(last=False)
        return result


class _ResultPickler(pickle.Pickler):
    """A result's read-only mappings (`types.MappingProxyType`, which pickle refuses) pickled
    as dicts: `_rebuilt` makes them read-only again."""

    def reducer_override(self, obj: object) -> object:
        if type(obj) is MappingProxyType:
            return dict, (dict(obj),)  # type: ignore[arg-type]
        return NotImplemented


def _rebuilt(result: RunResult) -> RunResult:
    """A result read back, made again by its constructors, which freeze its arrays as the run
    returned them (a pickled array comes back writable)."""
    fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(result)}
    for name, value in fields.items():
        if isinstance(value, AxisSignal | ToolSignal):
            fields[name] = type(value)(
                **{f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
            )
    return RunResult(**fields)


@pytest.fixture(scope="session")
def whole_runs(tmp_path_factory: pytest.TempPathFactory) -> WholeRuns:
    """The session's `WholeRuns`: ``whole_runs("r_test.toml")`` is that scenario's run."""
    base = tmp_path_factory.getbasetemp()
    # Under pytest-xdist the workers' base directories share a parent that is this
    # session's alone.
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "whole_runs"
    shared.mkdir(exist_ok=True)
    return WholeRuns(shared)


@pytest.fixture(scope="session")
def r_test_run(whole_runs: WholeRuns) -> RunResult:
    """scenarios/r_test.toml run as it stands, all at once (the default machine, friction
    on): the contour kernel's test on the R-test's tips and the windowed run's comparison
    (tests/test_window.py) read it."""
    return whole_runs("r_test.toml")


# -- the compiled kernels, compiled once for both pytest-xdist workers -----------------------

# On a clean clone numba compiles each kernel at its first call and caches it; both workers
# start with runs that need every kernel, so each compiled them all (measured here: a run of a
# tiny cut scenario 52 s of CPU cold, 12 s warm). Before its first test each worker instead
# compiles one half (tests/warm_kernels.py), the halves at the same time: gw0 the cut's kernels
# (25 s cold, measured alone), a program's path in mode mi with blended corners (the
# dual-quaternion kernels' other signatures, 6 s) and a tiny cut of three stages (the cut's
# other signatures, 15 s), gw1 a tiny machine case's (the path's, planner's, servo's and
# errors'; 24 s) and a tiny one on the realistic cascade servo (its kernels and LuGre's,
# 10 s); each then loads the other's half from numba's cache (before, both compiled the last
# two, 16 s each, at their first tests). scripts/test.sh compiles both halves before pytest
# starts, while mypy runs: then each worker's half only loads the kernels from the cache. Only
# for a session of the whole suite (a few tests under -n 2 compile what they need), and an
# optimisation only: an error here is ignored (the test that meets it reports it).
_WARM_FROM_ITEMS = 1000


# -- the garbage collector ---------------------------------------------------------------------

# The suite's Python-heavy tests (the planner's loops, the reference kernels, the programs'
# parsing) allocate millions of small objects; each full collection walks every object the
# session holds (the modules, their caches, the shared runs). Once collected, what the session
# has built is frozen out of the collector's walks (`gc.freeze`), and the young generation is
# collected every 50 000 allocations rather than 700: measured on a test_programs_property chunk,
# the test_kernels long_finish timing and a test_window scenario, 15-19 s of CPU -> 10.5 s. Only
# when garbage is looked for changes: no result, and no object that nothing refers to outlives
# its last reference (reference counting frees it at once; a cycle waits for the next
# collection, which tests/test_j_window.py's test calls itself).
_GC_THRESHOLDS = (50_000, 20, 20)


@pytest.hookimpl(tryfirst=True)  # before the worker reports its collection to the controller
def pytest_collection_finish(session: pytest.Session) -> None:
    """The kernels warmed (`_warm_kernels`), then the collector tuned (`_GC_THRESHOLDS`)."""
    _warm_kernels(session)
    gc.collect()
    gc.freeze()
    gc.set_threshold(*_GC_THRESHOLDS)


def _warm_kernels(session: pytest.Session) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker not in ("gw0", "gw1") or len(session.items) < _WARM_FROM_ITEMS:
        return
    try:
        if worker == "gw0":
            warm_kernels.cut_half()
        else:
            warm_kernels.machine_half()
    except Exception:  # an optimisation: the test that meets such an error reports it
        pass
