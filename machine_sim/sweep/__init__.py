"""Sweeps: the cartesian product of scenario parameters on a process pool or Dask."""

from machine_sim.sweep.sweep import (
    Case,
    Sweep,
    SweepOutcome,
    load_sweep,
    main_sweep,
    run_case,
    run_sweep,
)

__all__ = ["Case", "Sweep", "SweepOutcome", "load_sweep", "main_sweep", "run_case", "run_sweep"]
