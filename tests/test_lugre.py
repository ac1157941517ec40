"""Tests of machine_sim.control.lugre: the LuGre friction of a feed drive, applied as a force in
MuJoCo's physics substeps. A friction-only slide (one body on one slide joint, a force motor,
no frictionloss, no damping) is driven here, and its friction is measured from the dynamics
(drive force minus mass times acceleration), not read back from the model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from machine_sim.control.lugre import Friction, friction_substep, lugre_step, steady_force
from machine_sim.machine.friction_params import FrictionParams

MASS_KG = 645.0
H_S = 5e-4  # the packaged machines' physics step
FC_N, FS_N, VS_M_S = 150.0, 180.0, 1e-3  # trunnion_ac's X (models/trunnion_ac.toml)
SIGMA0_N_M = 1.5e8
SIGMA1_N_S_M = 2.0 * np.sqrt(SIGMA0_N_M * MASS_KG)  # critical bristle damping

_SLIDE = f"""
<mujoco>
  <option timestep="{H_S}" gravity="0 0 0" integrator="implicitfast"/>
  <worldbody>
    <body name="carriage">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.1" mass="{MASS_KG}"/>
    </body>
  </worldbody>
  <actuator><motor joint="x" gear="1"/></actuator>
</mujoco>
"""


def _slide() -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(_SLIDE)
    return model, mujoco.MjData(model)


def _params() -> FrictionParams:
    """One axis's LuGre parameters in the first of five columns; the other four without
    friction (every level 0)."""

    def col(value: float) -> np.ndarray:
        return np.r_[value, np.zeros(4)]

    return FrictionParams(
        coulomb=col(FC_N),
        static=col(FS_N),
        stribeck_velocity=np.r_[VS_M_S, np.ones(4)],
        stiffness=col(SIGMA0_N_M),
        damping=col(SIGMA1_N_S_M),
        viscous=np.zeros(5),
        given=np.ones(5, dtype=bool),
    )


def _friction(model: mujoco.MjModel, v0_m_s: float) -> tuple[Friction, tuple]:
    zeros = np.zeros(5)
    friction = Friction(
        _params(), model.nv, H_S, np.r_[v0_m_s, np.zeros(4)], zeros, (zeros, zeros, False), True
    )
    # Axis 0 is the slide's dof and actuator; the idle four point at it too (no force).
    index = (np.zeros(5, dtype=np.int64), np.zeros(5, dtype=np.int64))
    return friction, index


def _stribeck_n(v_m_s: np.ndarray) -> np.ndarray:
    """Canudas de Wit et al. (1995) eq. (4), here without viscous friction, written anew."""
    return (FC_N + (FS_N - FC_N) * np.exp(-((v_m_s / VS_M_S) ** 2))) * np.sign(v_m_s)


def test_steady_sliding_force_is_the_stribeck_curve() -> None:
    v = np.linspace(-6e-3, 6e-3, 121)
    np.testing.assert_allclose(
        steady_force(_params(), np.stack([v] + [np.ones_like(v)] * 4, -1))[:, 0],
        _stribeck_n(v),
        rtol=1e-12,
        atol=0,
    )


def test_a_slow_velocity_ramp_through_zero_traces_the_stribeck_curve() -> None:
    """The slide follows a velocity ramp of -6 -> +6 mm/s over 12 s (a stiff velocity loop
    computed here, plus the ramp's m a). Where the slide slides (|v| >= 0.3 vs, the bristle's
    time constant g / (σ0 |v|) then at most 3.3 ms), its friction, measured as drive force
    minus m qacc, is the Stribeck curve within 2 % (of the curve's value there)."""
    model, data = _slide()
    duration_s, v_lo, v_hi = 12.0, -6e-3, 6e-3
    accel = (v_hi - v_lo) / duration_s
    friction, index = _friction(model, v_lo)
    data.qvel[0] = v_lo
    gain = MASS_KG * 2.0 * np.pi * 40.0  # a 40 Hz velocity loop (N per m/s)
    n = int(duration_s / H_S)
    v_rec, f_rec = np.empty(n), np.empty(n)
    for i in range(n):
        v_ref = v_lo + accel * i * H_S
        mujoco.mj_step1(model, data)
        # The loop compensates the friction it measured last step, as a velocity loop's
        # integral would: the slide then tracks the ramp closely through the Stribeck dip.
        last = f_rec[i - 1] if i else _stribeck_n(np.array(v_lo))
        drive = gain * (v_ref - data.qvel[0]) + MASS_KG * accel + last
        data.ctrl[0] = drive
        friction_substep(friction.args, data.qvel, data.qfrc_applied, data.ctrl, index)
        v_rec[i] = data.qvel[0]
        mujoco.mj_step2(model, data)
        f_rec[i] = drive - MASS_KG * data.qacc[0]  # the friction, from the dynamics
    sliding = np.abs(v_rec) >= 0.3 * VS_M_S
    assert sliding.sum() > 0.8 * n and (~sliding).sum() > 100  # it crossed zero
    expected = _stribeck_n(v_rec[sliding])
    np.testing.assert_allclose(f_rec[sliding], expected, rtol=0.02, atol=0)
    # And it passes the static peak: the largest friction force is above Coulomb's.
    assert np.max(np.abs(f_rec)) > FC_N + 0.9 * (FS_N - FC_N)


def _hold_force(model, data, friction, index, force_n: float, seconds: float) -> np.ndarray:
    """Hold ``force_n`` on the slide (qfrc_applied, as a disturbance is held) for ``seconds``;
    the positions (m)."""
    friction.held[0] = force_n
    n = int(seconds / H_S)
    x = np.empty(n)
    for i in range(n):
        mujoco.mj_step1(model, data)
        friction_substep(friction.args, data.qvel, data.qfrc_applied, data.ctrl, index)
        mujoco.mj_step2(model, data)
        x[i] = data.qpos[0]
    return x


@pytest.mark.parametrize("force_fraction", [0.02, 0.05])
def test_presliding_moves_by_force_over_sigma0_and_springs_back(force_fraction: float) -> None:
    """A force well below static friction, held on the slide at rest, deflects the bristle:
    the slide moves by F / σ0 (within 5 %) and stays; released, it springs back to within
    10 % of that deflection of where it started (the LuGre bristle's hysteresis, second order
    in F / Fs, keeps a little)."""
    model, data = _slide()
    friction, index = _friction(model, 0.0)
    force = force_fraction * FS_N
    x = _hold_force(model, data, friction, index, force, 0.2)
    deflection = force / SIGMA0_N_M  # 0.024 and 0.06 µm
    assert x[-1] == pytest.approx(deflection, rel=0.05)
    assert np.ptp(x[-40:]) < 1e-3 * deflection  # at rest: stuck, not creeping
    back = _hold_force(model, data, friction, index, 0.0, 0.2)
    assert abs(back[-1]) < 0.1 * deflection
    assert np.ptp(back[-40:]) < 1e-3 * deflection


def test_a_force_above_static_friction_breaks_away() -> None:
    """Above Fs there is no rest: the slide accelerates at about (F - Fc) / m once sliding."""
    model, data = _slide()
    friction, index = _friction(model, 0.0)
    x = _hold_force(model, data, friction, index, 1.5 * FS_N, 0.2)
    assert x[-1] > 1e-3  # far beyond any bristle deflection (1 µm)


def test_the_exact_step_never_overshoots_the_sliding_bristle() -> None:
    """`lugre_step` at a sliding velocity from rest: the bristle rises to g(v) / σ0 and not
    beyond, even over a step 100 times the bristle's time constant."""
    p = np.ascontiguousarray(
        np.stack((_params().coulomb, _params().static, _params().stribeck_velocity,
                  _params().stiffness, _params().damping)),
        dtype=float,
    )  # fmt: skip
    z = np.zeros(5)
    v = 0.1  # m/s: g / (σ0 v) = 1e-5 s
    for _ in range(20):
        lugre_step(p, 0, z, v, 1e-3)
        assert 0.0 < z[0] <= FC_N / SIGMA0_N_M * (1 + 1e-12)
    assert z[0] == pytest.approx(FC_N / SIGMA0_N_M, rel=1e-9)
