"""Warm the sweep's workers before they fork: one tiny case of the sweep's stage.

A worker's first case builds numba's typing context and loads each compiled kernel from its
cache: 0.5-1 s, against 0.05-0.7 s for a whole geometry case. Every worker paid it again, at
the same time as the others, so a 2-worker sweep spent it twice. The local pool's workers
(and a Dask ``LocalCluster``'s) fork from a forkserver, which preloads modules by importing
them; importing this one there runs a tiny case of the stage `STAGE_VARIABLE` names, so
every worker forked from it starts with the kernels loaded, once for all of them. It also
draws a small figure, so the workers that draw the summary's plots (`run_sweep`) start with
matplotlib imported and its fonts loaded (0.3 s and 0.1 s in a fresh process).

Warming only saves time: an exception here is ignored, and the case that meets the same
error in a worker reports it as usual. The variable is removed once read, so the workers (and
anything they start) do not warm again. A process's forkserver is started once, by its first
pool: a later sweep of another stage forks from the server its first one warmed.
"""

from __future__ import annotations

import os

from machine_sim._paths import SCENARIO_DIR
from machine_sim.sweep.pool import STAGE_VARIABLE

__all__ = ["STAGE_VARIABLE", "warm", "warmed_in"]

warmed_in: int | None = None
"""The process id `warm` ran in, if it ran: in a worker forked from the warmed forkserver it is
the server's, not the worker's own."""


def warm(stage: str) -> None:
    """Run a tiny case of ``stage`` ("geometry" or "machine"); anything else does nothing."""
    global warmed_in  # noqa: PLW0603 (what a test and a worker can ask)
    if stage not in ("geometry", "machine"):
        return
    from machine_sim.scenario import load_scenario  # noqa: PLC0415
    from machine_sim.sweep import worker  # noqa: PLC0415

    worker._versions()  # the source hash every row carries
    _warm_plots()
    if stage == "geometry":
        sc = load_scenario(SCENARIO_DIR / "paper_bicubic.toml")
        for method, order in (("mi", 3), ("ci", 2)):
            tp = sc.toolpath.model_copy(
                update={"n": 2, "method": method, "order": order, "samples": "dense"}
            )
            worker._geometry(sc.model_copy(update={"toolpath": tp}))
    else:
        sc = load_scenario(SCENARIO_DIR / "machine_bicubic_mi.toml")
        tp = sc.toolpath.model_copy(update={"n": 2})
        worker._machine(sc.model_copy(update={"toolpath": tp}))
    warmed_in = os.getpid()


def _warm_plots() -> None:
    """A figure with what the summary's plots have (log axes, labels, a legend, a mathtext
    title, an annotation), drawn to memory: pyplot imported, the text and math fonts found
    and loaded."""
    import io  # noqa: PLC0415

    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(2, 2), layout="constrained")
    ax.loglog([1, 2], [1, 10], marker="o", label="a")
    ax.annotate("n=1", (1, 1), fontsize=7)
    ax.set_xlabel("x")
    ax.set_title("$n^{-p}$", fontsize=9)
    ax.legend(fontsize=8)
    fig.savefig(io.BytesIO(), format="png", dpi=30)
    plt.close(fig)


try:  # only where the variable is set: the forkserver the sweep starts
    warm(os.environ.pop(STAGE_VARIABLE, ""))
except Exception:  # an optimisation: the worker meets any such error itself
    pass
