"""The package's numba kernels compiled into their cache (``cache=True``: __pycache__ beside
each module) before the tests need them.

A clean clone has no compiled kernel: numba compiles each at its first call, tens of seconds
of CPU in all. Two halves, meant to run at the same time (one a core): `cut_half`, the cut's
kernels and the dual-quaternion kernels' other signatures; `machine_half`, a machine case's
(the path's, planner's, servo's and errors') and the cascade's and LuGre's. tests/conftest.py
runs one half on each pytest-xdist worker before its first test; scripts/test.sh runs both,
with ``--more``, while mypy checks the package (``python tests/warm_kernels.py cut --more``),
so that the tests start with every kernel they call cached. ``--more`` also compiles the
signatures that only a few tests reach (a cut of three stages, the C² pose spline's path), too
slow to add to every worker's start.

Only an optimisation: compiling runs no test and checks nothing; a test that meets an error
here meets it itself and reports it.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from machine_sim.run import build_path, run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).parents[1]


# A bull-nose cut of three stages (tests/test_cut_run.py's scenario, its needles coarser): the
# run's cut (`evaluate.cut.cut_run`) compiles the sweep's and the split's other signatures,
# 15 s of CPU cold (that module's first test compiled them, on each worker it ran on).
_TINY_CUT = """
name = "warm_cut"
[surface]
paper = "bicubic"
scale = 3.0
[toolpath]
n = 2
method = "mi"
order = 2
direction = "u"
lead_deg = 5.0
[machine]
feed_mm_min = 3000
part_offset_mm = [-9.0, -9.0, 0.0]
[tool]
shape = "bull"
diameter_mm = 4.0
corner_radius_mm = 1.0
[stock]
resolution_mm = 0.5
stages = ["cmd", "ref", "sim"]
"""


def cut_half() -> None:
    """A ball-end slot swept over needles on a plane and its surface figures; the path of
    scenarios/programs/five_axis_demo_mi_blend.toml; a tiny scenario's cut in three stages
    (`_TINY_CUT`)."""
    from machine_sim.evaluate.cut_kernel import needles_on_patch, sweep_needles
    from machine_sim.evaluate.cut_stats import surface_deviation
    from machine_sim.geometry.cutter import Cutter
    from machine_sim.geometry.surfaces import BezierPatch
    from machine_sim.machine.model import load_machine

    corners = np.array([[[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]], [[0.0, 4.0, 0.0], [4.0, 4.0, 0.0]]])
    needles = needles_on_patch(BezierPatch.from_cartesian(corners), 0.2, 1.0, 2.0)
    tip = np.linspace([1.0, 2.0, 0.5], [3.0, 2.0, 0.5], 5)
    up = np.tile([0.0, 0.0, 1.0], (5, 1))
    sweep = sweep_needles(needles, tip, up, Cutter.of("ball", 2.0), 0.2)
    surface_deviation(needles, sweep.height_mm)
    build_path(
        load_scenario(ROOT / "scenarios/programs/five_axis_demo_mi_blend.toml"), load_machine()
    )
    with tempfile.TemporaryDirectory(prefix="warm_kernels_") as tmp:
        scenario = Path(tmp) / "warm_cut.toml"
        scenario.write_text(_TINY_CUT)
        run_scenario(load_scenario(scenario))


def machine_half() -> None:
    """The sweep's machine case (`machine_sim.sweep.warm`): a 2-line pass of the paper's
    bicubic planned, simulated and measured; then 3 passes of
    scenarios/machine_bicubic_mi_realistic.toml (the cascade servo)."""
    from machine_sim.sweep.warm import warm

    warm("machine")
    scenario = load_scenario(ROOT / "scenarios" / "machine_bicubic_mi_realistic.toml")
    toolpath = scenario.toolpath.model_copy(update={"n": 2})
    run_scenario(scenario.model_copy(update={"toolpath": toolpath}), keep_for=())


def more() -> None:
    """What a few tests alone reach, compiled only by ``--more``: the C² pose spline's path
    (scenarios/machine_bicubic_spline.toml at n = 3, its least; 10 s of CPU cold), and the
    cascade servo on MuJoCo's joint friction rather than LuGre (tests/test_cascade.py; 3.5 s)."""
    import dataclasses

    from machine_sim.control.jerk_limit import AxisReferences
    from machine_sim.control.sensing import ServoSettings
    from machine_sim.control.servo import simulate
    from machine_sim.machine.model import load_machine

    scenario = load_scenario(ROOT / "scenarios" / "machine_bicubic_spline.toml")
    toolpath = scenario.toolpath.model_copy(update={"n": 3})
    run_scenario(scenario.model_copy(update={"toolpath": toolpath}), keep_for=())
    machine = dataclasses.replace(load_machine(), friction_model="mujoco")
    q = np.zeros((100, 5))
    q[:, :3] = 0.5 * (machine.travel_min[:3] + machine.travel_max[:3])  # C turns endlessly
    still = np.zeros_like(q)
    references = AxisReferences.from_arrays(q, still, still, 1e-3)
    simulate(machine, references, 1e-3, settings=ServoSettings(structure="cascade"))


def main(argv: list[str]) -> int:
    """``cut`` or ``machine``, and ``--more``: that half compiled (and `more`, after the
    machine half)."""
    half = {"cut": cut_half, "machine": machine_half}[argv[0]]
    half()
    if "--more" in argv[1:] and half is machine_half:
        more()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
