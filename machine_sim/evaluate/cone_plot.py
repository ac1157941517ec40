"""The cone frustum's polar plot (NAS 979): the flank's deviation from the cone, magnified,
around the nominal circle, at the tip and at the top of the flank."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from machine_sim.errors import MachineSimError
from machine_sim.evaluate._polar import frame, save
from machine_sim.evaluate.cone_frustum import cone_frustum_of
from machine_sim.evaluate.results import RunResult
from machine_sim.scenario import ConeFrustumSpec

__all__ = ["cone_plot"]

# The largest deviation is drawn at this fraction of the radius.
_FRACTION = 0.2


def cone_plot(
    result: RunResult, spec: ConeFrustumSpec, path: Path, *, option: str = "--test-plot"
) -> Path:
    """Write the polar plot of ``result``'s cone frustum as a PNG at ``path`` (atomically)."""
    figures = cone_frustum_of(result, spec)
    if not figures:
        raise MachineSimError("[cone_frustum]: the run never turns around the cone")
    import matplotlib  # noqa: PLC0415  (only when a plot is asked for)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.projections.polar import PolarAxes  # noqa: PLC0415

    theta, deviation = figures["theta_rad"], figures["deviation_mm"]
    radius = spec.base_radius_mm
    largest = float(np.max(np.abs(deviation)))
    magnification = _FRACTION * radius / largest if largest > 0 else 1.0
    fig = plt.figure(figsize=(7, 7.6))
    ax: PolarAxes = fig.add_subplot(projection="polar")  # type: ignore[assignment]
    order = np.argsort(theta)
    ring = np.linspace(0.0, 2.0 * np.pi, 721)
    ax.plot(ring, np.full_like(ring, radius), color="0.6", lw=0.8, ls="--")
    for k, (name, colour) in enumerate((("tip", "tab:blue"), ("top", "tab:orange"))):
        c = figures[name]
        ax.plot(
            theta[order],
            radius + magnification * deviation[order, k],
            color=colour,
            lw=0.9,
            label=f"flank at the {name}: {1e3 * c['range_mm']:.1f} µm range",
        )
    outer_um = frame(ax, radius, _FRACTION, magnification)
    ax.set_title(
        f"{result.scenario}: cone frustum, {spec.half_angle_deg:g}° half-angle, "
        f"{result.method}\ndeviation from the cone × {magnification:.3g}: the dashed circle is "
        f"the cone, the outer one {outer_um:.1f} µm outside",
        fontsize=10,
    )
    return save(fig, ax, path, option, -0.14)
