"""MuJoCo's stepping functions from its C library, for a compiled servo loop.

The Python bindings cost about 1 µs a call; a servo cycle makes three (``mj_step1``,
``mj_step2``, ``mj_step``). Called from a numba kernel through ctypes, they cost what C
does, and the loop runs at ``mujoco.rollout``'s speed. The kernel also reads the data's clock
(``mjData.time``, to see MuJoCo's reset after a blow-up), which the bindings give only as a
Python float: `clock_view` finds the field's address once per process.

MuJoCo's fatal errors (``mju_error``: in stepping, a stack overflow in the data's arena) are
turned into Python exceptions by the bindings only inside their own calls; called here, MuJoCo
prints the error and ends the process. The servo loops therefore step in C only while MuJoCo's
memory use leaves ample room (`machine_sim.control.servo`), as it does on any machine we ship
by four orders of magnitude; its warnings (instabilities, a full constraint arena) are printed
as usual and seen by the loops' checks.

Everything here is optional: where the library or the field cannot be found (another
platform, another layout), `stepping` and `clock_view` return None and the servo loop steps
from Python instead, with the same results.
"""

from __future__ import annotations

import ctypes
import functools
import sys
from pathlib import Path

import mujoco
import numpy as np

_STEPS = ("mj_step1", "mj_step2", "mj_step")
_SCAN_LIMIT_BYTES = 4 << 20  # far beyond mjData's header (about 160 kB in MuJoCo 4.1)
_SENTINELS = (1.2345678901234567e-7, -7.654321098765432e-5)


@functools.cache
def _library() -> ctypes.CDLL | None:
    """The C library the bindings load (the same file, so the same handle), or None."""
    folder = Path(mujoco.__file__).parent
    pattern = {"darwin": "libmujoco*.dylib", "win32": "mujoco*.dll"}.get(
        sys.platform, "libmujoco.so*"
    )
    found = sorted(folder.glob(pattern))
    if not found:
        return None
    try:
        library = ctypes.CDLL(str(found[-1]))
    except OSError:
        return None
    for name in _STEPS:
        function = getattr(library, name, None)
        if function is None:
            return None
        function.argtypes = [ctypes.c_size_t, ctypes.c_size_t]  # (const mjModel*, mjData*)
        function.restype = None
    return library


def stepping() -> tuple[object, object, object] | None:
    """``(mj_step1, mj_step2, mj_step)`` as ctypes functions of (model, data) addresses
    (``MjModel._address``, ``MjData._address``), or None where the library is not found."""
    library = _library()
    if library is None:
        return None
    return tuple(getattr(library, name) for name in _STEPS)  # type: ignore[return-value]


@functools.cache
def _time_offset() -> int | None:
    """Byte offset of ``time`` in mjData, found on a scratch model: the header's only double
    that follows the clock through two sentinel values, before the ``qpos`` pointer (whose
    value the bindings give, so the scan never reads past the struct)."""
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    base, qpos_pointer = data._address, data.qpos.ctypes.data
    end = None
    for offset in range(0, _SCAN_LIMIT_BYTES, 8):
        if ctypes.c_uint64.from_address(base + offset).value == qpos_pointer:
            end = offset
            break
    if end is None:
        return None
    candidates: set[int] | None = None
    for value in _SENTINELS:
        data.time = value
        words = np.ctypeslib.as_array((ctypes.c_double * (end // 8)).from_address(base))
        hits = set((np.flatnonzero(words == value) * 8).tolist())
        candidates = hits if candidates is None else candidates & hits
    if candidates is None or len(candidates) != 1:
        return None
    return candidates.pop()


def clock_view(data: mujoco.MjData) -> np.ndarray | None:
    """A one-element float64 array on ``data.time`` (valid while ``data`` lives), or None."""
    offset = _time_offset()
    if offset is None or _library() is None:
        return None
    view = np.ctypeslib.as_array((ctypes.c_double * 1).from_address(data._address + offset))
    if view[0] != data.time:
        return None
    return view
