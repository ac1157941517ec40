"""Tests of machine_sim.control.feed (feed timing at the servo period), and one parametrised
class over every result type of machine_sim.control: read-only arrays, identity equality."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from machine_sim.control.axis_path import AxisPieces, build_axis_pieces
from machine_sim.control.feed import TimedPass, TimedWindow, time_pass
from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_references
from machine_sim.control.servo import SimResult, simulate
from machine_sim.errors import ScenarioError
from machine_sim.geometry.surfaces import paper_surface
from machine_sim.machine.model import load_machine

DT_S = 1e-3
FEED_MM_MIN = 600.0


@pytest.fixture(scope="module")
def machine():
    return load_machine()


@pytest.fixture(scope="module")
def pieces(machine) -> AxisPieces:
    # The paper's bicubic patch as it stands (6 x 6 units, mm here), n = 2: a short pass.
    return build_axis_pieces(paper_surface("bicubic"), 2, machine)


@pytest.fixture(scope="module")
def timed(machine, pieces) -> TimedPass:
    return time_pass(
        lambda s: pieces.evaluate_line(0, s), pieces.lines.n, machine, FEED_MM_MIN, DT_S
    )


def test_a_pass_runs_from_rest_to_rest_along_its_path(pieces, timed):
    q_ends = pieces.q_precision[0, [0, -1]]
    np.testing.assert_allclose(timed.q[[0, -1]], q_ends, rtol=0, atol=1e-9)
    np.testing.assert_allclose(timed.qd[[0, -1]], 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(timed.t_s, np.arange(len(timed.t_s)) * DT_S, rtol=0, atol=1e-15)
    assert np.all(np.diff(timed.sigma) > 0)  # the path parameter increases strictly
    # Never faster than the programmed feed, so never shorter than length / feed.
    assert timed.cycle_time_s >= timed.length_mm / (FEED_MM_MIN / 60.0)
    # The feed itself stays at F to the rescaling that makes the trapezoid rule's arc length
    # end exactly at the pass's length (observed 4.9e-6 relative above F).
    assert timed.feed_mm_s.max() <= FEED_MM_MIN / 60.0 * (1 + 5e-5)


def test_a_bad_feed_is_named(machine, pieces):
    with pytest.raises(ScenarioError, match=r"feed_mm_min = 0.0: expected a positive number"):
        time_pass(lambda s: pieces.evaluate_line(0, s), pieces.lines.n, machine, 0.0, DT_S)


# --- every control result type: a value ------------------------------------------------------


@pytest.fixture(scope="module")
def results(machine, pieces, timed) -> dict[type, object]:
    refs = jerk_limited_references(machine, timed.q, timed.qd, timed.qdd, DT_S)
    return {
        AxisPieces: pieces,
        TimedPass: timed,
        TimedWindow: timed.window(1, timed.n_samples - 1),
        AxisReferences: refs,
        SimResult: simulate(machine, refs, DT_S),
    }


def _arrays(value: object) -> dict[str, np.ndarray]:
    fields = dataclasses.fields(value)  # type: ignore[arg-type]
    found = {f.name: getattr(value, f.name) for f in fields}
    return {name: a for name, a in found.items() if isinstance(a, np.ndarray)}


@pytest.mark.parametrize("kind", [AxisPieces, TimedPass, TimedWindow, AxisReferences, SimResult])
class TestControlResultsAreValues:
    def test_every_array_is_read_only(self, results, kind):
        value = results[kind]
        arrays = _arrays(value)
        # A TimedPass holds its plan (σ, the segments' starts); its samples are evaluated.
        assert len(arrays) >= (2 if kind is TimedPass else 3)
        for name, array in arrays.items():
            assert not array.flags.writeable, name
            with pytest.raises(ValueError, match="read-only"):
                array[(0,) * array.ndim] = 1

    def test_a_replaced_copy_is_read_only_too(self, results, kind):
        value = results[kind]
        name, array = next(iter(_arrays(value).items()))
        copy = dataclasses.replace(value, **{name: np.array(array)})  # a writable array in
        assert not getattr(copy, name).flags.writeable
        np.testing.assert_array_equal(getattr(copy, name), array)

    def test_equality_is_identity_and_never_compares_arrays(self, results, kind):
        value = results[kind]
        same = value
        assert value == same
        assert value != dataclasses.replace(value)  # no "truth value of an array" error
