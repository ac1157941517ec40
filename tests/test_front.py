"""The front of error against cycle time (`machine_sim.sweep.front`): the Pareto set per part,
its summary section and its plot, on rows built here; and a machine-stage sweep through the
spline and linear MI that writes front.png."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from machine_sim.sweep.front import markdown_front, pareto_sets, plot_front


def _row(case: str, label: str, n: int, cycle: float, error: float, surface: str = "bicubic"):
    return {
        "case_id": case,
        "status": "ok",
        "label": label,
        "n": n,
        "surface": surface,
        "model": "trunnion_ac",
        "structure": "ideal",
        "feed_mm_min": 3000.0,
        "cycle_time_s": cycle,
        "e_total_mm_max_abs": error,
        "e_interp_mm_max_abs": error / 2,
    }


def test_the_front_is_the_set_no_case_dominates_on_each_part() -> None:
    rows = [
        _row("a", "linear MI", 5, 16.0, 0.020),
        _row("b", "linear MI", 7, 24.0, 0.019),
        _row("c", "C² spline MI", 4, 10.0, 0.021),
        _row("d", "C² spline MI", 5, 13.0, 0.022),  # c is faster and more accurate
        _row("e", "linear axis", 5, 17.0, 0.700),  # a dominates it
        _row("f", "linear MI", 5, 30.0, 0.001, surface="biquadratic"),  # another part
    ]
    sets = {f["part"].split(",")[0]: [c["case_id"] for c in f["cases"]] for f in pareto_sets(rows)}
    assert sets == {"surface bicubic": ["c", "a", "b"], "surface biquadratic": ["f"]}
    text = "\n".join(markdown_front(rows))
    assert "| c | C² spline MI | n = 4 | 10.00 | 0.0210 |" in text and "| d |" not in text


def test_a_tie_is_on_the_front_and_a_failed_case_is_not() -> None:
    rows = [_row("a", "linear MI", 5, 10.0, 0.02), _row("b", "C² spline MI", 5, 10.0, 0.02)]
    rows.append({**_row("c", "linear MI", 4, 1.0, 0.001), "status": "failed"})
    (front,) = pareto_sets(rows)
    assert {c["case_id"] for c in front["cases"]} == {"a", "b"}


def test_the_plot_needs_two_path_kinds_on_the_machine_stage(tmp_path: Path) -> None:
    rng = np.random.default_rng(14)
    rows = [
        _row(f"{label}{n}", label, n, float(rng.uniform(5, 40)), float(rng.uniform(1e-3, 1e-1)))
        for label in ("linear MI", "C² spline MI")
        for n in (4, 5, 7)
    ]
    machine = SimpleNamespace(name="t", stage="machine")
    path = plot_front(machine, rows, tmp_path / "front.png")
    assert path is not None and path.stat().st_size > 10_000
    one_kind = [r for r in rows if r["label"] == "linear MI"]
    assert plot_front(machine, one_kind, tmp_path / "none.png") is None
    assert plot_front(SimpleNamespace(name="t", stage="geometry"), rows, tmp_path / "g.png") is None


def test_a_machine_sweep_over_path_kinds_writes_the_front(tmp_path: Path) -> None:
    """Linear MI and the spline at n = 4 on the bicubic patch, on the machine: front.png and a
    front section in the summary; the spline's cycle is the shorter (measured 10.4 s against
    12.4 s) and no worse on max |e_T| than 1.05 times linear MI's."""
    from machine_sim.sweep import run_sweep

    base = Path(__file__).parents[1] / "scenarios" / "machine_bicubic_mi.toml"
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'base = "{base}"\nstage = "machine"\n[parameters]\nmethod = ["mi", "spline"]\nn = [4]\n'
    )
    out = tmp_path / "out"
    result = run_sweep(sweep, out, workers=2, quiet=True, log=lambda _: None)
    assert result.ran == 2
    assert (out / "front.png").stat().st_size > 10_000
    assert "## Front" in (out / "summary.md").read_text()
    rows = {r["label"]: r for r in result.rows}
    spline, mi = rows["C² spline MI"], rows["linear MI"]
    assert spline["cycle_time_s"] < mi["cycle_time_s"]
    assert spline["e_total_mm_max_abs"] <= 1.05 * mi["e_total_mm_max_abs"]
