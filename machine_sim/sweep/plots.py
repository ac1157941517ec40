"""The end of a sweep: convergence slopes, ``convergence.png``, ``summary.md``, ``summary.json``.

The convergence order p of a method is the slope of ``error ∝ n^-p`` fitted by least squares
to (log n, log error) over the sweep's n. The error is the range (max − plus max +, as in the
paper's Tables 4 and 6) of the interpolation error on the geometry stage, and of the total
error (simulated tool point against the design surface) on the machine stage.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from machine_sim.sweep.sweep import Sweep

__all__ = ["convergence_groups", "write_summary"]

MEASURE = {
    "geometry": ("e_interp_mm_range", "range of the interpolation error e_I (mm)"),
    "machine": ("e_total_mm_range", "range of the total error e_T (mm)"),
}


def convergence_groups(stage: str, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows grouped by everything but n, each group with its errors against n and its slope:
    ``p`` fitted over every n, ``p_last`` between the two largest n (the asymptotic order)."""
    from machine_sim.sweep.sweep import AXES, fit_slope  # noqa: PLC0415

    key, _ = MEASURE[stage]
    ok = [r for r in rows if r.get("status") == "ok"]
    others = [k for k in AXES if k != "n" and len({_hashable(r.get(k)) for r in ok}) > 1]
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in ok:
        groups.setdefault(tuple(_hashable(r.get(k)) for k in others), []).append(r)
    out = []
    for members in groups.values():
        members.sort(key=lambda r: r["n"])
        first = members[0]
        extra = [f"{k} {first[k]}" for k in others if k not in ("method", "order")]
        label = ", ".join([first["label"], *extra])
        ns = [r["n"] for r in members]
        errs = [r.get(key) for r in members]
        out.append(
            {
                "label": label,
                "method": first["method"],
                "params": {k: first[k] for k in others},
                "n": ns,
                "error_mm": errs,
                "p": fit_slope(ns, errs),
                "p_last": fit_slope(ns[-2:], errs[-2:]) if len(ns) >= 2 else None,
                "e_interp_mm_range": [r.get("e_interp_mm_range") for r in members],
                "samples": first.get("samples"),
            }
        )
    out.sort(key=lambda g: (g["params"].get("method", ""), g["params"].get("order", 0), g["label"]))
    return out


def _hashable(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _p_text(p: float | None) -> str:
    return "n/a" if p is None else f"{p:.2f}"


def plot_convergence(sweep: Sweep, groups: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    _, ylabel = MEASURE[sweep.stage]
    markers = {"ci": "o", "mi": "s", "axis": "^"}
    styles = {"ci": "--", "mi": "-", "axis": ":"}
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
            marker=markers.get(method, "o"),
            linestyle=styles.get(method, "-"),
            color=color,
            label=f"{g['label']}: p = {_p_text(g['p'])}",
        )
        if sweep.stage == "machine":  # the interpolation's share, to see where the machine limits
            ei = [(n, e) for n, e in zip(g["n"], g["e_interp_mm_range"], strict=True) if e]
            ax.loglog(*zip(*ei, strict=True), linestyle=":", color=color, alpha=0.6, linewidth=1)
    ax.set_xlabel("n (pieces per grid line)")
    ns = sorted({n for g in groups for n in g["n"]})
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.minorticks_off()
    ax.grid(True, which="major", alpha=0.3)
    title = f"{sweep.name}: error ∝ $n^{{-p}}$, p fitted by least squares on log-log"
    samples = {g["params"].get("samples") for g in groups} - {None}
    if sweep.stage == "geometry" and not samples:  # not swept: one mode for every row
        samples = {g["samples"] for g in groups}
    if sweep.stage == "geometry" and len(samples) == 1:
        ylabel += f", {samples.pop()} sampling"
    ax.set_ylabel(ylabel)
    if sweep.stage == "machine":
        title += "\n(dotted: the interpolation error of the same case)"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="lower left")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _markdown(sweep: Sweep, rows: list[dict[str, Any]], groups: list[dict[str, Any]]) -> str:
    key, what = MEASURE[sweep.stage]
    ok = [r for r in rows if r.get("status") == "ok"]
    failed = [r for r in rows if r.get("status") != "ok"]
    lines = [
        f"# Sweep {sweep.name}",
        "",
        sweep.description,
        "",
        f"- file: `{sweep.path}`; base scenario `{sweep.base.name}`; stage `{sweep.stage}`",
        f"- axes: {', '.join(f'{k} = {v}' for k, v in sweep.axes.items())}",
        f"- {len(sweep.cases)} cases: {len(ok)} ok, {len(failed)} failed, "
        f"{len(sweep.cases) - len(rows)} not run; {len(sweep.skipped)} combinations skipped",
        "",
        f"## Convergence: {what} against n",
        "",
        "p: least-squares slope of error ∝ n^-p over every n; p (last): between the two largest n.",
        "",
    ]
    ns = sorted({n for g in groups for n in g["n"]})
    lines.append("| method | p | p (last) | " + " | ".join(f"n = {n}" for n in ns) + " |")
    lines.append("|---|---:|---:|" + "---:|" * len(ns))
    for g in groups:
        by_n = dict(zip(g["n"], g["error_mm"], strict=True))
        cells = [f"{by_n[n]:.3e}" if by_n.get(n) is not None else "" for n in ns]
        lines.append(
            f"| {g['label']} | {_p_text(g['p'])} | {_p_text(g['p_last'])} | "
            + " | ".join(cells)
            + " |"
        )
    if sweep.stage == "machine" and ok:
        lines += [
            "",
            "## Cases (ranges in mm, cycle time in s)",
            "",
            "| case | method | n | feed mm/min | e_I | e_J | e_S | e_T | orient. deg | cycle |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in sorted(ok, key=lambda r: (r["label"], r["n"], r["feed_mm_min"])):
            lines.append(
                f"| {r['case_id']} | {r['label']} | {r['n']} | {r['feed_mm_min']:g} | "
                + " | ".join(
                    f"{r[f'{s}_range']:.4f}"
                    for s in ("e_interp_mm", "e_jerk_mm", "e_servo_mm", "e_total_mm")
                )
                + f" | {r['e_orient_deg_range']:.4f} | {r['cycle_time_s']:.2f} |"
            )
    if failed:
        lines += ["", "## Failed cases", ""]
        for r in failed:
            first = str(r.get("error") or "").splitlines()[:1]
            lines.append(f"- `{r['case_id']}` {r['label']} n = {r['n']}: {''.join(first)}")
    if sweep.skipped:
        lines += ["", "## Skipped combinations", ""]
        for s in sweep.skipped:
            params = ", ".join(f"{k} = {v!r}" for k, v in s["params"].items())
            lines.append(f"- {params}: {s['reason']}")
    lines.append("")
    _ = key
    return "\n".join(lines)


def write_summary(
    sweep: Sweep, rows: list[dict[str, Any]], out: Path
) -> tuple[list[dict[str, Any]], list[Path]]:
    """Write ``convergence.png``, ``summary.md`` and ``summary.json``; return the slopes."""
    groups = convergence_groups(sweep.stage, rows)
    png = plot_convergence(sweep, groups, out / "convergence.png")
    md = out / "summary.md"
    md.write_text(_markdown(sweep, rows, groups), encoding="utf-8")
    js = out / "summary.json"
    key, what = MEASURE[sweep.stage]
    summary = {
        "sweep": sweep.name,
        "file": str(sweep.path),
        "base": str(sweep.base),
        "stage": sweep.stage,
        "axes": sweep.axes,
        "measure": {"column": key, "description": what},
        "cases": len(sweep.cases),
        "ok": sum(r.get("status") == "ok" for r in rows),
        "failed": [
            {
                "case_id": r["case_id"],
                "label": r.get("label"),
                "n": r.get("n"),
                "error": r.get("error"),
            }
            for r in rows
            if r.get("status") != "ok"
        ],
        "not_run": len(sweep.cases) - len(rows),
        "skipped": sweep.skipped,
        "slopes": groups,
    }
    js.write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return groups, [png, md, js]
