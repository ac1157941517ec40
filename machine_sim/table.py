"""Tables 4 and 6 of the paper, computed, and the same table for any scenario (§6).

`compute_table` evaluates every (n, method) cell of a scenario's ``[table]`` and compares it
with the scenario's ``[[expect.cell]]`` rows (the paper's values, for the two paper scenarios).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from machine_sim._paths import SCENARIO_DIR
from machine_sim.errors import MachineSimError, ScenarioError
from machine_sim.evaluate.metrics import ErrorStats, InterpolationError, interpolation_error
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.geometry.toolpath import Pieces, build_pieces, parse_method_label
from machine_sim.scenario import Cell, Scenario

__all__ = [
    "SCENARIO_DIR",
    "TableRow",
    "compute_table",
    "format_table",
    "paper_scenarios",
    "summary_line",
]

PAPER_SCENARIOS = ("paper_biquadratic.toml", "paper_bicubic.toml")
_COLUMNS = ("max_neg", "max_pos", "range")


def paper_scenarios() -> list[Path]:
    paths = [SCENARIO_DIR / name for name in PAPER_SCENARIOS]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise ScenarioError(f"paper scenario files not found: {', '.join(missing)}")
    return paths


@dataclass(frozen=True)
class TableRow:
    """One row: ours, the paper's (if the scenario has it) and their agreement."""

    scenario: str
    surface: str
    method: str
    n: int
    ours: ErrorStats
    paper: Cell | None
    within: bool | None  # None when there is no paper value
    pieces: Pieces
    error: InterpolationError

    def rel_diff(self, column: str) -> float | None:
        if self.paper is None:
            return None
        ref = getattr(self.paper, column + "_mm")
        ours = getattr(self.ours, column)
        return (ours - ref) / ref if ref else (0.0 if ours == 0 else float("inf"))

    def tolerance_used(self, rtol: float, atol: float) -> float:
        """max over columns of |ours − paper| / (atol + rtol·paper): ≤ 1 is within tolerance."""
        if self.paper is None:
            return 0.0
        return max(
            abs(getattr(self.ours, c) - getattr(self.paper, c + "_mm"))
            / (atol + rtol * getattr(self.paper, c + "_mm"))
            for c in _COLUMNS
        )

    def as_json(self) -> dict[str, object]:
        row: dict[str, object] = {
            "scenario": self.scenario,
            "surface": self.surface,
            "method": self.method,
            "n": self.n,
            **{c: getattr(self.ours, c) for c in _COLUMNS},
            "rms": self.ours.rms,
            "paper": None,
        }
        if self.paper is not None:
            row["paper"] = {c: getattr(self.paper, c + "_mm") for c in _COLUMNS}
            row["rel_diff"] = {c: self.rel_diff(c) for c in _COLUMNS}
            row["within_tolerance"] = self.within
        return row


def _cell_ok(ours: ErrorStats, cell: Cell, rtol: float, atol: float) -> bool:
    return all(
        abs(getattr(ours, c) - getattr(cell, c + "_mm")) <= atol + rtol * getattr(cell, c + "_mm")
        for c in _COLUMNS
    )


def _row(
    scenario: Scenario, surface: BezierPatch, clamp: bool, n: int, label: str, samples: str
) -> TableRow:
    """One (n, method) cell: the pieces, their interpolation error, the expected values."""
    base = label.removesuffix(" (eq. 20)")
    method, order = parse_method_label(base)
    control = "solved" if label.endswith("(eq. 20)") else scenario.toolpath.quadratic_control
    pieces = build_pieces(
        surface,
        n,
        method,
        order,
        direction=scenario.toolpath.direction,
        control=control,  # type: ignore[arg-type]
        corner_tolerance=(
            scenario.machine.corner_tolerance_mm,
            scenario.machine.corner_axis_tolerance_deg,
        ),
    )
    err = interpolation_error(pieces, samples, clamp=clamp)  # type: ignore[arg-type]
    paper = {(c.method, c.n): c for c in scenario.expect.cell}
    cell = paper.get((label, n))
    within = None
    if cell is None and label.endswith("(eq. 20)"):
        # Shown against the paper's quadratic MI, which used eq. (19) directly: the difference
        # is what solving eq. (20) changes. Not an expectation.
        cell = paper.get((base, n))
    elif cell is not None:
        within = _cell_ok(err.stats, cell, scenario.expect.cell_rtol, scenario.expect.cell_atol_mm)
    return TableRow(
        scenario.name, surface.name, pieces.label, n, err.stats, cell, within, pieces, err
    )


def compute_table(scenario: Scenario, *, samples: str | None = None) -> list[TableRow]:
    """Every (n, method) cell of the scenario's ``[table]``, in the paper's row order."""
    if scenario.surface is None:
        raise ScenarioError(
            "a [motion] scenario has no surface to tabulate; `machine-sim run` it instead",
            context=(scenario.path,),
        )
    samples_mode = samples or scenario.toolpath.samples
    try:
        surface = scenario.surface.build()
        return [
            _row(scenario, surface, scenario.surface.clamp, n, label, samples_mode)
            for n in scenario.table.n
            for label in scenario.table.methods
        ]
    except MachineSimError as exc:
        raise exc.locate(scenario.path, "[surface]") from None


def summary_line(scenarios: list[Scenario], rows: list[TableRow]) -> str | None:
    """How many rows agree with their expected values, and the worst one's use of its
    tolerance; ``None`` when no row has an expected value."""
    by_name = {sc.name: sc for sc in scenarios}
    compared = [(r, by_name[r.scenario]) for r in rows if r.within is not None]
    if not compared:
        return None
    used = [
        (r.tolerance_used(sc.expect.cell_rtol, sc.expect.cell_atol_mm), r) for r, sc in compared
    ]
    worst_used, worst = max(used, key=lambda x: x[0])
    tolerances = sorted(
        {f"{sc.expect.cell_atol_mm:g} mm + {100 * sc.expect.cell_rtol:g} %" for _, sc in compared}
    )
    agree = sum(1 for r, _ in compared if r.within)
    return (
        f"{agree} of {len(compared)} rows agree with their expected values "
        f"({3 * len(compared)} cells, tolerance {' / '.join(tolerances)}); worst: "
        f"{worst.scenario} {worst.method} n={worst.n}, using {100 * worst_used:.0f}% of its "
        "tolerance"
    )


def format_table(title: str, rows: list[TableRow]) -> str:
    """The paper's layout: method, n, then max −, max +, range; each cell 'paper | ours | Δ'."""
    has_paper = any(r.paper is not None for r in rows)
    cell_w = 30 if has_paper else 13
    head = f"{'':<24}{'n':>3}  " + "".join(
        f"{name:<{cell_w}}" for name in ("Max - error", "Max + error", "Error range")
    )
    lines = [title, head]
    if has_paper:
        lines.append(
            f"{'':<29}" + "".join(f"{'paper | ours | rel. diff':<{cell_w}}" for _ in _COLUMNS)
        )
    for r in rows:
        cells = []
        for c in _COLUMNS:
            ours = getattr(r.ours, c)
            if r.paper is not None:
                ref = getattr(r.paper, c + "_mm")
                rd = r.rel_diff(c)
                rd_text = "n/a" if rd is None or abs(rd) == float("inf") else f"{100 * rd:+.2f}%"
                cells.append(f"{ref:.6f} | {ours:.6f} | {rd_text:>7}   ")
            elif has_paper:
                cells.append(f"{'':>8} | {ours:.6f} | {'':>7}   ")
            else:
                cells.append(f"{ours:.6f}  ")
        flag = (
            ("  vs quadratic MI" if r.paper is not None else "")
            if r.within is None
            else ("  ok" if r.within else "  DIFFERS")
        )
        lines.append(f"{r.method:<24}{r.n:>3}  " + "".join(cells) + flag)
    return "\n".join(lines)
