"""Tests of the jerk limiter in windows (machine_sim.control.jerk_limit, ``carry`` / ``n_out``):
the windows' references joined equal one call over all the commands, bit for bit, every field;
errors name the run's cycle; a search reading past the look-ahead is reported, not guessed."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest
import ruckig
from test_jerk_limit import CENTRE, DT_S, _FailingRuckig, random_corners, random_smooth

from machine_sim.control import jerk_limit as motion
from machine_sim.control.jerk_limit import (
    JERK_LOOKAHEAD_CYCLES,
    AxisReferences,
    JerkCarry,
    JerkLookaheadShort,
    jerk_limited_references,
    jerk_limited_window,
)
from machine_sim.errors import CycleError, MachineSimError
from machine_sim.machine.model import load_machine

FIELDS = ("t_s", "q", "qd", "qdd", "jerk", "target_clamped")
# Jerk limits at 20 % (as in test_jerk_limit): the random commands below leave them often.
TIGHT = np.array([[1.0], [1.0], [0.2]])
SPAN = np.array([60.0, 60.0, 60.0, 0.6, 2.0])  # mm, mm, mm, rad, rad about CENTRE


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def windows(machine, commands, bounds, *, lookahead=None, scale=TIGHT, offset=0, fetched=None):
    """The references of windows ``[bounds[k], bounds[k+1])`` of one block, each continuing the
    carry of the one before; ``lookahead`` commands past each window (None: to the block end).
    ``fetched``, a list: gets the ``(a, b)`` of each fetch of commands."""
    q, qd, qdd = commands
    n = len(q)
    parts, carry = [], None

    def fetch(a, b):
        if fetched is not None:
            fetched.append((a, b))
        return q[a:b], qd[a:b], qdd[a:b]

    for i0, i1 in itertools.pairwise(bounds):
        refs = jerk_limited_window(
            machine,
            fetch,
            i0,
            i1,
            n,
            DT_S,
            carry=carry,
            limits_scale=scale,
            lookahead=n if lookahead is None else lookahead,
            cycle_offset=offset,
        )
        assert len(refs) == i1 - i0 and refs.carry is not None
        assert refs.carry.cycle == offset + i1
        parts.append(refs)
        carry = refs.carry
    return parts


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shape, dtype and bytes: bit for bit (0.0 and -0.0 differ, NaN is its own bits)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def assert_carries_equal(a: JerkCarry, b: JerkCarry) -> None:
    assert a.cycle == b.cycle
    for name in ("state_si", "target_si", "on_path", "rendezvous"):
        assert same_bits(getattr(a, name), getattr(b, name)), name


def assert_joined_equal(parts: list[AxisReferences], whole: AxisReferences) -> None:
    """Every field of the windows joined equals the one call's, bit for bit; the last carry too."""
    for name in FIELDS:
        joined = np.concatenate([getattr(p, name) for p in parts])
        if not same_bits(joined, getattr(whole, name)):
            diff = np.flatnonzero(
                np.any(joined != getattr(whole, name), axis=-1)
                if joined.ndim > 1
                else joined != getattr(whole, name)
            )
            raise AssertionError(f"{name}: the windows differ from one call at samples {diff[:5]}")
    assert all(p.dt_s == whole.dt_s for p in parts)
    assert whole.carry is not None and parts[-1].carry is not None
    assert_carries_equal(parts[-1].carry, whole.carry)


def off_command(refs: AxisReferences, q_cmd: np.ndarray) -> np.ndarray:
    """The samples at which some axis's reference has left its command (ruckig active)."""
    return np.flatnonzero(np.any(np.abs(refs.q - q_cmd) > 1e-9, axis=1))


def split_points(n: int, off: np.ndarray, rng: np.random.Generator) -> list[int]:
    """Window bounds: the first off-command sample, the one after it, the middle and last ones
    off the command, two random ones; 0 and n."""
    inner = {int(off[0]), int(off[0]) + 1, int(off[len(off) // 2]), int(off[-1])}
    inner |= {int(x) for x in rng.integers(1, n - 1, 2)}
    return [0, *sorted(x for x in inner if 0 < x < n), n]


# --- the contract: windows joined == one call, bit for bit --------------------------------------


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("kind", ["smooth", "corners"])
def test_windows_join_to_one_call_on_random_commands(machine, seed, kind):
    rng = np.random.default_rng(seed)
    n = 1500
    make = random_smooth if kind == "smooth" else random_corners
    commands = make(rng, n, SPAN if kind == "smooth" else SPAN * 0.5)
    whole = jerk_limited_references(machine, *commands, DT_S, limits_scale=TIGHT)
    off = off_command(whole, commands[0])
    assert len(off) > 50  # ruckig is active for a good part of the run
    bounds = split_points(n, off, rng)
    parts = windows(machine, commands, bounds)
    assert_joined_equal(parts, whole)
    # Some window ends while an axis is off its command, mid-rendezvous: the carry holds it.
    assert any(not p.carry.on_path.all() for p in parts[:-1])
    # A window's first jerk is the cycle's real one (the carried acceleration differenced).
    for p, i0 in zip(parts[1:], bounds[1:-1], strict=True):
        assert p.jerk[0].tolist() == whole.jerk[i0].tolist()
    assert any(np.any(p.jerk[0] != 0.0) for p in parts[1:])


@pytest.mark.parametrize("lookahead", [0, 5, 64])
def test_a_short_lookahead_is_topped_up_to_the_same_result(machine, lookahead):
    """With a look-ahead shorter than the search reads, the window asks for more
    (`JerkLookaheadShort`) and `jerk_limited_window` passes it: the result is unchanged."""
    rng = np.random.default_rng(7)
    n = 1200
    commands = random_corners(rng, n, SPAN * 0.5)
    whole = jerk_limited_references(machine, *commands, DT_S, limits_scale=TIGHT)
    bounds = [0, *range(100, n, 150), n]
    fetched: list[tuple[int, int]] = []
    parts = windows(machine, commands, bounds, lookahead=lookahead, fetched=fetched)
    assert_joined_equal(parts, whole)
    # Some windows were followed again with more look-ahead (observed: 7 to 12 more fetches).
    assert len(fetched) > len(bounds) - 1


def test_the_short_lookahead_is_reported_with_what_it_needs(machine):
    rng = np.random.default_rng(7)
    n = 1200
    q, qd, qdd = random_corners(rng, n, SPAN * 0.5)
    whole = jerk_limited_references(machine, q, qd, qdd, DT_S, limits_scale=TIGHT)
    i1 = int(off_command(whole, q)[0]) + 1  # ends one sample into a rendezvous
    with pytest.raises(
        JerkLookaheadShort, match=r"reads \d+ command samples past the window, 2 given"
    ) as info:
        jerk_limited_references(
            machine, q[: i1 + 2], qd[: i1 + 2], qdd[: i1 + 2], DT_S,
            limits_scale=TIGHT, n_out=i1,
        )  # fmt: skip
    short = info.value
    assert short.given == 2 and short.needed > 2 and short.cycle < i1
    assert not isinstance(short, MachineSimError)  # the pipeline's signal, not a user error
    # Given what it asked for, the call may ask again (the search doubles); given the rest of
    # the block it cannot, and equals the one call.
    end = min(n, i1 + short.needed)
    try:
        first = jerk_limited_references(
            machine, q[:end], qd[:end], qdd[:end], DT_S, limits_scale=TIGHT, n_out=i1,
            block_end=end == n,
        )  # fmt: skip
    except JerkLookaheadShort as again:
        assert again.needed > short.needed
        first = jerk_limited_references(
            machine, q, qd, qdd, DT_S, limits_scale=TIGHT, n_out=i1, block_end=True
        )
    assert same_bits(first.q, whole.q[:i1]) and same_bits(first.qdd, whole.qdd[:i1])


def test_windows_of_one_sample_through_a_rendezvous(machine):
    rng = np.random.default_rng(3)
    n = 600
    commands = random_corners(rng, n, SPAN * 0.5)
    whole = jerk_limited_references(machine, *commands, DT_S, limits_scale=TIGHT)
    off = off_command(whole, commands[0])
    start = int(off[off > 100][0]) - 2  # two samples before a corner's rendezvous
    bounds = [0, *range(start, start + 40), n]  # 40 windows of one sample, mostly off the path
    parts = windows(machine, commands, bounds, lookahead=JERK_LOOKAHEAD_CYCLES)
    assert_joined_equal(parts, whole)
    assert sum(len(p) == 1 and not p.carry.on_path.all() for p in parts) > 30


def test_no_reachable_rendezvous_reads_to_the_block_end(machine):
    """X commanded at 1.5 x its velocity limit throughout: no later command can be reached, so
    each cycle aims at the block's last command. Windows get it by topping up their
    look-ahead to the block's end, and equal the one call."""
    n = 400
    q, qd, qdd = (np.tile(CENTRE, (n, 1)), np.zeros((n, 5)), np.zeros((n, 5)))
    qd[:, 0] = 1.5 * machine.velocity_max[0]
    q[:, 0] = -100.0 + qd[:, 0] * np.arange(n) * DT_S
    whole = jerk_limited_references(machine, q, qd, qdd, DT_S)
    assert q[-1, 0] - whole.q[-1, 0] > 50.0  # far off the command, as in test_jerk_limit
    parts = windows(machine, (q, qd, qdd), [0, 1, 150, 151, 299, n], lookahead=8, scale=None)
    assert_joined_equal(parts, whole)


def test_the_cycle_offset_moves_times_and_the_carry(machine):
    rng = np.random.default_rng(11)
    commands = random_corners(rng, 900, SPAN * 0.5)
    whole = jerk_limited_references(machine, *commands, DT_S, limits_scale=TIGHT, cycle_offset=5000)
    np.testing.assert_allclose(whole.t_s, (5000 + np.arange(900)) * DT_S, rtol=0, atol=1e-12)
    assert whole.carry.cycle == 5900
    assert_joined_equal(windows(machine, commands, [0, 333, 334, 900], offset=5000), whole)


# --- a real scenario's commands ------------------------------------------------------------------


@pytest.fixture(scope="module")
def fast_pass_commands():
    """The block of scenarios/fast_pass.toml as `machine_sim.run` builds it: its six passes
    timed by the planner (12 m/min, feed scheduling off: the limits bite) joined by the
    retract-and-approach link moves; the scenario's machine and limit scales."""
    from machine_sim.control.links import link_move
    from machine_sim.run import build_path, model_path, time_passes
    from machine_sim.scenario import load_scenario

    path = Path(__file__).parent.parent / "scenarios" / "fast_pass.toml"
    scenario = load_scenario(path)
    ms = scenario.machine
    machine = load_machine(model_path(ms.model, scenario.path), tool_length_mm=ms.tool_length_mm)
    dt_s = 1.0 / ms.servo_rate_hz
    assert dt_s == DT_S
    pass_path, _, _ = build_path(scenario, machine)
    timed = time_passes(scenario, pass_path, machine, dt_s, lower_bound=False)
    pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for i, tp in enumerate(timed):
        if i > 0:
            pieces.append(link_move(machine, timed[i - 1].q[-1], tp.q[0], ms.retract_mm, dt_s))
        pieces.append((tp.q, tp.qd, tp.qdd))
    commands = tuple(np.concatenate([p[k] for p in pieces]) for k in range(3))
    lim = ms.limits
    scale = np.array([lim.velocity_scale, lim.acceleration_scale, lim.jerk_scale])[:, None]
    return machine, commands, scale


def test_windows_join_to_one_call_on_a_real_scenario(fast_pass_commands):
    machine, commands, scale = fast_pass_commands
    n = len(commands[0])
    assert n > 5000
    whole = jerk_limited_references(machine, *commands, DT_S, limits_scale=scale)
    off = off_command(whole, commands[0])
    assert len(off) > 1000  # observed 3134 of 6456 samples: the commands are not feasible
    rng = np.random.default_rng(25)
    bounds = split_points(n, off, rng)
    bounds = sorted({*bounds, *range(0, n, 1024)})  # and 1024-sample windows
    parts = windows(machine, commands, bounds, lookahead=JERK_LOOKAHEAD_CYCLES, scale=scale)
    assert_joined_equal(parts, whole)
    assert sum(not p.carry.on_path.all() for p in parts[:-1]) >= 3


# --- errors name the run's cycle ----------------------------------------------------------------


def test_a_nan_command_in_a_later_window_names_the_run_cycle(machine):
    rng = np.random.default_rng(5)
    q, qd, qdd = random_corners(rng, 1500, SPAN * 0.5)
    qd = qd.copy()
    qd[1037, 3] = np.nan
    with pytest.raises(CycleError) as whole:
        jerk_limited_references(machine, q, qd, qdd, DT_S, limits_scale=TIGHT)
    assert whole.value.cycle == 1037
    with pytest.raises(CycleError) as info:
        windows(machine, (q, qd, qdd), [0, 1000, 1500], lookahead=JERK_LOOKAHEAD_CYCLES)
    error = info.value
    assert (error.stage, error.cycle, error.axis, error.kept) == ("jerk limiter", 1037, "A", 37)
    assert re.search(
        r"cycle 1037 \(t = 1\.037000 s\), axis A: the command is not finite", str(error)
    )
    # The window before (NaN in its look-ahead: the block ends there for the search) and the
    # partial window equal the one call's partial references.
    first = windows(machine, (q, qd, qdd), [0, 1000], lookahead=JERK_LOOKAHEAD_CYCLES)[0]
    partial = error.partial
    assert partial.carry is None and len(partial) == 37
    assert_joined_equal_partial([first, partial], whole.value.partial)


def assert_joined_equal_partial(parts: list[AxisReferences], whole: AxisReferences) -> None:
    for name in FIELDS:
        joined = np.concatenate([getattr(p, name) for p in parts])
        assert same_bits(joined, getattr(whole, name)), name


def test_a_ruckig_failure_in_a_window_names_the_run_cycle(machine, monkeypatch):
    # X jumps every cycle, so it asks ruckig every cycle; its ruckig breaks on the first call of
    # the second window (cycle 30): the current state named is the carried one.
    q, qd, qdd = random_smooth(np.random.default_rng(2), 60, SPAN * 0.1)
    q = q.copy()
    q[:, 0] += 0.2 * np.sin(np.arange(len(q)))
    first = windows(machine, (q, qd, qdd), [0, 30], scale=None)[0]
    monkeypatch.setattr(ruckig, "Ruckig", _FailingRuckig)
    monkeypatch.setattr(_FailingRuckig, "fail_at", 1)
    monkeypatch.setattr(_FailingRuckig, "failure", "return")
    with pytest.raises(CycleError) as info:
        jerk_limited_references(
            machine, q[30:], qd[30:], qdd[30:], DT_S, carry=first.carry, n_out=20,
            block_end=True, cycle_offset=30,
        )  # fmt: skip
    error = info.value
    assert (error.cycle, error.axis, error.kept, len(error.partial)) == (30, "X", 0, 0)
    assert f"current q = {first.q[-1, 0]:.9g} mm" in str(error)
    assert str(error).startswith("jerk limiter: cycle 30 (t = 0.030000 s), axis X: ruckig returned")


def test_references_leaving_travel_in_a_window_name_the_run_cycle(machine):
    # As in test_jerk_limit: X brakes from 400 mm/s 1 mm short of its limit and overshoots it.
    n = 900
    q, qd, qdd = np.tile(CENTRE, (n, 1)), np.zeros((n, 5)), np.zeros((n, 5))
    stop = 600
    qd[:stop, 0] = 400.0
    q[:, 0] = 249.0 - 400.0 * (stop - np.minimum(np.arange(n), stop)) * DT_S
    scale = [[1], [1], [0.05]]
    with pytest.raises(CycleError) as whole:
        jerk_limited_references(machine, q, qd, qdd, DT_S, limits_scale=scale)
    with pytest.raises(CycleError, match=r"leaves the travel limit") as info:
        windows(machine, (q, qd, qdd), [0, 500, n], scale=scale)
    assert 500 < whole.value.cycle < n
    assert (info.value.cycle, info.value.t_s) == (whole.value.cycle, whole.value.t_s)
    assert len(info.value.partial) == n - 500 and info.value.kept == n - 500


# --- inputs -------------------------------------------------------------------------------------


def test_window_inputs_are_checked(machine):
    q, qd, qdd = random_smooth(np.random.default_rng(1), 20, SPAN * 0.1)
    with pytest.raises(MachineSimError, match=r"n_out = 0: expected an integer from 1 to 20"):
        jerk_limited_references(machine, q, qd, qdd, n_out=0)
    with pytest.raises(MachineSimError, match=r"n_out = 21: expected an integer from 1 to 20"):
        jerk_limited_references(machine, q, qd, qdd, n_out=21)
    with pytest.raises(MachineSimError, match=r"cycle_offset = -1: expected an integer cycle"):
        jerk_limited_references(machine, q, qd, qdd, cycle_offset=-1)
    carry = jerk_limited_references(machine, q, qd, qdd, n_out=10, block_end=True).carry
    assert carry is not None and carry.cycle == 10
    with pytest.raises(MachineSimError, match=r"carry: the state before cycle 10, .* at cycle 0"):
        jerk_limited_references(machine, q[10:], qd[10:], qdd[10:], carry=carry)
    with pytest.raises(MachineSimError, match=r"window \[5, 5\) of a block of 20 samples"):
        jerk_limited_window(machine, lambda a, b: (q[a:b], qd[a:b], qdd[a:b]), 5, 5, 20)
    with pytest.raises(MachineSimError, match=r"lookahead = -1"):
        jerk_limited_window(
            machine, lambda a, b: (q[a:b], qd[a:b], qdd[a:b]), 0, 5, 20, lookahead=-1
        )
    for array in (carry.state_si, carry.target_si, carry.on_path, carry.rendezvous):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1


def test_progress_counts_the_window(machine):
    q, qd, qdd = random_smooth(np.random.default_rng(1), 3000, SPAN * 0.1)
    first = jerk_limited_references(machine, q, qd, qdd, n_out=500, block_end=True)
    calls = []
    jerk_limited_references(
        machine, q[500:], qd[500:], qdd[500:], carry=first.carry, n_out=2100, cycle_offset=500,
        progress=lambda i, n: calls.append((i, n)),
    )  # fmt: skip
    assert calls == [(2100, 2100)]  # all copied at once: only the closing call


def test_the_carry_is_a_value(machine):
    """As every control result (test_feed's TestControlResultsAreValues): read-only arrays, also
    in a replaced copy; equality is identity and never compares arrays."""
    import dataclasses

    q, qd, qdd = random_corners(np.random.default_rng(4), 300, SPAN * 0.5)
    carry = jerk_limited_references(machine, q, qd, qdd, limits_scale=TIGHT).carry
    assert carry is not None
    copy = dataclasses.replace(carry, state_si=np.array(carry.state_si))
    assert not copy.state_si.flags.writeable and same_bits(copy.state_si, carry.state_si)
    same = carry
    assert carry == same
    assert carry != dataclasses.replace(carry)


# --- the compiled per-sample preparation equals the numpy expressions it replaced --------------


def _clamp_targets_numpy(v, a, v_max, a_max, j_max):
    """`jerk_limit._clamp_targets` as it was written in numpy (before the kernel)."""
    inside = 1.0 - 1e-12
    a_cap = np.minimum(a_max, np.sqrt(2.0 * j_max * v_max)) * inside
    a_t = np.clip(a, -a_cap, a_cap)
    reach = a_t * a_t / (2.0 * j_max)
    v_hi = v_max * inside - np.where(a_t < 0.0, reach, 0.0)
    v_lo = -v_max * inside + np.where(a_t > 0.0, reach, 0.0)
    v_t = np.clip(v, v_lo, v_hi)
    clamped = (v_t != v) | (a_t != a)
    clamped &= np.isfinite(v) & np.isfinite(a)
    return v_t, a_t, clamped


def _feasible_steps_numpy(p, v, a, v_max, a_max, j_max, dt_s):
    """`jerk_limit._feasible_steps` as it was written in numpy (before the kernel)."""
    ok = np.zeros(p.shape, dtype=bool)
    if len(p) < 2:
        return ok
    j = (a[1:] - a[:-1]) / dt_s
    p_pred = p[:-1] + v[:-1] * dt_s + a[:-1] * dt_s**2 / 2 + j * dt_s**3 / 6
    v_pred = v[:-1] + a[:-1] * dt_s + j * dt_s**2 / 2
    j_eff = (
        np.abs(j) + 6.0 * np.abs(p[1:] - p_pred) / dt_s**3 + 2.0 * np.abs(v[1:] - v_pred) / dt_s**2
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ext = np.where(j != 0, -a[:-1] / j, -1.0)
    inside = (t_ext > 0) & (t_ext < dt_s)
    v_ext = np.where(inside, v[:-1] + a[:-1] * t_ext + j * t_ext**2 / 2, v[1:])
    margin = 1.0 - 1e-6
    ok[1:] = (
        (np.abs(v[1:]) <= v_max * margin)
        & (np.abs(v_ext) <= v_max * margin)
        & (np.abs(a[1:]) <= a_max * margin)
        & (j_eff <= j_max * margin)
    )
    return ok


def _si_limits(machine):
    limits = np.stack((machine.velocity_max, machine.acceleration_max, machine.jerk_max))
    return limits * TIGHT * machine.si_per_unit


@pytest.mark.parametrize("seed", range(3))
def test_the_clamp_kernel_equals_the_numpy_expressions(machine, seed):
    rng = np.random.default_rng(seed)
    v_max, a_max, j_max = _si_limits(machine)
    n = 20000
    v = rng.uniform(-1.6, 1.6, (n, 5)) * v_max
    a = rng.uniform(-1.6, 1.6, (n, 5)) * a_max
    # Edges: exactly at the limits, zeros of both signs, NaN and inf.
    edges = [v_max, -v_max, 0.0, -0.0, np.nan, np.inf, -np.inf]
    for k, value in enumerate(edges):
        v[k :: 3 * len(edges)] = value
        a[k + len(edges) :: 3 * len(edges)] = np.broadcast_to(value, 5) * (a_max / v_max)
    got = motion._clamp_targets(v, a, v_max, a_max, j_max)
    want = _clamp_targets_numpy(v, a, v_max, a_max, j_max)
    for g, w in zip(got, want, strict=True):
        assert same_bits(g, w)
    assert 0.2 < want[2].mean() < 0.9  # both clamped and untouched entries


@pytest.mark.parametrize("seed", range(3))
def test_the_feasible_steps_kernel_equals_the_numpy_expressions(machine, seed):
    rng = np.random.default_rng(seed)
    v_max, a_max, j_max = _si_limits(machine)
    si = machine.si_per_unit
    # Constant-jerk steps at jerks about the limit (feasible or not by a hair), then noise.
    n = 4000
    jerk = rng.uniform(-1.2, 1.2, (n, 5)) * j_max
    a = np.cumsum(jerk, axis=0) * DT_S * 0.02
    v = np.cumsum(a, axis=0) * DT_S
    p = np.cumsum(v, axis=0) * DT_S
    q, qd, qdd = random_smooth(rng, n, SPAN)
    shares = []
    for p_, v_, a_ in ((p, v, a), (q * si, qd * si, qdd * si)):
        noisy = [
            x + rng.normal(0, 1e-9, x.shape) * (rng.random(x.shape) < 0.1) for x in (p_, v_, a_)
        ]
        for cols in ((p_, v_, a_), noisy):
            got = motion._feasible_steps(*cols, v_max, a_max, j_max, DT_S)
            want = _feasible_steps_numpy(*cols, v_max, a_max, j_max, DT_S)
            assert same_bits(got, want)
            shares.append(want[1:].mean())
    # Both kinds of step in every set (observed shares printed on failure).
    assert all(0.05 < share < 0.95 for share in shares), shares
    assert not motion._feasible_steps(p[:1], v[:1], a[:1], v_max, a_max, j_max, DT_S).any()


def test_a_window_leaves_no_reference_cycle(machine):
    """A finished call's arrays are freed when it returns, not at the next full garbage
    collection: the limiters hold no reference back to the tracker. (They did: windows of
    2^16 over 1.5 M cycles then peaked at 775 MiB, against 62 MiB without the cycle.)"""
    import gc

    q, qd, qdd = random_corners(np.random.default_rng(0), 1500, SPAN * 0.5)
    jerk_limited_references(machine, q[:10], qd[:10], qdd[:10])  # compiles the kernels first
    gc.collect()
    gc.disable()
    try:
        refs = jerk_limited_references(
            machine, q, qd, qdd, limits_scale=TIGHT, n_out=1000, block_end=True
        )
        assert not refs.carry.on_path.all() or len(off_command(refs, q[:1000])) > 0
        assert gc.collect() == 0  # nothing unreachable was left for the collector
    finally:
        gc.enable()
