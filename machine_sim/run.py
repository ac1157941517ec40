"""One scenario through the whole testbed (DESIGN.md, "The data flow"): the pipeline only.

surface → precision poses → CI / MI / axis pieces → passes timed by feed → inverse kinematics
→ link moves → ruckig references → MuJoCo servo simulation → errors → report.

Each stage takes whole arrays and returns whole arrays; this module only strings them together
and names the scenario file and section in any error a stage raises (`run_path.located`). The
stages' rooms: the path (`machine_sim.run_path`), the feed timing (`machine_sim.run_timing`),
the stages after it in windows (`machine_sim.window`, `machine_sim.split`), the report
(`machine_sim.run_report`). Writing the outputs is `machine_sim.commands`' job.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from machine_sim._memory import release_freed
from machine_sim.blocks import Progress, run_blocks
from machine_sim.control.feed import TimedPass
from machine_sim.control.plan_windows import (
    Mapper,
    Span,
    WindowPlan,
    WindowTask,
)
from machine_sim.control.sensing import ServoSettings
from machine_sim.control.servo_config import scenario_servo
from machine_sim.errors import (
    FileKeyError,
)
from machine_sim.evaluate.arrays import ParquetRows
from machine_sim.evaluate.report import (
    axis_peaks,
    error_summary,
    feed_summary,
    servo_summary,
)
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.machine.controller_limits import (
    ControllerLimits,
    apply_controller_limits,
    read_controller_limits,
)
from machine_sim.machine.model import Machine, load_machine
from machine_sim.programs import (
    ProgramPath,
    e_axis_dev_deg,
    e_chord_mm,
)
from machine_sim.run_path import (
    PassPath,
    _resolved_blends,  # noqa: F401  (read by tests/test_path_blend.py)
    build_path,
    check_size,
    contact_cutter,
    located,
    model_path,
    path_tolerance,
)
from machine_sim.run_report import run_report
from machine_sim.run_timing import limits_scale, time_passes
from machine_sim.scenario import (
    Scenario,
)
from machine_sim.window import (
    DEFAULT_WINDOW_CYCLES,
    FollowSettings,
    KeepSignals,
    SummarySink,
    WindowSignals,
    check_window_cycles,
    follow_blocks,
    window_errors,
)

if TYPE_CHECKING:
    from machine_sim.evaluate.recording_stream import RecordingSink
    from machine_sim.split import SplitSettings

# A path of more pieces than this hands its freed heap back between the stages (a short one
# has little to give back: each trim costs ~3 ms).
_LONG_PIECES = 4096

# The stages' entry points, re-exported: the pipeline's public surface.
__all__ = [
    "build_path",
    "model_path",
    "path_tolerance",
    "run_scenario",
    "time_passes",
]


def _program_errors(path: ProgramPath, cmd: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A program's chord error and tool-axis deviation against what it programmed (NaN where
    the tool does not cut): not the interpolation error of a surface, and named so."""
    cut = np.flatnonzero(cmd["cutting"])
    sigma = path.move_sigma(cmd["sigma"][cut])
    n = len(cmd["cutting"])
    chord, axis_dev = np.full(n, np.nan), np.full(n, np.nan)
    chord[cut] = e_chord_mm(path.poses, cmd["tip"][cut], sigma)
    axis_dev[cut] = e_axis_dev_deg(path.poses, cmd["tool_axis"][cut], sigma)
    return {"e_chord_mm": chord, "e_axis_dev_deg": axis_dev}


@dataclass(frozen=True)
class _StretchErrors:
    """The errors of a stretch of samples: the split (`split_errors`) and, for a program, its
    chord error and tool-axis deviation. Plain data, so that it pickles (a split run sends
    it to its workers, `machine_sim.split`)."""

    split: window_errors
    program: ProgramPath | None

    def __call__(self, w: WindowSignals) -> dict[str, np.ndarray]:
        out = self.split(w)
        if self.program is not None:
            out |= _program_errors(self.program, w.cmd)
        return out


def _window_errors(
    scenario: Scenario, surface: BezierPatch | None, machine: Machine, path: PassPath
) -> Callable[[WindowSignals], dict[str, np.ndarray]]:
    """The errors of a stretch of samples (`_StretchErrors`)."""
    split = window_errors(
        surface,
        clamp=scenario.surface is not None and scenario.surface.clamp,
        cutter=contact_cutter(scenario),  # CL poses: the cutter's clearance, not the tip's
        machine=machine,
    )
    return _StretchErrors(split, path if isinstance(path, ProgramPath) else None)


def run_scenario(
    scenario: Scenario,
    *,
    progress: bool = False,
    machine: Machine | None = None,
    window_cycles: int = DEFAULT_WINDOW_CYCLES,
    keep_for: tuple[str, ...] | None = None,
    stream_arrays: Path | None = None,
    stream_recording: RecordingSink | None = None,
    split: SplitSettings | None = None,
) -> RunResult:
    """Run one scenario end to end and return everything it computed.

    ``machine`` replaces the scenario's model (tests use it for a machine with other gains).
    ``window_cycles``: the servo samples the stages after the feed timing take at a time
    (`machine_sim.window`); the result does not depend on it beyond rounding.
    ``keep_for``: the outputs that need every sample, named for the memory check (default:
    this result's arrays); empty, the run keeps only its report (a long program: memory
    bounded by the window) and the result's per-sample arrays are empty. A cut or a
    standard test keeps every sample whatever it says. ``stream_arrays``: a .parquet file
    to write every sample to as the run goes (`ParquetRows`), without keeping them.
    ``stream_recording``: the rerun recording written as the run goes, decimated
    (`RecordingSink`; the caller finishes it with the returned result). ``split``: the
    stages after the feed timing in windows on a process pool or a Dask cluster
    (`machine_sim.split`); the report says how (``split``)."""
    window_cycles = check_window_cycles(window_cycles, "window_cycles")
    if split is not None and split.starting is None:  # the workers start while planning
        return _split_run(scenario, split, progress=progress, machine=machine,
                          window_cycles=window_cycles, keep_for=keep_for,
                          stream_arrays=stream_arrays,
                          stream_recording=stream_recording)  # fmt: skip
    ms = scenario.machine
    model_file = model_path(ms.model, scenario.path)
    machine, controller = _scenario_machine(scenario, model_file, machine)
    dt_s = 1.0 / ms.servo_rate_hz
    settings = scenario_servo(scenario, machine)  # before the path: a bad [servo] fails at once
    path, surface, frames = build_path(scenario, machine)
    if isinstance(path, ProgramPath):
        machine = path.poses.machine  # holding the program's tool (G43 H)
    cutter = _cutter_of(scenario, surface, path)  # a [stock] too fine for memory fails here
    keep_for = _kept_for(scenario, cutter, keep_for)
    check_size(scenario, path, keep_for)
    timed = _timed(scenario, path, machine, dt_s, keep_for, split)
    blocks = run_blocks(
        scenario, timed, machine, dt_s, path, lambda where: located(scenario.path, where)
    )
    result_fields: dict[str, Any] = {
        "scenario": scenario.name,
        "method": path.label,
        "dt_s": dt_s,
        "surface": surface,
        "precision_poses": frames,
        "model_path": str(model_file),
        "axis_names": machine.axis_names,
        "tool_length_mm": machine.tool_length_mm,
    }
    n_run = sum(b.n for b in blocks)
    sinks = _Sinks.of(
        keep_for, machine, result_fields, stream_arrays, stream_recording, n_run, cutter
    )
    follow = FollowSettings(
        machine,
        dt_s,
        np.array(limits_scale(scenario))[:, None],
        settings,
        window_cycles=window_cycles,
        errors=_window_errors(scenario, surface, machine, path),
    )
    bar = Progress(sum(b.n for b in blocks), dt_s, progress)
    try:
        with located(scenario.path, "[machine]"):
            n_samples, split_info = _follow(blocks, follow, sinks, split, result_fields, bar)
    finally:
        bar.close()
        sinks.close()
    keep, summary = sinks.keep, sinks.summary
    sig, errors = keep.joined() if keep is not None else _no_signals()
    result = RunResult(
        t_s=np.arange(len(sig["cutting"])) * dt_s, errors=errors, **result_fields, **sig
    )
    if cutter is not None:
        from machine_sim.evaluate.cut import cut_run  # noqa: PLC0415  (numba: on demand)

        stock = scenario.stock
        with located(scenario.path, "[stock]"):
            cut = cut_run(
                result,
                cutter,
                resolution_mm=stock.resolution_mm,
                allowance_mm=stock.allowance_mm,
                below_mm=stock.below_mm,
                stages=stock.stages,
            )
        result = dataclasses.replace(result, cut=cut)
    if summary is not None:
        parts = summary.parts(timed, ms.feed_planner, machine, limits_scale(scenario), settings)
    else:
        parts = _whole_parts(
            result, timed, ms.feed_planner, machine, limits_scale(scenario), settings
        )
    report = run_report(scenario, result, machine, timed, path, n_samples, parts)
    if controller is not None:
        report["machine"]["limits_file"] = str(controller.path)
        report["machine"]["limits"] = controller.describe(machine)
    if split_info is not None:
        report["split"] = split_info
    return dataclasses.replace(result, report=report)


def _timed(
    scenario: Scenario,
    path: PassPath,
    machine: Machine,
    dt_s: float,
    keep_for: tuple[str, ...],
    split: SplitSettings | None,
) -> list[TimedPass]:
    """`time_passes`; on a long path, the heap's freed pages handed back before (the reader's
    objects) and after (the planner's), `machine_sim._memory`."""
    long = path.lines.n * len(path.lines.along) > _LONG_PIECES
    if long:
        release_freed()
    timed = time_passes(scenario, path, machine, dt_s, keep_for=keep_for, mapper=_mapper(split))
    if long:
        release_freed()
    return timed


def _scenario_machine(
    scenario: Scenario, model_file: Path, machine: Machine | None
) -> tuple[Machine, ControllerLimits | None]:
    """The scenario's machine (``machine``: one given in place of its model) with its tool,
    pole cone and controller limits (``[machine] limits_file``, None without one)."""
    ms = scenario.machine
    if machine is None:
        with located(scenario.path, f"[machine] model = {ms.model!r}"):
            machine = load_machine(model_file, tool_length_mm=ms.tool_length_mm)
    elif ms.tool_length_mm is not None:
        machine = machine.with_tool_length(ms.tool_length_mm)
    if ms.pole_tolerance_deg is not None:
        machine = machine.with_pole_half_angle(np.radians(ms.pole_tolerance_deg))
    if ms.limits_file is None:
        return machine, None
    controller = _controller_limits(scenario, machine)
    return apply_controller_limits(machine, controller), controller


def _controller_limits(scenario: Scenario, machine: Machine) -> ControllerLimits:
    """``[machine] limits_file`` read for ``machine`` (relative to the scenario)."""
    name = scenario.machine.limits_file
    assert name is not None
    path = Path(name)
    if not path.is_absolute():
        path = Path(scenario.path).parent / path
    if not path.is_file():
        raise FileKeyError(
            scenario.path, "[machine] limits_file", name,
            "a LinuxCNC .ini or a .toml of [axes.<axis>] limits (no such file)",
        )  # fmt: skip
    with located(scenario.path, "[machine] limits_file"):
        return read_controller_limits(path, machine)


def _mapper(split: SplitSettings | None) -> Mapper | None:
    """With the run split over workers, a long program's plan windows are planned on them too
    (`machine_sim.split.plan_on`), once the executor is open."""
    if split is None or split.starting is None:
        return None
    starting = split.starting

    def on_workers(task: WindowTask, spans: list[Span]) -> Iterator[WindowPlan]:
        from machine_sim.split import plan_on  # noqa: PLC0415

        return plan_on(starting.get()[0])(task, spans)  # type: ignore[no-any-return]

    return on_workers


def _split_run(scenario: Scenario, split: SplitSettings, **options: Any) -> RunResult:
    """`run_scenario` with ``split``'s executor opening while the planner runs
    (`machine_sim.split.started`)."""
    from machine_sim.split import started  # noqa: PLC0415

    with started(split) as opening:
        return run_scenario(scenario, split=opening, **options)


def _follow(
    blocks: list[Any],
    follow: FollowSettings,
    sinks: _Sinks,
    split: SplitSettings | None,
    fields: dict[str, Any],
    bar: Progress,
) -> tuple[int, dict[str, Any] | None]:
    """The stages after the feed timing, here or split over workers (`machine_sim.split`):
    the run's samples, and how it was split (None: not)."""
    if split is None:
        return follow_blocks(blocks, follow, sinks.all, bar.update), None
    from machine_sim.split import follow_split  # noqa: PLC0415

    return follow_split(blocks, follow, sinks.all, split, fields, bar.update)


def _whole_parts(
    result: RunResult,
    timed: list[TimedPass],
    planner: str,
    machine: Machine,
    limits_scale: tuple[float, float, float],
    settings: ServoSettings,
) -> dict[str, Any]:
    """The report's per-sample statistics from the whole run's arrays."""
    return {
        "errors": error_summary(result),
        "axes": axis_peaks(result, machine, limits_scale),
        "feed": feed_summary(result, timed, planner, machine),
        "servo": servo_summary(result, machine, settings),
    }


def _kept_for(
    scenario: Scenario, cutter: Cutter | None, keep_for: tuple[str, ...] | None
) -> tuple[str, ...]:
    """What keeps every sample of the run: the outputs asked for, and the scenario's cut and
    standard tests, which read the whole run. A recording is not one of them: it is written
    as the run goes (``stream_recording``), as Parquet arrays are (``stream_arrays``)."""
    named = ("run_scenario's result",) if keep_for is None else tuple(keep_for)
    sections = (
        ("[stock] (the cut)", cutter is not None),
        ("[circular_test]", scenario.circular_test is not None),
        ("[cone_frustum]", scenario.cone_frustum is not None),
        ("[r_test]", scenario.r_test is not None),
    )
    return named + tuple(name for name, present in sections if present)


@dataclass
class _Sinks:
    """Where a run's finished stretches go: every sample kept (`KeepSignals`) when something
    needs them, else the report's statistics online (`SummarySink`); with
    ``stream_arrays``, the Parquet file written as it goes (`ParquetRows`); with a
    recording, the .rrd written as it goes, decimated (`RecordingSink`)."""

    keep: KeepSignals | None
    summary: SummarySink | None
    rows: ParquetRows | None
    recording: RecordingSink | None = None

    @classmethod
    def of(
        cls,
        keep_for: tuple[str, ...],
        machine: Machine,
        fields: dict[str, Any],
        stream_arrays: Path | None,
        recording: RecordingSink | None = None,
        n_samples: int = 0,
        cutter: Cutter | None = None,
    ) -> _Sinks:
        """The sinks; a ``recording`` begins here, its decimation fixed by the run's
        ``n_samples``, with the ``cutter`` of a run that cuts."""
        keep = KeepSignals() if keep_for else None
        summary = None if keep_for else SummarySink(machine, fields)
        rows = None if stream_arrays is None else ParquetRows(stream_arrays, fields)
        if recording is not None:
            recording.begin(n_samples, machine, fields, cutter)
        return cls(keep, summary, rows, recording)

    @property
    def all(self) -> list[Any]:
        sinks = (self.keep, self.summary, self.rows, self.recording)
        return [s for s in sinks if s is not None]

    def close(self) -> None:
        if self.rows is not None:
            self.rows.close()


def _no_signals() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The per-sample fields of a result that kept only its report: no samples."""
    z3, z5 = np.zeros((0, 3)), np.zeros((0, 5))
    axes = AxisSignal(z5, z5, z5, z5)
    tool = ToolSignal(z3, z3)
    sig = {
        "cutting": np.zeros(0, dtype=bool), "pass_index": np.zeros(0, dtype=int),
        "tool_cmd": tool, "tool_ref": tool, "tool_sim": tool,
        "axes_cmd": axes, "axes_ref": axes, "axes_sim": axes,
    }  # fmt: skip
    return sig, {}


def _run_cutter(scenario: Scenario, path: PassPath | None) -> Cutter | None:
    """The run's cutter: the ``[tool]``'s, or the one a program names (APT ``CUTTER``, or its
    G-code tool's entry in ``[program] tool_table_mm``; `programs.tooling.program_cutter`)."""
    if isinstance(path, ProgramPath):
        return path.poses.program.cutter
    return scenario.cutter()


def _cutter_of(
    scenario: Scenario, surface: BezierPatch | None, path: PassPath | None = None
) -> Cutter | None:
    """The cutter to sweep after the run (None: no cut), its stock checked against memory."""
    cutter = _run_cutter(scenario, path)
    if cutter is None or surface is None or not scenario.stock.cut:
        return None
    from machine_sim.evaluate.cut import check_stock  # noqa: PLC0415  (numba: on demand)

    with located(scenario.path, "[stock]"):
        check_stock(surface, scenario.stock.resolution_mm)
    return cutter
