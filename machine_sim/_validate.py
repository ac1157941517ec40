"""Reading and validating input files: TOML in, a strict pydantic model out, one error style.

Scenario, sweep and machine-limits files all go through `read_toml` and `validate`. Every
problem becomes one `ScenarioError` whose lines each name the file, the key (``[section]
key``), the value found and what was expected; an unknown key lists the valid keys there.
"""

from __future__ import annotations

import math
import re
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError

from machine_sim.errors import ScenarioError, format_value

__all__ = [
    "PLACE_MM",
    "Finite",
    "NonNegative",
    "Place",
    "Positive",
    "Strict",
    "Vec3",
    "read_input",
    "read_toml",
    "validate",
]

M = TypeVar("M", bound=BaseModel)

# Every float a user writes is finite unless a key says otherwise: inf and nan are refused by
# pydantic itself (allow_inf_nan=False), with the key in the message.
Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
PLACE_MM = 1e4
"""A place or offset on a machine is within 10 m of its origin: beyond it no machine's travel
reaches, and 1e308 would turn into inf in the first sum (a pose of inf, named nowhere)."""
Place = Annotated[float, Field(ge=-PLACE_MM, le=PLACE_MM, allow_inf_nan=False)]
# [x, y, z] in mm: exactly three finite numbers within ±PLACE_MM.
Vec3 = Annotated[list[Place], Field(min_length=3, max_length=3)]


def _finite_or_none(value: float | None) -> float | None:
    if value is not None and not math.isfinite(value):
        raise ValueError("expected a finite number")
    return value


OptionalFinite = Annotated[float | None, AfterValidator(_finite_or_none)]


class Strict(BaseModel):
    """Base of every file schema: unknown keys are errors, values are not coerced, and the
    validated model is frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def read_input(path: str | Path, what: str, kind: str) -> bytes:
    """The bytes of an input file; a directory, a missing, unreadable, empty or binary file
    is a `ScenarioError` naming it, ``what`` it should be (``"scenario"``) and its ``kind``
    (``"TOML"``, ``"MJCF XML"``)."""
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(f"{p}: is a directory; expected a {what} file ({kind})")
    if not p.is_file():
        raise ScenarioError(f"{p}: no such {what} file; expected a {kind} file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read the {what} file: {exc.strerror}") from None
    if b"\x00" in raw:
        raise ScenarioError(f"{p}: a binary file; expected a {what} file ({kind} text)")
    return raw


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """The TOML document at ``path`` (`read_input`); malformed TOML is a `ScenarioError`
    naming the file and ``what`` it should be (``"scenario"``, ``"sweep"``)."""
    p = Path(path)
    raw = read_input(p, what, "TOML")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {_toml_message(str(exc))}") from None


_DECLARED_TWICE = re.compile(r"^Cannot declare \(((?:'[^']*',? ?)+)\) twice")


def _toml_message(text: str) -> str:
    """tomllib's message, a table declared twice named as the file writes it (``[machine]``
    declared twice; the second one wins nowhere: TOML forbids it)."""
    m = _DECLARED_TWICE.match(text)
    if m is None:
        return text
    table = ".".join(re.findall(r"'([^']*)'", m.group(1)))
    return f"[{table}] declared twice; expected each table once{text[m.end() :]}"


def validate(model: type[M], data: dict[str, Any], where: str, **extra: Any) -> M:
    """``model`` validated from ``data``; ``extra`` fields (such as the file's path) are added
    after the user's keys. Raises one `ScenarioError` with a line per problem."""
    try:
        return model.model_validate({**data, **extra})
    except ValidationError as exc:
        lines = [_explain(model, where, dict(e)) for e in exc.errors()]
        raise ScenarioError("\n".join(lines)) from None


def _explain(root: type[BaseModel], where: str, err: dict[str, Any]) -> str:
    loc = [str(p) for p in err["loc"]]
    # The key is the last name in the location; list indices after it are shown as key[i].
    # pydantic adds the name of a union member or a function validator after a field; those
    # are not keys the user wrote, so they are dropped.
    loc = [p for p in loc if not (p.startswith(("function-", "list[", "dict[")) or "[" in p)]
    names = [k for k, p in enumerate(loc) if not p.isdigit()]
    last = names[-1] if names else 0
    section = ".".join(p for p in loc[:last] if not p.isdigit())
    key = (loc[last] if loc else "?") + "".join(f"[{p}]" for p in loc[last + 1 :])
    head = f"[{section}] {key}" if section else key
    if err["type"] == "extra_forbidden":
        found = _model_at(root, loc[:last])
        valid = ", ".join(k for k in found.model_fields if k != "path") if found else "?"
        return f"{where}: {head}: unknown key (valid keys here: {valid})"
    if err["type"] == "missing":
        return f"{where}: {head}: missing (required)"
    msg = _expected(err["msg"].removeprefix("Value error, "))
    # A check of a whole table (a validator's), not a table where a value was expected.
    if isinstance(err.get("input"), dict) and err["type"] in ("value_error", "assertion_error"):
        table = ".".join(p for p in loc if not p.isdigit())
        return f"{where}: [{table}]: {msg}" if table else f"{where}: {msg}"
    return f"{where}: {head} = {format_value(err.get('input'))}: {msg}"


_PYDANTIC_PHRASES = (
    (re.compile(r"^Input should be a valid dictionary or instance of \w+$"), "expected a table"),
    (re.compile(r"^Input should be a valid dictionary$"), "expected a table"),
    (re.compile(r"^Input should be a finite number$"), "expected a finite number"),
    (re.compile(r"^Input should be (.*)$"), r"expected \1"),
    (re.compile(r"^Input should (.*)$"), r"expected to \1"),
    (
        re.compile(r"^List should have at least (\d+) items? after validation, not (\d+)$"),
        r"expected a list of at least \1 item(s); found \2",
    ),
    (
        re.compile(r"^List should have at most (\d+) items? after validation, not (\d+)$"),
        r"expected a list of at most \1 item(s); found \2",
    ),
)


def _expected(msg: str) -> str:
    """pydantic's phrases ("Input should be ...") in the testbed's ("expected ...")."""
    for pattern, replacement in _PYDANTIC_PHRASES:
        if pattern.match(msg):
            return pattern.sub(replacement, msg)
    return msg


def _model_at(root: type[BaseModel], loc: list[str]) -> type[BaseModel] | None:
    """The model of the table at ``loc`` (None where it is not one): through fields, list
    indices, and the keys of ``dict[str, Model]`` tables (``[servo.axes.X]``)."""
    model: type[BaseModel] | None = root
    keyed = False  # the next part is a key of a dict[str, Model], not a field
    for part in loc:
        if model is None or part.isdigit():
            continue
        if keyed:
            keyed = False
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        candidates = [ann, *getattr(ann, "__args__", ())]
        for c in list(candidates):
            candidates += list(getattr(c, "__args__", ()))  # list[Model] | None
        keyed = any(typing.get_origin(c) is dict for c in candidates)
        model = next(
            (c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None
        )
    return model
