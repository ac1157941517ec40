"""Elements of G4: immutable, batched multivectors with ε-series coefficients (paper §2–3).

An `Element` holds an array ``coeffs`` of shape ``(..., 16, K)``: the leading axes are a batch
(a whole tool path is one element), axis −2 runs over the blades in the order of eq. (1) and
axis −1 over the powers ε^KMIN … ε^KMAX (see `g4._series` for the choice). Operators:

=========================  ================  ==========  ====================
operation                  math              operator    method
=========================  ================  ==========  ====================
geometric product          ab                ``a * b``   ``a.product(b)``
reverse                    ā                 ``~a``      ``a.reverse()``
inner product (eq. 6)      ½(ab + ba)        ``a | b``   ``a.inner(b)``
outer product (eq. 7)      ½(ab − ba)        ``a ^ b``   ``a.outer(b)``
power (§3)                 a^t = exp(t log a) ``a ** t`` ``a.power(t)``
transform (eq. 8)          p ↦ S̄pS           —           ``S.apply(xyz)``
=========================  ================  ==========  ====================

Composition order: with p ↦ S̄pS, ``(Q * R).apply(p)`` applies Q first, then R, because
(QR)‾ p (QR) = R̄ (Q̄ p Q) R.

exp, log and powers act on the motion an even element represents as ε → 0: its rotation part at
ε⁰ and its e0-blade part at ε¹ (`g4._dq`). Higher powers of ε vanish in that limit and do not
change the transform; those functions drop them, and return elements in that leading form.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from g4 import _dq
from g4 import _dq_kernel as _kernel
from g4._blades import GRADES, HAS_E0, N_BLADES
from g4._errors import G4Error
from g4._notation import format_coeffs
from g4._series import KMAX, KMIN, K, power_index, product

__all__ = ["Element", "Screw"]

_P0 = power_index(0)
_P1 = power_index(1)
_PM1 = power_index(-1)
# Blades of the leading-order even kernel (see g4._dq): q = (1, e23, e13, e12) at ε⁰,
# p = (ω, −e01, e02, −e03) at ε¹.
_Q_BLADES = np.array([0, 10, 9, 8])
_P_BLADES = np.array([15, 5, 6, 7])
_P_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])
_ODD = GRADES % 2 == 1
_REVERSE_SIGN = np.where((GRADES * (GRADES - 1) // 2) % 2 == 1, -1.0, 1.0)
# Relative size below which a coefficient counts as zero in structural tests (is_even, the
# leading-order checks): round-off of a few products of O(1) values is ~1e-15.
_STRUCT_RTOL = 1e-9
# Slots that must vanish in a finite even element: odd blades, every ε⁻¹ term, and e0-blades
# at ε⁰ (flattened (blade, power) order).
_NOT_LEADING_2D = np.zeros((N_BLADES, K))
_NOT_LEADING_2D[_ODD, :] = 1.0
_NOT_LEADING_2D[:, _PM1] = 1.0
_NOT_LEADING_2D[HAS_E0, _P0] = 1.0
_Q_FLAT = _Q_BLADES * K + _P0
_P_FLAT = _P_BLADES * K + _P1
_NOT_LEADING_SLOT = _NOT_LEADING_2D.reshape(-1) > 0.0
_NO_SLOT = np.zeros_like(_NOT_LEADING_SLOT)


class Screw(NamedTuple):
    """Chasles decomposition of a rigid motion (§4.6): rotation ``angle`` (rad) about the axis
    through ``point`` with unit ``direction``, and ``translation`` (length) along it.
    ``pitch`` is translation per radian (inf for a pure translation)."""

    point: np.ndarray
    direction: np.ndarray
    angle: np.ndarray
    translation: np.ndarray
    pitch: np.ndarray


@dataclass(frozen=True, eq=False, repr=False)
class Element:
    """A batch of G4 elements; ``coeffs`` has shape ``(..., 16, K)`` and is read-only."""

    coeffs: np.ndarray
    # True when this element is known, by construction, to be in leading even form (rotation
    # blades at ε⁰ and e0-blades at ε¹ only, rotation part non-zero): the kernel then skips
    # the structural check. Never set from user data.
    _leading_form: bool = field(default=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_leading_form", False)
        c = np.asarray(self.coeffs, dtype=float)
        if c.ndim < 2 or c.shape[-2:] != (N_BLADES, K):
            raise G4Error(
                f"Element coefficients must have shape (..., {N_BLADES}, {K}) "
                f"(blades × powers ε^{KMIN}..ε^{KMAX}); got {c.shape}"
            )
        if c is self.coeffs and c.flags.writeable:
            c = c.copy()
        # One compiled call over the coefficients: finite, and (kept for the element's first
        # operation) whether it is a rigid transform in the kernel's terms (`_leading`).
        flat = np.ascontiguousarray(c).reshape(-1, N_BLADES * K)
        q, p = np.empty((flat.shape[0], 4)), np.empty((flat.shape[0], 4))
        not_leading, nonfinite = _kernel.scan_rows(
            flat, _Q_FLAT, _P_FLAT, _P_SIGNS, _NOT_LEADING_SLOT, _STRUCT_RTOL**2, q, p
        )
        if nonfinite >= 0:
            raise G4Error("Element coefficients contain NaN or infinity")
        c.flags.writeable = False
        object.__setattr__(self, "coeffs", c)
        if not_leading < 0:
            _keep_leading(self, (q.reshape(*c.shape[:-2], 4), p.reshape(*c.shape[:-2], 4)))

    @classmethod
    def _wrap(cls, coeffs: np.ndarray, leading_form: bool = False) -> Element:
        """Wrap an array this module owns, without copying or checking (the hot path)."""
        obj = object.__new__(cls)
        coeffs.flags.writeable = False
        object.__setattr__(obj, "coeffs", coeffs)
        object.__setattr__(obj, "_leading_form", leading_form)
        return obj

    # ---- construction from parts -------------------------------------------------------
    @classmethod
    def scalar(cls, value: float | np.ndarray = 1.0) -> Element:
        """The scalar ``value`` (broadcast over its shape)."""
        v = np.asarray(value, dtype=float)
        c = np.zeros((*v.shape, N_BLADES, K))
        c[..., 0, _P0] = v
        return cls(c)

    @classmethod
    def blade(cls, index: int, coefficient: float = 1.0, power: int = 0) -> Element:
        """``coefficient · ε^power · e_index`` (index in eq. (1) order)."""
        c = np.zeros((N_BLADES, K))
        c[index, power_index(power)] = coefficient
        return cls(c)

    @classmethod
    def from_leading(cls, q: np.ndarray, p: np.ndarray) -> Element:
        """The even element q + I p of `g4._dq` (``q``, ``p`` of shape ``(..., 4)``).

        The caller guarantees q ≠ 0 everywhere (every kernel result has |q| > 0)."""
        shape = np.broadcast_shapes(q.shape, p.shape)[:-1]
        qq, pp = (np.broadcast_to(x, (*shape, 4)).astype(float) for x in (q, p))
        qp = (qq, pp)
        c = np.empty((*shape, N_BLADES, K))
        flat = c.reshape(-1, N_BLADES * K)
        _kernel.write_leading(
            qq.reshape(-1, 4), pp.reshape(-1, 4), _Q_FLAT, _P_FLAT, _P_SIGNS, flat
        )
        obj = cls._wrap(c, leading_form=True)
        # The kernel's own (q, p), read-only copies of what was stored: the next operation on
        # this element reads them instead of gathering them back out of the coefficients.
        _keep_leading(obj, qp)
        return obj

    # ---- array behaviour ---------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape (leading axes)."""
        return self.coeffs.shape[:-2]

    @property
    def ndim(self) -> int:
        return len(self.shape)

    def __len__(self) -> int:
        if not self.shape:
            raise TypeError("len() of a single Element")
        return self.shape[0]

    def __getitem__(self, index: object) -> Element:
        if not self.shape:
            raise IndexError("a single Element cannot be indexed")
        sub = self.coeffs[index].copy()  # type: ignore[call-overload]
        out = Element._wrap(sub, leading_form=self._leading_form)
        kept = self.__dict__.get("_qp")
        batch = index if isinstance(index, tuple) else (index,)
        # The kept (q, p) have one trailing axis, the coefficients two: an index that reaches
        # past the batch (an Ellipsis) would pick other things from each.
        if (
            kept is not None
            and sub.shape[-2:] == (N_BLADES, K)
            and not any(x is Ellipsis for x in batch)
        ):
            _keep_leading(out, (kept[0][index].copy(), kept[1][index].copy()))  # type: ignore[index]
        return out

    def reshape(self, *shape: int) -> Element:
        c = self.coeffs.reshape(*shape, N_BLADES, K).copy()
        out = Element._wrap(c, leading_form=self._leading_form)
        kept = self.__dict__.get("_qp")
        if kept is not None:
            _keep_leading(
                out, (kept[0].reshape(*shape, 4).copy(), kept[1].reshape(*shape, 4).copy())
            )
        return out

    def coefficient(self, blade: int, power: int = 0) -> np.ndarray:
        """The coefficient of ε^power e_blade, shape ``self.shape``."""
        return self.coeffs[..., blade, power_index(power)]

    # ---- linear structure --------------------------------------------------------------
    def __add__(self, other: object) -> Element:
        o = _as_element(other)
        return Element._wrap(self.coeffs + o.coeffs)

    __radd__ = __add__

    def __sub__(self, other: object) -> Element:
        o = _as_element(other)
        return Element._wrap(self.coeffs - o.coeffs)

    def __rsub__(self, other: object) -> Element:
        return _as_element(other) - self

    def __neg__(self) -> Element:
        out = Element._wrap(-self.coeffs, leading_form=self._leading_form)
        kept = self.__dict__.get("_qp")
        if kept is not None:  # −S is the same kind of element as S
            _keep_leading(out, (-kept[0], -kept[1]))
        return out

    def scale(self, factor: float | np.ndarray | np.floating | np.integer) -> Element:
        """Multiply by real scalars; ``factor`` broadcasts over the batch shape."""
        f = np.asarray(factor, dtype=float)
        if not np.all(np.isfinite(f)):
            raise G4Error("scale factor contains NaN or infinity")
        return Element._wrap(self.coeffs * f[..., None, None])

    def __truediv__(self, factor: float | np.ndarray) -> Element:
        f = np.asarray(factor, dtype=float)
        if np.any(f == 0):
            raise G4Error("division of an Element by zero")
        return self.scale(1.0 / f)

    # ---- products ----------------------------------------------------------------------
    def product(self, other: Element) -> Element:
        """Geometric product (eqs. 2–4), broadcasting over batch shapes."""
        out = Element._wrap(product(self.coeffs, other.coeffs))
        a, b = self.__dict__.get("_qp"), other.__dict__.get("_qp")
        if a is not None and b is not None:
            # Both are finite even elements (checked when kept, or built so): the leading
            # part of their product is the product of their leading parts (the limit ε → 0 of
            # a product of finite elements), so it is kept without a new check, unless its
            # rotation part vanishes somewhere (a log's, say), which the check must name.
            q, p = _dq.dq_mul(a[0], a[1], b[0], b[1])
            if np.all(np.einsum("...i,...i->...", q, q) > 0.0):
                _keep_leading(out, (q, p))
        return out

    def __mul__(self, other: object) -> Element:
        if isinstance(other, Element):
            return self.product(other)
        if isinstance(other, int | float | np.ndarray | np.floating | np.integer):
            return self.scale(other)
        return NotImplemented

    def __rmul__(self, other: object) -> Element:
        if isinstance(other, int | float | np.ndarray | np.floating | np.integer):
            return self.scale(other)
        return NotImplemented

    def inner(self, other: Element) -> Element:
        """a·b = ½(ab + ba), eq. (6), for any pair of elements."""
        return (self * other + other * self).scale(0.5)

    def outer(self, other: Element) -> Element:
        """a∧b = ½(ab − ba), eq. (7), for any pair of elements."""
        return (self * other - other * self).scale(0.5)

    def __or__(self, other: Element) -> Element:
        return self.inner(other)

    def __xor__(self, other: Element) -> Element:
        return self.outer(other)

    def reverse(self) -> Element:
        """Reverse (the bar of §2): grade g picks up the sign (−1)^(g(g−1)/2)."""
        out = Element._wrap(self.coeffs * _REVERSE_SIGN[:, None])
        kept = self.__dict__.get("_qp")
        if kept is not None:  # the reverse of q + I p is q̄ + I p̄ (g4._dq)
            _keep_leading(out, _dq.dq_conj(*kept))
        return out

    def __invert__(self) -> Element:
        return self.reverse()

    def scale_lengths(self, factor: float) -> Element:
        """The same element with every length multiplied by ``factor``: each blade containing
        e0 (it carries a length, eq. 11) is scaled. On a rigid transform this scales its
        translation and keeps its rotation, e.g. a pose given in units into millimetres."""
        f = float(factor)
        if not (np.isfinite(f) and f > 0.0):
            raise G4Error(f"scale_lengths: factor must be finite and > 0; got {factor!r}")
        return Element._wrap(self.coeffs * np.where(HAS_E0, f, 1.0)[:, None])

    # ---- grades ------------------------------------------------------------------------
    def grade(self, g: int) -> Element:
        """The grade-``g`` part (0 to 4)."""
        if g not in range(5):
            raise G4Error(f"grade must be 0, 1, 2, 3 or 4; got {g}")
        return Element._wrap(self.coeffs * (GRADES == g)[:, None])

    def even(self) -> Element:
        """The even part, eq. (5)."""
        return Element._wrap(self.coeffs * (~_ODD)[:, None])

    def odd(self) -> Element:
        return Element._wrap(self.coeffs * _ODD[:, None])

    def _scale_of(self) -> np.ndarray:
        return np.maximum(np.abs(self.coeffs).max(axis=(-2, -1)), 1e-300)

    def is_even(self) -> np.ndarray:
        """True where every odd-grade coefficient vanishes (relative to the largest)."""
        odd = np.abs(self.coeffs[..., _ODD, :]).max(axis=(-2, -1))
        return odd <= _STRUCT_RTOL * self._scale_of()

    def is_pseudoscalar(self) -> np.ndarray:
        """True where the element has the form α + εβω of §2 (α, β series in ε)."""
        c = np.abs(self.coeffs)
        other = np.delete(c, [0, 15], axis=-2).max(axis=(-2, -1))
        omega_low = c[..., 15, :_P1].max(axis=-1)
        return np.maximum(other, omega_low) <= _STRUCT_RTOL * self._scale_of()

    # ---- the leading-order even kernel -------------------------------------------------
    def _leading(self, what: str) -> tuple[np.ndarray, np.ndarray]:
        """``(q, p)`` of g4._dq, after checking this is a finite, non-degenerate even element.

        One pass over the coefficients: the squared size of every slot outside the leading
        even form (odd blades, ε⁻¹ terms, e0-blades at ε⁰, which diverge as ε → 0) must be
        negligible against the leading part. Higher powers (ε¹ on rotation blades) are allowed:
        they vanish as ε → 0.
        """
        cached = self.__dict__.get("_qp")
        if cached is not None:  # built by `from_leading`, or checked before: its (q, p)
            return cached
        flat = self.coeffs.reshape(-1, N_BLADES * K)
        qp = (np.empty((flat.shape[0], 4)), np.empty((flat.shape[0], 4)))
        bad = _NOT_LEADING_SLOT if not self._leading_form else _NO_SLOT
        first = _kernel.leading_rows(
            flat, _Q_FLAT, _P_FLAT, _P_SIGNS, bad, _STRUCT_RTOL**2, qp[0], qp[1]
        )
        q, p = qp[0].reshape(*self.shape, 4), qp[1].reshape(*self.shape, 4)
        if first >= 0:
            self._leading_error(what, q, p)
        # The element is immutable: the reduction is kept for its next operation.
        return _keep_leading(self, (q, p))

    def _leading_error(self, what: str, q: np.ndarray, p: np.ndarray) -> None:
        c = self.coeffs
        scale = self._scale_of()
        tol = _STRUCT_RTOL * scale
        if np.any(np.abs(c[..., _ODD, :]).max(axis=(-2, -1)) > tol):
            raise G4Error(f"{what} needs an even element; this one has odd-grade terms")
        diverging = np.maximum(
            np.abs(c[..., :, _PM1]).max(axis=-1), np.abs(c[..., HAS_E0, _P0]).max(axis=-1)
        )
        if np.any(diverging > tol):
            raise G4Error(
                f"{what} needs a finite rigid transform: this element has a term of order "
                "ε⁻¹, or an e0-blade at ε⁰, which diverges as ε → 0"
            )
        bad = np.linalg.norm(q, axis=-1) <= 1e-12 * np.maximum(scale, 1.0)
        first = np.argwhere(bad)[0] if bad.ndim else ()
        where = f" at index {tuple(int(i) for i in first)}" if bad.ndim else ""
        zero = np.abs(c).max(axis=(-2, -1)) == 0
        if np.any(zero & bad):
            found = "the zero element"
        elif np.any(bad & (np.abs(p[..., 1:]).max(axis=-1) <= tol)):
            found = "a multiple of the pseudo-scalar ω (no rotation part)"
        else:
            found = "an element with no rotation part (1, e12, e13, e23 all zero)"
        raise G4Error(f"{what} is undefined for {found}{where}: it is not a rigid transform")

    def _reduced(self, what: str) -> Element:
        """This element with its leading (q, p) checked and kept (see `_leading`): for
        constructors whose results are rigid transforms, so that their first operation is as
        fast as the next."""
        self._leading(what)
        return self

    def leading(self) -> Element:
        """The leading-order part as ε → 0: rotation blades at ε⁰, e0-blades at ε¹ — the
        motion itself, which exp, log and powers act on. Same transform as ``self``."""
        return Element.from_leading(*self._leading("leading"))

    def log(self) -> Element:
        """Logarithm of an even element (closed form, `g4._dq`), so that exp(log S) = S.

        Raises `G4Error` for the zero element, a pure multiple of ω, an odd element, and a
        full turn (scalar part −|S|), whose screw axis is undetermined.
        """
        q, p = self._leading("log")
        ln_a, beta, rot, tra = _dq.dq_log(q, p)
        return _pack_log(ln_a, beta, rot, tra)

    def exp(self) -> Element:
        """Exponential of an even element (closed form, `g4._dq`)."""
        ln_a, beta, rot, tra = _unpack_log(self, "exp")
        q, p = _dq.dq_exp(ln_a, beta, rot, tra)
        return Element.from_leading(q, p)

    def power(self, t: float | np.ndarray) -> Element:
        """U^t = exp(t log U) (§3); ``t`` broadcasts over the batch shape."""
        q, p = self._leading("power")
        tt = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(tt)):
            raise G4Error("power: exponent contains NaN or infinity")
        qt, pt = power_leading(q, p, tt)
        return Element.from_leading(qt, pt)

    def __pow__(self, t: float | np.ndarray) -> Element:
        return self.power(t)

    # ---- transforms --------------------------------------------------------------------
    def sandwich(self, x: Element) -> Element:
        """The transform of eq. (8), S̄ x S, applied to any element ``x``."""
        return self.reverse() * x * self

    def as_matrix(self) -> np.ndarray:
        """The 4×4 homogeneous matrix ``(..., 4, 4)`` of p ↦ S̄pS (eq. 8) as ε → 0.

        In closed form from the leading part (`_matrix_from_leading`): the terms beyond it
        (ε¹ on rotation blades, a pseudo-scalar factor) do not move points, and the closed form
        equals the algebra's images of the origin and the axes (`_as_matrix_algebra`) on every
        form of element (tested). The map is linear in p, so ``apply`` with this matrix is
        eq. (8) on every point.
        """
        return _matrix_from_leading(*self._leading("as_matrix"))

    def _as_matrix_algebra(self) -> np.ndarray:
        """`as_matrix` through the algebra's products, for any finite even element: columns
        from the images S̄ e0 S of the origin and S̄ e_m S of the three directions, read at ε⁰
        and divided by the weight of the image of e0 (eq. 8). The reference of `as_matrix`."""
        basis = np.zeros((4, N_BLADES, K))
        for m in range(4):
            basis[m, 1 + m, _P0] = 1.0  # e0, e1, e2, e3
        s = Element._wrap(self.coeffs[..., None, :, :].copy())
        img = (s.reverse() * Element._wrap(basis) * s).coeffs[..., 1:5, _P0]  # (..., 4, 4)
        # img[..., m, r]: component r (W, X, Y, Z) of the image of basis vector m.
        w = img[..., 0, 0]
        out = np.zeros((*self.shape, 4, 4))
        out[..., :3, :3] = np.swapaxes(img[..., 1:, 1:], -1, -2) / w[..., None, None]
        out[..., :3, 3] = img[..., 0, 1:] / w[..., None]
        out[..., 3, 3] = 1.0
        return out

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Transform cartesian points ``(..., 3)`` by eq. (8); returns ``(..., 3)``.

        The batch shape of the element broadcasts against the points' leading axes.
        """
        pts = np.asarray(points, dtype=float)
        if pts.shape[-1:] != (3,):
            raise G4Error(f"apply expects points of shape (..., 3); got {pts.shape}")
        # One reduction finds NaN or infinity (its sum is not finite); the element-wise check
        # runs only then, so that huge but finite values are not refused.
        if not np.isfinite(pts.sum()) and not np.all(np.isfinite(pts)):
            raise G4Error("apply: points contain NaN or infinity")
        m = self.as_matrix()
        if m.ndim == 2:
            out = np.empty(pts.shape)
            rows = np.ascontiguousarray(pts).reshape(-1, 3)
            _kernel.apply_matrix(m, rows, out.reshape(-1, 3))
            return out
        return np.einsum("...ij,...j->...i", m[..., :3, :3], pts) + m[..., :3, 3]

    def cartesian(self) -> np.ndarray:
        """Read back the cartesian point (X/W, Y/W, Z/W) of a vector p = We0 + Xe1 + Ye2 + Ze3
        at ε → 0; shape ``(..., 3)``."""
        c = self.coeffs[..., 1:5, _P0]
        w = c[..., 0]
        if np.any(np.abs(w) <= 1e-300):
            raise G4Error("cartesian read-back of a point at infinity (e0 coefficient W = 0)")
        return c[..., 1:] / w[..., None]

    def screw(self) -> Screw:
        """Chasles decomposition (§4.6) of the motion U^t, 0 ≤ t ≤ 1, that this element gives.

        The sign of the element matters: −U is the same pose reached by the other way round
        (§5). From log U = A + I B (eq. 18): angle 2|A|, direction n = A/|A|, translation
        −2 n·B along it, and the axis point from the moment of the screw.
        """
        ln_a, beta, rot, tra = _unpack_log(self.log(), "screw")
        del ln_a, beta
        half = np.linalg.norm(rot, axis=-1)
        pure = half <= 1e-15
        with np.errstate(invalid="ignore", divide="ignore"):
            n_h = np.where(pure[..., None], 0.0, rot / half[..., None])
        # Pure translation: the direction is that of the translation itself.
        tnorm = np.linalg.norm(tra, axis=-1)
        with np.errstate(invalid="ignore", divide="ignore"):
            t_dir = np.where(tnorm[..., None] > 0, -tra / tnorm[..., None], 0.0)
        n_h = np.where(pure[..., None], t_dir, n_h)
        along = np.sum(n_h * tra, axis=-1)
        translation = np.where(pure, 2.0 * tnorm, -2.0 * along)
        with np.errstate(invalid="ignore", divide="ignore"):
            moment_h = np.where(
                pure[..., None], 0.0, (tra - along[..., None] * n_h) / half[..., None]
            )
        flip = np.array([1.0, -1.0, 1.0])  # Hamilton (i, j, k) = (e23, e13, e12) ↔ (x, y, z)
        direction = n_h * flip
        c_cross_u = -moment_h * flip
        point = np.cross(direction, c_cross_u) + 0.0  # + 0.0 turns -0.0 into 0.0
        angle = 2.0 * half
        with np.errstate(divide="ignore", invalid="ignore"):
            pitch = np.where(pure, np.inf, translation / np.where(pure, 1.0, angle))
        return Screw(point, direction, angle, translation, pitch)

    # ---- text --------------------------------------------------------------------------
    def to_text(self, precision: int | None = None, atol: float | None = None) -> str:
        """The paper's notation, e.g. ``0.2588 + 3.8637εe01 + 0.9659e12``.

        ``precision=None`` prints each coefficient exactly (round-trips through `g4.parse`).
        """
        if self.shape:
            raise G4Error(f"to_text needs a single element; got batch shape {self.shape}")
        return format_coeffs(self.coeffs, precision=precision, atol=atol)

    def __str__(self) -> str:
        if self.shape:
            return f"Element batch of shape {self.shape}"
        return self.to_text(precision=4)

    def __repr__(self) -> str:
        if self.shape:
            return f"Element(shape={self.shape})"
        return f"Element({self.to_text()})"

    def __format__(self, spec: str) -> str:
        if not spec:
            return str(self)
        if spec.startswith(".") and spec.endswith("f"):
            return self.to_text(precision=int(spec[1:-1]))
        raise G4Error(f"format spec for Element must look like '.4f'; got {spec!r}")

    def __bool__(self) -> bool:
        raise TypeError("the truth value of an Element is ambiguous; use g4.isclose")


def _keep_leading(obj: Element, qp: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Keep ``(q, p)`` on ``obj``, read-only, for its next operation; returns them."""
    for x in qp:
        x.flags.writeable = False
    object.__setattr__(obj, "_qp", qp)
    return qp


def _matrix_from_leading(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The matrix of S = q + I p in closed form, equal to `Element._as_matrix_algebra` (tested).

    q is (s, e23, e13, e12); the standard rotation quaternion is (s, e23, −e13, e12) (see
    `g4._construct`). S = R T, x ↦ R x + t, with T the translation by t: the vector
    part of q̄ p / |q|² is (−t1, t2, −t3) / 2 (eq. 11); its scalar part is the pseudo-scalar
    factor, which does not move points.
    """
    n2 = np.einsum("...i,...i->...", q, q)
    w, x, y, z = (q[..., 0], q[..., 1], -q[..., 2], q[..., 3])
    out = np.zeros((*q.shape[:-1], 4, 4))
    out[..., 0, 0] = w * w + x * x - y * y - z * z
    out[..., 0, 1] = 2 * (x * y - w * z)
    out[..., 0, 2] = 2 * (x * z + w * y)
    out[..., 1, 0] = 2 * (x * y + w * z)
    out[..., 1, 1] = w * w - x * x + y * y - z * z
    out[..., 1, 2] = 2 * (y * z - w * x)
    out[..., 2, 0] = 2 * (x * z - w * y)
    out[..., 2, 1] = 2 * (y * z + w * x)
    out[..., 2, 2] = w * w - x * x - y * y + z * z
    out[..., :3, :3] /= n2[..., None, None]
    pt = _dq.qmul(q * np.array([1.0, -1.0, -1.0, -1.0]), p) / n2[..., None]
    t = 2.0 * pt[..., 1:] * np.array([-1.0, 1.0, -1.0])
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def power_leading(q: np.ndarray, p: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q + I p)^t in the leading-order kernel; ``t`` broadcasts against the batch."""
    return _dq.dq_power(q, p, t)


def _pack_log(ln_a: np.ndarray, beta: np.ndarray, rot: np.ndarray, tra: np.ndarray) -> Element:
    q = np.concatenate((ln_a[..., None], rot), axis=-1)
    p = np.concatenate((beta[..., None], tra), axis=-1)
    return Element.from_leading(q, p)


def _unpack_log(x: Element, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    c = x.coeffs
    tol = _STRUCT_RTOL * x._scale_of()
    if np.any(np.abs(c[..., _ODD, :]).max(axis=(-2, -1)) > tol):
        raise G4Error(f"{what} needs an even element; this one has odd-grade terms")
    diverging = np.maximum(
        np.abs(c[..., :, _PM1]).max(axis=-1), np.abs(c[..., HAS_E0, _P0]).max(axis=-1)
    )
    if np.any(diverging > tol):
        raise G4Error(f"{what} needs a finite even element (no ε⁻¹ terms, e0-blades from ε¹)")
    q = c[..., _Q_BLADES, _P0]
    p = c[..., _P_BLADES, _P1] * _P_SIGNS
    return q[..., 0], p[..., 0], q[..., 1:], p[..., 1:]


def _as_element(x: object) -> Element:
    if isinstance(x, Element):
        return x
    if isinstance(x, int | float | np.floating | np.integer):
        return Element.scalar(float(x))
    raise TypeError(f"cannot combine an Element with {type(x).__name__}")
