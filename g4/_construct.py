"""Points, translations, rotations and poses as G4 elements (paper §2, §4.1–4.6).

Every constructor broadcasts over leading axes and checks its input: NaN, infinity or a zero
direction raise `G4Error` with the index of the first offending entry.
"""

from __future__ import annotations

import numpy as np

from g4 import _dq
from g4._blades import N_BLADES
from g4._element import Element
from g4._errors import G4Error
from g4._notation import parse_coeffs
from g4._series import K, power_index

__all__ = [
    "from_frame",
    "from_matrix",
    "identity",
    "parse",
    "point",
    "rotation",
    "translation",
]

_P0 = power_index(0)
_P1 = power_index(1)
# A direction shorter than this (in the caller's length unit) is treated as zero: it cannot be
# normalised without amplifying round-off by more than 1e12.
_ZERO_LENGTH = 1e-12


def _finite(name: str, x: np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise G4Error(
            f"{name} contains {a[idx]} (NaN or infinity) at index {idx}: expected finite numbers"
        )
    return a


def _vec3(name: str, x: np.ndarray) -> np.ndarray:
    a = _finite(name, x)
    if a.shape[-1:] != (3,):
        raise G4Error(f"{name} must have shape (..., 3); got {a.shape}")
    return a


def _unit(name: str, x: np.ndarray) -> np.ndarray:
    a = _vec3(name, x)
    n = np.linalg.norm(a, axis=-1)
    small = n <= _ZERO_LENGTH
    if small.any():
        idx = tuple(int(i) for i in np.argwhere(small)[0]) if small.ndim else ()
        raise G4Error(
            f"{name} is a zero direction (length {float(n[idx]):.3g}"
            f"{f' at index {idx}' if idx else ''}): expected a non-zero vector"
        )
    return a / n[..., None]


def identity(shape: tuple[int, ...] = ()) -> Element:
    """The identity transform 1, with batch ``shape``."""
    return Element.scalar(np.ones(shape))._reduced("identity")


def point(xyz: np.ndarray, w: float | np.ndarray = 1.0) -> Element:
    """The vector p = W e0 + W x e1 + W y e2 + W z e3 of the point ``xyz`` (§2, eq. A8)."""
    a = _vec3("point", xyz)
    ww = _finite("point weight", np.asarray(w))
    shape = np.broadcast_shapes(a.shape[:-1], ww.shape)
    c = np.zeros((*shape, N_BLADES, K))
    c[..., 1, _P0] = ww
    c[..., 2:5, _P0] = ww[..., None] * a
    return Element(c)


def translation(d: float | np.ndarray, direction: np.ndarray) -> Element:
    """T = 1 + ½ ε d e0 u (eq. 11): translation through ``d`` along the unit ``direction``.

    ``direction`` is normalised; a zero direction raises `G4Error`.
    """
    u = _unit("translation direction", direction)
    dd = _finite("translation distance", np.asarray(d))
    shape = np.broadcast_shapes(u.shape[:-1], dd.shape)
    c = np.zeros((*shape, N_BLADES, K))
    c[..., 0, _P0] = 1.0
    c[..., 5:8, _P1] = 0.5 * dd[..., None] * u  # e0 e_m = e0m
    return Element(c)._reduced("translation")


def rotation(
    angle: float | np.ndarray, axis_point: np.ndarray, axis_direction: np.ndarray
) -> Element:
    """Rotation through ``angle`` (rad, right-handed about ``axis_direction``) about the line
    through ``axis_point``: R = cos ½θ + sin ½θ [b + ε e0 (b ∧ p)], b = u e123 (eq. 14).

    Built with the algebra's own products, so eq. (14) is evaluated as printed.
    """
    u = _unit("rotation axis direction", axis_direction)
    p = point(axis_point)
    th = _finite("rotation angle", np.asarray(angle))
    u_vec = np.zeros((*u.shape[:-1], N_BLADES, K))
    u_vec[..., 2:5, _P0] = u
    e123 = Element.blade(14)
    b = Element(u_vec) * e123
    eps_e0 = Element.blade(1, power=1)
    axis_term = b + eps_e0 * (b ^ p)
    shape = np.broadcast_shapes(th.shape, axis_term.shape)
    half = 0.5 * np.broadcast_to(th, shape)
    return (Element.scalar(np.cos(half)) + axis_term.scale(np.sin(half)))._reduced("rotation")


def _quat_from_matrix(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of proper rotations ``(..., 3, 3)`` (x' = r x), with
    Shepperd's choice of the largest pivot so that it is accurate at every angle."""
    tr = np.trace(r, axis1=-2, axis2=-1)
    diag = np.stack((tr, r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]), axis=-1)
    k = np.argmax(diag, axis=-1)
    q = np.empty((*r.shape[:-2], 4))
    m = [[r[..., i, j] for j in range(3)] for i in range(3)]
    cand = [
        np.stack((1 + tr, m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]), -1),
        np.stack(
            (m[2][1] - m[1][2], 1 + 2 * m[0][0] - tr, m[0][1] + m[1][0], m[0][2] + m[2][0]), -1
        ),
        np.stack(
            (m[0][2] - m[2][0], m[0][1] + m[1][0], 1 + 2 * m[1][1] - tr, m[1][2] + m[2][1]), -1
        ),
        np.stack(
            (m[1][0] - m[0][1], m[0][2] + m[2][0], m[1][2] + m[2][1], 1 + 2 * m[2][2] - tr), -1
        ),
    ]
    for i in range(4):
        q = np.where((k == i)[..., None], cand[i], q)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def _rigid_from_rt(rot: np.ndarray, t: np.ndarray) -> Element:
    """S = R T: rotation about the origin first, then the translation ``t`` (x ↦ rot x + t).

    Rotation about unit u through θ is cos ½θ + sin ½θ (u1 e23 − u2 e13 + u3 e12) (eq. 15 with
    b = u e123), and the standard quaternion of ``rot`` is (cos ½θ, sin ½θ u). The product R T
    has no e0-blade × e0-blade terms, so it is exact in the leading-order kernel.
    """
    qw = _quat_from_matrix(rot)
    q_r = qw * np.array([1.0, 1.0, -1.0, 1.0])  # (1, e23, e13, e12) coefficients
    # T = 1 + ½ ε e0 t (eq. 11) is 1 + I p_T with p_T = (0, −½t1, ½t2, −½t3) in g4._dq.
    p_t = np.zeros((*t.shape[:-1], 4))
    p_t[..., 1:] = 0.5 * t * np.array([-1.0, 1.0, -1.0])
    q, p = _dq.dq_mul(q_r, np.zeros_like(q_r), np.ones_like(q_r) * [1.0, 0, 0, 0], p_t)
    return Element.from_leading(q, p)


def from_matrix(matrix: np.ndarray, atol: float = 1e-9) -> Element:
    """The pose of a rigid 4×4 homogeneous matrix ``(..., 4, 4)`` (x' = M x).

    Rejects matrices that are not rigid, reporting what it measured: the bottom row, the
    orthonormality error ‖RᵀR − I‖ or the determinant (−1 is a reflection).
    """
    m = _finite("matrix", matrix)
    if m.shape[-2:] != (4, 4):
        raise G4Error(f"from_matrix expects shape (..., 4, 4); got {m.shape}")
    bottom = np.abs(m[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=-1)
    if np.any(bottom > atol):
        raise G4Error(
            f"not a rigid transform: bottom row differs from [0 0 0 1] by {bottom.max():.3g} "
            f"(tolerance {atol:g})"
        )
    r = m[..., :3, :3]
    ortho = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-2, -1))
    if np.any(ortho > atol):
        raise G4Error(
            f"not a rigid transform: rotation part is not orthonormal, max |RᵀR − I| = "
            f"{ortho.max():.3g} (tolerance {atol:g})"
        )
    det = np.linalg.det(r)
    if np.any(det < 0):
        raise G4Error(f"not a rigid transform: determinant is {det.min():.3g}, a reflection")
    return _rigid_from_rt(r, m[..., :3, 3])


def from_frame(origin: np.ndarray, x_axis: np.ndarray, z_axis: np.ndarray) -> Element:
    """The pose whose local frame has ``origin``, local z along ``z_axis`` and local x along
    ``x_axis`` made orthogonal to z (Gram–Schmidt); y = z × x. Built as the rotation about the
    origin followed by the translation to ``origin``.
    """
    o = _vec3("frame origin", origin)
    z = _unit("frame z axis", z_axis)
    x_raw = _vec3("frame x axis", x_axis)
    x_perp = x_raw - np.sum(x_raw * z, axis=-1, keepdims=True) * z
    x = _unit("frame x axis (made orthogonal to z; parallel to z?)", x_perp)
    y = np.cross(z, x)
    shape = np.broadcast_shapes(o.shape, x.shape)
    rot = np.stack(np.broadcast_arrays(x, y, z), axis=-1)  # columns: local axes in the world
    return _rigid_from_rt(np.broadcast_to(rot, (*shape[:-1], 3, 3)), np.broadcast_to(o, shape))


def parse(text: str) -> Element:
    """Read an element written in the paper's notation (see `g4._notation`).

    >>> str(parse("0.2588 + 3.8637εe01 + 0.9659e12"))
    '0.2588 + 3.8637εe01 + 0.9659e12'
    """
    return Element(parse_coeffs(text))
