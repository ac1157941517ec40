"""The R-test's plot (ISO 10791-6): the tip's deviation in X, Y and Z from the held point
against the swept rotary angle, one line per sweep."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from machine_sim.errors import MachineSimError
from machine_sim.evaluate.outputs import atomic_path
from machine_sim.evaluate.r_test import r_test_of
from machine_sim.evaluate.results import RunResult
from machine_sim.scenario import RTestSpec

__all__ = ["r_test_plot"]


def r_test_plot(
    result: RunResult, spec: RTestSpec, path: Path, *, option: str = "--test-plot"
) -> Path:
    """Write the R-test plot of ``result`` as a PNG at ``path`` (atomically)."""
    figures = r_test_of(result, spec)
    if not figures["sweeps"]:
        raise MachineSimError("[r_test]: no rotary axis sweeps in this run")
    import matplotlib  # noqa: PLC0415  (only when a plot is asked for)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    deviation_um = 1e3 * figures["deviation_mm"]
    fig, rows = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    colours = plt.get_cmap("tab10")
    for k, sweep in enumerate(figures["sweeps"]):
        span = slice(sweep["first"], sweep["stop"])
        axis = result.axis_names.index(sweep["axis"])
        angle = np.degrees(result.axes_cmd.q[span, axis])
        label = (
            f"{sweep['axis']} {round(sweep['from_deg'])}° to {round(sweep['to_deg'])}° at "
            f"{sweep['speed_deg_min']:.0f} deg/min"
        )
        for row in range(3):
            rows[row].plot(
                angle, deviation_um[span, row], lw=0.9, color=colours(k % 10), label=label
            )
    for row, name in enumerate("XYZ"):
        rows[row].axhline(0.0, color="0.6", lw=0.6)
        rows[row].set_ylabel(f"{name} deviation (µm)")
    rows[-1].set_xlabel("swept rotary axis (deg)")
    rows[0].legend(fontsize=7, loc="upper right")
    rows[0].set_title(
        f"{result.scenario}: R-test, tip held at {list(spec.point_mm)} mm (workpiece frame)",
        fontsize=10,
    )
    fig.tight_layout()
    with atomic_path(option, path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    return path
