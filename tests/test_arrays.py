"""``--arrays FILE``: every per-sample series of a run, bit for bit, in .parquet or .npz.

Also the output-path checks and atomic writers they are written with
(`machine_sim.evaluate.outputs`). The run is the fast_pass scenario, once for the module: it
has link moves, so its error series hold NaNs.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pytest

from machine_sim.errors import MachineSimError, OutputPathError
from machine_sim.evaluate import outputs
from machine_sim.evaluate.arrays import (
    FORMAT,
    SUFFIXES,
    check_arrays_suffix,
    read_arrays,
    read_metadata,
    write_arrays,
)
from machine_sim.evaluate.outputs import (
    atomic_path,
    check_output_path,
    write_bytes_atomic,
    write_text_atomic,
)
from machine_sim.evaluate.results import RunResult
from machine_sim.machine.model import MACHINE_AXES

ROOT = Path(__file__).resolve().parents[1]
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.fixture(scope="module")
def result(whole_runs) -> RunResult:
    """scenarios/fast_pass.toml run as it stands: the session's run of it (`whole_runs`)."""
    return whole_runs("fast_pass.toml")


def expected_series(result: RunResult) -> dict[str, np.ndarray]:
    """The documented column names, built here independently of the writer."""
    series = {"t_s": result.t_s, "cutting": result.cutting, "pass_index": result.pass_index}
    time_units = {"q": "", "qd": "_s", "qdd": "_s2", "jerk": "_s3"}
    for signal in ("cmd", "ref", "sim"):
        axes = getattr(result, f"axes_{signal}")
        for field, time_unit in time_units.items():
            for i, axis in enumerate(MACHINE_AXES):
                unit = "mm" if axis in "XYZ" else "rad"
                series[f"{field}_{signal}_{axis}_{unit}{time_unit}"] = getattr(axes, field)[:, i]
    for signal in ("cmd", "ref", "sim"):
        tool = getattr(result, f"tool_{signal}")
        for i in range(3):
            series[f"tip_{signal}_{'xyz'[i]}_mm"] = tool.tip_mm[:, i]
        for i in range(3):
            series[f"tool_axis_{signal}_{'ijk'[i]}"] = tool.tool_axis[:, i]
    series.update(result.errors)
    return series


def assert_bit_for_bit(found: np.ndarray, expected: np.ndarray, name: str) -> None:
    assert found.dtype == expected.dtype, name
    assert found.shape == expected.shape, name
    assert np.array_equal(found, expected, equal_nan=found.dtype.kind == "f"), name
    assert found.tobytes() == np.ascontiguousarray(expected).tobytes(), name  # NaN payloads too


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_round_trip_bit_for_bit(result: RunResult, tmp_path: Path, suffix: str) -> None:
    path = tmp_path / "sub" / f"run{suffix}"
    assert write_arrays(result, path) == path
    columns = read_arrays(path)
    expected = expected_series(result)
    assert list(columns) == list(expected)
    assert len(columns) == 3 + 3 * 4 * 5 + 3 * 2 * 3 + len(result.errors)
    for name, values in expected.items():
        assert_bit_for_bit(columns[name], values, name)
    assert np.isnan(columns["e_total_mm"]).any()  # link moves: the NaNs went through
    assert columns["cutting"].dtype == np.bool_
    assert columns["pass_index"].dtype == np.int64
    assert sorted(os.listdir(path.parent)) == [path.name]  # no temporary left beside it


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_metadata_names_the_scenario_and_units(
    result: RunResult, tmp_path: Path, suffix: str
) -> None:
    path = write_arrays(result, tmp_path / f"run{suffix}")
    metadata = read_metadata(path)
    assert metadata["format"] == FORMAT
    assert metadata["scenario"] == "fast_pass"
    assert metadata["method"] == result.method
    assert metadata["dt_s"] == result.dt_s
    units = metadata["units"]
    assert set(units) == set(read_arrays(path))
    assert units["t_s"] == "s"
    assert units["q_cmd_X_mm"] == "mm"
    assert units["q_cmd_A_rad"] == "rad"
    assert units["qd_ref_C_rad_s"] == "rad/s"
    assert units["qdd_sim_X_mm_s2"] == "mm/s^2"
    assert units["jerk_cmd_Z_mm_s3"] == "mm/s^3"
    assert units["tip_sim_x_mm"] == "mm"
    assert units["tool_axis_cmd_i"] == "1"
    assert units["e_total_mm"] == "mm"
    assert units["e_orient_deg"] == "deg"


def test_parquet_fields_carry_their_unit(result: RunResult, tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    schema = pq.read_schema(write_arrays(result, tmp_path / "run.parquet"))
    assert schema.field("qd_sim_A_rad_s").metadata == {b"unit": b"rad/s"}
    assert not schema.field("e_total_mm").nullable  # NaN is a value, not a missing one


@pytest.mark.parametrize("name", ["run.csv", "run", "run.parquet.gz"])
def test_bad_suffix_names_the_choices(result: RunResult, tmp_path: Path, name: str) -> None:
    with pytest.raises(OutputPathError, match=r"--arrays .*: .*expected \.parquet or \.npz"):
        write_arrays(result, tmp_path / name)
    with pytest.raises(OutputPathError, match=r"expected \.parquet or \.npz"):
        check_arrays_suffix(tmp_path / name)
    assert os.listdir(tmp_path) == []
    assert check_arrays_suffix("RUN.NPZ") == ".npz"
    with pytest.raises(MachineSimError, match=r"expected \.parquet or \.npz"):
        read_arrays(tmp_path / name)


def test_an_error_key_that_clashes_is_named(result: RunResult, tmp_path: Path) -> None:
    import dataclasses

    clash = dataclasses.replace(result, errors={**result.errors, "t_s": result.t_s})
    with pytest.raises(MachineSimError, match=r"errors\['t_s'\]"):
        write_arrays(clash, tmp_path / "run.npz")
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_a_failed_write_keeps_the_old_file(
    result: RunResult, tmp_path: Path, suffix: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / f"run{suffix}"
    path.write_bytes(b"the previous file")

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(np, "savez", full_disk)
    import pyarrow.parquet as pq

    monkeypatch.setattr(pq, "write_table", full_disk)
    with pytest.raises(OutputPathError, match=r"--arrays .*run.*: cannot write: no space left"):
        write_arrays(result, path)
    assert path.read_bytes() == b"the previous file"
    assert os.listdir(tmp_path) == [path.name]


# --- output paths (machine_sim.evaluate.outputs) ----------------------------------------------


def test_check_accepts_new_and_existing_files_and_creates_nothing(tmp_path: Path) -> None:
    check_output_path("--rrd", tmp_path / "a" / "b" / "run.rrd")
    (tmp_path / "old.rrd").write_bytes(b"x")
    check_output_path("--rrd", tmp_path / "old.rrd")
    check_output_path("--plots", tmp_path / "figures", directory=True)
    check_output_path("--plots", tmp_path, directory=True)
    assert os.listdir(tmp_path) == ["old.rrd"]


def test_check_rejects_a_directory(tmp_path: Path) -> None:
    with pytest.raises(OutputPathError, match=r"^--rrd .*: is a directory") as info:
        check_output_path("--rrd", tmp_path)
    assert (info.value.option, info.value.path) == ("--rrd", str(tmp_path))
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputPathError, match=r"^--plots .*file: is a file: expected a dir"):
        check_output_path("--plots", tmp_path / "file", directory=True)


@pytest.mark.parametrize("depth", [1, 3])
def test_check_rejects_a_parent_that_is_a_file(tmp_path: Path, depth: int) -> None:
    (tmp_path / "notes.txt").write_text("x")
    path = tmp_path.joinpath("notes.txt", *["d"] * (depth - 1), "run.rrd")
    with pytest.raises(OutputPathError, match=r"notes\.txt is a file, not a directory"):
        check_output_path("--rrd", path)


@pytest.mark.skipif(IS_ROOT, reason="root may write any directory")
def test_check_rejects_a_read_only_directory(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match=r"directory .*locked is not writable"):
            check_output_path("--rrd", locked / "run.rrd")
        with pytest.raises(OutputPathError, match=r"cannot create directory .*new"):
            check_output_path("--rrd", locked / "new" / "run.rrd")
        with pytest.raises(OutputPathError, match=r"--report .*: cannot write: permission"):
            write_text_atomic("--report", locked / "run.json", "{}")
    finally:
        locked.chmod(0o700)


def test_check_rejects_what_may_not_be_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The permission cases with `os.access` answering no, so that they run as root too."""
    (tmp_path / "old.rrd").write_bytes(b"x")
    monkeypatch.setattr(outputs.os, "access", lambda path, mode: False)
    with pytest.raises(OutputPathError, match=r"old\.rrd: exists and is not writable"):
        check_output_path("--rrd", tmp_path / "old.rrd")
    with pytest.raises(OutputPathError, match=r": directory .* is not writable"):
        check_output_path("--rrd", tmp_path / "run.rrd")
    with pytest.raises(OutputPathError, match=r": cannot create directory .*new: "):
        check_output_path("--rrd", tmp_path / "new" / "deeper" / "run.rrd")
    with pytest.raises(OutputPathError, match=r"^--plots .*: directory is not writable"):
        check_output_path("--plots", tmp_path, directory=True)
    assert os.listdir(tmp_path) == ["old.rrd"]


def test_atomic_writers_replace_whole_files(tmp_path: Path) -> None:
    path = tmp_path / "out" / "report.json"
    assert write_text_atomic("--report", path, "{\n}\n") == path
    assert path.read_text() == "{\n}\n"
    write_bytes_atomic("--report", path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    assert os.listdir(path.parent) == ["report.json"]


def test_atomic_path_keeps_the_old_file_when_the_writer_fails(tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="writer broke"), atomic_path("--rrd", path) as tmp:
        tmp.write_bytes(b"half of a new fi")
        raise RuntimeError("writer broke")
    assert path.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["run.rrd"]


def test_a_failed_rename_is_an_output_path_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(src: object, dst: object) -> None:
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dst))

    monkeypatch.setattr(outputs.os, "replace", refuse)
    with pytest.raises(OutputPathError, match=r"^--report .*r\.json: cannot write: permission"):
        write_text_atomic("--report", tmp_path / "r.json", "{}")
    assert os.listdir(tmp_path) == []


def test_writing_onto_a_directory_fails_before_anything_is_made(tmp_path: Path) -> None:
    (tmp_path / "out.json").mkdir()
    with pytest.raises(OutputPathError, match="is a directory"):
        write_text_atomic("--report", tmp_path / "out.json", "{}")
    assert os.listdir(tmp_path) == ["out.json"]
    assert os.listdir(tmp_path / "out.json") == []


@pytest.mark.skipif(not hasattr(os, "umask"), reason="POSIX file modes")
def test_atomic_files_get_the_usual_mode(tmp_path: Path) -> None:
    """Not the 0600 of a `tempfile.mkstemp` file: the umask's mode, or the old file's."""
    umask = os.umask(0o022)
    try:
        fresh = write_text_atomic("--report", tmp_path / "new.json", "{}")
        assert fresh.stat().st_mode & 0o777 == 0o644
        old = tmp_path / "old.json"
        old.write_text("x")
        old.chmod(0o640)
        write_text_atomic("--report", old, "{}")
        assert old.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(umask)
