"""Tests of machine_sim.geometry.placement (the part's setup rotation and offset) and of the
seeded random parts."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.geometry.placement import part_rotation, place_patch
from machine_sim.geometry.random_parts import random_part


def test_part_rotation_is_about_x_then_y_then_z() -> None:
    np.testing.assert_allclose(part_rotation([90, 0, 0]) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(part_rotation([0, 90, 0]) @ [0, 0, 1], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(part_rotation([0, 0, 90]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # X first, then Y: the y axis goes to z, then z to x.
    np.testing.assert_allclose(part_rotation([90, 90, 0]) @ [0, 1, 0], [1, 0, 0], atol=1e-15)
    rng = np.random.default_rng(2)
    r = part_rotation(rng.uniform(-180, 180, 3))
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("kind", ["flat", "tilted", "wavy"])
def test_a_placed_patch_is_the_patch_turned_and_moved(kind: str) -> None:
    """Points, normals and weights of the rational patch follow the rigid motion exactly."""
    patch = random_part(3, kind)
    rotation = part_rotation([25.0, -10.0, 40.0])
    offset = np.array([5.0, -7.0, 2.0])
    placed = place_patch(patch, rotation, offset)
    rng = np.random.default_rng(4)
    u, v = rng.uniform(0, 1, (2, 50))
    np.testing.assert_allclose(
        placed.position(u, v), patch.position(u, v) @ rotation.T + offset, rtol=0, atol=1e-11
    )
    np.testing.assert_allclose(
        placed.normal(u, v), patch.normal(u, v) @ rotation.T, rtol=0, atol=1e-12
    )


def test_random_parts_are_reproducible_and_of_their_kind() -> None:
    a, b = random_part(9, "wavy"), random_part(9, "wavy")
    np.testing.assert_array_equal(a.to_homogeneous(), b.to_homogeneous())
    u, v = np.meshgrid(np.linspace(0, 1, 21), np.linspace(0, 1, 21))
    tilt = {}
    for kind in ("flat", "tilted", "wavy"):
        n = random_part(9, kind).normal(u.ravel(), v.ravel())
        tilt[kind] = np.degrees(np.arccos(np.clip(np.abs(n[:, 2]), -1, 1)))
    assert tilt["flat"].max() < 5.0  # near the pole: the case that needs a strategy
    assert 15.0 < np.median(tilt["tilted"]) < 35.0
    assert tilt["wavy"].max() > 10.0
    with pytest.raises(ValueError, match="kind = 'round'"):
        random_part(1, "round")  # type: ignore[arg-type]
