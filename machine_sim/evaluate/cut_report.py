"""The report's ``cut`` section as a machinist reads it: the cut table and its ``[expect]`` figures.

It reads the plain JSON of `CutResult.as_dict` (or the reason there is no cut), so that the
summary of a saved report prints the same table; it imports no kernel.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["CUT_EXPECTATIONS", "cut_figures", "cut_lines"]

CUT_EXPECTATIONS = {
    "max_gouge_mm": "max_gouge_mm",
    "max_excess_mm": "max_excess_mm",
    "max_scallop_mm": "scallop_max_mm",
}
"""``[expect]`` key → the `SurfaceDeviation` figure it bounds (of the final stage)."""

_STAGE_NAMES = {"cmd": "commanded", "ref": "jerk-limited", "sim": "simulated"}
_PART_NAMES = {
    "interpolation": "interpolation (cmd)",
    "jerk limit": "jerk limit (ref - cmd)",
    "servo": "servo (sim - ref)",
}


def cut_figures(cut: Mapping[str, Any] | None) -> dict[str, float]:
    """The figures ``[expect]`` bounds, of the final stage; empty without a cut."""
    if not cut or "stages" not in cut:
        return {}
    final = cut["stages"][cut["final_stage"]]
    return {key: float(final[figure]) for key, figure in CUT_EXPECTATIONS.items()}


def _um(value: float | None, width: int) -> str:
    return f"{'n/a':>{width}}" if value is None else f"{1e3 * value:>{width}.1f}"


def cut_lines(cut: Mapping[str, Any] | None) -> list[str]:
    """The cut table: stage × (max gouge, max excess, scallop max / p95 in µm, gouge area,
    removed volume, share of the surface cut), then the split of the surface error."""
    if not cut:
        return []
    if "stages" not in cut:
        return [f"cut: none: {cut['skipped']}"]
    lines = [
        f"machined surface, {cut['cutter']['label']}: {cut['needles']:,} needles "
        f"{cut['resolution_mm']:g} mm apart, stock {cut['allowance_mm']:g} mm above the "
        "design surface (+ excess, - gouge), in µm:",
        f"{'stage':<14}{'gouge':>9}{'excess':>9}{'scallop':>9}{'p95':>8}"
        f"{'gouge mm²':>11}{'removed mm³':>13}{'cut %':>7}{'wall s':>8}",
    ]
    for stage, d in cut["stages"].items():
        lines.append(
            f"{_STAGE_NAMES.get(stage, stage):<14}{_um(d['max_gouge_mm'], 9)}"
            f"{_um(d['max_excess_mm'], 9)}{_um(d['scallop_max_mm'], 9)}"
            f"{_um(d['scallop_p95_mm'], 8)}{d['gouge_area_mm2']:>11.2f}"
            f"{d['removed_volume_mm3']:>13.1f}{100 * d['cut_fraction']:>7.1f}"
            f"{d['wall_time_s']:>8.2f}"
        )
    split = cut.get("split")
    if split:
        lines.append(
            "surface error split, needle by needle (cut in both stages), in µm:"
            f"{'max -':>9}{'max +':>9}"
        )
        for name, part in split.items():
            lines.append(
                f"  {_PART_NAMES.get(name, name):<64}{_um(part['max_neg_mm'], 9)}"
                f"{_um(part['max_pos_mm'], 9)}"
            )
    return lines
