"""The one base error of `g4`."""

from __future__ import annotations

__all__ = ["G4Error"]


class G4Error(ValueError):
    """Raised for any misuse of the algebra: NaN input, a zero direction, the log of an element
    that is not a finite rigid transform, an underflow below the lowest stored power of ε, ..."""
