"""A long pass's σ on file (`machine_sim.control.spilled`): the same values, the same run."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from machine_sim import run_timing
from machine_sim.control import spilled as spilled_module
from machine_sim.control.spilled import SpilledSamples, spilled
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_spilled_samples_read_back_bit_for_bit() -> None:
    """Slices, items, the whole array and a pickled copy are the values written, bit for
    bit, on a seeded σ-like (increasing) series."""
    values = np.cumsum(np.random.default_rng(7).random(10_000) * 1e-3)
    on_file = SpilledSamples(values)
    assert len(on_file) == 10_000 and on_file.shape == (10_000,)
    for a, b in [(0, 1), (17, 4_113), (9_990, 10_000), (9_990, 20_000), (5, 3)]:
        np.testing.assert_array_equal(on_file[a:b], values[a:b])
    assert on_file[123] == values[123] and on_file[-1] == values[-1]
    np.testing.assert_array_equal(np.asarray(on_file), values)
    np.testing.assert_array_equal(on_file[::7], values[::7])
    copy = pickle.loads(pickle.dumps(on_file))
    assert isinstance(copy, np.ndarray)
    np.testing.assert_array_equal(copy, values)
    with pytest.raises(IndexError):
        on_file[10_000]
    assert not on_file[0:10].flags.writeable


def test_a_short_series_stays_in_memory() -> None:
    values = np.arange(5.0)
    assert spilled(values, threshold=5) is values
    assert isinstance(spilled(values, threshold=4), SpilledSamples)


def _figures(report: object, prefix: str = "") -> dict[str, object]:
    if isinstance(report, dict):
        out: dict[str, object] = {}
        for k, v in report.items():
            if k != "wall_time_s":
                out |= _figures(v, f"{prefix}{k}.")
        return out
    if isinstance(report, list | tuple):
        out = {}
        for i, v in enumerate(report):
            out |= _figures(v, f"{prefix}{i}.")
        return out
    return {prefix.rstrip("."): report}


def test_a_run_with_its_sigma_on_file_is_the_same_run(monkeypatch, whole_runs) -> None:
    """five_axis_demo_tcp with every pass's σ spilled (the threshold at 1 000 samples, from
    262 144): every array of the result and every figure of the report are the run's with
    σ in memory, bit for bit (the same values are read)."""
    name = "programs/five_axis_demo_tcp.toml"
    spills: list[int] = []
    real = spilled_module.SpilledSamples

    def counted(values: np.ndarray) -> SpilledSamples:
        spills.append(len(values))
        return real(values)

    monkeypatch.setattr(run_timing, "SPILL_SAMPLES", 1_000)
    monkeypatch.setattr(spilled_module, "SpilledSamples", counted)
    got = run_scenario(load_scenario(ROOT / "scenarios" / name))
    want = whole_runs(name)
    assert spills and min(spills) > 1_000
    for field in ("t_s", "cutting"):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)
    for signal in ("tool_cmd", "tool_sim"):
        for part in ("tip_mm", "tool_axis"):
            a, b = getattr(getattr(got, signal), part), getattr(getattr(want, signal), part)
            np.testing.assert_array_equal(a, b, err_msg=f"{signal}.{part}")
    for key, series in want.errors.items():
        np.testing.assert_array_equal(got.errors[key], series, err_msg=key)
    a, b = _figures(dict(got.report)), _figures(dict(want.report))
    assert a.keys() == b.keys()
    for key, value in b.items():
        if isinstance(value, float) and math.isnan(value):
            assert math.isnan(float(a[key])), key  # type: ignore[arg-type]
        else:
            assert a[key] == value, key


def test_a_temporary_directory_that_cannot_be_written_keeps_sigma_in_memory(monkeypatch) -> None:
    """Where the temporary file cannot be made (a read-only or full temporary directory), the
    pass keeps its σ in memory: the same object, no error (the run needs the memory then)."""
    import errno
    import types

    def read_only(*args: object, **kwargs: object) -> tuple[int, str]:
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(spilled_module.tempfile, "mkstemp", read_only)
    with pytest.raises(OSError):
        SpilledSamples(np.arange(10.0))
    tp = types.SimpleNamespace(sigma=np.arange(2_000.0))
    monkeypatch.setattr(run_timing, "SPILL_SAMPLES", 1_000)
    assert run_timing._on_file(tp) is tp  # type: ignore[arg-type]
