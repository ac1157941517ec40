"""The one error family of `machine_sim`.

Every error a user can cause (a malformed scenario, an unreachable pose, NaN input, an unknown
key) is a `MachineSimError`, or a `g4.G4Error` coming from the algebra. The command line turns
both into a one-paragraph message and exit code 2; nothing a user does should end in a traceback.
"""

from __future__ import annotations

__all__ = [
    "MachineSimError",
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


class UnreachablePoseError(MachineSimError, ValueError):
    """A pose lies outside the machine's travel: names the pose index, axis, value and limit."""


class SimulationError(MachineSimError, RuntimeError):
    """The jerk limiter or the servo simulation failed; names the cycle and axis."""
