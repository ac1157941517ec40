"""``machine-sim cut-table``: the machined surface of CI against MI, cutter by cutter.

For one scenario (its ``[tool]``, ``[stock]``, ``[toolpath]`` and ``[machine]``), every
combination of

* a part: the scenario's own surface, the paper's two patches (at the own part's scale when
  that is a paper patch, else 10, i.e. 60 mm; placed as the ``machine_*`` scenarios place
  them) and seeded random parts (`geometry.random_parts`, 40 x 30 mm);
* a cutter of the scenario's diameter: ball, flat end and bull nose (the scenario's corner
  radius, else D/5), all at the scenario's lead angle (5 deg if it has none: a flat end at
  zero lead cuts with its whole bottom, not its edge);
* a method, CI or MI of each order, **at equal pose counts** on the same raster passes: a
  piece of order k holds k precision poses (k − 1 intervals), so order k gets n / (k − 1)
  pieces where linear gets n (`equal_pose_n`, ``poses_per_line`` = n / (k − 1) + 1) and every
  method interpolates the same n + 1 precision poses a pass; an order k − 1 does not divide
  is left out. n is the linear raster's pieces a pass on that part (``poses_per_line`` − 1,
  or what ``pose_spacing_mm`` gives on its longest pass). The table needs ``pattern =
  "raster"``: on the paper's grid the n that sets the poses also sets the passes;

runs on the simulated machine, and the machined surface is measured twice: swept along the
commanded path alone (stage ``cmd``, the interpolation's share) and along the simulated
machine's poses (stage ``sim``). The table gives each one's deepest gouge, most excess and
highest scallop in µm.
"""

from __future__ import annotations

import copy
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from machine_sim._validate import read_toml
from machine_sim.errors import MachineSimError, ScenarioError
from machine_sim.geometry.toolpath import parse_method_label
from machine_sim.scenario import Scenario, parse_scenario

__all__ = [
    "DEFAULT_METHODS",
    "DEFAULT_PARTS",
    "CutRow",
    "cut_table",
    "equal_pose_n",
    "format_cut_table",
    "part_data",
]

DEFAULT_PARTS: tuple[str, ...] = ("bicubic", "biquadratic", "wavy:7", "tilted:3")
"""The parts of a default table: the paper's two, two seeded random ("own" may be asked for)."""
DEFAULT_METHODS: tuple[str, ...] = ("linear CI", "quadratic CI", "linear MI", "quadratic MI")
"""The paper's four methods; ``cubic MI`` and ``quartic MI`` may be asked for."""
CUTTERS: tuple[str, ...] = ("ball", "flat", "bull")
# The paper's patches (in cm) are placed where the machine_* scenarios put them at scale 10,
# this offset times the scale: the bicubic at (-30, -30) mm, the biquadratic at (-20, -20).
_PAPER_PLACEMENT = {"bicubic": (-3.0, -3.0, 0.0), "biquadratic": (-2.0, -2.0, 0.0)}
# Their scale when the scenario's own part is not a paper patch: 60 x 60 mm, as machine_*.
_PAPER_SCALE = 10.0
_DEFAULT_LEAD_DEG = 5.0
_FIGURES = ("max_gouge_mm", "max_excess_mm", "scallop_max_mm")


def equal_pose_n(n_linear: int, order: int) -> int | None:
    """The pieces of order ``order`` (``order`` poses a piece, ``order - 1`` intervals) that
    use the same ``n_linear + 1`` precision poses a pass as ``n_linear`` linear pieces; None
    when they cannot."""
    intervals = order - 1
    return n_linear // intervals if n_linear % intervals == 0 else None


def part_data(part: str, own: dict[str, Any]) -> tuple[str, dict[str, Any], list[float] | None]:
    """``(label, [surface] table, part offset or None for the scenario's)`` of a part name:
    ``own``, ``bicubic``, ``biquadratic`` or ``<flat|tilted|wavy>:<seed>``. The paper's patches
    take the scale of the scenario's own part when it is one of them (else 10: 60 mm)."""
    if part == "own":
        return "own", copy.deepcopy(own), None
    if part in _PAPER_PLACEMENT:
        scale = float(own.get("scale", _PAPER_SCALE)) if "paper" in own else _PAPER_SCALE
        offset = [scale * x + 0.0 for x in _PAPER_PLACEMENT[part]]
        return f"{part} x{scale:g}", {"paper": part, "scale": scale}, offset
    kind, _, seed = part.partition(":")
    if kind in ("flat", "tilted", "wavy") and seed.isdigit():
        from machine_sim.geometry.random_parts import random_part  # noqa: PLC0415

        points = random_part(int(seed), kind).to_homogeneous()  # type: ignore[arg-type]
        return f"{kind} seed {seed}", {"control_points_h": points.tolist()}, [0.0, 0.0, 0.0]
    raise ScenarioError(
        f"--parts {part!r}: expected own, bicubic, biquadratic or <flat|tilted|wavy>:<seed>"
    )


def _tool(shape: str, tool: dict[str, Any]) -> dict[str, Any]:
    diameter = float(tool["diameter_mm"])
    out: dict[str, Any] = {"shape": shape, "diameter_mm": diameter}
    if "flute_length_mm" in tool:
        out["flute_length_mm"] = tool["flute_length_mm"]
    if shape == "bull":
        given = tool.get("corner_radius_mm") if tool.get("shape") == "bull" else None
        out["corner_radius_mm"] = float(given) if given else diameter / 5.0
    return out


@dataclass(frozen=True)
class CutRow:
    """One row: part, cutter, method, pose count per pass, and the figures (mm) of the
    commanded path's and the simulated machine's machined surface; a case whose run failed
    keeps its error's message in ``error`` (and no figures)."""

    part: str
    cutter: str
    method: str
    poses_per_pass: int
    commanded: dict[str, float]
    simulated: dict[str, float]
    cycle_time_s: float
    error: str | None = None

    def as_json(self) -> dict[str, Any]:
        return {
            "error": self.error,
            "part": self.part,
            "cutter": self.cutter,
            "method": self.method,
            "poses_per_pass": self.poses_per_pass,
            "commanded": self.commanded,
            "simulated": self.simulated,
            "cycle_time_s": self.cycle_time_s,
        }


def _variants(
    data: dict[str, Any], where: str, parts: Sequence[str], cutters: Sequence[str],
    methods: Sequence[str],
) -> list[tuple[str, str, str, int, Scenario]]:  # fmt: skip
    """Every (part, cutter, method) scenario, validated before any of them runs."""
    if "tool" not in data or "surface" not in data:
        raise ScenarioError(
            "the cut table needs a [surface] and a [tool] (its diameter sets the cutters)",
            context=(where,),
        )
    toolpath = data.get("toolpath", {})
    if toolpath.get("pattern") != "raster":
        # On the paper's grid the n that sets the pose count also sets the passes (n + 1):
        # equal pose counts would compare different numbers of passes.
        raise ScenarioError(
            f"[toolpath] pattern = {toolpath.get('pattern', 'grid')!r}: the cut table compares "
            'the methods on the same passes: expected pattern = "raster" (stepover_mm, '
            "pose_spacing_mm or poses_per_line)",
            context=(where,),
        )
    lead = float(toolpath.get("lead_deg", 0.0)) or _DEFAULT_LEAD_DEG
    for shape in cutters:
        if shape not in CUTTERS:
            raise ScenarioError(f"--cutters {shape!r}: expected among {', '.join(CUTTERS)}")
    out = []
    for part in parts:
        label, surface, offset = part_data(part, data["surface"])
        n_linear = _linear_pieces(data, surface, where)
        for shape in cutters:
            for method_label in methods:
                method, order = parse_method_label(method_label)
                n = equal_pose_n(n_linear, order)
                if n is None:
                    continue
                case = copy.deepcopy(data)
                case["surface"] = surface
                case["tool"] = _tool(shape, data["tool"])
                case["toolpath"] = {
                    **toolpath, "method": method, "order": order, "lead_deg": lead,
                    "poses_per_line": n + 1, "pose_spacing_mm": None,
                }  # fmt: skip
                case["toolpath"] = {k: v for k, v in case["toolpath"].items() if v is not None}
                case["stock"] = {**case.get("stock", {}), "stages": ["cmd", "sim"], "cut": True}
                case["expect"] = {}
                if offset is not None:
                    case.setdefault("machine", {})["part_offset_mm"] = offset
                    case["machine"].pop("part_offset_by_model_mm", None)
                scenario = parse_scenario(case, where=f"{where} ({label}, {shape}, {method_label})")
                out.append((label, shape, method_label, n_linear + 1, scenario))
    return out


def _linear_pieces(data: dict[str, Any], surface: dict[str, Any], where: str) -> int:
    """The pieces a pass of the scenario's raster on ``surface`` (its linear pose count − 1):
    ``poses_per_line`` − 1, or what ``pose_spacing_mm`` gives on that part's longest pass
    (a raster's lengths do not change with the part's placement)."""
    from machine_sim.geometry.raster import raster_lines  # noqa: PLC0415  (rasters only)

    tp = data["toolpath"]
    if tp.get("poses_per_line") is not None:
        return int(tp["poses_per_line"]) - 1
    scenario = parse_scenario({**data, "surface": surface, "expect": {}}, where=where)
    assert scenario.surface is not None and scenario.toolpath.stepover_mm is not None
    lines = raster_lines(
        scenario.surface.build(),
        scenario.toolpath.stepover_mm,
        pose_spacing_mm=scenario.toolpath.pose_spacing_mm,
        along=scenario.toolpath.raster_direction,
    )
    return int(lines.n)


def cut_table(
    scenario_file: str | Path,
    *,
    parts: Sequence[str] = DEFAULT_PARTS,
    cutters: Sequence[str] = CUTTERS,
    methods: Sequence[str] = DEFAULT_METHODS,
    progress: bool = False,
    on_row: Callable[[CutRow], object] | None = None,
) -> list[CutRow]:
    """The rows of the cut table of ``scenario_file`` (module docstring), each passed to
    ``on_row`` as it is done (so that a long table's rows are kept as they come). A case whose
    run raises `MachineSimError` is a row with its message, and the table goes on."""
    from machine_sim.run import run_scenario  # noqa: PLC0415  (mujoco, ruckig: on demand)

    where = str(scenario_file)
    cases = _variants(read_toml(scenario_file, "scenario"), where, parts, cutters, methods)
    rows = []
    bar = None
    if progress:
        from tqdm import tqdm  # noqa: PLC0415  (only with a progress bar)

        bar = tqdm(total=len(cases), desc="cut table", unit="run", file=sys.stderr)
    for part, shape, method, poses, scenario in cases:
        if bar is not None:
            bar.set_postfix_str(f"{part}, {shape}, {method}")
        row = _row(run_scenario, scenario, part, method, poses)
        if bar is not None:
            bar.update()
        rows.append(row)
        if on_row is not None:
            on_row(row)
    if bar is not None:
        bar.close()
    return rows


def _row(
    run_scenario: Callable[[Scenario], Any], scenario: Scenario, part: str, method: str,
    poses: int,
) -> CutRow:  # fmt: skip
    """The row of one case: its run's cut, commanded and simulated, or its error."""
    cutter = scenario.cutter()
    assert cutter is not None  # every case has the [tool] _variants gave it
    try:
        result = run_scenario(scenario)
    except MachineSimError as exc:
        return CutRow(part, cutter.label, method, poses, {}, {}, math.nan, str(exc))
    cut = result.cut
    assert cut is not None  # a [tool] on a [surface] with [stock] cut = true
    figures = {
        stage: {f: float(getattr(cut.stages[stage].deviation, f)) for f in _FIGURES}
        for stage in ("cmd", "sim")
    }
    cycle_s = float(cast(float, result.report["cycle_time_s"]))
    return CutRow(part, cutter.label, method, poses, figures["cmd"], figures["sim"], cycle_s)


def format_cut_table(title: str, rows: Sequence[CutRow], *, markdown: bool = False) -> str:
    """The table as printed, one row per case, commanded then simulated, in µm; with
    ``markdown`` a GitHub table (the README's)."""
    if markdown:
        head = [
            "part", "cutter", "method", "poses", "cmd gouge", "cmd excess", "cmd scallop",
            "sim gouge", "sim excess", "sim scallop", "cycle s",
        ]  # fmt: skip
        lines = [f"**{title}**", "", "| " + " | ".join(head) + " |",
                 "|" + "|".join(["---"] * 3 + ["---:"] * (len(head) - 3)) + "|"]  # fmt: skip
        for r in rows:
            cells = [r.part, r.cutter, r.method, str(r.poses_per_pass)]
            if r.error is not None:
                lines.append("| " + " | ".join(cells) + f" | failed: {_short(r.error)} |")
                continue
            cells += [f"{1e3 * r.commanded[f]:.1f}" for f in _FIGURES]
            cells += [f"{1e3 * r.simulated[f]:.1f}" for f in _FIGURES]
            cells.append(f"{r.cycle_time_s:.2f}")
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)
    header = (
        f"{'part':<16}{'cutter':<14}{'method':<14}{'poses':>6}"
        f"{'| commanded:':>13}{'gouge':>8}{'excess':>8}{'scallop':>9}"
        f"{'| simulated:':>13}{'gouge':>8}{'excess':>8}{'scallop':>9}{'cycle s':>9}"
    )
    lines = [title, header]
    widths = (8, 8, 9)
    for r in rows:
        cmd, sim = r.commanded, r.simulated
        if r.error is not None:
            lines.append(
                f"{r.part:<16}{r.cutter:<14}{r.method:<14}{r.poses_per_pass:>6}"
                f"  failed: {_short(r.error)}"
            )
            continue
        lines.append(
            f"{r.part:<16}{r.cutter:<14}{r.method:<14}{r.poses_per_pass:>6}{'':>13}"
            + "".join(f"{1e3 * cmd[f]:>{w}.1f}" for f, w in zip(_FIGURES, widths, strict=True))
            + f"{'':>13}"
            + "".join(f"{1e3 * sim[f]:>{w}.1f}" for f, w in zip(_FIGURES, widths, strict=True))
            + f"{r.cycle_time_s:>9.2f}"
        )
    return "\n".join(lines)


def _short(message: str, width: int = 100) -> str:
    """An error's message on one line, cut to ``width`` characters."""
    line = " ".join(message.split())
    return line if len(line) <= width else line[: width - 3] + "..."
