"""Evaluate: the errors kept apart, the result types, the report and the rerun recording.

The recorder (`machine_sim.evaluate.recording`, which imports rerun) and the table figures
(`machine_sim.evaluate.table_plots`, matplotlib) are imported on first use of their names.
"""

from __future__ import annotations

import importlib
from typing import Any

from machine_sim.evaluate.error_split import ERROR_KEYS, split_errors
from machine_sim.evaluate.metrics import (
    ErrorStats,
    InterpolationError,
    angle_between_deg,
    arc_length_by_group,
    contour_error,
    error_stats,
    interpolation_error,
)
from machine_sim.evaluate.outputs import check_output_path, write_bytes_atomic, write_text_atomic
from machine_sim.evaluate.report import error_summary, expectations, format_summary
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal

_LAZY = {
    "read_arrays": "machine_sim.evaluate.arrays",
    "read_metadata": "machine_sim.evaluate.arrays",
    "write_arrays": "machine_sim.evaluate.arrays",
    "write_recording": "machine_sim.evaluate.recording",
    "error_plot": "machine_sim.evaluate.table_plots",
    "grid_picture": "machine_sim.evaluate.table_plots",
}

__all__ = [
    "ERROR_KEYS",
    "AxisSignal",
    "ErrorStats",
    "InterpolationError",
    "RunResult",
    "ToolSignal",
    "angle_between_deg",
    "arc_length_by_group",
    "check_output_path",
    "contour_error",
    "error_plot",
    "error_stats",
    "error_summary",
    "expectations",
    "format_summary",
    "grid_picture",
    "interpolation_error",
    "read_arrays",
    "read_metadata",
    "split_errors",
    "write_arrays",
    "write_bytes_atomic",
    "write_recording",
    "write_text_atomic",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
