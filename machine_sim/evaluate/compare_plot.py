"""The side-by-side plot of one program under every interpolation mode: the error split (µm,
log scale) and the cycle time beside the programmed one."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from machine_sim.evaluate.outputs import atomic_path

__all__ = ["compare_plot"]

_ERRORS = (
    ("e_chord_mm", "chord"),
    ("e_interp_mm", "e_I"),
    ("e_jerk_mm", "e_J"),
    ("e_servo_mm", "e_S"),
    ("e_total_mm", "e_T"),
)
_FLOOR_UM = 1e-3  # shown at 1 nm: an error of zero has no place on a log axis


def compare_plot(
    rows: Mapping[str, Mapping[str, float | None]], path: Path, *, title: str = ""
) -> Path:
    """Write the PNG at ``path`` (atomically); ``rows`` as `commands.compare_command` builds
    them, mode label → figures."""
    import matplotlib  # noqa: PLC0415  (only when a plot is asked for)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    modes = list(rows)
    x = np.arange(len(modes))
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5), width_ratios=(3, 2))
    shown = [(k, lab) for k, lab in _ERRORS if any(rows[m].get(k) is not None for m in modes)]
    width = 0.8 / max(len(shown), 1)
    for i, (key, label) in enumerate(shown):
        values = [rows[m].get(key) for m in modes]
        um = [max(1e3 * v, _FLOOR_UM) if v is not None else np.nan for v in values]
        left.bar(x + (i - (len(shown) - 1) / 2) * width, um, width, label=label)
    left.set_yscale("log")
    left.set_xticks(x, modes, rotation=15)
    left.set_ylabel("max |error| (µm)")
    left.legend(fontsize=8)
    left.set_title("errors kept apart")
    cycle = [rows[m]["cycle_time_s"] for m in modes]
    right.bar(x - 0.2, cycle, 0.4, label="cycle (scheduled)")
    prog = [rows[m].get("programmed_time_s") for m in modes]
    if any(p is not None for p in prog):
        right.bar(
            x + 0.2, [p if p is not None else np.nan for p in prog], 0.4, label="programmed (F)"
        )
    right.set_xticks(x, modes, rotation=15)
    right.set_ylabel("time (s)")
    right.legend(fontsize=8)
    right.set_title("cycle time")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path("--plot", path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path
