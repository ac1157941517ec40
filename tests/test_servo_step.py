"""Step response of every axis's servo against the second-order loop its gains set.

Per axis (frictionless copy of the model, so that stiction does not hold a 10 um step), a
reference step with no feed-forward is followed by m ë + (kd + c) ė + kp e = 0: natural
frequency sqrt(kp / m) (25 Hz as tuned), damping ratio (kd + c) / (2 sqrt(kp m)) with c the
joint's viscous damping and m its inertia at the pose (armature included). The zero-order hold
of the 1 kHz loop and the integrator leave the simulated response within 5 % of the step of
that model (measured 4.3 %), and its 10-90 % rise time within 10 %."""

from __future__ import annotations

import copy
import dataclasses

import mujoco
import numpy as np
import pytest

from machine_sim.control.jerk_limit import AxisReferences
from machine_sim.control.servo import simulate
from machine_sim.machine.model import MODEL_NAMES, load_machine

DT_S = 1e-3
N = 400
T_STEP_S = 0.05


def _rise_time(t: np.ndarray, y: np.ndarray) -> float:
    return float(t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)])


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_every_axis_steps_as_its_gains_say(name: str) -> None:
    machine = load_machine(name)
    model = copy.deepcopy(machine.model)
    model.dof_frictionloss[:] = 0.0
    machine = dataclasses.replace(machine, model=model)
    # Mid-travel on the linear axes (a step from a travel limit would hit it), rotary at 0.
    q0 = np.zeros(5)
    q0[:3] = 0.5 * (machine.travel_min[:3] + machine.travel_max[:3])
    data = mujoco.MjData(model)
    data.qpos[list(machine.qpos_adr)] = machine.q_to_si(q0)
    mujoco.mj_forward(model, data)
    inertia = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, inertia)
    t = np.arange(N) * DT_S
    for k in range(5):
        q = np.tile(q0, (N, 1))
        size = 0.01 if machine.is_linear[k] else 1e-4  # mm or rad
        q[t >= T_STEP_S, k] += size
        still = np.zeros_like(q)
        sim = simulate(machine, AxisReferences.from_arrays(q, still, still, DT_S), DT_S)
        y = (sim.q[:, k] - q0[k]) / size
        dof = machine.dof_adr[k]
        si = machine.si_per_unit[k]
        m, kp, kd = inertia[dof, dof], machine.kp[k] / si, machine.kd[k] / si
        zeta = (kd + model.dof_damping[dof]) / (2.0 * np.sqrt(kp * m))
        wn = np.sqrt(kp / m)
        assert wn / (2 * np.pi) == pytest.approx(25.0, rel=0.01)  # as the limits file tunes
        tau = np.clip(t - T_STEP_S, 0.0, None)
        wd = wn * np.sqrt(1.0 - zeta**2)
        model_y = np.where(
            t >= T_STEP_S,
            1.0 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta * wn / wd * np.sin(wd * tau)),
            0.0,
        )
        assert np.abs(y - model_y).max() < 0.05, (name, machine.axis_names[k])
        assert _rise_time(t, y) == pytest.approx(_rise_time(t, model_y), rel=0.10)
        assert y.max() - 1.0 < 0.03  # damping ratio ~0.8: at most a few per cent overshoot


def test_a_force_at_the_tool_tip_deflects_each_linear_axis_by_force_over_kp() -> None:
    """A PD servo without integral action holds a constant force F with an error F / kp: the
    static stiffness of each linear axis is its position gain (frictionless model, at rest)."""
    from machine_sim.control.sensing import ServoSettings

    machine = load_machine()
    model = copy.deepcopy(machine.model)
    model.dof_frictionloss[:] = 0.0
    machine = dataclasses.replace(machine, model=model)
    q0 = np.zeros(5)
    q0[:3] = 0.5 * (machine.travel_min[:3] + machine.travel_max[:3])
    q = np.tile(q0, (600, 1))
    still = np.zeros_like(q)
    refs = AxisReferences.from_arrays(q, still, still, DT_S)
    for k in range(3):
        force = np.zeros(3)
        force[k] = 100.0  # N, along the machine axis
        sim = simulate(machine, refs, DT_S, settings=ServoSettings(disturbance_n=force))
        deflection = sim.q[-1, k] - q0[k]  # mm, settled after 0.6 s at 25 Hz
        assert deflection == pytest.approx(100.0 / machine.kp[k], rel=0.02), machine.axis_names[k]
