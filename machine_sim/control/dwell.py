"""Dwells: a timed pass held at rest where its program says so (G4 P, APT ``DELAY``).

LinuxCNC's G-code reference ("G4 Dwell"): "This will keep the axes unmoving for the period of
time in seconds specified by the P number". The feed planner (`machine_sim.control.feed`)
already stops the pass at such a point (the program's `Program.stop_at` points are stop
joints, `ProgramPath.stop_joints`, and their corners are kept, reason "dwell"); here the stop
sample's σ is repeated for the dwell's samples, so the command stands still for that time:

    σ' = (σ_0, ..., σ_i, σ_i, ..., σ_i, σ_{i+1}, ...),   σ_i n more times, n = round(P / dt),

and the segments after the stop start n samples later. In the modes whose path gives no axis
values (vector, mi), the inverse kinematics follows σ and needs it strictly increasing
(`machine.pose_input.as_path_parameter`): there the held samples step σ by two units in the last
place each (counted on the float's bits), 2n ulps in all - for a 0.5 s dwell at σ ≈ 100,
1.4e-11 of a move, which moves the tip by far less than 1e-9 mm. The command is a function of σ at
each sample (`machine_sim.control.pass_command`): the held samples repeat the stop sample's
axis values, so their velocity and acceleration come from the spline through a constant
stretch, next to samples that reach it at rest. The limit ratios stay those of the planned
pass to within the spline's coupling across the stop, which the tests check (ratio ≤ 1 + 1e-6).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from machine_sim.control.feed import TimedPass

__all__ = ["dwell_samples", "hold_at_rest"]

# σ of a stop sample and of its joint agree to rounding: the planner lands on the joint.
_SIGMA_TOL = 1e-9


def dwell_samples(dwell_s: np.ndarray, dt_s: float) -> np.ndarray:
    """The servo samples ``(K,)`` each dwell holds: the nearest whole number of periods."""
    return np.rint(np.asarray(dwell_s, dtype=float) / dt_s).astype(np.int64)


def _strictly_increasing(sigma: np.ndarray, at: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """``sigma`` with each held run stepped by two ulps a sample (module docstring): counted
    on the float's bits, whose order is the order of the numbers for σ ≥ 0, so strictly
    increasing also where the steps cross into the next binade (σ + 2k·spacing(σ) is not:
    from σ = 2 - 2⁻⁵², the first step 2 + 2⁻⁵² is a tie, rounded to 2.0, and so on); ``at``
    (sorted) are the stop samples of the pass before holding, ``hold`` their held samples."""
    out = sigma.copy()
    first = at + np.r_[0, np.cumsum(hold)[:-1]]  # the stop samples in the held pass
    rows = np.repeat(first, hold)  # every held sample's stop sample
    k = np.arange(len(rows)) - np.repeat(np.cumsum(hold) - hold, hold) + 1
    held = rows + k
    base = sigma[rows] + 0.0  # σ ≥ 0 along a pass; + 0.0 makes a -0.0 the +0.0 of the bits' order
    out[held] = (base.view(np.int64) + 2 * k).view(np.float64)
    if np.any(np.diff(out) <= 0.0):
        raise ValueError("internal: a dwell's σ steps reached the samples after it")
    return out


def hold_at_rest(
    tp: TimedPass, sigma_at: np.ndarray, dwell_s: np.ndarray, dt_s: float
) -> TimedPass:
    """``tp`` held at rest for ``dwell_s[k]`` seconds ``(K,)`` at the stop of σ = ``sigma_at[k]``
    (module docstring); the cycle times grow by the time held. Raises ``ValueError`` where
    the pass does not stop at one of them (a stop the planner was not asked for)."""
    sigma_at = np.asarray(sigma_at, dtype=float)
    hold = dwell_samples(dwell_s, dt_s)
    keep = hold > 0
    if not keep.any():
        return tp
    sigma_at, hold = sigma_at[keep], hold[keep]
    rest = tp.stop_samples if tp.n_samples > 1 else np.zeros(1, dtype=np.int64)
    rest = np.unique(np.r_[0, rest])
    # Each dwell's stop sample: the rest sample whose σ is the dwell's.
    near = np.abs(tp.sigma[rest][None, :] - sigma_at[:, None]) <= _SIGMA_TOL * np.maximum(
        1.0, np.abs(sigma_at[:, None])
    )
    missing = ~near.any(axis=1)
    if missing.any():
        raise ValueError(
            f"internal: a dwell at σ = {sigma_at[missing][0]:.12g}, where the pass does not "
            "stop (its stop joints must include every point held at rest)"
        )
    # The stop samples in order, dwells at one sample added up.
    at, which = np.unique(rest[np.argmax(near, axis=1)], return_inverse=True)
    hold = np.bincount(which, weights=hold).astype(np.int64)
    # Sample i repeated hold times after itself (several dwells at one sample add up).
    repeat = np.ones(tp.n_samples, dtype=np.int64)
    np.add.at(repeat, at, hold)
    sigma = np.repeat(tp.sigma, repeat)
    if tp.command.ik_lead is not None:
        sigma = _strictly_increasing(sigma, at, hold)
    added = np.cumsum(repeat) - np.arange(1, tp.n_samples + 1)  # samples added up to i
    # A segment that starts after a held sample starts later by what was added before it.
    starts = tp.segment_starts
    shifted = starts + np.where(starts > 0, added[np.maximum(starts - 1, 0)], 0)
    held_s = float(hold.sum()) * dt_s
    return dataclasses.replace(
        tp,
        sigma=sigma,
        segment_starts=shifted,
        cycle_time_s=tp.cycle_time_s + held_s,
        cycle_time_unscheduled_s=tp.cycle_time_unscheduled_s + held_s,
        cycle_time_lower_bound_s=tp.cycle_time_lower_bound_s + held_s,
    )
