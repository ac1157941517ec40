"""Rapids at the machine's rapid rate: a move straight in joint space, timed by the joints'
limits alone, as a controller runs G0.

LinuxCNC's G-code reference (G0, "Rapid Move") moves all axes at once so that they arrive
together, each within its own maximum velocity and acceleration; no programmed feed applies.
Straight in joint space, the move is q(σ) = q0 + σ q' with q' constant, so each axis's
velocity, acceleration and jerk are q'_k σ̇, q'_k σ̈ and q'_k σ⃛: the joint limits become one
set of limits on the path parameter,

    σ̇ ≤ min_k V_k / |q'_k|,   |σ̈| ≤ min_k A_k / |q'_k|,   |σ⃛| ≤ min_k J_k / |q'_k|,

and the time-optimal rest-to-rest motion under them is the one-dimensional jerk-limited
profile (up to seven phases of constant jerk). ruckig plans it offline (one degree of freedom,
no intermediate positions), with its duration a whole number of servo cycles (``Discrete``),
so that the last servo sample lands on the move's end at rest.

The earlier schedule capped a rapid's tip speed at its chord over the programmed time; with C
turning, the tip's path is many times the chord, and a 301.5° C turn of a real program ran at
16 % of C's velocity limit (issue 23).
"""

from __future__ import annotations

import numpy as np
import ruckig

from machine_sim.control._ruckig import OK_RESULTS, describe_exception, describe_result
from machine_sim.errors import SimulationError

__all__ = ["RAPID_LIMIT_FRACTION", "joint_straight", "rapid_sigma"]

# Planned at this fraction of each limit: the servo samples' finite differences and the
# command spline through them then stay within the limits (the same margin as the link moves,
# `machine_sim.control.links`); the move takes 0.1 % longer at most.
RAPID_LIMIT_FRACTION = 0.999
# A segment is straight in joint space when no fine node leaves the chord between its ends by
# more than this (mm or rad): rounding of a linear interpolation.
_STRAIGHT = 1e-9
# The profile's velocity averaged over this many cycles: the cubic spline through samples of
# a profile whose jerk steps (ruckig's phases) rings, and its per-cycle jerk overshoots the
# profile's by up to 21 %; averaged over 6 cycles, by 1.5 % (measured on 30 seeded rapids of
# trunnion_ac), which the planner's lowering of the jerk then takes back. It adds 5 cycles.
_AVERAGE_CYCLES = 6
# A rapid that moves no axis by more than this (mm or rad) in all is a zero-length rapid: one
# servo step covers its σ.
_STILL = 1e-12


def joint_straight(q: np.ndarray) -> bool:
    """True when the axis values ``(N, 5)`` of a segment's fine nodes, evenly spaced in σ, lie
    on the straight line between its ends."""
    w = np.linspace(0.0, 1.0, len(q))[:, None]
    chord = (1.0 - w) * q[0] + w * q[-1]
    return bool(np.max(np.abs(q - chord)) <= _STRAIGHT)


def _profile_position(profile: ruckig.Profile, t_s: np.ndarray) -> np.ndarray:
    """The position of a ruckig profile from rest at times ``t_s``, all at once: each phase k
    starts at ``p[k]``, ``v[k]``, ``a[k]`` and runs at jerk ``j[k]`` for ``t[k]``."""
    durations = np.asarray(profile.t, dtype=float)
    ends = np.cumsum(durations)
    k = np.minimum(np.searchsorted(ends, t_s, side="right"), len(durations) - 1)
    tau = t_s - (ends[k] - durations[k])
    p, v, a, j = (
        np.asarray(x, dtype=float)[k] for x in (profile.p, profile.v, profile.a, profile.j)
    )
    return p + tau * (v + tau * (a / 2.0 + tau * j / 6.0))


def rapid_sigma(
    span: float,
    q_step: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    dt_s: float,
    scale: np.ndarray | None = None,
) -> np.ndarray:
    """σ from 0 to ``span`` at the servo samples of the time-optimal rapid (module docstring).

    ``q_step`` ``(5,)``: the axis values' change over the span (mm, rad); ``limits``: the
    velocity, acceleration and jerk limits ``(5,)``; ``scale`` ``(3,)``, each ≤ 1, lowers
    them (the planner's answer to a sample over a limit; default 1)."""
    per_sigma = np.abs(np.asarray(q_step, dtype=float)) / span
    if float(np.max(per_sigma * span)) <= _STILL:
        return np.array([0.0, span])
    moving = per_sigma > 0.0
    fraction = RAPID_LIMIT_FRACTION * (np.ones(3) if scale is None else np.asarray(scale))
    v, a, j = (
        float(np.min(lim[moving] / per_sigma[moving]) * f)
        for lim, f in zip(limits, fraction, strict=True)
    )
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [span]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    traj = ruckig.Trajectory(1)
    try:
        result = ruckig.Ruckig(1, dt_s).calculate(inp, traj)
    except (ruckig.RuckigError, ValueError) as error:
        said = describe_exception(error, ("σ",))
        if said is None:
            raise
        raise SimulationError(f"rapid move: ruckig: {said.what}") from None
    if result not in OK_RESULTS:
        raise SimulationError(f"rapid move: ruckig: {describe_result(result).what}")
    n = max(1, round(traj.duration / dt_s))
    sigma = _profile_position(traj.profiles[0][0], np.arange(n + 1) * dt_s)
    # The velocity averaged (`_AVERAGE_CYCLES`): within every bound the profile keeps.
    step = np.convolve(np.diff(sigma), np.ones(_AVERAGE_CYCLES) / _AVERAGE_CYCLES)
    sigma = np.concatenate(([0.0], np.cumsum(step)))
    sigma *= span / sigma[-1]
    sigma[0], sigma[-1] = 0.0, span
    # The path parameter must increase strictly (inverse kinematics and the σ lookups need it);
    # a plateau can only come from rounding at the ends.
    keep = np.r_[True, np.diff(sigma) > 0.0]
    keep[-1] = True
    sigma = sigma[keep]
    return np.maximum.accumulate(sigma)
