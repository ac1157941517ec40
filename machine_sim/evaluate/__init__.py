"""Evaluate: the errors kept apart, the result types, the report and the rerun recording.

The recorder (`machine_sim.evaluate.recording`, which imports rerun) and the table figures
(`machine_sim.evaluate.table_plots`, matplotlib) are imported on first use of their names.
"""

from __future__ import annotations

import importlib
from typing import Any

from machine_sim.evaluate.metrics import (
    ErrorStats,
    InterpolationError,
    angle_between_deg,
    arc_length_by_group,
    contour_error,
    error_stats,
    interpolation_error,
)
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal

_LAZY = {
    "write_recording": "machine_sim.evaluate.recording",
    "error_plot": "machine_sim.evaluate.table_plots",
    "grid_picture": "machine_sim.evaluate.table_plots",
}

__all__ = [
    "AxisSignal",
    "ErrorStats",
    "InterpolationError",
    "RunResult",
    "ToolSignal",
    "angle_between_deg",
    "arc_length_by_group",
    "contour_error",
    "error_plot",
    "error_stats",
    "grid_picture",
    "interpolation_error",
    "write_recording",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
