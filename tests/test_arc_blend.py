"""Corners beside an arc (G2 / G3) blended within the path tolerance (`programs.curved_blend`):
the construction's ramps and the arcs' derivatives against finite differences, and seeded
contours of lines and arcs (tangent and not, TCP on and off) in modes tcp, vector and axis,
measured on the commanded path against the programmed one independently of the blend code
(`test_path_blend`'s measures): the tip within P + 1 µm of the unblended path and of each
blended corner, the tool axis within 0.5°, the command within every joint limit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_path_blend import (
    AXIS_DEG,
    LIMIT_RTOL,
    ON_PATH_MM,
    TIP_SLACK_MM,
    _deviations,
    _fd_ratio,
    _gap,
    _in_blend,
    _scenario,
    _timed,
)

from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import load_machine
from machine_sim.programs.arcs import arc_derivatives, arc_points
from machine_sim.programs.blend_sum import legs, ramps

P_MM = 0.01


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def test_the_ramps_meet_the_kinks_with_two_derivatives_at_both_ends() -> None:
    """R1 − s₊ and R2 − s₊²/2 vanish with their first and second derivatives at s = ±λ
    (one-sided differences, h = 1e-5 λ), are C² inside, and R1's blend is mode_blend's
    quintic x_k + λ (−α a + β b) with straight legs (1e-12)."""
    lam = 0.37
    h = 1e-5 * lam
    for end, side in ((-lam, 1.0), (lam, -1.0)):
        s = end + side * h * np.arange(3)
        for f in ramps(s, np.full(3, lam)):
            assert abs(f[0]) < 1e-15
            assert abs((f[1] - f[0]) / h) < 1e-4  # slope O(h)
            assert abs((f[2] - 2 * f[1] + f[0]) / h**2) < 1e-3 * 10  # curvature O(h)
    rng = np.random.default_rng(7)
    a, b, x_k = rng.normal(size=(3, 6))
    s = np.linspace(-lam, lam, 101)
    r1, _ = ramps(s, np.full_like(s, lam))
    programmed = x_k + np.where(s[:, None] < 0, s[:, None] * a, s[:, None] * b)
    alpha, beta = legs((s + lam) / (2 * lam))
    quintic = x_k + lam * (-alpha[:, None] * a + beta[:, None] * b)
    np.testing.assert_allclose(programmed + r1[:, None] * (b - a), quintic, atol=1e-12)


def test_the_arcs_derivatives_are_their_points_finite_differences() -> None:
    """`arc_derivatives` against central differences of `arc_points` (h = 1e-4; error
    O(h²) of the arc's size), on seeded helical arcs whose end radius differs by rounding."""
    rng = np.random.default_rng(11)
    n = 50
    center = rng.normal(scale=20.0, size=(n, 3))
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    u = np.cross(normal, rng.normal(size=(n, 3)))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    radius = rng.uniform(0.2, 30.0, n)
    angle = rng.uniform(0.05, 2 * np.pi, n)
    p0 = center + radius[:, None] * u
    v = np.cross(normal, u)
    p1 = (
        center
        + (radius * 1.001)[:, None] * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * v)
        + rng.uniform(-3, 3, n)[:, None] * normal
    )
    h = 1e-4
    for t0 in (0.0, 0.3, 1.0):
        t = np.full(n, t0)
        first, second = arc_derivatives(p0, p1, center, normal, angle, t)
        at = [arc_points(p0, p1, center, normal, angle, t + k * h) for k in (-1, 0, 1)]
        scale = (radius * angle**2)[:, None] + 1.0
        np.testing.assert_allclose((at[2] - at[0]) / (2 * h), first, atol=1e-6 * scale.max())
        fd2 = (at[2] - 2 * at[1] + at[0]) / h**2
        assert np.all(np.abs(fd2 - second) <= 1e-4 * scale)


def _contour(seed: int, tcp_off: bool = False) -> str:
    """A seeded contour of lines and arcs under G64 P0.01: tangent arcs (G2 and G3, radius
    0.5-20 mm, sweep 10-160°), lines that continue tangentially or turn by up to 60°, the
    tool axis tilting and turning on some moves. With ``tcp_off`` the same in axis values
    with TCP off (the q chart), A and C still."""
    rng = np.random.default_rng(seed)
    lines = ["G21 G90 G94 G17", "G54", "G0 Z-300."]
    if tcp_off:
        x, y, z, a, c = 0.0, 0.0, -250.0, 0.0, 0.0
        lines += [f"G0 X{x} Y{y} Z{z} A0 C0", "G64 P0.01", "G1 X1 F1500"]
        x = 1.0
    else:
        x, y, z, a, c = -20.0, -20.0, 2.0, 10.0, 0.0
        lines += ["M428", "G0 X-20 Y-20 Z10 A10 C0", "G64 P0.01", "G1 Z2 F1500"]
    heading = 0.0
    for _ in range(26):
        kind = rng.choice(["line", "arc", "arc", "kink"])
        rot = "" if tcp_off else f" A{a:.4f} C{c:.4f}"
        if kind == "kink":
            heading += np.radians(rng.uniform(-60.0, 60.0))
            kind = "line"
        if kind == "line":
            step = rng.uniform(2.0, 12.0)
            x, y = x + step * np.cos(heading), y + step * np.sin(heading)
            if not tcp_off and rng.random() < 0.5:
                a = float(np.clip(a + rng.uniform(-3.0, 3.0), 2.0, 30.0))
                c += rng.uniform(-10.0, 10.0)
                rot = f" A{a:.4f} C{c:.4f}"
            lines.append(f"G1 X{x:.4f} Y{y:.4f}{rot}")
            continue
        r = rng.uniform(0.5, 20.0)
        sweep = np.radians(rng.uniform(10.0, 160.0))
        ccw = rng.random() < 0.5
        left = heading + (np.pi / 2 if ccw else -np.pi / 2)
        cx, cy = x + r * np.cos(left), y + r * np.sin(left)
        start = np.arctan2(y - cy, x - cx)
        end = start + (sweep if ccw else -sweep)
        ex, ey = cx + r * np.cos(end), cy + r * np.sin(end)
        word = "G3" if ccw else "G2"
        lines.append(f"{word} X{ex:.4f} Y{ey:.4f} I{cx - x:.4f} J{cy - y:.4f}{rot}")
        x, y = ex, ey
        heading += sweep if ccw else -sweep
    lines += ["G0 Z20" if not tcp_off else "G0 Z-200", "M429" if not tcp_off else "", "M30"]
    return "\n".join(line for line in lines if line) + "\n"


@pytest.mark.parametrize(
    ("mode", "seed", "tcp_off"),
    [("tcp", 1, False), ("vector", 2, False), ("axis", 3, False), ("tcp", 4, True)],
)
def test_seeded_contours_blend_their_arc_corners_within_p(
    mode: str, seed: int, tcp_off: bool, machine, tmp_path: Path
) -> None:
    """Every corner beside an arc that blends keeps the tip within P + 1 µm of the
    programmed path and of the corner, the axis within 0.5°; the tip is on the programmed path
    outside the blends; every joint within its limits; in modes tcp and vector (and TCP off)
    most tangent arc corners blend, in mode axis those between two arcs; and the cycle is
    under the exact stops'."""
    program = tmp_path / f"contour_{seed}.ngc"
    program.write_text(_contour(seed, tcp_off), encoding="utf-8")
    path, tp = _timed(_scenario(mode, program), machine)
    prog = path.program
    reason = path.corner_reason
    assert reason is not None
    arc_side = prog.is_arc[:-1] | prog.is_arc[1:]
    both = prog.is_arc[:-1] & prog.is_arc[1:]
    blended_arcs = np.flatnonzero(arc_side & (reason == ""))
    if mode == "axis":
        assert np.all(reason[arc_side & ~both] != "")  # joint-linear lines beside arcs: kept
        assert np.count_nonzero(both & (reason == "")) >= 2
    else:
        assert len(blended_arcs) >= 0.5 * np.count_nonzero(arc_side)
    tip_dev, axis_dev, sigma = _deviations(path, tp, machine)
    assert tip_dev.max() <= P_MM + TIP_SLACK_MM
    assert axis_dev.max() <= AXIS_DEG
    far = ~_in_blend(path, sigma)
    assert tip_dev[far].max(initial=0.0) < ON_PATH_MM
    tip = forward_kinematics(machine, tp.q)[0]
    gaps = [_gap(tip[np.abs(sigma - c - 1) < 0.5], path.poses.tip_mm[c + 1]) for c in blended_arcs]
    assert max(gaps) <= P_MM + TIP_SLACK_MM
    assert _fd_ratio(machine, tp.q) <= 1.0 + LIMIT_RTOL
    _, stopped = _timed(_scenario(mode, program, exact_stops=True), machine)
    assert tp.cycle_time_s < stopped.cycle_time_s


PLANES = """G21 G90 G94 G17 G64 P0.01
G0 Z-300.
M428
G0 X0 Y0 Z10 A10 C0
G1 Z2 F600
G1 X10 F1200
G2 X10 Y0 I0 J-5
G1 X20
G3 X30 Y10 Z4 I0 J10
G1 Y20 Z4
G18
G2 X40 Y20 Z4 I5 K0
G1 X50 Z4
G19
G3 Y30 Z4 J5 K0
G17
G1 X50 Y40 Z4
G0 Z20
M429
M30
"""


@pytest.mark.parametrize("mode", ["tcp", "vector"])
def test_full_circles_helices_and_the_other_planes_blend_within_p(
    mode: str, machine, tmp_path: Path
) -> None:
    """A full circle (G2 back to its start) between tangent lines, a helical G3, and arcs in
    G18 and G19 meeting lines at 90°: the tangent corners blend (the full circle's both), the
    90° ones are not sharp turns, and the commanded tip stays within P + 1 µm of the
    programmed path, within every joint limit."""
    program = tmp_path / "planes.ngc"
    program.write_text(PLANES, encoding="utf-8")
    path, tp = _timed(_scenario(mode, program), machine)
    reason = path.corner_reason
    assert reason is not None
    circle = int(np.flatnonzero(path.program.is_arc)[0])  # the full circle, after the G1 X10
    assert reason[circle - 1] == "" and reason[circle] == ""
    assert "sharp turn" not in set(reason)
    assert np.count_nonzero(reason == "") >= 5
    tip_dev, axis_dev, _ = _deviations(path, tp, machine)
    assert tip_dev.max() <= P_MM + TIP_SLACK_MM
    assert axis_dev.max() <= AXIS_DEG
    assert _fd_ratio(machine, tp.q) <= 1.0 + LIMIT_RTOL
