"""The run's report (`machine_sim.run`): its figures, the corners blended and kept, the
standard tests' figures, the cut, and the expectations checked."""

from __future__ import annotations

from typing import Any

import numpy as np

from machine_sim.control.feasibility import KINDS
from machine_sim.control.feed import TimedPass
from machine_sim.evaluate.report import (
    expectations,
)
from machine_sim.evaluate.results import RunResult
from machine_sim.evaluate.standard_figures import (
    circular_test_figures,
    cone_frustum_figures,
    r_test_figures,
)
from machine_sim.geometry.corner_blend import NO_BLEND
from machine_sim.machine.model import Machine
from machine_sim.programs import (
    ProgramPath,
    programmed_time,
)
from machine_sim.programs.mode_blend import KEPT_REASONS
from machine_sim.run_path import PassPath
from machine_sim.run_timing import limits_scale
from machine_sim.scenario import (
    Scenario,
)

__all__ = ["no_cut", "run_report"]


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
    lam = np.ravel(blends.half_width)
    if isinstance(path, ProgramPath) and path.corner_reason is not None:
        reason = np.where(
            (path.corner_reason == "") & (lam <= NO_BLEND), "narrow", path.corner_reason
        )
        kept = {"corners": int(np.sum(reason == "")), "kept": _kept(reason)}
    return {
        "corners": int(blends.half_width.size),
        "tip_deviation_max_mm": float(blends.tip_deviation_mm.max(initial=0.0)),
        "axis_deviation_max_deg": float(blends.axis_deviation_deg.max(initial=0.0)),
        # Over the corners that blend (a kept one's λ is 0, or NO_BLEND in mode mi).
        "half_width_min": float(np.min(lam[lam > NO_BLEND], initial=0.5)),
        "half_width_max": float(lam.max(initial=0.0)),
        # Spread over more than their own two half moves (`programs.blend_widen`).
        "wider_than_half_a_move": int(np.count_nonzero(lam > 0.5)),
        "tip_deviation_mm": blends.tip_deviation_mm.round(9).tolist(),
        "axis_deviation_deg": blends.axis_deviation_deg.round(9).tolist(),
        "half_width": blends.half_width.round(9).tolist(),
        **kept,
        **merged,
    }


def _kept(reason: np.ndarray) -> dict[str, int]:
    """How many corners keep their exact stop, by reason (`mode_blend.KEPT_REASONS`)."""
    return {str(r): int(np.sum(reason == r)) for r in KEPT_REASONS if r and np.any(reason == r)}


def _program_stops(path: PassPath) -> int | None:
    """The points a program holds at rest for 0 s: its M0 / M1 / M60 and APT STOP / OPSTOP (and
    a G4 P0), where a controller waits for the operator and the cycle counts no time
    (docs/programs.md, "Program stops"); None for a path that is not a program. A stop at the
    point of a dwell is that dwell's (a `Program` keeps one hold a point: ``stop_at`` and
    ``dwell_s``), held for the dwell's time and not counted here."""
    if not isinstance(path, ProgramPath):
        return None
    program = path.program
    return int(np.count_nonzero(program.stop_at & (program.dwell_s == 0.0)))


def _pieces_a_line(scenario: Scenario, path: PassPath) -> int | None:
    """The report's n: the pieces a line of the grid, or of a raster's passes (from its
    step-over and pose spacing); None for a program or a motion."""
    if scenario.surface is None or scenario.program is not None:
        return None
    lines = getattr(path, "lines", None)
    return int(lines.n) if lines is not None else scenario.toolpath.n


def run_report(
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
        "limits_scale": dict(zip(KINDS, limits_scale(scenario), strict=True)),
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
        "program_stops": _program_stops(path),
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
    report["cut"] = result.cut.as_dict() if result.cut is not None else no_cut(scenario, result)
    expect = scenario.expect.for_machine(machine.name)
    report["expectations"] = expectations(expect, report, scenario.path)
    return report


def no_cut(scenario: Scenario, result: RunResult) -> dict[str, str] | None:
    """Why a scenario with a ``[tool]`` cuts nothing (None: no [tool], or it cut)."""
    if result.cut is not None or scenario.cutter() is None:
        return None
    if not scenario.stock.cut:
        return {"skipped": "[stock] cut = false"}
    return {
        "skipped": "no design surface to measure the machined part against (a [program] "
        "without a [surface]); the point errors are the program's chord errors"
    }
