"""A long pass's σ at its servo samples, held in a temporary file and read a window at a time.

A planned pass is its σ at every servo sample (`feed.TimedPass`): 8 bytes a sample, 69 MB
for a 2-hour program at 1 kHz, the one array of a report-only run that grows with the
program once it is planned. The stages after the planner read it a window at a time
(`TimedPass.window`, in order), so a pass longer than `SPILL_SAMPLES` is written to an
unlinked temporary file once planned (`spilled`), and each read is one ``pread`` of the
slice: the values are the planner's own, bit for bit, and the run's resident memory no
longer holds them. The file's pages go to the page cache, which the system frees under
pressure; they are not the process's.

`SpilledSamples` supports what the run does with a timed pass's σ: ``len``, a slice
(``sigma[a:b]``, an ndarray) and ``np.asarray`` (the whole array, read back). It pickles
as the array itself: a split run's worker (another process or machine) gets the values.
"""

from __future__ import annotations

import os
import tempfile
from typing import Any

import numpy as np

__all__ = ["SPILL_SAMPLES", "SpilledSamples", "spilled"]

SPILL_SAMPLES = 1 << 18
"""Servo samples above which a pass's σ goes to a file: 262 144 (4.4 minutes at 1 kHz, four
of the stages' windows, `window.DEFAULT_WINDOW_CYCLES`)."""

_ITEM = np.dtype(np.float64).itemsize


class SpilledSamples:
    """``(N,)`` float64 values in an unlinked temporary file, read by slice (read-only)."""

    def __init__(self, values: np.ndarray) -> None:
        array = np.ascontiguousarray(values, dtype=np.float64)
        if array.ndim != 1:
            raise ValueError(f"spilled samples of shape {array.shape}: expected (N,)")
        self._n = len(array)
        handle, name = tempfile.mkstemp(prefix="machine-sim-sigma-", suffix=".f64")
        os.unlink(name)  # gone with the descriptor, whatever ends the run
        self._fd: int | None = handle
        view = array.data.cast("B")
        done = 0
        try:
            while done < len(view):
                done += os.write(handle, view[done:])
        except OSError:  # a full disk: the caller keeps the values in memory
            self.__del__()
            raise

    def __len__(self) -> int:
        return self._n

    @property
    def shape(self) -> tuple[int]:
        return (self._n,)

    @property
    def nbytes(self) -> int:
        return self._n * _ITEM

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, slice):
            a, b, step = key.indices(self._n)
            if step != 1:
                return self._read(0, self._n)[key]
            return self._read(a, max(a, b))
        if isinstance(key, int | np.integer):
            i = int(key) + (self._n if key < 0 else 0)
            if not 0 <= i < self._n:
                raise IndexError(f"index {int(key)} of {self._n} spilled samples")
            return self._read(i, i + 1)[0]
        return self._read(0, self._n)[key]

    def _read(self, a: int, b: int) -> np.ndarray:
        assert self._fd is not None  # open until the object goes
        size = (b - a) * _ITEM
        data = bytearray(size)
        got = 0
        while got < size:
            chunk = os.preadv(self._fd, [memoryview(data)[got:]], a * _ITEM + got)
            if chunk <= 0:
                raise OSError(f"spilled samples: short read at {a * _ITEM + got} of {self.nbytes}")
            got += chunk
        out = np.frombuffer(data, dtype=np.float64)
        out.setflags(write=False)
        return out

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        whole = self._read(0, self._n)
        return whole if dtype is None else whole.astype(dtype)

    def __reduce__(self) -> tuple[Any, ...]:
        return (np.asarray, (self._read(0, self._n),))

    def __del__(self) -> None:
        fd = getattr(self, "_fd", None)
        if fd is not None:
            os.close(fd)
            self._fd = None

    def __repr__(self) -> str:
        return f"SpilledSamples({self._n} samples)"


def spilled(values: np.ndarray, threshold: int = SPILL_SAMPLES) -> np.ndarray | SpilledSamples:
    """``values`` in a file if longer than ``threshold`` samples, else as they are; as they
    are too where the file cannot be written (a full or read-only temporary directory: the
    run needs the memory then, not the file)."""
    if len(values) <= threshold:
        return values
    try:
        return SpilledSamples(values)
    except OSError:
        return values
