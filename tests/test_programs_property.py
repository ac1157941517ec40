"""Every program CAM could write runs: 200 seeded programs of the awkward shapes of issue 23
(`machine_sim.programs.generate.property_program`) each end in a timed result within every
joint limit, or in a clear error naming the line; never a traceback.

The cheapest path a run takes: the scenario read, the program's path built and timed by the
planner (`run.build_path`, `run.time_passes`), as `machine-sim run` does before the servo
loop; a few programs go through the whole command (`cli.main`) for its exit code."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import numpy as np
import pytest

from g4 import G4Error
from machine_sim import cli
from machine_sim.control.feasibility import FEASIBLE_RTOL, limit_ratios
from machine_sim.control.timing import Limits
from machine_sim.errors import MachineSimError
from machine_sim.machine.model import load_machine
from machine_sim.programs.generate import finishing_program, property_program
from machine_sim.run import build_path, time_passes
from machine_sim.scenario import parse_scenario

N_PROGRAMS = 200
N_OTHER_MODES = 20  # programs in each of modes axis, vector and mi (other seeds)
DT_S = 1e-3
# An error a user can act on names the program's line ("line 12") or the move it is in.
_NAMES_A_LINE = re.compile(r"\bline \d+|\bmove \d+")


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def _outcome(file: Path, machine, mode: str = "tcp") -> tuple[str, str]:
    """("ok", cycle) or ("error", message) for one program; anything else raises."""
    scenario = parse_scenario({"program": {"path": str(file), "mode": mode}}, str(file))
    try:
        path, _, _ = build_path(scenario, machine)
        held = path.poses.machine  # with the program's tool
        timed = time_passes(scenario, path, held, DT_S, lower_bound=False)
    except (MachineSimError, G4Error) as exc:
        return "error", str(exc)
    lim = Limits.of(held, (1.0, 1.0, 1.0)).as_tuple()
    for tp in timed:
        ratio = limit_ratios(tp.q, tp.qd, tp.qdd, DT_S, lim).ratio
        assert float(ratio.max()) <= 1.0 + FEASIBLE_RTOL, file.name
        assert np.all(np.isfinite(tp.q)), file.name
    return "ok", f"{sum(tp.cycle_time_s for tp in timed):.3f} s"


def test_generated_programs_have_the_shapes_of_cam_output() -> None:
    text = "".join(property_program(seed) for seed in range(N_PROGRAMS))
    lines = text.splitlines()
    # Zero-length moves: a line repeated straight after itself.
    repeated = sum(a == b and a.startswith(("G0 ", "G1 ")) for a, b in itertools.pairwise(lines))
    assert repeated >= N_PROGRAMS // 4
    assert sum(re.fullmatch(r"G1 C-?[\d.]+( F[\d.]+)?", ln) is not None for ln in lines) >= 20
    turns = [abs(float(c)) for c in re.findall(r"C(-?\d+\.\d+)", text)]
    assert max(turns) > 1440.0  # C beyond four turns
    inverse_f = [float(f) for f in re.findall(r"G1 X.* F([\d.]+)", text)]
    assert min(inverse_f) < 20.0 and max(inverse_f) >= 1e6  # G93: 3 to 12 s, and 60 us
    radii = [float(r) for r in re.findall(r"G[23] .* I([\d.]+) J0", text)]
    assert radii and max(radii) <= 0.05
    assert text.count("G93") >= 20 and text.count("M429\nM428") >= 20
    steps = re.findall(r"G1 X([\d.-]+)\n", text)
    assert len(steps) >= 20  # sub-cycle moves: X alone by 0.1 to 0.9 um
    assert text.count("G61.1") and text.count("G64 P") and text.count("G61\n")
    hermle = re.findall(r"G0 Z15\.0000\nG0 X[\d.-]+ Y[\d.-]+ Z15\.0000\nM429\nM30", text)
    assert len(hermle) >= N_PROGRAMS // 6
    # Seeded: the same seed, the same text.
    assert property_program(7) == property_program(7) != property_program(8)


_CHUNK = 50  # seeds a test: the 200 in four tests, so the suite's workers share them


@pytest.mark.parametrize("first", range(0, N_PROGRAMS, _CHUNK))
def test_every_generated_program_ends_in_a_result_or_a_clear_error(
    tmp_path, machine, first: int
) -> None:
    outcomes = []
    for seed in range(first, first + _CHUNK):
        file = tmp_path / f"seed{seed}.ngc"
        file.write_text(property_program(seed))
        outcomes.append((seed, *_outcome(file, machine)))
    errors = [(seed, msg) for seed, kind, msg in outcomes if kind == "error"]
    unclear = [(seed, msg) for seed, msg in errors if not _NAMES_A_LINE.search(msg)]
    assert not unclear, unclear[:3]
    # The programs are valid and within the machine's travel: nearly all of them run (at
    # most one in 20 of each chunk).
    assert len(errors) <= _CHUNK // 20, errors[:3]


@pytest.mark.parametrize("mode", ["axis", "vector", "mi"])
def test_generated_programs_run_in_the_other_modes(tmp_path, machine, mode) -> None:
    for seed in range(N_PROGRAMS, N_PROGRAMS + N_OTHER_MODES):
        file = tmp_path / f"seed{seed}.ngc"
        file.write_text(property_program(seed))
        kind, message = _outcome(file, machine, mode)
        assert kind == "ok" or _NAMES_A_LINE.search(message), (seed, message)


# A bad line a CAM program could hold, put among a generated program's moves: each must be an
# error naming that line (1-based) and what is wrong with it.
# (F on the moves: the line may fall inside a G93 block.)
_BAD_LINES = {
    "G1 A150 F100": "travel limit",  # beyond A's +120 deg
    "G1 Z-600 F100": "travel limit",
    "G64 P0": "G64 P = 0 mm",
    "G64 P12": "G64 P = 12 mm",
    "G2 X1 Y1 I0 J0 F100": "not an arc",
    "G1 C1e400": "E400",
}


@pytest.mark.parametrize("bad", sorted(_BAD_LINES))
def test_a_bad_line_among_generated_moves_is_named(tmp_path, machine, bad) -> None:
    rng = np.random.default_rng(len(bad))  # seeded: hash() of a str is not
    for seed in range(5):
        lines = property_program(seed).splitlines()
        at = int(rng.integers(6, len(lines) - 2))  # after the header, before M429 M30
        lines.insert(at, bad)
        file = tmp_path / f"bad{seed}.ngc"
        file.write_text("\n".join(lines) + "\n")
        kind, message = _outcome(file, machine)
        assert kind == "error", (bad, seed)
        assert f"line {at + 1}:" in message and _BAD_LINES[bad] in message, message


@pytest.mark.parametrize("seed", [17, 5])
def test_a_generated_program_through_the_command(tmp_path, seed, capsys) -> None:
    file = tmp_path / f"seed{seed}.ngc"
    file.write_text(property_program(seed))
    code = cli.main(["run", str(file), "--quiet"])
    err = capsys.readouterr().err
    # These two seeds run through the servo loop and the report as well (17: arcs of 26 to
    # 42 um radius, a TCP switch, a zero-length move four times at the end; 5: G61, an arc
    # of 1.7 um radius).
    assert code == 0, err
    assert "Traceback" not in err


def test_the_finishing_program_is_long_and_runs_in_rows() -> None:
    text = finishing_program(2000, seed=3)
    g1 = [ln for ln in text.splitlines() if ln.startswith("G1 X")]
    assert 2000 <= len(g1) <= 2000 + 133  # whole rows of 133 moves
    x = np.array([float(re.search(r"X(-?[\d.]+)", ln).group(1)) for ln in g1])  # type: ignore[union-attr]
    steps = np.abs(np.diff(x))
    assert np.median(steps[steps < 5.0]) == pytest.approx(0.6, abs=0.1)
    assert finishing_program(2000, seed=3) == text
