"""``python -m machine_sim.bench run``: how fast the testbed runs a scenario.

* the per-cycle floor measured in this run: one ``mj_step`` (per substep) and one
  ``ruckig.update`` per cycle, bare, against our motion and servo stages on the same smooth
  30 s command (`machine_sim.bench.run_floor`);
* the servo structures per cycle on the same references (`machine_sim.bench.servo_cost`): the
  ideal servo, the cascade, and the cascade with quantisation, a velocity filter and delay;
* the stages of that scenario's run, profiled (`machine_sim.bench.run_stages`);
* a whole scenario of about 30 s of machine time (``scenarios/machine_bicubic_mi.toml``):
  real-time factor (machine seconds per wall second) without and with the rerun recording, and
  the whole run against MuJoCo's own stepping: ``mujoco.rollout`` over the same number of
  physics steps, in C (issue 15: at most 3x): the run's own steps (its drive commands replayed
  from its first state), and as many steps of the machine at rest.

* the feed drives' LuGre friction (`machine_sim.control.lugre`, the packaged machines'
  ``friction_model = "lugre"``) against MuJoCo's frictionloss (``"mujoco"``) in the same run:
  per cycle on the same references (the ideal servo, which feeds the friction forward exactly
  each substep, and the realistic cascade), and the whole scenario. The rollout floors replay
  the ``"mujoco"`` run: LuGre's force changes every substep, which a replay of held commands
  cannot retrace.

Targets (issue 5): real-time factor ≥ 50 without recording and ≥ 30 with it; per-cycle cost
≤ 2× the floor. Issue 12: the quantised, delayed cascade ≤ 1.5× the ideal servo per cycle.
Issue 24: the LuGre friction ≤ 1.15× ``"mujoco"`` per cycle.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np

from machine_sim.bench.run_floor import (
    DT_S,
    format_floor,
    measure_floor,
    rollout_floor,
    rollout_replay,
    smooth_commands,
)
from machine_sim.bench.run_stages import format_stages, stage_breakdown
from machine_sim.bench.servo_cost import REALISTIC, format_servo_cost, measure_servo_cost
from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_references
from machine_sim.control.sensing import IDEAL
from machine_sim.control.servo import simulate
from machine_sim.evaluate.recording_stream import write_recording
from machine_sim.machine.model import Machine, load_machine
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "machine_bicubic_mi.toml"
FRICTION_TARGET_RATIO = 1.15


def friction_cost(lugre: Machine, refs: AxisReferences, repeats: int = 3) -> dict[str, float]:
    """Best-of-``repeats`` wall seconds of `simulate` under LuGre over under MuJoCo's
    frictionloss, per structure (the ideal servo, the realistic cascade), interleaved."""
    mujoco_friction = dataclasses.replace(lugre, friction_model="mujoco")
    cases = {"ideal": IDEAL, "cascade, quantised, delayed": REALISTIC}
    best = {(name, m): np.inf for name in cases for m in ("lugre", "mujoco")}
    for _ in range(repeats):
        for name, settings in cases.items():
            for key, machine in (("lugre", lugre), ("mujoco", mujoco_friction)):
                start = time.perf_counter()
                simulate(machine, refs, refs.dt_s, settings=settings)
                best[name, key] = min(best[name, key], time.perf_counter() - start)
    return {name: best[name, "lugre"] / best[name, "mujoco"] for name in cases}


def run(quick: bool = False) -> int:
    machine = load_machine()
    figures = measure_floor(machine, n_cycles=5_000 if quick else 30_000)
    print(format_floor(figures))
    q, qd, qdd = smooth_commands(3_000 if quick else 10_000)
    refs = jerk_limited_references(machine, q, qd, qdd, DT_S)
    print(format_servo_cost(measure_servo_cost(machine, refs)))
    for name, ratio in friction_cost(machine, refs).items():
        print(
            f'LuGre friction, {name}: {ratio:.3f}x friction_model = "mujoco" per cycle '
            f"(same {len(refs):,} cycles, best of 3; target <= {FRICTION_TARGET_RATIO})"
        )
    scenario = load_scenario(SCENARIO)
    plain = dataclasses.replace(machine, friction_model="mujoco")
    # A first run compiles (or loads from cache) the numba kernels, which recompile after a
    # source edit; the figure is the best of the timed runs after it.
    result = run_scenario(scenario, machine=machine)
    run_scenario(scenario, machine=plain)
    n_steps = len(result.t_s) * round(result.dt_s / machine.model.opt.timestep)
    # Round by round, the run and both floors one after the other, each the best of its
    # rounds: a stall of this shared host then costs one sample, not one whole measure.
    t_run = t_plain = t_replay = t_rest = np.inf
    for _ in range(1 if quick else 5):
        t0 = time.perf_counter()
        result = run_scenario(scenario, machine=machine)
        t_run = min(t_run, time.perf_counter() - t0)
        t0 = time.perf_counter()
        plain_result = run_scenario(scenario, machine=plain)
        t_plain = min(t_plain, time.perf_counter() - t0)
        replay_s, departure = rollout_replay(plain, plain_result, repeats=1)
        t_replay = min(t_replay, replay_s)
        t_rest = min(t_rest, rollout_floor(machine, n_steps, repeats=1))
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        path = write_recording(result, Path(tmp) / "run.rrd", machine=machine)
        t_rec = time.perf_counter() - t1
        size_mb = path.stat().st_size / 1e6
    machine_s = float(result.t_s[-1] + result.dt_s)
    n = len(result.t_s)
    print(f"scenario {scenario.name}: {machine_s:.1f} s of machine time, {n:,} servo cycles")
    print(f"  run (interpolation … errors)      {t_run:8.2f} s   {1e6 * t_run / n:7.1f} us/cycle")
    print(f"  recording ({size_mb:.0f} MB)              {t_rec:8.2f} s")
    print(f"  real-time factor, no recording    {machine_s / t_run:8.1f}x   (target >= 50)")
    print(
        f"  the same on MuJoCo's frictionloss {t_plain:8.2f} s: LuGre costs "
        f"{t_run / t_plain:.3f}x the whole run (target <= {FRICTION_TARGET_RATIO})"
    )
    print(
        f"  MuJoCo alone, mujoco.rollout of the run's own {n_steps:,} physics steps (the "
        f"frictionloss run's drive commands replayed; it departs from that run by "
        f"{departure:.1e}) {t_replay:.3f} s: the LuGre run is {t_run / t_replay:.2f}x that, the "
        f"frictionloss run {t_plain / t_replay:.2f}x (target <= 3)"
    )
    print(
        f"  as many steps from the home state with the controls at zero {t_rest:.3f} s "
        f"(the run's steps cost {t_replay / t_rest:.2f}x these: with the drives off most axes "
        "stand still and the constraint solver has less to do): "
        f"the run is {t_run / t_rest:.2f}x that"
    )
    rtf_rec = machine_s / (t_run + t_rec)
    print(f"  real-time factor, with recording  {rtf_rec:8.1f}x   (target >= 30)")
    stage_breakdown(scenario)  # the first profiled run in a process pays for first calls
    print(format_stages(stage_breakdown(scenario)))
    return 0
