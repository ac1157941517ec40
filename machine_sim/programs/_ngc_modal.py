"""RS274NGC words to blocks: the value of every letter on every line, and the modal state of
every line (motion mode, plane, G90/G91, G90.1/G91.1, G93/G94, G20/G21, work offset, tool
length, TCP, path control G61 / G61.1 / G64 P Q, F), each forward-filled over the whole program
at once, and the one-line words (G4 P, G28 / G30, G53, M0 / M1 / M60).

Within a line the settings take effect before its motion, in the order of execution of
LinuxCNC's G-code reference ("Order of Execution"): F, T, M6, M3-M9, G4 (the dwell),
G17-G19, G20/G21, G40, G43/G49, G54-G59, G61/G61.1/G64, G90/G91, G90.1/G91.1, G93/G94, then
G28 / G30 / G53 and the motion; M0 / M1 / M60 stop after it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from machine_sim.programs._ffill import ffill
from machine_sim.programs._ngc_text import NgcWords
from machine_sim.programs.program import MAX_DWELL_S, PATH_MODE_UNSET, program_error

__all__ = [
    "AXIS_LETTERS",
    "MAX_PATH_TOLERANCE_MM",
    "MM_PER_INCH",
    "PATH_MODES",
    "NgcBlocks",
    "blocks_of",
]

MM_PER_INCH = 25.4
# The work offsets G54-G59, G59.1-G59.3 (LinuxCNC's nine coordinate systems) by code, in order.
COORD_CODES = np.array([540, 550, 560, 570, 580, 590, 591, 592, 593])

AXIS_LETTERS = "XYZABC"
_VALUE_LETTERS = "XYZABCIJKRFTSHPQD"
_KNOWN_LETTERS = _VALUE_LETTERS + "GMN"
# G words (times 10, so that G43.4 is 434) and their modal group.
_G_GROUP = {
    0: "motion", 10: "motion", 20: "motion", 30: "motion",
    40: "nonmodal", 280: "nonmodal", 300: "nonmodal", 530: "nonmodal",
    150: "polar",
    690: "rotation",
    170: "plane", 180: "plane", 190: "plane",
    200: "units", 210: "units",
    400: "cutter",
    430: "tool", 434: "tool", 490: "tool",
    540: "coord", 550: "coord", 560: "coord", 570: "coord", 580: "coord", 590: "coord",
    591: "coord", 592: "coord", 593: "coord",
    610: "path", 611: "path", 640: "path",
    800: "cycle",
    900: "distance", 910: "distance",
    901: "arc_distance", 911: "arc_distance",
    930: "feed_mode", 940: "feed_mode",
    970: "spindle_mode",
    980: "retract", 990: "retract",
}  # fmt: skip
_M_GROUP = {
    0: "stop", 1: "stop", 60: "stop",
    2: "end", 30: "end",
    3: "spindle", 4: "spindle", 5: "spindle", 6: "tool_change",
    48: "overrides", 49: "overrides",
    7: "coolant", 8: "coolant", 9: "coolant",
    428: "tcp", 429: "tcp",
}  # fmt: skip
SUPPORTED_G = (
    "G0 G1 G2 G3 G4 G15 G17 G18 G19 G20 G21 G28 G30 G40 G43 G43.4 G49 G53 G54-G59 G59.1-G59.3 "
    "G61 G61.1 "
    "G64 G69 G80 G90 G90.1 G91 G91.1 G93 G94 G97 G98 G99"
)
# LinuxCNC's user-defined M codes ("M100 to M199"): they run a program of the integrator's
# that moves no axis the interpreter knows of: accepted, no effect in the simulation.
_USER_M = (100, 199)
# The path control modes (LinuxCNC's modal group 13) by G code times 10, as a move carries it.
PATH_MODES = {610: "exact_path", 611: "exact_stop", 640: "blend"}
# The largest path tolerance read as meant (mm): a G64 P or Q above it is a typing error or a
# unit mix-up (inch programs give P in inch), not a controller setting.
MAX_PATH_TOLERANCE_MM = 10.0
SUPPORTED_M = "M0 M1 M2 M3 M4 M5 M6 M7 M8 M9 M30 M48 M49 M60 M100-M199 M428 M429"
# Why a G code is refused, by family (times 10, as `_G_GROUP`), and what to do instead.
_G_WHY_NOT = (
    (
        (730, 740, 760, 810, 820, 830, 840, 850, 860, 870, 880, 890),
        "canned cycles with motion (G73, G76, G81-G89) are not supported: post the program "
        "with the cycles expanded to G0 / G1 moves (the post's option to expand drilling "
        "cycles, or a post without canned cycles)",
    ),
    (
        (410, 420, 411, 421),
        "cutter radius compensation (G41 / G42) is not supported: post the tool centre path "
        "(compensation 'in computer' in the CAM, not 'in control' or 'wear')",
    ),
    (
        (920, 921, 922, 923, 520),
        "G92 and G52 offsets are not supported: post the program in a work offset G54-G59 "
        "and give its values in the scenario's work offsets",
    ),
    ((100,), "G10 (setting tables from the program) is not supported: give the work offsets "
     "and tool lengths in the scenario"),
    ((50, 51, 52), "splines (G5, G5.1, G5.2) are not supported: post lines and arcs"),
    ((160,), "polar coordinates (G16) are not supported: post Cartesian X Y"),
    ((950,), "feed per revolution (G95) is not supported: post feeds per minute (G94) or "
     "inverse time (G93)"),
    ((331, 330, 380, 382, 383, 384, 385), "threading and probing moves are not supported"),
    ((680, 682, 531, 683), "rotated and tilted working planes (G68, G68.2, G53.1) are not "
     "supported: post the 5-axis moves with TCP (M428 or G43.4) or as axis values"),
)  # fmt: skip
_M_WHY_NOT = {
    98: "subprogram calls (M98 / M99) are not supported: post the program with the "
    "subprograms expanded",
    99: "subprogram calls (M98 / M99) are not supported: post the program with the "
    "subprograms expanded",
}
_LETTER_WHY_NOT = {
    "O": "O-words (subroutines, loops, conditionals) are not supported: post the program "
    "with subroutines expanded (an O1001 program number is accepted on the first line)",
    "L": "L words (G10 tables, canned cycle repeats) are not supported: post the repeats "
    "written out",
}


def _word_text(letter: int, value: float) -> str:
    return f"{chr(letter)}{value:g}"


def _unsupported(source: str, words: NgcWords, index: int, what: str) -> Exception:
    word = _word_text(int(words.letter[index]), float(words.value[index]))
    return program_error(source, int(words.line[index]), word, what)


def _check_letters(words: NgcWords, source: str) -> None:
    known = np.isin(words.letter, [ord(c) for c in _KNOWN_LETTERS])
    if not np.all(known):
        i = int(np.argmax(~known))
        letter = chr(int(words.letter[i]))
        text = _LETTER_WHY_NOT.get(letter, f"the letter {letter} is not supported")
        raise _unsupported(source, words, i, f"{text}; supported words: {' '.join(_KNOWN_LETTERS)}")


def _once_per_line(lines: np.ndarray, what: str, source: str) -> None:
    """Raise if a line appears twice in ``lines`` (two words where one is allowed)."""
    if len(lines) < 2:
        return
    order = np.sort(lines)
    twice = order[1:][np.diff(order) == 0]
    if len(twice):
        raise program_error(source, int(twice[0]), what, "given twice on one line")


def _letter_columns(words: NgcWords, n: int, source: str) -> dict[str, np.ndarray]:
    """Per line, the value of each letter of `_VALUE_LETTERS` (NaN where not given): one
    table filled at once, each letter at most once a line."""
    column_of = np.full(128, -1)
    column_of[[ord(c) for c in _VALUE_LETTERS]] = np.arange(len(_VALUE_LETTERS))
    col = column_of[words.letter]
    mine = col >= 0
    key = words.line[mine] * len(_VALUE_LETTERS) + col[mine]
    counts = np.bincount(key, minlength=n * len(_VALUE_LETTERS))
    if np.any(counts > 1):
        line, twice = divmod(int(np.argmax(counts > 1)), len(_VALUE_LETTERS))
        raise program_error(source, line, _VALUE_LETTERS[twice], "given twice on one line")
    table = np.full((len(_VALUE_LETTERS), n), np.nan)
    table[col[mine], words.line[mine]] = words.value[mine]
    return {letter: table[i] for i, letter in enumerate(_VALUE_LETTERS)}


def _g_columns(words: NgcWords, n: int, source: str) -> dict[str, np.ndarray]:
    """Per line, the code (G times 10) of each modal group given on it; NaN where none."""
    rows = np.flatnonzero(words.letter == ord("G"))
    tenth = words.value[rows] * 10.0
    code = np.round(tenth).astype(np.int64)
    known = np.isin(code, list(_G_GROUP)) & (np.abs(tenth - code) < 1e-6)
    if not np.all(known):
        i = rows[int(np.argmax(~known))]
        bad = int(code[int(np.argmax(~known))])
        why = next((why for codes, why in _G_WHY_NOT if bad in codes), None)
        what = why or "not supported"
        raise _unsupported(source, words, i, f"{what}; supported G codes: {SUPPORTED_G}")
    columns = {}
    for name in set(_G_GROUP.values()):
        codes_in = [c for c, g in _G_GROUP.items() if g == name]
        mine = np.isin(code, codes_in)
        _once_per_line(words.line[rows[mine]], f"G words of one modal group ({name})", source)
        column = np.full(n, np.nan)
        column[words.line[rows[mine]]] = code[mine]
        columns[name] = column
    return columns


def _m_columns(words: NgcWords, n: int, source: str) -> dict[str, np.ndarray]:
    rows = np.flatnonzero(words.letter == ord("M"))
    code = np.round(words.value[rows]).astype(np.int64)
    user = (code >= _USER_M[0]) & (code <= _USER_M[1])
    known = (np.isin(code, list(_M_GROUP)) | user) & (np.abs(words.value[rows] - code) < 1e-9)
    if not np.all(known):
        i = rows[int(np.argmax(~known))]
        why = _M_WHY_NOT.get(int(code[int(np.argmax(~known))]), "not supported")
        raise _unsupported(source, words, i, f"{why}; supported M codes: {SUPPORTED_M}")
    columns = {}
    for name in ("end", "tcp", "stop"):
        mine = np.isin(code, [c for c, g in _M_GROUP.items() if g == name])
        _once_per_line(words.line[rows[mine]], f"M words of one group ({name})", source)
        column = np.full(n, np.nan)
        column[words.line[rows[mine]]] = code[mine]
        columns[name] = column
    columns["present"] = np.unique(code).astype(float)
    return columns


@dataclass(frozen=True, eq=False)
class NgcBlocks:
    """Per line (index = 1-based line number; index 0 unused): the letters' values and the
    modal state in force for the line's motion. Lengths are mm, angles are still degrees."""

    letters: dict[str, np.ndarray]
    motion: np.ndarray  # 0, 10, 20, 30 (G times 10) or NaN before any
    plane: np.ndarray  # 170, 180, 190
    incremental: np.ndarray  # G91
    machine_coords: np.ndarray  # G53 on this line
    home: np.ndarray  # 280 (G28), 300 (G30) on this line, else NaN
    arc_absolute: np.ndarray  # G90.1 in force: I J K are the centre's coordinates
    dwell_s: np.ndarray  # G4 P on this line (s, before its motion), else NaN
    stop: np.ndarray  # M0 / M1 / M60 on this line (after its motion)
    inverse_time: np.ndarray  # G93
    inch: np.ndarray  # G20
    coord: np.ndarray  # 0 for G54 ... 5 for G59, 6-8 for G59.1-G59.3
    tool_length_mm: np.ndarray
    tool_number: np.ndarray  # the tool in force: G43 H (or T) while on, else the T selected
    tcp: np.ndarray
    feed: np.ndarray  # mm/min (G94) or 1/min (G93); NaN where not set
    path_mode: np.ndarray  # str: a value of PATH_MODES or PATH_MODE_UNSET
    path_tolerance_mm: np.ndarray  # G64 P in force (mm); +inf without P, NaN outside G64
    naive_cam_tolerance_mm: np.ndarray  # G64 Q in force (mm; P where no Q); NaN without P
    end_line: int  # first M2 / M30, or the last line
    no_effect: tuple[str, ...]


def _flag(column: np.ndarray, on: int, off: int, initial: bool) -> np.ndarray:
    state = np.where(column == on, 1.0, np.where(column == off, 0.0, np.nan))
    return ffill(state, float(initial)).astype(bool)


def _tool_numbers(g: dict[str, np.ndarray], letters: dict[str, np.ndarray]) -> np.ndarray:
    """The tool in force per line: the H (or selected T) of the G43 / G43.4 in force, else
    the last T selected (NaN before any); H0 and T0 read as no tool (NaN)."""
    selected = ffill(letters["T"], np.nan)
    on = np.isin(g["tool"], (430, 434))
    number = np.where(np.isnan(letters["H"]), selected, letters["H"])
    given = np.where(on, number, np.where(g["tool"] == 490, -1.0, np.nan))
    compensated = ffill(given, -1.0)  # -1: no G43 in force
    tool = np.where(compensated >= 0.0, compensated, selected)
    return np.where(tool > 0.0, tool, np.nan)


def _tool_lengths(
    g: dict[str, np.ndarray],
    letters: dict[str, np.ndarray],
    tool_table_mm: Mapping[int, float],
    source: str,
) -> np.ndarray:
    """Tool length in force per line: G43 / G43.4 with H (or the selected T), G49 cancels.
    Without any tool table (a program run on its own: every real post writes G43 H), a tool
    takes the model's own length (0 here), and `_untabled` names it; with a table, a tool
    missing from it is refused."""
    selected = ffill(letters["T"], np.nan)
    on = np.isin(g["tool"], (430, 434))
    number = np.where(np.isnan(letters["H"]), selected, letters["H"])
    length = np.full(len(on), np.nan)
    length[g["tool"] == 490] = 0.0
    for line in np.flatnonzero(on):  # one per G43 line: few in any program
        tool = number[line]
        if np.isnan(tool):
            raise program_error(source, int(line), "G43", "needs H (or a tool selected by T)")
        if tool == 0:
            length[line] = 0.0  # H0: no tool length, as in LinuxCNC
            continue
        if not tool_table_mm:
            length[line] = 0.0
            continue
        if int(tool) not in tool_table_mm:
            tools = ", ".join(str(k) for k in sorted(tool_table_mm)) or "none"
            raise program_error(
                source,
                int(line),
                f"H{tool:g}",
                f"tool {tool:g} is not in the tool table (tools: {tools}); give its length in "
                "the scenario's tool table",
            )
        length[line] = float(tool_table_mm[int(tool)])
    return ffill(length, 0.0)


def _untabled(
    g: dict[str, np.ndarray], letters: dict[str, np.ndarray], tool_table_mm: Mapping[int, float]
) -> list[str]:
    """The G43 / G43.4 tools that took the model's own length for want of a tool table."""
    if tool_table_mm:
        return []
    on = np.isin(g["tool"], (430, 434))
    number = np.where(np.isnan(letters["H"]), ffill(letters["T"], np.nan), letters["H"])[on]
    return [f"H{int(t)}" for t in np.unique(number[np.isfinite(number) & (number > 0)])]


def _feeds(
    letters: dict[str, np.ndarray], inverse_time: np.ndarray, inch: np.ndarray
) -> np.ndarray:
    """F in force per line, mm/min or 1/min; a change of feed mode unsets it (LinuxCNC needs
    a new F after G93 <-> G94)."""
    f = letters["F"]
    scale = np.where(inverse_time, 1.0, np.where(inch, 25.4, 1.0))
    changed = np.r_[False, inverse_time[1:] != inverse_time[:-1]]
    given = np.where(np.isnan(f), np.where(changed, -np.inf, np.nan), f * scale)
    feed = ffill(given, -np.inf)
    return np.where(np.isfinite(feed), feed, np.nan)


def _path_control(
    g: dict[str, np.ndarray], letters: dict[str, np.ndarray], inch: np.ndarray, source: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The path control mode, G64 P and G64 Q in force per line (LinuxCNC's G-code reference,
    "G61, G61.1 Exact Path", "G64 Path Blending"): modal until the next G61, G61.1 or G64. P is
    the blending tolerance; Q the naive CAM detector's, P where Q is not given. G64 without P
    is LinuxCNC's "best possible speed": the mode "blend" with P = +inf and no Q (NaN). Lengths
    in the line's units become mm."""
    code = g["path"]
    scale = np.where(inch, MM_PER_INCH, 1.0)
    p, q = letters["P"] * scale, letters["Q"] * scale
    q_alone = (code == 640) & np.isnan(p) & ~np.isnan(q)
    if np.any(q_alone):
        line = int(np.argmax(q_alone))
        raise program_error(
            source, line, f"Q{letters['Q'][line]:g}", "G64 Q needs P (the blending tolerance)"
        )
    for letter, value, zero_ok in (("P", p, False), ("Q", q, True)):
        given = (code == 640) & ~np.isnan(value)
        low = value < 0.0 if zero_ok else value <= 0.0
        bad = given & (low | (value > MAX_PATH_TOLERANCE_MM))
        if np.any(bad):
            line = int(np.argmax(bad))
            floor = "at least 0 (0: no collinear moves merged)" if zero_ok else "greater than 0"
            raise program_error(
                source,
                line,
                f"{letter}{letters[letter][line]:g}",
                f"G64 {letter} = {value[line]:g} mm: expected a tolerance {floor} and at most "
                f"{MAX_PATH_TOLERANCE_MM:g} mm (G64 without P: the best speed)",
            )
    q = np.where(np.isnan(q), p, q)
    p = np.where(np.isnan(p), np.inf, p)  # G64 without P: no bound on the deviation

    def in_force(value: np.ndarray) -> np.ndarray:
        # Every path line sets it (G61 and G61.1 to none: -inf through the forward fill),
        # lines without a path word keep it.
        set_here = np.where(code == 640, np.nan_to_num(value, nan=-np.inf, posinf=np.inf), -np.inf)
        filled = ffill(np.where(np.isnan(code), np.nan, set_here), -np.inf)
        return np.where(filled == -np.inf, np.nan, filled)

    mode_code = ffill(code, 0.0)
    mode = np.full(len(code), PATH_MODE_UNSET, dtype=object)
    for c, name in PATH_MODES.items():
        mode[mode_code == c] = name
    return mode.astype(str), in_force(p), in_force(q)


# G codes accepted and without effect here, by modal group: G40 (no compensation is ever on),
# G80 (no canned cycle is ever in force, so the motion mode is kept, as Fanuc's group 09
# reads it; LinuxCNC would also end the motion mode), G98 / G99 (canned cycles' retract),
# G15 (polar coordinates off), G97 (spindle RPM mode), G91.1 (the default arc distance mode),
# G69 (Fanuc's rotation off: no rotation is ever on).
_NO_EFFECT_G = (
    ("cutter", 400, "G40"), ("cycle", 800, "G80"), ("retract", 980, "G98"),
    ("retract", 990, "G99"), ("polar", 150, "G15"), ("spindle_mode", 970, "G97"),
    ("arc_distance", 911, "G91.1"), ("rotation", 690, "G69"),
)  # fmt: skip


def _no_effect(words: NgcWords, g: dict[str, np.ndarray], present_m: np.ndarray) -> tuple[str, ...]:
    names = [f"M{int(c)}" for c in present_m if _M_GROUP.get(int(c), "user") not in ("tcp", "stop")]
    # D: a radius offset register, selected with no compensation on (G41 / G42 are refused).
    for letter in "TSD":
        if np.any(words.letter == ord(letter)):
            names.append(letter)
    if words.program_number:
        names.append("O")  # the program number line
    for group, code, name in _NO_EFFECT_G:
        if np.any(g[group] == code):
            names.append(name)
    # G64 P blends (programs/mode_blend.py), G64 Q merges runs (programs/naive_cam.py).
    if np.any(g["plane"] == 170) and not np.any(np.isin(g["plane"], (180, 190))):
        names.append("G17")  # the default plane: setting it changes nothing
    return tuple(sorted(set(names), key=lambda s: (s[0], len(s), s)))


def _check_placement(letters: dict[str, np.ndarray], g: dict[str, np.ndarray], source: str) -> None:
    """Words that only mean something with another: P, Q with G64; H with G43."""
    both = ~np.isnan(letters["P"]) & (g["path"] == 640) & (g["nonmodal"] == 40)
    if np.any(both):
        line = int(np.argmax(both))
        raise program_error(
            source, line, f"P{letters['P'][line]:g}", "G4 and G64 on one line: give each its line"
        )
    p_user = np.where(g["nonmodal"] == 40, 640.0, g["path"])  # G4 takes P as G64 does
    g = {**g, "path_or_dwell": p_user}
    rules: tuple[tuple[str, str, tuple[int, ...], str], ...] = (
        ("P", "path_or_dwell", (640,), "G64 or G4"),
        ("Q", "path", (640,), "G64"),
        ("H", "tool", (430, 434), "G43 or G43.4"),
    )
    for letter, group, codes, partner in rules:
        stray = ~np.isnan(letters[letter]) & ~np.isin(g[group], codes)
        if np.any(stray):
            line = int(np.argmax(stray))
            raise program_error(
                source, line, f"{letter}{letters[letter][line]:g}", f"supported only with {partner}"
            )


def _dwells(g: dict[str, np.ndarray], letters: dict[str, np.ndarray], source: str) -> np.ndarray:
    """G4 P per line: seconds (LinuxCNC's G-code reference, "G4 Dwell": "P - seconds to
    dwell"; P must be given and not negative); NaN where no G4."""
    dwell = g["nonmodal"] == 40
    p = letters["P"]
    bad = dwell & ~(np.isfinite(p) & (p >= 0.0) & (p <= MAX_DWELL_S))
    if np.any(bad):
        line = int(np.argmax(bad))
        word = "G4" if np.isnan(p[line]) else f"P{p[line]:g}"
        raise program_error(
            source,
            line,
            word,
            f"G4 needs P, the dwell in seconds (0 <= P <= {MAX_DWELL_S:g}, a day)",
        )
    return np.where(dwell, p, np.nan)


def _homes(g: dict[str, np.ndarray], source: str) -> np.ndarray:
    """G28 / G30 per line (280, 300, else NaN); a motion G word on their line is refused, as
    in LinuxCNC (both use the axis words)."""
    home = np.where(np.isin(g["nonmodal"], (280, 300)), g["nonmodal"], np.nan)
    both = ~np.isnan(home) & ~np.isnan(g["motion"])
    if np.any(both):
        line = int(np.argmax(both))
        raise program_error(
            source,
            line,
            f"G{home[line] / 10:g}",
            f"with G{g['motion'][line] / 10:g} on one line: both use the axis words; "
            "give each its line",
        )
    return home


def blocks_of(
    words: NgcWords,
    source: str,
    *,
    tool_table_mm: Mapping[int, float],
    tcp_at_start: bool,
) -> NgcBlocks:
    """The letters and modal state of every line (module docstring); lines after the first
    M2 / M30 are not read, as a controller does not read them."""
    ends = words.line[(words.letter == ord("M")) & np.isin(words.value, (2.0, 30.0))]
    end_line = int(ends.min()) if len(ends) else words.n_lines
    keep = words.line <= end_line
    words = NgcWords(
        words.line[keep], words.letter[keep], words.value[keep], end_line, words.program_number
    )
    _check_letters(words, source)
    n = words.n_lines + 1
    letters = _letter_columns(words, n, source)
    g = _g_columns(words, n, source)
    m = _m_columns(words, n, source)
    _check_placement(letters, g, source)
    inch = _flag(g["units"], 200, 210, False)
    inverse_time = _flag(g["feed_mode"], 930, 940, False)
    tcp_event = np.where(
        (m["tcp"] == 428) | (g["tool"] == 434),
        1.0,
        np.where((m["tcp"] == 429) | (g["tool"] == 490), 0.0, np.nan),
    )
    both = (m["tcp"] == 428) & (g["tool"] == 490) | (m["tcp"] == 429) & (g["tool"] == 434)
    if np.any(both):
        raise program_error(source, int(np.argmax(both)), "M428/M429", "contradicts G43.4/G49")
    path_mode, path_p_mm, path_q_mm = _path_control(g, letters, inch, source)
    return NgcBlocks(
        letters=letters,
        motion=ffill(g["motion"], np.nan),
        plane=ffill(g["plane"], 170.0),
        incremental=_flag(g["distance"], 910, 900, False),
        machine_coords=g["nonmodal"] == 530,
        home=_homes(g, source),
        arc_absolute=_flag(g["arc_distance"], 901, 911, False),
        dwell_s=_dwells(g, letters, source),
        stop=~np.isnan(m["stop"]),
        inverse_time=inverse_time,
        inch=inch,
        coord=np.searchsorted(COORD_CODES, ffill(g["coord"], 540.0)).astype(np.int64),
        tool_length_mm=_tool_lengths(g, letters, tool_table_mm, source),
        tool_number=_tool_numbers(g, letters),
        tcp=ffill(tcp_event, float(tcp_at_start)).astype(bool),
        feed=_feeds(letters, inverse_time, inch),
        path_mode=path_mode,
        path_tolerance_mm=path_p_mm,
        naive_cam_tolerance_mm=path_q_mm,
        end_line=end_line,
        no_effect=tuple(
            sorted(
                {*_no_effect(words, g, m["present"]), *_untabled(g, letters, tool_table_mm)},
                key=lambda s: (s[0], len(s), s),
            )
        ),
    )
