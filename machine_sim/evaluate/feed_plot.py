"""The feed plot: the tip's feed along the cutting path, coloured by the axis and limit that
binds, with the command's largest ratio to a limit below it. Where the feed dips, the colour
says why: C's jerk near the pole, A's acceleration at a corner, the programmed feed itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from machine_sim.control.feasibility import KINDS
from machine_sim.errors import MachineSimError
from machine_sim.evaluate.outputs import atomic_path
from machine_sim.evaluate.results import RunResult

__all__ = ["feed_plot"]

# The feed counts as "the programmed feed" within this fraction of it.
_AT_FEED = 0.995


def _labels(result: RunResult, feed_mm_s: np.ndarray, programmed_mm_s: float) -> np.ndarray:
    sched = result.schedule
    axis, kind = sched["binding_axis"], sched["binding_kind"]
    labels = np.array(
        [
            f"{result.axis_names[a]} {KINDS[k]}" if a >= 0 else "link"
            for a, k in zip(axis, kind, strict=True)
        ],
        dtype=object,
    )
    labels[(feed_mm_s >= _AT_FEED * programmed_mm_s) & (axis >= 0)] = "programmed feed"
    return labels


def feed_plot(result: RunResult, path: Path, *, option: str = "--feed-plot") -> Path:
    """Write the feed plot of ``result`` as a PNG at ``path`` (atomically)."""
    if not result.schedule:
        raise MachineSimError("the run has no feed schedule to plot")
    import matplotlib  # noqa: PLC0415  (only when a plot is asked for)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    cut = result.cutting
    tip = result.tool_cmd.tip_mm
    step = np.concatenate(([0.0], np.linalg.norm(np.diff(tip, axis=0), axis=1)))
    s_mm = np.cumsum(np.where(cut, step, 0.0))
    feed = np.asarray(result.schedule["feed_mm_s"], dtype=float)
    programmed = float(result.report.get("feed_mm_min", 0.0)) / 60.0  # type: ignore[arg-type]
    labels = _labels(result, feed, programmed)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, height_ratios=(3, 1))
    names = sorted({str(x) for x in labels[cut]})
    colours = plt.get_cmap("tab10")
    for i, name in enumerate(names):
        sel = cut & (labels == name)
        top.scatter(s_mm[sel], 60.0 * feed[sel], s=2, color=colours(i % 10), label=name)
    top.axhline(60.0 * programmed, color="0.5", lw=0.8, ls="--")
    top.set_ylabel("tip feed (mm/min)")
    top.legend(title="what binds", markerscale=5, fontsize=8, loc="upper right")
    top.set_title(f"{result.scenario}: feed along the path ({result.method})")
    ratio = np.asarray(result.schedule["limit_ratio"], dtype=float)
    bottom.plot(s_mm[cut], ratio[cut], lw=0.6, color="k")
    bottom.axhline(1.0, color="r", lw=0.8)
    bottom.set_ylim(0.0, max(1.05, float(np.nanmax(ratio[cut])) * 1.05))
    bottom.set_ylabel("largest ratio\nto a limit")
    bottom.set_xlabel("path length cut (mm)")
    fig.tight_layout()
    with atomic_path(option, path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path
