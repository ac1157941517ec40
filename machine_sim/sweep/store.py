"""The result store: ``results.jsonl`` and ``results.csv``, appended to as cases finish.

The parent appends each finished case to both files at once, one ``write`` call per row
followed by ``fsync``, with SIGINT held off between the two files. Rows are keyed by
`case_id`, so a rerun of the same command skips every case already written: an interrupted
sweep resumes and loses nothing. Opening the store repairs what a crash can leave (a partial
last line, a row in one file only); `check_out_dir` refuses a directory that cannot be
written before any case runs, and creates nothing.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import signal
import threading
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from machine_sim.errors import OutputPathError
from machine_sim.sweep.columns import COLUMNS, VERSIONED

__all__ = ["ResultFiles", "check_out_dir"]

# How each column reads back from the CSV; every other column is a float.
_INT_COLUMNS = {"n", "order", "delay_cycles"}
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
    "model",
    "structure",
    "mode",
    "finished_utc",
    "host",
    "python",
    *(f"v_{p}" for p in VERSIONED),
    "code_hash",
    "error",
}


def check_out_dir(out: Path, option: str = "--out") -> None:
    """Raise `OutputPathError` unless ``out`` is a writable directory or can be made one:
    it is not a file, no existing parent of it is a file, and its nearest existing ancestor
    is writable. Creates nothing, so a refused sweep leaves no files behind."""
    if out.exists() and not out.is_dir():
        raise OutputPathError(option, str(out), f"is {_kind(out)}; expected a directory")
    existing = out
    while not existing.exists() and existing.parent != existing:
        existing = existing.parent
    if not existing.is_dir():  # a file in the way: "out/results.csv/x"
        raise OutputPathError(
            option, str(out), f"{existing} is {_kind(existing)}, so no directory can be made here"
        )
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputPathError(option, str(out), f"{existing} is not writable")


def _kind(path: Path) -> str:
    return "a regular file" if path.is_file() else "not a directory"


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Hold Ctrl-C off while a row goes to both files, so it cannot split a row between them;
    it takes effect when the block ends.

    A Python-level handler, not a signal mask: the OS may deliver SIGINT to any thread that
    does not block it (the pool's own threads), but Python runs handlers in the main thread
    only, so swapping the handler for the block's duration is what keeps the row whole.
    """
    if threading.current_thread() is not threading.main_thread():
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


def _json_line(row: dict[str, Any]) -> bytes:
    return (json.dumps(row, sort_keys=True, allow_nan=True) + "\n").encode()


def _append(path: Path, data: bytes) -> None:
    """Append ``data`` with one write call (the loop only guards against a short write),
    then fsync, so a row is on disk before the next one starts."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    finally:
        os.close(fd)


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


def _lock(out: Path) -> IO[str]:
    """An exclusive lock on ``out/.lock``, held while the file stays open: a second sweep
    writing to the same directory would interleave rows."""
    lock = (out / ".lock").open("w")
    try:
        import fcntl  # noqa: PLC0415

        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:  # not POSIX: no lock
        pass
    except OSError:
        lock.close()
        raise OutputPathError("--out", str(out), "another sweep is writing here") from None
    return lock


class ResultFiles:
    """``results.jsonl`` and ``results.csv`` in one directory, appended to row by row.

    The JSON-lines file is the record (typed values, tracebacks); the CSV has the same rows
    for spreadsheets. Opening repairs what a crash can leave: a partial last line is cut and
    a row that reached only one file is copied to the other. A lock keeps a second sweep out.
    """

    def __init__(self, out: Path) -> None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputPathError("--out", str(out), exc.strerror or str(exc)) from None
        self.dir = out
        self.jsonl = out / "results.jsonl"
        self.csv = out / "results.csv"
        self._lock = _lock(out)
        self.notes: list[str] = []
        for f in (self.jsonl, self.csv):
            if _drop_partial_tail(f):
                self.notes.append(f"{f}: dropped a partial last line")
        self.rows = self._jsonl_rows()
        csv_rows = self._csv_rows()
        for cid, row in csv_rows.items():  # in the CSV only: the JSON file was lost
            if cid not in self.rows:
                self.rows[cid] = row
                _append(self.jsonl, _json_line(row))
        for cid, row in self.rows.items():  # written to the JSON file only (crash between)
            if cid not in csv_rows:
                _append(self.csv, _csv_line(row))

    def _jsonl_rows(self) -> dict[str, dict[str, Any]]:
        rows: dict[str, dict[str, Any]] = {}
        if not self.jsonl.is_file():
            return rows
        for i, line in enumerate(self.jsonl.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as exc:
                self.close()
                raise OutputPathError(
                    "--out", str(self.dir), f"{self.jsonl.name} line {i} is not a JSON row: {exc}"
                ) from None
            rows[row["case_id"]] = row
        return rows

    def _csv_rows(self) -> dict[str, dict[str, Any]]:
        if not self.csv.is_file() or self.csv.stat().st_size == 0:
            _append(self.csv, _csv_line(dict(zip(COLUMNS, COLUMNS, strict=True))))
            return {}
        with self.csv.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            found = tuple(reader.fieldnames or ())
            if found != COLUMNS:
                self.close()
                raise OutputPathError(
                    "--out",
                    str(self.dir),
                    f"{self.csv.name} has the columns of another version (found {len(found)} "
                    f"columns, expected {len(COLUMNS)}); use another directory",
                )
            return {r["case_id"]: _from_csv(r) for r in reader}

    def append(self, row: dict[str, Any]) -> None:
        """Write one finished case to both files, stamped with the time it finished."""
        row = {**row, "finished_utc": datetime.now(UTC).isoformat(timespec="seconds")}
        with _sigint_held():
            _append(self.jsonl, _json_line(row))
            _append(self.csv, _csv_line(row))
        self.rows[row["case_id"]] = row

    def close(self) -> None:
        self._lock.close()
