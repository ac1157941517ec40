"""The front of error against cycle time: which paths through the same part are worth running.

On a machine-stage sweep, each case is one point (cycle time, max |e_T|): what the path costs
and how far the simulated tip strays from the design surface. A case is on the *front* (the
Pareto set) when no other case on the same part (the same surface, machine and servo) is at
least as fast and at least as accurate, and strictly better in one of the two. `pareto_sets`
finds them; `plot_front` draws every case, one line per path kind through its n, and rings the
front.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["ERROR_KEY", "TIME_KEY", "pareto_sets", "plot_front"]

TIME_KEY = "cycle_time_s"
ERROR_KEY = "e_total_mm_max_abs"
# Cases on the same part: the front is among these.
_PART_KEYS = ("surface", "model", "structure", "feed_mm_min")


def _part(row: dict[str, Any]) -> tuple[Any, ...]:
    return tuple(row.get(k) for k in _PART_KEYS)


def _part_name(part: tuple[Any, ...]) -> str:
    return ", ".join(f"{k} {v}" for k, v in zip(_PART_KEYS, part, strict=True) if v is not None)


def _varied(rows: Sequence[dict[str, Any]]) -> str:
    """The parameter that tells a path kind's points apart: n if it varies, else the first
    swept parameter that is not the path kind or the part (a program's jerk_scale, say)."""
    from machine_sim.sweep.spec import PARAMETERS  # noqa: PLC0415

    skip = {"method", "order", "mode", "label", *_PART_KEYS}
    for key in ("n", *PARAMETERS):
        if key not in skip and len({str(r.get(key)) for r in rows}) > 1:
            return key
    return "n"


def _usable(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [
        r
        for r in rows
        if r.get("status") == "ok" and r.get(TIME_KEY) is not None and r.get(ERROR_KEY) is not None
    ]


def pareto_sets(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per part, the cases no other case dominates, fastest first: ``{"part", "cases"}`` with
    each case's id, label, n, cycle time and max |e_T|."""
    parts: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in _usable(rows):
        parts.setdefault(_part(r), []).append(r)
    out = []
    for part, group in parts.items():
        front = [
            r
            for r in group
            if not any(
                o[TIME_KEY] <= r[TIME_KEY]
                and o[ERROR_KEY] <= r[ERROR_KEY]
                and (o[TIME_KEY] < r[TIME_KEY] or o[ERROR_KEY] < r[ERROR_KEY])
                for o in group
            )
        ]
        key = _varied(group)
        cases = [
            {
                "case_id": r["case_id"],
                "label": r["label"],
                "n": r.get("n"),
                "point": f"{key} = {r.get(key)}",
                TIME_KEY: r[TIME_KEY],
                ERROR_KEY: r[ERROR_KEY],
            }
            for r in sorted(front, key=lambda r: r[TIME_KEY])
        ]
        out.append({"part": _part_name(part), "cases": cases})
    return sorted(out, key=lambda f: f["part"])


def markdown_front(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The summary's section: per part, the front's cases."""
    sets = pareto_sets(rows)
    if not sets:
        return []
    lines = ["", "## Front: cases no other is both faster and more accurate than", ""]
    for f in sets:
        lines += [f"**{f['part']}**", "", "| case | path | at | cycle s | max \\|e_T\\| mm |"]
        lines.append("|---|---|---|---:|---:|")
        lines += [
            f"| {c['case_id']} | {c['label']} | {c['point']} | {c[TIME_KEY]:.2f} "
            f"| {c[ERROR_KEY]:.4f} |"
            for c in f["cases"]
        ]
        lines.append("")
    return lines


def plot_front(sweep: Any, rows: Sequence[dict[str, Any]], path: Path) -> Path | None:
    """max |e_T| (top) and max |e_I| (bottom) against cycle time, a column per part, a line per
    path kind through its n (labelled), the front (on e_T) ringed. None (nothing written)
    unless the sweep is on the machine stage and varies the path kind (``method``)."""
    usable = _usable(rows)
    if sweep.stage != "machine" or len({r["label"] for r in usable}) < 2:
        return None
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.ticker import LogFormatter  # noqa: PLC0415

    parts: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in usable:
        parts.setdefault(_part(r), []).append(r)
    on_front = {c["case_id"] for f in pareto_sets(usable) for c in f["cases"]}
    labels = sorted({r["label"] for r in usable})
    metrics = ((ERROR_KEY, "max |e_T| (µm)"), ("e_interp_mm_max_abs", "max |e_I| (µm)"))
    ordered = sorted(parts.items(), key=lambda p: str(p[0]))
    fig, axes = plt.subplots(
        len(metrics), len(parts), figsize=(6.2 * len(parts), 4.2 * len(metrics)), squeeze=False
    )
    for col, (part, group) in enumerate(ordered):
        varied = _varied(group)
        for row, (key, ylabel) in enumerate(metrics):
            ax = axes[row, col]
            for i, label in enumerate(labels):
                pts = sorted(
                    (r[TIME_KEY], 1e3 * r[key], r.get(varied), r["case_id"])
                    for r in group
                    if r["label"] == label and r.get(key) is not None
                )
                if not pts:
                    continue
                xs, ys = [p[0] for p in pts], [p[1] for p in pts]
                ax.plot(xs, ys, marker="o", color=f"C{i}", label=label)
                for x, y, value, cid in pts:
                    ax.annotate(
                        f"{'n' if varied == 'n' else varied}={value}",
                        (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7,
                    )  # fmt: skip
                    if row == 0 and cid in on_front:
                        ax.plot(x, y, marker="o", ms=13, mfc="none", mec="k", mew=1.2)
            ax.set_yscale("log")
            # Plain numbers (0.5, 1, 2, 5 µm) on the same ticks as 10^k would be: the
            # default labels are mathtext, whose parsing was a third of the plot's time.
            ax.yaxis.set_major_formatter(LogFormatter())
            ax.yaxis.set_minor_formatter(
                LogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5))
            )
            ax.set_xlabel("cycle time (s)")
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", alpha=0.3)
            if row == 0:
                ax.set_title(_part_name(part), fontsize=9)
                ax.legend(fontsize=8)
    fig.suptitle(f"{sweep.name}: error against cycle time (ringed: the front)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
