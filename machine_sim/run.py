"""One scenario through the whole testbed (DESIGN.md, "The data flow"): the pipeline only.

surface → precision poses → CI / MI / axis pieces → passes timed by feed → inverse kinematics
→ link moves → ruckig references → MuJoCo servo simulation → errors → report.

Each stage takes whole arrays and returns whole arrays; this module only strings them together
and names the scenario file and section in any error a stage raises (`_located`). Writing the
outputs is `machine_sim.commands`' job.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from g4 import G4Error
from machine_sim._paths import MODEL_DIR
from machine_sim.blocks import Progress, run_blocks
from machine_sim.control.axis_path import AxisPieces, build_axis_pieces
from machine_sim.control.dwell import hold_at_rest
from machine_sim.control.feasibility import KINDS
from machine_sim.control.feed import TimedPass, time_pass
from machine_sim.control.pass_geometry import fine_per_piece
from machine_sim.control.plan_windows import (
    OVERLAP_PIECES,
    WINDOW_PIECES,
    Mapper,
    Span,
    WindowJoinError,
    WindowPlan,
    WindowTask,
    plan_here,
    time_pass_in_windows,
)
from machine_sim.control.sensing import ServoSettings
from machine_sim.control.servo_config import scenario_servo
from machine_sim.errors import (
    FileKeyError,
    InfeasibleScheduleError,
    MachineSimError,
    ScenarioError,
    UnreachablePoseError,
)
from machine_sim.evaluate.arrays import ParquetRows
from machine_sim.evaluate.report import (
    axis_peaks,
    error_summary,
    expectations,
    feed_summary,
    servo_summary,
)
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.evaluate.standard_figures import (
    circular_test_figures,
    cone_frustum_figures,
    r_test_figures,
)
from machine_sim.geometry.corner_blend import NO_BLEND, RESOLVED_STEPS
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.paper_motions import MotionPath, build_motion
from machine_sim.geometry.placement import part_rotation, place_patch
from machine_sim.geometry.raster import raster_lines
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.geometry.toolpath import LineSet, Pieces, build_pieces, precision_poses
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
    program_path,
    program_poses,
    programmed_time,
    read_program,
)
from machine_sim.programs.mode_blend import BEST_SPEED_TOLERANCE_MM, KEPT_REASONS
from machine_sim.programs.naive_cam import merge_runs
from machine_sim.programs.program import PATH_MODE_UNSET, Program
from machine_sim.programs.tooling import program_cutter
from machine_sim.run_size import size_error
from machine_sim.scenario import (
    ProgramSpec,
    Scenario,
    program_file,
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

# The most pieces a program's move is cut into for its blends to be resolved (`_subdivided`),
# and the most fine samples of the schedule that may take: each piece multiplies them.
_MAX_PIECES_A_MOVE = 16
_MAX_FINE_SAMPLES = 2**19

__all__ = [
    "build_path",
    "model_path",
    "run_scenario",
    "time_passes",
]

PassPath = Pieces | AxisPieces | MotionPath | ProgramPath
# The estimate samples each piece at this many points: the chord length it gives is a lower
# bound of the arc length, so an estimate over the bound is certainly over it.
_ESTIMATE_SAMPLES_PER_PIECE = 8
PathWithBlends = TypeVar("PathWithBlends", Pieces, ProgramPath)


@contextlib.contextmanager
def _located(path: str, where: str) -> Iterator[None]:
    """Name the scenario file and its section in any error a stage raises without them."""
    try:
        yield
    except MachineSimError as exc:
        raise exc.locate(path, where) from None
    except G4Error as exc:
        raise ScenarioError(str(exc), context=(path, where)) from None


def model_path(name: str, where: str) -> Path:
    """The MJCF file of ``[machine] model``: a packaged model's name or a path to an .xml."""
    p = Path(name)
    if p.suffix == ".xml":
        return p if p.is_absolute() else (Path(where).parent / p)
    candidate = MODEL_DIR / f"{name}.xml"
    if not candidate.is_file():
        choices = sorted(f.stem for f in MODEL_DIR.glob("*.xml"))
        raise FileKeyError(
            where, "[machine] model", name, f"one of {choices} or a path to an .xml file"
        )
    return candidate


def part_offset_mm(scenario: Scenario, machine: Machine) -> np.ndarray:
    """Where the part sits: ``[machine.part_offset_by_model_mm]`` for this model, else
    ``[machine] part_offset_mm``; (3,) mm in the workpiece frame."""
    ms = scenario.machine
    return np.asarray(ms.part_offset_by_model_mm.get(machine.name, ms.part_offset_mm))


def _placed_surface(scenario: Scenario, machine: Machine) -> BezierPatch:
    if scenario.surface is None:
        raise ScenarioError("no [surface]", context=(scenario.path,))
    rotation = part_rotation(scenario.machine.part_rotation_deg)
    return place_patch(scenario.surface.build(), rotation, part_offset_mm(scenario, machine))


def _precision_frames(pieces: Pieces, lead_rad: float, tilt_rad: float) -> np.ndarray:
    """The n + 1 precision poses of every line ``(P, 4, 4)``: CL poses with the pieces' cutter."""
    n = pieces.lines.n
    s = np.broadcast_to(np.arange(n + 1) / n, (len(pieces.lines.along), n + 1))
    _, _, poses = precision_poses(
        pieces.surface, pieces.lines, s, lead_rad=lead_rad, tilt_rad=tilt_rad, cutter=pieces.cutter
    )
    return poses.as_matrix().reshape(-1, 4, 4)


def _contact_cutter(scenario: Scenario) -> Cutter | None:
    """The cutter the precision poses are CL poses of: the ``[tool]``'s with ``contact =
    "cutter"`` (its default), None with ``contact = "tip"`` or without a ``[tool]``."""
    return scenario.cutter() if scenario.contact == "cutter" else None


def _lines(scenario: Scenario, surface: BezierPatch) -> LineSet | None:
    """The raster's lines with ``[toolpath] pattern = "raster"`` (None: the grid of n)."""
    tp = scenario.toolpath
    if tp.pattern != "raster":
        return None
    assert tp.stepover_mm is not None
    return raster_lines(
        surface,
        tp.stepover_mm,
        pose_spacing_mm=tp.pose_spacing_mm,
        poses_per_line=tp.poses_per_line,
        zigzag=tp.raster == "zigzag",
        along=tp.raster_direction,
    )


def build_path(
    scenario: Scenario, machine: Machine
) -> tuple[PassPath, BezierPatch | None, np.ndarray]:
    """The interpolated path, its design surface (None for a §4 motion) and the precision
    poses ``(P, 4, 4)`` as tool frames in the workpiece frame."""
    tp, ms, path = scenario.toolpath, scenario.machine, scenario.path
    if scenario.program is not None:
        surface = None
        if scenario.surface is not None:
            with _located(path, "[surface]"):
                surface = _placed_surface(scenario, machine)
        program = _resolved_blends(_program_path(scenario, machine))
        return program, surface, np.asarray(program.poses.frames)
    if scenario.motion is not None:
        mo = scenario.motion
        offset = part_offset_mm(scenario, machine) + np.asarray(mo.origin_mm)
        with _located(path, "[motion]"):
            motion = build_motion(mo.poses, mo.kind, mo.scale, list(offset), path)
            motion = dataclasses.replace(motion, rotation=part_rotation(ms.part_rotation_deg))
            return motion, None, motion.frames()
    with _located(path, "[surface]"):
        surface = _placed_surface(scenario, machine)
    incline = {"lead_rad": np.radians(tp.lead_deg), "tilt_rad": np.radians(tp.tilt_deg)}
    with _located(path, "[toolpath]"):
        lines = _lines(scenario, surface)
    cutter = _contact_cutter(scenario)
    if tp.method == "axis":
        with _located(path, "[toolpath] precision poses"):
            axis = build_axis_pieces(
                surface, tp.n, machine, direction=tp.direction, cutter=cutter, lines=lines,
                **incline,
            )  # fmt: skip
        return axis, surface, axis.precision_frames.reshape(-1, 4, 4)
    with _located(path, "[toolpath]"):
        pieces = build_pieces(
            surface,
            tp.n,
            tp.method,
            tp.order,
            direction=tp.direction,
            control=tp.quadratic_control,
            corner_tolerance=(
                scenario.machine.corner_tolerance_mm,
                scenario.machine.corner_axis_tolerance_deg,
            ),
            cutter=cutter,
            lines=lines,
            **incline,
        )
        pieces = _resolved_blends(pieces)
        return pieces, surface, _precision_frames(pieces, **incline)


def _resolved_blends(path: PathWithBlends) -> PathWithBlends:
    """The path with each blend the schedule's fine grid cannot resolve given back its corner
    (`CornerBlends.resolved`); a program's moves first cut into as many pieces (up to
    `_MAX_PIECES_A_MOVE`) as its narrowest blend needs to be resolved."""
    if isinstance(path, ProgramPath):
        path = _subdivided(path)
        per_move = fine_per_piece(path.lines.n) * path.sub
        if path.mode_blends is not None:
            blends = path.mode_blends.resolved(per_move)
            return dataclasses.replace(path, mode_blends=blends, corner_reason=blends.reason)
        if path.blends is not None:
            return dataclasses.replace(path, blends=path.blends.resolved(per_move))
        return path
    if path.blends is None:
        return path
    return dataclasses.replace(path, blends=path.blends.resolved(fine_per_piece(path.lines.n)))


def _subdivided(path: ProgramPath) -> ProgramPath:
    """``path`` cut into the fewest pieces a move (at most `_MAX_PIECES_A_MOVE`) at which the
    fine grid resolves every blend it can resolve at that most (`CornerBlends.resolved`): a
    blend of a long move is a small share of it. No blend: one piece a move, as before."""
    blends = path.mode_blends if path.mode_blends is not None else path.blends
    if blends is None or path.sub != 1:
        return path
    lam = np.ravel(blends.half_width)
    finest = fine_per_piece(path.n_moves * _MAX_PIECES_A_MOVE) * _MAX_PIECES_A_MOVE
    lam = lam[lam >= RESOLVED_STEPS / finest]
    for sub in range(1, _MAX_PIECES_A_MOVE + 1):
        if lam.size == 0 or lam.min() >= RESOLVED_STEPS / (
            fine_per_piece(path.n_moves * sub) * sub
        ):
            return path.subdivided(sub) if sub > 1 else path
    return path.subdivided(_MAX_PIECES_A_MOVE)


def _program_path(scenario: Scenario, machine: Machine) -> ProgramPath:
    """The ``[program]`` read, placed on the machine and interpolated in its mode."""
    spec = scenario.program
    if spec is None:
        raise ScenarioError("no [program]", context=(scenario.path,))
    file = program_file(spec, scenario.path)
    with _located(scenario.path, "[program]"):
        program = read_program(
            file,
            spec.format,
            work_offsets_mm=spec.work_offsets_mm,
            reference_positions=spec.reference_positions,
            tool_table_mm=spec.tool_lengths_mm(),
            dialect=spec.dialect,
            tcp_at_start=spec.tcp_at_start,
            machine=machine,
        )
        if program.tool_offset_mm != 0.0:
            if scenario.machine.tool_length_mm is not None:
                raise ScenarioError(
                    f"[machine] tool_length_mm = {scenario.machine.tool_length_mm:g} and the "
                    f"program's G43 H (tool length {program.tool_offset_mm:+g} mm on the model's "
                    "tool) both set the tool; expected one of them",
                    context=(scenario.path,),
                )
            # G43 H: the tool of the table is in the spindle, by the same mechanism as
            # [machine] tool_length_mm; the run follows this machine (`run_scenario`).
            machine = machine.with_tool_length(
                machine.model_tool_length_mm + program.tool_offset_mm
            )
    with _located(scenario.path, "[tool]"):
        # A [tool] must be the cutter the program names (CUTTER, or its tool table entry);
        # the program's points are CL data either way, never offset again.
        cutter = program_cutter(program, spec.tool_cutters(), scenario.cutter())
    program = dataclasses.replace(program, cutter=cutter)
    with _located(scenario.path, "[program]"):
        merged = 0
        if not (spec.exact_stops or spec.blend_corners):
            # G64 Q: nearly collinear runs of moves become one move before blending.
            program, merged = merge_runs(program)
        poses = program_poses(program, machine)
        ms = scenario.machine
        blend = (ms.corner_tolerance_mm, ms.corner_axis_tolerance_deg)
        path = program_path(
            poses,
            spec.mode,
            order=spec.order,
            blend=blend if spec.blend_corners else None,
            path_tolerance=path_tolerance(spec, program),
        )
        return dataclasses.replace(path, merged_moves=merged) if merged else path


def path_tolerance(spec: ProgramSpec, program: Program) -> tuple[np.ndarray, float] | None:
    """The path tolerance of each move ``(M,)`` (mm; NaN: the move ends in an exact stop) and
    the tool axis's (deg), or None where neither the program nor ``[program]
    path_tolerance_mm`` asks for one: every corner an exact stop, bit for bit as before.

    By the move's `Program.path_mode`: G64 P blends within P; G64 without P (LinuxCNC's "best
    speed") within ``path_tolerance_mm``, or `BEST_SPEED_TOLERANCE_MM` without it; G61 and
    G61.1 stop; a move no G61 / G61.1 / G64 governs yet takes ``path_tolerance_mm`` (none: a
    stop). None as well with ``exact_stops`` or ``blend_corners``."""
    if spec.exact_stops or spec.blend_corners:
        return None  # blend_corners: mode mi's corners within [machine] corner_tolerance_mm
    mode, own = program.path_mode, program.path_tolerance_mm
    key = spec.path_tolerance_mm
    unset = np.nan if key is None else key
    best = BEST_SPEED_TOLERANCE_MM if key is None else key
    tol = np.select(
        [mode == "blend", mode == PATH_MODE_UNSET],
        [np.where(np.isnan(own), best, own), np.full(len(own), unset)],
        np.nan,
    )
    if not np.isfinite(tol).any():
        return None
    return tol, spec.path_axis_tolerance_deg


def _check_size(scenario: Scenario, path: PassPath, keep_for: tuple[str, ...]) -> None:
    """Refuse, before any stage allocates, a run that would not fit in memory (`_size_error`):
    its servo cycles estimated from below, by the programmed time or the chord length at the
    commanded feed."""
    ms = scenario.machine
    dt_s = 1.0 / ms.servo_rate_hz
    if isinstance(path, ProgramPath):
        seconds = programmed_time(path.poses).total_s
        where = f"[program] path = {scenario.program.path!r}: its F words ask for {seconds:,.0f} s"  # type: ignore[union-attr]
        error = size_error(where, seconds * ms.servo_rate_hz, dt_s, keep_for, "split the program")
    else:
        n = path.lines.n
        sigma = np.linspace(0.0, n, _ESTIMATE_SAMPLES_PER_PIECE * n + 1)
        length_mm = 0.0
        for line in range(len(path.lines.along)):
            tip = path.evaluate_line(line, sigma)[0]
            length_mm += float(np.linalg.norm(np.diff(tip, axis=0), axis=1).sum())
        cycles = length_mm / (ms.feed_mm_min / 60.0) * ms.servo_rate_hz
        where = (
            f"[machine] feed_mm_min = {ms.feed_mm_min:g}, servo_rate_hz = "
            f"{ms.servo_rate_hz:g}: the {length_mm:.1f} mm of cutting would take"
        )
        error = size_error(
            where, cycles, dt_s, keep_for,
            "raise feed_mm_min, lower servo_rate_hz or cut fewer passes",
        )  # fmt: skip
    if error is not None:
        raise error.locate(scenario.path)


def _limits_scale(scenario: Scenario) -> tuple[float, float, float]:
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
        label = f"pass {line} (line {path.lines.along[line]}, level {path.lines.level[line]:.3f})"
        with _located(scenario.path, label):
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
                    limits_scale=_limits_scale(scenario),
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
        timed.append(tp)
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


def _corner_blends(path: PassPath) -> dict[str, Any] | None:
    """What the blended corners used of their tolerances: per line, each interior joint's tip
    deviation (mm), tool-axis deviation (deg) and half-width (pieces); for a program with a
    path tolerance, how many corners blended and how many kept their stop, by reason."""
    blends = getattr(path, "blends", None)
    if isinstance(path, ProgramPath) and path.mode_blends is not None:
        blends = path.mode_blends
    merged = {"merged_moves": path.merged_moves} if isinstance(path, ProgramPath) else {}
    if blends is None:
        if isinstance(path, ProgramPath) and path.corner_reason is not None:
            return {"corners": 0, "kept": _kept(path.corner_reason), **merged}
        return None
    kept: dict[str, Any] = {}
    if isinstance(path, ProgramPath) and path.corner_reason is not None:
        lam = np.ravel(blends.half_width)
        reason = np.where(
            (path.corner_reason == "") & (lam <= NO_BLEND), "narrow", path.corner_reason
        )
        kept = {"corners": int(np.sum(reason == "")), "kept": _kept(reason)}
    return {
        "corners": int(blends.half_width.size),
        "tip_deviation_max_mm": float(blends.tip_deviation_mm.max(initial=0.0)),
        "axis_deviation_max_deg": float(blends.axis_deviation_deg.max(initial=0.0)),
        "half_width_min": float(blends.half_width.min(initial=0.5)),
        "tip_deviation_mm": blends.tip_deviation_mm.round(9).tolist(),
        "axis_deviation_deg": blends.axis_deviation_deg.round(9).tolist(),
        "half_width": blends.half_width.round(9).tolist(),
        **kept,
        **merged,
    }


def _kept(reason: np.ndarray) -> dict[str, int]:
    """How many corners keep their exact stop, by reason (`mode_blend.KEPT_REASONS`)."""
    return {str(r): int(np.sum(reason == r)) for r in KEPT_REASONS if r and np.any(reason == r)}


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
        cutter=_contact_cutter(scenario),  # CL poses: the cutter's clearance, not the tip's
        machine=machine,
    )
    return _StretchErrors(split, path if isinstance(path, ProgramPath) else None)


def _pieces_a_line(scenario: Scenario, path: PassPath) -> int | None:
    """The report's n: the pieces a line of the grid, or of a raster's passes (from its
    step-over and pose spacing); None for a program or a motion."""
    if scenario.surface is None or scenario.program is not None:
        return None
    lines = getattr(path, "lines", None)
    return int(lines.n) if lines is not None else scenario.toolpath.n


def _report(
    scenario: Scenario,
    result: RunResult,
    machine: Machine,
    timed: list[TimedPass],
    path: PassPath,
    n_samples: int,
    parts: dict[str, Any],
) -> dict[str, Any]:
    """The run's report; ``parts`` are its per-sample statistics (`_whole_parts`, or the
    online summary's), ``result`` the run (its arrays only read by the standard tests and
    the cut, which keep every sample)."""
    ms = scenario.machine
    report: dict[str, Any] = {
        "scenario": scenario.name,
        "file": scenario.path,
        "method": result.method,
        "n": _pieces_a_line(scenario, path),
        "feed_mm_min": ms.feed_mm_min,
        "feed_scheduling": ms.feed_scheduling,
        "servo_rate_hz": ms.servo_rate_hz,
        "limits_scale": dict(zip(KINDS, _limits_scale(scenario), strict=True)),
        "samples": n_samples,
        "passes": len(timed),
        "cycle_time_s": float((n_samples - 1) * result.dt_s + result.dt_s),
        "cutting_time_s": float(sum(tp.cycle_time_s for tp in timed)),
        "cutting_time_unscheduled_s": float(sum(tp.cycle_time_unscheduled_s for tp in timed)),
        **parts,
        "programmed_time_s": (
            programmed_time(path.poses).total_s if isinstance(path, ProgramPath) else None
        ),
        "corner_blends": _corner_blends(path),
    }
    report["machine"] = {
        "model": machine.name,
        "axes": list(machine.axis_names),
        "tool_length_mm": machine.tool_length_mm,
    }
    if scenario.circular_test is not None:
        report["circular_test"] = circular_test_figures(scenario.circular_test, result)
    if scenario.cone_frustum is not None:
        report["cone_frustum"] = cone_frustum_figures(scenario.cone_frustum, result)
    if scenario.r_test is not None:
        report["r_test"] = r_test_figures(scenario.r_test, result, scenario.path)
    report["cut"] = result.cut.as_dict() if result.cut is not None else _no_cut(scenario, result)
    expect = scenario.expect.for_machine(machine.name)
    report["expectations"] = expectations(expect, report, scenario.path)
    return report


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
    _check_size(scenario, path, keep_for)
    timed = time_passes(scenario, path, machine, dt_s, keep_for=keep_for, mapper=_mapper(split))
    blocks = run_blocks(
        scenario, timed, machine, dt_s, path, lambda where: _located(scenario.path, where)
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
        np.array(_limits_scale(scenario))[:, None],
        settings,
        window_cycles=window_cycles,
        errors=_window_errors(scenario, surface, machine, path),
    )
    bar = Progress(sum(b.n for b in blocks), dt_s, progress)
    try:
        with _located(scenario.path, "[machine]"):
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
        with _located(scenario.path, "[stock]"):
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
        parts = summary.parts(timed, ms.feed_planner, machine, _limits_scale(scenario), settings)
    else:
        parts = _whole_parts(
            result, timed, ms.feed_planner, machine, _limits_scale(scenario), settings
        )
    report = _report(scenario, result, machine, timed, path, n_samples, parts)
    if controller is not None:
        report["machine"]["limits_file"] = str(controller.path)
        report["machine"]["limits"] = controller.describe(machine)
    if split_info is not None:
        report["split"] = split_info
    return dataclasses.replace(result, report=report)


def _scenario_machine(
    scenario: Scenario, model_file: Path, machine: Machine | None
) -> tuple[Machine, ControllerLimits | None]:
    """The scenario's machine (``machine``: one given in place of its model) with its tool,
    pole cone and controller limits (``[machine] limits_file``, None without one)."""
    ms = scenario.machine
    if machine is None:
        with _located(scenario.path, f"[machine] model = {ms.model!r}"):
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
    with _located(scenario.path, "[machine] limits_file"):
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

    with _located(scenario.path, "[stock]"):
        check_stock(surface, scenario.stock.resolution_mm)
    return cutter


def _no_cut(scenario: Scenario, result: RunResult) -> dict[str, str] | None:
    """Why a scenario with a ``[tool]`` cuts nothing (None: no [tool], or it cut)."""
    if result.cut is not None or scenario.cutter() is None:
        return None
    if not scenario.stock.cut:
        return {"skipped": "[stock] cut = false"}
    return {
        "skipped": "no design surface to measure the machined part against (a [program] "
        "without a [surface]); the point errors are the program's chord errors"
    }
