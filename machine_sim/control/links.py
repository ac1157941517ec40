"""Link moves between passes: retract along the spindle, move above the next start, approach.

Each leg is a time-optimal jerk-limited point-to-point move planned offline by ruckig (no
intermediate positions: in the community build those are planned by a cloud server).
"""

from __future__ import annotations

import numpy as np
import ruckig

from machine_sim.errors import SimulationError
from machine_sim.machine.model import Machine

__all__ = ["link_move"]


def link_move(
    machine: Machine,
    q_from: np.ndarray,
    q_to: np.ndarray,
    retract_mm: float,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Retract along the spindle (+Z), move to above the next start, approach: each leg a
    time-optimal jerk-limited point-to-point move (ruckig offline, no intermediate positions)."""
    up = np.array([0.0, 0.0, retract_mm, 0.0, 0.0])
    legs = [(q_from, q_from + up), (q_from + up, q_to + up), (q_to + up, q_to)]
    si = machine.q_to_si(np.ones(5))
    otg = ruckig.Ruckig(5)
    out_q: list[np.ndarray] = []
    out_qd: list[np.ndarray] = []
    out_qdd: list[np.ndarray] = []
    for a, b in legs:
        inp = ruckig.InputParameter(5)
        inp.current_position = list(machine.q_to_si(a))
        inp.target_position = list(machine.q_to_si(b))
        inp.max_velocity = list(machine.q_to_si(machine.velocity_max))
        inp.max_acceleration = list(machine.q_to_si(machine.acceleration_max))
        inp.max_jerk = list(machine.q_to_si(machine.jerk_max))
        traj = ruckig.Trajectory(5)
        result = otg.calculate(inp, traj)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise SimulationError(f"link move: ruckig could not plan it ({result})")
        times = np.arange(1, int(np.ceil(traj.duration / dt_s)) + 1) * dt_s
        times = np.minimum(times, traj.duration)
        samples = [traj.at_time(float(t)) for t in times]
        for k, buf in enumerate((out_q, out_qd, out_qdd)):
            buf.append(np.array([s[k] for s in samples]) / si)
    return np.concatenate(out_q), np.concatenate(out_qd), np.concatenate(out_qdd)
