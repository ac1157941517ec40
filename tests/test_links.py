"""Tests of machine_sim.control.links: retract, move above the next start, approach."""

from __future__ import annotations

import numpy as np
import pytest
import ruckig

from machine_sim.control import links
from machine_sim.control.links import link_move
from machine_sim.errors import MachineSimError, PoseInputError, SimulationError
from machine_sim.machine.model import load_machine

DT_S = 1e-3
Q_FROM = np.array([0.0, 0.0, -200.0, 0.1, 0.2])  # mm, rad
Q_TO = np.array([10.0, 0.0, -200.0, 0.1, 0.3])


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def test_a_link_rises_moves_and_lands_within_the_limits(machine):
    q, qd, qdd = link_move(machine, Q_FROM, Q_TO, 5.0, DT_S)
    assert q.shape == qd.shape == qdd.shape and q.shape[1] == 5
    np.testing.assert_allclose(q[-1], Q_TO, rtol=0, atol=1e-9)  # ends on the next start
    np.testing.assert_allclose(qd[-1], 0.0, rtol=0, atol=1e-9)  # at rest
    np.testing.assert_allclose(q[:, 2].max(), Q_FROM[2] + 5.0, rtol=0, atol=1e-9)
    # ruckig's profiles keep the limits to its own slack (1e-12 SI = 1e-9 mm/s).
    assert np.all(np.abs(qd) <= machine.velocity_max * (1 + 1e-9) + 1e-9)
    assert np.all(np.abs(qdd) <= machine.acceleration_max * (1 + 1e-9) + 1e-9)


@pytest.mark.parametrize("retract_mm", [np.inf, -np.inf, np.nan])
def test_a_retract_that_is_not_finite_is_refused(machine, retract_mm):
    with pytest.raises(MachineSimError, match=r"link move: retract_mm = .*expected a finite"):
        link_move(machine, Q_FROM, Q_TO, retract_mm, DT_S)


def test_axis_values_that_are_not_finite_are_named(machine):
    q_to = Q_TO.copy()
    q_to[3] = np.nan
    with pytest.raises(PoseInputError, match=r"link move: q_to: axis A = nan rad; expected fin"):
        link_move(machine, Q_FROM, q_to, 5.0, DT_S)
    with pytest.raises(PoseInputError, match=r"q_from: shape \(3,\); expected \(5,\)"):
        link_move(machine, Q_FROM[:3], Q_TO, 5.0, DT_S)
    with pytest.raises(MachineSimError, match=r"dt_s = 0: expected a finite servo period"):
        link_move(machine, Q_FROM, Q_TO, 5.0, 0)


def test_a_retract_too_long_for_ruckig_names_the_leg_and_axis(machine):
    # 1e9 mm = 1e6 m: ruckig returns -101 (ErrorTrajectoryDuration), a code its Python enum
    # does not name; the retract moves Z alone, so Z is the axis.
    with pytest.raises(SimulationError) as info:
        link_move(machine, Q_FROM, Q_TO, 1e9, DT_S)
    text = str(info.value)
    assert text.startswith(
        "link move: leg 1 of 3 (retract), axis Z: ruckig returned result -101, "
        "ErrorTrajectoryDuration"
    ), text
    assert "\n  from X = 0 mm, Y = 0 mm, Z = -200 mm, A = 0.1 rad, C = 0.2 rad\n" in text


_RUCKIG = ruckig.Ruckig


class _FailingRuckig:
    """A `ruckig.Ruckig` stand-in whose second plan (leg 2) raises or returns an error."""

    raise_error = True

    def __init__(self, dofs, *dt_s):
        self._otg = _RUCKIG(dofs, *dt_s)
        self._calls = 0

    def calculate(self, inp, traj):
        self._calls += 1
        if self._calls == 2:
            if self.raise_error:
                raise ruckig.RuckigError("\n[ruckig] target velocity 9 of DoF 3 exceeds its limit")
            return ruckig.Result.ErrorExecutionTimeCalculation
        return self._otg.calculate(inp, traj)


@pytest.mark.parametrize(
    ("raise_error", "what"),
    [
        (True, ", axis A: ruckig raised: target velocity 9 of axis A exceeds its limit"),
        # Leg 2 moves X and C: without a DoF from ruckig no single axis is named.
        (False, ": ruckig returned ErrorExecutionTimeCalculation"),
    ],
)
def test_a_ruckig_failure_names_the_leg(machine, monkeypatch, raise_error, what):
    monkeypatch.setattr(links.ruckig, "Ruckig", _FailingRuckig)
    monkeypatch.setattr(_FailingRuckig, "raise_error", raise_error)
    with pytest.raises(SimulationError) as info:
        link_move(machine, Q_FROM, Q_TO, 5.0, DT_S)
    head = str(info.value).splitlines()[0]
    assert head == f"link move: leg 2 of 3 (move above the next start){what}"
