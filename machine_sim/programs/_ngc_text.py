"""RS274NGC text to words: one array of (line, letter, value) for the whole file, no per-word
Python objects.

What is removed before the words are read, as LinuxCNC's G-code reference ("G-code overview")
describes it:

* a byte order mark at the start of the file (UTF-8 editors on Windows write one); lines end
  in LF or CRLF, or CR alone where the file has no LF;
* ``%`` on a line of its own: when the first non-blank line is ``%``, the program ends at the
  next ``%`` line; ``%`` lines are dropped;
* everything after the line of the first M2 / M30 ("M2, M30 Program End": the controller
  reads no further, so trailing text, a second program or a listing there is never read);
* a program number ``O1001`` alone on the first line with words (Fanuc style, which Fusion
  360, Mastercam and other posts write after the ``%``): listed as the word ``O`` without
  effect; any other O-word is an O-code of LinuxCNC's subroutines and loops, refused;
* block delete: a line whose first character is ``/`` is skipped (the switch on), or read
  without its ``/`` (the switch off);
* comments ``( ... )`` (not nested, closed on their line) and ``;`` to the end of the line;
* white space anywhere, also between a letter and its number (``G1  X  6.302``): RS274NGC
  ignores it; letters are case-insensitive.

What is left must be words, a letter and a number (``G01``, ``A0.``, ``X-.5``), else the error
names the line and the word. The check and the reading run on the file's bytes as one numpy
array: the letters are taken out (their codes are the words' letters, the line breaks before
them their lines) and `numpy.fromstring` reads the numbers left between the blanks.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.programs.program import program_error

__all__ = ["NgcWords", "read_words"]

_BLOCK_DELETE = re.compile(r"(?m)^[ \t]*/[^\n]*")
_BLOCK_DELETE_MARK = re.compile(r"(?m)^([ \t]*)/")
_COMMENT = re.compile(r"\([^)\n]*\)|;[^\n]*")
_SPACE = re.compile(r"[ \t\r\f\v]+")
_NUMBER = r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)"
_WORD = re.compile(rf"[A-Z]{_NUMBER}")
LINE_END = 10  # "\n"

_O_WORDS = (
    "O-words (subroutines, loops, conditionals) are not supported: post the program with "
    "subroutines expanded (the post's or CAM's option to output subprograms inline)"
)
# The first M2 / M30 word (comments already removed): the program's end. LinuxCNC reads
# spaces inside a number as nothing, so ``M 3 0`` is M30 too.
_END = re.compile(r"(?i)M[ \t]*(?:0[ \t]*)*(?:2|3[ \t]*0)(?![ \t]*[0-9.])")
# A program number: O and digits, alone on its line.
_PROGRAM_NUMBER = re.compile(r"(?i)^[ \t]*O[ \t]*[0-9]+[ \t\r]*$")
_SPECIAL = {
    "#": "parameters (#1, #<name>) are not supported: post the program with the numbers "
    "written out (no variables, no macro output)",
    "[": "expressions [ ... ] are not supported: post the program with the numbers written out",
    "(": "a comment ( ... ) must be closed on its line and not nested",
    ")": "a ) without its ( (comments are not nested)",
}


# What a file's bytes that are not UTF-8 read as (outside a comment, where they are words).
_NOT_TEXT = {
    "\ufffd": "a byte that is not UTF-8 text (shown as \ufffd), where a word (a letter and a "
    "number) was expected; expected ASCII G-code (a file in another encoding: save it as "
    "UTF-8)"
}


@dataclass(frozen=True, eq=False)
class NgcWords:
    """Every word of a file: 1-based ``line``, ``letter`` (character code) and ``value``."""

    line: np.ndarray
    letter: np.ndarray
    value: np.ndarray
    n_lines: int
    program_number: bool = False  # an O1001 line was read as the program's number

    def __post_init__(self) -> None:
        freeze_fields(self, ("line", "letter"), np.int64)
        freeze_fields(self, ("value",))


def _percent_lines(text: str) -> list[tuple[int, int]]:
    """Spans of the lines that hold only ``%`` (found with `str.find`: there are few)."""
    spans, pos = [], text.find("%")
    while pos >= 0:
        lo = text.rfind("\n", 0, pos) + 1
        hi = text.find("\n", pos)
        hi = len(text) if hi < 0 else hi
        if text[lo:hi].strip() == "%":
            spans.append((lo, hi))
        pos = text.find("%", hi)
    return spans


def _program_text(text: str, block_delete: bool) -> tuple[str, bool]:
    """The text with ``%`` framing, block delete, comments, a program number line and what
    follows the end removed, and whether a program number was; line breaks are kept, so line
    numbers stay those of the file. Each step runs only where its character occurs."""
    text = text.removeprefix("\ufeff")
    if "\r" in text and "\n" not in text:
        text = text.replace("\r", "\n")  # old Mac line ends: CR alone
    if "%" in text:
        spans = _percent_lines(text)
        if spans and not text[: spans[0][0]].strip() and len(spans) > 1:
            text, spans = text[: spans[1][0]], spans[:1]
        for lo, hi in reversed(spans):
            text = text[:lo] + text[hi:]
    if "/" in text:
        text = _BLOCK_DELETE.sub("", text) if block_delete else _BLOCK_DELETE_MARK.sub(r"\1", text)
    if "(" in text or ";" in text:
        text = _COMMENT.sub("", text)
    end = _END.search(text)
    if end is not None:
        cut = text.find("\n", end.end())
        text = text if cut < 0 else text[:cut]
    return _without_program_number(text)


def _without_program_number(text: str) -> tuple[str, bool]:
    """``text`` with an ``O1001`` line blanked where it is the first line with words."""
    if "O" not in text and "o" not in text:
        return text, False
    start = len(text) - len(text.lstrip())
    lo = text.rfind("\n", 0, start) + 1
    hi = text.find("\n", lo)
    hi = len(text) if hi < 0 else hi
    if _PROGRAM_NUMBER.match(text[lo:hi]) is None:
        return text, False
    return text[:lo] + text[hi:], True


def _bytes_of(text: str) -> np.ndarray:
    """The text as upper-case ASCII codes without blanks (``?`` for anything else)."""
    codes = np.frombuffer(text.encode("ascii", "replace"), dtype=np.uint8)
    codes = codes[(codes != 32) & (codes != 9) & (codes != 13) & (codes != 11) & (codes != 12)]
    lower = (codes >= 97) & (codes <= 122)
    return np.where(lower, codes - 32, codes).astype(np.uint8)


def _are_words(codes: np.ndarray, letter: np.ndarray, end: np.ndarray) -> bool:
    """True if ``codes`` is words (a letter, then a number: a sign, digits with at most one
    dot, at least one digit) and line ends only. Checked on whole arrays, so that the scan
    for the error message runs only when there is one."""
    digit = (codes >= 48) & (codes <= 57)
    dot = codes == 46
    sign = (codes == 43) | (codes == 45)
    number = digit | dot | sign
    if not np.all(number | letter | end):
        return False
    padded = np.r_[codes, 10, 10, 10]  # so that p + 3 exists after every letter
    at = np.flatnonzero(letter)
    c1, c2, c3 = padded[at + 1], padded[at + 2], padded[at + 3]

    def is_digit(c: np.ndarray) -> np.ndarray:
        return (c >= 48) & (c <= 57)

    is_sign = (c1 == 43) | (c1 == 45)
    # A number without a digit is at most a sign and a dot: the first digit comes by p + 3.
    ok = is_digit(c1) | ((c1 == 46) & is_digit(c2))
    ok |= is_sign & (is_digit(c2) | ((c2 == 46) & is_digit(c3)))
    if not np.all(ok):
        return False
    # A sign comes right after a letter; a number never right after a line end or at the start.
    if np.any(sign[1:] & ~letter[:-1]) or (len(codes) and (number[0] or sign[0])):
        return False
    if np.any(number[1:] & end[:-1]):
        return False
    # At most one dot a number: two dots with no letter or line end between them.
    breaks = np.flatnonzero(letter | end)
    dots = np.flatnonzero(dot)
    return not np.any(np.diff(np.searchsorted(breaks, dots)) == 0)


# Other controllers' languages, told by a line of theirs (the words below never start an
# RS274NGC line): Heidenhain's conversational (Klartext) and Siemens' (Sinumerik) programs.
_DIALECTS = (
    (re.compile(r"^\d*BEGINPGM|^\d*BLKFORM|^\d*TOOLCALL|^\d*CYCLDEF"), "Heidenhain conversational"),
    (
        re.compile(r"^(?:N\d+)?(?:TRAORI|TRAFOOF|CYCLE\d|MCALL|DEF|PROC|.*[A-Z]=)"),
        "Siemens Sinumerik",
    ),
)


def _dialect_hint(text: str) -> str:
    for pattern, name in _DIALECTS:
        if pattern.match(text):
            return (
                f"this reads as {name} code, not RS274NGC G-code: post the program for LinuxCNC "
                "or a Fanuc-style controller (or as APT CL)"
            )
    return ""


def _first_bad(clean: str, source: str) -> Exception:
    """The error for the first line of ``clean`` that is not made of words."""
    for number, line in enumerate(clean.split("\n"), start=1):
        text = _SPACE.sub("", line).upper()
        hint = _dialect_hint(text)
        if hint:
            return program_error(source, number, text[:24], hint)
        for char in "#[()":
            if char in text:
                return program_error(source, number, text[:24], _SPECIAL[char])
        if text.startswith("O"):
            return program_error(source, number, text[:24], _O_WORDS)
        pos = 0
        while pos < len(text):
            word = _WORD.match(text, pos)
            if word is None:
                char = text[pos]
                # Control bytes shown as "?": the message stays one line a terminal prints.
                tail = "".join(c if c.isprintable() else "?" for c in text[pos : pos + 12])
                what = (
                    _SPECIAL.get(char)
                    or _NOT_TEXT.get(char)
                    or (
                        f"a letter without a number (found {tail!r}); expected words such as G1, "
                        "X-11.56, A0."
                        if char.isalpha()
                        else f"{char!r} where a word (a letter and a number) was expected"
                    )
                )
                return program_error(source, number, tail, what)
            pos = word.end()
    return program_error(source, None, "", "unreadable text")  # pragma: no cover


def read_words(text: str, source: str, *, block_delete: bool = True) -> NgcWords:
    """All words of an RS274NGC text (module docstring); raises `ScenarioError` naming the
    line and word of the first thing that is not a word."""
    clean, program_number = _program_text(text, block_delete)
    codes = _bytes_of(clean)
    letter = (codes >= 65) & (codes <= 90)
    end = codes == LINE_END
    if not _are_words(codes, letter, end):
        raise _first_bad(clean, source)
    spaced = codes.copy()
    spaced[letter | end] = 32
    values = np.fromstring(spaced.tobytes(), sep=" ") if np.any(letter) else np.zeros(0)
    ends = np.flatnonzero(end)
    line = np.searchsorted(ends, np.flatnonzero(letter)) + 1
    if not np.all(np.isfinite(values)):
        raise _not_finite(clean, source, line, values)
    n_lines = len(ends) + 1
    return NgcWords(line, codes[letter].astype(np.int64), values, n_lines, program_number)


def _not_finite(clean: str, source: str, line: np.ndarray, values: np.ndarray) -> Exception:
    """The error for the first word whose number is beyond a double (more than 308 digits
    before its dot reads as inf): its line and the word, cut."""
    k = int(np.argmin(np.isfinite(values)))
    text = _SPACE.sub("", clean.split("\n")[int(line[k]) - 1]).upper()
    word = list(_WORD.finditer(text))[k - int(np.searchsorted(line, line[k]))].group(0)
    digits = sum(c.isdigit() for c in word)
    shown = word if len(word) <= 16 else f"{word[:12]}..."
    return program_error(
        source,
        int(line[k]),
        shown,
        f"a number of {digits} digits, beyond the largest a double holds (1.8e308); expected "
        "a finite number",
    )
