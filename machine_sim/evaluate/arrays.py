"""Every per-sample series of a run as named columns in one file (``--arrays FILE``).

The recording is for looking; this file is for analysis in NumPy, pandas or polars. One row
per servo cycle, one 1-D column per series, each column named with its unit:

==============================  ================================================  ===========
column                          what                                              unit
==============================  ================================================  ===========
``t_s``                         time from the run's start                         s
``cutting``                     the tool is cutting (False on link moves)         bool
``pass_index``                  pass number, −1 on link moves                     1
``q_<sig>_<axis>_<u>``          axis position, ``<sig>`` cmd / ref / sim          mm or rad
``qd_<sig>_<axis>_<u>_s``       axis velocity                                     mm/s, rad/s
``qdd_<sig>_<axis>_<u>_s2``     axis acceleration                                 mm/s^2, ...
``jerk_<sig>_<axis>_<u>_s3``    axis jerk                                         mm/s^3, ...
``tip_<sig>_<x|y|z>_mm``        tool tip in the workpiece frame                   mm
``tool_axis_<sig>_<i|j|k>``     unit tool axis in the workpiece frame             1
``<error key>``                 each error series as the result names it          from name
==============================  ================================================  ===========

``<axis>`` is X, Y, Z (``<u>`` = mm) or A, C (``<u>`` = rad), e.g. ``q_cmd_A_rad``,
``qd_ref_C_rad_s``, ``qdd_sim_X_mm_s2``, ``jerk_cmd_Z_mm_s3``, ``tip_sim_x_mm``,
``tool_axis_cmd_i``, ``e_total_mm``. The errors are NaN where they are not defined (link moves,
no design surface). Values and dtypes are the result's own, bit for bit (float64, bool, int64).
A unit ``1`` is dimensionless.

The format follows the suffix: ``.parquet`` (pyarrow; the units are also each field's
``unit`` metadata) or ``.npz`` (NumPy, read without pickle). Both hold the metadata of
`read_metadata`: the scenario, method, sample period, model, the cutter (with a cut; else None)
and every column's unit. The file is written atomically: whole, or not at all.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from machine_sim.errors import MachineSimError, OutputPathError
from machine_sim.evaluate.outputs import atomic_path
from machine_sim.evaluate.results import AXIS_FIELDS, SIGNALS, RunResult

__all__ = [
    "FORMAT",
    "SUFFIXES",
    "check_arrays_suffix",
    "read_arrays",
    "read_metadata",
    "result_columns",
    "write_arrays",
]

FORMAT = "machine-sim arrays 1"
"""The ``format`` entry of the metadata: a name and a version of this column layout."""

SUFFIXES: tuple[str, ...] = (".parquet", ".npz")
"""The accepted file suffixes, one per format."""

_METADATA_KEY = "machine_sim"  # parquet schema metadata key; in .npz the entry "__metadata__"
_NPZ_METADATA = "__metadata__"
_LINEAR_AXES = frozenset("XYZ")  # as `machine_sim.machine.model`: slides in mm, hinges in rad
# Per `AxisSignal` field: the name suffix after the base unit, and the unit's time power.
_DERIVATIVE_SUFFIX = {
    "q": ("", ""),
    "qd": ("_s", "/s"),
    "qdd": ("_s2", "/s^2"),
    "jerk": ("_s3", "/s^3"),
}
_TOOL_AXIS_COMPONENTS = ("i", "j", "k")  # the APT names of a tool vector's components
# The unit of an error series is the last part of its key (``e_total_mm`` -> mm).
_ERROR_UNITS = {"mm": "mm", "deg": "deg", "rad": "rad", "s": "s"}


def result_columns(result: RunResult) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The columns of `write_arrays`: name -> 1-D series (N,), and name -> unit.

    The series are the result's own arrays (read-only views, no copies), in the order of the
    module's table: time and flags, then per signal the axes, then the tools, then the errors.

    Raises
    ------
    MachineSimError
        The result's shapes disagree (`RunResult.check_shapes`), or an error key collides
        with another column's name.
    """
    result.check_shapes()
    columns: dict[str, np.ndarray] = {
        "t_s": result.t_s,
        "cutting": result.cutting,
        "pass_index": result.pass_index,
    }
    units = {"t_s": "s", "cutting": "bool", "pass_index": "1"}
    for signal in SIGNALS:
        axes = getattr(result, f"axes_{signal}")
        for field in AXIS_FIELDS:
            name_suffix, unit_suffix = _DERIVATIVE_SUFFIX[field]
            values = getattr(axes, field)
            for i, axis in enumerate(result.axis_names):
                base = "mm" if axis in _LINEAR_AXES else "rad"
                name = f"{field}_{signal}_{axis}_{base}{name_suffix}"
                columns[name], units[name] = values[:, i], base + unit_suffix
    for signal in SIGNALS:
        tool = getattr(result, f"tool_{signal}")
        for i, xyz in enumerate("xyz"):
            name = f"tip_{signal}_{xyz}_mm"
            columns[name], units[name] = tool.tip_mm[:, i], "mm"
        for i, ijk in enumerate(_TOOL_AXIS_COMPONENTS):
            name = f"tool_axis_{signal}_{ijk}"
            columns[name], units[name] = tool.tool_axis[:, i], "1"
    for key, series in result.errors.items():
        if key in columns or key == _NPZ_METADATA:
            raise MachineSimError(
                f"result.errors[{key!r}]: the name of another column; expected an error key "
                "such as 'e_total_mm'"
            )
        columns[key], units[key] = series, _ERROR_UNITS.get(key.rsplit("_", 1)[-1], "")
    return columns, units


def check_arrays_suffix(path: str | Path, option: str = "--arrays") -> str:
    """The format's suffix of ``path`` (lower case), or `OutputPathError` naming the choices."""
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        found = f"suffix {Path(path).suffix!r}" if Path(path).suffix else "no suffix"
        choices = " or ".join(SUFFIXES)
        raise OutputPathError(option, str(path), f"{found}: expected {choices}")
    return suffix


def write_arrays(result: RunResult, path: str | Path, *, option: str = "--arrays") -> Path:
    """Write every per-sample series of ``result`` to ``path`` (``.parquet`` or ``.npz``).

    Parameters
    ----------
    result : RunResult
        The finished run. Only read.
    path : str or Path
        Output file; its suffix chooses the format. Parent directories are created; an
        existing file is replaced, atomically.
    option : str, optional
        The command-line option that named ``path``, for error messages.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    OutputPathError
        The suffix is not one of `SUFFIXES`, or the file cannot be written.
    MachineSimError
        The result's arrays are inconsistent (see `result_columns`).
    """
    suffix = check_arrays_suffix(path, option)
    columns, units = result_columns(result)
    metadata = {
        "format": FORMAT,
        "scenario": result.scenario,
        "method": result.method,
        "dt_s": result.dt_s,
        "model_path": result.model_path,
        # The cutter swept for the machined surface (the report's cut.cutter), else None.
        "cutter": None
        if result.cut is None
        else {"label": result.cut.cutter.label, **result.cut.cutter.sizes()},
        "units": units,
    }
    with atomic_path(option, path) as temporary:
        _WRITERS[suffix](temporary, columns, metadata)
    return Path(path)


def read_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a file written by `write_arrays`: name -> 1-D array, in file order."""
    suffix = _read_suffix(path)
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files if k != _NPZ_METADATA}
    import pyarrow.parquet as pq  # noqa: PLC0415  (with rerun-sdk; only needed here)

    table = pq.read_table(path)
    return {name: table.column(name).to_numpy() for name in table.column_names}


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata of a file written by `write_arrays`.

    Keys: ``format``, ``scenario``, ``method``, ``dt_s``, ``model_path`` and ``units``
    (column name -> unit: ``"mm/s^2"``, ``"rad"``, ``"1"`` for unit vectors and indices)."""
    suffix = _read_suffix(path)
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as data:
            if _NPZ_METADATA not in data.files:
                raise MachineSimError(
                    f"{path}: no {_NPZ_METADATA} entry: not written by machine-sim"
                )
            text = str(data[_NPZ_METADATA])
    else:
        import pyarrow.parquet as pq  # noqa: PLC0415

        raw = pq.read_schema(path).metadata or {}
        key = _METADATA_KEY.encode()
        if key not in raw:
            raise MachineSimError(
                f"{path}: no {_METADATA_KEY} metadata: not written by machine-sim"
            )
        text = raw[key].decode()
    metadata: dict[str, Any] = json.loads(text)
    return metadata


def _read_suffix(path: str | Path) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        choices = " or ".join(SUFFIXES)
        raise MachineSimError(f"{path}: suffix {Path(path).suffix!r}: expected {choices}")
    return suffix


def _write_npz(path: Path, columns: dict[str, np.ndarray], metadata: dict[str, Any]) -> None:
    # Uncompressed: the float series barely compress, and it keeps writing fast. The metadata
    # is a 0-d unicode array, which loads without pickle.
    arrays = {name: np.ascontiguousarray(values) for name, values in columns.items()}
    arrays[_NPZ_METADATA] = np.array(json.dumps(metadata))
    with path.open("wb") as file:
        np.savez(file, **arrays)  # type: ignore[arg-type]  # numpy stubs type kwargs as flags


def _write_parquet(path: Path, columns: dict[str, np.ndarray], metadata: dict[str, Any]) -> None:
    import pyarrow as pa  # noqa: PLC0415  (with rerun-sdk; only needed here)
    import pyarrow.parquet as pq  # noqa: PLC0415

    units = metadata["units"]
    fields, data = [], []
    for name, values in columns.items():
        array = pa.array(np.ascontiguousarray(values))  # NaN stays a NaN value, not a null
        fields.append(pa.field(name, array.type, nullable=False, metadata={"unit": units[name]}))
        data.append(array)
    schema = pa.schema(fields, metadata={_METADATA_KEY: json.dumps(metadata)})
    pq.write_table(pa.Table.from_arrays(data, schema=schema), path)


_WRITERS: dict[str, Callable[[Path, dict[str, np.ndarray], dict[str, Any]], None]] = {
    ".parquet": _write_parquet,
    ".npz": _write_npz,
}


class ParquetRows:
    """``--arrays FILE.parquet`` written as the run goes: each finished stretch of samples
    (`machine_sim.window`) appended as one row group, so that a long run writes every sample
    without holding them. The same columns, units and metadata as `write_arrays` (the cutter:
    None, for a run that cuts keeps every sample and writes the file whole)."""

    def __init__(self, path: Path, fields: dict[str, Any]) -> None:
        self.path, self.fields = Path(path), fields
        self.writer: Any = None
        self.rows = 0

    def window(self, signals: Any) -> None:
        import pyarrow as pa  # noqa: PLC0415  (with rerun-sdk; only needed here)
        import pyarrow.parquet as pq  # noqa: PLC0415

        columns, units = result_columns(signals.result(self.fields, signals.owned))
        if self.writer is None:
            metadata = {
                "format": FORMAT,
                "scenario": self.fields["scenario"],
                "method": self.fields["method"],
                "dt_s": self.fields["dt_s"],
                "model_path": self.fields["model_path"],
                "cutter": None,
                "units": units,
            }
            fields = [
                pa.field(name, pa.from_numpy_dtype(values.dtype), nullable=False,
                         metadata={"unit": units[name]})
                for name, values in columns.items()
            ]  # fmt: skip
            schema = pa.schema(fields, metadata={_METADATA_KEY: json.dumps(metadata)})
            self.writer = pq.ParquetWriter(self.path, schema)
        arrays = [pa.array(np.ascontiguousarray(v)) for v in columns.values()]
        self.writer.write_table(pa.Table.from_arrays(arrays, schema=self.writer.schema))
        self.rows += len(columns["t_s"])

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
