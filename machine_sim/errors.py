"""The one error family of `machine_sim`.

Every error a user can cause (a malformed scenario, an unreachable pose, NaN input, an unknown
key) is a `MachineSimError`, or a `g4.G4Error` coming from the algebra. The command line turns
both into a one-paragraph message and exit code 2; nothing a user does should end in a traceback.
"""

from __future__ import annotations

__all__ = [
    "MachineSimError",
    "PoseInputError",
    "ScenarioError",
    "SimulationError",
    "SurfaceError",
    "UnreachablePoseError",
]


class MachineSimError(Exception):
    """Base of every error raised by `machine_sim`."""


class ScenarioError(MachineSimError, ValueError):
    """A scenario or sweep file is malformed: names the file, key, value and what was expected."""


class SurfaceError(MachineSimError, ValueError):
    """A surface is malformed or degenerate (wrong control-point shape, zero normal, ...)."""


class PoseInputError(MachineSimError, ValueError):
    """Poses or axis values that are not usable input: NaN, wrong shape, a zero tool axis."""


class UnreachablePoseError(MachineSimError, ValueError):
    """A pose lies outside the machine's travel: names the pose index, axis, value and limit.

    ``violations`` lists every violation found (all of them with ``all_violations=True``)."""

    def __init__(self, message: str, violations: list | None = None) -> None:
        super().__init__(message)
        self.violations = list(violations or [])


class SimulationError(MachineSimError, RuntimeError):
    """The jerk limiter or the servo simulation failed; names the cycle and axis.

    ``partial`` holds what was computed before the failure, so that nothing is lost."""

    def __init__(self, message: str, partial: object = None) -> None:
        super().__init__(message)
        self.partial = partial
