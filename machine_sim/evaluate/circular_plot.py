"""The ballbar's polar plot of the circular test (ISO 230-4): the radial deviation of the
simulated tip, magnified, drawn around the nominal circle, both directions overlaid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from machine_sim.errors import MachineSimError
from machine_sim.evaluate._polar import frame, save
from machine_sim.evaluate.circular_test import circular_test_of
from machine_sim.evaluate.results import RunResult
from machine_sim.scenario import CircularTestSpec

__all__ = ["circular_plot"]

# Without a magnification the largest deviation is drawn at this fraction of the radius.
_AUTO_FRACTION = 0.2
_COLOURS = {"ccw": "tab:blue", "cw": "tab:red"}
_NAMES = {"ccw": "counter-clockwise", "cw": "clockwise"}


def circular_plot(
    result: RunResult, spec: CircularTestSpec, path: Path, *, option: str = "--test-plot"
) -> Path:
    """Write the polar plot of ``result``'s circular test as a PNG at ``path`` (atomically)."""
    runs = circular_test_of(result, spec)
    if not runs:
        raise MachineSimError("[circular_test]: the run never follows the circle at its feed")
    import matplotlib  # noqa: PLC0415  (only when a plot is asked for)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.projections.polar import PolarAxes  # noqa: PLC0415

    largest = max(float(np.max(np.abs(r["dr_mm"]))) for r in runs.values())
    magnification = spec.magnification or (
        _AUTO_FRACTION * spec.radius_mm / largest if largest > 0 else 1.0
    )
    fig = plt.figure(figsize=(7, 7.6))
    ax: PolarAxes = fig.add_subplot(projection="polar")  # type: ignore[assignment]
    ring = np.linspace(0.0, 2.0 * np.pi, 721)
    ax.plot(ring, np.full_like(ring, spec.radius_mm), color="0.6", lw=0.8, ls="--")
    for name, run in runs.items():
        order = np.argsort(run["theta_rad"])
        ax.plot(
            run["theta_rad"][order],
            spec.radius_mm + magnification * run["dr_mm"][order],
            color=_COLOURS[name],
            lw=0.9,
            label=(
                f"{_NAMES[name]}: G {1e3 * run['circular_deviation_mm']:.1f} µm, ellipse "
                f"{1e3 * run['ellipse_amplitude_mm']:.1f} µm at {run['ellipse_axis_deg']:+.0f}°, "
                f"spike {1e3 * run['reversal_spike_max_mm']:.1f} µm"
            ),
        )
    outer_um = frame(ax, spec.radius_mm, _AUTO_FRACTION, magnification)
    ax.set_title(
        f"{result.scenario}: circular test, R {spec.radius_mm:g} mm in {spec.plane} at "
        f"{spec.feed_mm_min:g} mm/min\nradial deviation × {magnification:.3g}: the dashed "
        f"circle is R, the outer one R + {outer_um:.1f} µm",
        fontsize=10,
    )
    return save(fig, ax, path, option, -0.16)
