"""``convergence.png``: a sweep's error against n on log-log axes, one line a group; and
``servo.png`` for a sweep of the controller's parameters.

matplotlib only (the Agg backend, no display); the groups and their slopes come from
`machine_sim.sweep.summary.convergence_groups`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from machine_sim.sweep.spec import PARAMETERS, SERVO_PARAMETERS
from machine_sim.sweep.summary import MEASURE, format_p

if TYPE_CHECKING:
    from machine_sim.sweep.spec import Sweep

__all__ = ["plot_convergence", "plot_servo"]

_MARKERS = {"ci": "o", "mi": "s", "axis": "^"}
_STYLES = {"ci": "--", "mi": "-", "axis": ":"}


def _ylabel(sweep: Sweep, groups: list[dict[str, Any]]) -> str:
    """The measure, with the sampling mode when one mode holds for every geometry row."""
    _, ylabel = MEASURE[sweep.stage]
    if sweep.stage != "geometry":
        return ylabel
    samples = {g["params"].get("samples") for g in groups} - {None}
    if not samples:  # not swept: one mode for every row
        samples = {g["samples"] for g in groups}
    if len(samples) == 1:
        ylabel += f", {samples.pop()} sampling"
    return ylabel


def plot_convergence(sweep: Sweep, groups: list[dict[str, Any]], path: Path) -> Path:
    """Plot each group's error against n (and, on the machine stage, dotted, the
    interpolation error of the same cases) and save it at ``path``."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
    for i, g in enumerate(groups):
        method = g["method"]
        pts = [(n, e) for n, e in zip(g["n"], g["error_mm"], strict=True) if e and e > 0]
        if not pts:
            continue
        color = f"C{i % 10}"
        ax.loglog(
            [n for n, _ in pts],
            [e for _, e in pts],
            marker=_MARKERS.get(method, "o"),
            linestyle=_STYLES.get(method, "-"),
            color=color,
            label=f"{g['label']}: p = {format_p(g['p'])}",
        )
        if sweep.stage == "machine":  # the interpolation's share, to see where the machine limits
            ei = [(n, e) for n, e in zip(g["n"], g["e_interp_mm_range"], strict=True) if e]
            ax.loglog(*zip(*ei, strict=True), linestyle=":", color=color, alpha=0.6, linewidth=1)
    ax.set_xlabel("n (pieces per grid line)")
    ns = sorted({n for g in groups for n in g["n"]})
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.minorticks_off()
    ax.grid(True, which="major", alpha=0.3)
    ax.set_ylabel(_ylabel(sweep, groups))
    title = f"{sweep.name}: error ∝ $n^{{-p}}$, p fitted by least squares on log-log"
    if sweep.stage == "machine":
        title += "\n(dotted: the interpolation error of the same case)"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_servo(sweep: Sweep, rows: Sequence[dict[str, Any]], path: Path) -> Path | None:
    """Against the first swept servo parameter (`SERVO_PARAMETERS` with more than one value):
    the servo error e_S (its largest |value|) and, where the base has a [circular_test], the
    circular deviation, one line per combination of the other parameters. None (nothing
    written) when the sweep varies no servo parameter."""
    ok = [r for r in rows if r.get("status") == "ok"]
    swept = [k for k in SERVO_PARAMETERS if len({r.get(k) for r in ok}) > 1]
    if not swept:
        return None
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    x_key = swept[0]
    others = [k for k in PARAMETERS if k != x_key and len({str(r.get(k)) for r in ok}) > 1]
    metrics = [("e_servo_mm_max_abs", "servo error e_S, largest |e| (µm)")]
    if any(r.get("circular_deviation_mm") is not None for r in ok):
        metrics.append(("circular_deviation_mm", "circular deviation (µm)"))
    fig, axes = plt.subplots(len(metrics), 1, figsize=(7.5, 3.2 * len(metrics)), squeeze=False)
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in ok:
        label = ", ".join(f"{k} = {r.get(k)}" for k in others) or r["label"]
        groups.setdefault(label, []).append(r)
    for ax, (key, ylabel) in zip(axes[:, 0], metrics, strict=True):
        for i, (label, group) in enumerate(sorted(groups.items())):
            pts = sorted((r[x_key], r[key]) for r in group if r.get(key) is not None)
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.plot(xs, [1e3 * y for y in ys], marker="o", color=f"C{i % 10}", label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(f"[servo] {x_key}")
    axes[0, 0].set_title(f"{sweep.name}: the servo against {x_key}", fontsize=10)
    if len(groups) > 1:
        axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
