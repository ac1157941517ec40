"""The one timing helper of the benchmarks: the best of a few repeats (the least disturbed by
the other work of a shared machine)."""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["best_of"]


def best_of(repeats: int, function: Callable[[], object]) -> float:
    """The shortest wall time in seconds of ``repeats`` calls of ``function``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
