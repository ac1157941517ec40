"""The APT CL reader: cutter-location data as CAM systems export it (ISO 4343 style), to a
`Program` whose every point is a tool tip and a tool axis in the workpiece frame.

Statements, one a line (a line ending in ``$`` continues on the next; ``$$`` starts a comment):

* ``GOTO/x, y, z[, i, j, k]``: a move to the tip (x, y, z), with the tool axis (i, j, k) under
  ``MULTAX/ON`` (normalised; it must be a unit vector to 1e-4); without i, j, k the axis stays
  (+z before any, the APT default). The move is a feed at ``FEDRAT`` unless ``RAPID`` precedes
  it: RAPID applies to the next motion only.
* ``FROM/x, y, z[, i, j, k]``: where the tool starts. Without it the first GOTO is the start.
* ``FEDRAT/f[, MMPM | IPM]`` (also ``FEDRAT/MMPM, f``): feed in mm/min or inch/min; without a
  unit, that of ``UNITS``.
* ``UNITS/MM | INCHES``: lengths and feeds in inch are turned into mm.
* ``MULTAX[/ON | /OFF]``: 5-axis GOTOs on (``MULTAX`` alone means on) or off.
* ``CUTTER/d[, r[, e, f, a, b, h]]`` (ISO 3592's seven parameters): the cutter, `Program.cutter`.
  d is the diameter, r the corner radius (0 or absent: a flat end; d/2: a ball; between: a bull
  nose), h the height, taken as the flute length when given (> 0). e, f, a and b (a tapered or
  offset cutter's) must be 0. Lengths follow ``UNITS``. A second CUTTER that names another
  cutter is refused: the simulation holds one tool per program.
* ``PARTNO``, ``FINI``, ``LOADTL``, ``SPINDL``, ``COOLNT``, ``PPRINT``, ``INSERT``,
  ``MACHIN``, ``CLPRNT``, ``INTOL``, ``OUTTOL``, ``TOLER``, ``END``: accepted, no effect in the
  simulation; the program ends at ``FINI``.

Anything else (``CIRCLE``, ``CYCLE``, ``TLAXIS``, ``CUTCOM``, ...) raises `ScenarioError` naming
the file, the line, the statement and what is supported. The A and C angles of each point come
later, from the machine's inverse kinematics (`machine_sim.programs.program_poses`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from machine_sim._validate import read_input
from machine_sim.errors import ScenarioError
from machine_sim.geometry.cutter import Cutter
from machine_sim.programs.program import Program, program_error

__all__ = ["SUPPORTED_APT", "parse_apt", "read_apt"]

MM_PER_INCH = 25.4
_NO_EFFECT = (
    "PARTNO", "FINI", "LOADTL", "SPINDL", "COOLNT", "PPRINT", "INSERT", "MACHIN",
    "CLPRNT", "INTOL", "OUTTOL", "TOLER", "END",
)  # fmt: skip
_MOTION = ("GOTO", "FROM", "RAPID", "FEDRAT", "UNITS", "MULTAX", "CUTTER")
SUPPORTED_APT = " ".join((*_MOTION, *_NO_EFFECT))
_WHY_NOT = {
    "CIRCLE": "arcs (CIRCLE) are not supported: export arcs as GOTO points",
    "CYCLE": "canned cycles (CYCLE) are not supported",
    "TLAXIS": "TLAXIS is not supported: give the tool axis on each GOTO under MULTAX/ON",
    "CUTCOM": "cutter compensation (CUTCOM) is not supported",
}
# A CL tool axis is printed to 6 or 7 decimals: anything further than 1e-4 from unit length is
# not a unit vector that lost digits but a wrong one.
_UNIT_TOL = 1e-4
_STATEMENT = re.compile(r"\s*([A-Za-z][A-Za-z0-9]*)(.*)$")
# Statements whose argument is free text (commas and slashes included).
_TEXT_ARGS = ("PARTNO", "PPRINT", "INSERT", "REMARK")


@dataclass
class _State:
    inch: bool = False
    multax: bool = False
    rapid_next: bool = False
    feed_mm_min: float = float("nan")
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    start: tuple[np.ndarray, np.ndarray] | None = None
    tips: list[np.ndarray] = field(default_factory=list)
    axes: list[np.ndarray] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    feeds: list[float] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)
    no_effect: set[str] = field(default_factory=set)
    cutter: Cutter | None = None
    cutter_line: int = 0


def _statements(text: str) -> list[tuple[int, str]]:
    """(first line, statement) with comments removed and ``$`` continuations joined."""
    out: list[tuple[int, str]] = []
    pending, first = "", 0
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("$$", 1)[0].rstrip()
        if not pending:
            first = number
        if line.endswith("$"):
            pending += line[:-1]
            continue
        statement, pending = (pending + line).strip(), ""
        if statement:
            out.append((first, statement))
    if pending.strip():
        out.append((first, pending.strip()))
    return out


def _numbers(args: str, line: int, word: str, source: str) -> list[float]:
    try:
        return [float(a) for a in args.split(",") if a.strip()]
    except ValueError:
        raise program_error(
            source, line, word, f"expected numbers separated by commas, found {args.strip()!r}"
        ) from None


def _pose(values: list[float], state: _State, line: int, word: str, source: str) -> np.ndarray:
    """The tip (3,) in mm; sets ``state.axis`` from i, j, k when given."""
    if len(values) not in (3, 6):
        raise program_error(source, line, word, f"{len(values)} numbers; expected x,y,z[,i,j,k]")
    scale = MM_PER_INCH if state.inch else 1.0
    if len(values) == 6:
        if not state.multax:
            raise program_error(source, line, word, "a tool axis i,j,k needs MULTAX/ON first")
        axis = np.array(values[3:])
        norm = float(np.linalg.norm(axis))
        if abs(norm - 1.0) > _UNIT_TOL:
            raise program_error(
                source, line, word, f"tool axis length {norm:.6g}; expected a unit vector"
            )
        state.axis = axis / norm
    return np.array(values[:3]) * scale


def _goto(state: _State, args: str, line: int, source: str) -> None:
    tip = _pose(_numbers(args, line, "GOTO", source), state, line, "GOTO", source)
    if state.start is None:
        state.start = (tip, state.axis)
        state.rapid_next = False
        return
    rapid = state.rapid_next
    if not rapid and not np.isfinite(state.feed_mm_min):
        raise program_error(source, line, "GOTO", "a feed move before any FEDRAT")
    state.tips.append(tip)
    state.axes.append(state.axis)
    state.kinds.append("rapid" if rapid else "feed")
    state.feeds.append(np.nan if rapid else state.feed_mm_min)
    state.lines.append(line)
    state.rapid_next = False


def _fedrat(state: _State, args: str, line: int, source: str) -> None:
    parts = [a.strip().upper() for a in args.split(",") if a.strip()]
    units = [p for p in parts if p in ("MMPM", "IPM")]
    values = _numbers(
        ",".join(p for p in parts if p not in ("MMPM", "IPM")), line, "FEDRAT", source
    )
    if len(values) != 1 or len(units) > 1 or values[0] <= 0:
        raise program_error(
            source, line, "FEDRAT", f"{args.strip()!r}: expected f[,MMPM|IPM], f > 0"
        )
    inch = units[0] == "IPM" if units else state.inch
    state.feed_mm_min = values[0] * (MM_PER_INCH if inch else 1.0)


def _cutter(state: _State, args: str, line: int, source: str) -> None:
    """``CUTTER/d[, r[, e, f, a, b, h]]``: the program's cutter (module docstring)."""
    values = _numbers(args, line, "CUTTER", source)
    word = f"CUTTER/{args.strip()}"
    if not 1 <= len(values) <= 7:
        raise program_error(source, line, word, "expected CUTTER/d[, r[, e, f, a, b, h]]")
    scale = MM_PER_INCH if state.inch else 1.0
    d, r, e, f, alpha, beta, h = (*values, *[0.0] * (7 - len(values)))
    if any(v != 0.0 for v in (e, f, alpha, beta)):
        raise program_error(
            source, line, word, "e, f, a, b (a tapered or offset cutter) are not supported: "
            "expected 0 (ball, flat and bull-nose cutters only)"
        )  # fmt: skip
    d, r, h = d * scale, r * scale, h * scale
    shape = "flat" if r == 0.0 else "ball" if abs(r - d / 2.0) <= 1e-9 * max(d, 1.0) else "bull"
    try:
        cutter = Cutter.of(shape, d, r if shape == "bull" else None, h if h > 0.0 else None)
    except ScenarioError as exc:
        raise program_error(source, line, word, exc.message) from None
    if state.cutter is not None and cutter != state.cutter:
        raise program_error(
            source, line, word, f"a second cutter ({cutter.label}) after {state.cutter.label} "
            f"on line {state.cutter_line}: the simulation holds one tool per program; split "
            "the program at the tool change"
        )  # fmt: skip
    if state.cutter is None:
        state.cutter, state.cutter_line = cutter, line


def _setting(state: _State, word: str, args: str, line: int, source: str) -> None:
    value = args.strip().upper()
    if word == "UNITS" and value in ("MM", "INCHES"):
        state.inch = value == "INCHES"
    elif word == "MULTAX" and value in ("", "ON", "OFF"):
        state.multax = value != "OFF"
        if not state.multax:
            state.axis = np.array([0.0, 0.0, 1.0])
    elif word == "RAPID" and not value:
        state.rapid_next = True
    else:
        expected = {"UNITS": "MM or INCHES", "MULTAX": "ON or OFF", "RAPID": "no argument"}
        raise program_error(source, line, f"{word}/{args.strip()}", f"expected {expected[word]}")


def _statement(state: _State, line: int, text: str, source: str) -> bool:
    """Apply one statement; False at FINI (the end)."""
    match = _STATEMENT.match(text)
    word, rest = (match.group(1).upper(), match.group(2).strip()) if match else ("", "")
    if not word or (rest and not rest.startswith("/") and word not in _TEXT_ARGS):
        raise program_error(source, line, text[:24], "expected WORD or WORD/arguments")
    args = rest[1:] if rest.startswith("/") else rest
    if word == "GOTO":
        _goto(state, args, line, source)
    elif word == "FROM":
        if state.start is not None or state.tips:
            raise program_error(source, line, "FROM", "must come before the first GOTO")
        state.start = (
            _pose(_numbers(args, line, word, source), state, line, word, source),
            state.axis,
        )
    elif word == "FEDRAT":
        _fedrat(state, args, line, source)
    elif word in ("UNITS", "MULTAX", "RAPID"):
        _setting(state, word, args, line, source)
    elif word == "CUTTER":
        _cutter(state, args, line, source)
    elif word in _NO_EFFECT or word == "REMARK":
        state.no_effect.add(word)
        return word != "FINI"
    else:
        what = _WHY_NOT.get(word, "not supported")
        raise program_error(source, line, word, f"{what}; supported: {SUPPORTED_APT}")
    return True


def parse_apt(text: str, source: str = "<text>") -> Program:
    """Read APT CL ``text`` (module docstring) into a `Program`."""
    state = _State()
    for line, statement in _statements(text):
        if not _statement(state, line, statement, source):
            break
    if state.start is None:
        raise program_error(source, None, "", "no GOTO: the program has no points")
    m = len(state.tips)
    tips = np.array([state.start[0], *state.tips]).reshape(m + 1, 3)
    axes = np.array([state.start[1], *state.axes]).reshape(m + 1, 3)
    return Program(
        source=source,
        format="apt",
        tcp=np.ones(m + 1, dtype=bool),
        tip_mm=tips,
        tool_axis=axes,
        q=np.full((m + 1, 5), np.nan),
        kind=np.array(state.kinds, dtype="<U5"),
        feed=np.array(state.feeds, dtype=float),
        inverse_time=np.zeros(m, dtype=bool),
        arc_center_mm=np.full((m, 3), np.nan),
        arc_normal=np.full((m, 3), np.nan),
        arc_angle_rad=np.full(m, np.nan),
        line=np.array(state.lines, dtype=np.int64),
        no_effect=tuple(sorted(state.no_effect)),
        cutter=state.cutter,
    )


def read_apt(path: str | Path) -> Program:
    """Read an APT CL file (``.cl``, ``.cls``, ``.apt``)."""
    path = Path(path)
    text = read_input(path, "program", "APT CL").decode("utf-8", errors="replace")
    return parse_apt(text, str(path))
