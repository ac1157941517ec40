"""The feed planner (machine_sim.control.feed): a command within every limit on seeded random
parts (flat, tilted, wavy) and every method, never slower than the first release's schedule
where that one is feasible, never faster than its lower bound; and its building blocks, the
phase-plane profile and the limit ratios."""

from __future__ import annotations

import numpy as np
import pytest
import reference_kernels as ref

from machine_sim.control import topp
from machine_sim.control.axis_path import build_axis_pieces
from machine_sim.control.feasibility import FEASIBLE_RTOL, limit_ratios
from machine_sim.control.feed import TimedPass, time_pass
from machine_sim.control.timing import Limits, spline_commands
from machine_sim.control.topp import acceleration_mvc, phase_plane_profile, traversal_time
from machine_sim.geometry.random_parts import random_part
from machine_sim.geometry.toolpath import build_pieces
from machine_sim.machine.model import load_machine

DT_S = 1e-3
FEED_MM_MIN = 2000.0
PARTS = [("flat", 4), ("flat", 11), ("tilted", 5), ("wavy", 6), ("wavy", 12)]
METHODS = [("mi", 2), ("mi", 3), ("ci", 2), ("axis", 2)]


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def _pieces(machine, kind: str, seed: int, method: str, order: int):
    part = random_part(seed, kind)
    if method == "axis":
        return build_axis_pieces(part, 3, machine, direction="u")
    return build_pieces(part, 3, method, order, direction="u")


def _limits(machine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return machine.velocity_max, machine.acceleration_max, machine.jerk_max


def _time(machine, pieces, line: int, **kw) -> TimedPass:
    return time_pass(
        lambda s: pieces.evaluate_line(line, s), pieces.lines.n, machine, FEED_MM_MIN, DT_S, **kw
    )


@pytest.mark.parametrize(("kind", "seed"), PARTS)
@pytest.mark.parametrize(("method", "order"), METHODS)
def test_the_command_is_within_every_limit_on_random_parts(machine, kind, seed, method, order):
    pieces = _pieces(machine, kind, seed, method, order)
    for line in (0, len(pieces.lines.along) - 1):
        tp = _time(machine, pieces, line)
        ratios = limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, _limits(machine))
        assert ratios.worst <= 1.0 + FEASIBLE_RTOL, (line, ratios.worst)
        np.testing.assert_allclose(tp.limit_ratio, ratios.ratio.max(axis=(1, 2)), atol=1e-12)
        assert tp.cycle_time_s >= tp.cycle_time_lower_bound_s
        # Rest to rest, on the path: the ends are the pass's ends.
        np.testing.assert_allclose(tp.qd[[0, -1]], 0.0, rtol=0, atol=1e-9)
        assert np.all(np.diff(tp.sigma) >= 0)


@pytest.mark.parametrize(("kind", "seed"), PARTS)
def test_never_slower_than_the_first_release_where_it_is_feasible(machine, kind, seed):
    pieces = _pieces(machine, kind, seed, "mi", 2)
    for line in range(len(pieces.lines.along)):
        new = _time(machine, pieces, line)
        old = _time(machine, pieces, line, planner="heuristic")
        old_ratio = limit_ratios(old.q, old.qd, old.qdd, DT_S, _limits(machine)).worst
        if old_ratio <= 1.0 + FEASIBLE_RTOL:
            assert new.cycle_time_s <= old.cycle_time_s + DT_S / 2
        # Where the old schedule broke a limit its time is not a time the axes can follow;
        # the planner's own bound still holds.
        assert new.cycle_time_s >= new.cycle_time_lower_bound_s


def test_a_smooth_pass_never_stops_and_a_c0_pass_stops_at_every_joint(machine):
    smooth = build_pieces(random_part(6, "wavy"), 1, "mi", 2, direction="u")
    tp = _time(machine, smooth, 1)
    assert tp.stops == 2  # its two ends
    c0 = build_pieces(random_part(6, "wavy"), 4, "mi", 2, direction="u")
    assert _time(machine, c0, 1).stops == 5  # ends and the three joints


def test_a_slower_limit_gives_a_slower_feasible_command(machine):
    pieces = _pieces(machine, "wavy", 6, "mi", 2)
    fast = _time(machine, pieces, 1)
    slow = _time(machine, pieces, 1, limits_scale=(1.0, 1.0, 0.2))
    assert slow.cycle_time_s > fast.cycle_time_s
    lim = (machine.velocity_max, machine.acceleration_max, 0.2 * machine.jerk_max)
    assert limit_ratios(slow.q, slow.qd, slow.qdd, DT_S, lim).worst <= 1.0 + FEASIBLE_RTOL


# --- the phase plane ----------------------------------------------------------------------


def test_a_straight_line_gets_the_bang_bang_optimum():
    """One axis moving L along a line, from rest to rest under V and A: the optimum is the
    trapezoid (or triangle) of time L/V + V/A (or 2√(L/A))."""
    length, v_max, a_max = 100.0, 50.0, 500.0
    s = np.linspace(0.0, length, 20001)
    q1 = np.zeros((len(s), 5))
    q1[:, 0] = 1.0
    q2 = np.zeros_like(q1)
    a_lim = np.broadcast_to(np.array([a_max, 1, 1, 1, 1.0]), q1.shape)
    x = phase_plane_profile(s, q1, q2, a_lim, np.full(len(s), v_max**2))
    t = traversal_time(s, x)[-1]
    assert t == pytest.approx(length / v_max + v_max / a_max, rel=1e-4)
    short = np.linspace(0.0, 1.0, 20001)
    x = phase_plane_profile(short, q1, q2, a_lim, np.full(len(short), v_max**2))
    assert traversal_time(short, x)[-1] == pytest.approx(2 * np.sqrt(1.0 / a_max), rel=1e-3)


def test_the_mvc_is_where_the_acceleration_intervals_stop_meeting():
    """A circle of radius R at speed v needs v²/R of centripetal acceleration: the MVC of a
    circle traversed in arc length is x = A R (per axis, the largest of the two)."""
    radius, a_max = 20.0, 1000.0
    theta = np.linspace(0.0, np.pi / 2, 101)
    q1 = np.zeros((len(theta), 5))
    q2 = np.zeros_like(q1)
    q1[:, 0], q1[:, 1] = -np.sin(theta), np.cos(theta)  # d/ds of R(cos, sin), s = Rθ
    q2[:, 0], q2[:, 1] = -np.cos(theta) / radius, -np.sin(theta) / radius
    a_lim = np.broadcast_to(np.array([a_max, a_max, 1, 1, 1.0]), q1.shape)
    mvc = acceleration_mvc(q1, q2, a_lim, np.full(len(theta), np.inf))
    # On the diagonal both axes share the centripetal load: x |cos 45°| / R = A.
    assert mvc[50] == pytest.approx(a_max * radius / np.cos(np.pi / 4), rel=1e-9)
    assert np.all(mvc >= a_max * radius * (1 - 1e-9))


def test_an_axis_reversing_beside_a_stop_does_not_stall_the_profile():
    """C reverses (q'_C = 0) between two fine nodes just before a stop while q''_C x exceeds
    its limit: at the MVC only a large deceleration keeps C within it, and one forward step at
    that deceleration would take ṡ² below zero. The plain forward-backward then brings two
    nodes to rest (an infinite time: seen in a program with jittering rotary words); the
    profile keeps every interior node moving, within the MVC, as the plain loops do."""
    m = 33
    s = np.linspace(0.0, 1.0, m)
    q1, q2 = np.zeros((m, 5)), np.zeros((m, 5))
    q2[:, 4] = 0.05
    q1[:, 4] = 0.05 * (s - 0.934)  # C's rate through zero between nodes 29 and 30
    q1[:, 1], q2[:, 1] = 0.2, 0.4  # Y sweeps on
    a_lim = np.tile([870.0, 870.0, 870.0, 6.0, 6.0], (m, 1))
    cap = np.full(m, 170.0)
    mvc = acceleration_mvc(q1, q2, a_lim, cap)
    plain = mvc.copy()
    plain[0] = plain[-1] = 0.0
    topp._forward_backward(s, q1, q2, a_lim, plain)  # without the step rule: teeth
    assert np.isinf(traversal_time(s, plain)[-1])
    x = phase_plane_profile(s, q1, q2, a_lim, cap)
    assert np.all(x[1:-1] > 0.0) and np.all(x <= mvc * (1 + 1e-12))
    assert np.isfinite(traversal_time(s, x)[-1])
    np.testing.assert_allclose(x, ref.phase_plane_profile(s, q1, q2, a_lim, cap), rtol=1e-12)


def test_limit_ratios_of_a_known_cubic():
    """q = j t³ / 6 on axis X: velocity, acceleration and jerk ratios at the last sample."""
    j, n = 1000.0, 200
    t = np.arange(n) * DT_S
    q = np.zeros((n, 5))
    q[:, 0] = j * t**3 / 6
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    qd[:, 0], qdd[:, 0] = j * t**2 / 2, j * t
    lim = (np.full(5, 1.0), np.full(5, 1.0), np.full(5, 2 * j))
    r = limit_ratios(q, qd, qdd, DT_S, lim)
    assert r.ratio[-1, 0, 0] == pytest.approx(j * t[-1] ** 2 / 2, rel=1e-12)
    assert r.ratio[-1, 0, 2] == pytest.approx(0.5, rel=1e-9)  # a cubic's third difference
    axis, kind = r.binding()
    assert axis[-1] == 0 and kind[-1] == 1  # the acceleration ratio is the largest there


def test_spline_commands_are_consistent_with_constant_jerk_per_cycle():
    rng = np.random.default_rng(3)
    q = np.cumsum(np.cumsum(rng.normal(size=(50, 5)), axis=0), axis=0) * 1e-3
    qd, qdd = spline_commands(q, DT_S)
    jerk = np.diff(qdd, axis=0) / DT_S
    # Integrating each cycle's constant jerk from (q, qd, qdd) lands on the next sample.
    q_next = q[:-1] + qd[:-1] * DT_S + qdd[:-1] * DT_S**2 / 2 + jerk * DT_S**3 / 6
    np.testing.assert_allclose(q_next, q[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12)


def test_limits_scale_the_machine_file():
    machine = load_machine()
    lim = Limits.of(machine, (0.5, 2.0, 3.0))
    np.testing.assert_allclose(lim.v, 0.5 * machine.velocity_max, rtol=0, atol=0)
    np.testing.assert_allclose(lim.j, 3.0 * machine.jerk_max, rtol=0, atol=0)


def test_the_lowering_factors_equal_the_dense_table() -> None:
    """`_Planner._factors` finds each over-limit sample's nodes as a run of the sorted nodes;
    on seeded segments (samples on nodes exactly at the reach included) it gives the factors
    of the (nodes × samples) table it replaced, bit for bit."""
    from types import SimpleNamespace

    from machine_sim.control import feed

    rng = np.random.default_rng(285)
    for trial in range(60):
        m = int(rng.integers(3, 2000))
        s = np.linspace(0.0, rng.uniform(0.01, 50.0), m)
        seg = SimpleNamespace(
            s=s, x=rng.uniform(0.0, 100.0, m), width_max=int(rng.integers(1, 200))
        )
        plan = SimpleNamespace(dt_s=1e-3, smooth_by_feed=False)  # in σ, not a program's
        reach = float(np.sqrt(seg.x.max())) * seg.width_max * plan.dt_s + float(s[1] - s[0])
        n_bad = int(rng.integers(1, 300))
        s_bad = np.sort(rng.uniform(0.0, s[-1], n_bad))
        if trial % 2:  # on a node, or exactly the reach away from one
            s_bad = s[rng.integers(0, m, n_bad)] + rng.integers(-1, 2, n_bad) * (
                reach - (s[1] - s[0])
            )
        r = rng.uniform(0.5, 3.0, (n_bad, 3))
        want_x = np.minimum((feed._TARGET / r[:, 0]) ** 2, feed._TARGET / r[:, 1])
        want_x = np.minimum(np.minimum(want_x, (feed._TARGET / r[:, 2]) ** (2.0 / 3.0)), 1.0)
        want_e = np.minimum(1.0, np.minimum(feed._TARGET / r[:, 1], feed._TARGET / r[:, 2]))
        near = np.abs(s[:, None] - s_bad[None, :]) <= reach
        fx, fe = feed._Planner._factors(plan, seg, s_bad, r)  # type: ignore[arg-type]
        np.testing.assert_array_equal(fx, np.where(near, want_x[None, :], 1.0).min(axis=1))
        np.testing.assert_array_equal(fe, np.where(near, want_e[None, :], 1.0).min(axis=1))
