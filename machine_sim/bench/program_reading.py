"""Benchmark helper: read and convert a long G-code program, against `gcodeparser`.

`make_program` writes a reachable LinuxCNC-style TCP program of any length (a spiral over a
80 mm square, the tool tilting 10° to 30° while C turns, every tenth line spelled with spaces
between letters and numbers). `run` times reading it (`parse_ngc`) and converting it to
precision poses on the AC trunnion (`program_poses`: axis values, tool axes and §6 frames) side
by side with `gcodeparser` (PyPI), which only tokenises - and misreads ``Y -11.560`` with a
space, which this run counts. ``gcodeparser`` is optional: without it only our times print.
Times are the best of a few repeats; only the ratio means anything on a shared machine.
"""

from __future__ import annotations

import importlib

import numpy as np

from machine_sim.bench.timing import best_of
from machine_sim.machine.model import load_machine
from machine_sim.programs.ngc import parse_ngc
from machine_sim.programs.poses import program_poses

__all__ = ["make_program", "run", "time_read"]


def make_program(n_moves: int = 100_000, *, seed: int = 0) -> str:
    """A TCP program of ``n_moves`` G1 lines (plus a header and footer), reachable on the AC
    trunnion; seeded, so the same ``seed`` gives the same text."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n_moves)
    turns = 40.0 * s
    radius = 40.0 * (1.0 - s) + 2.0
    x = radius * np.cos(2 * np.pi * turns) + rng.normal(0, 0.01, n_moves)
    y = radius * np.sin(2 * np.pi * turns) + rng.normal(0, 0.01, n_moves)
    z = 5.0 * np.sin(6 * np.pi * s)
    a = 20.0 + 10.0 * np.sin(2 * np.pi * turns / 7.0)
    c = 360.0 * turns / 4.0
    lines = [
        f"N{i + 100} G1 X{x[i]:.4f} Y{y[i]:.4f} Z{z[i]:.4f} A{a[i]:.4f} C{c[i]:.4f}"
        if i % 10
        else f"N{i + 100} G1 X {x[i]:.4f} Y {y[i]:.4f} Z {z[i]:.4f} A {a[i]:.4f} C {c[i]:.4f}"
        for i in range(n_moves)
    ]
    head = ["%", "(machine-sim benchmark program)", "G21 G90 G94 G17", "M428", "F2000"]
    return "\n".join([*head, *lines, "M429", "M30", "%"]) + "\n"


def time_read(text: str, repeats: int = 3) -> dict[str, float]:
    """Seconds (best of ``repeats``) to read ``text`` and to read and convert it on the AC
    trunnion; with ``gcodeparser`` installed, its time to tokenise the same text and the number
    of its lines whose Y word it read as ``True`` (the space after the letter)."""
    machine = load_machine()
    out = {"read_s": best_of(repeats, lambda: parse_ngc(text))}
    out["read_convert_s"] = best_of(repeats, lambda: program_poses(parse_ngc(text), machine))
    try:
        gcodeparser = importlib.import_module("gcodeparser")
    except ImportError:
        return out
    out["gcodeparser_s"] = best_of(repeats, lambda: list(gcodeparser.parse_gcode_lines(text)))
    lines = list(gcodeparser.parse_gcode_lines(text))
    out["gcodeparser_misread_y"] = float(sum(line.params.get("Y") is True for line in lines))
    return out


def run(quick: bool = False) -> int:
    """Print the benchmark (the lead's ``python -m machine_sim.bench programs`` calls this)."""
    n = 10_000 if quick else 100_000
    text = make_program(n)
    result = time_read(text, repeats=2 if quick else 3)
    print(f"programs: a {n:,}-line TCP program ({len(text) / 1e6:.1f} MB)")
    print(f"  parse_ngc                  {result['read_s']:8.3f} s")
    print(f"  parse_ngc + program_poses  {result['read_convert_s']:8.3f} s")
    if "gcodeparser_s" not in result:
        print("  gcodeparser is not installed (pip install gcodeparser): no baseline this run")
        return 0
    ratio = result["gcodeparser_s"] / result["read_convert_s"]
    print(f"  gcodeparser (tokens only)  {result['gcodeparser_s']:8.3f} s")
    print(f"  read and convert: {ratio:.2f} x the throughput of gcodeparser (target >= 3)")
    print(
        f"  gcodeparser read Y as True on {int(result['gcodeparser_misread_y']):,} lines "
        "spelled 'Y -11.560'; parse_ngc reads them"
    )
    return 0
