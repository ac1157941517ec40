"""A result row: its columns, in the order of ``results.csv``.

A row holds the case's id and status, the value of every parameter (swept or not), the max −,
max +, range, RMS and max |·| of each error series, the times, where and with which versions
it ran, and the error of a case that failed.
"""

from __future__ import annotations

from machine_sim.sweep.spec import PARAMETERS

__all__ = ["COLUMNS", "SERIES", "STATS", "VERSIONED"]

SERIES = ("e_interp_mm", "e_jerk_mm", "e_servo_mm", "e_total_mm", "e_orient_deg", "lag_mm")
STATS = ("max_neg", "max_pos", "range", "rms", "max_abs")
VERSIONED = ("machine-sim", "numpy", "scipy", "pydantic", "mujoco", "ruckig")
COLUMNS: tuple[str, ...] = (
    "case_id",
    "sweep",
    "stage",
    "status",
    "label",
    *PARAMETERS,
    *(f"{s}_{k}" for s in SERIES for k in STATS),
    "cycle_time_s",
    "cutting_time_s",
    "circular_deviation_mm",
    "wall_s",
    "finished_utc",
    "host",
    "python",
    *(f"v_{p}" for p in VERSIONED),
    "code_hash",
    "error",
)
