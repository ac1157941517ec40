"""A seeded fuzz of every input the command line reads (`machine_sim.bench.input_fuzz`): each
case ends in exit 0, 1 or 2; a refusal prints no traceback and names the file (or the flag)
and the line, key or flag; exit 0 only for an input that can be valid.

The draw here is small and seeded (seed 23, a few mutations of each seed input, < 20 s on
one core); ``python -m machine_sim.bench input_fuzz`` runs a larger one. Most cases run
``machine-sim run`` up to the servo loop in this process; the flags and a tiny program's
mutations run to the end through `machine_sim.cli.main`, and three cases through a plain
``python -m machine_sim.cli`` subprocess for the real exit code.
"""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from machine_sim.bench import input_fuzz as fuzz

SEED = 23
ROOT = Path(__file__).resolve().parents[1]
# Seed inputs whose check alone takes seconds (a cutter's contact offsets, MI of order 3
# with blended corners): the benchmark fuzzes them, CI does not.
_SLOW_SEEDS = (
    "run:finish_bicubic_ball.toml",
    "run:programs/five_axis_demo_mi.toml",
    "run:programs/five_axis_demo_mi_blend.toml",
)


def _report(verdicts: list[fuzz.Verdict]) -> str:
    return "\n".join(
        f"{v.case}: {v.defect} (exit {v.rc})\n  {v.stderr.strip()[:600]}"
        for v in verdicts
        if v.defect
    )


@pytest.fixture(scope="module")
def seeds() -> list[fuzz.Case]:
    return [c for c in fuzz.seed_inputs() if c.id not in _SLOW_SEEDS]


@pytest.fixture(scope="module")
def verdicts(seeds) -> dict[str, list[fuzz.Verdict]]:
    """Every seed input and every case of the draw checked once, by the kind of its seed
    input (a 10 MB line costs 1.2 s a TOML file: CI's are 100 kB, and one 10 MB line runs
    through the real command line below)."""
    cases = fuzz.mutations(seeds, SEED, per_file=6, per_key=1, long_line_bytes=100_000)
    # Programs 3 mutations each (in a mode drawn for each), scenarios 2 (and 1 as posted).
    per_seed = {"program": 3, "post": 1, "limits": 4, "model": 4}
    drawn = list(seeds)
    for kind in sorted({c.id.split(":", 1)[0] for c in cases}):
        of_kind = [c for c in cases if c.id.split(":", 1)[0] == kind]
        drawn += fuzz.sample(of_kind, per_seed.get(kind, 2), SEED)
    drawn += fuzz.flag_cases() + fuzz.tiny_program_runs(SEED, 14)
    out: dict[str, list[fuzz.Verdict]] = {}
    for v in fuzz.check_all(drawn):
        out.setdefault(v.case.split(":", 1)[0], []).append(v)
    return out


def test_every_seed_input_is_valid_as_written(seeds, verdicts) -> None:
    # The corpus the mutations start from runs (up to the servo loop): exit 0 each.
    ids = {c.id for c in seeds}
    results = [v for vs in verdicts.values() for v in vs if v.case in ids]
    assert len(results) == len(seeds)
    assert {v.case: v.rc for v in results if v.rc != 0} == {}, _report(results)
    kinds = Counter(v.case.split(":", 1)[0] for v in results)
    assert kinds["program"] >= 10 and kinds["run"] >= 25, kinds
    assert kinds["sweep"] >= 5 and kinds["limits"] == 2, kinds


@pytest.mark.parametrize(
    ("kind", "at_least"),
    [
        ("program", 35),
        ("run", 80),
        ("post", 60),
        ("table", 6),
        ("sweep", 15),
        ("limits", 8),
        ("flag", 45),
        ("tiny", 14),
        ("model", 8),
    ],
)
def test_every_mutated_input_runs_or_is_refused_clearly(verdicts, kind, at_least) -> None:
    got = verdicts[kind]
    assert len(got) >= at_least, len(got)
    assert [v for v in got if v.defect] == [], _report(got)
    codes = Counter(v.rc for v in got)
    # Not a fuzz that only ever refuses (or only ever runs): both outcomes occur, except for
    # the flags, every one of which cannot work.
    assert codes[2] > 0, codes
    if kind != "flag":
        assert codes[0] > 0, codes


def test_the_refusals_name_what_is_wrong(verdicts) -> None:
    # A few messages by hand, from the same draw: the word's line, the key, the flag.
    by_case = {v.case: v for vs in verdicts.values() for v in vs}
    flag = by_case["flag:generate-tol-nan"]
    assert flag.rc == 2 and "--tolerance-mm: 'nan'" in flag.stderr, flag.stderr
    order = by_case["flag:order-0"]
    assert order.rc == 2 and "--order: '0'" in order.stderr, order.stderr
    unknown = [v for v in verdicts["run"] if "unknown-key" in v.case]
    assert unknown and all(v.rc == 2 and "fuzz_unknown_key: unknown key" in v.stderr
                           for v in unknown), _report(unknown)  # fmt: skip


def test_a_number_of_400_digits_names_its_line(tmp_path) -> None:
    # 1 followed by 400 zeros is beyond a double: it read as inf and failed later, in a pose,
    # naming no line. Now the reader refuses the word.
    text = "G21 G90\nG0 Z-300.\nM428\nG0 X-20 Y0 Z5 A0 C0\nG1 X1" + "0" * 400 + " F100\nM30\n"
    case = fuzz.Case("digits", {"d.ngc": text.encode()}, ("run", "{dir}/d.ngc"))
    v = fuzz.check(case, tmp_path)
    assert v.rc == 2 and v.defect is None, v
    assert "d.ngc: line 5: X10000000000...: a number of 401 digits" in v.stderr, v.stderr


@pytest.mark.parametrize(
    ("name", "data", "says"),
    [
        ("garbage.ngc", bytes(range(256)) * 8, "a binary file"),
        (
            "latin.nc",
            b"G21 G90\n(caf\xe9)\nG0 Z-300. X\xe91\nM30\n",
            "line 3: X\ufffd1: a letter without a number",
        ),
    ],
    ids=["binary", "not-utf8"],
)
def test_garbage_through_the_command_line_exits_2(tmp_path, name, data, says) -> None:
    case = fuzz.Case(name, {name: data}, ("run", "{dir}/" + name, "--quiet"), full=True)
    v = fuzz.check(case, tmp_path)
    assert v.rc == 2 and v.defect is None, v
    assert says in v.stderr, v.stderr


def test_a_10_mb_line_exits_2_from_a_plain_subprocess(tmp_path) -> None:
    # As a user runs it: python -m machine_sim.cli, the exit code the shell sees. The 10 MB
    # comment reads; the bad word after it is named, and the message is not the line echoed.
    data = b"G21 G90\nG0 Z-300.\nG1 X1 F100 (" + b"x" * 10_000_000 + b")\nG1 X\n"
    (tmp_path / "long.ngc").write_bytes(data)
    done = subprocess.run(
        [sys.executable, "-m", "machine_sim.cli", "run", "long.ngc", "--quiet"],
        cwd=tmp_path,
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert "Traceback" not in done.stderr
    assert "long.ngc: line 4: X: a letter without a number" in done.stderr, done.stderr[-2000:]
    assert len(done.stderr) < 2000
