"""Tests of machine_sim.control.jerk_limit: ruckig references, one cycle ahead."""

from __future__ import annotations

import re

import numpy as np
import pytest
import ruckig

from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_references
from machine_sim.errors import CycleError, MachineSimError, SimulationError
from machine_sim.machine.model import load_machine

DT_S = 1e-3
# Centre of travel used for every test path (mm, rad): Z travel is [-550, 0] mm.
CENTRE = np.array([0.0, 0.0, -275.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def sinusoid(n: int, amplitude, frequency_hz, phase=None):
    """Commanded q, qd, qdd (n, 5) of one sinusoid per axis about CENTRE (exact derivatives)."""
    t = np.arange(n)[:, None] * DT_S
    amplitude, w = np.asarray(amplitude, float), 2 * np.pi * np.asarray(frequency_hz, float)
    phase = np.arange(5) * 0.7 if phase is None else np.asarray(phase, float)
    arg = w * t + phase
    return (
        CENTRE + amplitude * np.sin(arg),
        amplitude * w * np.cos(arg),
        -amplitude * w * w * np.sin(arg),
    )


def random_smooth(rng: np.random.Generator, n: int, scale):
    """A sum of three random sinusoids (0.2-1.5 Hz) per axis; ``scale`` (5,) bounds amplitude."""
    q, qd, qdd = (np.zeros((n, 5)) for _ in range(3))
    for _ in range(3):
        a, b, c = sinusoid(
            n, rng.uniform(0.1, 1.0 / 3, 5) * scale, rng.uniform(0.2, 1.5, 5), rng.uniform(0, 7, 5)
        )
        q, qd, qdd = q + a - CENTRE, qd + b, qdd + c
    return q + CENTRE, qd, qdd


def random_corners(rng: np.random.Generator, n: int, scale):
    """Straight lines between random waypoints within ``scale`` (5,) of CENTRE: velocity jumps
    at the corners, acceleration 0 - a command no jerk-limited axis can follow exactly."""
    corners = np.r_[0, np.sort(rng.choice(np.arange(50, n - 50), size=6, replace=False)), n - 1]
    waypoints = CENTRE + rng.uniform(-1, 1, (corners.size, 5)) * scale
    steps = np.arange(n)
    q = np.stack([np.interp(steps, corners, waypoints[:, k]) for k in range(5)], axis=1)
    segment = np.clip(np.searchsorted(corners, steps, side="right") - 1, 0, corners.size - 2)
    slope = np.diff(waypoints, axis=0) / (np.diff(corners)[:, None] * DT_S)
    return q, slope[segment], np.zeros((n, 5))


# --- following: what ruckig does with a one-cycle-ahead target --------------------------------


def test_plain_ruckig_runs_ahead_of_a_one_cycle_target():
    """Why `minimum_duration = dt_s`: without it ruckig reaches the next sample early.

    The time-optimal trajectory to the next sample of a smooth 1 kHz command takes ~0.1 ms;
    ruckig then returns Finished and the target *extrapolated* to t = dt_s, so the output runs
    ahead of the command by most of a cycle. With a minimum duration of one cycle it lands on
    the target (module docstring of machine_sim.control.jerk_limit).
    """
    q, qd, qdd = (a[:, 0] * 1e-3 for a in sinusoid(2000, [10.0] * 5, [1.0] * 5, [0.0] * 5))
    errors = {}
    for minimum in (None, DT_S):
        otg, inp, out = ruckig.Ruckig(1, DT_S), ruckig.InputParameter(1), ruckig.OutputParameter(1)
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [0.5], [5.0], [50.0]
        if minimum is not None:
            inp.minimum_duration = minimum
        inp.current_position, inp.current_velocity = [q[0]], [qd[0]]
        inp.current_acceleration = [qdd[0]]
        error, results = 0.0, set()
        for i in range(1, len(q)):
            inp.target_position, inp.target_velocity = [q[i]], [qd[i]]
            inp.target_acceleration = [qdd[i]]
            results.add(otg.update(inp, out))
            error = max(error, abs(out.new_position[0] - q[i]))
            out.pass_to_input(inp)
        errors[minimum] = (error, results)
    # Runs ahead by micrometres (observed 11 um) instead of landing on the target.
    assert errors[None][0] > 1e-6
    assert errors[None][1] == {ruckig.Result.Finished}
    # ruckig accepts a profile ending within p_precision = 1e-8 m; it does far better here.
    assert errors[DT_S][0] < 1e-12


def test_reference_starts_on_the_command(machine):
    q, qd, qdd = sinusoid(50, [20, 20, 20, 0.2, 0.5], [1, 1, 1, 1, 1])
    refs = jerk_limited_references(machine, q, qd, qdd, DT_S)
    np.testing.assert_array_equal(refs.q[0], q[0])
    np.testing.assert_allclose(refs.qd[0], qd[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(refs.qdd[0], qdd[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(refs.t_s, np.arange(50) * DT_S, rtol=0, atol=1e-15)


def test_references_follow_a_command_within_limits(machine):
    # 2 s of sinusoids: peak velocity 60-63 % of vmax (X), acceleration <= 20 %, jerk <= 6 %.
    q, qd, qdd = sinusoid(2000, [100, 80, 60, 0.5, 1.0], [0.5, 0.4, 0.3, 0.2, 0.25])
    refs = jerk_limited_references(machine, q, qd, qdd, DT_S)
    assert not refs.target_clamped.any()
    # Observed: 3.6e-10 mm, 5e-12 mm/s, 1.1e-9 mm/s² (Y, at its velocity extremes). ruckig only
    # promises its end-state precision (1e-8 m, 1e-7 m/s, 1.2e-5 m/s² in SI); each cycle's
    # target is absolute, so nothing accumulates. Tolerances ~30x the observed values.
    np.testing.assert_allclose(refs.q, q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(refs.qd, qd, rtol=0, atol=1e-8)
    np.testing.assert_allclose(refs.qdd, qdd, rtol=0, atol=3e-8)
    # The mean jerk over each cycle is the command's, to the same O(dt) as the difference of
    # the exact accelerations (the rounding of qdd above, / dt, is 3e-5 mm/s³).
    jerk_fd = np.diff(qdd, axis=0) / DT_S
    np.testing.assert_allclose(refs.jerk[1:], jerk_fd, rtol=0, atol=1e-4)


def test_generous_limits_follow_faster_commands(machine):
    # The same path 3x faster exceeds the X velocity and acceleration limits; with limits
    # scaled by 100 it is followed exactly again.
    q, qd, qdd = sinusoid(1000, [100, 80, 60, 0.5, 1.0], [1.5, 1.2, 0.9, 0.6, 0.75])
    refs = jerk_limited_references(machine, q, qd, qdd, DT_S, limits_scale=100.0)
    np.testing.assert_allclose(refs.q, q, rtol=0, atol=1e-8)
    tight = jerk_limited_references(machine, q, qd, qdd, DT_S)
    assert tight.target_clamped[:, 0].any()
    assert np.abs(tight.q - q).max() > 0.1  # the limits bite: ~mm deviation


# --- limits held: seeded random sweep ---------------------------------------------------------


def assert_within_limits(refs: AxisReferences, limits: np.ndarray) -> None:
    """|v|, |a|, |j| of the references and of finite differences of them below the limits.

    Finite differences of positions are weighted means of the continuous-time velocity,
    acceleration and jerk (B-spline kernels of unit integral), so they are bounded by the same
    limits. Tolerances: ruckig checks its profiles with absolute slack 1e-12 (SI) = 1e-9 mm/s;
    a relative 1e-9 covers the m <-> mm conversion; the third difference of positions of
    ~300 mm carries rounding 8 * 6e-14 mm / dt³ ~ 5e-4 mm/s³, hence its absolute 1e-2.
    """
    v_max, a_max, j_max = limits
    q = refs.q

    def check(values, limit, atol, what):
        excess = np.abs(values) - (limit * (1 + 1e-9) + atol)
        if np.any(excess > 0):
            i, k = np.unravel_index(np.argmax(excess), excess.shape)
            raise AssertionError(f"{what}: sample {i} axis {k}: {values[i, k]} > {limit[k]}")

    check(refs.qd, v_max, 1e-9, "qd")
    check(refs.qdd, a_max, 1e-9, "qdd")
    check(refs.jerk, j_max, 1e-6, "jerk")
    check(np.diff(q, axis=0) / DT_S, v_max, 1e-9, "dq/dt")
    check(np.diff(refs.qd, axis=0) / DT_S, a_max, 1e-6, "dqd/dt")
    check(np.diff(q, 2, axis=0) / DT_S**2, a_max, 1e-4, "d²q/dt²")
    check(np.diff(q, 3, axis=0) / DT_S**3, j_max, 1e-2, "d³q/dt³")


@pytest.mark.parametrize("seed", range(4))
def test_tight_limits_deviate_and_are_never_exceeded(machine, seed):
    rng = np.random.default_rng(seed)
    n = 1500
    # Jerk limits at 20 %: 10 m/s³ and 4000 deg/s³, well below what these paths ask for.
    scale = np.array([[1.0], [1.0], [0.2]])
    limits = np.stack((machine.velocity_max, machine.acceleration_max, machine.jerk_max)) * scale
    # Amplitudes within travel: 60 mm, 60 mm, 60 mm, 0.6 rad, 2 rad.
    span = np.array([60.0, 60.0, 60.0, 0.6, 2.0])
    for q, qd, qdd in (random_smooth(rng, n, span), random_corners(rng, n, span * 0.5)):
        refs = jerk_limited_references(machine, q, qd, qdd, DT_S, limits_scale=scale)
        assert all(np.isfinite(a).all() for a in (refs.q, refs.qd, refs.qdd, refs.jerk))
        assert_within_limits(refs, limits)
        assert np.abs(refs.q - q).max() > 0.01  # the jerk limit bites somewhere (mm or rad)


def test_target_outside_the_limits_is_clamped_not_rejected(machine):
    # X commanded at 1.5 x its velocity limit: ruckig would raise "target velocity exceeds".
    n = 400
    q, qd, qdd = (np.tile(CENTRE, (n, 1)), np.zeros((n, 5)), np.zeros((n, 5)))
    qd[:, 0] = 1.5 * machine.velocity_max[0]
    q[:, 0] = -100.0 + qd[:, 0] * np.arange(n) * DT_S
    refs = jerk_limited_references(machine, q, qd, qdd, DT_S)
    assert refs.target_clamped[:, 0].all() and not refs.target_clamped[:, 1:].any()
    limits = np.stack((machine.velocity_max, machine.acceleration_max, machine.jerk_max))
    assert_within_limits(refs, limits)
    assert q[-1, 0] - refs.q[-1, 0] > 50.0  # lags by > 0.5 * 500 mm/s * 0.4 s - start-up


# --- errors -----------------------------------------------------------------------------------


def test_nan_command_raises_naming_cycle_and_axis_with_partial(machine):
    q, qd, qdd = sinusoid(100, [20, 20, 20, 0.2, 0.5], [1, 1, 1, 1, 1])
    good = jerk_limited_references(machine, q, qd, qdd, DT_S)
    qd = qd.copy()
    qd[37, 3] = np.nan
    with pytest.raises(CycleError, match=r"cycle 37 .*axis A: the command is not finite") as info:
        jerk_limited_references(machine, q, qd, qdd, DT_S)
    assert (info.value.stage, info.value.cycle, info.value.axis) == ("jerk limiter", 37, "A")
    assert info.value.kept == 37
    assert re.search(
        r"\(t = 0\.037000 s\), axis A: the command is not finite: q_cmd = \S+ rad, "
        r"qd_cmd = nan rad/s, qdd_cmd = \S+ rad/s²; expected finite values "
        r"\(37 samples kept in \.partial\)$",
        str(info.value),
    ), str(info.value)
    partial = info.value.partial
    assert isinstance(partial, AxisReferences) and len(partial) == 37
    np.testing.assert_allclose(partial.q, good.q[:37], rtol=0, atol=1e-12)


_RUCKIG = ruckig.Ruckig


class _FailingRuckig:
    """A `ruckig.Ruckig` stand-in that fails at one cycle: it raises ``RuckigError``, returns
    an error, or returns a code the Python enum cannot name (the binding's ``ValueError``)."""

    fail_at = 5
    failure = "raise"

    def __init__(self, dofs, *dt_s):
        self._otg = _RUCKIG(dofs, *dt_s)
        self._calls = 0

    def calculate(self, inp, traj):
        self._calls += 1
        if self._calls >= self.fail_at:  # from then on: a broken planner
            if self.failure == "raise":
                raise ruckig.RuckigError("\n[ruckig] target velocity 9 of DoF 0 exceeds its limit")
            if self.failure == "unnamed":
                raise ValueError("-101 is not a valid Result.")
            return ruckig.Result.ErrorExecutionTimeCalculation
        return self._otg.calculate(inp, traj)


_FAILURE_TEXT = {
    "raise": r"ruckig raised: target velocity 9 of axis (?P<axis>[XYZAC]) exceeds its limit",
    "return": r"ruckig returned ErrorExecutionTimeCalculation",
    "unnamed": r"ruckig returned result -101, ErrorTrajectoryDuration \(.*\)",
}


@pytest.mark.parametrize("failure", sorted(_FAILURE_TEXT))
def test_ruckig_failure_raises_naming_cycle_and_axis(machine, monkeypatch, failure):
    # Each axis has its own ruckig; the stand-ins fail from their fifth call on. X is made to
    # need ruckig every cycle; the other axes' feasible steps are copied and never ask it.
    monkeypatch.setattr(ruckig, "Ruckig", _FailingRuckig)
    monkeypatch.setattr(_FailingRuckig, "failure", failure)
    q, qd, qdd = sinusoid(40, [20, 20, 20, 0.2, 0.5], [1, 1, 1, 1, 1])
    q = q.copy()
    q[:, 0] += 0.2 * np.sin(np.arange(len(q)))  # X jumps every cycle: it always asks ruckig
    what = _FAILURE_TEXT[failure]
    with pytest.raises(CycleError) as info:
        jerk_limited_references(machine, q, qd, qdd, DT_S)
    found = re.match(
        rf"jerk limiter: cycle (?P<cycle>\d+) \(t = [\d.]+ s\), axis X: {what}\n"
        r"  current q = .*\n  target q = .*\n\((?P=cycle) samples kept in \.partial\)$",
        str(info.value),
    )
    assert found, str(info.value)
    cycle = int(found["cycle"])
    assert 1 <= cycle <= 5  # X's planner breaks on its fifth call, at the latest in cycle 5
    assert (info.value.stage, info.value.cycle, info.value.axis) == ("jerk limiter", cycle, "X")
    assert len(info.value.partial) == cycle
    assert np.all(np.isfinite(info.value.partial.q))


def test_references_leaving_travel_raise_with_all_references(machine):
    # X runs at 400 mm/s up to 1 mm short of its +250 mm limit, then stops dead: with a 5 %
    # jerk limit the braking overshoots the command (and the travel).
    n = 900
    q, qd, qdd = np.tile(CENTRE, (n, 1)), np.zeros((n, 5)), np.zeros((n, 5))
    stop = 600
    qd[:stop, 0] = 400.0
    q[:, 0] = 249.0 - 400.0 * (stop - np.minimum(np.arange(n), stop)) * DT_S
    with pytest.raises(SimulationError, match=r"axis X: the reference .* leaves the travel limit"):
        jerk_limited_references(machine, q, qd, qdd, DT_S, limits_scale=[[1], [1], [0.05]])
    try:
        jerk_limited_references(machine, q, qd, qdd, DT_S, limits_scale=[[1], [1], [0.05]])
    except SimulationError as error:
        assert len(error.partial) == n


def test_bad_inputs_are_named(machine):
    q, qd, qdd = sinusoid(10, [1] * 5, [1] * 5)
    with pytest.raises(MachineSimError, match=r"qd_cmd: shape \(10, 4\); expected \(10, 5\)"):
        jerk_limited_references(machine, q, qd[:, :4], qdd)
    with pytest.raises(MachineSimError, match=r"velocity scale of axis C is -1.0"):
        jerk_limited_references(machine, q, qd, qdd, limits_scale=[1, 1, 1, 1, -1])
    with pytest.raises(MachineSimError, match=r"limits_scale: shape \(4,\)"):
        jerk_limited_references(machine, q, qd, qdd, limits_scale=[1, 1, 1, 1])
    with pytest.raises(MachineSimError, match=r"dt_s = 0"):
        jerk_limited_references(machine, q, qd, qdd, 0)


def test_references_are_read_only_and_progress_is_reported(machine):
    q, qd, qdd = sinusoid(2500, [1] * 5, [1] * 5)
    calls = []
    refs = jerk_limited_references(machine, q, qd, qdd, progress=lambda i, n: calls.append(i))
    assert calls == [1000, 2000, 2500]
    for array in (refs.t_s, refs.q, refs.qd, refs.qdd, refs.jerk, refs.target_clamped):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1


def test_a_target_at_the_current_position_does_not_crash_ruckig(machine):
    """ruckig 0.19.4 segfaults on this input (found on the biquadratic patch's Z axis): the
    target at exactly the current position, velocity reversed, same acceleration. The limiter
    nudges such a target by one unit in the last place."""
    q = np.zeros((2, 5))
    qd = np.zeros((2, 5))
    qdd = np.zeros((2, 5))
    q[:, 2] = -372.00339171710517
    qd[:, 2] = [25.6, -25.6]
    qdd[:, 2] = -1600.0
    refs = jerk_limited_references(machine, q, qd, qdd, DT_S)
    assert np.all(np.isfinite(refs.q))
