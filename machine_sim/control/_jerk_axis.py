"""One axis of the jerk limiter: its single-axis ruckig and the rendezvous search.

Each cycle the axis plans from its reference state to a commanded state: the next sample's if
ruckig can reach it in one cycle, else the earliest later sample it can reach exactly on time
(the rendezvous; `machine_sim.control.jerk_limit`'s module docstring says why). In a window the
search may need a command past those given: it raises `ReadsPast` and the window is followed
again with more look-ahead. A ruckig failure is raised as `RuckigFailed`, which the tracker turns
into the run's `CycleError` (the limiter holds no reference to the tracker, so that a window's
arrays are freed when it returns).
"""

from __future__ import annotations

import numpy as np
import ruckig

from machine_sim.control._ruckig import (
    OK_RESULTS,
    RuckigFailure,
    describe_exception,
    describe_result,
)

__all__ = ["AxisLimiter", "ReadsPast", "RuckigFailed"]

# A trajectory no longer than its horizon times (1 + this) reaches its target on time; ruckig
# reports durations to ~1e-15 relative.
_ON_TIME = 1e-9


class RuckigFailed(Exception):
    """Raised inside the tracker: ruckig failed on ``axis`` in (window) cycle ``cycle``; the
    tracker makes it the run's `CycleError` (the limiters hold no reference to the tracker, so
    that a finished window's arrays are freed at once, not at the next garbage collection)."""

    def __init__(self, cycle: int, axis: int, said: RuckigFailure) -> None:
        super().__init__(cycle, axis)
        self.cycle, self.axis, self.said = cycle, axis, said


class ReadsPast(Exception):
    """Raised inside the tracker: cycle ``cycle`` must read the command at local ``sample``,
    beyond those given."""

    def __init__(self, cycle: int, sample: int) -> None:
        super().__init__(cycle, sample)
        self.cycle, self.sample = cycle, sample


class AxisLimiter:
    """One axis's ruckig (offline ``calculate`` into its own `ruckig.Trajectory`, so a failed
    trial plan leaves no state behind) and its rendezvous search.

    Two trajectories: each plan is calculated into ``traj``; one that arrives on time is kept
    (swapped into ``kept``, ``kept_for`` = its cycle and target), so that the search's plan to
    the rendezvous it settles on need not be calculated again (the same input gives the same
    trajectory)."""

    def __init__(
        self,
        axis: int,
        name: str,
        limits_si: tuple[float, float, float],
        targets: tuple[np.ndarray, np.ndarray, np.ndarray],
        dt_s: float,
        block_end: bool,
    ) -> None:
        self.axis, self.targets, self.dt_s = axis, targets, dt_s
        # True if the last target is the block's last command: the search may stop there.
        # Otherwise reading past it raises `ReadsPast` (the window needs more look-ahead).
        self.block_end = block_end
        self.names = (name,)  # the name of ruckig's DoF 0 in its messages
        self.otg = ruckig.Ruckig(1)
        self.traj = ruckig.Trajectory(1)  # the next plan is calculated into it
        self.kept = ruckig.Trajectory(1)  # the last plan that arrived on time
        self.kept_for = (-1, -1)  # its (cycle, target)
        self.latest = self.traj  # the trajectory of the last plan, on time or not
        self.inp = ruckig.InputParameter(1)
        self.inp.max_velocity = [limits_si[0]]
        self.inp.max_acceleration = [limits_si[1]]
        self.inp.max_jerk = [limits_si[2]]
        self.place(0)
        self.last_rendezvous = -1  # the sample the axis last aimed to rejoin the command at

    def place(self, i: int) -> None:
        """Put the axis on its commanded state at sample i."""
        inp, (p, v, a) = self.inp, self.targets
        inp.current_position = [float(p[i])]
        inp.current_velocity = [float(v[i])]
        inp.current_acceleration = [float(a[i])]

    def _plan(self, i: int, target: int, strict: bool) -> bool:
        """Plan from the state at sample i − 1 to the commanded state at ``target`` in
        (target − i + 1) cycles; True if ruckig can arrive exactly on time. With ``strict`` a
        ruckig error is the run's error; otherwise it only means "not on time"."""
        # The targets are read one by one (~0.1 µs each, a plan costs ~20 µs): lists of every
        # sample's floats up front cost more than the rest of the stage.
        inp, (p, v, a) = self.inp, self.targets
        position = float(p[target])
        if position == inp.current_position[0]:
            # ruckig 0.19.4 crashes (segfault, not an exception) on a target at exactly the
            # current position with a non-trivial state, e.g. p = -0.372002, v = ±0.0256,
            # a = -1.6: one unit in the last place (~1e-16 m) away it plans normally.
            inp.target_position = [float(np.nextafter(position, np.inf))]
        else:
            inp.target_position = [position]
        inp.target_velocity = [float(v[target])]
        inp.target_acceleration = [float(a[target])]
        horizon = (target - i + 1) * self.dt_s
        inp.minimum_duration = horizon
        traj = self.latest = self.traj
        try:
            result = self.otg.calculate(inp, traj)
        except (ruckig.RuckigError, ValueError) as error:
            return self._failed(i, error, strict)
        if result not in OK_RESULTS:
            if not strict:
                return False
            raise RuckigFailed(i, self.axis, describe_result(result))
        if traj.duration > horizon * (1.0 + _ON_TIME):
            return False
        self.traj, self.kept, self.kept_for = self.kept, traj, (i, target)
        return True

    def _failed(self, i: int, error: Exception, strict: bool) -> bool:
        """``calculate`` raised in cycle i: False (not on time) for a trial plan, else the run's
        error. The ``ValueError`` of a result code the binding cannot name counts as ruckig's
        (`machine_sim.control._ruckig`); any other is re-raised."""
        if not strict and isinstance(error, ruckig.RuckigError):
            # No profile of exactly this duration (ruckig can raise instead of returning a
            # longer one): not a rendezvous it can keep.
            return False
        said = describe_exception(error, self.names)
        if said is None:
            raise error
        if not strict:
            return False
        raise RuckigFailed(i, self.axis, said) from None

    def _plan_time_optimal(self, i: int, target: int) -> ruckig.Trajectory:
        """Plan to the commanded state at ``target`` as fast as ruckig can (no rendezvous is on
        time); any failure is the run's error."""
        self._plan(i, target, strict=True)
        self.inp.minimum_duration = None
        traj = self.latest = self.traj
        try:
            result = self.otg.calculate(self.inp, traj)
        except (ruckig.RuckigError, ValueError) as error:
            self._failed(i, error, strict=True)
            raise  # not reached: _failed raises for a strict plan
        if result not in OK_RESULTS:
            raise RuckigFailed(i, self.axis, describe_result(result))
        return traj

    def _earliest(self, i: int, last: int) -> int:
        """The earliest sample after i that ruckig can reach on time, or −1 if none.

        The last cycle's rendezvous is tried first: it usually still holds, and if the sample
        before it does not, it is the earliest (two plans instead of a search). Otherwise the
        horizon is doubled from there until ruckig can keep it, then bisected.
        Reachability is monotone in the horizon in practice.
        """
        bad, stride = i, 1
        hint = self.last_rendezvous
        if hint > i:
            if hint > last:  # a hint from a window given more look-ahead than this one
                raise ReadsPast(i, hint)
            if self._plan(i, hint, strict=False):
                if not self._plan(i, hint - 1, strict=False):
                    return hint
                good = hint - 1
                return self._bisect(i, bad, good)
            bad = hint
        while True:
            target = bad + stride
            if target > last:
                if not self.block_end:
                    raise ReadsPast(i, target)
                target = last
            if self._plan(i, target, strict=False):
                return self._bisect(i, bad, target)
            if target == last:
                if not self.block_end:
                    raise ReadsPast(i, target + 2 * stride)  # where the doubling goes next
                return -1
            bad, stride = target, 2 * stride

    def _bisect(self, i: int, bad: int, good: int) -> int:
        """Narrow (bad, good], bad unreachable and good reachable, to the earliest reachable."""
        while good - bad > 1:
            mid = (good + bad) // 2
            if self._plan(i, mid, strict=False):
                good = mid
            else:
                bad = mid
        return good

    def step(self, i: int, last: int) -> tuple[float, float, float]:
        """The reference state at sample i: on the command if its next state is reachable in
        one cycle, else on the way to the earliest reachable later one (the rendezvous,
        module docstring): double the horizon until ruckig can keep it, then bisect."""
        # A ruckig error on the one-cycle plan (it can raise right at a limit, e.g. for a jerk of
        # exactly J) only means the next state is out of reach: rendezvous instead.
        if self._plan(i, i, strict=False):
            traj = self.kept
        else:
            good = self._earliest(i, last)
            if good < 0:
                traj = self._plan_time_optimal(i, last)
            elif self.kept_for == (i, good):
                traj = self.kept  # the search's own plan to it (same input, same trajectory)
            else:
                self._plan(i, good, strict=True)
                traj = self.latest
            self.last_rendezvous = good
        p, v, a = traj.at_time(self.dt_s)
        inp = self.inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = p, v, a
        return p[0], v[0], a[0]
