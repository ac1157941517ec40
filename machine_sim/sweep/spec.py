"""The sweep file: its schema, `load_sweep`, and the cases it expands to.

A sweep file is TOML, as strict as a scenario file::

    name = "sweep_convergence"          # optional (default: the file's stem)
    description = "..."                 # optional
    base = "paper_bicubic.toml"         # a scenario file, relative to the sweep file
    stage = "geometry"                  # "geometry" (interpolation error only) or "machine"

    [parameters]                        # each key a non-empty list; the sweep is their product
    n = [3, 5, 7, 10, 14, 20]
    method = ["ci", "mi"]
    order = [2, 3, 4, 5]

    [set]                               # optional: fixed overrides, laid out as in a scenario
    toolpath.samples = "dense"

The parameters are the names in `PARAMETERS`. The file is checked by the `Strict` model
`SweepFile` (unknown keys, types, lists that are empty or repeat a value), then each value of
each parameter on its own by the scenario's own checks (`parse_scenario`), with an error that
names the sweep file and the parameter. Combinations that do not exist (CI of order 4, the
axis method on the geometry stage) are skipped with their reason, printed and written to
``summary.json``; every other problem is a `ScenarioError` that names the file and the key.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import AfterValidator, Field, field_validator

from machine_sim._validate import Finite, Strict, read_toml, validate
from machine_sim.errors import ScenarioError
from machine_sim.geometry.toolpath import ORDERS
from machine_sim.machine.servo_schema import ServoSpec
from machine_sim.scenario import Scenario, SurfaceSpec, load_scenario, parse_scenario

__all__ = [
    "PARAMETERS",
    "SERVO_PARAMETERS",
    "STAGES",
    "Case",
    "Parameters",
    "Sweep",
    "SweepFile",
    "case_id",
    "load_sweep",
    "skip_reason",
    "surface_of",
]

STAGES = ("geometry", "machine")
# Parameter name → where it lives in a scenario file.
PARAMETERS: dict[str, tuple[str, ...]] = {
    "surface": ("surface", "paper"),
    "n": ("toolpath", "n"),
    "method": ("toolpath", "method"),
    "order": ("toolpath", "order"),
    "direction": ("toolpath", "direction"),
    "quadratic_control": ("toolpath", "quadratic_control"),
    "samples": ("toolpath", "samples"),
    "model": ("machine", "model"),
    "feed_mm_min": ("machine", "feed_mm_min"),
    "feed_scheduling": ("machine", "feed_scheduling"),
    "servo_rate_hz": ("machine", "servo_rate_hz"),
    "corner_tolerance_mm": ("machine", "corner_tolerance_mm"),
    "velocity_scale": ("machine", "limits", "velocity_scale"),
    "acceleration_scale": ("machine", "limits", "acceleration_scale"),
    "jerk_scale": ("machine", "limits", "jerk_scale"),
    "delay_cycles": ("servo", "delay_cycles"),
    "velocity_filter_hz": ("servo", "velocity_filter_hz"),
    "inertia_error": ("servo", "inertia_error"),
    "friction_error": ("servo", "friction_error"),
    "position_gain_per_s": ("servo", "position_gain_per_s"),
    "velocity_bandwidth_hz": ("servo", "velocity_bandwidth_hz"),
    "velocity_integral_hz": ("servo", "velocity_integral_hz"),
    "encoder_counts_per_mm": ("servo", "encoder_counts_per_mm"),
    "friction_feed_forward": ("servo", "friction_feed_forward"),
    "structure": ("servo", "structure"),
    "mode": ("program", "mode"),
}
SERVO_PARAMETERS = tuple(k for k, where in PARAMETERS.items() if where[0] == "servo")
"""The parameters of the controller ([servo]): `sweep.plots.plot_servo` draws against them."""
# Parameters that cannot change a stage's result: sweeping them only repeats cases, an error.
_IRRELEVANT = {
    "geometry": {k for k, p in PARAMETERS.items() if p[0] in ("machine", "servo", "program")},
    "machine": {"samples"},  # the machine stage measures every servo sample
}
# Orders each method exists in; "axis" is straight lines in machine axes, linear only.
_ORDERS: dict[str, tuple[int, ...]] = {**ORDERS, "axis": (2,)}


# ---------------------------------------------------------------------------------------------
# The schema

T = TypeVar("T")


def _distinct(values: list[Any]) -> list[Any]:
    if not values:
        raise ValueError("expected a non-empty list")
    for i, v in enumerate(values):
        if v in values[:i]:
            raise ValueError(f"{v!r} is listed twice")
    return values


# A parameter's values: a non-empty list, each value once. Types only: the range of each value
# is the scenario's own (`parse_scenario`), checked value by value in `load_sweep`.
Values = Annotated[list[T], AfterValidator(_distinct)]


class Parameters(Strict):
    """``[parameters]``: the values of each swept parameter; the sweep is their product.

    The fields are the keys of `PARAMETERS`, in its order."""

    surface: Values[str] | None = None
    n: Values[int] | None = None
    method: Values[str] | None = None
    order: Values[int] | None = None
    direction: Values[str] | None = None
    quadratic_control: Values[str] | None = None
    samples: Values[str] | None = None
    model: Values[str] | None = None  # machine.model: packaged names or .xml paths
    feed_mm_min: Values[Finite] | None = None
    feed_scheduling: Values[bool] | None = None
    servo_rate_hz: Values[Finite] | None = None
    corner_tolerance_mm: Values[Finite] | None = None
    velocity_scale: Values[Finite] | None = None
    acceleration_scale: Values[Finite] | None = None
    jerk_scale: Values[Finite] | None = None
    delay_cycles: Values[int] | None = None
    velocity_filter_hz: Values[Finite] | None = None
    inertia_error: Values[Finite] | None = None
    friction_error: Values[Finite] | None = None
    position_gain_per_s: Values[Finite] | None = None
    velocity_bandwidth_hz: Values[Finite] | None = None
    velocity_integral_hz: Values[Finite] | None = None
    encoder_counts_per_mm: Values[Finite] | None = None
    friction_feed_forward: Values[Finite] | None = None
    structure: Values[str] | None = None
    mode: Values[str] | None = None  # program.mode: a program's interpolation


class SweepFile(Strict):
    """A whole sweep file, as written: the base scenario, the stage, the parameters."""

    name: str = ""
    description: str = ""
    base: str
    stage: str
    parameters: Parameters
    set: dict[str, Any] = Field(default_factory=dict)

    @field_validator("stage")
    @classmethod
    def _known_stage(cls, stage: str) -> str:
        if stage not in STAGES:
            raise ValueError(f"expected one of {', '.join(STAGES)}")
        return stage


# ---------------------------------------------------------------------------------------------
# The cases


@dataclass(frozen=True)
class Case:
    """One point of the product: its parameters, its scenario as plain data and its id."""

    case_id: str
    params: dict[str, Any]
    scenario: dict[str, Any]  # `Scenario.model_dump(mode="json")`, picklable

    def task(self, sweep: Sweep) -> dict[str, Any]:
        """What a worker receives: plain data only (no models, no open files)."""
        return {
            "case_id": self.case_id,
            "sweep": sweep.name,
            "stage": sweep.stage,
            "params": self.params,
            "scenario": self.scenario,
            "where": str(sweep.base),
        }


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: the cases to run and the ones skipped, with their reasons.

    ``parameters`` maps each swept parameter (in the file's order) to its values; each entry
    of ``skipped`` is ``{"params": ..., "reason": ...}``."""

    path: Path
    name: str
    description: str
    base: Path
    stage: str
    parameters: dict[str, tuple[Any, ...]]
    cases: tuple[Case, ...]
    skipped: tuple[dict[str, Any], ...] = ()


def surface_of(sc: Scenario) -> SurfaceSpec:
    """The scenario's ``[surface]``; a sweep puts its tool paths on one, so none is an error."""
    if sc.surface is None:
        raise ScenarioError(f"{sc.path}: a sweep needs a [surface] to put its tool paths on")
    return sc.surface


def case_id(stage: str, sc: Scenario) -> str:
    """A stable id from what determines the result: the stage and the scenario sections it
    reads (the geometry stage ignores ``[machine]``). Names, descriptions, ``[table]`` and
    ``[expect]`` do not enter, so renaming a sweep does not rerun it."""
    dump = sc.model_dump(mode="json")
    sections = (
        ("surface", "toolpath") if stage == "geometry" else ("surface", "toolpath", "machine")
    )
    key = {"stage": stage, **{s: dump[s] for s in sections}}
    if stage == "machine":
        # What else a machine case reads, where the scenario has it (keys of a surface sweep
        # are unchanged by sections it lacks or leaves at their defaults).
        for s in ("motion", "program", "circular_test", "r_test", "cone_frustum"):
            if dump.get(s) is not None:
                key[s] = dump[s]
        if dump["servo"] != ServoSpec().model_dump(mode="json"):
            key["servo"] = dump["servo"]
    text = json.dumps(key, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def skip_reason(stage: str, method: str, order: int) -> str | None:
    """Why the combination (stage, method, order) does not exist, or None if it does."""
    if stage == "geometry" and method == "axis":
        return "method 'axis' (straight lines in machine axes) only exists on the machine stage"
    if method == "spline" and order == 2:
        return None  # a linear base's order: the spline is a cubic (`ToolpathSpec`)
    valid = _ORDERS.get(method)
    if valid is not None and order not in valid:
        names = ", ".join(str(k) for k in valid)
        return f"order {order} is not available for method {method!r} (valid orders: {names})"
    return None


def _set_path(d: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    for key in path[:-1]:
        sub = d.setdefault(key, {})
        if not isinstance(sub, dict):
            raise ScenarioError(f"[{key}] must be a table; got {sub!r}")
        d = sub
    d[path[-1]] = value


def _merge(into: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = copy.deepcopy(v)
    return into


def _with(base: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """The scenario data ``base`` with each parameter of ``values`` put in its place."""
    d = copy.deepcopy(base)
    for key, value in values.items():
        if key == "surface":  # a paper patch replaces whatever control points the base had
            surf = d.setdefault("surface", {})
            for k in ("control_points_mm", "control_points_h"):
                surf.pop(k, None)
        _set_path(d, PARAMETERS[key], value)
    return d


def _params(sc: Scenario) -> dict[str, Any]:
    """The value of every parameter for one scenario, whether or not it is swept."""
    out: dict[str, Any] = {}
    dump = sc.model_dump(mode="json")
    for key, path in PARAMETERS.items():
        v: Any = dump
        for p in path:
            v = None if v is None else v[p]  # a section the scenario lacks ([surface])
        out[key] = v
    if out["surface"] is None and sc.surface is not None:
        out["surface"] = surface_of(sc).build().name
    return out


# ---------------------------------------------------------------------------------------------
# Reading a sweep file


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and expand its cases; problems are `ScenarioError`s."""
    p = Path(path)
    data = read_toml(p, "sweep")
    if "axes" in data:
        raise ScenarioError(f"{p}: [axes]: renamed to [parameters] (the sweep's parameters)")
    spec = validate(SweepFile, data, str(p))
    base_path = _base_path(p, spec.base)
    base = _merge(read_toml(base_path, "scenario"), spec.set)
    program = base.get("program")
    if isinstance(program, dict) and isinstance(program.get("path"), str):
        # Relative to the base scenario, wherever the sweep file is.
        program["path"] = str(base_path.parent / program["path"])
    parse_scenario(base, where=f"{p}: [set]")
    # The order of the file, which is the order of the product.
    order = [k for k in data["parameters"] if getattr(spec.parameters, k) is not None]
    parameters = {k: tuple(getattr(spec.parameters, k)) for k in order}
    if spec.stage == "geometry":  # the geometry stage measures tool paths on the surface
        surface_of(parse_scenario(base, where=str(base_path)))
    _check_parameters(p, spec.stage, base, parameters)
    name = spec.name or p.stem
    cases, skipped = _expand(p, name, spec.stage, base, parameters)
    return Sweep(p, name, spec.description, base_path, spec.stage, parameters, cases, skipped)


def _base_path(p: Path, base: str) -> Path:
    """The base scenario file, relative to the sweep file; it must be a valid scenario."""
    base_path = (p.parent / base).resolve()
    if not base_path.is_file():
        raise ScenarioError(f"{p}: base = {base!r}: no such scenario file ({base_path})")
    load_scenario(base_path)  # the base must be valid: errors name the base file
    return base_path


def _check_parameters(
    p: Path, stage: str, base: dict[str, Any], parameters: dict[str, tuple[Any, ...]]
) -> None:
    """Each parameter must matter to the stage, and each of its values must make a valid
    scenario on its own; errors name the sweep file and the parameter."""
    if not parameters:
        raise ScenarioError(
            f"{p}: [parameters]: expected at least one parameter (valid keys here: "
            f"{', '.join(PARAMETERS)})"
        )
    for key, values in parameters.items():
        where = f"{p}: [parameters] {key}"
        if key in _IRRELEVANT[stage]:
            other = "machine" if stage == "geometry" else "geometry"
            raise ScenarioError(
                f"{where}: does not change the result of a {stage} sweep; "
                f"set it in the base scenario or use stage = {other!r}"
            )
        for v in values:
            # Each value on its own, with a method and an order that exist together (order 2
            # exists for every method, method "mi" for every order), so that only the value
            # is judged here; combinations are judged in `_expand`.
            single = {key: v}
            if key == "order":
                single["method"] = "mi"
            elif key == "method":
                single["order"] = 2
            parse_scenario(_with(base, single), where=where)


def _expand(
    p: Path,
    name: str,
    stage: str,
    base: dict[str, Any],
    parameters: dict[str, tuple[Any, ...]],
) -> tuple[tuple[Case, ...], tuple[dict[str, Any], ...]]:
    """The cases of the product, and the combinations skipped with their reasons."""
    cases: list[Case] = []
    skipped: list[dict[str, Any]] = []
    ids: set[str] = set()
    keys = list(parameters)
    for combo in product(*(parameters[k] for k in keys)):
        values = dict(zip(keys, combo, strict=True))
        d = _with(base, values)
        tp = d.get("toolpath", {})
        reason = skip_reason(stage, tp.get("method", "mi"), tp.get("order", 2))
        if reason is not None:
            skipped.append({"params": values, "reason": reason})
            continue
        sc = parse_scenario(d, where=f"{p}: case {values}")
        cid = case_id(stage, sc)
        if cid in ids:  # e.g. the surface parameter naming the base's own patch twice
            raise ScenarioError(f"{p}: [parameters]: case {values} repeats an earlier case")
        ids.add(cid)
        sc = sc.model_copy(update={"name": f"{name}[{cid}]"})
        cases.append(Case(cid, _params(sc), sc.model_dump(mode="json")))
    if not cases:
        raise ScenarioError(f"{p}: [parameters]: every combination is skipped; nothing to run")
    return tuple(cases), tuple(skipped)
