"""Path-tolerance blending of a program's corners (G64 P, `[program] path_tolerance_mm`) in
every mode, measured on the commanded path against the programmed one, independently of the
blend code: the tip within P + 1 µm of the unblended path at the same σ and of the corner,
the tool axis within the stated angle, and the command within every joint limit by finite
differences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from utils import time_program_pass

from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.programs import parse_ngc, program_path, program_poses, read_program
from machine_sim.run import _resolved_blends, build_path, time_passes
from machine_sim.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = ROOT / "scenarios" / "programs"
NGC = PROGRAMS / "five_axis_demo.ngc"
DT_S = 1e-3
TIP_SLACK_MM = 1e-3  # the bound: P + 1 µm
AXIS_DEG = 0.5  # [program] path_axis_tolerance_deg's default
LIMIT_RTOL = 1e-6  # the bound on the ratio to any joint limit


def _scenario(mode: str, program: Path = NGC, **keys: object):
    data = {"program": {"path": str(program), "mode": mode, **keys}}
    return parse_scenario(data, f"test {mode} {keys}")


def _timed(scenario, machine):
    path, _, _ = build_path(scenario, machine)
    return path, time_passes(scenario, path, path.poses.machine, DT_S, lower_bound=False)[0]


def _fd_ratio(machine, q: np.ndarray) -> float:
    """The largest ratio of the command's finite differences to a velocity, acceleration or
    jerk limit."""
    ratios = [
        np.abs(np.diff(q, n=k, axis=0)) / DT_S**k / lim
        for k, lim in (
            (1, machine.velocity_max),
            (2, machine.acceleration_max),
            (3, machine.jerk_max),
        )
    ]
    return max(float(r.max()) for r in ratios)


# Segments a move of the unblended path is sampled into: the demo's arc (R 20 mm) then lies
# within (π 20 / 1000)² / (8 · 20) = 0.025 µm of its chords.
_DENSE = 1000
ON_PATH_MM = 1e-4  # outside the blends the tip is on the unblended path: 0.1 µm


def _deviations(path, tp, machine) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per commanded sample: the tip's distance (mm) from the unblended path (its nearest
    point on the moves either side of the sample's), the tool axis's angle (deg) from the
    unblended path's at the same σ, and the move σ."""
    plain = program_path(path.poses, path.mode)
    sigma = path.move_sigma(tp.sigma)
    tip, axis = forward_kinematics(machine, tp.q)
    axis0 = plain.evaluate_line(0, sigma)[1]
    cos = np.clip(np.sum(axis * axis0, axis=-1), -1.0, 1.0)
    m = path.n_moves
    dense = plain.evaluate_line(0, np.linspace(0.0, m, m * _DENSE + 1))[0]
    move = np.clip(np.floor(sigma).astype(int), 0, m - 1)
    gap = np.empty(len(sigma))
    for j in range(m):
        rows = np.flatnonzero(move == j)
        lo, hi = max(j - 1, 0) * _DENSE, min(j + 2, m) * _DENSE
        gap[rows] = _polyline_distance(tip[rows], dense[lo : hi + 1])
    return gap, np.degrees(np.arccos(cos)), sigma


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` (..., 3) to the segments ``a``-``b`` (..., 3)."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-30), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


_NEAR_VERTICES = 16


def _polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """The least distance from each of ``points`` (N, 3) to the polyline through ``line``
    (M, 3), exactly that of trying every segment: the segments at the point's 16 nearest
    vertices (a k-d tree) are tried, and every other segment, both of whose ends are at least
    the 16th vertex's distance d16 away, is at least d16 − (longest segment) / 2 away; where
    that bound does not exceed the best found, the point tries every segment."""
    a, b = line[:-1], line[1:]
    n_seg = len(a)
    if len(points) == 0:
        return np.empty(0)
    k = min(_NEAR_VERTICES, len(line))
    d_k, vertex = cKDTree(line).query(points, k=k)
    d_k, vertex = d_k.reshape(len(points), k), vertex.reshape(len(points), k)
    seg = np.clip(np.concatenate([vertex - 1, vertex], axis=1), 0, n_seg - 1)
    best = _segment_distance(points[:, None, :], a[seg], b[seg]).min(axis=1)
    half = 0.5 * float(np.linalg.norm(b - a, axis=-1).max())
    unsure = np.flatnonzero(~(d_k[:, -1] - half > best)) if k < len(line) else []
    for i in unsure:
        best[i] = _segment_distance(points[i], a, b).min()
    return best


def _gap(points: np.ndarray, corner: np.ndarray) -> float:
    """The least distance (mm) from ``corner`` to the polyline through ``points``."""
    a, ab = points[:-1], np.diff(points, axis=0)
    t = np.sum((corner - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-30)
    return float(np.linalg.norm(a + np.clip(t, 0, 1)[:, None] * ab - corner, axis=-1).min())


@pytest.fixture(scope="module")
def machine():
    return load_machine()


@pytest.mark.parametrize("mode", ["tcp", "vector", "axis", "mi"])
def test_the_demo_program_blends_within_its_g64_p(mode: str, machine) -> None:
    """five_axis_demo.ngc's G64 P0.01: every corner the blend takes stays within 0.01 mm +
    1 µm of the programmed path and the corner, the axis within 0.5°, and the command within
    every limit; the rapids keep their stops."""
    path, tp = _timed(_scenario(mode), machine)
    m = path.poses.machine
    reason = path.corner_reason
    assert reason is not None
    blended = np.flatnonzero(reason == "")
    assert len(blended) >= 12  # the chamfer's corners at least
    assert "rapid" in set(reason)
    # A G93 / G94 switch is no reason to stop (LinuxCNC blends it).
    switch = np.flatnonzero(np.diff(path.program.inverse_time))
    assert len(switch) == 2 and "feed mode switch" not in set(reason[switch])
    tip_dev, axis_dev, sigma = _deviations(path, tp, m)
    assert tip_dev.max() <= 0.01 + TIP_SLACK_MM
    assert axis_dev.max() <= AXIS_DEG
    # The commanded tip leaves the unblended path only within the blends' spans.
    far = ~_in_blend(path, sigma)
    assert far.sum() > 0.5 * len(sigma)
    assert tip_dev[far].max(initial=0.0) < ON_PATH_MM
    # Each blended corner: the commanded tip's nearest approach to the programmed corner.
    # (to the commanded path's chords between servo samples, 20 µm apart at 1200 mm/min).
    tip = forward_kinematics(m, tp.q)[0]
    gaps = np.array(
        [_gap(tip[np.abs(sigma - c - 1) < 0.5], path.poses.tip_mm[c + 1]) for c in blended]
    )
    assert gaps.max() <= 0.01 + TIP_SLACK_MM
    # The chamfer's corners are cut, not passed through (a corner into the rotation about the
    # tip is: the tip stops there while A starts turning). In mode mi the chamfer's screw
    # motions about C are nearly the circle, so its corners are hardly corners: 26-52 nm.
    assert np.sum(gaps > 1e-5) >= 12
    assert _fd_ratio(m, tp.q) <= 1.0 + LIMIT_RTOL


def test_g61_reproduces_the_exact_stops_bit_for_bit(machine, tmp_path: Path) -> None:
    """The demo program with G61 for its G64 P0.01, and with ``exact_stops``, time exactly as
    the unblended path does: the same samples, bit for bit."""
    g61 = tmp_path / "g61.ngc"
    g61.write_text(NGC.read_text(encoding="utf-8").replace("G64 P0.01", "G61"), encoding="utf-8")
    path, stopped = _timed(_scenario("tcp", g61), machine)
    assert path.corner_reason is None and path.mode_blends is None and path.sub == 1
    _, forced = _timed(_scenario("tcp", exact_stops=True), machine)
    plain = program_path(program_poses(read_program(NGC, machine=machine), machine), "tcp")
    direct = time_program_pass(plain, plain.poses.machine, DT_S)
    for tp in (stopped, forced):
        np.testing.assert_array_equal(tp.q, direct.q)
        np.testing.assert_array_equal(tp.sigma, direct.sigma)


def _in_blend(path, sigma: np.ndarray) -> np.ndarray:
    """Which move parameters fall within a blend's span (selects samples, measures nothing)."""
    blends = path.mode_blends if path.mode_blends is not None else path.blends
    lam = np.ravel(blends.half_width)
    k = np.clip(np.rint(sigma).astype(int), 1, len(lam))
    inside = np.abs(sigma - k) < lam[k - 1] + 1e-9
    # A span wider than half a move (`blend_widen`) also covers its neighbours' σ.
    reach = int(np.ceil(lam.max(initial=0.0) - 0.5))
    for offset in (o for o in range(-reach, reach + 1) if o):
        j = np.clip(k + offset, 1, len(lam))
        inside |= (j == k + offset) & (np.abs(sigma - j) < lam[j - 1] + 1e-9)
    return inside


def _seeded_program(seed: int) -> str:
    """A CAM-like run of short G1 moves with TCP on: turns of a few degrees to 40°, the tool
    axis leaning and turning, a G64 P that changes along the way (and one G61 stretch)."""
    rng = np.random.default_rng(seed)
    lines = ["G21 G90 G94 G17", "G54", "G0 Z-300.", "M428", "G0 X-20 Y-20 Z10 A10 C0", "G1 Z2 F900"]
    x, y, heading, a, c = -20.0, -20.0, 0.0, 10.0, 0.0
    for i in range(24):
        if i % 8 == 0:
            lines.append(f"G64 P{rng.choice([0.005, 0.02, 0.05]):.3f}")
        if i == 17:
            lines.append("G61")
        if i == 20:
            lines.append("G64 P0.03")
        heading += np.radians(rng.uniform(-40.0, 40.0))
        step = rng.uniform(0.5, 6.0)
        x, y = x + step * np.cos(heading), y + step * np.sin(heading)
        a = float(np.clip(a + rng.uniform(-2.0, 2.0), 2.0, 30.0))
        c += rng.uniform(-5.0, 5.0)
        lines.append(f"G1 X{x:.4f} Y{y:.4f} A{a:.4f} C{c:.4f}")
    lines += ["G0 Z20", "M429", "M30"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(("mode", "seed"), [("tcp", 1), ("vector", 2), ("axis", 3), ("mi", 4)])
def test_seeded_programs_blend_within_each_moves_tolerance(mode: str, seed: int, machine) -> None:
    """Seeded programs whose G64 P changes from move to move: each corner within the smaller
    P of its two moves (+ 1 µm) at the same σ, the axis within 0.5°, the corners under G61
    kept, and the command within every limit."""
    text = _seeded_program(seed)
    prog = parse_ngc(text, f"seed {seed}", machine=machine)
    poses = program_poses(prog, machine)
    tol = prog.path_tolerance_mm
    path = _resolved_blends(program_path(poses, mode, path_tolerance=(tol, AXIS_DEG)))
    tp = time_program_pass(path, machine, DT_S)
    reason = path.corner_reason
    assert reason is not None
    assert np.sum(reason == "") >= 10
    g61 = np.flatnonzero(np.isnan(tol[:-1]) & ~prog.is_rapid[:-1] & ~prog.is_rapid[1:])
    assert len(g61) >= 2 and set(reason[g61]) == {"exact stop"}
    tip_dev, axis_dev, sigma = _deviations(path, tp, machine)
    corner = np.clip(np.rint(sigma).astype(int), 1, prog.n_moves - 1) - 1
    bound = np.fmin(tol[corner], tol[corner + 1])
    near = np.isfinite(bound)
    assert np.all(tip_dev[near] <= bound[near] + TIP_SLACK_MM)
    assert tip_dev[~near].max(initial=0.0) < ON_PATH_MM
    assert axis_dev.max() <= AXIS_DEG
    assert tip_dev.max() > 1e-3  # something blended
    assert _fd_ratio(machine, tp.q) <= 1.0 + LIMIT_RTOL


@pytest.mark.parametrize(
    ("name", "keys"),
    [
        ("five_axis_demo_apt", {}),
        ("five_axis_demo_apt", {"path_tolerance_mm": 0.02}),
        ("five_axis_demo_mi_blend", {}),
        ("bicubic_posted_mi", {}),
        ("bicubic_posted_mi", {"path_tolerance_mm": 0.02}),
    ],
)
def test_every_program_scenario_commands_within_the_limits(name: str, keys, machine) -> None:
    """The program scenarios not covered above, blended and not: finite differences of the
    command within every velocity, acceleration and jerk limit."""
    scenario = load_scenario(PROGRAMS / f"{name}.toml")
    if keys:
        spec = scenario.program.model_copy(update=keys)
        scenario = scenario.model_copy(update={"program": spec})
    path, tp = _timed(scenario, machine)
    assert (path.corner_reason is not None) == bool(keys)
    assert _fd_ratio(path.poses.machine, tp.q) <= 1.0 + LIMIT_RTOL


def test_unblended_demo_runs_within_the_limits(machine) -> None:
    """The demo program with every corner an exact stop, in every mode: within every limit."""
    for mode in ("tcp", "vector", "axis", "mi"):
        path, tp = _timed(_scenario(mode, exact_stops=True), machine)
        assert path.corner_reason is None and path.mode_blends is None
        assert _fd_ratio(path.poses.machine, tp.q) <= 1.0 + LIMIT_RTOL, mode


def test_a_finishing_raster_runs_through_its_blends_within_the_feed(machine, tmp_path) -> None:
    """A CAM finishing raster of 0.2-1 mm moves under G64 P0.01 (`finishing_program`), mode
    tcp: the tip never faster than F (the S-curve averages the speed along the path, not σ̇),
    the command within every limit, and the cycle well under the exact stops' (16.4 s against
    40.9 s when written)."""
    from machine_sim.programs.generate import finishing_program

    program = tmp_path / "finishing.ngc"
    program.write_text(finishing_program(60, seed=3), encoding="utf-8")
    cycles = {}
    for exact in (False, True):
        path, tp = _timed(_scenario("tcp", program, exact_stops=exact), machine)
        m = path.poses.machine
        tip = forward_kinematics(m, tp.q)[0]
        speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / DT_S
        feed = path.feed_mm_min(tp.sigma[1:]) / 60.0
        cut = ~path.rapid(tp.sigma[1:])
        assert (speed[cut] / feed[cut]).max() <= 1.0 + LIMIT_RTOL
        assert _fd_ratio(m, tp.q) <= 1.0 + LIMIT_RTOL
        cycles[exact] = tp.cycle_time_s
    assert cycles[False] < 0.6 * cycles[True]


COLLINEAR = """G21 G90 G94 G17
G54
G0 Z-300.
M428
G0 X0 Y0 Z10 A0 C0
G1 Z5 F600
{mode}
G1 X10 F1200
G1 X20
G1 X30
G0 Z20
M429
M30
"""


@pytest.mark.parametrize("mode", ["tcp", "axis"])
def test_g61_1_stops_at_every_move_end_and_g61_passes_collinear_ones(
    mode, machine, tmp_path
) -> None:
    """G61.1 (exact stop): the tip at rest where each of three collinear moves ends; G61
    (exact path): through those junctions at the feed (LinuxCNC's G-code reference, "G61,
    G61.1 Exact Path and Exact Stop")."""
    speeds = {}
    for word in ("G61", "G61.1"):
        program = tmp_path / f"{word}.ngc"
        program.write_text(COLLINEAR.format(mode=word), encoding="utf-8")
        path, tp = _timed(_scenario(mode, program), machine)
        tip = forward_kinematics(path.poses.machine, tp.q)[0]
        speed = np.r_[0.0, np.linalg.norm(np.diff(tip, axis=0), axis=1) / DT_S]
        sigma = path.move_sigma(tp.sigma)
        # The junctions X10 and X20: moves 3 | 4 and 4 | 5 (after a retract, the approach and
        # the plunge).
        speeds[word] = [float(speed[np.argmin(np.abs(sigma - k))]) for k in (4, 5)]
        assert _fd_ratio(path.poses.machine, tp.q) <= 1.0 + LIMIT_RTOL
    assert max(speeds["G61.1"]) < 0.5  # mm/s: at rest within a servo cycle's sampling
    assert min(speeds["G61"]) > 19.0  # F1200 = 20 mm/s through the collinear junctions
