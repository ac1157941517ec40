"""g4: the geometric algebra G4 of Cripps & Mullineux (2016), exact and vectorised.

Elements have 16 blade coefficients in the order of eq. (1), each a truncated Laurent series in
ε with e0² = ε⁻¹ (see `g4._series` for the stored powers and why they suffice). Even elements
are rigid-body transforms acting by p ↦ S̄pS (eq. 8); ``(Q * R).apply(p)`` applies Q first.

>>> import g4
>>> import numpy as np
>>> r = g4.rotation(np.deg2rad(150), [0, 4, 0], [0, 0, 1])   # eq. (14)
>>> print(r)                                                  # eq. (12), without its stray ε
0.2588 + 3.8637εe01 + 0.9659e12
>>> r.apply([0.0, 0.0, 0.0]).round(4)                         # the origin swung about (0, 4)
array([2.    , 7.4641, 0.    ])
"""

from g4._construct import (
    from_frame,
    from_matrix,
    identity,
    parse,
    point,
    rotation,
    translation,
)
from g4._element import Element, Screw
from g4._errors import G4Error
from g4._interp import (
    InterpolatingControls,
    QuadraticControl,
    bernstein,
    bezier_additive,
    compose_motions,
    de_casteljau,
    interpolating_controls,
    isclose,
    motion_product,
    quadratic_control,
    slerp,
)
from g4._series import KMAX, KMIN
from g4._spline import PoseSpline, continuous_signs, cumulative_basis, interpolating_spline

__all__ = [
    "KMAX",
    "KMIN",
    "Element",
    "G4Error",
    "InterpolatingControls",
    "PoseSpline",
    "QuadraticControl",
    "Screw",
    "bernstein",
    "bezier_additive",
    "compose_motions",
    "continuous_signs",
    "cumulative_basis",
    "de_casteljau",
    "from_frame",
    "from_matrix",
    "identity",
    "interpolating_controls",
    "interpolating_spline",
    "isclose",
    "motion_product",
    "parse",
    "point",
    "quadratic_control",
    "rotation",
    "slerp",
    "translation",
]
