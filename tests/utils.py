"""Shared test helpers: seeded random poses, the one pose comparison that handles S / −S, and
a scenario run as written and with one key changed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import g4


def random_rotation_matrices(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniform random rotations (n, 3, 3) from normalised Gaussian quaternions."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def random_matrices(rng: np.random.Generator, n: int, scale: float = 5.0) -> np.ndarray:
    m = np.zeros((n, 4, 4))
    m[:, :3, :3] = random_rotation_matrices(rng, n)
    m[:, :3, 3] = rng.uniform(-scale, scale, size=(n, 3))
    m[:, 3, 3] = 1.0
    return m


def random_poses(rng: np.random.Generator, n: int, scale: float = 5.0) -> g4.Element:
    return g4.from_matrix(random_matrices(rng, n, scale))


def random_elements(rng: np.random.Generator, n: int) -> g4.Element:
    """General elements with every blade and stored power filled."""
    return g4.Element(rng.normal(size=(n, 16, g4.KMAX - g4.KMIN + 1)))


def assert_poses_close(a: g4.Element, b: g4.Element, atol: float) -> None:
    """Poses equal as transforms: compares 4×4 matrices, so S, −S and λS all agree."""
    np.testing.assert_allclose(a.as_matrix(), b.as_matrix(), rtol=0, atol=atol)


def reports_with(path: Path, section: str, key: str, value: object) -> tuple[dict, dict]:
    """The reports of the scenario at ``path`` as written and with ``[section] key = value``."""
    import tomllib

    from machine_sim.run import run_scenario
    from machine_sim.scenario import parse_scenario

    data = tomllib.loads(path.read_text())
    base = run_scenario(parse_scenario(data, str(path))).report
    data[section][key] = value
    return base, run_scenario(parse_scenario(data, str(path))).report


def time_program_pass(path, machine, dt_s: float = 1e-3):
    """A program path's one pass timed as `machine_sim.run.time_passes` times it: the
    smooth joints at the planner's fine grid, the rapids, and the speed averaged along the
    path where the moves' corners are blended in coordinates."""
    from machine_sim.control.feed import time_pass
    from machine_sim.control.pass_geometry import fine_per_piece

    return time_pass(
        lambda s: path.evaluate_line(0, s),
        path.lines.n,
        machine,
        path.feed_mm_min,
        dt_s,
        lower_bound=False,
        smooth_joints=path.smooth_joints(0, fine_per_piece(path.lines.n)),
        rapid=path.rapid,
        smooth_by_feed=path.mode_blends is not None,
    )
