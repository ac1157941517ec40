"""The paper's notation for elements: ``0.2588 + 3.8637εe01 + 0.9659e12`` (§4).

A term is a coefficient, an optional power of ε (``ε``, ``ε^2``, ``ε^-1``; ASCII ``eps``), and
a blade (``e0`` … ``e0123``, ``ω`` or ASCII ``w`` for e0123, nothing for the scalar).
Coefficients are plain decimals: ``0.9659e12`` is 0.9659 times the blade e12, never 9.659e11.
A whole sum may be wrapped as ``(…)/√2``, ``(…)/sqrt(2)`` or ``(…)/4``, as in Table 2.
Blade indices may come in any order (``e21`` = −e12).
"""

from __future__ import annotations

import re

import numpy as np

from g4._blades import BLADE_NAMES, INDEX_OF_MASK, N_BLADES
from g4._errors import G4Error
from g4._series import KMIN, K, power_index

__all__ = ["format_coeffs", "parse_coeffs"]

_TERM = re.compile(
    r"""\s*(?P<sign>[+\-−])?\s*
        (?P<coef>\d+(?:\.\d*)?|\.\d+)?
        \s*(?P<eps>ε|eps)?(?:\^(?P<pow>[+\-−]?\d+))?
        \s*(?P<blade>ω|w|e[0-3]{1,4})?\s*""",
    re.VERBOSE,
)
_WRAPPED = re.compile(
    r"^\s*\((?P<body>.*)\)\s*/\s*(?:(?P<root>√|sqrt)\s*\(?\s*(?P<r>[\d.]+)\s*\)?|(?P<d>[\d.]+))\s*$"
)


def _blade_text(index: int) -> str:
    return "ω" if index == 15 else BLADE_NAMES[index]


def _power_text(k: int) -> str:
    return "" if k == 0 else ("ε" if k == 1 else f"ε^{k}")


def format_coeffs(
    coeffs: np.ndarray, precision: int | None = None, atol: float | None = None
) -> str:
    """Text of one element's ``(16, K)`` coefficients in the paper's notation.

    ``precision`` digits after the point (``None``: the shortest text that reads back exactly).
    Terms whose magnitude is below ``atol`` are left out (default: half a unit in the last
    printed digit, or exact zeros when ``precision`` is ``None``).
    """
    if coeffs.shape != (N_BLADES, K):
        batch = coeffs.shape[:-2]
        raise G4Error(f"the paper's notation needs a single element; got batch shape {batch}")
    if atol is None:
        atol = 0.0 if precision is None else 0.5 * 10.0 ** (-precision)
    parts: list[str] = []
    for blade in range(N_BLADES):
        for i in range(K):
            c = float(coeffs[blade, i])
            if c == 0.0 or abs(c) < atol:
                continue
            if precision is None:
                mag = np.format_float_positional(abs(c), unique=True, trim="-")
            else:
                mag = f"{abs(c):.{precision}f}"
            sign = "-" if c < 0 else "+"
            parts.append(f"{sign} {mag}{_power_text(i + KMIN)}{_blade_text(blade)}")
    if not parts:
        return "0"
    text = " ".join(parts)
    return text[2:] if text.startswith("+ ") else "-" + text[2:]


def _blade_index(token: str, text: str) -> tuple[int, float]:
    if token in ("ω", "w"):
        return 15, 1.0
    digits = [int(ch) for ch in token[1:]]
    if len(set(digits)) != len(digits):
        raise G4Error(f"cannot read {text!r}: blade {token} repeats an index")
    # Sort the indices with a sign change per transposition (eq. 2).
    swaps = sum(1 for i in range(len(digits)) for j in range(i) if digits[j] > digits[i])
    mask = sum(1 << d for d in digits)
    return INDEX_OF_MASK[mask], (-1.0 if swaps % 2 else 1.0)


def parse_coeffs(text: str) -> np.ndarray:
    """The ``(16, K)`` coefficients of an element written in the paper's notation (see the
    module docstring); `g4.parse` wraps them in an `Element`."""
    if not isinstance(text, str):
        raise G4Error(f"parse expects text; got {type(text).__name__}")
    divisor = 1.0
    body = text
    wrapped = _WRAPPED.match(text)
    if wrapped:
        body = wrapped["body"]
        divisor = np.sqrt(float(wrapped["r"])) if wrapped["root"] else float(wrapped["d"])
        if divisor == 0:
            raise G4Error(f"cannot read {text!r}: division by zero")
    coeffs = np.zeros((N_BLADES, K))
    pos = 0
    first = True
    body = body.rstrip()
    if not body.strip():
        raise G4Error(f"cannot read {text!r}: no terms")
    while pos < len(body):
        m = _TERM.match(body, pos)
        if m is None or m.end() == pos or not (m["coef"] or m["eps"] or m["blade"]):
            raise G4Error(
                f"cannot read {text!r} at position {pos}: expected a term like "
                "'3.8637εe01', '- 0.5e23', '2εω' or '0.2588'"
            )
        if not first and not m["sign"]:
            raise G4Error(f"cannot read {text!r} at position {pos}: expected '+' or '-'")
        if m["pow"] and not m["eps"]:
            raise G4Error(f"cannot read {text!r} at position {pos}: '^' must follow ε")
        sign = -1.0 if m["sign"] in ("-", "−") else 1.0
        coef = float(m["coef"]) if m["coef"] else 1.0
        power = 0
        if m["eps"]:
            power = int(m["pow"].replace("−", "-")) if m["pow"] else 1
        try:
            slot = power_index(power)
        except G4Error as exc:
            raise G4Error(f"cannot read {text!r}: {exc}") from None
        blade, bsign = _blade_index(m["blade"], text) if m["blade"] else (0, 1.0)
        coeffs[blade, slot] += sign * bsign * coef / divisor
        pos = m.end()
        first = False
    return coeffs
