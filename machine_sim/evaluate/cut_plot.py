"""``--surface-plot PNG``: the machined surface's deviation as a CMM colour report.

One panel per swept stage (commanded, jerk-limited, simulated), the part seen from above
(workpiece x, y), each needle coloured by the material height left on it along the design
normal: red excess (+), blue gouge (−), white on size, on one diverging scale in µm shared by
every panel; grey where the cutter never reached (uncut stock). The title names the cutter
and each panel its gouge, excess and scallop. With all three stages, a last panel shows the
servo's part of the surface error (simulated − reference), on its own scale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from machine_sim.evaluate.cut import CutResult
from machine_sim.evaluate.cut_outputs import deviation_limit_mm, mesh_faces
from machine_sim.evaluate.outputs import atomic_path

__all__ = ["surface_plot"]

_TITLES = {"cmd": "commanded path", "ref": "jerk-limited (ruckig)", "sim": "simulated machine"}


_UNCUT = (0.63, 0.63, 0.63)  # the grey of the uncut stock, as in the PLY and the recording


def surface_plot(cut: CutResult, path: str | Path, *, option: str = "--surface-plot") -> Path:
    """Write the deviation map of every stage of ``cut`` to ``path`` (PNG), atomically."""
    import matplotlib  # noqa: PLC0415  (only for the figure)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.colors import TwoSlopeNorm  # noqa: PLC0415

    needles = cut.needles
    shape = needles.grid_shape
    top = needles.above_mm
    limit_um = 1e3 * deviation_limit_mm(cut)
    split = cut.split()
    panels = [*cut.stages] + (["servo"] if split else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels) + 1.0, 4.8), squeeze=False)
    x, y = needles.base_mm[:, 0], needles.base_mm[:, 1]
    cmap = matplotlib.colormaps["RdBu_r"]
    faces = mesh_faces(shape) if shape else None
    for ax, panel in zip(axes[0], panels, strict=True):
        if panel == "servo":
            part = cut.stages["sim"].height_mm - cut.stages["ref"].height_mm
            mask = cut.cut_mask("ref", "sim")
            scale = max(float(np.abs(part[mask]).max(initial=0.0)) * 1e3, 1e-3)
            title = "servo part: simulated - reference"
        else:
            stage = cut.stages[panel]
            part, mask, scale = stage.height_mm, stage.height_mm < top, limit_um
            d = stage.deviation
            title = (
                f"{_TITLES.get(panel, panel)}\ngouge {1e3 * d.max_gouge_mm:.1f}, excess "
                f"{1e3 * d.max_excess_mm:.1f}, scallop {1e3 * d.scallop_max_mm:.1f} µm"
            )
        norm = TwoSlopeNorm(vcenter=0.0, vmin=-scale, vmax=scale)
        ax.set_facecolor(_UNCUT)
        if faces is not None:
            # The needle grid's triangles on the part seen from above, each coloured by its
            # corners' mean deviation; a triangle with an uncut corner left out (grey).
            keep = mask[faces].all(axis=1)
            image = ax.tripcolor(
                x, y, faces[keep], facecolors=1e3 * part[faces[keep]].mean(axis=1),
                cmap=cmap, norm=norm, edgecolors="none",
            )  # fmt: skip
        else:
            image = ax.scatter(x[mask], y[mask], c=1e3 * part[mask], s=2.0, cmap=cmap, norm=norm)
        fig.colorbar(image, ax=ax, shrink=0.85, label="deviation along the normal, µm")
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("x mm (workpiece)")
    axes[0][0].set_ylabel("y mm (workpiece)")
    fig.suptitle(
        f"machined surface, {cut.cutter.label}: + excess (red), - gouge (blue), grey uncut; "
        f"needles {cut.resolution_mm:g} mm",
        fontsize=10,
    )
    fig.tight_layout()
    with atomic_path(option, path) as temporary:
        fig.savefig(temporary, dpi=110, format="png")
    plt.close(fig)
    return Path(path)
