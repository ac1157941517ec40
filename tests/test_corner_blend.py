"""Blended corners of linear MI (`machine_sim.geometry.corner_blend`): within the tip and tool
axis tolerances at every corner, C² where each blend meets its slerps, the slerps untouched
between blends, and on the machine a shorter cycle within every limit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from machine_sim.geometry.corner_blend import blend_corners
from machine_sim.geometry.random_parts import random_part
from machine_sim.geometry.surfaces import BezierPatch, paper_surface
from machine_sim.geometry.toolpath import build_pieces, grid_lines, precision_poses

SURFACES = {
    "bicubic": lambda: paper_surface("bicubic"),
    "biquadratic": lambda: paper_surface("biquadratic"),
    "wavy": lambda: random_part(7, "wavy"),
    "tilted": lambda: random_part(8, "tilted"),
}


def _poses(surface: BezierPatch, n: int):
    lines = grid_lines(n)
    knots = np.broadcast_to(np.arange(n + 1) / n, (len(lines.along), n + 1))
    return precision_poses(surface, lines, knots)[2]


def _frames(blends, line: int, sigma: np.ndarray) -> np.ndarray:
    return blends.at(np.full(sigma.size, line), sigma).as_matrix()


@pytest.mark.parametrize("name", SURFACES)
@pytest.mark.parametrize(("tip_mm", "axis_deg"), [(0.02, 0.5), (0.002, 0.1)])
def test_every_corner_stays_within_its_tolerances(
    name: str, tip_mm: float, axis_deg: float
) -> None:
    """Measured independently of the construction: around each joint, the path's nearest tip
    to the joint's (scipy's bounded search) is within tip_mm, and its tool axis within axis_deg
    of linear MI's at the same σ on 401 samples (each 0.1 % over at most); the reported
    deviations are what the path does."""
    surface = SURFACES[name]()
    poses = _poses(surface, 6)
    blends = blend_corners(poses, tip_mm, axis_deg)
    mi = build_pieces(surface, 6, "mi", 2)
    joint = poses.as_matrix()
    for line in range(poses.shape[0]):
        for k in range(1, 6):
            lam = blends.half_width[line, k - 1]
            sigma = k + np.linspace(-lam, lam, 401)
            m = _frames(blends, line, sigma)
            d = np.linalg.norm(m[:, :3, 3] - joint[line, k, :3, 3], axis=-1)
            i = int(np.argmin(d))

            def distance(s, line=line, k=k):
                tip = _frames(blends, line, np.array([s]))[0, :3, 3]
                return float(np.linalg.norm(tip - joint[line, k, :3, 3]))

            lo, hi = sigma[max(i - 1, 0)], sigma[min(i + 1, sigma.size - 1)]
            best = minimize_scalar(distance, bounds=(lo, hi), method="bounded",
                                   options={"xatol": 1e-12})  # fmt: skip
            mi_axis = mi.evaluate_line(line, sigma)[1]
            angle = np.degrees(np.arccos(np.clip(np.sum(m[:, :3, 2] * mi_axis, -1), -1, 1)))
            assert best.fun <= tip_mm * 1.001 and angle.max() <= axis_deg * 1.001
            reported = blends.tip_deviation_mm[line, k - 1]
            assert blends.axis_deviation_deg[line, k - 1] == pytest.approx(
                angle.max(), rel=0.02, abs=1e-6
            )
            # To the construction's resolution (its grids narrow to 1e-7 of w).
            assert reported == pytest.approx(best.fun, rel=0.02, abs=5e-7)
            assert reported >= best.fun - 1e-7  # a distance it attains (to scipy's resolution)


def test_matrices_in_chunks_equal_the_elements_matrices(monkeypatch) -> None:
    """`CornerBlends.matrices` evaluates a few samples at a time (a program's servo samples
    at once held gigabytes): the same matrices as `at`, across chunk edges."""
    import machine_sim.geometry.corner_blend as cb

    poses = _poses(SURFACES["wavy"](), 6)
    blends = blend_corners(poses, 0.02, 0.5)
    rng = np.random.default_rng(21)
    line = rng.integers(0, poses.shape[0], 1000)
    sigma = rng.uniform(0.0, 6.0, 1000)
    want = blends.at(line, sigma).as_matrix()
    monkeypatch.setattr(cb, "_CHUNK", 77)
    np.testing.assert_array_equal(blends.matrices(line, sigma), want)
    grid = blends.matrices(line.reshape(10, 100), sigma.reshape(10, 100))
    np.testing.assert_array_equal(grid, want.reshape(10, 100, 4, 4))


@pytest.mark.parametrize("name", SURFACES)
def test_a_tighter_tolerance_never_widens_a_blend(name: str) -> None:
    poses = _poses(SURFACES[name](), 6)
    loose, tight = blend_corners(poses, 0.02, 0.5), blend_corners(poses, 0.001, 0.05)
    assert (tight.half_width <= loose.half_width + 1e-9).all()
    assert (tight.half_width < 0.5).any()


def _one_sided(f, sigma: float, side: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    s = sigma + side * h * np.arange(4)
    y = f(s)
    d1 = side * (-11 * y[0] + 18 * y[1] - 9 * y[2] + 2 * y[3]) / (6 * h)
    d2 = (2 * y[0] - 5 * y[1] + 4 * y[2] - y[3]) / h**2
    return d1, d2


@pytest.mark.parametrize("name", SURFACES)
def test_the_blends_are_c2_where_they_meet_the_slerps(name: str) -> None:
    """At both ends of every blend (σ = k ± λ) on seeded lines: tip velocity and acceleration
    and the tool axis's rate from the left equal those from the right, to the one-sided
    differences' resolution; the same check across an unblended joint fails (teeth)."""
    poses = _poses(SURFACES[name](), 6)
    blends = blend_corners(poses, 0.005, 0.2)
    h = 1e-4
    rng = np.random.default_rng(14)
    for line in rng.choice(poses.shape[0], size=3, replace=False):

        def tip(s, line=line):
            return _frames(blends, int(line), s)[:, :3, 3]

        def axis(s, line=line):
            return _frames(blends, int(line), s)[:, :3, 2]

        for k in range(1, 6):
            lam = blends.half_width[line, k - 1]
            for junction in (k - lam, k + lam):
                if abs(junction - round(junction)) < 1e-9 and lam < 0.5:
                    continue  # a blend's end at a joint: only where λ = ½ meets the next blend
                (vl, al), (vr, ar) = (
                    _one_sided(tip, junction, -1, h),
                    _one_sided(tip, junction, 1, h),
                )
                speed = np.linalg.norm(vr)
                assert np.linalg.norm(vl - vr) <= 1e-4 * speed
                assert np.linalg.norm(al - ar) <= 1e-2 * speed
                (wl, _), (wr, _) = (
                    _one_sided(axis, junction, -1, h),
                    _one_sided(axis, junction, 1, h),
                )
                assert np.linalg.norm(wl - wr) <= 1e-4


def test_between_blends_the_path_is_linear_mi() -> None:
    poses = _poses(paper_surface("biquadratic"), 6)
    blends = blend_corners(poses, 0.001, 0.05)  # tight: short blends, slerps between
    mi = build_pieces(paper_surface("biquadratic"), 6, "mi", 2)
    line = 2
    lam = blends.half_width[line]
    assert (lam < 0.5).all()
    for k in range(1, 5):
        sigma = np.linspace(k + lam[k - 1] + 1e-6, k + 1 - lam[k] - 1e-6, 7)
        got = _frames(blends, line, sigma)[:, :3, 3]
        want = mi.evaluate_line(line, sigma)[0]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_the_blended_path_runs_on_the_machine_faster_within_every_limit() -> None:
    """machine_bicubic_mi's poses with blended corners: every limit kept, the cycle shorter than
    linear MI's (measured 13.05 s against 15.92 s), e_I no worse than 1.05 times."""
    from pathlib import Path

    from utils import reports_with

    path = Path(__file__).parents[1] / "scenarios" / "machine_bicubic_mi.toml"
    mi, blended = reports_with(path, "toolpath", "method", "blend")
    assert blended["feed"]["command_limit_ratio_max"] <= 1.0 + 1e-6
    assert blended["cycle_time_s"] < mi["cycle_time_s"]
    e_i = blended["errors"]["e_interp_mm"]["max_abs"]
    assert e_i <= 1.05 * mi["errors"]["e_interp_mm"]["max_abs"]
    corners = blended["corner_blends"]
    assert corners["corners"] == 24 and corners["tip_deviation_max_mm"] <= 0.02


def test_a_blend_the_schedule_cannot_resolve_gives_back_its_corner() -> None:
    """`CornerBlends.resolved`: on the demo program's blends, those narrower than two fine
    samples of 32 a move keep their corner (λ = 1e-9, deviations at rounding), the
    others are untouched, and the path is linear MI at the kept corners' joints."""
    from pathlib import Path

    from machine_sim.machine.model import load_machine
    from machine_sim.programs.paths import program_path
    from machine_sim.programs.read import read_program

    machine = load_machine()
    demo = Path(__file__).parents[1] / "scenarios" / "programs" / "five_axis_demo.ngc"
    program = program_path(read_program(demo, machine=machine), "mi", machine, blend=(0.02, 0.5))
    blends = program.blends
    assert blends is not None
    narrow = (blends.half_width > 1e-9) & (blends.half_width < 2 / 32)
    assert narrow.any() and (~narrow & (blends.half_width > 1e-9)).any()
    resolved = blends.resolved(32)
    assert np.all(resolved.half_width[narrow] == 1e-9)
    np.testing.assert_array_equal(resolved.half_width[~narrow], blends.half_width[~narrow])
    assert resolved.tip_deviation_mm[narrow].max() < 1e-6
    # arccos of a unit dot product at rounding is √(2 × 2.2e-16) rad, 1.2e-6 deg.
    assert resolved.axis_deviation_deg[narrow].max() < 1e-5
    np.testing.assert_array_equal(
        resolved.tip_deviation_mm[~narrow], blends.tip_deviation_mm[~narrow]
    )
    k = np.flatnonzero(narrow[0]) + 1.0  # the joints, at σ = k
    got = resolved.matrices(np.zeros(k.size, int), k)
    # A blend of λ = 1e-9 departs from its joint by about λ |δ|, |δ| a few mm per move.
    np.testing.assert_allclose(got, program.poses.frames[k.astype(int)], atol=1e-7)
    assert resolved.resolved(32) is resolved  # nothing left to give back


@pytest.mark.parametrize("kind", ["wavy", "tilted"])
def test_the_schedule_stops_only_where_no_blend_rounds_the_corner(kind: str) -> None:
    """On seeded random parts the schedule passes every joint a blend resolves (λ at least
    two fine samples) without a stop, and the spline's every joint: each pass stops at its
    ends only, where linear MI stops at every joint too; and both run faster than linear MI
    within every limit. One-sided differences at the joints had read narrow blends as
    corners (measured on the wavy part: 33 stops and 22.02 s against linear MI's 20.83 s)."""
    from machine_sim.control.pass_geometry import fine_per_piece
    from machine_sim.run import run_scenario
    from machine_sim.scenario import parse_scenario

    part = random_part(12, kind)
    reports = {}
    for method in ("mi", "blend", "spline"):
        table = {
            "surface": {"control_points_h": np.asarray(part.control_points_h).tolist()},
            "toolpath": {"n": 5, "method": method, "direction": "u"},
            "machine": {"feed_mm_min": 3000},
        }
        reports[method] = run_scenario(parse_scenario(table, f"{kind}_{method}.toml")).report
    passes, joints = 6, 4
    assert reports["mi"]["feed"]["stops"] == passes * (joints + 2)
    blends = reports["blend"]["corner_blends"]
    narrow = int(np.sum(np.asarray(blends["half_width"]) < 2 / fine_per_piece(5)))
    assert reports["blend"]["feed"]["stops"] == 2 * passes + narrow
    assert reports["spline"]["feed"]["stops"] == 2 * passes
    for method in ("blend", "spline"):
        assert reports[method]["feed"]["command_limit_ratio_max"] <= 1.0 + 1e-6
        assert reports[method]["cycle_time_s"] < reports["mi"]["cycle_time_s"]


def test_a_program_blends_only_between_slerped_moves_and_within_tolerance() -> None:
    """five_axis_demo in mode mi with blend_corners: a joint next to a rapid, an arc or a
    TCP-off move keeps its corner (λ = 1e-9); every blended one is within 0.02 mm and 0.5 deg;
    away from the blends the path is the unblended mi path."""
    from pathlib import Path

    from machine_sim.machine.model import load_machine
    from machine_sim.programs.paths import program_path
    from machine_sim.programs.read import read_program

    machine = load_machine()
    demo = Path(__file__).parents[1] / "scenarios" / "programs" / "five_axis_demo.ngc"
    program = read_program(demo, machine=machine)
    blended = program_path(program, "mi", machine, blend=(0.02, 0.5))
    plain = program_path(program, "mi", machine)
    blends = blended.blends
    assert blends is not None
    slerped = blended.move_class == 3
    joints = slerped[:-1] & slerped[1:]
    assert np.all(blends.half_width[0, ~joints] <= 1e-9)
    assert blends.half_width[0, joints].min() > 1e-6
    assert blends.tip_deviation_mm.max() <= 0.02 and blends.axis_deviation_deg.max() <= 0.5
    lam = np.concatenate(([0.0], blends.half_width[0], [0.0]))
    sigma = np.linspace(0.0, blended.poses.n_moves, 4001)
    nearest = np.rint(sigma).astype(int)
    away = np.abs(sigma - nearest) > lam[nearest] + 1e-9
    got, want = blended.evaluate_line(0, sigma[away]), plain.evaluate_line(0, sigma[away])
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-9)


# Short moves across a part with the rotary words jittering by about half a degree, as a
# CAM system's tool-axis smoothing can leave them: C reverses inside most moves, beside a
# corner's stop. (machine-sim's own test program.)
_JITTERING_C = """G90 G21 G94
G0 Z-300.
M428
G0 X-18.5328 Y2.0073 Z10 A5.0827 C9.5866
G1 Z2.6216 F2000
G1 X-18.5195 Y2.2074 Z2.6211 A5.1270 C9.6676
G1 X-18.5062 Y2.4075 Z2.6207 A5.1713 C8.6883
G1 X-18.4928 Y2.6075 Z2.6205 A5.2155 C9.2795
G1 X-18.4795 Y2.8076 Z2.6204 A5.2597 C9.2805
G1 X-18.4662 Y3.0077 Z2.6204 A5.3038 C9.7043
G1 X-18.4528 Y3.2077 Z2.6205 A5.3479 C8.9421
G1 X-18.4395 Y3.4078 Z2.6208 A5.3919 C10.0595
G1 X-18.4261 Y3.6079 Z2.6212 A5.4359 C10.1085
G1 X-18.4128 Y3.8079 Z2.6217 A5.4798 C9.4790
G1 X-18.3995 Y4.0080 Z2.6223 A5.5236 C9.6573
G1 X-18.3861 Y4.2081 Z2.6231 A5.5674 C9.7916
G1 X-18.3728 Y4.4081 Z2.6241 A5.6112 C10.1261
G1 X-18.3595 Y4.6082 Z2.6251 A5.6549 C10.3864
G1 X-18.3461 Y4.8083 Z2.6263 A5.6985 C10.8895
G0 Z20
M30
"""


def test_a_program_with_jittering_rotary_words_runs_blended_within_every_limit(tmp_path) -> None:
    """Blended, this program once stopped with "the speed profile stalls": C's reversal beside
    a stop (`machine_sim.control.topp`, the step rule). Now it runs, blended and not, within
    every limit, its corners within their tolerances."""
    from machine_sim.run import run_scenario
    from machine_sim.scenario import parse_scenario

    program = tmp_path / "jitter.ngc"
    program.write_text(_JITTERING_C)
    reports = {}
    for blend in (False, True):
        table = {"program": {"path": str(program), "mode": "mi", "blend_corners": blend}}
        reports[blend] = run_scenario(parse_scenario(table, str(program))).report
    for report in reports.values():
        assert np.isfinite(report["cycle_time_s"])
        assert report["feed"]["command_limit_ratio_max"] <= 1.0 + 1e-6
    corners = reports[True]["corner_blends"]
    assert corners["corners"] == 17 and corners["tip_deviation_max_mm"] <= 0.02


def test_blended_corners_outside_mode_mi_exit_2(tmp_path, capsys) -> None:
    from pathlib import Path

    from machine_sim.cli import main

    src = Path(__file__).parents[1] / "scenarios" / "programs" / "five_axis_demo_mi_blend.toml"
    text = src.read_text().replace('mode = "mi"', 'mode = "tcp"')
    text = text.replace('"five_axis_demo.ngc"', f'"{src.parent / "five_axis_demo.ngc"}"')
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    assert main(["run", str(scenario)]) == 2
    err = capsys.readouterr().err
    assert "blend_corners" in err and "mode = 'tcp'" in err and "expected mode = 'mi'" in err
