"""What a worker runs for one case: plain data in (`Case.task`), one row out.

The worker rebuilds the scenario, the surface, the pieces and (on the machine stage) the MuJoCo
model itself, so a task pickles as a few kilobytes of dicts. Each row carries where and with
which code it ran: the host, the Python and package versions, and a hash of the source.
"""

from __future__ import annotations

import hashlib
import platform
import socket
import time
import traceback
from functools import cache
from importlib import metadata
from typing import Any, cast

from machine_sim._paths import REPO_ROOT
from machine_sim.geometry.toolpath import method_label
from machine_sim.scenario import Scenario, parse_scenario
from machine_sim.sweep.columns import SERIES, STATS, VERSIONED
from machine_sim.sweep.spec import surface_of

__all__ = ["case_label", "run_case"]


@cache
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in VERSIONED:
        try:
            out[f"v_{pkg}"] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[f"v_{pkg}"] = ""
    out["code_hash"] = _code_hash()
    return out


def _code_hash() -> str:
    """A hash of the source that computes a row (``machine_sim``, ``g4``, ``models``): the
    version number does not change between commits, this does."""
    root = REPO_ROOT
    h = hashlib.sha256()
    for sub, pattern in (("machine_sim", "*.py"), ("g4", "*.py"), ("models", "*")):
        for f in sorted((root / sub).rglob(pattern)):
            if f.is_file() and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _geometry(sc: Scenario) -> dict[str, Any]:
    from machine_sim.evaluate.metrics import interpolation_error  # noqa: PLC0415
    from machine_sim.geometry.toolpath import build_pieces  # noqa: PLC0415

    tp = sc.toolpath
    surface = surface_of(sc)
    pieces = build_pieces(
        surface.build(),
        tp.n,
        tp.method,
        tp.order,
        direction=tp.direction,
        control=tp.quadratic_control,
        corner_tolerance=(sc.machine.corner_tolerance_mm, sc.machine.corner_axis_tolerance_deg),
    )
    st = interpolation_error(pieces, tp.samples, clamp=surface.clamp).stats
    stats = {**st.as_dict(), "max_abs": max(st.max_neg, st.max_pos)}
    return {"label": pieces.label, **{f"e_interp_mm_{k}": stats[k] for k in STATS}}


def _machine(sc: Scenario) -> dict[str, Any]:
    from machine_sim.run import run_scenario  # noqa: PLC0415

    report = cast(dict[str, Any], run_scenario(sc, progress=False).report)
    row: dict[str, Any] = {
        "label": report["method"],
        "cycle_time_s": report["cycle_time_s"],
        "cutting_time_s": report["cutting_time_s"],
        "circular_deviation_mm": None,
    }
    test = report.get("circular_test")
    if test:  # the ballbar's figure, the worse direction
        row["circular_deviation_mm"] = max(
            test[d]["circular_deviation_mm"] for d in ("ccw", "cw") if d in test
        )
    for series in SERIES:
        for k in STATS:
            # None where the scenario has no such error (no design surface: no e_I).
            row[f"{series}_{k}"] = (report["errors"].get(series) or {}).get(k)
    return row


def case_label(method: str, order: int) -> str:
    """The method's name in tables and plots: "linear MI", "quadratic CI", "linear axis"."""
    return "linear axis" if method == "axis" else method_label(method, order)


def run_case(task: dict[str, Any]) -> dict[str, Any]:
    """Run one case in a worker and return its row. An `Exception` becomes a row with
    ``status = "error"``; KeyboardInterrupt and SystemExit pass through to the parent."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {
        "case_id": task["case_id"],
        "sweep": task["sweep"],
        "stage": task["stage"],
        **task["params"],
        "label": case_label(task["params"]["method"], task["params"]["order"]),
    }
    try:
        sc = parse_scenario(task["scenario"], where=task["where"])
        row |= _geometry(sc) if task["stage"] == "geometry" else _machine(sc)
        row["status"] = "ok"
    except Exception as exc:
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc()
    row["wall_s"] = time.perf_counter() - t0
    row["host"] = socket.gethostname()
    row |= _versions()
    return row
