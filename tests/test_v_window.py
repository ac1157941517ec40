"""The servo simulation in windows (issue 25): `simulate` continued window by window from
the state it carries (`ServoCarry`) gives the whole run's samples bit for bit, every field,
at any split points: for the ideal law under LuGre and under MuJoCo's friction, the sensed
law (quantised, filtered, late), the cascade (rigid and two-mass with backlash), a
disturbance at the tool tip, and on a real scenario's references. Errors name the run's
cycle, not the window's."""

from __future__ import annotations

import dataclasses
import itertools
import pickle
from pathlib import Path

import numpy as np
import pytest

from machine_sim.control import servo
from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_references
from machine_sim.control.sensing import IDEAL, ServoSettings
from machine_sim.control.servo import (
    SERVO_MARGIN_CYCLES,
    ServoCarry,
    ServoStream,
    SimResult,
    simulate,
)
from machine_sim.errors import CycleError, FollowingErrorAlarm, MachineSimError
from machine_sim.machine.model import MODEL_NAMES, Machine, load_machine

DT_S = 1e-3
N = 1500
FIELDS = ("t_s", "q", "qd", "qdd", "torque", "tool_tip_mm", "tool_axis", "saturated", "qd_sensed")
# Window starts: one-sample windows (the last without look-ahead), splits inside and at the
# edges of the first (Python) block of 65 cycles and of the 1000-cycle progress chunks.
SPLITS = (1, 2, 30, 65, 66, 130, 700, 999, 1000, 1001, 1377, N - 1)
ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def machine() -> Machine:
    return load_machine()  # the packaged plant: LuGre friction


def sinusoid_refs(machine: Machine, n: int) -> AxisReferences:
    """Every axis a sinusoid within its limits, jerk-limited (tests/test_servo.py's path)."""
    t = np.arange(n)[:, None] * DT_S
    amplitude = np.array([100.0, 80.0, 60.0, 0.5, 1.0])
    w = 2 * np.pi * np.array([0.5, 0.4, 0.3, 0.2, 0.25])
    arg = w * t + np.arange(5) * 0.7
    centre = np.array([0.0, 0.0, -275.0, 0.0, 0.0])
    q = centre + amplitude * np.sin(arg)
    return jerk_limited_references(
        machine, q, amplitude * w * np.cos(arg), -amplitude * w * w * np.sin(arg), DT_S
    )


def samples(refs: AxisReferences, i0: int, i1: int) -> AxisReferences:
    """Samples [i0, i1) of ``refs``."""
    cut = {
        f.name: getattr(refs, f.name)[i0:i1]
        for f in dataclasses.fields(refs)
        if isinstance(getattr(refs, f.name), np.ndarray)
    }
    return dataclasses.replace(refs, **cut)


def window_refs(refs: AxisReferences, i0: int, i1: int) -> AxisReferences:
    """Samples [i0, i1) of ``refs`` and the look-ahead the servo reads past them."""
    return samples(refs, i0, min(i1 + SERVO_MARGIN_CYCLES, len(refs)))


def windowed(
    machine: Machine,
    refs: AxisReferences,
    starts: tuple[int, ...],
    settings: ServoSettings = IDEAL,
) -> list[SimResult]:
    """`simulate` window by window, each from the carry of the one before."""
    edges = [0, *starts, len(refs)]
    out: list[SimResult] = []
    carry: ServoCarry | None = None
    for i0, i1 in itertools.pairwise(edges):
        sim = simulate(
            machine,
            window_refs(refs, i0, i1),
            DT_S,
            settings=settings,
            carry=carry,
            n_out=i1 - i0,
            cycle_offset=i0,
        )
        assert len(sim) == i1 - i0
        assert sim.carry is not None and sim.carry.cycle == i1
        carry = sim.carry
        out.append(sim)
    return out


def assert_same_run(whole: SimResult, windows: list[SimResult]) -> None:
    """Every field of the windows, concatenated, equals the whole run's bit for bit."""
    for name in FIELDS:
        joined = np.concatenate([getattr(w, name) for w in windows])
        np.testing.assert_array_equal(joined, getattr(whole, name), err_msg=name)
    assert all(w.dt_s == whole.dt_s and w.axis_names == whole.axis_names for w in windows)


SENSED = ServoSettings(
    resolution=np.array([1e-3, 1e-3, 1e-3, 1e-5, 1e-5]),
    velocity_filter_hz=300.0,
    delay_cycles=np.array([1, 0, 2, 1, 3]),
    inertia_error=0.05,
    friction_error=-0.1,
)
CASCADE = ServoSettings(
    structure="cascade",
    resolution=np.array([1e-3, 1e-3, 1e-3, 1e-5, 1e-5]),
    velocity_filter_hz=800.0,
    delay_cycles=np.array([1, 1, 2, 1, 2]),
)
TWO_MASS = ServoSettings(
    structure="cascade",
    delay_cycles=np.array([1, 1, 2, 1, 2]),
    resonance_hz=np.array([150.0, 0, 120.0, 0, 0]),
    backlash=np.array([0.005, 0, 0.003, 0, 0]),
)
DISTURBED = ServoSettings(disturbance_n=np.array([40.0, -25.0, 60.0]), disturbance_hz=37.0)
CASES = {
    "ideal": IDEAL,
    "sensed": SENSED,
    "cascade": CASCADE,
    "cascade two-mass backlash": TWO_MASS,
    "disturbed": DISTURBED,
    "cascade disturbed": dataclasses.replace(TWO_MASS, disturbance_n=np.array([0.0, 30.0, 0.0])),
}


@pytest.mark.parametrize("friction", ["lugre", "mujoco"])
@pytest.mark.parametrize("case", list(CASES))
def test_windows_continue_the_whole_run_bit_for_bit(machine, case: str, friction: str) -> None:
    m = machine if friction == "lugre" else dataclasses.replace(machine, friction_model="mujoco")
    settings = CASES[case]
    refs = sinusoid_refs(m, N)
    whole = simulate(m, refs, DT_S, settings=settings)
    assert_same_run(whole, windowed(m, refs, SPLITS, settings))
    # One window is the whole run, and its carry's clock is the run's.
    (one,) = windowed(m, refs, (), settings)
    assert_same_run(whole, [one])
    assert one.carry is not None and one.carry.time_s == pytest.approx(N * DT_S, rel=1e-12)


@pytest.mark.parametrize("name", [n for n in MODEL_NAMES if n != "trunnion_ac"])
def test_windows_continue_the_run_on_every_machine(name: str) -> None:
    """The other kinematics (a nutating B, heads carried by another axis: the coupled inertia
    feed-forward), ideal and two-mass cascade."""
    m = load_machine(name)
    refs = sinusoid_refs(m, 800)
    for settings in (IDEAL, TWO_MASS):
        whole = simulate(m, refs, DT_S, settings=settings)
        assert_same_run(whole, windowed(m, refs, (1, 65, 300, 799), settings))


@pytest.mark.parametrize("case", ["ideal", "cascade two-mass backlash"])
def test_a_stream_of_reference_windows_is_the_whole_run(machine, case: str) -> None:
    """`ServoStream`: references pushed in windows as they come (a one-sample window first,
    then uneven ones, one sample, and the rest), each simulated but for the sample it holds
    back as look-ahead, the last ones at `finish`: the whole run's samples bit for bit."""
    settings = CASES[case]
    refs = sinusoid_refs(machine, N)
    whole = simulate(machine, refs, DT_S, settings=settings)
    stream = ServoStream(machine, DT_S, settings=settings)
    edges = [0, 1, 2, 66, 700, 701, 1234, N]
    out = [stream.push(samples(refs, a, b)) for a, b in itertools.pairwise(edges)]
    assert out[0] is None  # one sample: held as the look-ahead of the next
    out.append(stream.finish())
    sims = [s for s in out if s is not None]
    assert [len(s) for s in sims] == [1, 64, 634, 1, 533, 266, 1]
    assert_same_run(whole, sims)
    assert stream.finish() is None and stream.cycle == N


def test_windows_stepped_from_python_match_too(machine, monkeypatch) -> None:
    """Without MuJoCo's steps in C (another platform), the same samples, and the same
    carries (equal: the same state bit for bit)."""
    refs = sinusoid_refs(machine, 600)
    for settings in (IDEAL, SENSED, TWO_MASS):
        in_c = simulate(machine, refs, DT_S, settings=settings)
        monkeypatch.setattr(servo, "_COMPILED_LOOP", False)
        whole = simulate(machine, refs, DT_S, settings=settings)
        windows = windowed(machine, refs, (1, 64, 65, 200, 333), settings)
        monkeypatch.setattr(servo, "_COMPILED_LOOP", True)
        assert_same_run(whole, windows)
        assert_same_run(in_c, windows)
        assert in_c.carry == whole.carry == windows[-1].carry
        assert windows[-2].carry != windows[-1].carry and in_c.carry != "a carry"


def test_a_carry_can_be_used_again_and_pickled(machine) -> None:
    """`simulate` steps copies of the carried state: a window retried from the same carry
    gives the same samples, and the carry's own state does not move. A carry pickled (to
    another process) continues the same."""
    refs = sinusoid_refs(machine, 400)
    first = simulate(machine, window_refs(refs, 0, 150), DT_S, settings=SENSED, n_out=150)
    carry = first.carry
    assert carry is not None
    state = carry.mj_state.copy()
    args = (machine, window_refs(refs, 150, 400), DT_S)
    again = [
        simulate(*args, settings=SENSED, carry=c, n_out=250, cycle_offset=150)
        for c in (carry, carry, pickle.loads(pickle.dumps(carry)))
    ]
    assert_same_run(again[0], again[1:2])
    assert_same_run(again[0], again[2:])
    assert_same_run(simulate(machine, refs, DT_S, settings=SENSED), [first, again[0]])
    np.testing.assert_array_equal(carry.mj_state, state)
    assert carry.time_s == pytest.approx(150 * DT_S, rel=1e-12)


def _captured_servo_runs(monkeypatch, scenario: Path) -> list[tuple]:
    """The (machine, refs, settings, result) of each `simulate` call of a scenario's run."""
    from machine_sim import window as run_module
    from machine_sim.run import run_scenario
    from machine_sim.scenario import load_scenario

    calls: list[tuple] = []
    real = run_module.simulate

    def capture(machine, refs, dt_s, **kw):
        result = real(machine, refs, dt_s, **kw)
        calls.append((machine, refs, kw.get("settings", IDEAL), result))
        return result

    monkeypatch.setattr(run_module, "simulate", capture)
    run_scenario(load_scenario(scenario))
    return calls


@pytest.mark.parametrize("name", ["ballbar_xy_realistic", "motion_freeform"])
def test_a_real_scenarios_servo_runs_split_into_windows_bit_for_bit(monkeypatch, name) -> None:
    """A scenario's own references and servo settings (the realistic ballbar's cascade; the
    ideal law along a free-form path), split at a quarter, a half and three quarters and at a
    few odd cycles: the scenario's servo results bit for bit."""
    calls = _captured_servo_runs(monkeypatch, ROOT / "scenarios" / f"{name}.toml")
    assert calls
    for machine, refs, settings, whole in calls:
        n = len(refs)
        starts = tuple(sorted({k for k in (1, 97, n // 4, n // 2, 3 * n // 4, n - 1) if 0 < k < n}))
        assert_same_run(whole, windowed(machine, refs, starts, settings))


def _unclamped(machine: Machine, **changes) -> Machine:
    import copy

    model = copy.deepcopy(machine.model)
    model.actuator_ctrllimited[:] = 0
    return dataclasses.replace(machine, model=model, force_max=np.full(5, np.inf), **changes)


def test_a_window_names_the_runs_cycle_where_the_servo_diverges(machine) -> None:
    """Gains x10 make the loop unstable; a step at cycle 100 sets it off. Split before it, the
    window names the cycle the whole run names, and its partial holds its own samples."""
    pose = np.array([50.0, -30.0, -200.0, 0.7, 0.3])
    q = np.tile(pose, (600, 1))
    q[100:, 0] += 0.01
    zeros = np.zeros_like(q)
    refs = AxisReferences.from_arrays(q, zeros, zeros, DT_S)
    wild = _unclamped(machine, kp=machine.kp * 10, kd=machine.kd * 10)
    with pytest.raises(CycleError) as whole:
        simulate(wild, refs, DT_S)
    first = simulate(wild, window_refs(refs, 0, 90), DT_S, n_out=90)
    with pytest.raises(CycleError, match=r"cycle \d+ .*axis X: the tracking error") as info:
        simulate(
            wild, window_refs(refs, 90, 600), DT_S, carry=first.carry, n_out=510, cycle_offset=90
        )
    error = info.value
    assert (error.cycle, error.t_s, error.axis) == (whole.value.cycle, whole.value.t_s, "X")
    assert error.kept == error.cycle - 90 == len(error.partial)
    assert str(error).endswith(f"diverged ({error.kept} samples kept in .partial)")
    assert_same_run(whole.value.partial, [first, error.partial])


def test_a_window_names_the_runs_cycle_of_a_nan_reference(machine) -> None:
    q = np.tile(np.array([50.0, -30.0, -200.0, 0.7, 0.3]), (300, 1))
    q[223, 4] = np.nan
    zeros = np.zeros_like(q)
    refs = AxisReferences.from_arrays(q, zeros, zeros, DT_S)
    first = simulate(machine, window_refs(refs, 0, 200), DT_S, n_out=200)
    with pytest.raises(CycleError, match=r"cycle 223 \(t = 0.223000 s\), axis C: the ref") as info:
        simulate(
            machine, window_refs(refs, 200, 300), DT_S, carry=first.carry, n_out=100,
            cycle_offset=200,
        )  # fmt: skip
    assert info.value.kept == 23 == len(info.value.partial)


def test_a_window_trips_the_following_error_alarm_where_the_whole_run_does(machine) -> None:
    """The alarm (an error of its own class, exit 1) names the run's cycle from a window."""
    refs = sinusoid_refs(machine, 1200)
    settings = ServoSettings(
        inertia_error=0.2,  # an X error growing to 8 um by cycle 500
        following_error_limit=np.array([5e-3, np.inf, np.inf, np.inf, np.inf]),
    )
    with pytest.raises(FollowingErrorAlarm) as whole:
        simulate(machine, refs, DT_S, settings=settings)
    cycle = whole.value.cycle
    assert 100 < cycle < 500
    cut = cycle - 7
    first = simulate(machine, window_refs(refs, 0, cut), DT_S, n_out=cut, settings=settings)
    with pytest.raises(FollowingErrorAlarm) as info:
        simulate(
            machine, window_refs(refs, cut, 1200), DT_S, settings=settings,
            carry=first.carry, n_out=1200 - cut, cycle_offset=cut,
        )  # fmt: skip
    assert (info.value.cycle, info.value.t_s, info.value.axis) == (cycle, whole.value.t_s, "X")
    assert info.value.kept == 7  # the window's samples in .partial; else the same message
    assert str(info.value).replace("(7 samples", f"({cycle} samples") == str(whole.value)
    assert_same_run(whole.value.partial, [first, info.value.partial])


def test_bad_windows_are_refused(machine) -> None:
    refs = sinusoid_refs(machine, 100)
    first = simulate(machine, window_refs(refs, 0, 50), DT_S, n_out=50)
    rest = window_refs(refs, 50, 100)
    with pytest.raises(MachineSimError, match=r"n_out = 0: expected a whole number of cycles"):
        simulate(machine, refs, DT_S, n_out=0)
    with pytest.raises(MachineSimError, match=r"n_out = 101: .* the 100 reference samples"):
        simulate(machine, refs, DT_S, n_out=101)
    with pytest.raises(MachineSimError, match=r"cycle_offset = -1: expected a cycle index"):
        simulate(machine, refs, DT_S, cycle_offset=-1)
    with pytest.raises(MachineSimError, match=r"cycle_offset = 0, but the carry is the state "):
        simulate(machine, rest, DT_S, carry=first.carry)
    with pytest.raises(MachineSimError, match=r"carry: the state of another kind"):
        simulate(machine, rest, DT_S, carry=first.carry, cycle_offset=50, settings=CASCADE)


def test_the_whole_run_is_todays_and_carries_its_state(machine) -> None:
    """Without a window, the same loop as before: ``n_out`` = all is the default, and the
    carry is the state after the last sample."""
    refs = sinusoid_refs(machine, 300)
    whole = simulate(machine, refs, DT_S)
    assert_same_run(whole, [simulate(machine, refs, DT_S, n_out=300)])
    carry = whole.carry
    assert carry is not None and carry.cycle == 300
    assert carry.cascade is None and carry.sensor is None and carry.plant_friction is not None
