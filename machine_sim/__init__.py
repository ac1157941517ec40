"""machine_sim: surfaces → precision poses → CI or MI interpolation → a simulated 5-axis mill.

Uses `g4` for the algebra; `g4` never uses `machine_sim`. The subpackages follow the data flow:
`geometry` (surfaces, poses, pieces) → `machine` (model, kinematics) → `control` (feed,
ruckig, servos) → `evaluate` (errors, report, recording); `sweep` runs many scenarios.

>>> import machine_sim as ms                                      # doctest: +SKIP
>>> result = ms.run_scenario(ms.load_scenario("scenarios/machine_bicubic_mi.toml"))
>>> result.errors["e_total_mm"]                                    # one value per servo cycle

The names below are imported on first use, so ``import machine_sim`` stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_LAZY = {
    "run_scenario": "machine_sim.run",
    "load_scenario": "machine_sim.scenario",
    "Scenario": "machine_sim.scenario",
    "load_machine": "machine_sim.machine.model",
    "Machine": "machine_sim.machine.model",
    "RunResult": "machine_sim.evaluate.results",
    "MachineSimError": "machine_sim.errors",
}

__all__ = [
    "Machine",
    "MachineSimError",
    "RunResult",
    "Scenario",
    "load_machine",
    "load_scenario",
    "run_scenario",
]

if TYPE_CHECKING:
    from machine_sim.errors import MachineSimError
    from machine_sim.evaluate.results import RunResult
    from machine_sim.machine.model import Machine, load_machine
    from machine_sim.run import run_scenario
    from machine_sim.scenario import Scenario, load_scenario


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
