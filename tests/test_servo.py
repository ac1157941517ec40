"""Tests of machine_sim.control.servo: PD + feed-forward servos in MuJoCo, the measured pose."""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np
import pytest

from machine_sim.control import mujoco_c, servo
from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_references
from machine_sim.control.servo import SimResult, simulate
from machine_sim.errors import CycleError, MachineSimError
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine

DT_S = 1e-3
POSE = np.array([50.0, -30.0, -200.0, 0.7, 0.3])  # a tilted, turned, off-centre pose (mm, rad)


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def sinusoid_refs(machine, n: int) -> AxisReferences:
    """2 s class path of machine_sim.bench.run_floor: every axis a sinusoid within limits."""
    t = np.arange(n)[:, None] * DT_S
    amplitude = np.array([100.0, 80.0, 60.0, 0.5, 1.0])
    w = 2 * np.pi * np.array([0.5, 0.4, 0.3, 0.2, 0.25])
    arg = w * t + np.arange(5) * 0.7
    centre = np.array([0.0, 0.0, -275.0, 0.0, 0.0])
    q = centre + amplitude * np.sin(arg)
    return jerk_limited_references(
        machine, q, amplitude * w * np.cos(arg), -amplitude * w * w * np.sin(arg), DT_S
    )


def hold_refs(n: int, pose=POSE) -> AxisReferences:
    q = np.tile(pose, (n, 1))
    return AxisReferences.from_arrays(q, np.zeros_like(q), np.zeros_like(q), DT_S)


def unclamped(machine, **changes):
    """The machine with its drives' ctrl limits removed (so that a servo can truly diverge)."""
    model = copy.deepcopy(machine.model)
    model.actuator_ctrllimited[:] = 0
    return dataclasses.replace(machine, model=model, force_max=np.full(5, np.inf), **changes)


@pytest.fixture(scope="module")
def tracked(machine):
    refs = sinusoid_refs(machine, 4000)
    return refs, simulate(machine, refs, DT_S)


def test_starts_from_the_reference_state(machine, tracked):
    """On the reference's first position, at the velocity a plant on the reference holds under
    MuJoCo's semi-implicit Euler (the ideal law under LuGre): qd - qdd h / 2."""
    refs, sim = tracked
    h = machine.model.opt.timestep
    np.testing.assert_allclose(sim.q[0], refs.q[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.qd[0], refs.qd[0] - 0.5 * h * refs.qdd[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.t_s, refs.t_s, rtol=0, atol=0)
    assert len(sim) == len(refs) == 4000


def test_tracking_error_of_a_smooth_reference_is_pinned(machine, tracked):
    """Servo error with the model's gains (25 Hz, zeta 0.8) on the 4 s sinusoid path, under
    the packaged LuGre friction, which the ideal law feeds forward exactly.

    MuJoCo's semi-implicit Euler at h = 0.5 ms advances position with the end-of-step
    velocity, so a plant on the reference holds qd - qdd h / 2; a law comparing it with qd
    would push against that bias, an error of ~(kd / kp) a h / 2 = 2.5 um per m/s² (2.5, 1.3,
    0.54 um on X, Y, Z here). The ideal law starts the plant on and compares it with the
    stepped velocity and feeds forward its mean acceleration over the cycle
    (`servo.stepped_velocity`, `servo.held_acceleration`); what is left is nanometres on the
    linear axes (0.1-0.2 % of that bias) and 13 % of it on A (0.25 urad; not traced: the law
    feeds forward the inertia's diagonal only, and A and C are coupled through the table).
    Observed max |e| 2.53e-6, 1.91e-6, 1.10e-6 mm, 2.54e-7, 1.79e-8 rad. Under MuJoCo's
    frictionloss, before the LuGre model, it was 7.2e-3, 8.0e-3, 6.3e-3 mm, 3.7e-5, 6.8e-5
    rad: a quadrant glitch at each reversal, the soft constraint's.
    """
    refs, sim = tracked
    error = np.abs(sim.q - refs.q).max(axis=0)
    h = machine.model.opt.timestep
    amplitude = np.array([100.0, 80.0, 60.0, 0.5, 1.0])  # `sinusoid_refs`
    a_peak = amplitude * (2 * np.pi * np.array([0.5, 0.4, 0.3, 0.2, 0.25])) ** 2
    bias = machine.kd / machine.kp * a_peak * h / 2.0
    assert np.all(error < 0.15 * bias), error / bias
    observed = [2.53e-6, 1.91e-6, 1.10e-6, 2.54e-7, 1.79e-8]
    np.testing.assert_allclose(error, observed, rtol=0.05, atol=0)
    assert not sim.saturated.any()


def test_constant_velocity_is_tracked_exactly(machine):
    # With no acceleration the feed-forward (damping + Coulomb friction) is the model's own loss
    # and semi-implicit Euler is exact: the error is rounding (observed 2.6e-13 mm at 100 mm/s).
    n = 1500
    q = np.tile(POSE, (n, 1))
    qd = np.zeros((n, 5))
    qd[:, 0], qd[:, 4] = 100.0, 0.5
    q[:, 0] += qd[:, 0] * np.arange(n) * DT_S
    q[:, 4] += qd[:, 4] * np.arange(n) * DT_S
    sim = simulate(machine, AxisReferences.from_arrays(q, qd, np.zeros_like(q), DT_S), DT_S)
    np.testing.assert_allclose(sim.q, q, rtol=0, atol=1e-9)


def test_measured_pose_from_the_sites_equals_forward_kinematics(machine, tracked):
    # Sites and our FK are independent computations of the same geometry: float64 agreement.
    _, sim = tracked
    tip_mm, axis = forward_kinematics(machine, sim.q)
    np.testing.assert_allclose(sim.tool_tip_mm, tip_mm, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sim.tool_axis, axis, rtol=0, atol=1e-12)


def test_gravity_compensation_alone_holds_a_tilted_pose(machine):
    # No feedback at all (kp = kd = 0): only the bias-force compensation holds Z (110 kg head)
    # and the tilted A cradle. Observed drift 0 over 1 s; 1e-9 allows for rounding.
    sim = simulate(dataclasses.replace(machine, kp=np.zeros(5), kd=np.zeros(5)), hold_refs(1000))
    np.testing.assert_allclose(sim.q, np.tile(POSE, (1000, 1)), rtol=0, atol=1e-9)
    # The drive holds the weight: the command equals MuJoCo's bias force at the pose.
    data = mujoco.MjData(machine.model)
    data.qpos[list(machine.qpos_adr)] = machine.q_to_si(POSE)
    mujoco.mj_forward(machine.model, data)
    bias = data.qfrc_bias[list(machine.dof_adr)]
    np.testing.assert_allclose(sim.torque[-1], bias, rtol=0, atol=1e-9)
    np.testing.assert_allclose(bias[2], 110.0 * 9.81, rtol=0, atol=1e-9)  # N


def test_saturation_is_clipped_and_counted(machine):
    # X drive limited to 1100 N: the path needs ~1.16 kN at its peak acceleration.
    weak = dataclasses.replace(machine, force_max=np.array([1100.0, 12e3, 15e3, 2500.0, 600.0]))
    refs = sinusoid_refs(machine, 1500)
    sim = simulate(weak, refs, DT_S)
    assert sim.saturation_counts["X"] > 0
    assert sum(sim.saturation_counts.values()) == sim.saturation_counts["X"]
    assert np.abs(sim.torque[:, 0]).max() <= 1100.0
    np.testing.assert_array_equal(sim.saturated[:, 0], np.isclose(np.abs(sim.torque[:, 0]), 1100))


def test_nan_reference_raises_naming_cycle_and_axis_with_partial(machine):
    q = np.tile(POSE, (300, 1))
    q[123, 4] = np.nan
    refs = AxisReferences.from_arrays(q, np.zeros_like(q), np.zeros_like(q), DT_S)
    with pytest.raises(
        CycleError, match=r"cycle 123 .*axis C: the reference is not finite"
    ) as info:
        simulate(machine, refs, DT_S)
    assert (info.value.stage, info.value.cycle, info.value.axis) == ("servo simulation", 123, "C")
    assert str(info.value).endswith(
        "q_ref = nan rad, qd_ref = 0.0 rad/s, qdd_ref = 0.0 rad/s²; expected finite values "
        "(123 samples kept in .partial)"
    )
    partial = info.value.partial
    assert isinstance(partial, SimResult) and len(partial) == 123
    np.testing.assert_allclose(partial.q, q[:123], rtol=0, atol=1e-9)


def test_diverging_servo_raises_with_partial(machine):
    # Gains x10 make the 1 kHz zero-order-hold loop unstable; a 10 um step sets it off.
    refs = hold_refs(600)
    q = np.array(refs.q)
    q[100:, 0] += 0.01
    refs = AxisReferences.from_arrays(q, refs.qd, refs.qdd, DT_S)
    wild = unclamped(machine, kp=machine.kp * 10, kd=machine.kd * 10)
    with pytest.raises(CycleError, match=r"cycle \d+ .*axis X: the tracking error") as info:
        simulate(wild, refs, DT_S)
    assert str(info.value).endswith(
        f"the simulation diverged ({info.value.cycle} samples kept in .partial)"
    )
    partial = info.value.partial
    assert len(partial) == info.value.kept == info.value.cycle
    assert 100 < len(partial) < 600
    assert np.isfinite(partial.q).all()
    np.testing.assert_allclose(partial.q[:100], q[:100], rtol=0, atol=1e-9)


def test_mujoco_instability_raises(machine, tmp_path, monkeypatch):
    # A start velocity beyond MuJoCo's 1e10 bound makes it reset the model in the first step.
    # MuJoCo appends its warning to MUJOCO_LOG.TXT in the working directory: keep it out of ours.
    monkeypatch.chdir(tmp_path)
    n = 100
    qd = np.zeros((n, 5))
    qd[0, 4] = 1e11
    refs = AxisReferences.from_arrays(np.tile(POSE, (n, 1)), qd, np.zeros((n, 5)), DT_S)
    with pytest.raises(
        CycleError, match=r"cycle 0 .*axis C: MuJoCo reported mjWARN_BADQVEL"
    ) as info:
        simulate(machine, refs, DT_S)
    assert (info.value.cycle, info.value.axis, info.value.kept) == (0, "C", 0)


def test_bad_periods_are_named(machine):
    refs = hold_refs(10)
    with pytest.raises(MachineSimError, match=r"not a whole multiple of the model timestep"):
        simulate(machine, AxisReferences.from_arrays(refs.q, refs.qd, refs.qdd, 7e-4), 7e-4)
    with pytest.raises(MachineSimError, match=r"references were computed at dt_s = 0.001"):
        simulate(machine, refs, 2e-3)


def test_result_is_read_only_and_progress_is_reported(machine):
    calls = []
    sim = simulate(machine, hold_refs(2100), progress=lambda i, n: calls.append((i, n)))
    assert calls == [(1000, 2100), (2000, 2100), (2100, 2100)]
    for array in (sim.q, sim.qd, sim.qdd, sim.torque, sim.tool_tip_mm, sim.saturated):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0


def test_indexed_addresses_give_the_same_result_as_views(machine, monkeypatch):
    """Axes' MuJoCo addresses given as index arrays instead of slices (a model whose
    addresses are not consecutive): the loops that index MjData with them give the same
    samples."""
    refs = sinusoid_refs(machine, 300)
    fast = simulate(machine, refs, DT_S)
    monkeypatch.setattr(servo, "_index", np.array)
    slow = simulate(machine, refs, DT_S)
    for name in ("q", "qd", "qdd", "torque", "tool_tip_mm", "tool_axis", "saturated"):
        np.testing.assert_array_equal(getattr(slow, name), getattr(fast, name), err_msg=name)


def test_mujoco_c_steps_this_platform():
    """`mujoco_c` finds MuJoCo's C library and the data's clock here, so the compiled loop is
    the one the other tests run; the view follows ``data.time`` through a step."""
    assert mujoco_c.stepping() is not None
    model = load_machine().model
    data = mujoco.MjData(model)
    clock = mujoco_c.clock_view(data)
    assert clock is not None
    mujoco.mj_step(model, data, 3)
    assert clock[0] == data.time == pytest.approx(3 * model.opt.timestep, rel=1e-12)


def _both_loops(monkeypatch, machine, refs, settings=None):
    """`simulate` with the loops compiled (MuJoCo's steps in C) and stepped from Python:
    [(outcome, progress calls)] for each, the outcome a result or the error it raised."""
    outcomes = []
    extra = {} if settings is None else {"settings": settings}
    for compiled in (True, False):
        monkeypatch.setattr(servo, "_COMPILED_LOOP", compiled)
        calls: list[tuple[int, int]] = []
        try:
            outcome = simulate(
                machine, refs, DT_S, progress=lambda i, n, c=calls: c.append((i, n)), **extra
            )
        except CycleError as error:
            outcome = error
        outcomes.append((outcome, calls))
    return outcomes


def test_the_compiled_loop_gives_the_python_loops_samples(machine, monkeypatch):
    """Every record of the ideal loop, bit for bit, with its drives clipped and not, and its
    progress calls."""
    refs = sinusoid_refs(machine, 2500)
    weak = dataclasses.replace(machine, force_max=np.array([1100.0, 12e3, 15e3, 2500.0, 600.0]))
    for m in (machine, weak):
        (fast, fast_calls), (slow, slow_calls) = _both_loops(monkeypatch, m, refs)
        assert fast_calls == slow_calls == [(1000, 2500), (2000, 2500), (2500, 2500)]
        for name in ("q", "qd", "qdd", "torque", "tool_tip_mm", "tool_axis", "saturated"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert fast.saturated.any()


@pytest.mark.parametrize("mechanics", ["rigid", "two-mass with backlash"])
def test_the_compiled_cascade_gives_the_python_cascades_samples(machine, monkeypatch, mechanics):
    """The cascade with 1 µm counts, a filtered velocity estimate, delays of 1 and 2 cycles
    and (one case) a two-mass X with backlash: compiled blocks and the Python cycles record
    the same samples bit for bit, with the same progress."""
    from machine_sim.control.sensing import ServoSettings

    compliant = mechanics != "rigid"
    settings = ServoSettings(
        structure="cascade",
        resolution=np.array([1e-3, 1e-3, 1e-3, 1e-5, 1e-5]),
        velocity_filter_hz=800.0,
        delay_cycles=np.array([1, 1, 2, 1, 2]),
        resonance_hz=np.array([150.0 if compliant else 0.0, 0, 0, 0, 0]),
        backlash=np.array([0.005 if compliant else 0.0, 0, 0, 0, 0]),
    )
    refs = sinusoid_refs(machine, 2200)
    (fast, fast_calls), (slow, slow_calls) = _both_loops(monkeypatch, machine, refs, settings)
    assert fast_calls == slow_calls == [(1000, 2200), (2000, 2200), (2200, 2200)]
    for name in ("q", "qd", "qdd", "torque", "tool_tip_mm", "tool_axis", "qd_sensed"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)


def test_the_loop_steps_in_c_only_while_mujocos_memory_leaves_room(machine, monkeypatch):
    """MuJoCo's fatal errors would end the process inside a compiled loop, so the blocks step
    in C only after a first block from Python, and only while the arena and stack have used
    at most `_C_STEPPING_MEMORY_SHARE` of the data's memory; the samples are the same."""
    refs = sinusoid_refs(machine, 400)
    starts: list[int] = []
    # Under LuGre friction (the packaged machines') the blocks are `ideal_friction_block`.
    name = "ideal_friction_block" if machine.friction_model == "lugre" else "ideal_block"
    compiled_block = getattr(servo, name)

    def counted(steps, addresses, clock, cycles, *rest):
        starts.append(cycles[0])
        return compiled_block(steps, addresses, clock, cycles, *rest)

    monkeypatch.setattr(servo, name, counted)
    roomy = simulate(machine, refs, DT_S)
    assert starts and min(starts) == servo._CHECK_EVERY + 1  # the first block from Python
    starts.clear()
    monkeypatch.setattr(servo, "_C_STEPPING_MEMORY_SHARE", 0.0)  # no room: Python throughout
    tight = simulate(machine, refs, DT_S)
    assert starts == []
    for name in ("q", "qd", "qdd", "torque", "tool_tip_mm"):
        np.testing.assert_array_equal(getattr(roomy, name), getattr(tight, name), err_msg=name)


def test_the_compiled_sensed_loop_gives_the_python_loops_samples(machine, monkeypatch):
    """The ideal law on a sensed state (counts, a filtered estimate, delays; gravity not fed
    forward): compiled blocks and the Python cycles record the same samples bit for bit."""
    from machine_sim.control.sensing import ServoSettings

    settings = ServoSettings(
        resolution=np.array([1e-3, 1e-3, 1e-3, 1e-5, 1e-5]),
        velocity_filter_hz=800.0,
        delay_cycles=np.array([1, 1, 2, 1, 2]),
        gravity_feed_forward=False,
    )
    refs = sinusoid_refs(machine, 2200)
    (fast, _), (slow, _) = _both_loops(monkeypatch, machine, refs, settings)
    for name in ("q", "qd", "qdd", "torque", "tool_tip_mm", "tool_axis", "qd_sensed"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)


def test_the_compiled_loop_stops_where_the_python_loop_does(machine, tmp_path, monkeypatch):
    """MuJoCo's reset (seen on the clock) and a diverging servo stop both loops at the same
    cycle, with the same message and partial samples."""
    monkeypatch.chdir(tmp_path)  # MuJoCo's MUJOCO_LOG.TXT
    n = 100
    qd = np.zeros((n, 5))
    qd[0, 4] = 1e11
    blown = AxisReferences.from_arrays(np.tile(POSE, (n, 1)), qd, np.zeros((n, 5)), DT_S)
    held = hold_refs(600)
    q = np.array(held.q)
    q[100:, 0] += 0.01
    stepped = AxisReferences.from_arrays(q, held.qd, held.qdd, DT_S)
    wild = unclamped(machine, kp=machine.kp * 10, kd=machine.kd * 10)
    for m, refs in ((machine, blown), (wild, stepped)):
        (fast, _), (slow, _) = _both_loops(monkeypatch, m, refs)
        assert isinstance(fast, CycleError) and isinstance(slow, CycleError)
        assert (str(fast), fast.cycle, fast.kept) == (str(slow), slow.cycle, slow.kept)
        np.testing.assert_array_equal(fast.partial.q, slow.partial.q)


def test_the_run_benchmark_attributes_a_run_to_its_stages() -> None:
    """`bench.run_stages` on a short scenario: every stage is found and took time, and the
    stages together are no more than the run itself."""
    from pathlib import Path

    from machine_sim.bench.run_stages import STAGES, stage_breakdown
    from machine_sim.scenario import load_scenario

    scenario = Path(__file__).parents[1] / "scenarios" / "pole_pass.toml"
    figures = stage_breakdown(load_scenario(scenario))
    seconds = figures["seconds"]
    assert set(seconds) == set(STAGES)
    for stage in ("feed timing and schedule", "jerk limits (ruckig)", "servo simulation (MuJoCo)"):
        assert seconds[stage] > 0.0, stage
    assert 0.0 < sum(seconds.values()) <= figures["run_s"] * (1 + 1e-9)


def test_the_run_benchmarks_floor_replays_the_runs_own_steps() -> None:
    """`bench.run_floor.rollout_replay`: ``mujoco.rollout`` of a run's drive commands from its
    first state retraces its simulated axes (to the round-off of the effort fractions it
    reads them back from), so the floor times the same physics steps. On MuJoCo's friction
    (``friction_model = "mujoco"``): LuGre's force and its exact feed-forward change every
    substep, which a replay of held commands cannot retrace."""
    from pathlib import Path

    from machine_sim.bench.run_floor import rollout_replay
    from machine_sim.run import run_scenario
    from machine_sim.scenario import load_scenario

    scenario = load_scenario(Path(__file__).parents[1] / "scenarios" / "pole_pass.toml")
    machine = dataclasses.replace(load_machine(), friction_model="mujoco")
    result = run_scenario(scenario, machine=machine)
    seconds, departure = rollout_replay(machine, result, repeats=1)
    assert seconds > 0.0
    assert departure <= 1e-9  # mm and rad
