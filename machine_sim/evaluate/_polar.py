"""What the polar plots of the standard tests share: the frame around the nominal circle
(magnified deviations drawn about it) and the saving."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from machine_sim.evaluate.outputs import atomic_path

# The frame reaches this many times the largest deviation drawn (at `fraction` of R) beyond R.
_HEADROOM = 1.5


def frame(ax: Any, radius: float, fraction: float, magnification: float) -> float:
    """Set the polar axes' extent (R plus headroom, no radial ticks); the outer circle's
    distance from R in µm of deviation."""
    ax.set_rmax(radius * (1.0 + _HEADROOM * fraction))
    ax.set_rticks([])
    return 1e3 * _HEADROOM * fraction * radius / magnification


def save(fig: Any, ax: Any, path: Path, option: str, legend_y: float) -> Path:
    """The legend under the plot, then the PNG written atomically at ``path``."""
    import matplotlib.pyplot as plt  # noqa: PLC0415  (only when a plot is asked for)

    ax.legend(loc="lower center", bbox_to_anchor=(0.5, legend_y), fontsize=8, frameon=False)
    fig.tight_layout()
    with atomic_path(option, path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path
