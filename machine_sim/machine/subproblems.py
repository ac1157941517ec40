"""Paden–Kahan subproblems 1 and 2 for unit vectors, vectorised (Murray, Li & Sastry 1994, §2.3).

Vectors are ``(..., 3)`` arrays; the rotation axes are fixed unit vectors ``(3,)`` (the joint
axes of a machine at q = 0). Rotations are right-handed: ``rotate(u, θ, x)`` turns ``x`` about
``u`` through ``θ`` (Rodrigues' formula). The derivation, and the count of solutions (0, 1 or 2),
is in ``docs/general_kinematics.md``.

The kernels work on the three components as separate arrays (``x[..., 0]`` etc.): on ``(N, 3)``
arrays that is several times faster than `np.cross` / `np.einsum`, and inverse kinematics of a
million poses is dominated by them.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "rotate",
    "subproblem1",
    "subproblem2",
]

# g² (the squared out-of-plane component of the intermediate vector, eq. (5) of
# docs/general_kinematics.md) above -this is rounding of unit vectors (~1e-16 each, squared
# terms ~1e-15) and is clamped to 0: one (double) solution. A more negative g² means the tool
# axis is outside the reachable cone by more than ~1e-12 rad.
G2_ATOL = 1e-12


Vec = tuple[np.ndarray, np.ndarray, np.ndarray]


def _split(x: np.ndarray) -> Vec:
    """The three components of ``(..., 3)`` as contiguous arrays (the fast kernel's form)."""
    return x[..., 0], x[..., 1], x[..., 2]


def _dot(a: Vec, b: Vec) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _combine(
    const: float, c: np.ndarray, a: float | np.ndarray, s: np.ndarray, b: float | np.ndarray
) -> np.ndarray | float:
    """const + c a + s b, skipping terms with a zero constant coefficient: slide directions and
    home points are mostly axis-aligned, and a multiply by 0.0 of a million-array costs."""
    out: np.ndarray | float = const
    for weight, term in ((a, c), (b, s)):
        if isinstance(weight, float) and weight == 0.0:
            continue
        out = out + term * weight
    return out


def rotate_components(axis: np.ndarray, c: np.ndarray, s: np.ndarray, x: Vec) -> Vec:
    """Rodrigues' R x = u (u·x) + c (x - u (u·x)) + s (u × x), components in and out (arrays,
    or floats for a constant vector); ``c``, ``s`` are cos θ, sin θ, taken once per angle."""
    u0, u1, u2 = (float(v) for v in axis)
    if all(isinstance(xi, float) for xi in x):
        ux = u0 * x[0] + u1 * x[1] + u2 * x[2]
        cross = (u1 * x[2] - u2 * x[1], u2 * x[0] - u0 * x[2], u0 * x[1] - u1 * x[0])
        return tuple(  # type: ignore[return-value]
            _combine(float(u * ux), c, float(xi - u * ux), s, float(ci))
            for u, xi, ci in zip((u0, u1, u2), x, cross, strict=True)
        )
    ux = u0 * x[0] + u1 * x[1] + u2 * x[2]
    cross = (u1 * x[2] - u2 * x[1], u2 * x[0] - u0 * x[2], u0 * x[1] - u1 * x[0])
    return tuple(  # type: ignore[return-value]
        u * ux + c * (xi - u * ux) + s * ci
        for u, xi, ci in zip((u0, u1, u2), x, cross, strict=True)
    )


def rotate(
    axis: np.ndarray, angle: np.ndarray, x: np.ndarray, point: np.ndarray | None = None
) -> np.ndarray:
    """``x`` turned right-handed through ``angle`` about the unit ``axis`` (through ``point``).

    Rodrigues: R x = x cos θ + (u × x) sin θ + u (u·x)(1 - cos θ). ``angle`` has shape (...),
    ``x`` shape (..., 3); ``axis`` and ``point`` are (3,).
    """
    angle = np.asarray(angle, dtype=float)
    x = np.broadcast_to(x, (*angle.shape, 3)) if x.ndim == 1 else x
    if point is not None:
        x = x - point
    out = np.stack(rotate_components(axis, np.cos(angle), np.sin(angle), _split(x)), axis=-1)
    return out if point is None else out + point


def _dot_const(u: tuple[float, float, float], x: Vec) -> np.ndarray:
    """u · x for a constant u, skipping zero components (axes are mostly axis-aligned, and a
    multiply by 0.0 of a million-array costs as much as any other)."""
    out: np.ndarray | float = 0.0
    for ui, xi in zip(u, x, strict=True):
        if ui != 0.0:
            out = out + (xi if ui == 1.0 else ui * xi)
    return np.asarray(out) if isinstance(out, float) else out


def _triple_const(u: tuple[float, float, float], p: Vec, q: Vec) -> np.ndarray:
    """u · (p × q) for a constant u: only the components of p × q that u weighs."""
    out: np.ndarray | float = 0.0
    for i, ui in enumerate(u):
        if ui != 0.0:
            j, k = (i + 1) % 3, (i + 2) % 3
            component = p[j] * q[k] - p[k] * q[j]
            out = out + (component if ui == 1.0 else ui * component)
    return np.asarray(out) if isinstance(out, float) else out


def angle_components(axis: np.ndarray, p: Vec, q: Vec) -> np.ndarray:
    """Subproblem 1 on components: atan2(u · (p' × q'), p' · q') with p', q' the projections
    on the plane normal to u (formed explicitly: near the pole p' and q' are short, and
    p·q - (u·p)(u·q) would cancel)."""
    u = (float(axis[0]), float(axis[1]), float(axis[2]))
    up, uq = _dot_const(u, p), _dot_const(u, q)
    pp: Vec = tuple(pi if ui == 0.0 else pi - ui * up for pi, ui in zip(p, u, strict=True))  # type: ignore[assignment]
    qq: Vec = tuple(qi if ui == 0.0 else qi - ui * uq for qi, ui in zip(q, u, strict=True))  # type: ignore[assignment]
    return np.arctan2(_triple_const(u, pp, qq), _dot(pp, qq))


def subproblem1(axis: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The angle θ about the unit ``axis`` that turns ``p`` closest to ``q`` (subproblem 1).

    θ = atan2(u · (p' × q'), p' · q'), p' and q' the projections of p, q on the plane normal to
    u (MLS eq. 2.41). It maximises (R(θ) p) · q, so it is also the least-squares answer when
    q is not reachable exactly (the pole rule's "best tilt"). Shapes (..., 3) -> (...).
    """
    shape = np.broadcast_shapes(np.shape(p), np.shape(q))
    return angle_components(
        axis, _split(np.broadcast_to(p, shape)), _split(np.broadcast_to(q, shape))
    )


def subproblem2(
    axis1: np.ndarray,
    axis2: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    signs: tuple[float, ...] = (1.0, -1.0),
) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Angles with R1(θ1) R2(θ2) p = q for a fixed unit vector p (3,), unit vectors q (..., 3)
    and unit, non-parallel axes.

    Subproblem 2 of Paden (1985) as in MLS §2.3: the intermediate c = R2(θ2) p = R1(-θ1) q is
    ``a u1 + b u2 ± g (u1 × u2)``, with a, b from u1·c = u1·q and u2·c = u2·p and g from
    |c| = 1 (``docs/general_kinematics.md`` eqs. (3)–(5)). The two signs of g are the two
    solutions; g² = 0 is one double solution; g² < 0 none.

    Returns
    -------
    theta1, theta2 : list of ndarray, shape (...)
        The solutions with each sign of g in ``signs`` (default +g, -g), in (-pi, pi]. Where
        g² < 0 (no solution) they are those of g = 0: the reachable q nearest the one asked.
    g2 : ndarray, shape (...)
        g²; below -`G2_ATOL` there is no solution.
    """
    rho = float(axis1 @ axis2)
    n = np.cross(axis1, axis2)
    qc = _split(q)
    u1q = float(axis1[0]) * qc[0] + float(axis1[1]) * qc[1] + float(axis1[2]) * qc[2]
    u2p = float(axis2 @ p)
    det = 1.0 - rho * rho
    a = (u1q - rho * u2p) / det
    b = (u2p - rho * u1q) / det
    # g² = (1 - |a u1 + b u2|²) / det, written as (s² det - (u2·p - ρ u1·q)²) / det² with
    # s² = |u1 × q|² (docs/general_kinematics.md eq. (5')): near the pole s is small and
    # 1 - (u1·q)² would lose all but a few digits of it.
    w = [float(v) for v in axis1]
    s2 = (
        (w[1] * qc[2] - w[2] * qc[1]) ** 2
        + (w[2] * qc[0] - w[0] * qc[2]) ** 2
        + (w[0] * qc[1] - w[1] * qc[0]) ** 2
    )
    g2 = (s2 * det - (u2p - rho * u1q) ** 2) / (det * det)
    g = np.sqrt(np.maximum(g2, 0.0))
    pc = (np.full_like(a, p[0]), np.full_like(a, p[1]), np.full_like(a, p[2]))
    in_plane = tuple(a * float(axis1[i]) + b * float(axis2[i]) for i in range(3))
    theta1, theta2 = [], []
    for sign in signs:
        c: Vec = tuple(in_plane[i] + (sign * float(n[i])) * g for i in range(3))  # type: ignore[assignment]
        theta1.append(angle_components(axis1, c, qc))
        theta2.append(angle_components(axis2, pc, c))
    return theta1, theta2, g2
