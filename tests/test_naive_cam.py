"""G64 Q, the naive CAM detector (`machine_sim.programs.naive_cam`): a run of tiny nearly
collinear G1 moves becomes the segments a greedy chord test gives (computed here from the
circle's geometry, not by the module), the commanded tip stays within Q + P + 1 µm of the
programmed polyline, Q0 runs bit for bit as the unmerged program, and under G93 the merged
moves take the sum of their moves' times."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from utils import time_program_pass

from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.programs import parse_ngc, program_path, program_poses
from machine_sim.programs.naive_cam import merge_runs
from machine_sim.run import build_path, path_tolerance, time_passes
from machine_sim.scenario import parse_scenario

DT_S = 1e-3
TIP_SLACK_MM = 1e-3
P_MM, Q_MM = 0.05, 0.01
RADIUS_MM = 500.0  # the moves' end points lie on this circle in the XY plane
STEP_RAD = 0.0004  # 0.2 mm moves
N_MOVES = 100


def _arc_program(q_word: str, feed: str = "G94", f_word: str = "F1200") -> str:
    theta = np.arange(1, N_MOVES + 1) * STEP_RAD
    x = RADIUS_MM * np.sin(theta)
    y = RADIUS_MM * (1.0 - np.cos(theta)) - 20.0
    moves = "\n".join(f"G1 X{a:.6f} Y{b:.6f} {f_word}" for a, b in zip(x, y, strict=True))
    return (
        f"G21 G90 G94 G17\nG54\nG0 Z-300.\nM428\nG0 X0 Y-20 Z10 A10 C30\nG1 Z5 F600\n"
        f"G64 P{P_MM} {q_word}\n{feed}\n{moves}\nG94\nG0 Z20\nM429\nM30\n"
    )


def _expected_runs() -> list[int]:
    """Greedy runs of the circle's moves: a chord over k moves of angle k·δ keeps its
    interior points within Q while R (cos φ − cos(k δ / 2)) ≤ Q, φ the angle from the
    chord's middle to the nearest interior point (0 for even k, δ / 2 for odd k)."""

    def fits(k: int) -> bool:
        phi = 0.0 if k % 2 == 0 else STEP_RAD / 2
        return RADIUS_MM * (np.cos(phi) - np.cos(k * STEP_RAD / 2)) <= Q_MM

    k_max = 1
    while fits(k_max + 1):
        k_max += 1
    runs, left = [], N_MOVES
    while left:
        runs.append(min(k_max, left))
        left -= runs[-1]
    return runs


def _fd_ratio(machine, q: np.ndarray) -> float:
    """The largest ratio of the command's finite differences to a velocity, acceleration or
    jerk limit."""
    lims = (machine.velocity_max, machine.acceleration_max, machine.jerk_max)
    return max(
        float((np.abs(np.diff(q, n=k, axis=0)) / DT_S**k / lim).max())
        for k, lim in zip((1, 2, 3), lims, strict=True)
    )


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def _timed(tmp_path: Path, text: str, machine, name: str):
    file = tmp_path / f"{name}.ngc"
    file.write_text(text, encoding="utf-8")
    scenario = parse_scenario({"program": {"path": str(file), "mode": "tcp"}}, f"test {name}")
    path, _, _ = build_path(scenario, machine)
    return path, time_passes(scenario, path, path.poses.machine, DT_S, lower_bound=False)[0]


def test_a_nearly_collinear_run_merges_into_the_greedy_chords(machine) -> None:
    prog = parse_ngc(_arc_program(f"Q{Q_MM}"), "arc", machine=machine)
    merged, n = merge_runs(prog)
    runs = _expected_runs()
    assert runs[:3] == [31, 31, 31]  # the geometry's answer (k δ / 2 = 6.2 mrad at k = 31)
    first_feed = int(np.flatnonzero(prog.kind == "feed")[1])  # after G1 Z5
    ends = first_feed + np.cumsum(runs)
    np.testing.assert_array_equal(merged.tip_mm[first_feed + 1 : first_feed + 1 + len(runs)],
                                  prog.tip_mm[ends])  # fmt: skip
    assert n == N_MOVES - len(runs)
    assert merged.n_moves == prog.n_moves - n
    # The moves before and after the run are untouched.
    assert list(merged.kind[:first_feed]) == list(prog.kind[:first_feed])
    np.testing.assert_array_equal(merged.tip_mm[-2:], prog.tip_mm[-2:])


def test_the_merged_run_stays_within_q_plus_p_of_the_polyline(machine, tmp_path: Path) -> None:
    path, tp = _timed(tmp_path, _arc_program(f"Q{Q_MM}"), machine, "q")
    plain, _ = _timed(tmp_path, _arc_program("Q0"), machine, "q0")
    assert path.merged_moves == N_MOVES - len(_expected_runs())
    assert plain.merged_moves == 0 and plain.n_moves == path.n_moves + path.merged_moves
    m = path.poses.machine
    tip = forward_kinematics(m, tp.q)[0]
    # The programmed polyline: the unmerged program's tip points, in the same frame.
    pts = plain.poses.tip_mm
    feed = ~plain.poses.program.is_rapid
    segs = np.flatnonzero(feed)
    a, b = pts[segs], pts[segs + 1]
    cut = ~path.rapid(tp.sigma)
    p = tip[cut][:, None, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-30), 0, 1)
    gap = np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).min(axis=1)
    assert gap.max() <= Q_MM + P_MM + TIP_SLACK_MM
    # Merging straightens the run by up to Q: the tip does leave the polyline by more than
    # the blends alone would on a polyline this straight.
    assert gap.max() > 0.5 * Q_MM
    assert _fd_ratio(m, tp.q) <= 1.0 + 1e-6


def test_q0_reproduces_the_unmerged_run_bit_for_bit(machine, tmp_path: Path) -> None:
    text = _arc_program("Q0")
    path, tp = _timed(tmp_path, text, machine, "q0")
    assert path.merged_moves == 0
    prog = parse_ngc(text, "q0", machine=machine)
    file = tmp_path / "q0.ngc"
    spec = parse_scenario({"program": {"path": str(file), "mode": "tcp"}}, "spec").program
    assert spec is not None
    direct_path = program_path(
        program_poses(prog, machine), "tcp", path_tolerance=path_tolerance(spec, prog)
    )
    direct = time_program_pass(direct_path, direct_path.poses.machine, DT_S)
    np.testing.assert_array_equal(tp.q, direct.q)
    np.testing.assert_array_equal(tp.sigma, direct.sigma)


def test_g93_merged_moves_take_the_sum_of_their_times(machine) -> None:
    rng = np.random.default_rng(7)
    f_inv = rng.uniform(200.0, 400.0, N_MOVES)
    text = _arc_program(f"Q{Q_MM}", feed="G93", f_word="F{f}")
    lines = text.split("\n")
    k = 0
    for i, line in enumerate(lines):
        if "F{f}" in line:
            lines[i] = line.replace("F{f}", f"F{f_inv[k]:.6f}")
            k += 1
    prog = parse_ngc("\n".join(lines), "g93", machine=machine)
    merged, n = merge_runs(prog)
    runs = _expected_runs()
    assert n == N_MOVES - len(runs)
    minutes = 1.0 / np.round(f_inv, 6)
    starts = np.concatenate(([0], np.cumsum(runs)[:-1]))
    expected = np.add.reduceat(minutes, starts)
    first = int(np.flatnonzero(prog.inverse_time)[0])
    got = 1.0 / merged.feed[first : first + len(runs)]
    assert merged.inverse_time[first : first + len(runs)].all()
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    np.testing.assert_allclose(got.sum(), minutes.sum(), rtol=1e-12)


def test_moves_turning_a_or_c_are_not_merged(machine) -> None:
    """As LinuxCNC's detector, only X, Y, Z moves merge: the arc's first move, turning C by
    1 µdeg, stays on its own, and none of a finishing raster's (every move turns A and C)."""
    from machine_sim.programs.generate import finishing_program

    text = _arc_program(f"Q{Q_MM}").replace(" F1200", " C30.000001 F1200", 1)
    prog = parse_ngc(text, "turning", machine=machine)
    merged, n = merge_runs(prog)
    assert n == N_MOVES - len(_expected_runs()) - 1  # the first move keeps its own
    np.testing.assert_array_equal(merged.q[4], prog.q[4])  # its end: the arc's first point
    raster = parse_ngc(finishing_program(60, seed=3), "raster", machine=machine)
    assert merge_runs(raster) == (raster, 0)
