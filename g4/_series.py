"""Truncated Laurent series in ε and the product kernel of G4 (paper §2 and Appendix A).

Each of the 16 blade coefficients is a fixed-length array of coefficients of ε^k for
k = KMIN … KMAX. The choice, and why it is enough:

* KMIN = −1. The square of e0 is ε⁻¹ (eq. 4), so the inner product of two points,
  p·q = W W' ε⁻¹ + x·x', and the incidence test (p ∧ q)·r = 0 of §2 need the power −1.
* KMAX = +1. A rigid transform has its rotation part (1, e12, e13, e23) at ε⁰ and its
  translation part (e01, e02, e03, ω) at ε¹: eqs. (11), (12), (14), Table 2 and the §4.4–4.6
  examples. Every §4 example, the ε¹ term −¼εd²e0 of the eq. (11) check, and the ε¹ term by
  which RT and TR of §4.6 differ, are kept exactly.
* Why the ε → 0 read-out is exact. Write g0 = ε e0, so g0² = ε. In the g-basis a finite even
  element (rotation part from ε⁰, e0-blades from ε¹) has only non-negative powers, and the terms
  this truncation drops (power ≥ 2 on blades without e0, ≥ 1 in the g-basis on blades with
  e0) form an ideal of that ring. Products of finite elements are therefore exact in every kept
  term, and in S̄pS (eq. 8) with a point p (e0 at ε⁰) the ε⁰ terms that carry the cartesian
  point depend on kept terms only.

A product that would need a power below KMIN (say (p·q)², which has ε⁻²) raises `G4Error`
rather than silently losing its leading term. Terms above KMAX drop off, as in Appendix A.
"""

from __future__ import annotations

import numpy as np

from g4._blades import N_BLADES, blade_product
from g4._errors import G4Error

__all__ = ["KMAX", "KMIN", "K", "power_index", "product"]

KMIN = -1
KMAX = 1
K = KMAX - KMIN + 1
_SLOTS = N_BLADES * K


def power_index(k: int) -> int:
    """Position of the coefficient of ε^k in a series."""
    if not KMIN <= k <= KMAX:
        raise G4Error(f"power ε^{k} is not stored: powers run from ε^{KMIN} to ε^{KMAX}")
    return k - KMIN


def _build_terms() -> tuple[np.ndarray, ...]:
    """Every non-zero term of the bilinear product on flattened (blade, power) slots."""
    ia, ib, ic, sg, under = [], [], [], [], []
    for a in range(N_BLADES):
        for b in range(N_BLADES):
            c, sign, shift = blade_product(a, b)
            for i in range(K):
                for j in range(K):
                    k_out = (i + KMIN) + (j + KMIN) - shift
                    if k_out > KMAX:
                        continue  # excess terms drop off the end (Appendix A)
                    ia.append(a * K + i)
                    ib.append(b * K + j)
                    sg.append(sign)
                    if k_out < KMIN:
                        under.append(True)
                        ic.append(c * K + 0)
                    else:
                        under.append(False)
                        ic.append(c * K + (k_out - KMIN))
    order = np.lexsort((np.array(ib), np.array(ia), np.array(ic)))
    return (
        np.array(ia)[order],
        np.array(ib)[order],
        np.array(ic)[order],
        np.array(sg, dtype=float)[order],
        np.array(under)[order],
    )


_IA, _IB, _IC, _SG, _UNDER = _build_terms()
# Rows per chunk so that one chunk's term products stay near 32 MB.
_CHUNK_VALUES = 4_000_000


def product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geometric product of coefficient arrays ``a`` and ``b`` of shape ``(..., 16, K)``.

    The leading axes broadcast. Only the (blade, power) slots that are non-zero somewhere in
    each operand take part, so a product of rigid transforms costs 64 terms, not 2304.
    """
    shape = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    a2 = np.broadcast_to(a, (*shape, N_BLADES, K)).reshape(-1, _SLOTS)
    b2 = np.broadcast_to(b, (*shape, N_BLADES, K)).reshape(-1, _SLOTS)
    live = np.any(a2 != 0, axis=0)[_IA] & np.any(b2 != 0, axis=0)[_IB]
    out = np.zeros((a2.shape[0], _SLOTS))
    if not live.any():
        return out.reshape(*shape, N_BLADES, K)
    under = live & _UNDER
    if under.any():
        _check_underflow(a2, b2, under)
    keep = live & ~_UNDER
    ia, ib, ic, sg = _IA[keep], _IB[keep], _IC[keep], _SG[keep]
    starts = np.flatnonzero(np.r_[True, ic[1:] != ic[:-1]])
    targets = ic[starts]
    rows = max(1, _CHUNK_VALUES // max(1, ia.size))
    for r0 in range(0, a2.shape[0], rows):
        terms = a2[r0 : r0 + rows, ia] * b2[r0 : r0 + rows, ib]
        terms *= sg
        out[r0 : r0 + rows, targets] = np.add.reduceat(terms, starts, axis=1)
    return out.reshape(*shape, N_BLADES, K)


def _check_underflow(a2: np.ndarray, b2: np.ndarray, under: np.ndarray) -> None:
    ia, ib, ic, sg = _IA[under], _IB[under], _IC[under], _SG[under]
    terms = a2[:, ia] * b2[:, ib] * sg
    starts = np.flatnonzero(np.r_[True, ic[1:] != ic[:-1]])
    sums = np.add.reduceat(terms, starts, axis=1)
    scale = max(np.abs(a2).max() * np.abs(b2).max(), 1.0)
    # Exact cancellation leaves round-off of order 1e-16·scale; anything larger is a real term.
    if np.abs(sums).max() > 1e-12 * scale:
        raise G4Error(
            f"product underflow: the result has a term below ε^{KMIN}, the lowest stored power "
            f"(largest such coefficient {np.abs(sums).max():.3g}); products of elements with "
            "ε⁻¹ terms (such as squares of point inner products) are not representable"
        )
