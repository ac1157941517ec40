"""Freed heap memory handed back to the operating system between a run's stages.

Reading a long program builds millions of small Python objects (its words, its lines) that
are freed once the path's arrays hold it; glibc's allocator keeps the pages they lived on,
scattered among live ones, so the process's resident memory stays at the reader's peak for
the rest of the run. `release_freed` asks glibc to return every free page
(``malloc_trim(0)``, glibc >= 2.8: pages inside the heap too, by ``madvise``). Elsewhere
(another C library, another system) it does nothing."""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import gc

__all__ = ["release_freed"]


@functools.cache
def _trim() -> object | None:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        return ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):  # not glibc
        return None


def release_freed(*, collect: bool = False) -> None:
    """Return the heap's free pages to the system (2.5 ms after a run of the paper's patch;
    ``collect``: Python's cyclic garbage first, 67 ms there, which the stages' arrays and the
    reader's objects, freed by their reference counts, do not need)."""
    if collect:
        gc.collect()
    trim = _trim()
    if trim is not None:
        trim(0)  # type: ignore[operator]
