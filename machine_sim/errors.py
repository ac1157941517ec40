"""The one error family of `machine_sim`: exceptions that build their message from fields.

Every error a user can cause (a malformed scenario, an unreachable pose, NaN input, an unknown
key) is a `MachineSimError`, or a `g4.G4Error` coming from the algebra. The command line turns
both into a message and exit code 2; nothing a user does should end in a traceback.

A stage that does not know which file it is reading raises without one; the pipeline adds the
file and section on the way out with `MachineSimError.locate`, so the message names them
(``scenario.toml: pass 3: pose 12: axis A = ...``) without every stage being told the path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Self

__all__ = [
    "CycleError",
    "FileKeyError",
    "FollowingErrorAlarm",
    "InfeasibleScheduleError",
    "MachineSimError",
    "OutputPathError",
    "PoseInputError",
    "ScenarioError",
    "SimulationError",
    "SplitWindowLost",
    "SurfaceError",
    "UnreachablePoseError",
    "format_value",
]


def format_value(value: object, width: int = 60) -> str:
    """``repr`` of a value a user wrote, cut to ``width`` characters."""
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


class MachineSimError(Exception):
    """Base of every error raised by `machine_sim`.

    ``context`` is a tuple of places (file, section, pass) outermost first; `str` puts them
    before the message, separated by ``": "``."""

    def __init__(self, message: str = "", *, context: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.message = message
        self.context: tuple[str, ...] = tuple(c for c in context if c)

    def locate(self, *places: str) -> Self:
        """Add outer places (``"scenario.toml"``, ``"[toolpath]"``) unless already named, in
        their order: one already named stays where it is and the places after it follow it
        (``("s.toml",)`` located in ``"s.toml", "[machine]"`` is ``s.toml: [machine]: ...``)."""
        text = str(self)
        context, at = list(self.context), 0
        for p in places:
            if p in context:
                at = context.index(p) + 1
            elif p and not text.startswith(p):
                context.insert(at, p)
                at += 1
        self.context = tuple(context)
        return self

    def __str__(self) -> str:
        return ": ".join((*self.context, self.message))


class ScenarioError(MachineSimError, ValueError):
    """A scenario, sweep, machine or limits file is malformed."""


class FileKeyError(ScenarioError):
    """One key of one file has a value that is not what was expected.

    >>> str(FileKeyError("a.toml", "[machine] feed_mm_min", 0.0, "a feed > 0 mm/min"))
    'a.toml: [machine] feed_mm_min = 0.0: expected a feed > 0 mm/min'
    """

    def __init__(self, file: str, key: str, value: object, expected: str) -> None:
        self.file, self.key, self.value, self.expected = file, key, value, expected
        super().__init__(f"{key} = {format_value(value)}: expected {expected}", context=(file,))


class OutputPathError(MachineSimError, OSError):
    """An output path that cannot be written: names the option, the path and why."""

    def __init__(self, option: str, path: str, why: str) -> None:
        self.option, self.path, self.why = option, path, why
        super().__init__(f"{option} {path}: {why}")


class SurfaceError(MachineSimError, ValueError):
    """A surface is malformed or degenerate (wrong control-point shape, zero normal, ...)."""


class PoseInputError(MachineSimError, ValueError):
    """Poses or axis values that are not usable input: NaN, wrong shape, a zero tool axis."""


class UnreachablePoseError(MachineSimError, ValueError):
    """A pose lies outside the machine's travel: names the pose index, axis, value and limit.

    ``violations`` lists every violation found (all of them with ``all_violations=True``)."""

    def __init__(self, message: str, violations: Sequence[Any] = (), **kw: Any) -> None:
        super().__init__(message, **kw)
        self.violations = list(violations)


class SimulationError(MachineSimError, RuntimeError):
    """A stage that steps in time (link planning, jerk limiting, the servo simulation) failed.

    ``partial`` holds what was computed before the failure, so that nothing is lost."""

    def __init__(self, message: str, partial: object = None, **kw: Any) -> None:
        super().__init__(message, **kw)
        self.partial = partial


def _time_text(t_s: float) -> str:
    return f"t = {t_s:.6f} s" if math.isfinite(t_s) else f"t = {t_s!r} s"


class CycleError(SimulationError):
    """A failure at one cycle of a per-cycle stage, formatted from its fields.

    >>> str(CycleError("servo simulation", 12, 0.012, "diverged", axis="Z"))
    'servo simulation: cycle 12 (t = 0.012000 s), axis Z: diverged'

    ``cycle_end`` gives a range of cycles; ``details`` are extra lines (one per axis state);
    ``kept`` says how many samples the attached ``partial`` result holds."""

    def __init__(
        self,
        stage: str,
        cycle: int,
        t_s: float,
        what: str,
        *,
        axis: str | None = None,
        cycle_end: int | None = None,
        details: Sequence[str] = (),
        kept: int | None = None,
        partial: object = None,
    ) -> None:
        self.stage, self.cycle, self.t_s, self.what = stage, cycle, t_s, what
        self.axis, self.cycle_end, self.kept = axis, cycle_end, kept
        self.details = tuple(details)
        span = "" if cycle_end is None or cycle_end == cycle else f" to {cycle_end}"
        head = f"{stage}: cycle {cycle}{span} ({_time_text(t_s)})"
        if axis is not None:
            head += f", axis {axis}"
        text = f"{head}: {what}"
        if self.details:
            text += "\n" + "\n".join(f"  {d}" for d in self.details)
        if kept is not None:
            text += ("\n" if self.details else " ") + f"({kept} samples kept in .partial)"
        super().__init__(text, partial)


class FollowingErrorAlarm(CycleError):
    """The servo's following-error alarm tripped: a property of the run, not a malformed input,
    so the run exits 1 (the partial results are kept, as for every `SimulationError`)."""


class SplitWindowLost(SimulationError):
    """A window of a run split over workers (`machine_sim.split`) was lost with its worker
    again on its retry: the machine or the cluster, not the input, so the run exits 1 (the
    windows before it are kept, as a `SimulationError`'s partial results are)."""


class InfeasibleScheduleError(MachineSimError, RuntimeError):
    """No feed above the floor keeps the commanded path within the axis limits somewhere: a
    property of the path and the machine, not a malformed input, so the run exits 1.

    ``sigma``, optional: the pass's path parameter at that sample, from which a program's run
    names the move and the line (`machine_sim.run.time_passes`); ``grew``, optional: how many
    times the excess grew when the planner lowered the feed there (a path no feed follows).

    >>> e = InfeasibleScheduleError(120, "C", "jerk", 1.8, 349.1, "rad/s³", 0.0167)
    >>> str(e).startswith("feed schedule: sample 120, axis C: the jerk is 1.8 times its limit")
    True
    """

    def __init__(
        self,
        sample: int,
        axis: str,
        kind: str,
        ratio: float,
        limit: float,
        unit: str,
        floor_mm_s: float,
        *,
        sigma: float | None = None,
        grew: float | None = None,
    ) -> None:
        self.sample, self.axis, self.kind, self.ratio = sample, axis, kind, ratio
        self.limit, self.unit, self.floor_mm_s = limit, unit, floor_mm_s
        self.sigma, self.grew = sigma, grew
        where = (
            f"even at the floor feed {floor_mm_s:.3g} mm/s"
            if grew is None
            else f"and {grew:.3g} times what it was before the feed was lowered there (it does "
            "not fall as the feed does): the axes cannot follow this path at any feed"
        )
        super().__init__(
            f"feed schedule: sample {sample}, axis {axis}: the {kind} is {ratio:.3g} times its "
            f"limit {limit:.6g} {unit} {where}"
        )
