"""Circular (and helical) arcs of G2 / G3: centre, sweep, points and length, over many arcs.

An arc runs from ``p0`` to ``p1`` right-handed about the unit ``normal`` through ``center``
(the centre at ``p0``'s height along the normal). G3 turns right-handed about the plane's
normal, G2 left-handed, so G2's ``normal`` is the negated plane normal. The plane normals
follow RS274NGC (LinuxCNC's G-code reference, "G17 - G19.1"): G17 is the XY plane (+Z), G18
the ZX plane (+Y, so that Z turns into X), G19 the YZ plane (+X).

At parameter t ∈ [0, 1] the point turns by ``t * angle`` about the normal; its distance from
the axis goes linearly from the start radius to the end radius (a programmed end point is
printed to a few decimals, so the two differ by rounding), and its height along the normal
linearly from the start's to the end's (a helix). A full circle (end = start) sweeps 2 pi.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "PLANES",
    "arc_center_from_radius",
    "arc_derivatives",
    "arc_length_mm",
    "arc_points",
    "arc_sweep",
    "nearest_on_arc",
]

# plane code (G times 10) -> (first axis, second axis, normal) as indices into X, Y, Z; the
# first axis turns into the second right-handed about the normal.
PLANES = {170: (0, 1, 2), 180: (2, 0, 1), 190: (1, 2, 0)}


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _in_plane(v: np.ndarray, normal: np.ndarray) -> np.ndarray:
    return v - np.sum(v * normal, axis=-1, keepdims=True) * normal


def arc_center_from_radius(
    p0: np.ndarray, p1: np.ndarray, radius: np.ndarray, normal: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(N, 3)`` of R-format arcs and the shortfall ``(N,)`` of |R| against half the
    chord (> 0 where R is too small for the end points).

    ``normal`` is the arc's own (right-handed) normal. R > 0 takes the arc of at most 180°,
    R < 0 the longer one (RS274NGC). Turning right-handed about n, the shorter arc has its
    centre to the left of the chord, along n × chord."""
    chord = _in_plane(p1 - p0, normal)
    half = 0.5 * np.linalg.norm(chord, axis=-1)
    r = np.abs(radius)
    shortfall = half - r
    h = np.sqrt(np.maximum(r * r - half * half, 0.0))
    left = np.cross(normal, chord) / np.maximum(2.0 * half, 1e-300)[:, None]
    mid = p0 + 0.5 * chord
    return mid + (np.sign(radius) * h)[:, None] * left, shortfall


def arc_sweep(
    p0: np.ndarray, p1: np.ndarray, center: np.ndarray, normal: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Swept angle in (0, 2 pi] (rad), start and end radius (mm) of arcs; shapes (N,)."""
    u0 = _in_plane(p0 - center, normal)
    u1 = _in_plane(p1 - center, normal)
    sin_part = np.sum(np.cross(u0, u1) * normal, axis=-1)
    angle = np.arctan2(sin_part, np.sum(u0 * u1, axis=-1))
    angle = np.where(angle <= 0.0, angle + 2.0 * np.pi, angle)
    return angle, np.linalg.norm(u0, axis=-1), np.linalg.norm(u1, axis=-1)


def arc_points(
    p0: np.ndarray,
    p1: np.ndarray,
    center: np.ndarray,
    normal: np.ndarray,
    angle: np.ndarray,
    t: np.ndarray,
) -> np.ndarray:
    """Points ``(N, 3)`` at parameters ``t`` (N,) of N arcs (one row each; module docstring).

    t = 0 gives ``p0`` and t = 1 gives ``p1`` to rounding."""
    t = np.asarray(t, dtype=float)[:, None]
    x_hat, y_hat, r0, r1 = _frame(p0, p1, center, normal)
    phi = angle[:, None] * t
    radius = (1.0 - t) * r0 + t * r1
    height = t * np.sum((p1 - p0) * normal, axis=-1, keepdims=True)
    return center + radius * (np.cos(phi) * x_hat + np.sin(phi) * y_hat) + height * normal


def _frame(
    p0: np.ndarray, p1: np.ndarray, center: np.ndarray, normal: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The arcs' plane axes x̂ (towards ``p0``), ŷ = n × x̂ ``(N, 3)`` and their start and end
    radii ``(N, 1)``."""
    u0 = _in_plane(p0 - center, normal)
    u1 = _in_plane(p1 - center, normal)
    r0 = np.linalg.norm(u0, axis=-1, keepdims=True)
    r1 = np.linalg.norm(u1, axis=-1, keepdims=True)
    x_hat = u0 / np.where(r0 > 0.0, r0, 1.0)
    return x_hat, np.cross(normal, x_hat), r0, r1


def arc_derivatives(
    p0: np.ndarray,
    p1: np.ndarray,
    center: np.ndarray,
    normal: np.ndarray,
    angle: np.ndarray,
    t: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives ``(N, 3)`` in t of `arc_points` at ``t`` (N,): with
    e = cos φ x̂ + sin φ ŷ, e⊥ = −sin φ x̂ + cos φ ŷ, φ = θ t, ρ = (1 − t) r0 + t r1,

        P′ = (r1 − r0) e + ρ θ e⊥ + Δh n,   P″ = 2 (r1 − r0) θ e⊥ − ρ θ² e."""
    t = np.asarray(t, dtype=float)[:, None]
    x_hat, y_hat, r0, r1 = _frame(p0, p1, center, normal)
    theta = angle[:, None]
    phi = theta * t
    e = np.cos(phi) * x_hat + np.sin(phi) * y_hat
    e_perp = -np.sin(phi) * x_hat + np.cos(phi) * y_hat
    radius = (1.0 - t) * r0 + t * r1
    rise = np.sum((p1 - p0) * normal, axis=-1, keepdims=True)
    first = (r1 - r0) * e + radius * theta * e_perp + rise * normal
    second = 2.0 * (r1 - r0) * theta * e_perp - radius * theta**2 * e
    return first, second


def arc_length_mm(
    p0: np.ndarray, p1: np.ndarray, center: np.ndarray, normal: np.ndarray, angle: np.ndarray
) -> np.ndarray:
    """Length ``(N,)`` of arcs: the helix of the mean radius, sqrt((r θ)² + Δh²)."""
    _, r0, r1 = arc_sweep(p0, p1, center, normal)
    rise = np.sum((p1 - p0) * normal, axis=-1)
    return np.hypot(0.5 * (r0 + r1) * angle, rise)


def nearest_on_arc(
    point: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
    center: np.ndarray,
    normal: np.ndarray,
    angle: np.ndarray,
) -> np.ndarray:
    """Distance ``(N,)`` from each point to its arc (one row each).

    The point's angle about the axis, clamped to the arc's sweep (to the nearer end outside
    it), picks the arc point; exact for planar arcs of constant radius, and within the
    rounding of the end point otherwise."""
    u0 = _in_plane(p0 - center, normal)
    x_hat = _unit_rows(np.where(np.linalg.norm(u0, axis=-1, keepdims=True) > 0, u0, 1.0))
    y_hat = np.cross(normal, x_hat)
    rel = point - center
    phi = np.arctan2(np.sum(rel * y_hat, axis=-1), np.sum(rel * x_hat, axis=-1))
    phi = np.mod(phi, 2.0 * np.pi)
    past = phi > angle
    # Outside the sweep: the nearer end, by angle to the start (2 pi - phi) or the end.
    phi = np.where(past & (2.0 * np.pi - phi < phi - angle), 0.0, np.minimum(phi, angle))
    t = np.where(angle > 0.0, phi / np.where(angle > 0.0, angle, 1.0), 0.0)
    return np.linalg.norm(point - arc_points(p0, p1, center, normal, angle, t), axis=-1)
