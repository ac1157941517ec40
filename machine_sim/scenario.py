"""Scenario files: TOML, strict, units in the key names.

A scenario names a surface, a tool path over it and (for ``machine-sim run``) the machine
that follows it, plus the expectations a CI run checks. Every key is checked: an unknown key,
a value of the wrong type or outside its range is a `ScenarioError` that names the file, the
key, the value found and what was expected. See ``scenarios/*.toml`` for examples and the
README for the full format.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from machine_sim.errors import ScenarioError
from machine_sim.geometry.surfaces import PAPER_SURFACES, BezierPatch
from machine_sim.geometry.toolpath import ORDERS, parse_method_label

__all__ = ["Scenario", "load_scenario", "parse_scenario"]

PAPER_METHODS = ["linear CI", "linear MI", "quadratic CI", "quadratic MI"]
# [x, y, z] in mm: exactly three numbers.
Vec3 = Annotated[
    list[Annotated[float, Field(allow_inf_nan=False)]], Field(min_length=3, max_length=3)
]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class SurfaceSpec(_Strict):
    """``[surface]``: one of ``paper``, ``control_points_mm`` or ``control_points_h``."""

    paper: Literal["biquadratic", "bicubic"] | None = None
    control_points_mm: list[list[list[float]]] | None = None
    control_points_h: list[list[list[float]]] | None = None
    scale: float = Field(1.0, gt=0, description="uniform scale of the control points")
    clamp: bool = Field(False, description="nearest points on the trimmed patch only")

    def build(self) -> BezierPatch:
        given = [
            k
            for k in ("paper", "control_points_mm", "control_points_h")
            if getattr(self, k) is not None
        ]
        if len(given) != 1:
            raise ScenarioError(
                f"[surface] needs exactly one of paper, control_points_mm, control_points_h; "
                f"got {given or 'none'}"
            )
        name: str
        if self.paper is not None:
            h = PAPER_SURFACES[self.paper].to_homogeneous()
            name = self.paper
        elif self.control_points_mm is not None:
            h = BezierPatch.from_cartesian(np.array(self.control_points_mm)).to_homogeneous()
            name = "control_points_mm"
        else:
            h = BezierPatch.from_homogeneous(np.array(self.control_points_h)).to_homogeneous()
            name = "control_points_h"
        h[..., :3] *= self.scale
        return BezierPatch.from_homogeneous(h, name=name)


class ToolpathSpec(_Strict):
    """``[toolpath]``: the grid, the interpolation method and how errors are sampled."""

    n: int = Field(5, ge=1, le=200)
    method: Literal["ci", "mi", "axis"] = "mi"
    order: int = Field(2, ge=2, le=5)
    direction: Literal["u", "v", "both"] = "both"
    quadratic_control: Literal["additive", "solved"] = "additive"
    samples: Literal["paper", "dense"] = "paper"

    @field_validator("order")
    @classmethod
    def _order_for_method(cls, order: int, info: Any) -> int:
        method = info.data.get("method", "mi")
        valid = ORDERS.get(method, (2,))
        if order not in valid:
            raise ValueError(f"order {order} is not available for method {method!r}: {valid}")
        return order


class TableSpec(_Strict):
    """``[table]``: what ``machine-sim table`` computes for this scenario."""

    n: list[int] = Field(default_factory=lambda: [5, 10])
    methods: list[str] = Field(default_factory=lambda: list(PAPER_METHODS))

    @field_validator("n")
    @classmethod
    def _n_positive(cls, ns: list[int]) -> list[int]:
        if not ns or any(v < 1 for v in ns):
            raise ValueError("expected a non-empty list of whole numbers >= 1")
        return ns

    @field_validator("methods")
    @classmethod
    def _known_methods(cls, labels: list[str]) -> list[str]:
        if not labels:
            raise ValueError("expected a non-empty list of method names")
        for label in labels:
            base = label.removesuffix(" (eq. 20)")
            try:
                parse_method_label(base)
            except ScenarioError as exc:
                raise ValueError(str(exc)) from None
        return labels


class Cell(_Strict):
    """``[[expect.cell]]``: one row of the paper's Tables 4 and 6."""

    method: str
    n: int = Field(ge=1)
    max_neg_mm: float = Field(ge=0)
    max_pos_mm: float = Field(ge=0)
    range_mm: float = Field(ge=0)


class ExpectSpec(_Strict):
    """``[expect]``: thresholds that decide the exit code (0 hold, 1 one fails)."""

    cell: list[Cell] = Field(default_factory=list)
    cell_rtol: float = Field(0.002, ge=0, description="relative tolerance of a table cell")
    cell_atol_mm: float = Field(1e-6, ge=0, description="absolute tolerance of a table cell")
    max_interpolation_error_mm: float | None = Field(None, gt=0)
    max_jerk_error_mm: float | None = Field(None, gt=0)
    max_servo_error_mm: float | None = Field(None, gt=0)
    max_total_error_mm: float | None = Field(None, gt=0)
    max_orientation_error_deg: float | None = Field(None, gt=0)
    max_cycle_time_s: float | None = Field(None, gt=0)
    min_jerk_error_mm: float | None = Field(None, ge=0)
    min_interpolation_error_mm: float | None = Field(None, ge=0)


class LimitsSpec(_Strict):
    """``[machine.limits]``: scale the machine file's limits (1 = as given)."""

    velocity_scale: float = Field(1.0, gt=0)
    acceleration_scale: float = Field(1.0, gt=0)
    jerk_scale: float = Field(1.0, gt=0)


class MachineSpec(_Strict):
    """``[machine]``: the machine, the feed and where the part sits on the table."""

    model: str = "trunnion_ac"
    feed_mm_min: float = Field(3000.0, gt=0, le=120_000)
    servo_rate_hz: float = Field(1000.0, gt=0, le=20_000)
    feed_scheduling: bool = True
    corner_tolerance_mm: float = Field(
        0.02, gt=0, description="deviation allowed at the C0/C1 joints between pieces"
    )
    link: Literal["retract", "separate"] = "retract"
    retract_mm: float = Field(5.0, ge=0)
    part_offset_mm: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    limits: LimitsSpec = Field(default_factory=LimitsSpec)


class MotionSpec(_Strict):
    """``[motion]``: a §4 motion instead of a surface: poses in the paper's G4 notation."""

    poses: list[str]
    kind: Literal["slerp", "de_casteljau", "composed"] = "slerp"
    scale: float = Field(1.0, gt=0, description="mm per unit of the poses' translations")
    origin_mm: Vec3 = Field(default_factory=lambda: [0.0, 0.0, 0.0])


class Scenario(_Strict):
    """A whole scenario file: a ``[surface]`` with a ``[toolpath]`` over it, or a ``[motion]``."""

    name: str = ""
    description: str = ""
    surface: SurfaceSpec | None = None
    motion: MotionSpec | None = None
    toolpath: ToolpathSpec = Field(default_factory=ToolpathSpec)
    table: TableSpec = Field(default_factory=TableSpec)
    machine: MachineSpec = Field(default_factory=MachineSpec)
    expect: ExpectSpec = Field(default_factory=ExpectSpec)
    path: str = Field("", exclude=True)


def _format_value(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _explain(where: str, err: dict[str, Any]) -> str:
    loc = [str(p) for p in err["loc"]]
    # The key is the last name in the location; list indices after it are shown as key[i].
    names = [k for k, p in enumerate(loc) if not p.isdigit()]
    last = names[-1] if names else 0
    section = ".".join(p for p in loc[:last] if not p.isdigit())
    key = (loc[last] if loc else "?") + "".join(f"[{p}]" for p in loc[last + 1 :])
    head = f"[{section}] {key}" if section else key
    if err["type"] == "extra_forbidden":
        model = _model_at(loc[:last])
        valid = ", ".join(k for k in model.model_fields if k != "path") if model else "?"
        return f"{where}: {head}: unknown key (valid keys here: {valid})"
    if err["type"] == "missing":
        return f"{where}: {head}: missing (required)"
    msg = err["msg"].removeprefix("Value error, ")
    return f"{where}: {head} = {_format_value(err.get('input'))}: {msg}"


def _model_at(loc: list[str]) -> type[BaseModel] | None:
    model: type[BaseModel] | None = Scenario
    for part in loc:
        if model is None or part.isdigit():
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        args = getattr(ann, "__args__", ())
        candidates = [ann, *args]
        model = next(
            (c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None
        )
    return model


def parse_scenario(data: dict[str, Any], where: str = "<scenario>") -> Scenario:
    """Validate a scenario given as a dict (as read from TOML)."""
    try:
        scenario = Scenario.model_validate({**data, "path": where})
    except ValidationError as exc:
        lines = [_explain(where, dict(e)) for e in exc.errors()]
        raise ScenarioError("\n".join(lines)) from None
    if (scenario.surface is None) == (scenario.motion is None):
        raise ScenarioError(
            f"{where}: needs exactly one of [surface] (a tool path over a patch) or [motion] "
            "(a §4 motion given by its poses)"
        )
    if scenario.motion is not None:
        from machine_sim.geometry.paper_motions import build_motion  # noqa: PLC0415

        mo = scenario.motion
        build_motion(mo.poses, mo.kind, mo.scale, mo.origin_mm, where)
        return scenario
    try:
        scenario.surface.build()  # type: ignore[union-attr]
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    except Exception as exc:  # a SurfaceError from the patch checks
        raise ScenarioError(f"{where}: [surface] {exc}") from None
    for k, cell in enumerate(scenario.expect.cell):
        try:
            parse_method_label(cell.method.removesuffix(" (eq. 20)"))
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: [[expect.cell]] {k} method: {exc}") from None
        if cell.method not in scenario.table.methods or cell.n not in scenario.table.n:
            raise ScenarioError(
                f"{where}: [[expect.cell]] {k} (method = {cell.method!r}, n = {cell.n}) is not "
                f"computed: [table] has n = {scenario.table.n} and methods = "
                f"{scenario.table.methods}; an expectation nobody checks is an error"
            )
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; every problem is a `ScenarioError` naming the file."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{p}: no such scenario file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text: {exc}") from None
    scenario = parse_scenario(data, where=str(p))
    if not scenario.name:
        scenario = scenario.model_copy(update={"name": p.stem})
    return scenario
