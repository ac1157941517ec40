"""A run split over workers: the stages after the feed timing, a window a worker (issue 25).

``machine-sim run PROGRAM --workers N`` (a local process pool) or ``--dask ADDRESS|local``
(a Dask cluster) cut each block of the run (`window.BlockCommand`) into split windows of
consecutive servo samples. The planner stays serial here; each window's commands are
evaluated here and sent to a worker, which runs ruckig, the servo simulation, the errors and
the report's statistics on them (`follow_window`), and sends back the window's summary
(`evaluate.online.RunSummary`) and, when an output asks for every sample, its signals. The
windows are joined in order (`RunSummary.merge` checks they are neighbours).

Where a window starts
---------------------
A split point is a sample where the window starts owning the run's samples. Points where the
command is at rest (the planner's exact stops, the ends of link moves) are preferred; a
blended program has almost none, so a point where the command moves is taken too.

Either way the window's stages start a **run-in** before it, and its samples up to the split
point are simulated again and discarded:

* ruckig starts on the command's own state at the run-in's first sample. Where the command
  keeps within the axis limits ruckig follows it exactly (to ~1e-13 m, `jerk_limit`), so its
  references are those of the sequential run from the first sample it is on the command. It
  is off the command only after the command left the limits (a corner, the pole, a feed
  scheduling that is off: ``fast_pass``): a split point needs the command within its limits
  for `RUCKIG_GUARD_S` before the run-in (`_calm`), or it is not taken;
* the servos start from the reference state at the run-in's first sample (`servo.simulate`
  without a carry: position and velocity on the reference; the controllers' integrators, the
  filters and the LuGre bristles from zero). That transient decays with the closed loop's
  slowest time constant (`slowest_time_constant_s`); the run-in lasts
  `RUN_IN_TIME_CONSTANTS` of them;
* the errors of the first samples it owns search the path `CONTOUR_WINDOW_MM` back and
  forward: the run-in is longer by that arc length, and the window runs on past its end by
  as much (its tail, also discarded).

So the stitched run equals the sequential one to within what the transient leaves after the
run-in (tests/test_split.py states the bound: 0.1 um on e_S and e_T): measured 2e-15 mm on
the ideal servo and 2e-13 mm on the cascade with LuGre friction (``long_finish``, 5 windows).

Not so on a servo loop that is sensitive to its state below the encoder count: the machine
file's ``realistic`` preset (0.1 um encoder counts, drive resonances at ζ 0.05, one cycle of
delay). There the sequential run itself is that sensitive (a difference far below a count
flips one sooner or later, and the lightly damped drive carries it on): changing its nominal inertia
by a relative 1e-12 changes its e_S by 6.6 um on ``long_finish``, and a split run differs from
it by as much (6.6 um; 3.6 um with exact encoders, 0.19 um without the resonances), whatever
the run-in (16 and 64 time constants gave the same). The report's ``split`` flags such a loop
(``servo_sensitive``): its e_S is then a sample of the model's spread, split or not.

The report's ``split`` says how the run was split: the executor, the windows, the split points
at rest and moving, the run-in.

A worker that dies loses no finished window: the windows in flight with it are run again, each
alone (a process pool's death takes every window in flight with it; alone, a death is the
window's own); a window lost again ends the run with `SplitWindowLost` (exit 1), naming it,
after the windows before it went to the outputs.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import math
import os
import pickle
import socket
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from machine_sim.control.jerk_limit import JERK_LOOKAHEAD_CYCLES
from machine_sim.control.sensing import ServoSettings
from machine_sim.errors import MachineSimError, ScenarioError, SplitWindowLost
from machine_sim.evaluate.metrics import CONTOUR_WINDOW_MM
from machine_sim.machine.model import Machine
from machine_sim.window import (
    BlockCommand,
    FollowSettings,
    SummarySink,
    WindowSignals,
    WindowSink,
    _arc,
    _Buffer,
    _owned,
    _slice_refs,
    _slice_sim,
    follow_blocks,
    produce_block,
)

__all__ = [
    "RUCKIG_GUARD_S",
    "RUN_IN_TIME_CONSTANTS",
    "SplitSettings",
    "check_split",
    "follow_split",
    "follow_window",
    "plan_on",
    "probe_scheduler",
    "run_in_cycles",
    "slowest_time_constant_s",
    "started",
]

RUN_IN_TIME_CONSTANTS = 16.0
"""The run-in, in the servo loop's slowest closed-loop time constant: e^-16 = 1.1e-7, so that a
transient of 100 um at the run-in's start (the integrators and the friction state starting
from zero under a moving reference) has decayed to 0.01 nm where the window starts owning."""

RUCKIG_GUARD_S = 1.0
"""How long the command must have kept within the axis limits before a run-in starts, for the
sequential run's ruckig to be back on it there: on ``fast_pass`` (feed scheduling off, the
references millimetres off the command) they stayed off it for up to 780 cycles after the
command was back within its limits (measured: the references' distance from the command >
1e-9 against the last sample of limit ratio > 1). A program's planned command keeps within
its limits throughout, so there it costs nothing."""

_CONTEXT_MARGIN_MM = 1.0  # beyond CONTOUR_WINDOW_MM, for the segment a window edge cuts
_CONTEXT_EDGE = 4  # samples beyond it: central differences, the servo's look-ahead sample
_CONTEXT_BACK_CYCLES = 4096  # a moving split point's context searched at most this far back
_LIMIT_RATIO_OK = 1.0 + 1e-6  # a command "within its limits" (the planner's own tolerance)
_MIN_WINDOW_RUN_INS = 20  # a split window is at least this many run-ins long
_WINDOWS_A_WORKER = 3  # split windows a worker, for the load to even out
_MAX_WINDOW_RUN_WINDOWS = 2  # and at most this many of the run's windows (memory in flight)
_IN_FLIGHT_A_WORKER = 2  # windows submitted ahead, a worker (their commands are in memory)
_TIMEOUT_DASK_S = 5.0  # connecting to a Dask scheduler
_FAULT_VARIABLE = "MACHINE_SIM_SPLIT_FAULT"


@dataclass(frozen=True)
class SplitSettings:
    """How a run is split: ``workers`` local processes (None: the cores this process may use)
    or ``dask`` ("local" or a scheduler's address); ``window_cycles`` the split windows'
    length (None: from the run and the workers); ``fault``: testing only, ``"die:K"`` makes
    the worker that runs window K exit at once (``"die-once:K:PATH"``: only while PATH does
    not exist, which it then creates)."""

    workers: int | None = None
    dask: str | None = None
    window_cycles: int | None = None
    connect_timeout_s: float = _TIMEOUT_DASK_S
    fault: str | None = None
    starting: Any = field(default=None, compare=False, repr=False)  # `started`'s executor


@dataclass
class _Starting:
    """An executor being opened in a thread of its own (`started`)."""

    split: SplitSettings
    stack: contextlib.ExitStack = field(default_factory=contextlib.ExitStack)
    opened: tuple[cf.Executor, str] | None = None
    error: BaseException | None = None
    thread: threading.Thread | None = None

    def open(self) -> None:
        from machine_sim.sweep.pool import open_executor  # noqa: PLC0415

        sp = self.split
        try:
            self.opened = self.stack.enter_context(
                open_executor(sp.workers, sp.dask, connect_timeout_s=sp.connect_timeout_s)
            )
        except BaseException as exc:  # raised where the executor is wanted (`get`)
            self.error = exc

    def get(self) -> tuple[cf.Executor, str]:
        if self.thread is not None:
            self.thread.join()
        if self.error is not None:
            raise self.error
        assert self.opened is not None
        return self.opened


@contextlib.contextmanager
def started(split: SplitSettings) -> Iterator[SplitSettings]:
    """``split`` with its executor opening in the background (the process pool's forkserver
    importing the pipeline, or a Dask cluster starting: seconds) while the serial planner
    runs; closed on exit."""
    check_split(split.workers, split.dask)
    starting = _Starting(split)
    starting.thread = threading.Thread(target=starting.open, name="split-executor", daemon=True)
    starting.thread.start()
    try:
        yield dataclasses.replace(split, starting=starting)
    finally:
        starting.thread.join()
        starting.stack.close()


def check_split(workers: object, dask: object) -> SplitSettings:
    """``--workers`` and ``--dask`` checked before any work: a whole number >= 1; "local" or
    an address; ``--workers`` with an address is refused (the cluster has its workers)."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1
    ):
        raise ScenarioError(f"--workers {workers!r}: expected a whole number of processes >= 1")
    if dask is not None:
        if not isinstance(dask, str) or not dask:
            raise ScenarioError(f"--dask {dask!r}: expected 'local' or tcp://host:port")
        if dask != "local" and "://" not in dask:
            raise ScenarioError(
                f"--dask {dask!r}: expected 'local' or a scheduler's address tcp://host:port"
            )
        if dask != "local" and workers is not None:
            raise ScenarioError(
                f"--workers {workers} with --dask {dask}: a cluster has its own workers; "
                "--workers sets the size of --dask local only"
            )
    return SplitSettings(workers=None if workers is None else int(workers), dask=dask)


def probe_scheduler(dask: str | None, timeout_s: float = _TIMEOUT_DASK_S) -> None:
    """Refuse, before any work, a ``--dask`` address nothing listens on (a TCP connection to
    its host and port within ``timeout_s``); "local" and other schemes pass."""
    if dask is None or not dask.startswith("tcp://"):
        return
    host, _, port = dask[len("tcp://") :].rpartition(":")
    try:
        number = int(port)
    except ValueError:
        raise ScenarioError(
            f"--dask {dask!r}: expected tcp://host:port, the port a number"
        ) from None
    try:
        with socket.create_connection((host or "127.0.0.1", number), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ScenarioError(
            f"--dask {dask}: cannot reach the scheduler within {timeout_s:g} s ({exc}); "
            "expected a running dask scheduler (dask scheduler --port 8786) or 'local'"
        ) from None


def slowest_time_constant_s(machine: Machine, settings: ServoSettings) -> float:
    """The slowest closed-loop time constant of the servo loop (s), from its gains.

    * ideal (PD with feed-forward): the poles of ``M s^2 + kd s + kp`` per axis, ``M`` the
      axis's inertia at the model's reference pose (armature included): the slowest real part;
    * cascade: the position loop's ``1/Kv`` and the velocity PI's corner ``1/(2 pi f_i)``
      (a closed-loop pole sits near the PI's zero); the velocity and current loops are faster;
    * the LuGre bristles are critically damped at a mode held above 100 Hz (the machine file),
      faster than either; at rest they relax with the position loop.

    A modelling shortcut: the inertia at one pose, the loops taken apart."""
    if settings.structure == "cascade":
        rates = [np.asarray(settings.position_gain_per_s, dtype=float)]
        fi = np.asarray(settings.velocity_integral_hz, dtype=float)
        rates.append(np.where(fi > 0, 2 * np.pi * fi, np.inf))
        rate = float(np.min(np.minimum(*rates)))
    else:
        m = _axis_inertia(machine)
        scale = np.where(machine.is_linear, 1e3, 1.0)  # N/mm, N s/mm -> SI
        kp, kd = np.asarray(machine.kp) * scale, np.asarray(machine.kd) * scale
        disc = kd**2 - 4 * m * kp
        slow = np.where(disc < 0, kd / (2 * m), (kd - np.sqrt(np.maximum(disc, 0.0))) / (2 * m))
        rate = float(np.min(slow))
    if not (math.isfinite(rate) and rate > 0):
        raise MachineSimError(f"the servo loop's slowest rate {rate!r} /s: expected > 0")
    return 1.0 / rate


def _axis_inertia(machine: Machine) -> np.ndarray:
    """Each axis's inertia (kg, kg m^2) at the model's reference pose, armature included."""
    import mujoco  # noqa: PLC0415

    model = machine.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return np.array([full[d, d] for d in machine.dof_adr])


def _sensitive(settings: ServoSettings) -> bool:
    """Whether the servo loop has what makes it sensitive to its state below an encoder
    count (module docstring): encoder counts, a drive resonance or backlash."""
    parts = (settings.resolution, settings.resonance_hz, settings.backlash)
    return bool(any(np.any(np.asarray(v, dtype=float) > 0) for v in parts))


def run_in_cycles(machine: Machine, settings: ServoSettings, dt_s: float) -> int:
    """The run-in (servo cycles): `RUN_IN_TIME_CONSTANTS` of the slowest time constant, and
    the controller's delay."""
    tau = slowest_time_constant_s(machine, settings)
    delay = int(np.max(np.asarray(settings.delay_cycles, dtype=int), initial=0))
    return math.ceil(RUN_IN_TIME_CONSTANTS * tau / dt_s) + delay


# --- the plan: where each window starts, runs in, owns and ends ---------------------------


@dataclass(frozen=True)
class _Window:
    """A split window: block ``block`` (its first sample is the run's ``block_offset``); the
    stages run block samples ``[r0, e1)`` and the window owns ``[s0, s1)``."""

    index: int
    block: int
    block_offset: int
    n_block: int
    r0: int
    s0: int
    s1: int
    e1: int
    at_rest: bool  # s0 is a sample where the command is at rest (or the block's first)

    @property
    def run_span(self) -> tuple[int, int]:
        return self.block_offset + self.s0, self.block_offset + self.s1


def _arc_back(tip_mm: np.ndarray) -> np.ndarray:
    """The arc length from each sample to the last one, mm."""
    step = np.linalg.norm(np.diff(tip_mm, axis=0), axis=1)
    return np.concatenate((np.cumsum(step[::-1])[::-1], [0.0]))


def _context_back(block: BlockCommand, s: int, cap: int) -> int:
    """The samples before ``s`` whose path holds `CONTOUR_WINDOW_MM` (and a margin) of arc,
    at most ``cap`` (a dwell: the path at rest is the path)."""
    need = CONTOUR_WINDOW_MM + _CONTEXT_MARGIN_MM
    span = 1024
    while True:
        a = max(0, s - span)
        if a == s:
            return 0
        back = _arc_back(block.peek(a, s + 1)["tip"])
        enough = np.flatnonzero(back >= need)
        if enough.size:
            return s - (a + int(enough[-1])) + _CONTEXT_EDGE
        if a == 0 or span >= cap:
            return min(s - a, cap)
        span *= 2


def _context_forward(block: BlockCommand, s: int, cap: int) -> int:
    """The forward counterpart of `_context_back`: samples after ``s``."""
    need = CONTOUR_WINDOW_MM + _CONTEXT_MARGIN_MM
    n = block.n
    span = 1024
    while True:
        b = min(n, s + span)
        if b <= s + 1:
            return n - s
        ahead = _arc(block.peek(s, b)["tip"])
        enough = np.flatnonzero(ahead >= need)
        if enough.size:
            return int(enough[0]) + _CONTEXT_EDGE
        if b == n or span >= cap:
            return min(b - s + _CONTEXT_EDGE, n - s)
        span *= 2


def _calm(block: BlockCommand, a: int, b: int) -> bool:
    """Whether the command keeps within the axis limits over block samples ``[a, b)`` (a link
    move, ruckig's own plan, has no ratio: within them)."""
    ratio = block.peek(max(a, 0), b)["limit_ratio"]
    return bool(np.all(np.isnan(ratio) | (ratio <= _LIMIT_RATIO_OK)))


@dataclass
class _Planner:
    run_in: int
    guard: int
    length: int  # the split windows' target length, samples
    cap: int  # the most samples of context searched
    grid: int = 0  # moving split points: their run-in starting just past this grid (0: none)

    def split_points(self, block: BlockCommand) -> list[tuple[int, int, bool]]:
        """The block's split points after its first sample: (s, r0, at rest)."""
        n, length = block.n, self.length
        rest = block.rest_samples()
        points: list[tuple[int, int, bool]] = []
        last = 0
        while n - last > length + length // 2:
            found = self._point(block, last, rest)
            if found is None:
                break
            points.append(found)
            last = found[0]
        return points

    def _point(
        self, block: BlockCommand, last: int, rest: np.ndarray
    ) -> tuple[int, int, bool] | None:
        """The first usable split point after ``last``: at rest within half a window of the
        target, else moving, searched outwards from the target; later targets if none."""
        n, length = block.n, self.length
        target = last + length
        while target + length // 2 <= n:
            lo, hi = target - length // 2, min(target + length // 2, n - length // 2)
            near = rest[(rest >= lo) & (rest <= hi)]
            for s in near[np.argsort(np.abs(near - target), kind="stable")]:
                got = self._usable(block, int(s), last)
                if got is not None:
                    return int(s), got, True
            moving = self._moving(block, last, lo, hi, target)
            if moving is not None:
                return moving
            target += length
        return None

    def _moving(
        self, block: BlockCommand, last: int, lo: int, hi: int, target: int
    ) -> tuple[int, int, bool] | None:
        """The moving split point in ``[lo, hi]`` that `_usable` would take: with a grid, the
        first whose run-in starts on the grid line nearest ``target`` or after it (searched
        near the line first: the command evaluated there only); else, or without one found
        there, the nearest ``target`` (on a grid of a run-in)."""
        if self.grid:
            line = round(target / self.grid) * self.grid
            near_hi = min(hi, line + self.run_in + 8 * _CONTEXT_BACK_CYCLES)
            found = self._scan(block, last, max(lo, line), near_hi, line, line)
            if found is not None:
                return found
        return self._scan(block, last, lo, hi, target, None)

    def _scan(
        self, block: BlockCommand, last: int, lo: int, hi: int, target: int, line: int | None
    ) -> tuple[int, int, bool] | None:
        if hi < lo:
            return None
        back = self.run_in + self.guard + min(self.cap, _CONTEXT_BACK_CYCLES)
        a = max(last, lo - back)
        cmd = block.peek(a, hi + 1)
        step_mm = np.linalg.norm(np.diff(cmd["tip"], axis=0), axis=1)
        arc = np.concatenate(([0.0], np.cumsum(step_mm)))
        ratio = cmd["limit_ratio"]
        bad = ~(np.isnan(ratio) | (ratio <= _LIMIT_RATIO_OK))
        last_bad = np.maximum.accumulate(np.where(bad, np.arange(len(bad)), -1))
        step = max(self.run_in, 256) if line is None else 64
        k = np.arange(0, (hi - lo) // step + 2)
        cand = np.concatenate(
            ([target], np.ravel(np.column_stack((target + k[1:] * step, target - k[1:] * step))))
        )
        cand = cand[(cand >= lo) & (cand <= hi)]
        i = cand - a
        need = CONTOUR_WINDOW_MM + _CONTEXT_MARGIN_MM
        j = np.searchsorted(arc, arc[i] - need, side="right") - 1  # the last j that far back
        context = np.where(j >= 0, i - j + _CONTEXT_EDGE, np.minimum(i, self.cap))
        r0 = cand - self.run_in - context
        ok = (r0 - self.guard > last) & (r0 - self.guard >= a) & (last_bad[i] < r0 - self.guard - a)
        if line is not None:
            ok &= r0 >= line
        if not ok.any():
            return None
        pick = np.flatnonzero(ok)
        first = int(pick[0]) if line is None else int(pick[np.argmin(r0[pick] - line)])
        return int(cand[first]), int(r0[first]), False

    def _usable(self, block: BlockCommand, s: int, last: int) -> int | None:
        """The run-in start ``r0`` for split point ``s``, or None where it cannot be used (the
        run-in would reach back past the last split point, or the command is not calm)."""
        r0 = s - self.run_in - _context_back(block, s, self.cap)
        if r0 - self.guard <= last:
            return None
        return r0 if _calm(block, r0 - self.guard, s) else None


def _plan(blocks: Sequence[BlockCommand], planner: _Planner) -> list[_Window]:
    windows: list[_Window] = []
    offset = 0
    for b, block in enumerate(blocks):
        n = block.n
        points = planner.split_points(block)
        starts = [(0, 0, True), *points]
        for k, (s0, r0, rest) in enumerate(starts):
            s1 = points[k][0] if k < len(points) else n
            e1 = n if s1 == n else min(n, s1 + _context_forward(block, s1, planner.cap))
            windows.append(_Window(len(windows), b, offset, n, r0, s0, s1, e1, rest))
        offset += n
    return windows


def _window_length(n_run: int, workers: int, run_in: int, run_window: int) -> int:
    """The split windows' target length: a few a worker, at least `_MIN_WINDOW_RUN_INS`
    run-ins (the run-in's share of the work small), at most `_MAX_WINDOW_RUN_WINDOWS` of the
    run's windows (the commands in flight bounded)."""
    want = math.ceil(n_run / (_WINDOWS_A_WORKER * max(workers, 1)))
    length = min(max(want, _MIN_WINDOW_RUN_INS * run_in), _MAX_WINDOW_RUN_WINDOWS * run_window)
    if length >= run_window:  # whole run windows: the split points near the plan's chunk grid
        length = run_window * max(1, round(length / run_window))
    return int(length)


def _aligned_windows(r0: int, n: int, size: int) -> Iterator[tuple[int, int]]:
    """`window._windows` of a split window's ``n`` samples from block sample ``r0``, their
    edges on the block's grid of ``size`` (the plan's chunks, `TimedPass.window`: a window
    across two chunks would evaluate both, and the one before again)."""
    i0 = 0
    i1 = min(n, (-r0) % size or size)
    while i0 < n:
        yield i0, i1
        i0, i1 = i1, min(n, i1 + size)


# --- the worker's side ---------------------------------------------------------------------


class _ShortCommands(Exception):
    """ruckig's look-ahead asked for block samples past those sent: send up to ``end``."""

    def __init__(self, end: int) -> None:
        super().__init__(end)
        self.end = end


@dataclass
class _Commands:
    """The window's command arrays, block samples ``[r0, r0 + len)``, as ruckig reads them."""

    cmd: dict[str, np.ndarray]
    r0: int

    def __call__(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        have = self.r0 + len(self.cmd["q"])
        if b > have:
            raise _ShortCommands(b)
        i, j = a - self.r0, b - self.r0
        return self.cmd["q"][i:j], self.cmd["qd"][i:j], self.cmd["qdd"][i:j]


@dataclass
class _BlockAhead:
    """The commands ruckig reads, from the whole block (block samples)."""

    block: BlockCommand

    def __call__(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        part = self.block.take(a, b)
        return part["q"], part["qd"], part["qdd"]


def _producer(task: dict[str, Any]) -> Callable[..., Iterator[int]]:
    """`window._produce` for one split window: ruckig from the command's state at ``r0``
    (block sample), the servos from the reference state there, both their block's cycles."""
    r0, n_block = task["r0"], task["n_block"]
    source = task.get("source")
    ahead: Callable[[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]
    if source is not None:  # the worker has the whole block: it evaluates its own commands
        ahead = _BlockAhead(source)
    else:
        ahead = _Commands(task["cmd"], r0)

    def produce(blocks: Sequence[BlockCommand], fs: FollowSettings, buf: _Buffer) -> Iterator[int]:
        block = blocks[0]
        windows = _aligned_windows(r0, block.n, fs.window_cycles)
        yield from produce_block(block, fs, buf, windows, ahead=ahead, start=r0, n_block=n_block)

    return produce


@dataclass
class _Clip:
    """The sink of a worker: the stretches of the window's samples ``[lo, hi)`` of the run
    (``base`` the run's index of the window's first sample, ``r0``), their offsets the run's,
    to the summary and, with ``keep``, trimmed to what they own and kept."""

    base: int
    lo: int
    hi: int
    at_run_end: bool
    targets: list[WindowSink]
    keep: bool
    kept: list[WindowSignals] = field(default_factory=list)
    start_offset_mm: float = math.nan  # the references' distance from the command at lo

    def window(self, w: WindowSignals) -> None:
        off = self.base + w.offset
        a, b, _ = w.owned.indices(len(w))
        a, b = max(a, self.lo - off), min(b, self.hi - off)
        if a >= b:
            return
        if off + a == self.lo:
            self.start_offset_mm = float(np.max(np.abs(w.refs.q[a] - w.cmd["q"][a])))
        last = self.at_run_end and off + b == self.hi
        clipped = dataclasses.replace(w, offset=off, owned=slice(a, b), last=last)
        for t in self.targets:
            t.window(clipped)
        if self.keep:
            self.kept.append(_trimmed(clipped))


def _trimmed(w: WindowSignals) -> WindowSignals:
    """``w`` cut to the samples it owns and one either side (what the sinks read)."""
    a, b, _ = w.owned.indices(len(w))
    lo, hi = max(a - 1, 0), min(b + 1, len(w))
    cut = slice(lo, hi)
    return WindowSignals(
        offset=w.offset + lo,
        owned=slice(a - lo, b - lo),
        cmd={k: v[cut] for k, v in w.cmd.items()},
        refs=_slice_refs(w.refs, lo, hi),
        sim=_slice_sim(w.sim, lo, hi),
        axes_cmd=_owned(w.axes_cmd, cut),
        axes_sim=_owned(w.axes_sim, cut),
        tool_ref=_owned(w.tool_ref, cut),
        drive_effort=w.drive_effort[cut],
        errors={k: v[cut] for k, v in w.errors.items()},
        last=w.last,
    )


@dataclass
class _Raised:
    """A stage's error, carried back from a worker whatever its constructor takes."""

    cls: type[BaseException]
    state: dict[str, Any]
    args: tuple[Any, ...]

    def error(self) -> BaseException:
        exc = self.cls.__new__(self.cls)
        exc.args = self.args
        exc.__dict__.update(self.state)
        return exc


def _fault(task: dict[str, Any]) -> None:
    """Testing: the worker of the window ``fault`` names exits at once (module docstring of
    `SplitSettings`)."""
    fault = task.get("fault") or os.environ.get(_FAULT_VARIABLE)
    if not fault:
        return
    kind, _, rest = fault.partition(":")
    index, _, marker = rest.partition(":")
    if int(index) != task["index"]:
        return
    if kind == "die-once":
        if Path(marker).exists():
            return
        Path(marker).touch()
    os._exit(70)


def follow_window(task: dict[str, Any]) -> dict[str, Any]:
    """A worker's task: follow one split window (ruckig, servos, errors, the report's
    statistics) and return its summary, and its signals when asked for (``keep``)."""
    _fault(task)
    t0 = time.perf_counter()
    fs, fields, blocks = _shared(task)
    r0, e1 = task["r0"], task["e1"]
    block = BlockCommand()
    if blocks is not None:
        source = blocks[task["block"]]
        task = {**task, "source": source}
        block.add(e1 - r0, lambda a, b: source.take(r0 + a, r0 + b))
    else:
        block.add_arrays({k: v[: e1 - r0] for k, v in task["cmd"].items()})
    summary = (
        SummarySink(fs.machine, fields, cutting_before=task["cutting_before"])
        if task["summary"]
        else None
    )
    lo, hi = task["span"]
    clip = _Clip(
        task["block_offset"] + r0, lo, hi, task["at_run_end"],
        [summary] if summary is not None else [], task["keep"],
    )  # fmt: skip
    try:
        follow_blocks([block], fs, [clip], produce=_producer(task))
    except _ShortCommands as short:
        return {"short": short.end}
    except MachineSimError as exc:
        return {"error": _Raised(type(exc), dict(exc.__dict__), exc.args)}
    return {
        "summary": None if summary is None else summary.summary,
        "kept": clip.kept if task["keep"] else None,
        "start_offset_mm": clip.start_offset_mm,
        "wall_s": time.perf_counter() - t0,
        "pid": os.getpid(),
    }


# --- the main process's side ----------------------------------------------------------------


@dataclass
class _Sent:
    window: _Window
    extra: int  # command samples sent past e1 (ruckig's look-ahead)
    attempts: int = 0


def follow_split(
    blocks: Sequence[BlockCommand],
    fs: FollowSettings,
    sinks: Sequence[WindowSink],
    split: SplitSettings,
    fields: dict[str, Any],
    progress: Callable[[int], None] | None = None,
) -> tuple[int, dict[str, Any]]:
    """`window.follow_blocks`, its windows on the workers: the run's sample count and the
    report's ``split`` (module docstring). ``fields`` are the run's `RunResult` fields (the
    workers' report statistics need them)."""
    from machine_sim.sweep.pool import default_workers  # noqa: PLC0415

    check_split(split.workers, split.dask)
    n_run = sum(b.n for b in blocks)
    run_in = run_in_cycles(fs.machine, fs.settings, fs.dt_s)
    workers = split.workers or default_workers()
    length = split.window_cycles or _window_length(n_run, workers, run_in, fs.window_cycles)
    planner = _Planner(
        run_in, math.ceil(RUCKIG_GUARD_S / fs.dt_s), int(length), cap=2 * fs.window_cycles,
        grid=fs.window_cycles if length % fs.window_cycles == 0 else 0,
    )  # fmt: skip
    t0 = time.perf_counter()
    windows = _plan(blocks, planner)
    plan_s = time.perf_counter() - t0
    run = _SplitRun(blocks, fs, sinks, split, fields, progress, windows, workers)
    run.run()
    info = {
        "workers": None if split.dask not in (None, "local") else workers,
        "executor": run.what,
        "windows": len(run.windows),
        "split_points_at_rest": sum(1 for w in run.windows if w.at_rest and w.s0 > 0),
        "split_points_moving": sum(1 for w in run.windows if not w.at_rest),
        "blocks": len(blocks),
        "window_cycles": int(length),
        "run_in_cycles": run_in,
        "run_in_s": run_in * fs.dt_s,
        "run_in_time_constants": RUN_IN_TIME_CONSTANTS,
        "slowest_time_constant_s": slowest_time_constant_s(fs.machine, fs.settings),
        "ruckig_guard_s": RUCKIG_GUARD_S,
        "servo_sensitive": _sensitive(fs.settings),
        "samples_run_again": int(sum((w.s0 - w.r0) + (w.e1 - w.s1) for w in run.windows)),
        "retried_windows": run.retried,
        "worker_wall_s": float(sum(run.wall)),
        "plan_s": plan_s,  # choosing the split points, here
        "command_s": run.command_s,  # evaluating the windows' commands, here
        # ruckig's references against the command where the windows start owning (mm, rad):
        # 0 where they follow the command exactly
        "references_off_command_at_split_max": max(run.off, default=0.0),
    }
    return n_run, info


@dataclass
class _SplitRun:
    """The windows of one run on the executor, and what came back, in order."""

    blocks: Sequence[BlockCommand]
    fs: FollowSettings
    sinks: Sequence[WindowSink]
    split: SplitSettings
    fields: dict[str, Any]
    progress: Callable[[int], None] | None
    windows: list[_Window]
    workers: int
    what: str = ""
    done: dict[int, dict[str, Any]] = field(default_factory=dict)
    delivered: int = 0
    merged: Any = None
    retried: list[int] = field(default_factory=list)
    wall: list[float] = field(default_factory=list)  # the workers' seconds a window
    off: list[float] = field(default_factory=list)  # see `follow_split`'s info
    cutting: dict[int, int] = field(default_factory=lambda: {0: 0})  # before each window
    command_s: float = 0.0  # evaluating the windows' commands here
    blocks_shared: bool = False  # the workers have the blocks (`_sharing`)

    def run(self) -> None:
        """Every window on the executor; a window that was in flight when a worker died is
        run again, alone (a process pool's death takes every window in flight with it:
        alone, a death is the window's own); lost again, the run ends naming it."""
        from machine_sim.sweep.pool import open_executor  # noqa: PLC0415

        pending = [_Sent(w, 2 * JERK_LOOKAHEAD_CYCLES) for w in self.windows]
        suspects: list[_Sent] = []
        sp = self.split
        first = sp.starting
        while pending or suspects:
            with contextlib.ExitStack() as stack:
                if first is not None:  # opened while the planner ran, closed by `started`
                    executor, self.what = first.get()
                    first = None
                else:
                    executor, self.what = stack.enter_context(
                        open_executor(sp.workers, sp.dask, connect_timeout_s=sp.connect_timeout_s)
                    )
                shared, self.blocks_shared = stack.enter_context(
                    _sharing(executor, self.fs, self.fields, self.blocks)
                )
                for sent in suspects:
                    self.retried.append(sent.window.index)
                    lost, _ = self._run_queue(executor, [sent], shared, 1)
                    if lost:
                        self.deliver()
                        raise _lost(sent.window, self.windows, self.delivered, self.fs.dt_s)
                cap = _IN_FLIGHT_A_WORKER * self.workers
                suspects, pending = self._run_queue(executor, pending, shared, cap)
        self.deliver()

    def deliver(self) -> None:
        """The finished windows from the run's start on, to the sinks, in order."""
        others = [s for s in self.sinks if not isinstance(s, SummarySink)]
        while self.delivered in self.done:
            got = self.done.pop(self.delivered)
            if got["summary"] is not None:
                s = got["summary"]
                self.merged = s if self.merged is None else self.merged.merge(s)
            for stretch in got["kept"] or ():
                for sink in others:
                    sink.window(stretch)
            if self.progress is not None:
                self.progress(self.windows[self.delivered].run_span[1])
            self.delivered += 1
        for sink in self.sinks:
            if isinstance(sink, SummarySink):
                sink.summary = self.merged

    def task(self, sent: _Sent, shared: Any) -> dict[str, Any]:
        """A window's task: its place, and its commands unless the workers have the blocks
        (`_sharing`) and evaluate them themselves."""
        w = sent.window
        t0 = time.perf_counter()
        cmd = None
        if not self.blocks_shared:
            cmd = self.blocks[w.block].take(w.r0, min(w.n_block, w.e1 + sent.extra))
        if w.index + 1 not in self.cutting:  # the windows are first sent in order
            own = self.blocks[w.block].cutting_count(w.s0, w.s1)
            self.cutting[w.index + 1] = self.cutting[w.index] + own
        self.command_s += time.perf_counter() - t0
        summary = any(isinstance(s, SummarySink) for s in self.sinks)
        return {
            "index": w.index, "shared": shared, "block": w.block,
            "cmd": cmd, "r0": w.r0, "e1": w.e1, "n_block": w.n_block,
            "block_offset": w.block_offset, "span": w.run_span,
            "at_run_end": w.run_span[1] == sum(b.n for b in self.blocks),
            "cutting_before": self.cutting[w.index], "summary": summary,
            "keep": len(self.sinks) > int(summary), "fault": self.split.fault,
        }  # fmt: skip

    def _run_queue(
        self, executor: cf.Executor, queue: list[_Sent], shared: Any, cap: int
    ) -> tuple[list[_Sent], list[_Sent]]:
        """Run ``queue``, ``cap`` windows in flight, each finished one kept (and the run's
        prefix delivered): the windows lost with a worker, and those not sent because the
        process pool broke."""
        todo = list(queue)
        flying: dict[cf.Future[dict[str, Any]], _Sent] = {}
        lost: list[_Sent] = []
        broken = False
        while todo or flying:
            while todo and not broken and len(flying) < cap:
                sent = todo.pop(0)
                try:
                    flying[executor.submit(follow_window, self.task(sent, shared))] = sent
                except RuntimeError:  # the pool broke under us (BrokenProcessPool)
                    todo.insert(0, sent)
                    broken = True
            if not flying:
                break
            finished, _ = cf.wait(flying, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                sent = flying.pop(fut)
                try:
                    got = fut.result()
                except Exception:  # the worker, not the window: a process that died
                    lost.append(sent)
                    broken = broken or isinstance(executor, cf.ProcessPoolExecutor)
                    continue
                self._arrived(sent, got, todo, flying)
        return sorted(lost, key=lambda s: s.window.index), todo

    def _arrived(
        self, sent: _Sent, got: dict[str, Any], todo: list[_Sent], flying: dict[Any, _Sent]
    ) -> None:
        if "short" in got:
            sent.extra = max(2 * sent.extra, got["short"] - sent.window.e1)
            todo.insert(0, sent)
        elif "error" in got:
            for f in flying:
                f.cancel()
            self.deliver()
            raise got["error"].error()
        else:
            self.done[sent.window.index] = got
            self.wall.append(got["wall_s"])
            if sent.window.s0 > 0 and math.isfinite(got["start_offset_mm"]):
                self.off.append(got["start_offset_mm"])
            self.deliver()


def _lost(w: _Window, windows: Sequence[_Window], delivered: int, dt_s: float) -> SplitWindowLost:
    a, b = w.run_span
    kept = windows[delivered - 1].run_span[1] if delivered else 0
    return SplitWindowLost(
        f"split window {w.index} of {len(windows)} (samples {a} to {b - 1}, machine time "
        f"{a * dt_s:.3f} to {b * dt_s:.3f} s) was lost with its worker twice (run, then "
        f"retried once); the {delivered} windows before it (samples 0 to {kept - 1}) went to "
        "the outputs; rerun without --workers/--dask, or on fewer workers if they run out of "
        "memory"
    )


Shared = tuple[FollowSettings, dict[str, Any], Sequence[BlockCommand] | None]
_RECEIVED: dict[str, Any] = {}  # a worker's value sent once (`_sent_once`), by file


def _received(ref: Any) -> Any:
    """In a worker: the value `_sent_once` names by ``ref``, read from its file once (one
    at a time: the plan's task, then the run's follow settings), or a Dask future that Dask
    has resolved."""
    if not isinstance(ref, str):
        return ref
    if ref not in _RECEIVED:
        _RECEIVED.clear()
        _RECEIVED[ref] = pickle.loads(Path(ref).read_bytes())
    return _RECEIVED[ref]


@contextlib.contextmanager
def _sent_once(executor: cf.Executor, value: Any, data: bytes | None = None) -> Iterator[Any]:
    """What a task names ``value`` by, so that each worker receives it once, not with each
    task: a file on this machine that the local workers read (the pool, a Dask cluster on
    this machine), or the value scattered to a remote Dask cluster's workers. ``data``: the
    value already pickled."""
    client = getattr(executor, "_client", None)
    if client is not None and not _local_cluster(client):
        yield client.scatter(value, broadcast=True)
        return
    with tempfile.TemporaryDirectory(prefix="machine-sim-split-") as tmp:
        path = Path(tmp) / f"shared-{os.getpid()}-{time.monotonic_ns()}.pickle"
        path.write_bytes(data or pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        yield str(path)


def _shared(task: dict[str, Any]) -> Shared:
    """The run's follow settings, result fields and (where they pickle) blocks, sent once
    (`_sharing`), not with each window."""
    return _received(task["shared"])  # type: ignore[no-any-return]


@contextlib.contextmanager
def _sharing(
    executor: cf.Executor,
    fs: FollowSettings,
    fields: dict[str, Any],
    blocks: Sequence[BlockCommand],
) -> Iterator[tuple[Any, bool]]:
    """What a task names the run's settings by (`_sent_once`), and whether they hold the
    blocks. A program's settings hold its whole path (tens of MB for hours of program), too
    much to send with each window; with the blocks (the plan in compact form) the workers
    evaluate their own windows' commands. Blocks that do not pickle stay here, and each
    window's commands go with it."""
    try:
        data = pickle.dumps((fs, fields, blocks), protocol=pickle.HIGHEST_PROTOCOL)
        value: Shared = (fs, fields, blocks)
    except (pickle.PicklingError, TypeError, AttributeError):
        value = (fs, fields, None)
        data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    with _sent_once(executor, value, data) as ref:
        yield ref, value[2] is not None


def plan_on(executor: cf.Executor) -> Any:
    """A `plan_windows.Mapper` that plans a long pass's windows on ``executor`` (the pool or
    the Dask cluster the run is split over), all submitted at once and yielded in order as
    the join asks for them. The task (the whole path: tens of MB for hours of program) goes to
    each worker once (`_sent_once`). A window whose worker fails is planned again here, so
    that its error, if it has one, is raised with its context."""

    def mapper(task: Any, spans: list[tuple[int, int, bool]]) -> Iterator[Any]:
        with _sent_once(executor, task) as ref:
            futures = [executor.submit(_planned_window, ref, a, e, s) for a, e, s in spans]
            for future, (a, e, s) in zip(futures, spans, strict=True):
                try:
                    yield future.result()
                except Exception:
                    yield task.plan(a, e, s)

    return mapper


def _planned_window(ref: Any, a: int, e: int, scheduling: bool) -> Any:
    """A worker's: pieces [a, e) of the shared task planned (`plan_windows.WindowTask.plan`)."""
    return _received(ref).plan(a, e, scheduling)


def _local_cluster(client: Any) -> bool:
    """Whether every worker of a Dask cluster runs on this machine (its loopback)."""
    try:
        hosts = {w.rsplit(":", 1)[0] for w in client.scheduler_info().get("workers", {})}
    except Exception:  # a cluster that cannot say: send the value
        return False
    return bool(hosts) and all(h in ("tcp://127.0.0.1", "inproc://127.0.0.1") for h in hosts)
