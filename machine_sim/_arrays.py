"""Array helpers used across `machine_sim`: read-only copies, the first non-finite row, units.

Inside the code lengths are mm and angles rad; SI (m) appears only at the ruckig and MuJoCo
boundaries, converted with `MM_PER_M`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = ["MM_PER_M", "first_nonfinite", "freeze_array_fields", "freeze_fields", "readonly"]

MM_PER_M = 1e3
"""Millimetres per metre: MuJoCo and ruckig work in m, the testbed in mm."""


def readonly(values: Any, dtype: Any = float) -> np.ndarray:
    """A C-contiguous array of ``values`` that cannot be written (a copy if it must be).

    ``dtype=None`` keeps the values' own type (booleans, integers)."""
    array = np.ascontiguousarray(values, dtype=dtype)
    if array.flags.writeable and array.base is not None:
        array = array.copy()  # a view of someone's writable buffer: do not freeze theirs
    array.setflags(write=False)
    return array


def first_nonfinite(array: np.ndarray, item_ndim: int = 0) -> tuple[int, ...] | None:
    """Index of the first item of ``array`` holding a NaN or inf, or ``None``.

    An item is the trailing ``item_ndim`` dimensions (1 for ``(N, 5)`` axis rows)."""
    bad = ~np.isfinite(array)
    if item_ndim:
        bad = bad.any(axis=tuple(range(-item_ndim, 0)))
    if not np.any(bad):
        return None
    return tuple(int(i) for i in np.argwhere(bad)[0])


def freeze_fields(instance: object, names: Iterable[str], dtype: Any = float) -> None:
    """Replace the named fields of a frozen dataclass by read-only arrays (`readonly`); call it
    from ``__post_init__``, so that copies made by `dataclasses.replace` are frozen too.
    ``dtype=None`` keeps the values' own type (bool, int)."""
    for name in names:
        object.__setattr__(instance, name, readonly(getattr(instance, name), dtype))


def freeze_array_fields(instance: object) -> None:
    """Make every writable array field of a frozen dataclass read-only, keeping its dtype;
    call it from ``__post_init__``."""
    import dataclasses  # noqa: PLC0415  (only for dataclass instances)

    for field in dataclasses.fields(instance):  # type: ignore[arg-type]
        value = getattr(instance, field.name)
        if isinstance(value, np.ndarray) and value.flags.writeable:
            object.__setattr__(instance, field.name, readonly(value, dtype=None))
