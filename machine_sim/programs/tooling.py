"""The cutter of a program run: a scenario's ``[tool]``, or the one the program names.

An APT program names its cutter with ``CUTTER/d, r, ...`` (`machine_sim.programs.apt`). A
G-code program names tools by number (G43 H, T); the scenario's ``[program] tool_table_mm``
gives each tool's length and, as a table, its diameter and corner radius (`ToolTableEntry`).
A ``[tool]`` beside a program must be the cutter the program names: a CL program's points
are cutter locations for that cutter, so another one would cut another part. Either way the
program's points are CL data and are never offset again.
"""

from __future__ import annotations

from collections.abc import Mapping

from machine_sim.errors import ScenarioError
from machine_sim.geometry.cutter import Cutter
from machine_sim.programs.program import Program

__all__ = ["program_cutter", "same_cutter"]

# Two cutters are the same when their diameters and corner radii agree to 1e-6 mm (a CL file
# prints sizes to 4 to 6 decimals); the flute length, which APT's CUTTER often omits, is not
# compared.
_SIZE_TOL_MM = 1e-6


def same_cutter(a: Cutter, b: Cutter) -> bool:
    """Whether ``a`` and ``b`` have the same diameter and corner radius (to 1e-6 mm)."""
    return (
        abs(a.radius_mm - b.radius_mm) <= _SIZE_TOL_MM / 2
        and abs(a.corner_radius_mm - b.corner_radius_mm) <= _SIZE_TOL_MM
    )


def _named(program: Program, table: Mapping[int, Cutter]) -> tuple[Cutter | None, str]:
    """The cutter ``program`` names and where (for messages): APT's CUTTER, or the tool
    table's entry of the G-code tool in force."""
    if program.cutter is not None:
        return program.cutter, "its CUTTER"
    given = [t for t in program.tool_numbers if t in table]
    if not given:
        return None, ""
    cutters = {t: table[t] for t in given}
    first = cutters[given[0]]
    other = [t for t in given if not same_cutter(cutters[t], first)]
    if other:
        raise ScenarioError(
            f"[program] tool_table_mm: the program runs tool {given[0]} ({first.label}) and "
            f"tool {other[0]} ({cutters[other[0]].label}); expected one cutter per program: "
            "split the program at the tool change",
            context=(program.source,),
        )
    return first, f"tool {given[0]} of [program] tool_table_mm"


def program_cutter(
    program: Program, table: Mapping[int, Cutter], tool: Cutter | None
) -> Cutter | None:
    """The run's cutter: ``tool`` (the ``[tool]``'s) if given, else the one ``program``
    names (None: neither). Raises `ScenarioError` when both are given and differ, naming the
    ``[tool]``'s sizes, the program's cutter and where it is named."""
    named, where = _named(program, table)
    if tool is None or named is None:
        return tool if tool is not None else named
    if not same_cutter(tool, named):
        raise ScenarioError(
            f"[tool] diameter_mm = {tool.diameter_mm:g}, corner_radius_mm = "
            f"{tool.corner_radius_mm:g} ({tool.label}): the program {program.source} names "
            f"{named.label} ({where}); expected the same cutter (its points are cutter "
            "locations for it), or no [tool]"
        )
    return tool
