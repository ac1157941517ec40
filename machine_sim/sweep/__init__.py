"""Sweeps: the cartesian product of scenario parameters, run on a process pool or Dask.

The modules, in the order of the data flow:

* `spec`: the sweep file's schema, `load_sweep`, and the `Case` s it expands to;
* `columns`: the columns of a result row;
* `worker`: `run_case`, what a worker runs for one case;
* `store`: `ResultFiles`, the rows appended as they finish, resumed after an interrupt;
* `executors`: `open_executor` (process pool, Dask) and `run_sweep`;
* `summary`: convergence groups and slopes, ``summary.md`` and ``summary.json``;
* `plots`: ``convergence.png``;
* `command`: `main_sweep`, the body of ``machine-sim sweep``.
"""

from machine_sim.sweep.columns import COLUMNS
from machine_sim.sweep.command import main_sweep
from machine_sim.sweep.executors import SweepOutcome, open_executor, run_sweep
from machine_sim.sweep.spec import PARAMETERS, STAGES, Case, Sweep, case_id, load_sweep
from machine_sim.sweep.store import ResultFiles, check_out_dir
from machine_sim.sweep.summary import convergence_groups, fit_slope
from machine_sim.sweep.worker import run_case

__all__ = [
    "COLUMNS",
    "PARAMETERS",
    "STAGES",
    "Case",
    "ResultFiles",
    "Sweep",
    "SweepOutcome",
    "case_id",
    "check_out_dir",
    "convergence_groups",
    "fit_slope",
    "load_sweep",
    "main_sweep",
    "open_executor",
    "run_case",
    "run_sweep",
]
