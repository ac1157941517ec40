"""Every result type is a value: frozen, read-only arrays and mappings, equality that is safe.

One parametrised set of checks runs over every type (RunResult, AxisSignal, ToolSignal,
ErrorStats, InterpolationError with and without dense extremes), built from seeded arrays.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Iterator, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np
import pytest

from machine_sim.errors import MachineSimError
from machine_sim.evaluate.metrics import ErrorStats, InterpolationError, error_stats
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.geometry.surfaces import paper_surface

N = 12


def _axis_signal(rng: np.random.Generator) -> AxisSignal:
    return AxisSignal(*(rng.normal(size=(N, 5)) for _ in range(4)))


def _tool_signal(rng: np.random.Generator) -> ToolSignal:
    # A view of a larger writable buffer, as forward kinematics returns: must be copied.
    frames = rng.normal(size=(N, 4, 4))
    return ToolSignal(tip_mm=frames[:, :3, 3], tool_axis=frames[:, :3, 2])


def _run_result(rng: np.random.Generator) -> RunResult:
    cutting = np.ones(N, dtype=bool)
    cutting[:3] = False
    e_total = rng.normal(size=N)
    e_total[~cutting] = np.nan
    return RunResult(
        scenario="values",
        method="linear MI",
        dt_s=1e-3,
        t_s=np.arange(N) * 1e-3,
        cutting=cutting,
        pass_index=np.where(cutting, 0, -1),
        surface=paper_surface("biquadratic"),
        precision_poses=np.broadcast_to(np.eye(4), (3, 4, 4)),  # a read-only broadcast view
        tool_cmd=_tool_signal(rng),
        tool_ref=_tool_signal(rng),
        tool_sim=_tool_signal(rng),
        axes_cmd=_axis_signal(rng),
        axes_ref=_axis_signal(rng),
        axes_sim=_axis_signal(rng),
        errors={"e_total_mm": e_total, "e_orient_deg": rng.uniform(size=N)},
        report={"cycle_time_s": N * 1e-3, "errors": {"e_total_mm": {"rms": 0.1}}},
    )


def _interpolation_error(rng: np.random.Generator) -> InterpolationError:
    d = rng.normal(size=(2, 3, 6))
    return InterpolationError(np.linspace(0, 1, 6), d, error_stats(d))


def _interpolation_error_dense(rng: np.random.Generator) -> InterpolationError:
    d = rng.normal(size=(2, 3, 6))
    extremes = rng.normal(size=(2, 3, 2))
    return InterpolationError(np.linspace(0, 1, 6), d, error_stats(d), extremes)


def _error_stats(rng: np.random.Generator) -> ErrorStats:
    return error_stats(rng.normal(size=20))


BUILDERS: dict[str, Callable[[np.random.Generator], Any]] = {
    "RunResult": _run_result,
    "AxisSignal": _axis_signal,
    "ToolSignal": _tool_signal,
    "ErrorStats": _error_stats,
    "InterpolationError": _interpolation_error,
    "InterpolationError-dense": _interpolation_error_dense,
}


def _arrays(value: object, where: str) -> Iterator[tuple[str, np.ndarray]]:
    """Every array held by a result, through nested results and mappings, with its place."""
    if isinstance(value, np.ndarray):
        yield where, value
    elif isinstance(value, Mapping):
        for key, item in value.items():
            yield from _arrays(item, f"{where}[{key!r}]")
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from _arrays(getattr(value, f.name), f"{where}.{f.name}")


@pytest.fixture(params=list(BUILDERS), ids=list(BUILDERS))
def value(request: pytest.FixtureRequest) -> Any:
    return BUILDERS[request.param](np.random.default_rng(7))


class TestEveryResultType:
    def test_arrays_are_read_only(self, value: Any) -> None:
        found = list(_arrays(value, type(value).__name__))
        for where, array in found:
            assert not array.flags.writeable, where
            if array.size:
                with pytest.raises(ValueError, match="read-only"):
                    array.flat[0] = 0
        if not isinstance(value, ErrorStats):  # ErrorStats holds floats only
            assert found

    def test_fields_cannot_be_reassigned(self, value: Any) -> None:
        for f in dataclasses.fields(value):
            with pytest.raises(dataclasses.FrozenInstanceError):
                setattr(value, f.name, None)

    def test_mappings_are_read_only(self, value: Any) -> None:
        for f in dataclasses.fields(value):
            item = getattr(value, f.name)
            if isinstance(item, Mapping):
                assert isinstance(item, MappingProxyType), f.name
                with pytest.raises(TypeError):
                    item["new"] = 0  # type: ignore[index]

    def test_equality_is_safe(self, value: Any) -> None:
        copy = dataclasses.replace(value)
        assert value == value  # noqa: PLR0124  (identity holds)
        assert isinstance(value == copy, bool)  # no "truth value of an array is ambiguous"

    def test_callers_arrays_cannot_change_the_result(self, value: Any) -> None:
        """An array passed in is copied if it is a view of writable memory, else frozen."""
        fields = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
        arrays = {k: v for k, v in fields.items() if isinstance(v, np.ndarray)}
        views = {k: np.stack([v, v])[0] for k, v in arrays.items()}
        rebuilt = dataclasses.replace(value, **views)
        for name, view in views.items():
            before = getattr(rebuilt, name).copy()
            view[...] = ~view if view.dtype == np.bool_ else view + 1
            np.testing.assert_array_equal(getattr(rebuilt, name), before)
        owned = {k: np.array(v) for k, v in arrays.items()}
        dataclasses.replace(value, **owned)
        for name, array in owned.items():
            assert not array.flags.writeable, name


def test_run_result_keeps_the_integer_and_bool_types() -> None:
    result = _run_result(np.random.default_rng(3))
    assert result.cutting.dtype == np.bool_
    assert result.pass_index.dtype == np.int64
    assert result.t_s.dtype == np.float64
    assert all(v.dtype == np.float64 for v in result.errors.values())
    assert result.tool_cmd.tip_mm.flags.c_contiguous


def test_run_result_with_another_report() -> None:
    """Both spellings run.py uses build a new result that shares the arrays."""
    result = _run_result(np.random.default_rng(3))
    report = {"scenario": "values", "errors": {"e_total_mm": None}}
    for new in (
        dataclasses.replace(result, report=report),
        RunResult(**{**result.__dict__, "report": report}),
    ):
        assert dict(new.report) == report
        assert isinstance(new.report, MappingProxyType)
        assert new.t_s is result.t_s  # already read-only: not copied again
        assert np.shares_memory(new.errors["e_total_mm"], result.errors["e_total_mm"])
        assert isinstance(new.errors, MappingProxyType)
    report["scenario"] = "changed"  # the caller's dict is copied, not held
    assert result.report["cycle_time_s"] == N * 1e-3
    assert new.report["scenario"] == "values"
    json.dumps({**new.report, "wall_time_s": 1.0})  # still plain JSON once unpacked


def test_check_shapes_names_the_bad_array() -> None:
    result = _run_result(np.random.default_rng(3))
    assert result.check_shapes() == N
    short = dataclasses.replace(result, pass_index=result.pass_index[:-1])
    with pytest.raises(MachineSimError, match=r"result\.pass_index has shape \(11,\)"):
        short.check_shapes()
    bad_axes = dataclasses.replace(result, axes_ref=AxisSignal(*(np.zeros((N, 4)),) * 4))
    with pytest.raises(MachineSimError, match=r"result\.axes_ref\.q has shape \(12, 4\)"):
        bad_axes.check_shapes()
    with pytest.raises(MachineSimError, match="non-finite times"):
        dataclasses.replace(result, t_s=np.full(N, np.nan)).check_shapes()
