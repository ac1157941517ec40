"""The end of a sweep: convergence groups and slopes, ``summary.md`` and ``summary.json``.

The convergence order p of a method is the slope of ``error ∝ n^-p`` fitted by least squares
to (log n, log error) over the sweep's n. The error is the range (max − plus max +, as in the
paper's Tables 4 and 6) of the interpolation error on the geometry stage, and of the total
error (simulated tool point against the design surface) on the machine stage: `MEASURE`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from machine_sim.sweep.front import markdown_front, pareto_sets
from machine_sim.sweep.spec import PARAMETERS, Sweep

__all__ = ["MEASURE", "convergence_groups", "fit_slope", "format_p", "write_summary"]

# The column a stage's summary fits against n, and what it is.
MEASURE = {
    "geometry": ("e_interp_mm_range", "range of the interpolation error e_I (mm)"),
    "machine": ("e_total_mm_range", "range of the total error e_T (mm)"),
}


def fit_slope(n: Sequence[float], err: Sequence[float | None]) -> float | None:
    """The convergence order p of err ∝ n^-p: least squares on (log n, log err). None with
    fewer than two usable points (a zero or non-finite error has no logarithm)."""
    pts = [
        (a, b) for a, b in zip(n, err, strict=True) if b is not None and b > 0 and math.isfinite(b)
    ]
    if len({a for a, _ in pts}) < 2:
        return None
    xs = [math.log(a) for a, _ in pts]
    ys = [math.log(b) for _, b in pts]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True))
    return -sxy / sxx


def _hashable(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def convergence_groups(stage: str, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows grouped by everything but n, each group with its errors against n and its slope:
    ``p`` fitted over every n, ``p_last`` between the two largest n (the asymptotic order)."""
    key, _ = MEASURE[stage]
    ok = [r for r in rows if r.get("status") == "ok"]
    others = [k for k in PARAMETERS if k != "n" and len({_hashable(r.get(k)) for r in ok}) > 1]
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


def format_p(p: float | None) -> str:
    """A fitted order as printed in tables and legends: two decimals, or n/a."""
    return "n/a" if p is None else f"{p:.2f}"


def _first_line(text: object) -> str:
    return "".join(str(text or "").splitlines()[:1])


def _md_head(sweep: Sweep, rows: Sequence[dict[str, Any]], ok: int, failed: int) -> list[str]:
    _, what = MEASURE[sweep.stage]
    params = ", ".join(f"{k} = {list(v)}" for k, v in sweep.parameters.items())
    return [
        f"# Sweep {sweep.name}",
        "",
        sweep.description,
        "",
        f"- file: `{sweep.path}`; base scenario `{sweep.base.name}`; stage `{sweep.stage}`",
        f"- parameters: {params}",
        f"- {len(sweep.cases)} cases: {ok} ok, {failed} failed, "
        f"{len(sweep.cases) - len(rows)} not run; {len(sweep.skipped)} combinations skipped",
        "",
        f"## Convergence: {what} against n",
        "",
        "p: least-squares slope of error ∝ n^-p over every n; p (last): between the two largest n.",
        "",
    ]


def _md_slopes(groups: list[dict[str, Any]]) -> list[str]:
    ns = sorted({n for g in groups for n in g["n"]})
    lines = [
        "| method | p | p (last) | " + " | ".join(f"n = {n}" for n in ns) + " |",
        "|---|---:|---:|" + "---:|" * len(ns),
    ]
    for g in groups:
        by_n = dict(zip(g["n"], g["error_mm"], strict=True))
        cells = [f"{by_n[n]:.3e}" if by_n.get(n) is not None else "" for n in ns]
        lines.append(
            f"| {g['label']} | {format_p(g['p'])} | {format_p(g['p_last'])} | "
            + " | ".join(cells)
            + " |"
        )
    return lines


def _md_machine_cases(ok: list[dict[str, Any]]) -> list[str]:
    lines = [
        "",
        "## Cases (ranges in mm, cycle time in s)",
        "",
        "| case | machine | method | n | feed mm/min | e_I | e_J | e_S | e_T | orient. deg "
        "| cycle |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in sorted(ok, key=lambda r: (r["label"], r["n"], r["feed_mm_min"])):
        ranges = " | ".join(
            "n/a" if r.get(f"{s}_range") is None else f"{r[f'{s}_range']:.4f}"
            for s in ("e_interp_mm", "e_jerk_mm", "e_servo_mm", "e_total_mm")
        )
        machine = Path(str(r.get("model") or "trunnion_ac")).stem
        lines.append(
            f"| {r['case_id']} | {machine} | {r.get('surface') or ''} | {r['label']} | {r['n']}"
            f" | {r['feed_mm_min']:g}"
            f" | {ranges} | {r['e_orient_deg_range']:.4f} | {r['cycle_time_s']:.2f} |"
        )
    return lines


def _markdown(sweep: Sweep, rows: Sequence[dict[str, Any]], groups: list[dict[str, Any]]) -> str:
    ok = [r for r in rows if r.get("status") == "ok"]
    failed = [r for r in rows if r.get("status") != "ok"]
    lines = _md_head(sweep, rows, len(ok), len(failed)) + _md_slopes(groups)
    if sweep.stage == "machine" and ok:
        lines += _md_machine_cases(ok)
        lines += markdown_front(ok)
    if failed:
        lines += ["", "## Failed cases", ""]
        lines += [
            f"- `{r['case_id']}` {r['label']} n = {r['n']}: {_first_line(r.get('error'))}"
            for r in failed
        ]
    if sweep.skipped:
        lines += ["", "## Skipped combinations", ""]
        for s in sweep.skipped:
            params = ", ".join(f"{k} = {v!r}" for k, v in s["params"].items())
            lines.append(f"- {params}: {s['reason']}")
    lines.append("")
    return "\n".join(lines)


def _summary_json(
    sweep: Sweep, rows: Sequence[dict[str, Any]], groups: list[dict[str, Any]]
) -> dict[str, Any]:
    key, what = MEASURE[sweep.stage]
    return {
        "sweep": sweep.name,
        "file": str(sweep.path),
        "base": str(sweep.base),
        "stage": sweep.stage,
        "parameters": {k: list(v) for k, v in sweep.parameters.items()},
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
        "skipped": list(sweep.skipped),
        "slopes": groups,
        "front": pareto_sets(rows) if sweep.stage == "machine" else [],
    }


def write_summary(
    sweep: Sweep, rows: Sequence[dict[str, Any]], groups: list[dict[str, Any]], out: Path
) -> list[Path]:
    """Write ``summary.md`` and ``summary.json`` of ``rows`` and their `convergence_groups`;
    return the files written."""
    md = out / "summary.md"
    md.write_text(_markdown(sweep, rows, groups), encoding="utf-8")
    js = out / "summary.json"
    js.write_text(json.dumps(_summary_json(sweep, rows, groups), indent=2), encoding="utf-8")
    return [md, js]
