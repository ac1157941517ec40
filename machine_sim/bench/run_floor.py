"""The per-cycle floor of a scenario run, and what our jerk limiter and servo loop cost on it.

``python -m machine_sim.bench.run_floor`` prints, for a 30 s machine-time scenario at 1 kHz:

- the floor: one bare ``ruckig.update`` (5 axes, targets handed over as prepared lists) plus the
  model's physics substeps (``mujoco.mj_step``) per servo cycle, nothing else;
- our `jerk_limited_references` and `simulate` on the same commands;
- the real-time factor (machine seconds per wall second) and the per-cycle cost of ours
  against the floor, measured side by side in the same run.

Targets (issue 5): real-time factor >= 50 without recording, per-cycle cost <= 2x the floor.
Ratios are what to read; absolute times depend on the (shared, noisy) machine.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
import ruckig

from machine_sim.control.jerk_limit import jerk_limited_references
from machine_sim.control.servo import simulate
from machine_sim.evaluate.results import RunResult
from machine_sim.machine.model import Machine, load_machine

__all__ = ["measure_floor", "smooth_commands"]

DT_S = 1e-3
# Every axis a sinusoid inside its limits and travel: peak velocity 63 % of the X limit,
# acceleration <= 20 %, jerk <= 6 %, so ruckig follows (the common, cheap-to-plan case).
_AMPLITUDE = np.array([100.0, 80.0, 60.0, 0.5, 1.0])  # mm, mm, mm, rad, rad
_FREQUENCY_HZ = np.array([0.5, 0.4, 0.3, 0.2, 0.25])
_CENTRE = np.array([0.0, 0.0, -275.0, 0.0, 0.0])  # middle of Z travel [-550, 0] mm
_WARM_CYCLES = 2_000  # an untimed run first, long enough to reach the loop stepped in C


def smooth_commands(n_cycles: int, dt_s: float = DT_S) -> tuple[np.ndarray, ...]:
    """Commanded ``q, qd, qdd`` of shape ``(n_cycles, 5)``: one smooth sinusoid per axis."""
    t = np.arange(n_cycles)[:, None] * dt_s
    w = 2 * np.pi * _FREQUENCY_HZ
    arg = w * t + np.arange(5) * 0.7
    return (
        _CENTRE + _AMPLITUDE * np.sin(arg),
        _AMPLITUDE * w * np.cos(arg),
        -_AMPLITUDE * w * w * np.sin(arg),
    )


def _floor_ruckig(machine: Machine, q, qd, qdd, dt_s: float) -> float:
    """Seconds for one bare 5-axis ``ruckig.update`` per cycle over the commands."""
    si = machine.si_per_unit
    p, v, a = ((x * si).tolist() for x in (q, qd, qdd))
    otg = ruckig.Ruckig(5, dt_s)
    inp, out = ruckig.InputParameter(5), ruckig.OutputParameter(5)
    inp.max_velocity = (machine.velocity_max * si).tolist()
    inp.max_acceleration = (machine.acceleration_max * si).tolist()
    inp.max_jerk = (machine.jerk_max * si).tolist()
    inp.minimum_duration = dt_s  # as in machine_sim.control.jerk_limit: the same planning problem
    inp.current_position, inp.current_velocity, inp.current_acceleration = p[0], v[0], a[0]
    start = time.perf_counter()
    for i in range(1, len(p)):
        inp.target_position = p[i]
        inp.target_velocity = v[i]
        inp.target_acceleration = a[i]
        otg.update(inp, out)
        out.pass_to_input(inp)
    return time.perf_counter() - start


def _floor_mujoco(machine: Machine, n_cycles: int, dt_s: float) -> float:
    """Seconds for the bare physics substeps of ``n_cycles`` servo cycles."""
    model = machine.model
    substeps = round(dt_s / model.opt.timestep)
    data = mujoco.MjData(model)
    step = mujoco.mj_step
    start = time.perf_counter()
    for _ in range(n_cycles):
        step(model, data, substeps)
    return time.perf_counter() - start


def measure_floor(machine: Machine | None = None, n_cycles: int = 30_000) -> dict:
    """Time the bare per-cycle floor and our motion + servo stages on a smooth scenario.

    Parameters
    ----------
    machine : Machine, optional
        Default the packaged model.
    n_cycles : int
        Servo cycles at 1 kHz (30 000 = 30 s of machine time).

    Returns
    -------
    dict
        ``machine_time_s``; wall seconds ``floor_ruckig_s``, ``floor_mujoco_s``, ``floor_s``,
        ``motion_s``, ``sim_s``, ``ours_s``; per-cycle microseconds ``floor_us_per_cycle``,
        ``ours_us_per_cycle``; ``rtf_floor``, ``rtf_ours`` (machine s per wall s, without
        recording); ``cost_ratio`` (ours / floor per cycle); ``max_tracking_error`` (mm / rad,
        per axis, a sanity figure) and the targets ``target_rtf`` = 50, ``target_ratio`` = 2.
    """
    machine = load_machine() if machine is None else machine
    q, qd, qdd = smooth_commands(n_cycles)
    machine_time_s = n_cycles * DT_S

    # Untimed first: our stages' numba kernels compile, or load from their cache, on their
    # first call in a process (seconds after an install); the figures are the steady cost.
    warm = min(n_cycles, _WARM_CYCLES)
    simulate(machine, jerk_limited_references(machine, q[:warm], qd[:warm], qdd[:warm], DT_S), DT_S)

    floor_ruckig_s = _floor_ruckig(machine, q, qd, qdd, DT_S)
    floor_mujoco_s = _floor_mujoco(machine, n_cycles, DT_S)
    start = time.perf_counter()
    refs = jerk_limited_references(machine, q, qd, qdd, DT_S)
    motion_s = time.perf_counter() - start
    start = time.perf_counter()
    sim = simulate(machine, refs, DT_S)
    sim_s = time.perf_counter() - start

    floor_s = floor_ruckig_s + floor_mujoco_s
    ours_s = motion_s + sim_s
    return {
        "machine_time_s": machine_time_s,
        "n_cycles": n_cycles,
        "floor_ruckig_s": floor_ruckig_s,
        "floor_mujoco_s": floor_mujoco_s,
        "floor_s": floor_s,
        "motion_s": motion_s,
        "sim_s": sim_s,
        "ours_s": ours_s,
        "floor_us_per_cycle": floor_s / n_cycles * 1e6,
        "ours_us_per_cycle": ours_s / n_cycles * 1e6,
        "rtf_floor": machine_time_s / floor_s,
        "rtf_ours": machine_time_s / ours_s,
        "cost_ratio": ours_s / floor_s,
        "max_tracking_error": np.abs(sim.q - refs.q).max(axis=0).tolist(),
        "target_rtf": 50.0,
        "target_ratio": 2.0,
    }


def format_floor(figures: dict) -> str:
    """The figures of `measure_floor` as a short table."""
    f = figures
    rows = [
        f"scenario: {f['machine_time_s']:.0f} s machine time, {f['n_cycles']} cycles at 1 kHz",
        f"floor   ruckig.update  {f['floor_ruckig_s']:7.3f} s",
        f"floor   mj_step        {f['floor_mujoco_s']:7.3f} s",
        f"floor   total          {f['floor_s']:7.3f} s  {f['floor_us_per_cycle']:6.1f} us/cycle"
        f"  RTF {f['rtf_floor']:6.1f}",
        f"ours    motion         {f['motion_s']:7.3f} s",
        f"ours    sim            {f['sim_s']:7.3f} s",
        f"ours    total          {f['ours_s']:7.3f} s  {f['ours_us_per_cycle']:6.1f} us/cycle"
        f"  RTF {f['rtf_ours']:6.1f}  (target >= {f['target_rtf']:.0f})",
        f"per-cycle cost / floor {f['cost_ratio']:7.2f}    (target <= {f['target_ratio']:.0f})",
    ]
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m machine_sim.bench.run_floor",
        description="Per-cycle floor (bare mj_step + ruckig.update) against motion + sim.",
    )
    parser.add_argument("--cycles", type=int, default=30_000, help="servo cycles (1 kHz)")
    args = parser.parse_args(argv)
    print(format_floor(measure_floor(n_cycles=args.cycles)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def rollout_floor(machine: Machine, n_steps: int, repeats: int = 3) -> float:
    """Seconds for MuJoCo alone to take ``n_steps`` physics steps of the machine's model:
    ``mujoco.rollout`` from the home state, controls held at zero, in C from end to end (best
    of ``repeats``). The floor a whole run is compared with."""
    from mujoco import rollout  # noqa: PLC0415 (only the benchmark needs it)

    model = machine.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    control = np.zeros((1, n_steps, model.nu))
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        rollout.rollout(model, data, state0[None], control)
        best = min(best, time.perf_counter() - start)
    return best


def rollout_replay(machine: Machine, result: RunResult, repeats: int = 3) -> tuple[float, float]:
    """MuJoCo alone taking the run's own physics steps: ``mujoco.rollout`` from the run's first
    simulated state, its drive commands replayed (each held over the cycle's substeps, as the
    ideal servo holds them: a cascade changes its command every substep, and a run in several
    blocks restarts each, so their replays depart), in C from end to end (best of
    ``repeats``). Unlike `rollout_floor`'s machine left with its drives off (most axes
    standing still), the constraint solver works on the run's motion: these are the physics
    steps the run takes, and the fair floor for it.

    Returns (seconds, the replay's largest departure from the run's simulated axes, in the
    axes' units: 0 up to the round-off of the commands' effort fractions)."""
    from mujoco import rollout  # noqa: PLC0415 (only the benchmark needs it)

    model = machine.model
    if result.drive_effort is None:
        raise ValueError("rollout_replay: the run kept no drive commands")
    substeps = round(result.dt_s / model.opt.timestep)
    si = machine.si_per_unit
    qpos_i, dof_i, act_i = (
        np.asarray(a) for a in (machine.qpos_adr, machine.dof_adr, machine.actuator_ids)
    )
    data = mujoco.MjData(model)
    data.qpos[qpos_i] = result.axes_sim.q[0] * si
    data.qvel[dof_i] = result.axes_sim.qd[0] * si
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    ctrl = np.zeros((len(result.t_s), model.nu))
    ctrl[:, act_i] = np.asarray(result.drive_effort) * np.asarray(machine.force_max)
    control = np.repeat(ctrl, substeps, axis=0)[None]
    best, states = np.inf, np.empty(0)
    for _ in range(repeats):
        start = time.perf_counter()
        states, _ = rollout.rollout(model, data, state0[None], control)
        best = min(best, time.perf_counter() - start)
    q_end = states[0][substeps - 1 :: substeps][:, 1 + qpos_i] / si  # after each cycle
    departure = float(np.abs(q_end[:-1] - result.axes_sim.q[1:]).max()) if len(q_end) > 1 else 0.0
    return best, departure
