"""The RS274NGC reader: G-code as LinuxCNC reads it for a 5-axis table machine, to a `Program`.

Supported (LinuxCNC's G-code reference is the source for each meaning):

* motion G0, G1, G2 / G3 in the G17 / G18 / G19 plane with I J K (incremental from the start
  under G91.1, the default; the centre's coordinates under G90.1, with the work offset, an
  omitted one 0) or R (R < 0: the arc over 180°), helical with the third axis, the end within
  LinuxCNC's tolerance of the start radius (0.028 mm, or 0.1 % of it: `_ngc_arcs`); modal
  motion: a line with axis words only continues the last motion mode;
* G4 P (a dwell of P seconds, before the line's motion: the machine is held at rest there,
  `Program.stop_at` and ``dwell_s``), M0 / M1 / M60 (program stop, optional stop read as on,
  pallet stop: the machine comes to rest after the line's motion and is held 0 s; the
  operator's time is not simulated) (LinuxCNC's G-code reference, "G4 Dwell", "M0, M1
  Program Pause", "Order of Execution");
* G28 / G30 (LinuxCNC's "G28, G28.1", "G30, G30.1"): with axis words, a rapid to that
  intermediate point (in the current coordinates, G91 included), then a rapid of the named
  axes to the stored position (``reference_positions``, machine coordinates as G53 reads them,
  the machine zero by default); without axis words, all axes to it. A motion G word on their
  line exits 2, as in LinuxCNC;
* G90 / G91, G20 / G21 (lengths, I J K, R and F in inch become mm), G93 (inverse time: the move
  takes 1/F minutes, F on every feed line) / G94 (F in length per minute, a new F after a change
  of feed mode), modal F;
* G53 for one G0 / G1 block in machine coordinates, as LinuxCNC reads it (G-code reference,
  "G53 Move in Machine Coordinates"; its TCP kinematics, ``trtfuncs.c``): the words are
  coordinates of the active kinematics without the work offset (G54-G59) and the tool length
  offset (G43 / G43.4 H). With TCP off, those are the machine's axis values. With TCP on, they
  are world coordinates: the tip of the machine's own tool (the model's, without the G43
  length) in the workpiece frame with no work offset, the rotary words the axis values; the
  tool of the table then stands its extra length L back along the tool axis, tip = p − L k.
  An axis word a G53 line leaves out keeps the tip's coordinate where it is;
* G54-G59 and G59.1-G59.3 (LinuxCNC's nine) with offsets given by the caller (X Y Z, added
  in the coordinates the words are in), G43 H / G49 with lengths from the caller's tool table
  (H0: none; with no tool table at all, as when a post's program is run on its own, a tool
  takes the model's own length and its ``H1`` is listed with the words without effect; with
  a table, a tool missing from it exits 2);
* TCP: M428 on and M429 off (LinuxCNC's switchable kinematics), G43.4 on (with its H) and G49
  off (the Fanuc spelling). With TCP on, X Y Z is the tool tip in the workpiece frame and the
  rotary words the rotary axes; with TCP off, all five are the machine's axis values (Z plus
  the tool length). The tool length in force (G43 / G43.4 H, from the caller's tool table,
  relative to the model's own tool) is the tool the machine holds: `Program.tool_offset_mm`,
  applied by `Machine.with_tool_length` as ``[machine] tool_length_mm`` is; one per program;
* A B C in degrees: the machine's two rotary axes (A and C without a machine); the third word
  must be absent or 0; words are modal: a missing axis word keeps the axis where it is;
* path control, LinuxCNC's modal group 13 ("G61, G61.1 Exact Path", "G64 Path Blending"):
  G61 (exact path), G61.1 (exact stop) and G64 P Q (blend within P; the naive CAM detector
  within Q, which is P when not given; G64 without P is "best speed", P = +inf), each move
  carrying the mode and tolerances in force (`Program.path_mode`, ``path_tolerance_mm``,
  ``naive_cam_tolerance_mm``); P in (0, 10] mm, Q in [0, 10] mm (0: no moves merged) in the
  line's units, and no Q without P, else the error names the line, the word and its value;
* T, M6, S, D (a radius offset register, as Fanuc posts write it on the tool change line,
  with no compensation on), M3 / M4 / M5, M7 / M8 / M9, M2 / M30, LinuxCNC's user M codes
  M100-M199, G17, G40, G80 (no canned cycle is ever in force: the motion mode is kept, as
  Fanuc's group 09 reads it, where LinuxCNC would end it), G98 / G99, G15, G69, G97, G91.1,
  M48 / M49 (the overrides: none is simulated) and a program number (``O1001`` alone on the
  first line with words, listed as ``O``) are accepted and listed as having no effect in the
  simulation; the program ends at M2 / M30, and nothing after the line of the first one is
  read (`_ngc_text`).

Directions: with ``dialect="linuxcnc"`` the rotary words are this machine's A′, C′ (LinuxCNC's
table-rotary-tilting kinematics with its default directions); ``dialect="conventional"``
negates them (the ISO 841 unprimed directions).

Switching TCP on or off keeps the machine where it is: with a ``machine`` the position is carried
into the new coordinates by its kinematics; without one, the first move after the switch must
give X, Y and Z. Anything else - parameters, O-words, M98 / M99, canned cycles with motion
(G73, G76, G81-G89), cutter compensation (G41 / G42), G92, G52, G10, splines, G95, G68 /
G68.2 / G53.1, unknown words - raises `ScenarioError` naming the file, the line, the word,
what is supported and what to post instead.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from machine_sim._validate import read_input
from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import Machine
from machine_sim.programs._ffill import last_set_index
from machine_sim.programs._ngc_arcs import arc_geometry
from machine_sim.programs._ngc_modal import AXIS_LETTERS, MM_PER_INCH, NgcBlocks, blocks_of
from machine_sim.programs._ngc_text import read_words
from machine_sim.programs.poses import linear_axes_mm
from machine_sim.programs.program import MIN_FEED, Program, program_error, tool_axis_of_ac

__all__ = ["DIALECTS", "parse_ngc", "read_ngc"]

DIALECTS = ("linuxcnc", "conventional")
_WORK_OFFSETS = ("G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3")


@dataclass(frozen=True)
class _Moves:
    """The move lines of a program and what each says, lengths mm, angles rad."""

    line: np.ndarray  # (M,)
    words: np.ndarray  # (M, 5) X Y Z and the machine's two rotary words (NaN: not given)
    offset: np.ndarray  # (M, 5) added to an absolute word
    incremental: np.ndarray  # (M,)
    tcp: np.ndarray  # (M,)
    motion: np.ndarray  # (M,) 0, 10, 20, 30
    machine: np.ndarray  # (M,) in machine coordinates: G53, and G28 / G30's second leg


def _axes(machine: Machine | None) -> str:
    """The axis letters of the words, in the order of ``q``: the machine's, or X Y Z A C."""
    return "XYZAC" if machine is None else "".join(machine.axis_names)


def _tool_axes(machine: Machine | None, points: np.ndarray) -> np.ndarray:
    """Tool axes ``(P, 3)`` in the workpiece frame at the points' rotary values: the machine's
    forward kinematics (the tool axis does not depend on X, Y, Z), or the AC trunnion's."""
    if machine is None:
        return tool_axis_of_ac(points[:, 3], points[:, 4])
    known = np.all(np.isfinite(points[:, 3:]), axis=1)
    q = np.zeros_like(points)
    q[known, 3:] = points[known, 3:]
    axis = forward_kinematics(machine, q)[1]
    axis[~known] = np.nan
    return axis


def _tools_in_force(blocks: NgcBlocks, moves: _Moves) -> tuple[int, ...]:
    """The tools in force on the moves (`NgcBlocks.tool_number`), in order of first use."""
    numbers = blocks.tool_number[moves.line]
    used = numbers[np.isfinite(numbers)].astype(int)
    _, first = np.unique(used, return_index=True)
    return tuple(int(t) for t in used[np.sort(first)])


def _tool_offset(blocks: NgcBlocks, moves: _Moves, source: str) -> float:
    """The tool length (relative to the model's tool) the program's G43 / G43.4 H puts in
    force: moves before it or after G49 run without compensation (the usual homing rapids), but
    the simulation holds one tool, so a second, different length is refused where it starts."""
    lengths = blocks.tool_length_mm[moves.line]
    given = np.flatnonzero(lengths != 0.0)
    if given.size == 0:
        return 0.0
    first = float(lengths[given[0]])
    other = given[lengths[given] != first]
    if other.size:
        raise program_error(
            source,
            int(moves.line[other[0]]),
            "G43",
            f"the tool length changes from {first:g} to {lengths[other[0]]:g} mm here; the "
            "simulation holds one tool per program: split the program at the tool change",
        )
    return first


def _offset_table(work_offsets_mm: Mapping[str, Sequence[float]] | None, source: str) -> np.ndarray:
    table = np.zeros((len(_WORK_OFFSETS), 3))
    for key, value in (work_offsets_mm or {}).items():
        if key not in _WORK_OFFSETS:
            raise ScenarioError(
                f"work offset {key!r}: expected one of {', '.join(_WORK_OFFSETS)}",
                context=(source,),
            )
        row = np.asarray(value, dtype=float)
        if row.shape != (3,) or not np.all(np.isfinite(row)):
            raise ScenarioError(
                f"work offset {key} = {list(np.ravel(row))}: expected 3 finite values X Y Z (mm)",
                context=(source,),
            )
        table[_WORK_OFFSETS.index(key)] = row
    return table


def _move_lines(blocks: NgcBlocks, source: str, axes: str) -> np.ndarray:
    letters = blocks.letters
    lines = np.arange(len(blocks.motion))
    home = ~np.isnan(blocks.home)
    moving = home.copy()
    for letter in AXIS_LETTERS:
        moving |= ~np.isnan(letters[letter])
    moving[0] = False
    for letter in "ABC":
        if letter in axes:
            continue
        word = letters[letter]
        if np.any(~np.isnan(word) & (word != 0.0)):
            line = int(np.argmax(~np.isnan(word) & (word != 0.0)))
            raise program_error(
                source,
                line,
                f"{letter}{word[line]:g}",
                f"the machine has no {letter} axis (its axes are {' '.join(axes)}); "
                f"{letter}0 is accepted",
            )
    no_mode = moving & ~home & np.isnan(blocks.motion)
    if np.any(no_mode):
        raise program_error(
            source, int(np.argmax(no_mode)), "", "axis words before any G0, G1, G2 or G3"
        )
    g53_bad = blocks.machine_coords & (~moving | (blocks.motion > 10) | blocks.incremental)
    if np.any(g53_bad):
        raise program_error(
            source,
            int(np.argmax(g53_bad)),
            "G53",
            "needs axis words with G0 or G1 in G90 (one block in machine coordinates)",
        )
    arc_words = np.zeros(len(lines), dtype=bool)
    for letter in "IJKR":
        arc_words |= ~np.isnan(letters[letter])
    stray = arc_words & ~(moving & ~home & (blocks.motion >= 20))
    if np.any(stray):
        raise program_error(
            source, int(np.argmax(stray)), "I J K R", "supported only on G2 / G3 moves"
        )
    return lines[moving]


def _rows(blocks: NgcBlocks, lines: np.ndarray, axes: str) -> tuple[np.ndarray, np.ndarray]:
    """The line of every move ``(M,)`` and whether it is a G28 / G30 second leg: a line makes
    one move, a G28 / G30 line with axis words two (to the intermediate point, then to the
    stored position), a G28 / G30 line without axis words one (to the stored position)."""
    is_home = ~np.isnan(blocks.home[lines])
    words = np.zeros(len(lines), dtype=bool)
    for c in axes:
        words |= ~np.isnan(blocks.letters[c][lines])
    own = ~is_home | words
    counts = own.astype(np.int64) + is_home
    of = np.repeat(np.arange(len(lines)), counts)
    last = np.cumsum(counts)[of] - 1
    home_row = is_home[of] & (np.arange(len(of)) == last)
    return lines[of], home_row


def _moves(
    blocks: NgcBlocks,
    lines: np.ndarray,
    offsets: np.ndarray,
    direction: float,
    axes: str,
    homes: Mapping[int, np.ndarray],
) -> _Moves:
    letters = blocks.letters
    lines, home_row = _rows(blocks, lines, axes)
    inch = blocks.inch[lines]
    scale = np.where(inch, MM_PER_INCH, 1.0)
    given = np.stack([letters[c][lines] for c in axes], axis=1)
    words = given.copy()
    words[:, :3] *= scale[:, None]
    words[:, 3:] = np.radians(words[:, 3:]) * direction
    if np.any(home_row):
        # G28 / G30 (LinuxCNC's G-code reference, "G28, G28.1", "G30, G30.1"): a rapid to the
        # position stored in parameters 5161-5166 (G28) or 5181-5186 (G30), in machine
        # coordinates, of the axes the line names (all of them where it names none).
        code = blocks.home[lines[home_row]].astype(np.int64)
        stored = np.stack([homes[int(c)] for c in code])
        named = ~np.isnan(given[home_row])
        named[~named.any(axis=1)] = True
        stored[:, 3:] = np.radians(stored[:, 3:]) * direction
        words[home_row] = np.where(named, stored, np.nan)
    tcp = blocks.tcp[lines]
    machine = blocks.machine_coords[lines] | home_row
    offset = np.zeros((len(lines), 5))
    offset[:, :3] = offsets[blocks.coord[lines]]
    offset[:, 2] += np.where(tcp, 0.0, blocks.tool_length_mm[lines])
    offset[machine] = 0.0
    incremental = blocks.incremental[lines] & ~home_row
    # Both legs of a G28 / G30 are rapids; the motion mode in force is not changed by them.
    motion = np.where(np.isnan(blocks.home[lines]), blocks.motion[lines], 0.0)
    return _Moves(lines, words, offset, incremental, tcp, motion, machine)


def _positions(moves: _Moves, start: np.ndarray) -> np.ndarray:
    """Absolute positions ``(M, 5)`` of a run of moves with one TCP state: each axis at the
    last absolute word plus the incremental words since (vectorised over the run)."""
    given = ~np.isnan(moves.words)
    absolute = given & ~moves.incremental[:, None]
    delta = np.where(given & moves.incremental[:, None], moves.words, 0.0)
    summed = np.cumsum(delta, axis=0)
    out = np.empty_like(moves.words)
    for axis in range(5):
        last = last_set_index(absolute[:, axis])
        at = np.maximum(last, 0)
        base = moves.words[at, axis] + moves.offset[at, axis] - summed[at, axis]
        out[:, axis] = np.where(last >= 0, base, start[axis]) + summed[:, axis]
    return out


def _carry(position: np.ndarray, to_tcp: bool, machine: Machine | None) -> np.ndarray:
    """The position (5,) carried across a TCP switch: same machine, new coordinates."""
    out = np.array(position, dtype=float)
    if machine is None or not np.all(np.isfinite(position)):
        out[:3] = np.nan
    elif to_tcp:
        out[:3] = forward_kinematics(machine, position)[0]
    else:
        out[:3] = linear_axes_mm(machine, position[:3], position[3:])
    return out


def _run_positions(
    moves: _Moves, start: np.ndarray, tcp_at_start: bool, machine: Machine | None, source: str
) -> np.ndarray:
    """Positions of every move, run by run between TCP switches (few: a Python loop)."""
    out = np.empty_like(moves.words)
    switch = np.flatnonzero(np.r_[moves.tcp[:1] != tcp_at_start, moves.tcp[1:] != moves.tcp[:-1]])
    bounds = [0, *[int(s) for s in switch if s > 0], len(moves.line)]
    position, state = np.asarray(start, dtype=float), tcp_at_start
    for lo, hi in itertools.pairwise(bounds):
        if hi == lo:
            continue
        run = _Moves(*(getattr(moves, f)[lo:hi] for f in moves.__dataclass_fields__))
        if bool(run.tcp[0]) != state:
            position, state = _carry(position, bool(run.tcp[0]), machine), bool(run.tcp[0])
        out[lo:hi] = _positions(run, position)
        position = out[hi - 1]
    unknown = np.isnan(out)
    if np.any(unknown):
        row, axis = (int(i) for i in np.argwhere(unknown)[0])
        raise program_error(
            source,
            int(moves.line[row]),
            _axes(machine)[axis],
            "not known after the switch of TCP (M428 / M429 / G43.4 / G49): give X, Y and Z "
            "on the first move after it, or read the program with a machine",
        )
    return out


def _feeds(blocks: NgcBlocks, moves: _Moves, source: str) -> tuple[np.ndarray, np.ndarray]:
    rapid = moves.motion == 0
    feed = np.where(rapid, np.nan, blocks.feed[moves.line])
    inverse = blocks.inverse_time[moves.line] & ~rapid
    on_line = ~np.isnan(blocks.letters["F"][moves.line])
    problems = (
        (inverse & ~on_line, "G93 (inverse time) needs F on every G1 / G2 / G3 line"),
        (~rapid & np.isnan(feed), "no F in force for this feed move (after G93 / G94, give F)"),
        (~rapid & (feed <= 0.0), "F must be greater than 0"),
        (
            ~rapid & (feed < MIN_FEED),
            f"F below {MIN_FEED:g} (mm/min; 1/min under G93): a move of 1 mm would take "
            "over 1 000 min; expected a feed a machine moves at",
        ),
    )
    for bad, what in problems:
        if np.any(bad):
            raise program_error(source, int(moves.line[int(np.argmax(bad))]), "F", what)
    return feed, inverse


def _home_table(
    reference_positions: Mapping[str, Sequence[float]] | None, source: str
) -> dict[int, np.ndarray]:
    """The G28 and G30 positions by code (280, 300), mm and deg; zeros where not given."""
    table = {280: np.zeros(5), 300: np.zeros(5)}
    for key, value in (reference_positions or {}).items():
        if key not in ("G28", "G30"):
            raise ScenarioError(
                f"reference position {key!r}: expected G28 or G30", context=(source,)
            )
        row = np.asarray(value, dtype=float)
        if row.shape != (5,) or not np.all(np.isfinite(row)):
            raise ScenarioError(
                f"reference position {key} = {list(np.ravel(row))}: expected 5 finite axis "
                "values (mm, deg) in machine coordinates",
                context=(source,),
            )
        table[280 if key == "G28" else 300] = row
    return table


def _holds(blocks: NgcBlocks, moves: _Moves) -> tuple[np.ndarray, np.ndarray]:
    """Where the machine is held at rest ``(P,)`` and for how long (s): a G4 P at the point
    where its line starts (a dwell comes before the line's motion, LinuxCNC's "Order of
    Execution"), an M0 / M1 / M60 at the point where its line's motion ends (a stop comes
    after it). Several at one point add up."""
    n_points = len(moves.line) + 1
    dwell_s, stop_at = np.zeros(n_points), np.zeros(n_points, dtype=bool)
    g4 = np.flatnonzero(~np.isnan(blocks.dwell_s))
    at = np.searchsorted(moves.line, g4, side="left")
    np.add.at(dwell_s, at, blocks.dwell_s[g4])
    stop_at[at] = True
    stop_at[np.searchsorted(moves.line, np.flatnonzero(blocks.stop), side="right")] = True
    return dwell_s, stop_at


def _start(
    start_q: Sequence[float] | None, tcp_at_start: bool, machine: Machine | None, source: str
) -> np.ndarray:
    q = np.zeros(5) if start_q is None else np.asarray(start_q, dtype=float)
    if q.shape != (5,) or not np.all(np.isfinite(q)):
        raise ScenarioError(
            f"start_q = {start_q!r}: expected 5 finite axis values", context=(source,)
        )
    if tcp_at_start:
        if machine is None:
            raise ScenarioError(
                "tcp_at_start = True: the start in workpiece coordinates needs machine=",
                context=(source,),
            )
        return _carry(q, True, machine)
    return q


def parse_ngc(
    text: str,
    source: str = "<text>",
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
    """Read RS274NGC ``text`` (module docstring) into a `Program`.

    Parameters
    ----------
    text : str
        The program.
    source : str
        Its name in errors and reports.
    work_offsets_mm : mapping, optional
        ``{"G54": [x, y, z], ...}`` in mm; missing ones are zero.
    tool_table_mm : mapping, optional
        Tool number -> length (mm) for G43 H; with TCP off the length is added to Z, so give
        lengths relative to the machine model's own tool.
    dialect : {"linuxcnc", "conventional"}
        Direction of the rotary words (module docstring).
    tcp_at_start : bool
        TCP on before any M428 / M429 (needs ``machine``); default off.
    start_q : sequence of 5 floats, optional
        Axis values where the program starts (mm, rad); default the machine zero.
    machine : Machine, optional
        Carries the position across TCP switches.
    block_delete : bool
        Skip lines starting with ``/`` (the switch on), else read them.
    reference_positions : mapping, optional
        ``{"G28": [x, y, z, a, c], "G30": [...]}``: the positions G28 and G30 go to, in
        machine coordinates (mm, deg; LinuxCNC's parameters 5161-5166 and 5181-5186, in the
        words' directions); missing ones are the machine zero, as those parameters are
        before any G28.1 / G30.1.
    """
    if dialect not in DIALECTS:
        raise ScenarioError(f"dialect = {dialect!r}: expected one of {DIALECTS}", context=(source,))
    blocks = blocks_of(
        read_words(text, source, block_delete=block_delete),
        source,
        tool_table_mm=dict(tool_table_mm or {}),
        tcp_at_start=tcp_at_start,
    )
    direction = 1.0 if dialect == "linuxcnc" else -1.0
    axes = _axes(machine)
    moves = _moves(
        blocks,
        _move_lines(blocks, source, axes),
        _offset_table(work_offsets_mm, source),
        direction,
        axes,
        _home_table(reference_positions, source),
    )
    tool_offset_mm = _tool_offset(blocks, moves, source)
    dwell_s, stop_at = _holds(blocks, moves)
    if machine is not None and tool_offset_mm != 0.0:
        # The tool of the table is in the spindle: the kinematics that carry the position
        # across a TCP switch are those of the machine holding it.
        machine = machine.with_tool_length(machine.model_tool_length_mm + tool_offset_mm)
    start = _start(start_q, tcp_at_start, machine, source)
    points = np.concatenate(([start], _run_positions(moves, start, tcp_at_start, machine, source)))
    world = moves.tcp & moves.machine & (blocks.tool_length_mm[moves.line] != 0)
    if np.any(world):
        # G53 under TCP (module docstring): the tool of the table stands L back from the world
        # point along the tool axis at the line's rotary values, which X Y Z do not change.
        offset = moves.offset.copy()
        k = _tool_axes(machine, points[1:][world])
        offset[world, :3] = -blocks.tool_length_mm[moves.line][world, None] * k
        moves = dataclasses.replace(moves, offset=offset)
        points = np.concatenate(
            ([start], _run_positions(moves, start, tcp_at_start, machine, source))
        )
    center, normal, angle = arc_geometry(
        blocks, moves.line, moves.motion, moves.offset, points, source
    )
    feed, inverse = _feeds(blocks, moves, source)
    kind = np.array(["rapid", "feed", "arc", "arc"])[(moves.motion / 10).astype(np.int64)]
    tcp = np.r_[tcp_at_start, moves.tcp]
    tip = np.where(tcp[:, None], points[:, :3], np.nan)
    q = np.array(points)
    q[tcp, :3] = np.nan
    return Program(
        source=source,
        format="ngc",
        tcp=tcp,
        tip_mm=tip,
        tool_axis=np.where(tcp[:, None], _tool_axes(machine, points), np.nan),
        q=q,
        kind=kind,
        feed=feed,
        inverse_time=inverse,
        arc_center_mm=center,
        arc_normal=normal,
        arc_angle_rad=angle,
        line=moves.line,
        no_effect=blocks.no_effect,
        tool_offset_mm=tool_offset_mm,
        tool_numbers=_tools_in_force(blocks, moves),
        path_mode=blocks.path_mode[moves.line],
        path_tolerance_mm=blocks.path_tolerance_mm[moves.line],
        naive_cam_tolerance_mm=blocks.naive_cam_tolerance_mm[moves.line],
        stop_at=stop_at,
        dwell_s=dwell_s,
    )


def read_ngc(path: str | Path, **options: object) -> Program:
    """Read an RS274NGC file (``.ngc``, ``.nc``, ``.tap``); options as `parse_ngc`."""
    path = Path(path)
    text = read_input(path, "program", "G-code (RS274NGC)").decode("utf-8", errors="replace")
    return parse_ngc(text, str(path), **options)  # type: ignore[arg-type]
