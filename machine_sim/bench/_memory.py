"""Peak resident memory of this process's own run, as the benchmarks report it.

``getrusage``'s ``ru_maxrss`` is the wrong figure for a child started by a large parent: on Linux
it keeps the largest resident set of the process across ``execve``, and a forked child starts
with its parent's, so a fresh ``python -m ...`` under a 2 GiB benchmark reported 2 GiB whatever
it used. ``VmHWM`` in ``/proc/self/status`` is the high-water mark of the current memory map,
which ``execve`` replaces, and writing 5 to ``/proc/self/clear_refs`` resets it (Linux 4.0):
a benchmark can then measure one stage of a longer process.
"""

from __future__ import annotations

import resource
from pathlib import Path

__all__ = ["peak_rss_bytes", "reset_peak"]

_STATUS = Path("/proc/self/status")
_CLEAR_REFS = Path("/proc/self/clear_refs")


def peak_rss_bytes() -> float:
    """The peak resident memory (bytes) of this process's memory map (VmHWM); where there is
    no /proc (not Linux), ``ru_maxrss`` (kB on Linux, bytes on macOS: read as kB)."""
    try:
        for line in _STATUS.read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) * 1024.0  # "VmHWM:  123456 kB"
    except OSError:
        pass
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024.0


def reset_peak() -> bool:
    """Reset the peak to the present resident memory; False where the system cannot."""
    try:
        _CLEAR_REFS.write_text("5")
    except OSError:
        return False
    return True
