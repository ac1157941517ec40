"""The planner in compact form (issue 25, P): a pass's plan is σ at its servo samples; its
command is verified and evaluated chunk by chunk (`machine_sim.control.pass_command`), and
`TimedPass.window` gives any window of it.

Contract: cut into chunks, the plan's per-sample fields equal those of the pass evaluated whole
(today's planner: a pass of at most one chunk is evaluated whole) within 1e-12 in their units,
and its cycle time, rounds and stops are equal; any window equals the whole-pass arrays there
bit for bit.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import machine_sim.run as run_module
from machine_sim import run_timing
from machine_sim.control import feed, pass_geometry
from machine_sim.control.feasibility import limit_ratios
from machine_sim.control.pass_command import PLAN_CHUNK_SAMPLES, TimedWindow, Violations
from machine_sim.control.timing import SPLINE_MARGIN_SAMPLES, spline_commands
from machine_sim.machine.model import load_machine
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("t_s", "sigma", "tip_mm", "tool_axis", "q", "qd", "qdd", "feed_mm_s", "limit_ratio")
INTEGER_FIELDS = ("binding_axis", "binding_kind")
SCALARS = ("length_mm", "cycle_time_s", "cycle_time_unscheduled_s", "stops", "rounds")
ATOL = 1e-12  # mm, rad, per s, per s², s: rounding of the spline's solve

# A representative set: surface passes whose axis values come from the path (axis) and from
# inverse kinematics (mi, ci; the cone frustum's circle; a pass 2° past the pole), unscheduled
# passes, the ballbar, the R-test (rotary axes alone about a held tip) and programs in mode tcp
# (with rapids) and axis; and below, the 1-minute production-shaped program on the default
# grid.
SCENARIOS = (
    "axis_baseline.toml",
    "machine_bicubic_mi.toml",
    "machine_biquadratic_ci.toml",
    "cone_frustum.toml",
    "pole_pass.toml",
    "fast_pass.toml",
    "ballbar_xy.toml",
    "r_test.toml",
    "programs/five_axis_demo_tcp.toml",
    "programs/five_axis_demo_axis.toml",
)


def _timed(name: str, chunk_samples: int | None, monkeypatch) -> list[feed.TimedPass]:
    """The scenario's passes timed as a run times them, with chunks of ``chunk_samples``."""
    scenario = load_scenario(ROOT / "scenarios" / name)
    ms = scenario.machine
    machine = load_machine(
        run_module.model_path(ms.model, scenario.path), tool_length_mm=ms.tool_length_mm
    )
    if ms.pole_tolerance_deg is not None:
        machine = machine.with_pole_half_angle(np.radians(ms.pole_tolerance_deg))
    path, _, _ = run_module.build_path(scenario, machine)
    if isinstance(path, run_module.ProgramPath):
        machine = path.poses.machine
    if chunk_samples is not None:
        timer = functools.partial(feed.time_pass, chunk_samples=chunk_samples)
        monkeypatch.setattr(run_timing, "time_pass", timer)
    return run_module.time_passes(scenario, path, machine, 1.0 / ms.servo_rate_hz)


def _assert_same_plan(whole: feed.TimedPass, cut: feed.TimedPass, atol: float) -> None:
    for name in SCALARS:
        assert getattr(cut, name) == getattr(whole, name), name
    np.testing.assert_array_equal(cut.segment_starts, whole.segment_starts)
    for name in FIELDS:
        np.testing.assert_allclose(getattr(cut, name), getattr(whole, name), rtol=0, atol=atol)
    for name in INTEGER_FIELDS:
        # The binding axis and kind are an argmax: equal wherever the ratios are (a rounding
        # apart, two axes' ratios could swap places).
        same = getattr(cut, name) == getattr(whole, name)
        rounded = cut.limit_ratio != whole.limit_ratio
        assert np.all(same | rounded), name


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_chunked_plan_equals_the_whole_one_on_a_scenario(name, monkeypatch):
    whole = _timed(name, 10**9, monkeypatch)  # every pass one chunk: evaluated whole
    # Cut every 997 samples (at any phase of the plan), or in three for a short pass.
    chunk = min(997, max(tp.n_samples for tp in whole) // 3)
    cut = _timed(name, chunk, monkeypatch)
    assert len(cut) == len(whole)
    for w, c in zip(whole, cut, strict=True):
        assert w.command.chunk in (0, 10**9)
        _assert_same_plan(w, c, ATOL)


def test_an_ik_pass_is_cut_unless_it_comes_near_the_pole(monkeypatch):
    # Inverse kinematics per chunk is led from the pass's start by a few fine samples: the
    # pass 2° past the pole keeps clear of the pole cone and is cut; a pass of the bicubic
    # through A near 0 is not.
    (pole,) = _timed("pole_pass.toml", 97, monkeypatch)
    assert pole.command.ik_lead is not None and pole.command.chunk == 97
    near = [tp.command.chunk for tp in _timed("machine_bicubic_mi.toml", 97, monkeypatch)]
    assert 0 in near and 97 in near


def test_tiny_chunks_still_equal_the_whole_pass(monkeypatch):
    # Chunks shorter than the spline's margin (each evaluated with 48 samples either side),
    # of a pass solved by inverse kinematics chunk by chunk.
    (whole,) = _timed("pole_pass.toml", None, monkeypatch)
    (cut,) = _timed("pole_pass.toml", 31, monkeypatch)
    _assert_same_plan(whole, cut, ATOL)


@pytest.fixture(scope="module")
def long_pass():
    """The 1-minute program's pass (75 044 samples: two chunks of the default grid)."""
    mp = pytest.MonkeyPatch()
    try:
        (tp,) = _timed("programs/long_finish.toml", None, mp)
    finally:
        mp.undo()
    assert tp.n_samples > PLAN_CHUNK_SAMPLES
    return tp


def test_the_long_programs_plan_on_the_default_grid_equals_the_whole_one(long_pass, monkeypatch):
    (whole,) = _timed("programs/long_finish.toml", 10**9, monkeypatch)
    _assert_same_plan(whole, long_pass, ATOL)


@pytest.mark.parametrize(
    ("i0", "i1"),
    # -1: the pass's last sample (its length depends on the planner), the end exclusive.
    [(0, 1), (0, 500), (65_000, 66_000), (65_535, 65_537), (65_536, -1), (-2, -1)],
)
def test_a_window_is_the_whole_pass_there_bit_for_bit(long_pass, i0, i1):
    n = long_pass.n_samples
    i0, i1 = (i if i >= 0 else n + 1 + i for i in (i0, i1))
    window = long_pass.window(i0, i1)
    assert isinstance(window, TimedWindow)
    assert (window.start, len(window)) == (i0, i1 - i0)
    for name in (*FIELDS, *INTEGER_FIELDS):
        np.testing.assert_array_equal(getattr(window, name), getattr(long_pass, name)[i0:i1])


def test_windows_in_order_hold_one_chunk_and_its_ends_are_cheap(long_pass):
    np.testing.assert_array_equal(long_pass.q_start, long_pass.q[0])
    np.testing.assert_array_equal(long_pass.q_end, long_pass.q[-1])
    np.testing.assert_array_equal(long_pass.stop_samples[-1], long_pass.n_samples - 1)
    assert len(long_pass.__dict__["_last_chunk"]) == 1


@pytest.mark.parametrize(("i0", "i1"), [(-1, 3), (5, 5), (0, None)])
def test_a_window_outside_the_pass_is_refused(long_pass, i0, i1):
    n = long_pass.n_samples
    i1 = n + 1 if i1 is None else i1  # None: one past the pass's end
    with pytest.raises(ValueError, match=rf"window \[.*\) of a pass of {n} samples"):
        long_pass.window(i0, i1)


# --- the pieces: the spline in stretches, the ratios with context ----------------------------


def _random_command(seed: int, n: int) -> np.ndarray:
    """A seeded random axis path ``(n, 5)`` of bounded jerk, at rest at both ends (mm, rad)."""
    rng = np.random.default_rng(seed)
    jerk = rng.normal(0.0, 50.0, (n, 5)) * np.hanning(n)[:, None]
    return np.cumsum(np.cumsum(np.cumsum(jerk, 0) * 1e-3, 0) * 1e-3, 0) * 1e-3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_stretch_of_the_spline_with_its_margin_is_the_whole_spline(seed):
    dt_s = 1e-3
    q = _random_command(seed, 5_000) * 1e3  # up to ~100 mm: the round-off of a real path
    qd, qdd = spline_commands(q, dt_s)
    for a, b in [(1_000, 2_000), (2_345, 2_346), (4_000, 4_952)]:
        e0, e1 = a - SPLINE_MARGIN_SAMPLES, b + SPLINE_MARGIN_SAMPLES
        sd, sdd = spline_commands(
            q[e0:e1], dt_s, first_index=e0, start_at_rest=False, end_at_rest=False
        )
        np.testing.assert_allclose(sd[a - e0 : b - e0], qd[a:b], rtol=0, atol=1e-12)
        np.testing.assert_allclose(sdd[a - e0 : b - e0], qdd[a:b], rtol=0, atol=1e-12)
        # A margin of 8 samples is not enough: the stretch's ends still show (0.268^8 ≈ 3e-5
        # of their mismatch), which is what the margin is for.
        e0, e1 = a - 8, b + 8
        _, sdd8 = spline_commands(
            q[e0:e1], dt_s, first_index=e0, start_at_rest=False, end_at_rest=False
        )
        assert np.abs(sdd8[8:-8] - qdd[a:b]).max() > 1e-9


def test_ratios_with_context_are_the_whole_paths_ratios_there():
    q = _random_command(3, 400)
    qd, qdd = spline_commands(q, 1e-3)
    limits = (np.full(5, 0.2), np.full(5, 5.0), np.full(5, 50.0))
    whole = limit_ratios(q, qd, qdd, 1e-3, limits).ratio
    for first in (3, 4, 100):
        part = limit_ratios(q, qd, qdd, 1e-3, limits, first=first).ratio
        np.testing.assert_array_equal(part, whole[first:])
    with pytest.raises(ValueError, match="first = 2: expected 0 or at least 3"):
        limit_ratios(q, qd, qdd, 1e-3, limits, first=2)


# --- the fine geometry, a group of pieces at a time ---------------------------------------------


def _geometries(name: str, fine_chunk: int | None, monkeypatch) -> list:
    """The fine geometry of each of the scenario's passes, its path and derivatives evaluated
    ``fine_chunk`` nodes at a time (None: the default)."""
    found = []
    sample = feed.sample_pass

    def recording(*args, **kwargs):
        found.append(sample(*args, **kwargs))
        return found[-1]

    monkeypatch.setattr(feed, "sample_pass", recording)
    if fine_chunk is not None:
        monkeypatch.setattr(pass_geometry, "_FINE_CHUNK_NODES", fine_chunk)
    _timed(name, None, monkeypatch)
    monkeypatch.undo()
    return found


GEOMETRY_FIELDS = ("sigma", "q", "s_mm", "q1", "q2", "tip_rate_mm", "jerk_cap", "stop_nodes")


@pytest.mark.parametrize(
    "name",
    [
        "machine_bicubic_spline.toml",  # C² across every joint: one run of smooth joints
        "machine_bicubic_blend.toml",  # blended corners: runs and stops
        "programs/five_axis_demo_tcp.toml",  # a program: blends, rapids, stops
        "programs/five_axis_demo_vector.toml",  # a program solved by inverse kinematics
    ],
)
def test_the_fine_geometry_in_groups_of_pieces_is_the_whole_ones(name, monkeypatch):
    whole = _geometries(name, 10**9, monkeypatch)
    grouped = _geometries(name, 100, monkeypatch)  # a group of 1-3 pieces (32+ nodes each)
    assert len(grouped) == len(whole) > 0
    for w, g in zip(whole, grouped, strict=True):
        for field in GEOMETRY_FIELDS:
            np.testing.assert_array_equal(getattr(g, field), getattr(w, field), err_msg=field)
        assert g.pole_clearance_rad == w.pole_clearance_rad


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("ends", [(True, True), (False, False), (True, False), (False, True)])
def test_the_commands_read_off_the_splines_pieces_are_its_values_at_the_knots(seed, ends):
    dt_s = 1e-3
    q = _random_command(seed, 700) * 1e3
    start, end = ends
    qd, qdd = spline_commands(q, dt_s, first_index=123, start_at_rest=start, end_at_rest=end)
    t = np.arange(123, 123 + len(q)) * dt_s
    rest = np.zeros(5)
    bc = ((1, rest) if start else "not-a-knot", (1, rest) if end else "not-a-knot")
    spline = CubicSpline(t, q, axis=0, bc_type=bc)
    np.testing.assert_array_equal(qd, spline(t, 1))
    np.testing.assert_array_equal(qdd, spline(t, 2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_worst_violation_kept_is_the_whole_passs_argmax(seed):
    # The verification keeps only the rows of samples over a limit, chunk by chunk; the error
    # then names the sample, axis and kind that argmax over the whole pass's ratios names,
    # the first of equal ratios included.
    rng = np.random.default_rng(seed)
    ratio = rng.uniform(0.0, 1.0, (3_000, 5, 3))
    over = rng.choice(3_000, 40, replace=False)
    ratio[over] += rng.uniform(0.0, 2.0, (40, 5, 3))
    ratio[np.sort(over)[[7, 21]], 3, 2] = 9.0  # a tie: the earlier sample is the worst
    chunks = [Violations.none()]
    for a in range(0, 3_000, 997):
        part = ratio[a : a + 997]
        bad = np.flatnonzero(part.max(axis=(1, 2)) > 1.0 + 1e-6)
        chunks.append(Violations(bad + a, part[bad]))
    kept = Violations.cat(chunks)
    i, k, d = np.unravel_index(ratio.argmax(), ratio.shape)
    assert kept.worst() == (int(i), int(k), int(d), float(ratio[i, k, d]))
    assert kept.worst()[0] == int(np.sort(over)[7])
