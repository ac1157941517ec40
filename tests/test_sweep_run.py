"""Running sweeps: the executors, the result store, resume, failures, the output directory and
the convergence slopes.

The sweeps here are geometry sweeps of a few milliseconds a case, so the whole module runs in
well under a minute; the machine stage is exercised by `tests/test_run.py`.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from test_sweep_spec import BASE, SMALL, write_sweep

from machine_sim.errors import OutputPathError
from machine_sim.sweep import COLUMNS, ResultFiles, load_sweep, main_sweep, run_case, run_sweep
from machine_sim.sweep.executors import _draw_plots
from machine_sim.sweep.warm import STAGE_VARIABLE

NUMERIC = [c for c in COLUMNS if c.startswith("e_") or c in ("n", "order")]


def _jsonl(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def _csv(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open(newline="") as f:
        return list(csv.DictReader(f))


# Case functions run in the worker processes: module level, so that they pickle by name.
def interrupt_at_n7(task: dict[str, Any]) -> dict[str, Any]:
    if task["params"]["n"] == 7:
        raise KeyboardInterrupt
    return run_case(task)


def fail_at_n5(task: dict[str, Any]) -> dict[str, Any]:
    if task["params"]["n"] == 5:
        task = {**task, "scenario": {**task["scenario"], "surface": {"paper": "no such patch"}}}
    return run_case(task)


def test_local_pool_and_dask_local_give_identical_rows(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    path = write_sweep(tmp_path, SMALL)
    local = run_sweep(path, tmp_path / "local", workers=2, quiet=True, log=lambda _: None)
    dask = run_sweep(path, tmp_path / "dask", workers=2, dask="local", quiet=True, log=print)
    assert local.ran == dask.ran == 10
    # The time of the plots and summary after the last case is kept (the benchmark reads it).
    assert 0.0 < local.summary_s and 0.0 < dask.summary_s
    a = {r["case_id"]: r for r in _jsonl(tmp_path / "local")}
    b = {r["case_id"]: r for r in _jsonl(tmp_path / "dask")}
    assert a.keys() == b.keys()
    for cid, row in a.items():
        # The same code on the same inputs: equal to the last bit, not just close.
        assert {k: row.get(k) for k in NUMERIC} == {k: b[cid].get(k) for k in NUMERIC}
        assert row["status"] == b[cid]["status"] == "ok"


class _LosesEveryTask(cf.Executor):
    """An executor whose every task is lost with its worker."""

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        future: cf.Future[Any] = cf.Future()
        future.set_exception(RuntimeError("worker lost"))
        return future


def test_plots_the_workers_could_not_draw_are_drawn_in_the_parent(tmp_path: Path) -> None:
    """The summary's plots go to the workers; one that comes back lost is drawn here, and
    the same files are written as with no executor at all."""
    path = write_sweep(tmp_path, SMALL)
    done = run_sweep(path, tmp_path / "out", workers=1, quiet=True, log=lambda _: None)
    rows, slopes = list(done.rows), list(done.slopes)
    for d in ("here", "lost"):
        (tmp_path / d).mkdir()
    here = _draw_plots(None, done.sweep, rows, slopes, tmp_path / "here")
    lost = _draw_plots(_LosesEveryTask(), done.sweep, rows, slopes, tmp_path / "lost")
    assert [p.name for p in lost] == [p.name for p in here] == ["convergence.png"]
    assert [p.name for p in done.files[:1]] == ["convergence.png"]
    assert all(p.stat().st_size > 10_000 for p in lost)


def test_interrupted_sweep_resumes_with_every_case_once(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, 'n = [3, 5, 7, 10]\nmethod = ["ci", "mi"]')
    out = tmp_path / "out"
    # One worker runs the cases in submission order (largest n first); the n = 7 cases raise
    # KeyboardInterrupt in the worker, which reaches the parent as Ctrl-C would.
    with pytest.raises(KeyboardInterrupt):
        run_sweep(path, out, workers=1, quiet=True, case_fn=interrupt_at_n7, log=print)
    first = _jsonl(out)
    assert 0 < len(first) < 8
    assert {r["n"] for r in first} <= {10, 5, 3}
    assert len(_csv(out)) == len(first)  # both files hold the same rows
    done = run_sweep(path, out, workers=2, quiet=True, log=print)
    assert done.resumed == len(first)
    assert done.ran == 8 - len(first)
    rows, csv_rows = _jsonl(out), _csv(out)
    assert sorted(r["case_id"] for r in rows) == sorted(c.case_id for c in load_sweep(path).cases)
    assert sorted(r["case_id"] for r in csv_rows) == sorted(r["case_id"] for r in rows)
    assert {r["case_id"]: r["finished_utc"] for r in first}.items() <= {
        r["case_id"]: r["finished_utc"] for r in rows
    }.items()  # the first run's rows are kept, not recomputed
    again = run_sweep(path, out, workers=2, quiet=True, log=print)
    assert (again.ran, again.resumed) == (0, 8)


def test_ctrl_c_on_the_command_line_leaves_consistent_files(tmp_path: Path) -> None:
    # Quadratic and cubic MI, densely sampled at n = 12 … 18: 0.2-0.5 s a case, so the
    # signal lands mid-sweep (it is sent after two rows, with six cases, about 2 s, to go).
    path = write_sweep(
        tmp_path,
        'n = [12, 14, 16, 18]\nmethod = ["mi"]\norder = [3, 4]',
        extra='[set]\ntoolpath.samples = "dense"',
    )
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "machine_sim.cli", "sweep", str(path), "--out", str(out)]
    # A background job of a non-interactive shell (CI started with `&`) ignores SIGINT, and
    # a child would inherit that; a handler is reset to the default across exec, so the sweep
    # starts with Ctrl-C's default, as in a terminal, however this test was started.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(
            [*cmd, "--workers", "1", "--quiet"],
            start_new_session=True,  # its own process group, as a terminal's foreground job
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    jsonl = out / "results.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if jsonl.is_file() and len(jsonl.read_bytes().splitlines()) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the parent and its workers
    output = proc.communicate(timeout=60)[0].decode()
    assert proc.returncode == 130, output
    assert "rerun the same command to resume" in output
    first = _jsonl(out)  # every line parses: no half-written row
    assert 2 <= len(first) < 8
    assert len(_csv(out)) == len(first)
    rerun = subprocess.run([*cmd, "--quiet"], capture_output=True, text=True, check=False)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    ids = [r["case_id"] for r in _jsonl(out)]
    assert sorted(ids) == sorted(c.case_id for c in load_sweep(path).cases)
    assert sorted(r["case_id"] for r in _csv(out)) == sorted(ids)


def test_a_crash_mid_row_is_repaired_on_the_next_run(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, 'n = [3, 5]\nmethod = ["mi"]')
    out = tmp_path / "out"
    run_sweep(path, out, workers=1, quiet=True, log=print)
    rows = _jsonl(out)
    # A crash between the two files of the last row, and one in the middle of a line:
    csv_text = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").write_text("".join(csv_text[:-1]))
    with (out / "results.jsonl").open("a") as f:
        f.write('{"case_id": "cut sh')
    files = ResultFiles(out)
    files.close()
    assert any("partial last line" in note for note in files.notes)
    assert [r["case_id"] for r in _jsonl(out)] == [r["case_id"] for r in rows]
    assert sorted(r["case_id"] for r in _csv(out)) == sorted(r["case_id"] for r in rows)
    restored = {r["case_id"]: r for r in _csv(out)}[rows[-1]["case_id"]]
    assert float(restored["e_interp_mm_range"]) == rows[-1]["e_interp_mm_range"]


def test_results_of_another_version_are_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("case_id,axes\n")
    with pytest.raises(OutputPathError, match=r"--out .*out: results\.csv has the columns of"):
        ResultFiles(out)
    (out / "results.csv").unlink()
    (out / "results.jsonl").write_text("not json\n")
    with pytest.raises(OutputPathError, match=r"results\.jsonl line 1 is not a JSON row"):
        ResultFiles(out)


def test_a_failing_case_is_recorded_and_fails_the_exit_code_only_when_asked(
    tmp_path: Path,
) -> None:
    path = write_sweep(tmp_path, 'n = [3, 5]\nmethod = ["ci", "mi"]')
    out = tmp_path / "out"
    assert main_sweep(path, out, workers=2, quiet=True, case_fn=fail_at_n5) == 0
    rows = {(r["n"], r["method"]): r for r in _jsonl(out)}
    assert len(rows) == 4
    for method in ("ci", "mi"):
        assert rows[(3, method)]["status"] == "ok"
        bad = rows[(5, method)]
        assert bad["status"] == "error"
        assert bad["error"].startswith("ScenarioError:") and "no such patch" in bad["error"]
        assert "Traceback" in bad["traceback"]
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["failed"]) == 2
    # Resumed (nothing reruns), and now asked to fail on error:
    assert main_sweep(path, out, workers=2, quiet=True, fail_on_error=True, case_fn=fail_at_n5) == 1


def test_convergence_slopes_on_the_paper_bicubic_patch(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, 'n = [5, 7, 10, 14]\nmethod = ["ci", "mi"]\norder = [2, 3]')
    out = run_sweep(path, tmp_path / "out", workers=2, quiet=True, log=print)
    p = {s["label"]: s["p"] for s in out.slopes}
    # The paper's measure (n + 1 samples a piece) on Table 5's patch, fitted over n = 5..14.
    # Linear CI is a chord: its error is h²κ/8 to leading order, p = 2; over these coarse n the
    # higher terms pull the fit to 1.85 (between the two largest n it is 1.93). Linear MI is a
    # screw motion whose end frames carry the surface normals, so its tool point matches the
    # tangent planes at both ends, like a circular arc: error O(h³), p = 3 (2.95 here), the
    # gain Tables 4 and 6 show (CI 0.0971 → 0.0276, MI 0.00399 → 0.00050 from n = 5 to 10).
    # Quadratic CI (a parabola through three points) is also O(h³). Quadratic MI with the
    # additive control of eq. (19) keeps linear MI's order, p ≈ 2.93, with half its constant.
    expected = {
        "linear CI": 1.848,
        "quadratic CI": 2.926,
        "linear MI": 2.953,
        "quadratic MI": 2.929,
    }
    assert p == pytest.approx(expected, abs=0.01)
    assert 1.7 < p["linear CI"] < 2.1
    assert min(p["linear MI"], p["quadratic MI"]) > p["linear CI"] + 0.8
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert {s["label"]: s["p"] for s in summary["slopes"]} == p
    assert summary["parameters"] == {"n": [5, 7, 10, 14], "method": ["ci", "mi"], "order": [2, 3]}
    assert (tmp_path / "out" / "convergence.png").stat().st_size > 10_000
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "| linear MI | 2.95 |" in md
    assert "- parameters: n = [5, 7, 10, 14], method = ['ci', 'mi'], order = [2, 3]" in md


def test_command_line_exit_code_for_a_bad_sweep_file(tmp_path: Path, capsys: Any) -> None:
    from machine_sim.cli import main

    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{BASE}"\nstage = "geometry"\n[parameters]\nn = ["five"]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    assert "[parameters] n" in capsys.readouterr().err
    assert not out.exists()  # nothing is written before the input is checked


def _in_the_way(tmp_path: Path) -> Path:
    blocker = tmp_path / "results.txt"
    blocker.write_text("a regular file\n")
    return blocker


@pytest.mark.parametrize(
    ("where", "match"),
    [
        (
            lambda blocker: blocker / "out",
            r"--out .*results\.txt/out: .*results\.txt is a regular file, so no directory can be",
        ),
        (
            lambda blocker: blocker / "deeper" / "out",
            r"--out .*results\.txt/deeper/out: .*results\.txt is a regular file",
        ),
        (lambda blocker: blocker, r"--out .*results\.txt: is a regular file; expected a directory"),
    ],
    ids=["under a file", "deeper under a file", "a file"],
)
def test_an_unusable_out_directory_is_refused_before_any_work(
    tmp_path: Path, where: Any, match: str
) -> None:
    path = write_sweep(tmp_path, 'n = [3]\nmethod = ["mi"]')
    blocker = _in_the_way(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(OutputPathError, match=match):
        run_sweep(path, where(blocker), workers=1, quiet=True, log=print)
    assert sorted(tmp_path.rglob("*")) == before  # no files left behind
    assert blocker.read_text() == "a regular file\n"


def test_an_unusable_out_directory_exits_2_on_the_command_line(tmp_path: Path, capsys: Any) -> None:
    from machine_sim.cli import main

    path = write_sweep(tmp_path, 'n = [3]\nmethod = ["mi"]')
    out = _in_the_way(tmp_path) / "out"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: " in err and "is a regular file" in err


@pytest.mark.skipif(
    not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root may write anywhere"
)
def test_a_read_only_out_directory_is_refused(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, 'n = [3]\nmethod = ["mi"]')
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputPathError, match=r"locked is not writable"):
            run_sweep(path, locked / "out", workers=1, quiet=True, log=print)
        assert not (locked / "out").exists()
    finally:
        locked.chmod(0o700)


def test_bad_executor_options_are_refused_before_any_work(tmp_path: Path) -> None:
    from machine_sim.errors import ScenarioError

    path = write_sweep(tmp_path, 'n = [3]\nmethod = ["mi"]')
    out = tmp_path / "out"
    with pytest.raises(ScenarioError, match=r"--workers 0: expected a whole number >= 1"):
        run_sweep(path, out, workers=0, quiet=True, log=print)
    with pytest.raises(ScenarioError, match=r"--dask 'localhost': expected 'local' or an"):
        run_sweep(path, out, dask="localhost", quiet=True, log=print)
    assert not out.exists()


_LOADED = (
    "import os, sys\n"
    "{env}"
    "import machine_sim.sweep.warm\n"
    "from machine_sim.geometry.patch_kernel import nearest_newton\n"
    "from g4._dq_kernel import slerp_rows\n"
    "print(len(nearest_newton.signatures), len(slerp_rows.signatures),\n"
    "      int({var!r} in os.environ), int('matplotlib.pyplot' in sys.modules))\n"
)


@pytest.mark.parametrize(("stage", "warmed"), [("geometry", True), ("machine", True), ("", False)])
def test_the_forkservers_preload_warms_the_kernels_of_the_stage(stage: str, warmed: bool) -> None:
    """Importing `machine_sim.sweep.warm` with the stage in the environment (as the sweep's
    forkserver does) leaves the kernels a case calls, and pyplot for the summary's plots,
    loaded; without it, the import does nothing (the parent imports it too). The variable is
    gone after it."""
    env = f"os.environ[{STAGE_VARIABLE!r}] = {stage!r}\n" if stage else ""
    out = subprocess.run(
        [sys.executable, "-c", _LOADED.format(env=env, var=STAGE_VARIABLE)],
        capture_output=True,
        text=True,
        check=True,
        env={k: v for k, v in os.environ.items() if k != STAGE_VARIABLE},
    ).stdout.split()
    kernels, left, pyplot = out[:2], out[2], out[3]
    assert [int(x) > 0 for x in kernels] == [warmed, warmed]
    assert pyplot == str(int(warmed))
    assert left == "0"  # read once: the workers forked from it do not warm again


_DASK_WORKERS = """
import os, sys
from machine_sim.sweep import open_executor

def probe():
    from machine_sim.sweep import warm
    with open("/proc/self/environ", "rb") as f:  # what glibc read when the process began
        started_with = f.read().split(b"\\0")
    trim = any(v.startswith(b"MALLOC_TRIM_THRESHOLD_=") for v in started_with)
    return warm.warmed_in is not None and warm.warmed_in != os.getpid(), trim

if __name__ == "__main__":
    with open_executor(2, "local", "geometry") as (executor, _):
        print(*[executor.submit(probe).result() for _ in range(2)])
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and forkserver: Linux")
def test_dask_local_workers_fork_from_the_warmed_forkserver_without_the_trim_variable(
    tmp_path: Path,
) -> None:
    """A Dask LocalCluster's workers fork from the forkserver that imported the pipeline and
    warmed the stage (not one with distributed's own preload, from which each worker
    imported and warmed on its own, 1 s a cluster start), and started without the nanny's
    ``MALLOC_TRIM_THRESHOLD_`` (with it a machine case ran 10-20 % slower). In a fresh
    process: a process has one forkserver, and this one's may have started already."""
    pytest.importorskip("distributed")
    script = tmp_path / "probe.py"
    script.write_text(_DASK_WORKERS)
    out = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, check=True, timeout=120
    ).stdout.split()
    assert out == ["(True,", "False)", "(True,", "False)"]
