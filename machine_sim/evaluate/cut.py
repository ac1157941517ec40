"""The part as it would be cut: the run's cutter swept through its tool poses, stage by stage.

The design surface carries needles (point-vector / N-buffer, `evaluate.cut_kernel`): each
stands on a surface point along the design normal, from ``below_mm`` under the surface to the
stock's top ``allowance_mm`` above it. The cutter is swept through every servo sample of a
stage's tool poses (link moves included: a machine that dips on a link cuts the part too), and
each needle keeps the height s of the material left on it: + excess, − gouge.

A stage is one of the run's tool signals (`scenario.STAGES`, the names of
`evaluate.results.SIGNALS`): ``cmd`` the commanded path, ``ref`` ruckig's references, ``sim``
the simulated machine. With all three the surface error splits as the point error does
(DESIGN.md, "Errors, kept apart"), needle by needle:

    interpolation  s_cmd            (the commanded path against the design surface)
    jerk limit     s_ref − s_cmd    (what the jerk limits change in the machined surface)
    servo          s_sim − s_ref    (what the servo dynamics change)

and the three add up to s_sim. A difference is taken only on needles cut in both stages: an
uncut needle's height is the stock's top, not a surface the cutter made.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np

from machine_sim._arrays import readonly
from machine_sim.errors import MachineSimError
from machine_sim.evaluate.cut_kernel import Needles, cut_needles, needles_on_patch
from machine_sim.evaluate.cut_stats import (
    SurfaceDeviation,
    check_stock_memory,
    patch_area_mm2,
    surface_deviation,
)
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.scenario import STAGES as SIGNALS

__all__ = ["SPLIT", "CutResult", "StageCut", "check_stock", "cut_run", "split_stats"]

SPLIT: tuple[tuple[str, str | None, str], ...] = (
    ("interpolation", None, "cmd"),
    ("jerk limit", "cmd", "ref"),
    ("servo", "ref", "sim"),
)
"""The surface error's parts: (name, stage subtracted or None, stage)."""


class _Tool(Protocol):
    """A stage's tool poses: `evaluate.results.ToolSignal`."""

    @property
    def tip_mm(self) -> np.ndarray: ...
    @property
    def tool_axis(self) -> np.ndarray: ...


class _Run(Protocol):
    """What the cut reads of a run: `evaluate.results.RunResult` (which holds the cut, so this
    module does not import it)."""

    @property
    def surface(self) -> BezierPatch | None: ...
    @property
    def tool_cmd(self) -> _Tool: ...
    @property
    def tool_ref(self) -> _Tool: ...
    @property
    def tool_sim(self) -> _Tool: ...


@dataclass(frozen=True, eq=False)
class StageCut:
    """One stage's machined surface: the material height ``height_mm`` ``(N,)`` left on each
    needle (+ excess, − gouge, mm), its statistics, and the kernel's wall time."""

    stage: str
    height_mm: np.ndarray
    deviation: SurfaceDeviation
    wall_time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "height_mm", readonly(self.height_mm))


@dataclass(frozen=True, eq=False)
class CutResult:
    """The cut of one run: the cutter, the needles, and each swept stage's surface."""

    cutter: Cutter
    needles: Needles
    resolution_mm: float
    stages: Mapping[str, StageCut]

    def __post_init__(self) -> None:
        object.__setattr__(self, "stages", MappingProxyType(dict(self.stages)))

    @property
    def final(self) -> StageCut:
        """The last stage swept (``sim`` unless ``[stock] stages`` leaves it out): the one
        ``[expect]`` bounds."""
        return self.stages[[s for s in SIGNALS if s in self.stages][-1]]

    def cut_mask(self, *stages: str) -> np.ndarray:
        """Needles the cutter reached in every one of ``stages`` (height under the top)."""
        top = self.needles.above_mm
        mask = np.ones(len(self.needles.base_mm), dtype=bool)
        for stage in stages:
            mask &= self.stages[stage].height_mm < top
        return mask

    def split(self) -> dict[str, dict[str, float | None]] | None:
        """The surface error's parts (`SPLIT`) when all three stages were swept, else None."""
        if any(s not in self.stages for s in SIGNALS):
            return None
        out = {}
        for name, minus, stage in SPLIT:
            both = (stage,) if minus is None else (minus, stage)
            part = self.stages[stage].height_mm
            if minus is not None:
                part = part - self.stages[minus].height_mm
            out[name] = split_stats(part, self.cut_mask(*both))
        return out

    def as_dict(self) -> dict[str, Any]:
        """The report's ``cut`` section (plain JSON)."""
        needles = self.needles
        return {
            "cutter": {"label": self.cutter.label, **self.cutter.sizes()},
            "needles": len(needles.base_mm),
            "resolution_mm": self.resolution_mm,
            "allowance_mm": needles.above_mm,
            "below_mm": needles.below_mm,
            "final_stage": self.final.stage,
            "stages": {
                name: {**cut.deviation.as_dict(), "wall_time_s": cut.wall_time_s}
                for name, cut in self.stages.items()
            },
            "split": self.split(),
        }


def split_stats(part_mm: np.ndarray, mask: np.ndarray) -> dict[str, float | None]:
    """Max −, max + and max |·| of one part of the surface error over the ``mask``ed needles
    (None where no needle was cut in both stages)."""
    values = part_mm[mask]
    if values.size == 0:
        return {"max_neg_mm": None, "max_pos_mm": None, "max_abs_mm": None, "needles": 0}
    neg = float(max(-values.min(), 0.0)) + 0.0  # + 0.0: no "-0.0" in the table
    pos = float(max(values.max(), 0.0)) + 0.0
    return {"max_neg_mm": neg, "max_pos_mm": pos, "max_abs_mm": max(neg, pos),
            "needles": int(values.size)}  # fmt: skip


def cut_run(
    result: _Run,
    cutter: Cutter,
    *,
    resolution_mm: float,
    allowance_mm: float,
    below_mm: float,
    stages: Sequence[str] = ("sim",),
) -> CutResult:
    """Sweep ``cutter`` through the run's tool poses of each of ``stages`` over needles
    ``resolution_mm`` apart on its design surface (`needles_on_patch`).

    Raises
    ------
    MachineSimError
        The run has no design surface, or a stage is not one of `SIGNALS`.
    """
    if result.surface is None:
        raise MachineSimError(
            "the cut needs a design surface to put the needles on: this run has none "
            "(a [motion], or a [program] without a [surface])"
        )
    unknown = [s for s in stages if s not in SIGNALS]
    if unknown:
        raise MachineSimError(f"stages {unknown}: expected among {', '.join(SIGNALS)}")
    needles = needles_on_patch(result.surface, resolution_mm, allowance_mm, below_mm)
    cuts = {}
    for stage in (s for s in SIGNALS if s in stages):
        tool = getattr(result, f"tool_{stage}")
        t0 = time.perf_counter()
        height = cut_needles(needles, tool.tip_mm, tool.tool_axis, cutter, resolution_mm)
        wall = time.perf_counter() - t0
        # The outer rim of a raster, within a cutter radius of the patch's edge, is the flank
        # of the last pass and no scallop: out of the scallop figures (not of the excess).
        deviation = surface_deviation(needles, height, edge_margin_mm=cutter.radius_mm)
        cuts[stage] = StageCut(stage, height, deviation, wall)
    return CutResult(cutter, needles, float(resolution_mm), cuts)


def check_stock(surface: BezierPatch, resolution_mm: float) -> None:
    """Refuse a ``[stock] resolution_mm`` whose needles would not fit in memory, before any
    stage runs (`cut_stats.check_stock_memory`: the estimate is in the message)."""
    check_stock_memory(patch_area_mm2(surface), resolution_mm)
