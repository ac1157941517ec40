"""What a run must hold, against this machine's memory: the one bound on a run's length.

A run holds its plan (the path parameter at every servo sample and the planner's work per
sample) and, only when an output asks for every sample, every sample; the stages after the
feed timing hold a window's worth (`machine_sim.window`)."""

from __future__ import annotations

import os

from machine_sim.errors import ScenarioError

__all__ = ["KEPT_BYTES_PER_CYCLE", "PLAN_BYTES_PER_CYCLE", "memory_budget_bytes", "size_error"]

PLAN_BYTES_PER_CYCLE = 64
"""What the feed timing holds per servo cycle of a run it plans (the path parameter at every
sample and the planner's per-sample work), the bound on any run's length by memory."""
KEPT_BYTES_PER_CYCLE = 1800
"""What one servo cycle costs when every sample is kept (the result's ~90 float64 series and
the copies the outputs make of them): for npz arrays, a plot, the cut or a standard test. A
run that keeps only its report, or writes its recording (decimated, `recording_stream`) or
Parquet arrays as it goes, holds a window's worth."""
_MEMORY_SHARE = 0.75  # of the machine's physical memory a run may plan to hold


def memory_budget_bytes() -> float:
    """The memory a run may plan to hold: `_MEMORY_SHARE` of this machine's physical memory."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: assume 8 GiB
        total = 8 * 1024**3
    return _MEMORY_SHARE * float(total)


def size_error(
    where: str, cycles: float, dt_s: float, keep_for: tuple[str, ...], advice: str
) -> ScenarioError | None:
    """The error for a run of at least ``cycles`` servo cycles that would not fit in memory
    (None if it fits): its plan, and with ``keep_for`` (the outputs that need every sample)
    every sample, against `memory_budget_bytes`."""
    per_cycle = PLAN_BYTES_PER_CYCLE + (KEPT_BYTES_PER_CYCLE if keep_for else 0)
    need, budget = cycles * per_cycle, memory_budget_bytes()
    if need <= budget:
        return None
    hours = cycles * dt_s / 3600.0
    held = f"keeping every sample for {', '.join(keep_for)}" if keep_for else "its plan"
    drop = (
        f"leave out {', '.join(keep_for)} (the report, --rrd and --arrays FILE.parquet are "
        "written in windows) or "
        if keep_for
        else ""
    )
    return ScenarioError(
        f"{where}: at least {cycles:,.0f} servo cycles ({hours:,.1f} h of machine time); "
        f"{held} needs about {need / 1024**3:,.1f} GiB, expected at most "
        f"{budget / 1024**3:,.1f} GiB ({_MEMORY_SHARE:.0%} of this machine's memory): "
        f"{drop}{advice}"
    )
