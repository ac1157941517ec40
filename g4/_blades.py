"""Blades of G4 and their multiplication table (paper §2, eqs. 1–4).

A blade e_σ is stored as a bit mask over {0, 1, 2, 3}: bit i set when e_i is a factor. The 16
blades are kept in the paper's order of eq. (1). Products follow eqs. (2)–(4):
e_i e_j = −e_j e_i (i ≠ j), e1² = e2² = e3² = 1 and e0² = ε⁻¹, so a product of two blades that
both contain e0 lowers the power of ε by one.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BLADE_MASKS",
    "BLADE_NAMES",
    "E0",
    "E0123",
    "GRADES",
    "HAS_E0",
    "INDEX_OF_MASK",
    "N_BLADES",
    "blade_product",
]

N_BLADES = 16

# Eq. (1): 1, e0, e1, e2, e3, e01, e02, e03, e12, e13, e23, e012, e013, e023, e123, e0123.
_INDICES: tuple[tuple[int, ...], ...] = (
    (),
    (0,),
    (1,),
    (2,),
    (3,),
    (0, 1),
    (0, 2),
    (0, 3),
    (1, 2),
    (1, 3),
    (2, 3),
    (0, 1, 2),
    (0, 1, 3),
    (0, 2, 3),
    (1, 2, 3),
    (0, 1, 2, 3),
)
BLADE_MASKS = np.array([sum(1 << i for i in ix) for ix in _INDICES], dtype=np.int64)
INDEX_OF_MASK = {int(m): k for k, m in enumerate(BLADE_MASKS)}
BLADE_NAMES: tuple[str, ...] = tuple(("e" + "".join(map(str, ix))) if ix else "" for ix in _INDICES)
GRADES = np.array([len(ix) for ix in _INDICES], dtype=np.int64)
HAS_E0 = np.array([0 in ix for ix in _INDICES], dtype=bool)
E0 = 1
E0123 = 15


def blade_product(a: int, b: int) -> tuple[int, int, int]:
    """Product of blades ``a`` and ``b`` (indices in eq. (1) order).

    Returns ``(c, sign, shift)``: e_a e_b = sign · ε^(−shift) · e_c, where shift is 1 when both
    blades contain e0 (eq. 4) and 0 otherwise.
    """
    ma, mb = int(BLADE_MASKS[a]), int(BLADE_MASKS[b])
    # Reordering e_a e_b into ascending order: one sign change for each pair (i in a, j in b)
    # with i > j (eq. 2); repeated factors then square to +1 or ε⁻¹ (eqs. 3–4).
    swaps = sum(1 for i in range(4) if ma >> i & 1 for j in range(i) if mb >> j & 1)
    sign = -1 if swaps % 2 else 1
    shift = 1 if (ma & mb & 1) else 0
    return INDEX_OF_MASK[ma ^ mb], sign, shift
