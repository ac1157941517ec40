"""A run split over workers (`machine_sim.split`, issue 25 item 3): the stitched result equals
the sequential run's within the issue's bound, on a 2-worker process pool and a Dask
LocalCluster; bad ``--workers`` / ``--dask`` exit 2 naming the flag and value; a worker that
dies loses no finished window (retried once, then exit 1 naming the window)."""

from __future__ import annotations

import dataclasses
import json
import socket
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from machine_sim.cli import main
from machine_sim.commands import load_input
from machine_sim.errors import ScenarioError, SplitWindowLost
from machine_sim.evaluate.results import RunResult
from machine_sim.run import run_scenario
from machine_sim.scenario import parse_scenario
from machine_sim.split import SplitSettings, check_split, run_in_cycles

ROOT = Path(__file__).parents[1]
LONG_NGC = ROOT / "scenarios" / "programs" / "long_finish.ngc"  # 75 s of machine time
# The bound: the stitched e_S and e_T within 0.1 um of the sequential run's.
BOUND_MM = 1e-4
# Split windows of 15 000 cycles: long_finish (75 044 samples) in 5, split where it moves (its
# exact stops are near its ends).
WINDOW = 15_000
KEEP = ("every sample, for the comparison",)


def _program(servo: dict[str, Any] | None = None) -> Any:
    # Every corner blended, the row ends too (which keep their stops by default, slower
    # blended: `programs.blend_cost`): the windows split where the machine moves.
    program = {"path": str(LONG_NGC), "mode": "tcp", "stop_slow_blends": False}
    data: dict[str, Any] = {"program": program}
    if servo is not None:
        data["servo"] = servo
    return parse_scenario(data, str(LONG_NGC))


def _max_diff(a: RunResult, b: RunResult, key: str) -> float:
    x, y = a.errors[key], b.errors[key]
    assert x.shape == y.shape
    assert np.array_equal(np.isnan(x), np.isnan(y))
    return float(np.nanmax(np.abs(x - y)))


def _check_stitched(a: RunResult, b: RunResult, min_windows: int = 3) -> dict[str, Any]:
    """The split run ``b`` against the sequential ``a``: every sample's e_S and e_T, and the
    report's figures of them, within the bound; the split as the report says."""
    split = b.report["split"]
    assert split["windows"] >= min_windows
    assert len(b.t_s) == len(a.t_s) == a.report["samples"] == b.report["samples"]
    for key in ("e_servo_mm", "e_total_mm"):
        assert _max_diff(a, b, key) <= BOUND_MM, key
        for figure in ("max_abs", "rms"):
            got, want = b.report["errors"][key][figure], a.report["errors"][key][figure]
            assert abs(got - want) <= BOUND_MM, (key, figure)
    assert _max_diff(a, b, "e_jerk_mm") <= BOUND_MM
    return dict(split)


@pytest.fixture(scope="module")
def cascade_runs() -> tuple[RunResult, RunResult]:
    """long_finish on the cascade servo (the machine file's LuGre friction), sequential and on
    a 2-worker pool."""
    scenario = _program({"structure": "cascade"})
    seq = run_scenario(scenario, keep_for=KEEP)
    split = run_scenario(
        scenario, keep_for=KEEP, split=SplitSettings(workers=2, window_cycles=WINDOW)
    )
    return seq, split


@pytest.fixture(scope="module")
def ideal_sequential() -> RunResult:
    return run_scenario(_program(), keep_for=KEEP)


def test_cascade_with_lugre_on_a_2_worker_pool_equals_the_sequential_run(
    cascade_runs: tuple[RunResult, RunResult],
) -> None:
    seq, split = cascade_runs
    assert seq.report["machine"]["model"] == "trunnion_ac"  # friction_model = "lugre"
    info = _check_stitched(seq, split)
    assert info["executor"] == "local process pool of 2"
    assert info["workers"] == 2
    assert info["split_points_moving"] == info["windows"] - 1  # a blended zigzag: no stops
    # The run-in: 16 of the cascade's 1/Kv = 25 ms, and the one cycle of delay none here.
    assert info["slowest_time_constant_s"] == pytest.approx(1 / 40.0)
    assert info["run_in_cycles"] == 400
    assert info["references_off_command_at_split_max"] <= 1e-9
    assert info["retried_windows"] == []
    assert info["servo_sensitive"] is False


def test_ideal_servo_on_a_2_worker_pool_and_on_dask_equals_the_sequential_run(
    ideal_sequential: RunResult,
) -> None:
    pytest.importorskip("distributed")
    scenario = _program()
    pool = run_scenario(
        scenario, keep_for=KEEP, split=SplitSettings(workers=2, window_cycles=WINDOW)
    )
    info = _check_stitched(ideal_sequential, pool)
    # The ideal PD: 25 Hz at damping 0.8 on X's 645 kg, 1 / (0.8 * 2 pi 25 Hz) = 8.0 ms.
    assert info["slowest_time_constant_s"] == pytest.approx(1 / (0.8 * 2 * np.pi * 25), rel=0.01)
    dask = run_scenario(
        scenario,
        keep_for=KEEP,
        split=SplitSettings(workers=2, dask="local", window_cycles=WINDOW),
    )
    info = _check_stitched(ideal_sequential, dask)
    assert info["executor"] == "Dask LocalCluster of 2 on 127.0.0.1"


def test_report_only_split_run_gives_the_sequential_report() -> None:
    """Without any output that keeps every sample the workers send back their summaries only
    (`RunSummary`), merged in order: the same report."""
    scenario = load_input(ROOT / "scenarios" / "machine_bicubic_mi.toml")
    seq = run_scenario(scenario, keep_for=())
    split = run_scenario(scenario, keep_for=(), split=SplitSettings(workers=2, window_cycles=4000))
    info = split.report["split"]
    assert info["windows"] >= 3
    assert info["split_points_at_rest"] >= 2  # the passes' ends and the link moves'
    assert len(split.t_s) == 0
    for key in ("e_servo_mm", "e_total_mm"):
        for figure in ("max_abs", "rms", "max_pos", "max_neg"):
            got, want = split.report["errors"][key][figure], seq.report["errors"][key][figure]
            assert abs(got - want) <= BOUND_MM, (key, figure)
    assert split.report["expectations"] == seq.report["expectations"]
    assert split.report["cycle_time_s"] == seq.report["cycle_time_s"]


def test_a_worker_that_dies_once_is_retried_and_loses_nothing(
    tmp_path: Path, ideal_sequential: RunResult
) -> None:
    marker = tmp_path / "died"
    split = run_scenario(
        _program(),
        keep_for=KEEP,
        split=SplitSettings(workers=2, window_cycles=WINDOW, fault=f"die-once:2:{marker}"),
    )
    assert marker.exists()  # the worker of window 2 did exit
    info = _check_stitched(ideal_sequential, split)
    assert 2 in info["retried_windows"]


def test_a_window_lost_twice_ends_the_run_naming_it() -> None:
    with pytest.raises(SplitWindowLost, match=r"split window 1 of 5 \(samples 15000 to") as e:
        run_scenario(
            _program(),
            keep_for=(),
            split=SplitSettings(workers=2, window_cycles=WINDOW, fault="die:1"),
        )
    assert "the 1 windows before it (samples 0 to 14999) went to the outputs" in str(e.value)


def test_cli_exits_1_naming_the_lost_window(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from machine_sim import commands

    monkeypatch.chdir(tmp_path)  # the partial report is written beside the run

    settings = commands.split_settings

    def dying(workers: int | None, dask: str | None) -> Any:
        return dataclasses.replace(settings(workers, dask), window_cycles=WINDOW, fault="die:0")

    monkeypatch.setattr(commands, "split_settings", dying)
    code = main(["run", str(LONG_NGC), "--workers", "2", "--quiet"])
    assert code == 1
    assert "split window 0 of 5" in capsys.readouterr().err
    kept = json.loads((tmp_path / "long_finish.json").read_text())  # the error, kept
    assert "split window 0 of 5" in kept["error"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--workers", "0"], "argument --workers: '0'"),
        (["--workers", "-2"], "argument --workers: '-2'"),
        (["--workers", "1.5"], "argument --workers: '1.5'"),
        (["--workers", "two"], "argument --workers: 'two'"),
        (["--dask", "tcp://127.0.0.1:{port}"], "--dask tcp://127.0.0.1:{port}: cannot reach"),
        (["--dask", "scheduler.example"], "--dask 'scheduler.example': expected 'local' or"),
        (["--dask", "tcp://127.0.0.1:port"], "--dask 'tcp://127.0.0.1:port': expected"),
        (
            ["--workers", "2", "--dask", "tcp://127.0.0.1:8786"],
            "--workers 2 with --dask tcp://127.0.0.1:8786: a cluster has its own workers",
        ),
    ],
)
def test_bad_split_flags_exit_2_naming_flag_and_value(
    args: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    port = str(_free_port())  # nothing listens there
    args = [a.replace("{port}", port) for a in args]
    try:
        code = main(["run", str(LONG_NGC), *args, "--quiet"])
    except SystemExit as exc:  # argparse's own refusal
        code = exc.code
    assert code == 2
    assert named.replace("{port}", port) in capsys.readouterr().err


def test_check_split_refuses_what_cannot_work() -> None:
    for workers in (0, -1, 2.5, True):
        with pytest.raises(ScenarioError, match=rf"--workers {workers!r}: expected a whole"):
            check_split(workers, None)
    assert check_split(3, "local") == SplitSettings(workers=3, dask="local")


def test_run_in_follows_the_servo_loops_time_constant() -> None:
    """16 time constants of the slowest loop: the cascade's 1/Kv, the ideal PD's poles."""
    from machine_sim._paths import MODEL_DIR
    from machine_sim.control.sensing import IDEAL
    from machine_sim.machine.model import load_machine

    machine = load_machine(MODEL_DIR / "trunnion_ac.xml")
    assert run_in_cycles(machine, IDEAL, 1e-3) == 128  # 16 x 7.96 ms
    slow = dataclasses.replace(
        IDEAL, structure="cascade", position_gain_per_s=np.full(5, 10.0),
        velocity_integral_hz=np.full(5, 20.0), delay_cycles=np.array([0, 0, 2, 0, 0]),
    )  # fmt: skip
    assert run_in_cycles(machine, slow, 1e-3) == 1600 + 2
