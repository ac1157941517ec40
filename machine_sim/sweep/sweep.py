"""Parameter sweeps: the cartesian product of scenario parameters, run on a process pool or Dask.

A sweep file is TOML, as strict as a scenario file::

    name = "sweep_convergence"          # optional (default: the file's stem)
    description = "..."                 # optional
    base = "paper_bicubic.toml"         # a scenario file, relative to the sweep file
    stage = "geometry"                  # "geometry" (interpolation error only) or "machine"

    [axes]                              # each key a non-empty list; the sweep is their product
    n = [3, 5, 7, 10, 14, 20]
    method = ["ci", "mi"]
    order = [2, 3, 4, 5]

    [set]                               # optional: fixed overrides, laid out as in a scenario
    toolpath.samples = "dense"

The axes are the names in `AXES`. Combinations that do not exist (CI of order 4, the axis
method on the geometry stage) are skipped with their reason, printed and written to
``summary.json``; every other problem is a `ScenarioError` that names the file and the key.

Execution: every case goes through one `concurrent.futures.Executor` code path, whatever runs
it: a local `ProcessPoolExecutor`, an existing Dask cluster or a Dask ``LocalCluster`` on the
loopback interface. A task is plain data (the case's scenario as a dict and its parameters);
the worker rebuilds the surface, the pieces and the MuJoCo model itself.

Results: the parent appends each finished case to ``results.jsonl`` and ``results.csv`` at
once, one ``write`` call per row followed by ``fsync``, with SIGINT held off between the two
files. A case is keyed by a hash of what determines its result (`case_id`), so rerunning the
same command skips every case already written: an interrupted sweep resumes and loses nothing.
A case that raises is written with its error (and not retried on resume); the rest go on.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import copy
import csv
import hashlib
import io
import json
import math
import multiprocessing
import os
import platform
import signal
import socket
import sys
import time
import tomllib
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import cache
from importlib import metadata
from itertools import product
from pathlib import Path
from typing import Any, cast

from machine_sim._paths import REPO_ROOT
from machine_sim.errors import MachineSimError, ScenarioError
from machine_sim.geometry.toolpath import ORDERS, method_label
from machine_sim.scenario import Scenario, SurfaceSpec, load_scenario, parse_scenario

__all__ = [
    "AXES",
    "COLUMNS",
    "Case",
    "Sweep",
    "SweepOutcome",
    "load_sweep",
    "main_sweep",
    "run_case",
    "run_sweep",
]

STAGES = ("geometry", "machine")
# Axis name → where it lives in a scenario file.
AXES: dict[str, tuple[str, ...]] = {
    "surface": ("surface", "paper"),
    "n": ("toolpath", "n"),
    "method": ("toolpath", "method"),
    "order": ("toolpath", "order"),
    "direction": ("toolpath", "direction"),
    "quadratic_control": ("toolpath", "quadratic_control"),
    "samples": ("toolpath", "samples"),
    "feed_mm_min": ("machine", "feed_mm_min"),
    "feed_scheduling": ("machine", "feed_scheduling"),
    "servo_rate_hz": ("machine", "servo_rate_hz"),
    "corner_tolerance_mm": ("machine", "corner_tolerance_mm"),
    "velocity_scale": ("machine", "limits", "velocity_scale"),
    "acceleration_scale": ("machine", "limits", "acceleration_scale"),
    "jerk_scale": ("machine", "limits", "jerk_scale"),
}
# Axes that cannot change a stage's result: sweeping them only repeats cases, so it is an error.
_IRRELEVANT = {
    "geometry": {k for k, p in AXES.items() if p[0] == "machine"},
    "machine": {"samples"},  # the machine stage measures every servo sample
}
# Orders each method exists in; "axis" is straight lines in machine axes, linear only.
_ORDERS: dict[str, tuple[int, ...]] = {**ORDERS, "axis": (2,)}
_TOP_KEYS = ("name", "description", "base", "stage", "axes", "set")

SERIES = ("e_interp_mm", "e_jerk_mm", "e_servo_mm", "e_total_mm", "e_orient_deg", "lag_mm")
STATS = ("max_neg", "max_pos", "range", "rms", "max_abs")
VERSIONED = ("machine-sim", "numpy", "scipy", "pydantic", "mujoco", "ruckig")
COLUMNS: tuple[str, ...] = (
    "case_id",
    "sweep",
    "stage",
    "status",
    "label",
    *AXES,
    *(f"{s}_{k}" for s in SERIES for k in STATS),
    "cycle_time_s",
    "cutting_time_s",
    "wall_s",
    "finished_utc",
    "host",
    "python",
    *(f"v_{p}" for p in VERSIONED),
    "code_hash",
    "error",
)
_INT_COLUMNS = {"n", "order"}
_BOOL_COLUMNS = {"feed_scheduling"}
_STR_COLUMNS = {
    "case_id",
    "sweep",
    "stage",
    "status",
    "label",
    "surface",
    "method",
    "direction",
    "quadratic_control",
    "samples",
    "finished_utc",
    "host",
    "python",
    *(f"v_{p}" for p in VERSIONED),
    "code_hash",
    "error",
}


# ---------------------------------------------------------------------------------------------
# The sweep file and its cases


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
    """A validated sweep file: the cases to run and the ones skipped, with their reasons."""

    path: Path
    name: str
    description: str
    base: Path
    stage: str
    axes: dict[str, list[Any]]
    cases: list[Case]
    skipped: list[dict[str, Any]] = field(default_factory=list)  # {"params", "reason"}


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
    d = copy.deepcopy(base)
    for key, value in values.items():
        if key == "surface":  # a paper patch replaces whatever control points the base had
            surf = d.setdefault("surface", {})
            for k in ("control_points_mm", "control_points_h"):
                surf.pop(k, None)
        _set_path(d, AXES[key], value)
    return d


def _params(sc: Scenario) -> dict[str, Any]:
    """The value of every axis for one scenario, whether or not it is swept."""
    out: dict[str, Any] = {}
    dump = sc.model_dump(mode="json")
    for key, path in AXES.items():
        v: Any = dump
        for p in path:
            v = v[p]
        out[key] = v
    if out["surface"] is None:
        out["surface"] = _surface(sc).build().name
    return out


def _surface(sc: Scenario) -> SurfaceSpec:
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
    text = json.dumps(key, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _skip_reason(stage: str, method: str, order: int) -> str | None:
    if stage == "geometry" and method == "axis":
        return "method 'axis' (straight lines in machine axes) only exists on the machine stage"
    valid = _ORDERS.get(method)
    if valid is not None and order not in valid:
        names = ", ".join(str(k) for k in valid)
        return f"order {order} is not available for method {method!r} (valid orders: {names})"
    return None


def _read_toml(path: Path, what: str) -> dict[str, Any]:
    if not path.is_file():
        raise ScenarioError(f"{path}: no such {what} file")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text: {exc}") from None


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and expand its cases; problems are `ScenarioError`s."""
    p = Path(path)
    data = _read_toml(p, "sweep")
    for key in data:
        if key not in _TOP_KEYS:
            raise ScenarioError(f"{p}: {key}: unknown key (valid keys: {', '.join(_TOP_KEYS)})")
    for key in ("base", "stage", "axes"):
        if key not in data:
            raise ScenarioError(f"{p}: {key}: missing (required)")
    for key in ("name", "description", "base", "stage"):
        if key in data and not isinstance(data[key], str):
            raise ScenarioError(f"{p}: {key} = {data[key]!r}: expected a string")
    stage = data["stage"]
    if stage not in STAGES:
        raise ScenarioError(f"{p}: stage = {stage!r}: expected one of {', '.join(STAGES)}")
    base_path = (p.parent / data["base"]).resolve()
    if not base_path.is_file():
        raise ScenarioError(f"{p}: base = {data['base']!r}: no such scenario file ({base_path})")
    _surface(load_scenario(base_path))  # the base must be valid: errors name the base file
    base = _read_toml(base_path, "scenario")
    overrides = data.get("set", {})
    if not isinstance(overrides, dict):
        raise ScenarioError(f"{p}: set = {overrides!r}: expected a table")
    base = _merge(base, overrides)
    parse_scenario(base, where=f"{p}: [set]")

    axes_raw = data["axes"]
    if not isinstance(axes_raw, dict) or not axes_raw:
        raise ScenarioError(f"{p}: [axes]: expected a table of at least one list")
    axes: dict[str, list[Any]] = {}
    for key, values in axes_raw.items():
        where = f"{p}: [axes] {key}"
        if key not in AXES:
            raise ScenarioError(f"{where}: unknown axis (valid axes: {', '.join(AXES)})")
        if key in _IRRELEVANT[stage]:
            raise ScenarioError(
                f"{where}: does not change the result of a {stage} sweep; "
                f"set it in the base scenario or use stage = "
                f"{'machine' if stage == 'geometry' else 'geometry'!r}"
            )
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where} = {values!r}: expected a non-empty list")
        seen: list[Any] = []
        for v in values:
            if v in seen:
                raise ScenarioError(f"{where} = {values!r}: {v!r} is listed twice")
            seen.append(v)
            # Each value on its own, with a method and an order that exist together (order 2
            # exists for every method, method "mi" for every order), so that only the value
            # is judged here; combinations are judged below.
            single = {key: v}
            if key == "order":
                single["method"] = "mi"
            elif key == "method":
                single["order"] = 2
            parse_scenario(_with(base, single), where=where)
        axes[key] = values

    name = data.get("name") or p.stem
    cases: list[Case] = []
    skipped: list[dict[str, Any]] = []
    ids: set[str] = set()
    keys = list(axes)
    for combo in product(*(axes[k] for k in keys)):
        values = dict(zip(keys, combo, strict=True))
        d = _with(base, values)
        tp = d.get("toolpath", {})
        reason = _skip_reason(stage, tp.get("method", "mi"), tp.get("order", 2))
        if reason is not None:
            skipped.append({"params": values, "reason": reason})
            continue
        sc = parse_scenario(d, where=f"{p}: case {values}")
        cid = case_id(stage, sc)
        if cid in ids:  # e.g. the surface axis naming the base's own patch twice
            raise ScenarioError(f"{p}: [axes]: case {values} repeats an earlier case")
        ids.add(cid)
        sc = sc.model_copy(update={"name": f"{name}[{cid}]"})
        cases.append(Case(cid, _params(sc), sc.model_dump(mode="json")))
    if not cases:
        raise ScenarioError(f"{p}: [axes]: every combination is skipped; nothing to run")
    return Sweep(p, name, data.get("description", ""), base_path, stage, axes, cases, skipped)


# ---------------------------------------------------------------------------------------------
# The worker side: plain data in, one row out


@cache
def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in VERSIONED:
        try:
            out[f"v_{pkg}"] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[f"v_{pkg}"] = ""
    out["code_hash"] = _code_hash()
    return out


def _code_hash() -> str:
    """A hash of the source that computes a row (``machine_sim``, ``g4``, ``models``): the
    version number does not change between commits, this does."""
    root = REPO_ROOT
    h = hashlib.sha256()
    for sub, pattern in (("machine_sim", "*.py"), ("g4", "*.py"), ("models", "*")):
        for f in sorted((root / sub).rglob(pattern)):
            if f.is_file() and "__pycache__" not in f.parts:
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _geometry(sc: Scenario) -> dict[str, Any]:
    from machine_sim.evaluate.metrics import interpolation_error  # noqa: PLC0415
    from machine_sim.geometry.toolpath import build_pieces  # noqa: PLC0415

    tp = sc.toolpath
    pieces = build_pieces(
        _surface(sc).build(),
        tp.n,
        tp.method,
        tp.order,
        direction=tp.direction,
        control=tp.quadratic_control,
    )
    st = interpolation_error(pieces, tp.samples, clamp=_surface(sc).clamp).stats
    stats = {**st.as_dict(), "max_abs": max(st.max_neg, st.max_pos)}
    return {"label": pieces.label, **{f"e_interp_mm_{k}": stats[k] for k in STATS}}


def _machine(sc: Scenario) -> dict[str, Any]:
    from machine_sim.run import run_scenario  # noqa: PLC0415

    report = cast(dict[str, Any], run_scenario(sc, progress=False).report)
    row: dict[str, Any] = {
        "label": report["method"],
        "cycle_time_s": report["cycle_time_s"],
        "cutting_time_s": report["cutting_time_s"],
    }
    for series in SERIES:
        for k in STATS:
            row[f"{series}_{k}"] = report["errors"][series][k]
    return row


def _label(method: str, order: int) -> str:
    return "linear axis" if method == "axis" else method_label(method, order)


def run_case(task: dict[str, Any]) -> dict[str, Any]:
    """Run one case in a worker and return its row. An `Exception` becomes a row with
    ``status = "error"``; KeyboardInterrupt and SystemExit pass through to the parent."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {
        "case_id": task["case_id"],
        "sweep": task["sweep"],
        "stage": task["stage"],
        **task["params"],
        "label": _label(task["params"]["method"], task["params"]["order"]),
    }
    try:
        sc = parse_scenario(task["scenario"], where=task["where"])
        row |= _geometry(sc) if task["stage"] == "geometry" else _machine(sc)
        row["status"] = "ok"
    except Exception as exc:
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc()
    row["wall_s"] = time.perf_counter() - t0
    row["host"] = socket.gethostname()
    row |= _versions()
    return row


# ---------------------------------------------------------------------------------------------
# The results files


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Hold Ctrl-C off while a row goes to both files, so it cannot split a row between them;
    it takes effect when the block ends.

    A Python-level handler, not a signal mask: the OS may deliver SIGINT to any thread that
    does not block it (the pool's own threads), but Python runs handlers in the main thread
    only, so swapping the handler for the block's duration is what keeps the row whole.
    """
    if not threading_main():
        yield
        return
    pending: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if pending:
            if callable(old):
                old(signal.SIGINT, None)
            else:
                raise KeyboardInterrupt


def threading_main() -> bool:
    import threading  # noqa: PLC0415

    return threading.current_thread() is threading.main_thread()


def _csv_line(row: dict[str, Any]) -> bytes:
    buf = io.StringIO()
    cells = []
    for c in COLUMNS:
        v = row.get(c)
        if v is None:
            cells.append("")
        elif isinstance(v, float):
            cells.append(repr(v))  # round-trips exactly
        elif c == "error":
            cells.append(" | ".join(str(v).splitlines()))  # one physical line per row
        else:
            cells.append(str(v))
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue().encode()


def _from_csv(cells: dict[str, str]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for c, v in cells.items():
        if c in _STR_COLUMNS:
            row[c] = v if v != "" or c != "error" else None
        elif v == "":
            row[c] = None
        elif c in _INT_COLUMNS:
            row[c] = int(v)
        elif c in _BOOL_COLUMNS:
            row[c] = v == "True"
        else:
            row[c] = float(v)
    return row


def _drop_partial_tail(path: Path) -> bool:
    """Cut a last line that has no newline (a write cut short by a crash); True if cut."""
    if not path.is_file() or path.stat().st_size == 0:
        return False
    data = path.read_bytes()
    if data.endswith(b"\n"):
        return False
    with path.open("r+b") as f:
        f.truncate(data.rfind(b"\n") + 1)
    return True


class ResultFiles:
    """``results.jsonl`` and ``results.csv`` in one directory, appended to row by row.

    The JSON-lines file is the record (typed values, tracebacks); the CSV has the same rows
    for spreadsheets. Opening repairs what a crash can leave: a partial last line is cut and
    a row that reached only one file is copied to the other. A lock keeps a second sweep out.
    """

    def __init__(self, out: Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.dir = out
        self.jsonl = out / "results.jsonl"
        self.csv = out / "results.csv"
        self._lock = (out / ".lock").open("w")
        try:
            import fcntl  # noqa: PLC0415

            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # not POSIX: no lock
            pass
        except OSError:
            self._lock.close()
            raise MachineSimError(f"{out}: another sweep is writing here") from None
        self.notes: list[str] = []
        for f in (self.jsonl, self.csv):
            if _drop_partial_tail(f):
                self.notes.append(f"{f}: dropped a partial last line")
        self.rows: dict[str, dict[str, Any]] = {}
        if self.jsonl.is_file():
            for i, line in enumerate(self.jsonl.read_text(encoding="utf-8").splitlines(), 1):
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError as exc:
                    raise ScenarioError(f"{self.jsonl}:{i}: not a JSON row: {exc}") from None
                self.rows[row["case_id"]] = row
        csv_rows = self._csv_rows()
        for cid, row in csv_rows.items():  # in the CSV only: the JSON file was lost
            if cid not in self.rows:
                self.rows[cid] = row
                self._write(self.jsonl, self._json_line(row))
        for cid, row in self.rows.items():  # written to the JSON file only (crash between)
            if cid not in csv_rows:
                self._write(self.csv, _csv_line(row))

    def _csv_rows(self) -> dict[str, dict[str, Any]]:
        if not self.csv.is_file() or self.csv.stat().st_size == 0:
            self._write(self.csv, _csv_line(dict(zip(COLUMNS, COLUMNS, strict=True))))
            return {}
        with self.csv.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            if tuple(reader.fieldnames or ()) != COLUMNS:
                raise ScenarioError(
                    f"{self.csv}: its columns are not this version's; use another --out "
                    f"directory (found {len(reader.fieldnames or ())} columns, "
                    f"expected {len(COLUMNS)})"
                )
            return {r["case_id"]: _from_csv(r) for r in reader}

    @staticmethod
    def _json_line(row: dict[str, Any]) -> bytes:
        return (json.dumps(row, sort_keys=True, allow_nan=True) + "\n").encode()

    @staticmethod
    def _write(path: Path, data: bytes) -> None:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            view = memoryview(data)
            while view:  # one write call; the loop only guards against a short write
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)

    def append(self, row: dict[str, Any]) -> None:
        row = {**row, "finished_utc": datetime.now(UTC).isoformat(timespec="seconds")}
        with _sigint_held():
            self._write(self.jsonl, self._json_line(row))
            self._write(self.csv, _csv_line(row))
        self.rows[row["case_id"]] = row

    def close(self) -> None:
        self._lock.close()


# ---------------------------------------------------------------------------------------------
# Executors


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def open_executor(workers: int | None, dask: str | None) -> Iterator[tuple[cf.Executor, str]]:
    """The executor every case goes through, and a description of it.

    * ``dask=None``: a local `ProcessPoolExecutor` of ``workers`` processes (default: the
      cores this process may use), started by forkserver so no thread of the parent (the
      progress bar's monitor) is forked.
    * ``dask="local"``: a Dask ``LocalCluster`` of ``workers`` single-threaded worker
      processes on 127.0.0.1, no dashboard; shut down on exit.
    * ``dask="tcp://host:port"``: an existing Dask scheduler; ``workers`` is not used.
    """
    if workers is not None and workers < 1:
        raise ScenarioError(f"--workers {workers}: expected a whole number >= 1")
    n = workers or default_workers()
    if dask is None:
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
        if ctx.get_start_method() == "forkserver":
            # Workers fork from a server that has imported numpy, scipy and the pipeline once,
            # instead of each importing them on its first case (about 1 s a worker).
            ctx.set_forkserver_preload(
                ["machine_sim.evaluate.metrics", "machine_sim.geometry.toolpath"]
            )
        pool = cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)
        try:
            yield pool, f"local process pool of {n}"
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
        return
    try:
        from distributed import Client, LocalCluster  # noqa: PLC0415
    except ImportError:
        raise MachineSimError(
            "--dask needs dask.distributed: pip install 'machine-sim[dask]'"
        ) from None
    if dask == "local":
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        client = Client(cluster)
        what = f"Dask LocalCluster of {n} on 127.0.0.1"
    else:
        if not dask.startswith(("tcp://", "tls://", "ucx://", "inproc://")):
            raise ScenarioError(f"--dask {dask!r}: expected 'local' or an address tcp://host:port")
        cluster = None
        try:
            client = Client(dask, timeout=30)
        except OSError as exc:
            raise MachineSimError(f"--dask {dask}: cannot reach the scheduler: {exc}") from None
        n_workers = len(client.scheduler_info().get("workers", {}))
        what = f"Dask cluster at {dask} ({n_workers} workers)"
    executor = client.get_executor()
    try:
        yield executor, what
    finally:
        executor.shutdown(wait=False)
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------------------------------
# Running a sweep


@dataclass
class SweepOutcome:
    """What a run did: counts, the rows of this sweep's cases, and the summary files."""

    sweep: Sweep
    ran: int = 0
    resumed: int = 0
    failed: list[dict[str, Any]] = field(default_factory=list)
    lost: list[tuple[str, str]] = field(default_factory=list)  # (case_id, why)
    rows: list[dict[str, Any]] = field(default_factory=list)
    slopes: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)


def _cost(case: Case) -> float:
    """A rough relative cost, to start the heaviest cases first (so the last to finish is a
    short one): pieces ∝ n², each of a cost that grows with the order."""
    p = case.params
    return float(p["n"]) ** 2 * p["order"]


def run_sweep(
    path: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    quiet: bool = False,
    case_fn: Callable[[dict[str, Any]], dict[str, Any]] = run_case,
    log: Callable[[str], None] = print,
) -> SweepOutcome:
    """Run every case of a sweep file not yet in ``out``, then write the summary files.

    ``case_fn`` runs one task in a worker (default `run_case`); it must be picklable (a
    module-level function). KeyboardInterrupt stops the sweep with the files consistent."""
    sweep = load_sweep(path)
    outcome = SweepOutcome(sweep)
    files = ResultFiles(Path(out))
    try:
        for note in files.notes:
            log(note)
        todo = [c for c in sweep.cases if c.case_id not in files.rows]
        outcome.resumed = len(sweep.cases) - len(todo)
        log(
            f"sweep {sweep.name} ({sweep.stage}): {len(sweep.cases)} cases, "
            f"{len(sweep.skipped)} skipped, {outcome.resumed} already in {files.jsonl}"
        )
        reasons: dict[str, int] = {}
        for s in sweep.skipped:
            reasons[s["reason"]] = reasons.get(s["reason"], 0) + 1
        for reason, count in reasons.items():
            log(f"  skipped {count}: {reason}")
        if todo:
            _execute(sweep, todo, files, outcome, workers, dask, quiet, case_fn, log)
        from machine_sim.sweep.plots import write_summary  # noqa: PLC0415

        ids = {c.case_id for c in sweep.cases}
        outcome.rows = [r for cid, r in files.rows.items() if cid in ids]
        stale = len(files.rows) - len(outcome.rows)
        if stale:
            log(f"  {stale} rows in {files.jsonl} are not cases of this sweep; not summarised")
        outcome.failed = [r for r in outcome.rows if r.get("status") != "ok"]
        outcome.slopes, outcome.files = write_summary(sweep, outcome.rows, Path(out))
    finally:
        files.close()
    return outcome


def _execute(
    sweep: Sweep,
    todo: list[Case],
    files: ResultFiles,
    outcome: SweepOutcome,
    workers: int | None,
    dask: str | None,
    quiet: bool,
    case_fn: Callable[[dict[str, Any]], dict[str, Any]],
    log: Callable[[str], None],
) -> None:
    from tqdm import tqdm  # noqa: PLC0415

    todo = sorted(todo, key=_cost, reverse=True)
    with open_executor(workers, dask) as (executor, what):
        log(f"  running {len(todo)} on a {what}")
        futures = {executor.submit(case_fn, c.task(sweep)): c for c in todo}
        bar = tqdm(
            total=len(todo),
            unit="case",
            disable=quiet or not sys.stderr.isatty(),
            dynamic_ncols=True,
        )
        failed = 0
        try:
            for fut in cf.as_completed(futures):
                case = futures[fut]
                try:
                    row = fut.result()
                except Exception as exc:  # the worker, not the case: retried on a rerun
                    outcome.lost.append((case.case_id, f"{type(exc).__name__}: {exc}"))
                    bar.update()
                    continue
                files.append(row)
                outcome.ran += 1
                if row.get("status") != "ok":
                    failed += 1
                    bar.set_postfix(failed=failed)
                bar.update()
        except KeyboardInterrupt:
            written = outcome.resumed + outcome.ran
            bar.close()
            log(
                f"interrupted: {written} of {len(sweep.cases)} cases are in {files.jsonl}; "
                f"rerun the same command to resume"
            )
            raise
        finally:
            for fut in futures:
                fut.cancel()
            bar.close()


def main_sweep(
    args: argparse.Namespace,
    case_fn: Callable[[dict[str, Any]], dict[str, Any]] = run_case,
) -> int:
    """``machine-sim sweep``: 0 done; 1 with ``--fail-on-error`` when a case failed, or when
    cases were lost with their worker (rerun to retry them); `ScenarioError` for bad input."""
    t0 = time.perf_counter()
    o = run_sweep(
        args.sweep,
        args.out,
        workers=args.workers,
        dask=args.dask,
        quiet=args.quiet,
        case_fn=case_fn,
    )
    for s in o.slopes:
        if s["p"] is not None:
            print(f"  {s['label']:<32} p = {s['p']:.2f}  (n = {s['n'][0]}..{s['n'][-1]})")
    for r in o.failed:
        first = "".join(str(r.get("error") or "").splitlines()[:1])
        print(f"  failed {r['case_id']} {r['label']} n={r['n']}: {first}")
    for cid, why in o.lost:
        print(f"  lost {cid}: {why}")
    print(
        f"{len(o.rows)} of {len(o.sweep.cases)} cases done ({o.ran} now, {o.resumed} before), "
        f"{len(o.failed)} failed, {len(o.lost)} lost, in {time.perf_counter() - t0:.1f} s; "
        f"wrote {', '.join(str(f) for f in o.files)}"
    )
    if o.lost:
        print("some cases were lost with their worker; rerun the same command to retry them")
        return 1
    if o.failed and args.fail_on_error:
        return 1
    return 0


def fit_slope(n: Sequence[float], err: Sequence[float | None]) -> float | None:
    """The convergence order p of err ∝ n^-p: least squares on (log n, log err). None with
    fewer than two usable points (a zero or non-finite error has no logarithm)."""
    pts = [
        (a, b) for a, b in zip(n, err, strict=True) if b is not None and b > 0 and math.isfinite(b)
    ]
    if len({a for a, _ in pts}) < 2:
        return None
    xs = [math.log(a) for a, _ in pts]
    ys = [math.log(b) for _, b in pts]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True))
    return -sxy / sxx
