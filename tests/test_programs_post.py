"""Tests of the post-processor: round trips for every format, determinism, header, options."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.errors import ScenarioError
from machine_sim.machine.model import load_machine
from machine_sim.programs import (
    FORMATS,
    POST_TOLERANCE,
    parse_apt,
    parse_ngc,
    post,
    program_path,
    program_poses,
    programmed_time,
    sample_path,
    tool_frames,
)


@pytest.fixture(scope="module")
def machine():
    return load_machine()


def _frames(rng: np.random.Generator, n: int) -> np.ndarray:
    """Seeded reachable poses off the pole: tips near the work origin, tilt 5° to 50°, C over
    one and a half turns."""
    tip = rng.uniform([-40, -40, 0], [40, 40, 30], size=(n, 3))
    a = np.radians(rng.uniform(5, 50, size=n))
    c = np.radians(np.linspace(0.0, 540.0, n))
    axis = np.stack((np.sin(a) * np.sin(c), np.sin(a) * np.cos(c), np.cos(a)), axis=1)
    return tool_frames(tip, axis)


def _read_back(text: str, fmt: str):
    if fmt == "apt":
        return parse_apt(text)
    return parse_ngc(text, tool_table_mm={1: 0.0})


def _angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.sum(u * v, axis=1)))


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("feed_mode", ["G94", "G93"])
def test_post_then_read_gives_the_same_poses_within_the_printed_precision(machine, fmt, feed_mode):
    if fmt == "apt" and feed_mode == "G93":
        pytest.skip("APT CL has no inverse time")
    frames = _frames(np.random.default_rng(7), 40)
    text = post(frames, machine, format=fmt, feed_mode=feed_mode, feed_mm_min=2000.0)
    poses = program_poses(_read_back(text, fmt), machine)
    read = slice(0, None) if fmt == "apt" else slice(1, None)  # APT: the first GOTO is the start
    tip_tol = POST_TOLERANCE["tip_mm"]
    axis_tol = POST_TOLERANCE["tool_axis_deg_apt" if fmt == "apt" else "tool_axis_deg"]
    assert poses.tip_mm[read].shape == (40, 3)
    np.testing.assert_allclose(poses.tip_mm[read], frames[:, :3, 3], rtol=0, atol=tip_tol)
    assert np.max(_angle_deg(poses.tool_axis[read], frames[:, :3, 2])) < axis_tol
    # C is unwound: one and a half turns, one way.
    c = poses.q[read, 4]
    assert np.all(np.diff(c) * np.sign(c[-1] - c[0]) > 0)
    np.testing.assert_allclose(abs(c[-1] - c[0]), 3 * np.pi, atol=1e-5)


def test_g93_feeds_give_back_the_tip_feed(machine) -> None:
    frames = _frames(np.random.default_rng(11), 20)
    text = post(frames, machine, feed_mode="G93", feed_mm_min=1500.0)
    poses = program_poses(parse_ngc(text), machine)
    time = programmed_time(poses)
    feed_moves = ~poses.program.is_rapid
    np.testing.assert_allclose(time.feed_mm_min[feed_moves], 1500.0, rtol=1e-5)


def test_the_output_is_deterministic_and_names_its_source(machine) -> None:
    frames = _frames(np.random.default_rng(3), 10)
    header = {"scenario": "scenarios/demo (v2).toml", "note": "two\nlines"}
    first = post(frames, machine, header=header)
    assert first == post(frames, machine, header=header)
    lines = first.splitlines()
    assert lines[0] == "%" and lines[-1] == "%" and lines[-2] == "M30"
    assert "( scenario: scenarios/demo [v2].toml )" in lines
    assert "( note: two lines )" in lines
    assert "( machine: trunnion_ac )" in lines
    assert "M428" in lines and "M429" in lines
    apt = post(frames, machine, format="apt", header={"scenario": "x"})
    assert apt.splitlines()[:2] == ["$$ machine-sim post: format apt, feed G94", "$$ scenario: x"]
    fanuc = post(frames, machine, format="fanuc", tool=3)
    assert "G43.4 H3" in fanuc.splitlines() and "G49" in fanuc.splitlines()


def test_the_conventional_dialect_round_trips_with_the_same_dialect(machine) -> None:
    frames = _frames(np.random.default_rng(5), 12)
    text = post(frames, machine, dialect="conventional")
    back = program_poses(parse_ngc(text, dialect="conventional"), machine)
    np.testing.assert_allclose(back.tip_mm[1:], frames[:, :3, 3], rtol=0, atol=1e-4)
    assert np.max(_angle_deg(back.tool_axis[1:], frames[:, :3, 2])) < 1e-4


def test_poses_in_the_pole_cone_state_the_pole_rule_deviation(machine) -> None:
    tip = np.stack((np.linspace(-20, 20, 21), np.zeros(21), np.full(21, 5.0)), axis=1)
    # The tilt dips to 0.3° (inside the 0.5° cone) while the azimuth swings 90° inside it.
    s = np.linspace(-1.0, 1.0, 21)
    a = np.radians(0.3 + 1.7 * s**2)
    c = np.radians(90.0 + 45.0 * np.tanh(8.0 * s))
    axis = np.stack((np.sin(a) * np.sin(c), np.sin(a) * np.cos(c), np.cos(a)), axis=1)
    text = post(tool_frames(tip, axis), machine)
    line = next(x for x in text.splitlines() if x.startswith("( precision:"))
    deviation = float(line.split("at most ")[1].split(" deg")[0])
    assert 0.0 < deviation <= np.degrees(machine.pole_half_angle_rad) + 1e-9
    back = program_poses(parse_ngc(text), machine)
    assert np.max(_angle_deg(back.tool_axis[1:], axis)) <= deviation + 1e-4


def test_a_path_is_sampled_to_the_chordal_tolerance_and_posted_pass_by_pass(machine) -> None:
    program = parse_ngc(
        "M428\nG0 X-20 Y0 Z10 A10 C0\nG1 Z2 F500\nG2 X20 Y0 I20 J0 A30\nG1 X30 C60\n",
        machine=machine,
    )
    path = program_path(program_poses(program, machine), "mi")
    ((sigma, tip, _),) = sample_path(path, 0.002)
    mid = 0.5 * (sigma[:-1] + sigma[1:])
    chord_mid = 0.5 * (tip[:-1] + tip[1:])
    deviation = np.linalg.norm(path.evaluate_line(0, mid)[0] - chord_mid, axis=1)
    assert np.max(deviation) <= 0.002
    assert set(np.arange(program.n_moves + 1.0)) <= set(sigma.tolist())
    text = post(path, machine, chord_tol_mm=0.002, header={"scenario": "arc"})
    back = program_poses(parse_ngc(text), machine)
    assert back.n_moves == len(sigma)
    np.testing.assert_allclose(back.tip_mm[1:], tip, rtol=0, atol=1e-4)


def test_bad_options_are_named(machine) -> None:
    frames = _frames(np.random.default_rng(1), 3)
    for kwargs, pattern in (
        ({"format": "heidenhain"}, r"format = 'heidenhain': expected one of linuxcnc, fanuc"),
        ({"feed_mode": "G95"}, r"feed_mode = 'G95': expected one of G94, G93"),
        ({"feed_mm_min": 0.0}, r"feed_mm_min = 0.0: expected a feed > 0"),
        ({"format": "apt", "feed_mode": "G93"}, r"format 'apt' gives feeds as FEDRAT"),
    ):
        with pytest.raises(ScenarioError, match=pattern):
            post(frames, machine, **kwargs)
    with pytest.raises(ScenarioError, match=r"frames of shape \(3, 3\)"):
        post(np.zeros((3, 3)), machine)


def test_several_passes_are_posted_with_retracts_between_them(machine) -> None:
    frames = _frames(np.random.default_rng(9), 12)
    text = post([frames[:6], frames[6:]], machine, retract_mm=5.0)
    back = program_poses(parse_ngc(text), machine)
    prog = back.program
    # Retract, over to above the next start, approach: three rapids (the approach ends on the
    # part, not in it); then the second pass's five cuts.
    assert prog.kind.tolist() == ["rapid"] + ["feed"] * 5 + ["rapid"] * 3 + ["feed"] * 5
    np.testing.assert_allclose(back.tip_mm[1:7], frames[:6, :3, 3], atol=1e-4)
    np.testing.assert_allclose(back.tip_mm[9:], frames[6:, :3, 3], atol=1e-4)
    up = back.tip_mm[7] - frames[5, :3, 3]
    np.testing.assert_allclose(up, 5.0 * back.tool_axis[6], atol=1e-4)
