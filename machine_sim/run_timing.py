"""The pipeline's second stage (`machine_sim.run`): each pass of the path timed by feed and
scheduled within the axis limits (`control.feed.time_pass`, a long program in plan windows,
`control.plan_windows`), held where the program dwells, and a long pass's σ put on file
(`control.spilled`)."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from machine_sim.control.dwell import hold_at_rest
from machine_sim.control.feed import TimedPass, time_pass
from machine_sim.control.pass_geometry import fine_per_piece
from machine_sim.control.plan_windows import (
    OVERLAP_PIECES,
    WINDOW_PIECES,
    Mapper,
    WindowJoinError,
    plan_here,
    time_pass_in_windows,
)
from machine_sim.control.spilled import SPILL_SAMPLES, spilled
from machine_sim.errors import (
    InfeasibleScheduleError,
    UnreachablePoseError,
)
from machine_sim.geometry.toolpath import Pieces
from machine_sim.machine.model import Machine
from machine_sim.programs import (
    ProgramPath,
)
from machine_sim.run_size import size_error
from machine_sim.scenario import (
    Scenario,
)

if TYPE_CHECKING:
    pass

from machine_sim.run_path import PassPath, located

__all__ = ["limits_scale", "time_passes"]


def limits_scale(scenario: Scenario) -> tuple[float, float, float]:
    lim = scenario.machine.limits
    return (lim.velocity_scale, lim.acceleration_scale, lim.jerk_scale)


def _smooth_joints(path: PassPath, line: int) -> np.ndarray | None:
    """The joints of pass ``line`` the schedule may pass as C² (`Pieces.smooth_joints`)."""
    if isinstance(path, Pieces | ProgramPath):
        return path.smooth_joints(line, fine_per_piece(path.lines.n))
    return None


def time_passes(
    scenario: Scenario,
    path: PassPath,
    machine: Machine,
    dt_s: float,
    *,
    lower_bound: bool = True,
    keep_for: tuple[str, ...] = (),
    mapper: Mapper | None = None,
) -> list[TimedPass]:
    """Each pass timed by feed (and scheduled), the pole axis continued from the pass before (with
    ``lower_bound`` false, without computing the lower bound: benchmarks time the plan).
    ``mapper``: where a long program's plan windows are planned (`_timer`; default here)."""
    ms = scenario.machine
    timed: list[TimedPass] = []
    pole_prev = 0.0
    for line in range(len(path.lines.along)):
        # A program is one pass: its errors name the line and move (below), not a pass.
        label = (
            ""
            if isinstance(path, ProgramPath)
            else f"pass {line} (line {path.lines.along[line]}, level {path.lines.level[line]:.3f})"
        )
        with located(scenario.path, label):
            try:
                tp = _timer(scenario, path, mapper)(
                    functools.partial(path.evaluate_line, line),  # plain data: it pickles
                    path.lines.n,
                    machine,
                    path.feed_mm_min if isinstance(path, ProgramPath) else ms.feed_mm_min,
                    dt_s,
                    scheduling=ms.feed_scheduling,
                    corner_tolerance_mm=ms.corner_tolerance_mm,
                    pole_start_rad=pole_prev,
                    limits_scale=limits_scale(scenario),
                    planner=ms.feed_planner,
                    lower_bound=lower_bound,
                    smooth_joints=_smooth_joints(path, line),
                    rapid=path.rapid if isinstance(path, ProgramPath) else None,
                    stop_joints=path.stop_joints() if isinstance(path, ProgramPath) else None,
                    # A program blended within its path tolerance in mode axis, tcp or vector:
                    # the S-curve averages the tip's speed (`time_pass`). Mode mi and a program
                    # without blends: bit for bit as before.
                    smooth_by_feed=isinstance(path, ProgramPath) and path.mode_blends is not None,
                )
            except UnreachablePoseError as exc:
                exc.message += (
                    " — move the part with [machine] part_offset_mm or scale it with "
                    "[surface] scale"
                )
                raise
            except InfeasibleScheduleError as exc:
                if isinstance(path, ProgramPath) and exc.sigma is not None:
                    move = int(path.move_index(np.array([exc.sigma]))[0])
                    exc.locate(f"line {int(path.program.line[move])} (move {move})")
                raise
        if isinstance(path, ProgramPath) and np.any(path.program.dwell_s > 0.0):
            # Held at rest where the program dwells (G4 P, APT DELAY): `control.dwell`.
            held = np.flatnonzero(path.program.dwell_s > 0.0)
            tp = hold_at_rest(tp, held * float(path.sub), path.program.dwell_s[held], dt_s)
        pole_prev = float(tp.q_end[machine.pole_axis])
        timed.append(_on_file(tp))
        error = size_error(
            f"the scheduled passes 0 to {line} take",
            sum(len(t.sigma) for t in timed), dt_s, keep_for,
            "the feed schedule slows far below [machine] feed_mm_min here (see the README's "
            "section on the pole), or the program is longer than this machine can hold",
        )  # fmt: skip
        if error is not None:
            raise error.locate(scenario.path)
    return timed


def _timer(
    scenario: Scenario, path: PassPath, mapper: Mapper | None = None
) -> Callable[..., TimedPass]:
    """`time_pass`, or for a program longer than a plan window whose path gives axis values
    (modes tcp and axis) `time_pass_in_windows`: the planner's memory is then the window's
    (`machine_sim.control.plan_windows`). A join that no candidate holds falls back to the
    whole pass at once."""
    ms = scenario.machine
    long = path.lines.n > WINDOW_PIECES + OVERLAP_PIECES
    if not (isinstance(path, ProgramPath) and path.returns_axis_values and long):
        return time_pass
    if not ms.feed_scheduling or ms.feed_planner != "optimal":
        return time_pass

    def windowed(*args: Any, **kwargs: Any) -> TimedPass:
        options = {k: v for k, v in kwargs.items() if k not in ("scheduling", "planner")}
        try:
            return time_pass_in_windows(
                *args, window_pieces=WINDOW_PIECES, overlap_pieces=OVERLAP_PIECES,
                mapper=mapper or plan_here, **options,
            )  # fmt: skip
        except WindowJoinError:
            return time_pass(*args, **kwargs)

    return windowed


def _on_file(tp: TimedPass) -> TimedPass:
    """``tp`` with its σ on file if it is longer than `SPILL_SAMPLES` (read back a window at a
    time, `control.spilled`), else as it was."""
    sigma = np.asarray(tp.sigma)
    held = spilled(sigma, SPILL_SAMPLES)
    if held is sigma:
        return tp
    return dataclasses.replace(tp, sigma=cast(np.ndarray, held))  # ndarray-like: len, slices
