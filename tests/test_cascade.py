"""The cascade servo (`machine_sim.control.cascade`) against the loops its gains set, and its
drive mechanics: the two-mass resonance and backlash; and the friction law it feeds forward."""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np
import pytest

from machine_sim.control.friction import slip_velocity
from machine_sim.control.jerk_limit import AxisReferences
from machine_sim.control.sensing import ServoSettings
from machine_sim.control.servo import simulate
from machine_sim.errors import MachineSimError
from machine_sim.machine.model import MODEL_NAMES, Machine, load_machine

DT_S = 1e-3
T_STEP_S = 0.05
NO_FF = {
    "velocity_feed_forward": np.zeros(5),
    "acceleration_feed_forward": np.zeros(5),
    "friction_feed_forward": 0.0,
}


def _frictionless(name: str = "trunnion_ac") -> Machine:
    """The machine without friction: MuJoCo's joints (``friction_model = "mujoco"``, so the
    MJCF damping stays the viscous term) with their ``frictionloss`` at 0."""
    machine = load_machine(name)
    model = copy.deepcopy(machine.model)
    model.dof_frictionloss[:] = 0.0
    return dataclasses.replace(machine, model=model, friction_model="mujoco")


def _mid(machine: Machine) -> np.ndarray:
    q0 = np.zeros(5)
    q0[:3] = 0.5 * (machine.travel_min[:3] + machine.travel_max[:3])
    return q0


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """The first time ``y`` reaches ``level``, linearly interpolated between samples."""
    k = int(np.argmax(y >= level))
    return float(t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_the_position_loop_is_first_order_at_kv(name: str) -> None:
    """A position step with no feed-forward and a P velocity loop 15 times faster: the axis
    follows 1 - exp(-Kv t), time constant 1/Kv within 10 % and no overshoot (1 %)."""
    machine = _frictionless(name)
    kv = np.array([30.0, 40.0, 50.0, 25.0, 35.0])
    settings = ServoSettings(
        structure="cascade", position_gain_per_s=kv, velocity_integral_hz=np.zeros(5), **NO_FF
    )
    n, q0 = 400, _mid(machine)
    t = np.arange(n) * DT_S
    for k in range(5):
        q = np.tile(q0, (n, 1))
        size = 0.01 if machine.is_linear[k] else 1e-4
        q[t >= T_STEP_S, k] += size
        still = np.zeros_like(q)
        sim = simulate(
            machine, AxisReferences.from_arrays(q, still, still, DT_S), DT_S, settings=settings
        )
        y = (sim.q[:, k] - q0[k]) / size
        tau = _crossing(t, y, 1.0 - np.exp(-1.0)) - T_STEP_S
        assert tau == pytest.approx(1.0 / kv[k], rel=0.10), machine.axis_names[k]
        assert y.max() < 1.01


def test_the_velocity_loop_has_the_bandwidth_set() -> None:
    """A velocity step (position loop all but open, full velocity feed-forward): the axis's
    velocity follows 1 - exp(-2 pi f_v t) of the P velocity loop, within 10 %."""
    machine = _frictionless()
    f_v = 20.0
    settings = ServoSettings(
        structure="cascade",
        position_gain_per_s=np.full(5, 1e-6),
        velocity_bandwidth_hz=np.full(5, f_v),
        velocity_integral_hz=np.zeros(5),
        velocity_feed_forward=np.ones(5),
        acceleration_feed_forward=np.zeros(5),
        friction_feed_forward=0.0,
    )
    n, q0 = 200, _mid(machine)
    t = np.arange(n) * DT_S
    for k in range(5):
        speed = 10.0 if machine.is_linear[k] else 0.05  # mm/s, rad/s
        qd = np.zeros((n, 5))
        qd[t >= T_STEP_S, k] = speed
        q = q0 + np.cumsum(qd, axis=0) * DT_S
        sim = simulate(
            machine,
            AxisReferences.from_arrays(q, qd, np.zeros_like(q), DT_S),
            DT_S,
            settings=settings,
        )
        y = sim.qd[:, k] / speed
        tau = _crossing(t, y, 1.0 - np.exp(-1.0)) - T_STEP_S
        assert tau == pytest.approx(1.0 / (2.0 * np.pi * f_v), rel=0.10), machine.axis_names[k]


def test_a_two_mass_drive_rings_at_its_resonance() -> None:
    """X on a two-mass drive at 50 Hz with a slow loop (5 Hz): after a step of the command the
    axis body rings against the motor at about the resonance (10 %): the peak of its
    acceleration's spectrum above the loop's own band (20 Hz)."""
    machine = _frictionless()
    f_r = 50.0
    settings = ServoSettings(
        structure="cascade",
        velocity_bandwidth_hz=np.full(5, 5.0),
        velocity_integral_hz=np.zeros(5),
        resonance_hz=np.array([f_r, 0.0, 0.0, 0.0, 0.0]),
        resonance_damping_ratio=0.02,
        **NO_FF,
    )
    n, q0 = 1000, _mid(machine)
    t = np.arange(n) * DT_S
    q = np.tile(q0, (n, 1))
    q[t >= T_STEP_S, 0] += 0.05
    still = np.zeros_like(q)
    sim = simulate(
        machine, AxisReferences.from_arrays(q, still, still, DT_S), DT_S, settings=settings
    )
    accel = sim.qdd[t > T_STEP_S, 0]
    spectrum = np.abs(np.fft.rfft(accel - accel.mean()))
    freq = np.fft.rfftfreq(accel.size, DT_S)
    above = freq > 20.0
    assert freq[above][np.argmax(spectrum[above])] == pytest.approx(f_r, rel=0.10)


def test_the_ideal_limit_of_a_stiff_two_mass_drive_is_the_rigid_one() -> None:
    """The two-mass model conserves the axis's inertia (the armature moves to the motor): a stiff
    transmission (200 Hz) tracks a smooth move like the rigid drive, within 1 um."""
    machine = load_machine()
    n, q0 = 800, _mid(machine)
    t = np.arange(n) * DT_S
    s = np.clip((t - 0.1) / 0.5, 0.0, 1.0)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5  # a quintic rest-to-rest move of 20 mm on X
    q = np.tile(q0, (n, 1))
    q[:, 0] += 20.0 * shape
    qd = np.gradient(q, DT_S, axis=0)
    qdd = np.gradient(qd, DT_S, axis=0)
    refs = AxisReferences.from_arrays(q, qd, qdd, DT_S)
    rigid = simulate(machine, refs, DT_S, settings=ServoSettings(structure="cascade"))
    stiff = ServoSettings(structure="cascade", resonance_hz=np.array([200.0, 0, 0, 0, 0]))
    compliant = simulate(machine, refs, DT_S, settings=stiff)
    np.testing.assert_allclose(compliant.q[:, 0], rigid.q[:, 0], rtol=0, atol=1e-3)


def test_backlash_is_lost_motion_at_a_reversal() -> None:
    """A reversal of X with backlash b: the motor crosses the gap before the axis body moves,
    so the body lags the reference by more than without backlash, while it reverses."""
    machine = load_machine()
    n, q0 = 1200, _mid(machine)
    t = np.arange(n) * DT_S
    q = np.tile(q0, (n, 1))
    q[:, 0] += 2.0 * np.sin(2 * np.pi * 1.0 * t)  # reverses at 0.25, 0.75 s
    qd = np.gradient(q, DT_S, axis=0)
    refs = AxisReferences.from_arrays(q, qd, np.gradient(qd, DT_S, axis=0), DT_S)
    lag = {}
    for gap in (0.0, 0.02):
        settings = ServoSettings(
            structure="cascade",
            resonance_hz=np.array([150.0, 0, 0, 0, 0]),
            backlash=np.array([gap, 0, 0, 0, 0]),
        )
        sim = simulate(machine, refs, DT_S, settings=settings)
        near = np.abs(t - 0.75) < 0.05
        lag[gap] = float(np.abs(q[near, 0] - sim.q[near, 0]).max())
    assert lag[0.02] > 3.0 * lag[0.0]
    assert lag[0.02] > 1e-3  # mm: lost motion shows


def test_the_cascade_refuses_a_bandwidth_its_sampling_cannot_resolve() -> None:
    machine = load_machine()
    refs = AxisReferences.from_arrays(np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((3, 5)), DT_S)
    settings = ServoSettings(structure="cascade", velocity_bandwidth_hz=np.full(5, 400.0))
    with pytest.raises(MachineSimError, match=r"velocity_bandwidth_hz = 400 on axis X.*200 Hz"):
        simulate(machine, refs, DT_S, settings=settings)


@pytest.mark.parametrize("axis", [0, 3])
def test_the_friction_law_is_the_creep_of_the_simulated_joint(axis: int) -> None:
    """Below the friction force MuJoCo's friction loss is a stiff damper: a constant force F
    (gravity held) creeps the axis at F / (c + damping), c = frictionloss / v_slip."""
    machine = load_machine()
    model, dof = machine.model, machine.dof_adr[axis]
    data = mujoco.MjData(model)
    data.qpos[list(machine.qpos_adr)] = machine.q_to_si(_mid(machine))
    force = 0.5 * model.dof_frictionloss[dof]
    for _ in range(4000):
        mujoco.mj_step1(model, data)
        ctrl = data.qfrc_bias[list(machine.dof_adr)].copy()
        ctrl[axis] += force
        data.ctrl[list(machine.actuator_ids)] = ctrl
        mujoco.mj_step2(model, data)
    v_slip = slip_velocity(model, np.array([dof]))[0]
    c = model.dof_frictionloss[dof] / v_slip + model.dof_damping[dof]
    assert data.qvel[dof] == pytest.approx(force / c, rel=0.01)
