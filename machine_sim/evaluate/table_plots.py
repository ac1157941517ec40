"""Figures, written as PNG with matplotlib (Agg backend, no display needed).

* `error_plot`: like Figures 12 and 14 of the paper. Each grid line is drawn in parameter space
  and displaced across itself by its interpolation error, scaled ×10 for n = 5 and ×100 for
  n = 10 (§6); one panel per method and n.
* `grid_picture`: like Figure 10, the precision points and poses (frames) on the patch.

Each file is written atomically (`machine_sim.evaluate.outputs.atomic_path`): whole or not at
all; a path that cannot be written is an `OutputPathError` naming ``--plots``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib as mpl

mpl.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from machine_sim.evaluate.outputs import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from machine_sim.geometry.toolpath import Pieces
    from machine_sim.table import TableRow

__all__ = ["error_plot", "grid_picture", "paper_scale"]

_OPTION = "--plots"  # the option of `machine-sim table` that names the figures' directory


def paper_scale(n: int) -> float:
    """The paper's display scale of the error: ×10 for n = 5, ×100 for n = 10 (§6); for other
    n, the same rule continued (×10 per halving of the grid spacing, roughly ∝ n^3.3)."""
    return {5: 10.0, 10: 100.0}.get(n, 10.0 * (n / 5.0) ** np.log2(10.0))


def _save(fig: Figure, path: Path) -> Path:
    """Write the figure as PNG, atomically (whole or not at all), and close it."""
    try:
        with atomic_path(_OPTION, path) as temporary:
            fig.savefig(temporary, format="png", dpi=110)
    finally:
        plt.close(fig)
    return path


def _draw_lines(ax: plt.Axes, row: TableRow) -> None:
    pieces = row.pieces
    err = row.error
    n = pieces.lines.n
    scale = paper_scale(n)
    s = pieces.line_s(err.t)  # (n, S)
    for line in range(len(pieces.lines.along)):
        along = pieces.lines.along[line]
        level = pieces.lines.level[line]
        d = err.signed_mm[line]  # (n, S)
        for j in range(n):
            x = s[j]
            off = level + scale * d[j]
            if along == "u":
                ax.plot(x, off, color="tab:blue", lw=0.8)
            else:
                ax.plot(off, x, color="tab:red", lw=0.8)
    ax.set_xlim(-0.1, 1.1)
    ax.set_ylim(-0.1, 1.1)
    ax.set_aspect("equal")
    ax.set_title(f"{row.method}, n = {n} (×{scale:g})", fontsize=9)
    ax.set_xlabel("u")
    ax.set_ylabel("v")
    ax.grid(alpha=0.3)


def error_plot(rows: list[TableRow], path: Path, title: str) -> Path:
    """Figure 12/14-style error plots for the rows of one surface; returns the PNG path."""
    ns = sorted({r.n for r in rows})
    methods = list(dict.fromkeys(r.method for r in rows))
    fig, axes = plt.subplots(
        len(ns), len(methods), figsize=(3.2 * len(methods), 3.4 * len(ns)), squeeze=False
    )
    by_key = {(r.n, r.method): r for r in rows}
    for i, n in enumerate(ns):
        for j, m in enumerate(methods):
            row = by_key.get((n, m))
            if row is None:
                axes[i, j].axis("off")
                continue
            _draw_lines(axes[i, j], row)
    fig.suptitle(
        f"{title}: grid lines displaced by their interpolation error "
        "(blue: lines of constant v, red: lines of constant u)",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, path)


def grid_picture(pieces: Pieces, path: Path, title: str, frame_mm: float | None = None) -> Path:
    """Figure 10: the patch, the precision points (dots) and poses (x red, y green, z blue)."""
    surf = pieces.surface
    uu, vv = np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41))
    r = surf.position(uu, vv)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(r[..., 0], r[..., 1], r[..., 2], alpha=0.35, color="0.7", linewidth=0)
    n = pieces.lines.n
    levels = np.arange(n + 1) / n
    gu, gv = np.meshgrid(levels, levels)
    pts = surf.position(gu, gv)
    ax.scatter(pts[..., 0].ravel(), pts[..., 1].ravel(), pts[..., 2].ravel(), color="k", s=8)
    import g4  # noqa: PLC0415

    r_, r_u, _ = surf.derivatives(gu, gv)
    poses = g4.from_frame(r_, r_u, surf.normal(gu, gv)).as_matrix()
    size = frame_mm or 0.08 * float(np.ptp(r[..., :2]))
    for axis, color in ((0, "r"), (1, "g"), (2, "b")):
        o = poses[..., :3, 3].reshape(-1, 3)
        d = poses[..., :3, axis].reshape(-1, 3) * size
        ax.quiver(o[:, 0], o[:, 1], o[:, 2], d[:, 0], d[:, 1], d[:, 2], color=color, lw=0.8)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.set_title(title)
    ax.set_box_aspect(tuple(np.ptp(r.reshape(-1, 3), axis=0) + 1e-9))
    return _save(fig, path)
