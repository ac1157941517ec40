"""A seeded fuzz of every input the command line reads: each case runs or is refused clearly.

Inputs (`seed_inputs`): the G-code and APT programs of ``scenarios/programs`` and a few small
ones in the shapes CAM posts write, every scenario TOML of ``scenarios/`` (with the programs
it names beside it; run, and posted with ``machine-sim post``; the paper's through ``machine-sim
table``), controller limits files (LinuxCNC INI and TOML), a machine model of one's own (the
AC trunnion's MJCF and limits TOML, ``--machine FILE.xml``) and sweep specs. Each is
mutated (`mutations`, seeded): lines deleted, duplicated or swapped; one number replaced by
NaN, inf, a huge number, -0 or nothing; a word letter replaced; the text truncated mid-line;
random printable and non-printable bytes inserted; CRLF line ends; for TOML, every key's value
replaced by a wrong type, NaN, inf, 0, a negative, 1e308, an empty string or array, an unknown
key added to every table and a table duplicated. The command line's own flags are fuzzed too
(`flag_cases`). Run to the end: a tiny program's mutations (`tiny_program_runs`), the short
programs' in a mode drawn for each (`program_runs`), and every numeric key of ``[machine]``,
``[program]`` and ``[servo]`` at each end of its valid range (`bound_runs`).

Each case (`check`) is run as ``machine-sim run FILE`` would run it, up to the servo loop
(`prepare`: the flags parsed, the scenario read and validated, the machine and its limits
loaded, `run.build_path`; a program's feed timing too, where it is short), inside the
command line's own exception mapping (`machine_sim.cli.exit_code`), or through the real
``machine_sim.cli.main`` to the end (``Case.full``). A case passes when it ends in exit 0, 1
or 2; with 1 or 2 its message has no traceback and names the file (or the flag) and the line,
key or flag; with 0 only if the input can be valid (a NaN, an unknown key, a duplicated table
or a value of the wrong type never is).

``python -m machine_sim.bench input_fuzz`` runs a larger draw than CI's
(``tests/test_fuzz_inputs.py``) and prints the counts and each defect found.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import io
import json
import math
import re
import sys
import tempfile
import time
import tomllib
import typing
import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from machine_sim import cli
from machine_sim._paths import MODEL_DIR, SCENARIO_DIR
from machine_sim.bench import cam_shapes

__all__ = [
    "Case",
    "Verdict",
    "bound_runs",
    "check",
    "flag_cases",
    "mutations",
    "prepare",
    "program_runs",
    "run",
    "seed_inputs",
    "tiny_program_runs",
    "toml_text",
]

SCENARIOS = SCENARIO_DIR
PROGRAMS = SCENARIOS / "programs"
# A program longer than this many bytes is read and built only, not timed (keeps a case cheap).
_TIME_BELOW_BYTES = 6_000
# A whole number token: in TOML and INI text (not part of a key or another number), and in a
# program after its word's letter, a slash, a comma or a blank.
_NUMBER = re.compile(r"(?<![\w.+-])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")
_WORD_NUMBER = re.compile(r"(?<=[A-Za-z/,=\s])[-+]?(?:\d+\.?\d*|\.\d+)(?![\d.])")
_LINE_OR_WHOLE = re.compile(
    r"\bline \d+|\bmove \d+|\bpoint \d+|no moves|no GOTO|binary|UTF-8|empty|a directory|"
    r"no such|\bcycle \d+"
)

# --- small inputs written for machine-sim (the CAM posts' shapes: `bench.cam_shapes`) ------

_LIMITS_INI = """\
# A hobby trunnion's limits, LinuxCNC 2.9 style (written for machine-sim)
[TRAJ]
COORDINATES = X Y Z A C
LINEAR_UNITS = mm
ANGULAR_UNITS = degree
[JOINT_0]
MAX_VELOCITY = 20.0
MAX_ACCELERATION = 300.0
[JOINT_1]
MAX_VELOCITY = 20.0
MAX_ACCELERATION = 300.0
[JOINT_2]
MAX_VELOCITY = 20.0
MAX_ACCELERATION = 300.0
[AXIS_A]
MAX_VELOCITY = 30.0
MAX_ACCELERATION = 300.0
[AXIS_C]
MAX_VELOCITY = 30.0
MAX_ACCELERATION = 300.0
MAX_JERK = 30000.0
"""
_LIMITS_TOML = """\
[axes.X]
velocity_mm_s = 20.0
acceleration_mm_s2 = 300.0
jerk_mm_s3 = 30000.0
[axes.C]
velocity_deg_s = 30.0
acceleration_deg_s2 = 300.0
"""
# The program a limits file is tried on (tiny: its feed timing is cheap).
_SMALL_PROGRAM = "G21 G90 G94\nG0 Z-300.\nM428\nG0 X-20. Y0. Z5. A0 C0\nG1 X0 F1200\nM30\n"
# A tiny program of CAM's shapes (an arc, a 5-axis move, G93, a zero-length last rapid): its
# mutations run to the end, through the servo loop (0.15 s each).
_TINY_PROGRAM = """\
G21 G90 G94 G17
G0 Z-300.
M428
G0 X-20. Y0. Z5. A0 C0
G1 Z0. F600
G1 X0 F1200
G2 X5. Y5. I0 J5.
G1 X5 Y5 A5 C20
G93
G1 X0 Y5 C40 F60
G94
G0 Z5
G0 X0 Y5 Z5
M30
"""
_SWEEP = """\
name = "fuzz_sweep"
base = "base.toml"
stage = "geometry"
[parameters]
n = [2, 3]
method = ["ci", "mi"]
"""
_SWEEP_BASE = '[surface]\npaper = "bicubic"\n[toolpath]\nn = 2\ndirection = "u"\n'


@dataclass(frozen=True)
class Case:
    """One input: the files to write in a fresh directory (name -> bytes; the first is the
    one the command reads), the command line (``{dir}`` stands for that directory), what a
    refusal's message must contain besides the file, whether the input is certainly invalid
    (exit 0 is then a defect) and whether it runs to the end through `cli.main`."""

    id: str
    files: dict[str, bytes]
    argv: tuple[str, ...]
    names: tuple[str, ...] = ()
    invalid: bool = False
    full: bool = False
    named: str = ""  # what a refusal must name: the file (default: the first file's name)
    # A program run to the end (``full``) only if its F words ask for at most this many
    # seconds: a valid mutation may ask for an hour (F7.2 deg/min for F7200), which runs but
    # would hold the fuzz for minutes; such a case is read and planned, and counted as exit 0.
    max_programmed_s: float | None = None

    def with_first(self, id: str, data: bytes, *, invalid: bool, names: Sequence[str] = ()) -> Case:
        """This case with its first file's bytes replaced (a mutation)."""
        first = next(iter(self.files))
        files = {**self.files, first: data}
        return dataclasses.replace(self, id=id, files=files, invalid=invalid, names=tuple(names))


@dataclass(frozen=True)
class Verdict:
    """How a case ended: the exit code, what the command printed on stderr (cut), the
    seconds it took and the defect found (None: the case passed)."""

    case: str
    rc: int
    stderr: str
    seconds: float
    defect: str | None


# --- the seed inputs ---------------------------------------------------------------------------


def _program_case(name: str, data: bytes) -> Case:
    return Case(f"program:{name}", {name: data}, ("run", "{dir}/" + name))


def _named_files(path: Path, doc: dict[str, Any]) -> dict[str, bytes]:
    """The files a scenario or sweep names (its program, its base and the base's program),
    by their paths relative to it."""
    files: dict[str, bytes] = {}
    program = doc.get("program")
    if isinstance(program, dict) and isinstance(program.get("path"), str):
        files[program["path"]] = (path.parent / program["path"]).read_bytes()
    if isinstance(doc.get("base"), str):
        base = path.parent / doc["base"]
        files[doc["base"]] = base.read_bytes()
        inner = _named_files(base, tomllib.loads(base.read_text(encoding="utf-8")))
        files.update({str(Path(doc["base"]).parent / k): v for k, v in inner.items()})
    return files


def _scenario_case(path: Path) -> Case:
    """A scenario of ``scenarios/`` and every file it names, laid out as there."""
    data = path.read_bytes()
    doc = tomllib.loads(data.decode("utf-8"))
    files = {path.name: data, **_named_files(path, doc)}
    if "parameters" in doc:
        argv: tuple[str, ...] = ("sweep", "{dir}/" + path.name, "--out", "{dir}/out")
    else:
        argv = ("run", "{dir}/" + path.name)
    return Case(f"{argv[0]}:{path.relative_to(SCENARIOS)}", files, argv)


def seed_inputs() -> list[Case]:
    """Every input kind the command line reads, valid as written."""
    cases = [
        _program_case(p.name, p.read_bytes())
        for p in sorted(PROGRAMS.iterdir())
        if p.suffix in (".ngc", ".cl") and p.stat().st_size < 30_000
    ]
    # The CAM posts' shapes tests/test_cam_posts.py checks by hand, run directly; the Fanuc
    # shape (axis values, TCP off) by the scenario that gives its G54 (the program the first
    # file: the one mutated).
    cases += [
        _program_case("fusion_shape.ngc", cam_shapes.FUSION.encode()),
        Case(
            "program:fanuc_shape.nc",
            {
                "fanuc_shape.nc": cam_shapes.FANUC_STYLE.encode(),
                "fanuc_shape.toml": cam_shapes.scenario_toml(
                    "fanuc_shape.nc", cam_shapes.FANUC_KEYS
                ).encode(),
            },
            ("run", "{dir}/fanuc_shape.toml"),
        ),
        _program_case("nx_shape.cls", cam_shapes.NX_CLSF.encode()),
        _program_case("catia_shape.aptsource", cam_shapes.CATIA_APT.encode()),
        _program_case("catia_shape.apt", cam_shapes.CATIA_APT.encode()),
    ]
    cases += [_scenario_case(p) for p in sorted(SCENARIOS.rglob("*.toml"))]
    small = _SMALL_PROGRAM.encode()
    for name, text in (("hobby.ini", _LIMITS_INI), ("hobby.toml", _LIMITS_TOML)):
        files = {name: text.encode(), "small.ngc": small}
        cases.append(
            Case(f"limits:{name}", files, ("run", "{dir}/small.ngc", "--limits", "{dir}/" + name))
        )
    # A machine model of one's own (--machine FILE.xml, its limits FILE.toml beside it):
    # the packaged AC trunnion's two files, each mutated in turn.
    model = {name: (MODEL_DIR / f"trunnion_ac{Path(name).suffix}").read_bytes()
             for name in ("m.xml", "m.toml")}  # fmt: skip
    for first, second in (("m.xml", "m.toml"), ("m.toml", "m.xml")):
        files = {first: model[first], second: model[second], "small.ngc": small}
        argv = ("run", "{dir}/small.ngc", "--machine", "{dir}/m.xml")
        cases.append(Case(f"model:{first}", files, argv))
    # The same scenarios through `machine-sim post` (every one posts in < 0.2 s) and the
    # paper's through `machine-sim table`, to the end.
    for case in [c for c in cases if c.id.startswith("run:")]:
        name = case.argv[1]
        post = ("post", name, "--out", "{dir}/posted.ngc")
        cases.append(dataclasses.replace(case, id="post:" + case.id[4:], argv=post, full=True))
        if case.id.startswith("run:paper_"):
            table = ("table", name)
            cases.append(dataclasses.replace(case, id="table:" + case.id[4:], argv=table,
                                             full=True))  # fmt: skip
    files = {"fuzz_sweep.toml": _SWEEP.encode(), "base.toml": _SWEEP_BASE.encode()}
    cases.append(Case("sweep:fuzz_sweep.toml", files, ("sweep", "{dir}/fuzz_sweep.toml",
                                                       "--out", "{dir}/out")))  # fmt: skip
    return cases


# --- mutations ---------------------------------------------------------------------------------

_MODES = ("tcp", "axis", "vector", "mi")
_MAX_RUN_S = 60.0  # a mutated program run to the end if it asks for at most a minute
_MI_BELOW_BYTES = 2000
_BAD_NUMBERS = ("nan", "NaN", "inf", "-inf", "1e308", "1" + "0" * 400, "-0", "", "0", "-1")
_NUMBER_INVALID = {"nan", "NaN", "inf", "-inf", ""}


def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True)


def _is_toml(name: str) -> bool:
    return name.endswith(".toml")


def _is_apt(name: str) -> bool:
    return Path(name).suffix in (".cl", ".cls", ".apt", ".aptsource")


def _numbers(name: str) -> re.Pattern[str]:
    return _NUMBER if name.endswith((".toml", ".ini", ".xml")) else _WORD_NUMBER


def _code_spans(line: str, name: str) -> str:
    """The part of a line a reader takes as words (comments cut), for number mutations."""
    if _is_toml(name):
        return line.split("#", 1)[0]
    if name.endswith(".ini"):
        return "" if line.lstrip().startswith(("#", ";", "[")) else line.split("#", 1)[0]
    if name.endswith(".xml"):
        return line
    if _is_apt(name):
        return line.split("$$", 1)[0]
    if line.lstrip().startswith("/"):  # block delete: a line never read
        return ""
    out, depth = [], 0
    for ch in line.split(";", 1)[0]:
        depth += ch == "("
        out.append(" " if depth else ch)
        depth -= ch == ")" and depth > 0
    return "".join(out)


def _bytes_mutation(kind: str, data: bytes, rng: np.random.Generator) -> bytes | None:
    """Lines deleted, duplicated or swapped, the file truncated, or bytes inserted (None:
    the file is too short for ``kind``)."""
    lines = _lines(data)
    i = int(rng.integers(len(lines))) if lines else 0
    if kind == "delete" and lines:
        return b"".join(lines[:i] + lines[i + 1 :])
    if kind == "duplicate" and lines:
        return b"".join(lines[: i + 1] + lines[i:])
    if kind == "swap" and len(lines) > 1:
        j = int(rng.integers(len(lines)))
        swapped = list(lines)
        swapped[i], swapped[j] = swapped[j], swapped[i]
        return b"".join(swapped)
    if kind == "truncate" and len(data) > 1:
        return data[: int(rng.integers(1, len(data)))]
    if kind == "insert":
        at = int(rng.integers(len(data) + 1))
        size = int(rng.integers(1, 6))
        printable = rng.random() < 0.5
        junk = rng.integers(32, 127, size=size) if printable else rng.integers(0, 256, size=size)
        return data[:at] + bytes(junk.astype(np.uint8)) + data[at:]
    return None


def _word_mutation(
    kind: str, name: str, text: str, rng: np.random.Generator
) -> tuple[str, str, bool] | None:
    """One number replaced, or one word letter: (the text, a label, certainly invalid);
    None where the file has none."""
    if kind == "letter":
        spots = [m.start() for m in re.finditer(r"[A-Z](?=[-+.\d])", text)]
        if not spots:
            return None
        at = spots[int(rng.integers(len(spots)))]
        letter = chr(ord("A") + int(rng.integers(26)))
        return text[:at] + letter + text[at + 1 :], "", False
    src = text.splitlines(keepends=True)
    found = [
        (n_line, m)
        for n_line, line in enumerate(src)
        for m in _numbers(name).finditer(_code_spans(line, name))
    ]
    if not found:
        return None
    n_line, m = found[int(rng.integers(len(found)))]
    value = _BAD_NUMBERS[int(rng.integers(len(_BAD_NUMBERS)))]
    src[n_line] = src[n_line][: m.start()] + value + src[n_line][m.end() :]
    # G-code: a letter without a number, or NaN's letters; APT and INI files have statements
    # and keys without effect, TOML strings that hold numbers.
    bad = value in _NUMBER_INVALID and not (_is_toml(name) or _is_apt(name))
    bad = bad and not name.endswith((".ini", ".xml"))  # MJCF: NaN in a colour is harmless
    return "".join(src), f"({value[:8]}@line {n_line + 1})", bad


def _text_mutations(case: Case, rng: np.random.Generator, n: int) -> Iterator[Case]:
    """``n`` seeded mutations of the first file of ``case`` as lines of text."""
    name = next(iter(case.files))
    data = case.files[name]
    text = data.decode("utf-8", errors="replace")
    kinds = ("delete", "duplicate", "swap", "number", "letter", "truncate", "insert", "insert")
    program = case.argv[:1] == ("run",) and not _is_toml(name) and not name.endswith(".ini")
    seed_case = case
    # A program is read in every mode (each builds its path its own way); mi, whose path
    # costs seconds on a program of 40 moves, on the short ones.
    modes = _MODES if len(data) < _MI_BELOW_BYTES else _MODES[:3]
    for k in range(n):
        if program:
            mode = modes[int(rng.integers(len(modes)))]
            case = dataclasses.replace(seed_case, argv=(*seed_case.argv, "--mode", mode))
        kind = kinds[int(rng.integers(len(kinds)))]
        tag = f"{case.id}/{kind}#{k}" + (f"[{case.argv[-1]}]" if program else "")
        if kind in ("number", "letter"):
            word = _word_mutation(kind, name, text, rng)
            if word is not None:
                yield case.with_first(tag + word[1], word[0].encode(), invalid=word[2])
            continue
        mutated = _bytes_mutation(kind, data, rng)
        if mutated is not None:
            yield case.with_first(tag, mutated, invalid=False)


def _whole_file_mutations(case: Case) -> Iterator[Case]:
    """The whole-file cases of ``case``'s first file: empty, binary, not UTF-8, CRLF, a BOM."""
    name = next(iter(case.files))
    data = case.files[name]
    yield case.with_first(f"{case.id}/empty", b"", invalid=True)
    yield case.with_first(f"{case.id}/binary", b"\x00\x01\x02\xff" + data[:64], invalid=True)
    yield case.with_first(f"{case.id}/latin1", data + b"(caf\xe9)\n", invalid=False)
    crlf = data.replace(b"\r\n", b"\n").replace(b"\n", b"\r\n")
    yield case.with_first(f"{case.id}/crlf", crlf, invalid=False)
    yield case.with_first(f"{case.id}/bom", b"\xef\xbb\xbf" + data, invalid=False)


def _digits_and_long_line(case: Case, line_bytes: int) -> Iterator[Case]:
    """A number of 5 000 digits, and a line of ``line_bytes`` at the end of the first file."""
    name = next(iter(case.files))
    data = case.files[name]
    text = data.decode("utf-8", errors="replace")
    lines = text.splitlines(keepends=True)
    found = ((n, m) for n, line in enumerate(lines)
             for m in _numbers(name).finditer(_code_spans(line, name)))  # fmt: skip
    first = next(found, None)
    if first is not None:
        n, m = first
        lines[n] = lines[n][: m.start()] + "7" * 5000 + ".5" + lines[n][m.end() :]
        yield case.with_first(f"{case.id}/5000-digits", "".join(lines).encode(), invalid=False)
    if _is_toml(name):
        long_line = b'\nlong = "' + b"x" * line_bytes + b'"\n'
        yield case.with_first(f"{case.id}/long-line", data + long_line, invalid=True)
    elif name.endswith(".ini"):
        yield case.with_first(f"{case.id}/long-line", data + b"\n# " + b"x" * line_bytes + b"\n",
                              invalid=False)  # fmt: skip
    else:
        comment = b"\n(" + b"x" * line_bytes + b")\n"
        if _is_apt(name):
            comment = b"\n$$ " + b"x" * line_bytes + b"\n"
        yield case.with_first(f"{case.id}/long-line", data + comment, invalid=False)


# --- TOML-aware mutations ----------------------------------------------------------------------

_WRONG_VALUES: tuple[tuple[str, Any, bool], ...] = (
    # (label, value, certainly invalid wherever it goes)
    ("nan", math.nan, True),
    ("inf", math.inf, False),  # a few keys take inf ("no limit")
    ("-inf", -math.inf, True),
    ("zero", 0, False),
    ("negative", -1.5, False),
    ("huge", 1e308, False),
    ("empty-string", "", False),
    ("empty-array", [], False),
    ("string", "fuzz", False),
    ("bool", True, False),
    ("table", {"x": 1}, True),
)


def _leaves(doc: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[tuple[Any, ...], Any]]:
    if isinstance(doc, dict):
        for key, value in doc.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(doc, list) and doc and all(isinstance(x, dict) for x in doc):
        for i, value in enumerate(doc):
            yield from _leaves(value, (*path, i))
    else:
        yield path, doc


def _tables(doc: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    if isinstance(doc, dict):
        yield path
        for key, value in doc.items():
            yield from _tables(value, (*path, key))
    elif isinstance(doc, list) and doc and all(isinstance(x, dict) for x in doc):
        for i, value in enumerate(doc):
            yield from _tables(value, (*path, i))


def _set(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    out = json.loads(json.dumps(doc, allow_nan=True))  # a deep copy
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def _same_type(old: Any, new: Any) -> bool:
    if isinstance(old, bool) or isinstance(new, bool):
        return isinstance(old, bool) and isinstance(new, bool)
    if isinstance(old, int | float) and isinstance(new, int | float):
        return True
    return type(old) is type(new)


def _key_name(path: tuple[Any, ...]) -> str:
    return str(next((p for p in reversed(path) if isinstance(p, str)), ""))


def _toml_mutations(case: Case, rng: np.random.Generator, per_key: int) -> Iterator[Case]:
    """Every key of the first file's TOML given ``per_key`` wrong values, an unknown key in
    every table, and a table duplicated."""
    name = next(iter(case.files))
    doc = tomllib.loads(case.files[name].decode("utf-8"))
    for path, old in _leaves(doc):
        if not path:
            continue
        picks = rng.choice(len(_WRONG_VALUES), size=min(per_key, len(_WRONG_VALUES)), replace=False)
        for pick in picks:
            label, value, invalid = _WRONG_VALUES[int(pick)]
            if isinstance(old, list) and old and not isinstance(value, list | dict):
                # A value of the list's elements in place of the first.
                new_doc = _set(doc, (*path, 0), value)
                invalid = invalid or not _same_type(old[0], value)
            else:
                new_doc = _set(doc, path, value)
                invalid = invalid or not (_same_type(old, value) or isinstance(old, list))
            key = ".".join(str(p) for p in path)
            yield case.with_first(
                f"{case.id}/{key}={label}",
                toml_text(new_doc).encode(),
                invalid=invalid,
                names=(_key_name(path),),
            )
    for path in _tables(doc):
        node = doc
        for key in path:
            node = node[key]
        if "fuzz_unknown_key" in node:
            continue
        new_doc = (
            _set(doc, (*path, "fuzz_unknown_key"), 1) if path else {**doc, "fuzz_unknown_key": 1}
        )
        if path and path[0] in ("set",):  # a sweep's [set] table: any scenario key path
            continue
        yield case.with_first(
            f"{case.id}/unknown-key@[{'.'.join(str(p) for p in path)}]",
            toml_text(new_doc).encode(),
            invalid=True,
            names=("fuzz_unknown_key",),
        )
    text = case.files[name].decode("utf-8")
    headers = [m for m in re.finditer(r"(?m)^\[[^\[\]]+\]\s*$", text)]
    if headers:
        m = headers[int(rng.integers(len(headers)))]
        dup = text + "\n" + m.group(0) + "\n"
        yield case.with_first(f"{case.id}/duplicate-table", dup.encode(), invalid=True,
                              names=(m.group(0).strip(),))  # fmt: skip


def _toml_float(value: float) -> str:
    if math.isnan(value):
        return "nan"
    return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return _toml_float(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        items = (f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    if isinstance(value, int | str):
        return str(value) if isinstance(value, int) else json.dumps(value, ensure_ascii=False)
    raise TypeError(f"no TOML for {value!r}")


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def toml_text(doc: dict[str, Any], prefix: str = "") -> str:
    """``doc`` written as TOML (tables as ``[a.b]``, arrays of tables as ``[[a]]``)."""
    lines = [
        f"{_toml_key(k)} = {_toml_value(v)}"
        for k, v in doc.items()
        if not isinstance(v, dict) and not _is_table_array(v)
    ]
    for k, v in doc.items():
        name = f"{prefix}{_toml_key(k)}"
        if isinstance(v, dict):
            lines += ["", f"[{name}]", toml_text(v, name + ".")]
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{name}]]", toml_text(item, name + ".")]
    return "\n".join(line for line in lines if line != "" or True).strip("\n") + "\n"


def program_runs(seeds: Sequence[Case], seed: int, n: int) -> list[Case]:
    """``n`` seeded mutations of each program seed input under 3 kB, each run to the end by
    `cli.main` (the servo loop too) in a mode drawn for it, and ``machine-sim compare`` of
    the tiny program's (every mode)."""
    out: list[Case] = []
    for case in seeds:
        name = next(iter(case.files))
        if not case.id.startswith("program:") or len(case.files[name]) > 3000:
            continue
        whole = dataclasses.replace(case, id="whole" + case.id[len("program"):],
                                    argv=(*case.argv, "--quiet"), full=True,
                                    max_programmed_s=_MAX_RUN_S)  # fmt: skip
        rng = np.random.default_rng([seed, zlib.crc32(whole.id.encode())])
        out += list(_text_mutations(whole, rng, n))
    tiny = Case("compare:tiny.ngc", {"tiny.ngc": _TINY_PROGRAM.encode()},
                ("compare", "{dir}/tiny.ngc"), full=True)  # fmt: skip
    rng = np.random.default_rng([seed, zlib.crc32(tiny.id.encode())])
    return out + list(_text_mutations(tiny, rng, n))


def tiny_program_runs(seed: int, n: int) -> list[Case]:
    """``n`` seeded mutations of a tiny program, each run to the end by `cli.main`."""
    tiny = Case("tiny:tiny.ngc", {"tiny.ngc": _TINY_PROGRAM.encode()},
                ("run", "{dir}/tiny.ngc", "--quiet"), full=True,
                max_programmed_s=_MAX_RUN_S)  # fmt: skip
    rng = np.random.default_rng([seed, zlib.crc32(tiny.id.encode())])
    return [tiny, *_text_mutations(tiny, rng, n)]


def _bounds(field: Any) -> tuple[type, float | None, bool, float | None, bool] | None:
    """A numeric field's type and bounds: (int or float, low, low excluded, high, high
    excluded), from its metadata or that of the ``Annotated`` type in its ``X | None``."""
    import annotated_types as at  # noqa: PLC0415  (pydantic's own dependency)

    annotation, metadata = field.annotation, list(field.metadata)
    if typing.get_origin(annotation) is dict:
        return None
    if typing.get_origin(annotation) is list:  # [x, y, z]: its numbers' bounds
        metadata = []
    for arg in typing.get_args(annotation):
        inner = typing.get_args(arg)
        if arg in (int, float):
            annotation = arg
        elif inner and inner[0] in (int, float):
            annotation = inner[0]
            metadata += [m for extra in inner[1:] for m in getattr(extra, "metadata", [extra])]
    if annotation not in (int, float):
        return None
    low = high = None
    low_open = high_open = False
    for m in metadata:
        bound = typing.cast(float, getattr(m, type(m).__name__.lower(), math.nan))
        if isinstance(m, at.Ge) and (low is None or bound >= low):
            low, low_open = float(bound), False
        elif isinstance(m, at.Gt) and (low is None or bound > low):
            low, low_open = float(bound), True
        elif isinstance(m, at.Le):
            high, high_open = float(bound), False
        elif isinstance(m, at.Lt):
            high, high_open = float(bound), True
    return annotation, low, low_open, high, high_open


def _extremes(kind: type, low: float | None, low_open: bool, high: float | None,
              high_open: bool) -> list[int | float]:  # fmt: skip
    """The valid values at a field's two ends: the bound, or next to an excluded one."""
    out: list[int | float] = []
    for bound, is_open, toward in ((low, low_open, 1.0), (high, high_open, -1.0)):
        if bound is None:
            continue
        if kind is int:
            out.append(int(bound) + (int(toward) if is_open else 0))
        else:
            out.append(bound + toward * max(abs(bound) * 1e-9, 1e-9) if is_open else bound)
    return out


def bound_runs(limit: int | None = None) -> list[Case]:
    """The tiny program run to the end with one key of ``[machine]``, ``[machine.limits]``,
    ``[program]``, ``[servo]`` (ideal and cascade) or ``[servo.axes.X]`` at one end of its
    valid range: valid input, so each must end in a result (exit 0) or exit 1 / 2 naming the
    cycle and axis of the stage that could not go on (a servo at Kv 1e-9 runs away)."""
    from machine_sim.machine.servo_schema import ServoAxisSpec, ServoSpec  # noqa: PLC0415
    from machine_sim.scenario import LimitsSpec, MachineSpec, ProgramSpec  # noqa: PLC0415

    sections: list[tuple[str, Any, dict[str, Any]]] = [
        ("machine", MachineSpec, {}),
        ("machine.limits", LimitsSpec, {}),
        ("program", ProgramSpec, {"path": "tiny.ngc"}),
        ("servo", ServoSpec, {}),
        ("servo", ServoSpec, {"structure": "cascade"}),
        ("servo.axes.X", ServoAxisSpec, {}),
    ]
    skip = {"path_axis_tolerance_deg"}  # meaningful only beside path_tolerance_mm: below
    cases: list[Case] = []
    for section, model, base in sections:
        for key, field in model.model_fields.items():
            bounds = _bounds(field)
            if bounds is None or key in skip:
                continue
            as_list = typing.get_origin(field.annotation) is list
            for end in _extremes(*bounds):
                value: Any = [end, end, end] if as_list else end
                doc: dict[str, Any] = {"program": {"path": "tiny.ngc"}}
                node = doc
                for part in section.split("."):
                    node = node.setdefault(part, {})
                node.update(base)
                node[key] = value
                if section == "program" and key == "path_tolerance_mm":
                    node["path_axis_tolerance_deg"] = 10.0
                label = "cascade " if base.get("structure") == "cascade" else ""
                cases.append(Case(
                    f"bound:[{section}] {label}{key} = {value!r}",
                    {"b.toml": toml_text(doc).encode(), "tiny.ngc": _TINY_PROGRAM.encode()},
                    ("run", "{dir}/b.toml", "--quiet"),
                    full=True,
                ))  # fmt: skip
    return cases[:limit]


def mutations(
    seeds: Sequence[Case], seed: int, *, per_file: int, per_key: int, long_line_bytes: int
) -> list[Case]:
    """The seeded mutations of every seed input (module docstring)."""
    out: list[Case] = []
    for case in seeds:
        # Each seed input its own stream: its mutations do not depend on the others.
        rng = np.random.default_rng([seed, zlib.crc32(case.id.encode())])
        out += list(_text_mutations(case, rng, per_file))
        out += list(_whole_file_mutations(case))
        out += list(_digits_and_long_line(case, long_line_bytes))
        if _is_toml(next(iter(case.files))):
            out += list(_toml_mutations(case, rng, per_key))
    return out


# --- the command line's flags ------------------------------------------------------------------


def flag_cases() -> list[Case]:
    """The command line's own flags with values that cannot work (and a few that can)."""
    prog = {"p.ngc": _SMALL_PROGRAM.encode()}
    run = ("run", "{dir}/p.ngc")
    bad: list[tuple[str, tuple[str, ...], str]] = [
        ("workers-0", (*run, "--workers", "0"), "--workers"),
        ("workers-neg", (*run, "--workers", "-2"), "--workers"),
        ("workers-word", (*run, "--workers", "two"), "--workers"),
        ("workers-huge", (*run, "--workers", "9" * 30), "--workers"),
        ("dask-no-scheme", (*run, "--dask", "nowhere:1"), "--dask"),
        ("dask-empty", (*run, "--dask", ""), "--dask"),
        ("dask-port-word", (*run, "--dask", "tcp://127.0.0.1:x"), "--dask"),
        ("dask-port-range", (*run, "--dask", "tcp://127.0.0.1:99999"), "--dask"),
        ("dask-with-workers", (*run, "--dask", "tcp://127.0.0.1:1", "--workers", "2"), "--dask"),
        ("window-0", (*run, "--window-cycles", "0"), "--window-cycles"),
        ("window-1", (*run, "--window-cycles", "1"), "--window-cycles"),
        ("window-nan", (*run, "--window-cycles", "nan"), "--window-cycles"),
        ("window-float", (*run, "--window-cycles", "2.5"), "--window-cycles"),
        ("order-0", (*run, "--mode", "mi", "--order", "0"), "--order"),
        ("order-1", (*run, "--mode", "mi", "--order", "1"), "order"),
        ("order-9", (*run, "--mode", "mi", "--order", "9"), "order"),
        ("order-word", (*run, "--order", "x"), "--order"),
        ("mode-bad", (*run, "--mode", "fast"), "--mode"),
        ("machine-bad", (*run, "--machine", "nosuch"), "nosuch"),
        ("machine-path", (*run, "--machine", "{dir}/none.xml"), "none.xml"),
        ("limits-missing", (*run, "--limits", "{dir}/none.ini"), "none.ini"),
        ("limits-dir", (*run, "--limits", "{dir}"), "limits"),
        ("limits-suffix", (*run, "--limits", "{dir}/p.ngc"), "p.ngc"),
        ("arrays-suffix", (*run, "--arrays", "{dir}/a.csv"), "--arrays"),
        ("report-dir", (*run, "--report", "{dir}"), "--report"),
        ("rrd-dir", (*run, "--rrd", "{dir}"), "--rrd"),
        ("feed-plot-dir", (*run, "--feed-plot", "{dir}"), "--feed-plot"),
        ("missing-file", ("run", "{dir}/none.ngc"), "none.ngc"),
        ("a-directory", ("run", "{dir}"), "directory"),
        ("bad-suffix", ("run", "{dir}/p.txt"), "p.txt"),
        ("no-command", (), "COMMAND"),
        ("unknown-flag", (*run, "--speed", "3"), "--speed"),
        ("generate-minutes-nan", ("generate", "long", "--minutes", "nan", "--out", "{dir}/g.ngc"),
         "--minutes"),
        ("generate-minutes-0", ("generate", "long", "--minutes", "0", "--out", "{dir}/g.ngc"),
         "--minutes"),
        ("generate-minutes-huge", ("generate", "long", "--minutes", "1e308", "--out",
                                   "{dir}/g.ngc"), "--minutes"),
        ("generate-seed-neg", ("generate", "long", "--minutes", "0.05", "--seed", "-1", "--out",
                               "{dir}/g.ngc"), "--seed"),
        ("generate-tol-nan", ("generate", "long", "--minutes", "0.05", "--tolerance-mm", "nan",
                              "--out", "{dir}/g.ngc"), "--tolerance-mm"),
        ("generate-tol-0", ("generate", "long", "--minutes", "0.05", "--tolerance-mm", "0",
                            "--out", "{dir}/g.ngc"), "--tolerance-mm"),
        ("generate-tol-huge", ("generate", "long", "--minutes", "0.05", "--tolerance-mm", "50",
                               "--out", "{dir}/g.ngc"), "--tolerance-mm"),
        ("generate-out-dir", ("generate", "long", "--minutes", "0.05", "--out", "{dir}"),
         "--out"),
        ("post-chord-nan", ("post", "{dir}/s.toml", "--out", "{dir}/o.ngc", "--chord-tol-mm",
                            "nan"), "--chord-tol-mm"),
        ("post-chord-neg", ("post", "{dir}/s.toml", "--out", "{dir}/o.ngc", "--chord-tol-mm",
                            "-1"), "--chord-tol-mm"),
        ("post-out-dir", ("post", "{dir}/s.toml", "--out", "{dir}"), "--out"),
        ("sweep-workers-0", ("sweep", "{dir}/w.toml", "--out", "{dir}/o", "--workers", "0"),
         "--workers"),
        ("sweep-dask-bad", ("sweep", "{dir}/w.toml", "--out", "{dir}/o", "--dask", "x"),
         "--dask"),
        ("compare-modes-bad", ("compare", "{dir}/p.ngc", "--modes", "tcp,fast"), "fast"),
        ("compare-modes-empty", ("compare", "{dir}/p.ngc", "--modes", ","), "--modes"),
        ("cut-table-parts", ("cut-table", "{dir}/s.toml", "--parts", "wavy:x"), "s.toml"),
        ("table-samples", ("table", "--samples", "sparse"), "--samples"),
    ]  # fmt: skip
    files = {
        **prog,
        "p.txt": b"G1 X1\n",
        "s.toml": _SWEEP_BASE.encode(),
        "w.toml": _SWEEP.encode(),
        "base.toml": _SWEEP_BASE.encode(),
    }
    return [
        Case(f"flag:{id}", files, argv, invalid=True, full=True, named=named)
        for id, argv, named in bad
    ]


# --- running a case ----------------------------------------------------------------------------


def _fill(argv: Sequence[str], where: Path) -> list[str]:
    return [a.replace("{dir}", str(where)) for a in argv]


def programmed_s(args: argparse.Namespace) -> float:
    """The seconds a ``run`` command's program asks for (its F words), read and built as
    `prepare` does (0 for a scenario without a program)."""
    from machine_sim import run as run_module  # noqa: PLC0415
    from machine_sim.commands import load_input  # noqa: PLC0415
    from machine_sim.programs import ProgramPath  # noqa: PLC0415
    from machine_sim.programs.chord import programmed_time  # noqa: PLC0415

    scenario = load_input(
        args.scenario, mode=args.mode, order=args.order, machine=args.machine, limits=args.limits
    )
    model_file = run_module.model_path(scenario.machine.model, scenario.path)
    machine, _ = run_module._scenario_machine(scenario, model_file, None)
    path, _, _ = run_module.build_path(scenario, machine)
    return programmed_time(path.poses).total_s if isinstance(path, ProgramPath) else 0.0


def prepare(args: argparse.Namespace, *, time_program: bool) -> int:
    """``machine-sim run`` / ``sweep`` up to the servo loop (module docstring): every check
    of the input, without the simulation."""
    from machine_sim import run as run_module  # noqa: PLC0415
    from machine_sim.commands import load_input, split_settings  # noqa: PLC0415
    from machine_sim.control.servo_config import scenario_servo  # noqa: PLC0415
    from machine_sim.programs import ProgramPath  # noqa: PLC0415
    from machine_sim.sweep.spec import load_sweep  # noqa: PLC0415

    if args.command == "sweep":
        load_sweep(args.sweep)
        return 0
    if args.command != "run":
        raise ValueError(f"prepare: {args.command!r} is run through cli.main")
    if args.dask is None:
        split_settings(args.workers, None)
    scenario = load_input(
        args.scenario, mode=args.mode, order=args.order, machine=args.machine, limits=args.limits
    )
    ms = scenario.machine
    model_file = run_module.model_path(ms.model, scenario.path)
    machine, _ = run_module._scenario_machine(scenario, model_file, None)
    scenario_servo(scenario, machine)
    path, _, _ = run_module.build_path(scenario, machine)
    if time_program and isinstance(path, ProgramPath):
        run_module.time_passes(scenario, path, path.poses.machine, 1.0 / ms.servo_rate_hz,
                               lower_bound=False)  # fmt: skip
    return 0


def _cut(text: str, limit: int = 2000) -> str:
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


def check(case: Case, where: Path) -> Verdict:
    """Write ``case``'s files into ``where`` and run it (module docstring)."""
    for name, data in case.files.items():
        (where / name).parent.mkdir(parents=True, exist_ok=True)
        (where / name).write_bytes(data)
    argv = _fill(case.argv, where)
    err = io.StringIO()
    t0 = time.perf_counter()
    # In the case's directory, as a user runs it there: what a failed run keeps (its partial
    # results, a report) is written there, not where the fuzz was started.
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), \
            contextlib.chdir(where):  # fmt: skip
        try:
            if case.full and case.max_programmed_s is not None:
                args = cli._parser().parse_args(argv)
                asked: list[float] = []

                def ask(args: argparse.Namespace = args) -> int:
                    asked.append(programmed_s(args))
                    return 0

                rc = cli.exit_code(ask)
                if rc == 0 and asked[0] <= case.max_programmed_s:
                    rc = cli.main(argv)
            elif case.full:
                rc = cli.main(argv)
            else:
                args = cli._parser().parse_args(argv)
                small = sum(len(d) for d in case.files.values()) < _TIME_BELOW_BYTES
                rc = cli.exit_code(lambda: prepare(args, time_program=small))
        except SystemExit as exc:  # argparse: exit 2 with its usage line
            rc = exc.code if isinstance(exc.code, int) else 2
        except Exception:  # what the command line would show as a traceback
            import traceback  # noqa: PLC0415

            err.write("Traceback (most recent call last):\n" + traceback.format_exc(limit=-4))
            rc = 1
    seconds = time.perf_counter() - t0
    text = err.getvalue()
    return Verdict(case.id, rc, _cut(text), seconds, _defect(case, rc, text))


def _defect(case: Case, rc: int, text: str) -> str | None:
    """What is wrong with how ``case`` ended (module docstring), None if nothing."""
    first = next(iter(case.files), "")
    named = case.named or first
    program = case.id.startswith(("program:", "tiny:", "whole:")) and case.argv[:1] == ("run",)
    checks = (
        (rc not in (0, 1, 2), f"exit {rc}"),
        (rc == 0 and case.invalid, "exit 0 for an input that cannot be valid"),
        (rc != 0 and "Traceback" in text, "a traceback"),
        # A refusal names the file; an expectation that failed (exit 1) may name the
        # scenario by its name, the file's stem.
        (
            rc != 0 and bool(named) and (named if rc == 2 else Path(named).stem) not in text,
            f"the message does not name {named!r}",
        ),
        (
            rc == 2 and not all(n in text for n in case.names),
            f"the message does not name {', '.join(case.names)}",
        ),
        (
            rc == 2 and program and not _LINE_OR_WHOLE.search(text),
            "the message names no line (nor the cycle and axis of a stage)",
        ),
    )
    return next((what for bad, what in checks if bad), None)


def check_all(cases: Sequence[Case], on_verdict: Callable[[Verdict], None] | None = None
              ) -> list[Verdict]:  # fmt: skip
    """Every case, each in a fresh directory."""
    verdicts = []
    with tempfile.TemporaryDirectory(prefix="machine_sim_fuzz_") as tmp:
        for k, case in enumerate(cases):
            where = Path(tmp) / f"c{k}"
            where.mkdir()
            v = check(case, where)
            verdicts.append(v)
            if on_verdict is not None:
                on_verdict(v)
    return verdicts


def sample(cases: Sequence[Case], per_seed: int, seed: int) -> list[Case]:
    """Up to ``per_seed`` of the mutations of each seed input (its id before the first
    ``/``), drawn without replacement, in their order."""
    groups: dict[str, list[int]] = {}
    for k, case in enumerate(cases):
        groups.setdefault(case.id.split("/", 1)[0], []).append(k)
    rng = np.random.default_rng(seed)
    picked: list[int] = []
    for ks in groups.values():
        picked += ks if len(ks) <= per_seed else list(rng.choice(ks, size=per_seed, replace=False))
    return [cases[int(k)] for k in sorted(picked)]


def run(quick: bool = False) -> None:
    seeds = seed_inputs()
    cases = mutations(seeds, 6, per_file=12 if quick else 40, per_key=2 if quick else 4,
                      long_line_bytes=100_000)  # fmt: skip
    cases = sample(cases, 8 if quick else 40, 6) + seeds + flag_cases()
    # A 10 MB line in one input of each kind (held in memory: not in every seed's).
    firsts = {c.id.split(":", 1)[0]: c for c in reversed(seeds)}.values()
    cases += [m for c in firsts for m in _digits_and_long_line(c, 10_000_000)
              if m.id.endswith("/long-line")]  # fmt: skip
    cases += tiny_program_runs(6, 20 if quick else 200) + bound_runs(20 if quick else None)
    cases += program_runs(seeds, 6, 2 if quick else 12)
    t0 = time.process_time()

    def progress(v: Verdict) -> None:
        done.append(v)
        if len(done) % 500 == 0:
            print(f"  {len(done)} of {len(cases)} cases", file=sys.stderr, flush=True)

    done: list[Verdict] = []
    verdicts = check_all(cases, progress)
    cpu = time.process_time() - t0
    counts = {0: 0, 1: 0, 2: 0}
    for v in verdicts:
        counts[v.rc] = counts.get(v.rc, 0) + 1
    defects = [v for v in verdicts if v.defect]
    print(f"input fuzz: {len(verdicts)} cases ({len(seeds)} seed inputs, seed 6): "
          + ", ".join(f"exit {k} {n}" for k, n in sorted(counts.items()))
          + f"; defects {len(defects)} (target 0)")  # fmt: skip
    print(f"  {cpu / max(len(verdicts), 1) * 1e3:.0f} ms CPU a case")
    slow = sorted(verdicts, key=lambda v: -v.seconds)[:3]
    print("  slowest: " + ", ".join(f"{v.case} {v.seconds:.1f} s" for v in slow))
    for v in defects[:20]:
        print(f"  DEFECT {v.case}: {v.defect} (exit {v.rc})\n    " +
              v.stderr.strip().replace("\n", "\n    ")[:800])  # fmt: skip
