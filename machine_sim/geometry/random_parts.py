"""Seeded random parts for tests and benchmarks: rational bicubic patches that are not the
paper's, flat, tilted or wavy.

The paper's two patches hid an infeasible feed schedule for a whole release; every capability
is also run on these. A part is 40 × 30 mm (u along x, v along y), its control points jittered
in the plane, its heights within ±``height_mm`` and its weights in 0.7–1.4, all drawn from
``np.random.default_rng(seed)``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from machine_sim.geometry.surfaces import BezierPatch

__all__ = ["PartKind", "random_part"]

PartKind = Literal["flat", "tilted", "wavy"]
_SIZE_MM = (40.0, 30.0)
_DEGREE = 3
# Per kind: the height range (±mm) and the slope of the part's mean plane (rad about y).
_SHAPES: dict[str, tuple[float, float]] = {
    "flat": (0.3, 0.0),  # nearly flat: normals within a few degrees of the table's
    "tilted": (2.0, np.radians(25.0)),  # the same on a 25° slope
    "wavy": (6.0, 0.0),  # heights within ±6 mm: normals swing tens of degrees
}


def random_part(seed: int, kind: PartKind = "wavy") -> BezierPatch:
    """A rational bicubic patch of the given kind, reproducible from ``seed``."""
    if kind not in _SHAPES:
        raise ValueError(f"kind = {kind!r}: expected one of {sorted(_SHAPES)}")
    rng = np.random.default_rng(seed)
    height, slope = _SHAPES[kind]
    n = _DEGREE + 1
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))  # rows step in v
    x = (u - 0.5) * _SIZE_MM[0] + rng.uniform(-1.5, 1.5, u.shape)
    y = (v - 0.5) * _SIZE_MM[1] + rng.uniform(-1.5, 1.5, v.shape)
    z = rng.uniform(-height, height, u.shape) + np.tan(slope) * x
    w = rng.uniform(0.7, 1.4, u.shape)
    points = np.stack((x * w, y * w, z * w, w), axis=-1)
    return BezierPatch.from_homogeneous(points, name=f"random {kind} part (seed {seed})")
