"""Forward fill along a program: the modal state of every line from the lines that set it."""

from __future__ import annotations

import numpy as np

__all__ = ["ffill", "last_set_index"]


def last_set_index(is_set: np.ndarray) -> np.ndarray:
    """For each entry, the index of the last ``True`` at or before it, or -1; shape (N,)."""
    index = np.where(is_set, np.arange(len(is_set)), -1)
    return np.maximum.accumulate(index) if len(index) else index


def ffill(values: np.ndarray, initial: float) -> np.ndarray:
    """``values`` (N,) with each NaN replaced by the last value before it, or ``initial``."""
    values = np.asarray(values, dtype=float)
    last = last_set_index(~np.isnan(values))
    return np.where(last >= 0, values[np.maximum(last, 0)], initial)
