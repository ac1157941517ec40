"""One entry point for program files: the format from the option or the file's suffix."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from machine_sim.errors import ScenarioError
from machine_sim.machine.model import Machine
from machine_sim.programs.apt import read_apt
from machine_sim.programs.ngc import read_ngc
from machine_sim.programs.program import Program

__all__ = ["PROGRAM_FORMATS", "SUFFIXES", "program_format", "read_program"]

PROGRAM_FORMATS = ("ngc", "apt")
# .aptsource: CATIA's APT output.
SUFFIXES = {
    ".ngc": "ngc",
    ".nc": "ngc",
    ".tap": "ngc",
    ".cl": "apt",
    ".cls": "apt",
    ".apt": "apt",
    ".aptsource": "apt",
}


def program_format(path: str | Path, format: str | None = None) -> str:
    """``format`` if given (``"ngc"`` or ``"apt"``), else the one of the file's suffix."""
    if format is not None:
        if format not in PROGRAM_FORMATS:
            raise ScenarioError(
                f"program format = {format!r}: expected one of {', '.join(PROGRAM_FORMATS)}"
            )
        return format
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise ScenarioError(
            f"{path}: suffix {suffix!r}: expected one of {', '.join(SUFFIXES)} (or give the "
            "format: ngc or apt)"
        )
    return SUFFIXES[suffix]


def read_program(
    path: str | Path,
    format: str | None = None,
    *,
    work_offsets_mm: Mapping[str, Sequence[float]] | None = None,
    tool_table_mm: Mapping[int, float] | None = None,
    dialect: str = "linuxcnc",
    tcp_at_start: bool = False,
    start_q: Sequence[float] | None = None,
    machine: Machine | None = None,
    block_delete: bool = True,
    reference_positions: Mapping[str, Sequence[float]] | None = None,
) -> Program:
    """Read a G-code or APT CL file (`read_ngc`, `read_apt`); the G-code options (work
    offsets, tool table, G28 / G30 ``reference_positions``, ...) are ignored for APT, whose
    points are tool tips and axes in the workpiece frame."""
    if program_format(path, format) == "apt":
        return read_apt(path)
    return read_ngc(
        path,
        work_offsets_mm=work_offsets_mm,
        tool_table_mm=tool_table_mm,
        dialect=dialect,
        tcp_at_start=tcp_at_start,
        start_q=start_q,
        machine=machine,
        block_delete=block_delete,
        reference_positions=reference_positions,
    )
