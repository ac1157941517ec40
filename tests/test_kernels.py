"""The compiled kernels against the numpy and plain-Python code they replaced
(`reference_kernels`): the patch's jet and nearest points, the phase-plane timing, g4's
dual-quaternion kernel; on seeded random inputs, and on every machine scenario's own feed
timing and interpolation error. Tolerances are stated per quantity: the kernels do the same
arithmetic element by element, so they agree to round-off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import reference_kernels as ref
from test_run import MACHINE_SCENARIOS

import g4
from g4 import _dq
from machine_sim.control import feed, feed_heuristic, topp
from machine_sim.errors import SurfaceError
from machine_sim.geometry.surfaces import PAPER_SURFACES, BezierPatch
from machine_sim.machine.model import load_machine
from machine_sim.run import build_path, model_path, time_passes
from machine_sim.scenario import Scenario, load_scenario

ROOT = Path(__file__).parents[1]


def _part(rng: np.random.Generator, kind: str, nu: int, nv: int) -> BezierPatch:
    """A seeded patch of degree (nu, nv): flat, tilted, wavy, or rational and wavy."""
    i, j = np.meshgrid(np.arange(nu + 1), np.arange(nv + 1), indexing="xy")
    x, y = 10.0 * i / nu, 8.0 * j / nv
    z = {
        "flat": np.zeros_like(x),
        "tilted": 0.3 * x - 0.2 * y,
        "wavy": rng.uniform(-2.0, 2.0, x.shape),
        "rational": rng.uniform(-2.0, 2.0, x.shape),
    }[kind]
    w = rng.uniform(0.5, 2.0, x.shape) if kind == "rational" else np.ones_like(x)
    xyz = np.stack([x, y, z], axis=-1)
    return BezierPatch.from_homogeneous(np.concatenate([xyz * w[..., None], w[..., None]], -1))


PARTS = [
    (kind, nu, nv)
    for kind in ("flat", "tilted", "wavy", "rational")
    for nu, nv in ((1, 1), (2, 3), (3, 3), (4, 2))
]


@pytest.mark.parametrize(("kind", "nu", "nv"), PARTS)
def test_patch_jet_equals_the_numpy_jet(kind: str, nu: int, nv: int) -> None:
    rng = np.random.default_rng(150 + nu * 10 + nv)
    patch = _part(rng, kind, nu, nv)
    u, v = rng.uniform(-0.3, 1.3, 500), rng.uniform(-0.3, 1.3, 500)
    for order in (1, 2):
        # Continued beyond [0, 1]² a rational patch's weight may vanish: NaN there in both.
        got = patch._jet(u, v, order, poles="nan")
        want = ref.jet(patch, u, v, order, poles="nan")
        for g, w in zip(got, want, strict=True):
            # round-off of sums of products of O(10) values and their derivatives
            scale = max(1.0, np.nanmax(np.abs(w)))
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-11 * scale, equal_nan=True)


@pytest.mark.parametrize("patch", [*PAPER_SURFACES, *(f"{k}-{a}{b}" for k, a, b in PARTS)])
def test_nearest_points_equal_the_numpy_newton(patch: str) -> None:
    """Both searches from the same grid starts, trimmed and continued, on points near the
    surface and far from it: the same feet."""
    rng = np.random.default_rng(160 + len(patch))
    if patch in PAPER_SURFACES:
        surface = PAPER_SURFACES[patch]
    else:
        kind, degrees = patch.split("-")
        surface = _part(rng, kind, int(degrees[0]), int(degrees[1]))
    uv = rng.uniform(0.0, 1.0, (300, 2))
    r, r_u, r_v = surface._jet(uv[:, 0], uv[:, 1], 1)
    normal = np.cross(r_u, r_v)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    points = r + rng.uniform(-0.5, 0.5, (300, 1)) * normal + rng.normal(scale=0.05, size=r.shape)
    start = surface.start_guesses(points)
    for lower, upper in ((-np.inf, np.inf), (0.0, 1.0)):
        got = surface._newton(points, start, lower, upper)
        want = ref.newton(surface, points, start, lower, upper)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        foot_got = surface._jet(got[:, 0], got[:, 1], 1)[0]
        foot_want = surface._jet(want[:, 0], want[:, 1], 1)[0]
        dist = np.linalg.norm(points - foot_got, axis=1)
        np.testing.assert_allclose(dist, np.linalg.norm(points - foot_want, axis=1), atol=1e-12)


def test_a_pole_on_the_search_is_named_by_both() -> None:
    surface = BezierPatch.from_homogeneous(
        [[[0, 0, 0, 1], [1, 0, 0, -1]], [[0, 1, 0, 1], [1, 1, 0, 1]]]
    )
    points = np.array([[0.5, 0.2, 0.0]])
    start = np.array([[0.5, 0.0]])  # w = (1 − 2u)(1 − v) + v vanishes there
    with pytest.raises(SurfaceError, match="pole"):
        ref.newton(surface, points, start, -np.inf, np.inf)
    with pytest.raises(SurfaceError, match="pole"):
        surface._newton(points, start, -np.inf, np.inf)


def test_phase_plane_equals_the_plain_loops() -> None:
    """The maximum-velocity curve and the forward–backward profile, on seeded random paths
    (with axes that do not move and caps that bind): equal to round-off."""
    rng = np.random.default_rng(170)
    for _ in range(20):
        m = int(rng.integers(5, 400))
        s = np.cumsum(rng.uniform(0.01, 0.5, m))
        q1 = rng.normal(size=(m, 5)) * (rng.uniform(size=(m, 5)) > 0.2)
        q2 = rng.normal(size=(m, 5)) * 10.0
        a_lim = rng.uniform(0.5, 5.0, (m, 5))
        x_cap = rng.uniform(0.0, 50.0, m)
        np.testing.assert_allclose(
            topp.acceleration_mvc(q1, q2, a_lim, x_cap),
            ref.acceleration_mvc(q1, q2, a_lim, x_cap),
            rtol=1e-12,
            atol=0,
        )
        np.testing.assert_allclose(
            topp.phase_plane_profile(s, q1, q2, a_lim, x_cap),
            ref.phase_plane_profile(s, q1, q2, a_lim, x_cap),
            rtol=1e-12,
            atol=1e-12,
        )


def test_the_feed_at_the_programmed_speed_equals_the_plain_loop() -> None:
    """`feed_heuristic._profile` (compiled) against the Python loop it replaced, on seeded
    passes with stretches where the tip does not move and caps that bind: equal but for a
    bit or two of the last place (seen: 1.8e-15 on 9.04)."""
    rng = np.random.default_rng(171)
    for _ in range(20):
        m = int(rng.integers(2, 3000))
        s = np.cumsum(rng.uniform(0.0, 0.5, m) * (rng.uniform(size=m) > 0.1))
        v_lim = rng.uniform(0.5, 60.0, m)
        a_t = rng.uniform(10.0, 2000.0, m)
        np.testing.assert_allclose(
            feed_heuristic._profile(s, v_lim, a_t),
            ref.speed_profile(s, v_lim, a_t),
            rtol=1e-15,
            atol=0,
        )


@pytest.mark.parametrize("seed", [0, 1])
def test_the_sensor_equals_the_numpy_sensor(seed: int) -> None:
    """`sensing.Sensor` (its compiled `sense`) against the numpy sensor it replaced, on a
    seeded random walk of states, with counts (states at exact half counts included), a
    filtered estimate and per-axis delays; and without any of them but a delay."""
    from machine_sim.control.sensing import Sensor, ServoSettings

    rng = np.random.default_rng(seed)
    si = np.array([1e-3, 1e-3, 1e-3, 1.0, 1.0])
    cases = [
        ServoSettings(
            resolution=np.array([1e-3, 1e-3, 5e-4, 1e-5, 2e-5]),
            velocity_filter_hz=800.0,
            delay_cycles=np.array([1, 0, 2, 1, 3]),
        ),
        ServoSettings(delay_cycles=np.array([2, 0, 1, 0, 3])),
        ServoSettings(velocity_filter_hz=300.0),
    ]
    for settings in cases:
        ours, theirs = Sensor(settings, si, 1e-3), ref.Sensor(settings, si, 1e-3)
        state = np.zeros(10)
        for k in range(300):
            state = state + rng.normal(scale=1e-6, size=10)
            if k % 50 == 7:  # exactly half a count on X: numpy's rounding to even
                state[0] = 2.5e-6
            np.testing.assert_array_equal(ours.measure(state), theirs.measure(state.copy()))


def test_the_compiled_block_check_says_clear_exactly_where_the_numpy_check_does() -> None:
    """`servo_kernel.block_clear` against the servo loop's numpy tests (divergence bound with
    its lag term, following-error limit, finite command) on seeded blocks whose errors sit on,
    just inside and just outside the bounds, and with a NaN or an infinite command."""
    from machine_sim.control.servo_kernel import block_clear

    rng = np.random.default_rng(12)
    si = np.array([1e-3, 1e-3, 1e-3, 1.0, 1.0])
    diverged = np.array([10.0, 10.0, 10.0, 0.1, 0.1]) * si
    lag = np.array([0.0, 0.01, 0.0, 0.02, 0.0])
    alarm = np.array([np.inf, 0.004, np.inf, 0.05, np.inf])
    verdicts = set()
    for _ in range(400):
        n = 65
        q_ref = rng.normal(size=(n, 5))
        qd_ref = rng.normal(size=(n, 5))
        bound = diverged + lag * np.abs(qd_ref * si)
        scale = rng.choice([0.5, 1.0, 1.0 + 1e-15, 2.0])
        error = bound * scale * rng.uniform(0.0, 1.0, size=(n, 5)) ** 8
        if rng.uniform() < 0.2:  # an error on its bound (to the rounding of q_ref - error)
            i, k = rng.integers(n), rng.integers(5)
            error[i, k] = bound[i, k]
        state = np.zeros((n, 10))
        state[:, :5] = q_ref - error
        u_raw = rng.normal(size=(n, 5))
        if rng.uniform() < 0.1:
            u_raw[rng.integers(n), rng.integers(5)] = rng.choice([np.nan, np.inf])
        e = q_ref - state[:, :5]
        numpy_clear = not (
            (~(np.abs(e) <= bound) | ~np.isfinite(u_raw)).any() or (np.abs(e) > alarm).any()
        )
        ours = block_clear((0, n), q_ref, qd_ref, state, u_raw, si, diverged, lag, alarm)
        assert ours == numpy_clear
        verdicts.add(ours)
    assert verdicts == {True, False}


def _leading(rng: np.random.Generator, n: int, scale: float = 1.0) -> tuple[np.ndarray, ...]:
    """Random non-unit even elements (q, p) with rotations up to ``scale`` rad."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    half = 0.5 * rng.uniform(-scale, scale, n)
    q = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis], 1)
    q *= rng.uniform(0.5, 2.0, (n, 1))
    return q, rng.normal(scale=20.0, size=(n, 4))


@pytest.mark.parametrize("scale", [1e-6, 0.15, 3.0])  # the series region, its edge, far out
def test_dual_quaternion_kernel_equals_the_numpy_kernel(scale: float) -> None:
    rng = np.random.default_rng(180)
    q0, p0 = _leading(rng, 400, scale)
    q1, p1 = _leading(rng, 400, scale)
    t = rng.uniform(-0.5, 1.5, 400)
    for got, want in (
        (_dq.qmul(q0, q1), ref.qmul(q0, q1)),
        (_dq.dq_mul(q0, p0, q1, p1), ref.dq_mul(q0, p0, q1, p1)),
        (_dq.dq_log(q0, p0), ref.dq_log(q0, p0)),
        (_dq.dq_exp(*ref.dq_log(q0, p0)), ref.dq_exp(*ref.dq_log(q0, p0))),
        (
            _dq.dq_power(q0, p0, t),
            ref.dq_exp(*(x * (t if x.ndim == 1 else t[:, None]) for x in ref.dq_log(q0, p0))),
        ),
        (_dq.dq_slerp(q0, p0, q1, p1, t, True), ref.slerp(q0, p0, q1, p1, t, True)),
        (_dq.dq_slerp(q0, p0, q1, p1, t, False), ref.slerp(q0, p0, q1, p1, t, False)),
    ):
        parts = (got, want) if isinstance(got, tuple) else ((got,), (want,))
        for g, w in zip(*parts, strict=True):
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-12 * max(1.0, np.abs(w).max()))


@pytest.mark.parametrize("surface", ["bicubic", "biquadratic", "wavy"])
def test_the_spline_solve_equals_the_numpy_solve(surface: str) -> None:
    """The compiled solve's control poses against the numpy solve's, on the paper's patches
    and a seeded wavy rational one (n = 5 and 9): the same transforms to 1e-9 mm and 1e-11
    (both stop once the knots are met to a tenth of 1e-10 mm and 1e-13; a control's scale and
    pseudo-scalar part, which move no point, are not held to that and differ by ~1e-7)."""
    from g4 import _spline
    from machine_sim.geometry.toolpath import _At, grid_lines

    rng = np.random.default_rng(190)
    patch = PAPER_SURFACES.get(surface) or _part(rng, "rational", 3, 3)
    for n in (5, 9):
        poses = _At(patch, grid_lines(n, "both"), 0.0, 0.0, None).knots().poses
        spline = g4.interpolating_spline(poses)
        q0, p0 = poses._leading("test")
        _, _, tq, tp = _dq.dq_normalize(q0, p0)
        target = _spline._signed(tq, tp)
        spread = _spline._knot_system_inverse(n + 1)
        want = ref.spline_controls(target, spread, 0.1 * _spline._ROTATION_TOL, 1e-11)
        got_m = g4.Element.from_leading(spline.q, spline.p).as_matrix()
        want_m = g4.Element.from_leading(*want).as_matrix()
        np.testing.assert_allclose(got_m[..., :3, :3], want_m[..., :3, :3], rtol=0, atol=1e-11)
        np.testing.assert_allclose(got_m[..., :3, 3], want_m[..., :3, 3], rtol=0, atol=1e-9)
        # The residual it reports is the knots' miss, measured here in numpy.
        values = ref._knot_values(spline.q, spline.p, spline.log_relative)
        miss = (
            g4.Element.from_leading(*values).as_matrix()[..., :3, 3] - poses.as_matrix()[..., :3, 3]
        )
        assert spline.residual == pytest.approx(np.linalg.norm(miss, axis=-1).max(), abs=1e-12)


def test_a_full_turn_is_refused_by_both_naming_the_index() -> None:
    q = np.array([[1.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0]])
    p = np.zeros((2, 4))
    with pytest.raises(g4.G4Error, match="full turn"):
        ref.dq_log(q, p)
    with pytest.raises(g4.G4Error, match=r"full turn.*at index \(1,\)"):
        _dq.dq_log(q, p)


# long_finish's 1 321 moves through the plain loops took 31 s of the suite: its first 300 lines
# (the header, the approach and 290 of the raster's 1 321 moves, six rows) are timed
# instead, the same program's shape (G93 under TCP, blends within G64 P0.01).
LONG_FINISH = "programs/long_finish.toml"
LONG_FINISH_LINES = 300


def _first_moves(scenario: Scenario, tmp_path: Path, lines: int) -> Scenario:
    """``scenario`` with its program cut after ``lines`` lines (and an M30)."""
    assert scenario.program is not None
    source = Path(scenario.path).parent / scenario.program.path
    text = source.read_text().splitlines()[:lines]
    cut = tmp_path / source.name
    cut.write_text("\n".join([*text, "M30", ""]))
    program = scenario.program.model_copy(update={"path": str(cut)})
    return scenario.model_copy(update={"program": program})


@pytest.fixture
def timed_both_ways(name: str, monkeypatch, tmp_path: Path) -> dict[str, tuple[list, list, object]]:
    """The machine scenario ``name``'s feed timing with the compiled phase plane and with the
    plain loops, and its design surface (made for the scenario's own test alone, so that the
    pytest-xdist workers share the scenarios out)."""
    scenario = load_scenario(ROOT / "scenarios" / name)
    if name == LONG_FINISH:
        scenario = _first_moves(scenario, tmp_path, LONG_FINISH_LINES)
    ms = scenario.machine
    machine = load_machine(model_path(ms.model, scenario.path), tool_length_mm=ms.tool_length_mm)
    if ms.pole_tolerance_deg is not None:
        machine = machine.with_pole_half_angle(np.radians(ms.pole_tolerance_deg))
    path, surface, _ = build_path(scenario, machine)
    machine = getattr(getattr(path, "poses", None), "machine", machine)
    dt_s = 1.0 / ms.servo_rate_hz
    fast = time_passes(scenario, path, machine, dt_s, lower_bound=False)
    with monkeypatch.context() as mp:
        mp.setattr(feed, "phase_plane_profile", ref.phase_plane_profile)
        slow = time_passes(scenario, path, machine, dt_s, lower_bound=False)
    return {name: (fast, slow, surface)}


@pytest.mark.parametrize("name", MACHINE_SCENARIOS)
def test_every_machine_scenario_is_timed_and_measured_as_before(
    timed_both_ways: dict[str, tuple[list, list, object]], name: str
) -> None:
    """The same commanded axes (1e-9 mm or rad, 1e-6 of the velocity and acceleration) and
    cycle count from the compiled timing as from the plain loops; and the same interpolation
    error of the commanded tips from the compiled nearest-point search as from the numpy one
    (1e-12 mm, and 1e-12 of the distance)."""
    fast, slow, surface = timed_both_ways[name]
    assert len(fast) == len(slow)
    for a, b in zip(fast, slow, strict=True):
        assert a.q.shape == b.q.shape
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
        for x, y in ((a.qd, b.qd), (a.qdd, b.qdd)):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-6 * max(1.0, np.abs(y).max()))
    if isinstance(surface, BezierPatch):
        tips = np.concatenate([p.tip_mm for p in fast])
        start = surface.start_guesses(tips)
        got = surface._newton(tips, start, -np.inf, np.inf)
        want = ref.newton(surface, tips, start, -np.inf, np.inf)
        feet = [surface._jet(x[:, 0], x[:, 1], 1)[0] for x in (got, want)]
        np.testing.assert_allclose(
            np.linalg.norm(tips - feet[0], axis=1),
            np.linalg.norm(tips - feet[1], axis=1),
            rtol=1e-12,  # tips of approach moves lie 80 mm off a program's part
            atol=1e-12,
        )
