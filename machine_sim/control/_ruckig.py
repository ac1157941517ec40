"""ruckig's failures as text: the one reader of its exceptions and result codes.

The jerk limiter (`machine_sim.control.jerk_limit`) and the link planner
(`machine_sim.control.links`) both call ``Ruckig.calculate``, which fails in three ways:

- it raises `ruckig.RuckigError` (bad input, no profile found), naming the degree of freedom
  as ``DoF <k>`` or ``dof: <k>``, sometimes followed by a dump of the input (SI units);
- it returns a `ruckig.Result` other than ``Working`` / ``Finished``;
- it returns a code that the Python build's `ruckig.Result` does not name (ruckig 0.19.4 has no
  member for ``-101``, ``ErrorTrajectoryDuration``): the binding then raises
  ``ValueError("-101 is not a valid Result.")``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import ruckig

__all__ = ["OK_RESULTS", "RuckigFailure", "describe_exception", "describe_result"]

OK_RESULTS = (ruckig.Result.Working, ruckig.Result.Finished)

# ruckig names the degree of freedom as "DoF <k>" (limit checks) or "dof: <k>" (step 1 or 2).
_DOF = re.compile(r"\b(?:DoF |dof: )(\d+)")
# The binding's message for an integer result that `ruckig.Result` has no member for.
_UNNAMED_RESULT = re.compile(r"^(-?\d+) is not a valid Result")
# Result codes of ruckig's C++ enum (include/ruckig/result.hpp) that the Python enum may lack.
_RESULT_NAMES = {
    -101: "ErrorTrajectoryDuration (the trajectory duration exceeds its numerical limits)",
    -103: "ErrorNoPhaseSynchronization (the trajectory cannot be phase synchronized)",
}


@dataclass(frozen=True)
class RuckigFailure:
    """What ruckig said: a one-line ``what``, further lines of its message, the DoF if named."""

    what: str
    details: tuple[str, ...] = ()
    dof: int | None = None


def describe_result(result: ruckig.Result) -> RuckigFailure:
    """A non-OK `ruckig.Result` returned by ``calculate``."""
    return RuckigFailure(f"ruckig returned {result.name}")


def describe_exception(error: Exception, axis_names: Sequence[str]) -> RuckigFailure | None:
    """A `ruckig.RuckigError`, or the ``ValueError`` of an unnamed result code; ``None`` for
    any other exception (not ruckig's: the caller re-raises it).

    ``axis_names[k]`` replaces ruckig's ``DoF k`` in the text."""
    if isinstance(error, ruckig.RuckigError):
        text = str(error).strip().removeprefix("[ruckig]").strip()
        found = _DOF.search(text)
        dof = int(found[1]) if found else None

        def axis(match: re.Match[str]) -> str:
            k = int(match[1])
            return f"axis {axis_names[k]}" if k < len(axis_names) else match[0]

        lines = [line.strip() for line in _DOF.sub(axis, text).splitlines() if line.strip()]
        lines = lines or ["(no message)"]
        return RuckigFailure(f"ruckig raised: {lines[0]}", tuple(lines[1:]), dof)
    unnamed = _UNNAMED_RESULT.match(str(error)) if isinstance(error, ValueError) else None
    if unnamed is None:
        return None
    code = int(unnamed[1])
    meaning = _RESULT_NAMES.get(code, "not a result this ruckig build names")
    return RuckigFailure(f"ruckig returned result {code}, {meaning}")
