"""A scenario's path, the pipeline's first stage (`machine_sim.run`): a surface's raster of
CI / MI / axis pieces, a paper motion, or a program read, posed and blended within its path
tolerance; and the size check of the run it asks for. `located` names the scenario file and
section in any error a stage raises without them."""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator
from pathlib import Path
from typing import TypeVar

import numpy as np

from g4 import G4Error
from machine_sim._paths import MODEL_DIR
from machine_sim.control.axis_path import AxisPieces, build_axis_pieces
from machine_sim.control.pass_geometry import fine_per_piece
from machine_sim.errors import (
    FileKeyError,
    MachineSimError,
    ScenarioError,
)
from machine_sim.geometry.corner_blend import RESOLVED_STEPS
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.paper_motions import MotionPath, build_motion
from machine_sim.geometry.placement import part_rotation, place_patch
from machine_sim.geometry.raster import raster_lines
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.geometry.toolpath import LineSet, Pieces, build_pieces, precision_poses
from machine_sim.machine.model import Machine
from machine_sim.programs import (
    ProgramPath,
    program_path,
    program_poses,
    programmed_time,
    read_program,
)
from machine_sim.programs.mode_blend import BEST_SPEED_TOLERANCE_MM
from machine_sim.programs.naive_cam import merge_runs
from machine_sim.programs.program import PATH_MODE_UNSET, Program
from machine_sim.programs.tooling import program_cutter
from machine_sim.run_size import size_error
from machine_sim.scenario import (
    ProgramSpec,
    Scenario,
    program_file,
    program_places,
)

__all__ = [
    "PassPath",
    "build_path",
    "check_size",
    "contact_cutter",
    "located",
    "model_path",
    "path_tolerance",
]

# The most pieces a program's move is cut into for its blends to be resolved (`_subdivided`),
# and the most fine samples of the schedule that may take: each piece multiplies them.
_MAX_PIECES_A_MOVE = 16
_MAX_FINE_SAMPLES = 2**19

PassPath = Pieces | AxisPieces | MotionPath | ProgramPath
# The estimate samples each piece at this many points: the chord length it gives is a lower
# bound of the arc length, so an estimate over the bound is certainly over it.
_ESTIMATE_SAMPLES_PER_PIECE = 8
PathWithBlends = TypeVar("PathWithBlends", Pieces, ProgramPath)


@contextlib.contextmanager
def located(path: str, where: str) -> Iterator[None]:
    """Name the scenario file and its section in any error a stage raises without them."""
    try:
        yield
    except MachineSimError as exc:
        raise exc.locate(path, where) from None
    except G4Error as exc:
        raise ScenarioError(str(exc), context=(path, where)) from None


@contextlib.contextmanager
def program_located(source: str, places: tuple[str, ...]) -> Iterator[None]:
    """`located` for a stage reading the program file ``source``: the file named once. An
    error that names ``source`` (its reader's, as ``source: line 3: ...``) or the scenario
    first has that name replaced by ``places`` (`scenario.program_places`, or the scenario
    and its ``[tool]``); any other is placed under them."""
    try:
        yield
    except MachineSimError as exc:
        if exc.context[:1] in ((source,), places[:1]):
            exc.context = (*places, *exc.context[1:])
        elif not exc.context and exc.message.startswith(f"{source}: "):
            exc.message, exc.context = exc.message[len(source) + 2 :], places
        else:
            exc.locate(*places)
        raise exc from None
    except G4Error as exc:
        raise ScenarioError(str(exc), context=places) from None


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


def contact_cutter(scenario: Scenario) -> Cutter | None:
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
            with located(path, "[surface]"):
                surface = _placed_surface(scenario, machine)
        program = _resolved_blends(_program_path(scenario, machine))
        return program, surface, np.asarray(program.poses.frames)
    if scenario.motion is not None:
        mo = scenario.motion
        offset = part_offset_mm(scenario, machine) + np.asarray(mo.origin_mm)
        with located(path, "[motion]"):
            motion = build_motion(mo.poses, mo.kind, mo.scale, list(offset), path)
            motion = dataclasses.replace(motion, rotation=part_rotation(ms.part_rotation_deg))
            return motion, None, motion.frames()
    with located(path, "[surface]"):
        surface = _placed_surface(scenario, machine)
    incline = {"lead_rad": np.radians(tp.lead_deg), "tilt_rad": np.radians(tp.tilt_deg)}
    with located(path, "[toolpath]"):
        lines = _lines(scenario, surface)
    cutter = contact_cutter(scenario)
    if tp.method == "axis":
        with located(path, "[toolpath] precision poses"):
            axis = build_axis_pieces(
                surface, tp.n, machine, direction=tp.direction, cutter=cutter, lines=lines,
                **incline,
            )  # fmt: skip
        return axis, surface, axis.precision_frames.reshape(-1, 4, 4)
    with located(path, "[toolpath]"):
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
    source, places = str(file), program_places(spec, scenario.path)
    with program_located(source, places):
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
    with program_located(source, (scenario.path, "[tool]")):
        # A [tool] must be the cutter the program names (CUTTER, or its tool table entry);
        # the program's points are CL data either way, never offset again.
        cutter = program_cutter(program, spec.tool_cutters(), scenario.cutter())
    program = dataclasses.replace(program, cutter=cutter)
    with program_located(source, places):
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
            stop_slow_blends=spec.stop_slow_blends,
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


def check_size(scenario: Scenario, path: PassPath, keep_for: tuple[str, ...]) -> None:
    """Refuse, before any stage allocates, a run that would not fit in memory (`_size_error`):
    its servo cycles estimated from below, by the programmed time or the chord length at the
    commanded feed."""
    ms = scenario.machine
    dt_s = 1.0 / ms.servo_rate_hz
    if isinstance(path, ProgramPath):
        seconds = programmed_time(path.poses).total_s
        # The scenario is named by the caller: the program's key (none run directly) here.
        places = program_places(scenario.program, scenario.path)[1:]  # type: ignore[arg-type]
        where = ": ".join((*places, f"its F words ask for {seconds:.4g} s"))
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
