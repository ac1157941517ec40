"""The run in windows of servo samples (DESIGN.md, "The data flow"; issue 25).

The stages after the feed timing run one window of consecutive servo samples at a time, and
each carries its state to the next, so that a program of hours is followed in memory bounded
by the window, not by the program:

1. the command of the window's samples (`BlockCommand`: the timed passes and link moves of a
   block, sliced; a compact plan evaluates them on demand);
2. ruckig's references (`jerk_limited_references`), from the state the window before left
   (its look-ahead reads `lookahead` commands past the window);
3. the servo simulation (`simulate`), from the MuJoCo and controller state the window before
   left;
4. the errors (`split_errors`) of the samples whose context is complete: the contour errors
   search the path `CONTOUR_WINDOW_MM` of arc length either side of each sample, so a sample's
   errors are measured once the stages have run that far past it. The rolling `_Signals`
   buffer keeps what the next window's errors still need and drops the rest;
5. each finished stretch goes to the sinks (`WindowSink`): the report's online statistics,
   and, when an output asks for every sample, the whole-run arrays.

A block shorter than a window is one window: the stages see exactly what the all-at-once run
gave them. Split into windows, the result equals it within rounding (tests/test_window.py):
the causal stages carry their whole state; the contour search is given its full context.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from machine_sim._memory import release_freed
from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_window
from machine_sim.control.sensing import IDEAL, ServoSettings
from machine_sim.control.servo import SERVO_MARGIN_CYCLES, SimResult, simulate
from machine_sim.errors import MachineSimError, SimulationError
from machine_sim.evaluate.error_split import split_errors
from machine_sim.evaluate.metrics import CONTOUR_WINDOW_MM
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import Machine

__all__ = [
    "DEFAULT_WINDOW_CYCLES",
    "BlockCommand",
    "WindowSignals",
    "WindowSink",
    "check_window_cycles",
    "follow_blocks",
    "produce_block",
]

DEFAULT_WINDOW_CYCLES = 1 << 16
"""Servo samples a window: 65.5 s of machine time at 1 kHz, about 120 MB of signals while the
stages run; shorter runs are one window."""

# The per-sample command series of a block, in the order `BlockCommand.take` returns them.
COMMAND_KEYS = (
    "q",
    "qd",
    "qdd",
    "tip",
    "tool_axis",
    "feed_mm_s",
    "limit_ratio",
    "binding_axis",
    "binding_kind",
    "sigma",
    "cutting",
    "pass_index",
)
_SCHEDULE_KEYS = ("feed_mm_s", "limit_ratio", "binding_axis", "binding_kind", "sigma")
_ALL = slice(None)
_QS = ("q", "qd", "qdd")
# Samples kept either side of a stretch beyond the arc-length context: central differences
# (jerk, the tip's velocity for the following error) reach one sample.
_EDGE = 2
# A stretch whose context has not filled after this many windows (a dwell: the tool at rest
# for minutes) is measured with what there is; its contour search then sees the path up to
# that far, which at rest is the path itself.
_MAX_WINDOWS_BUFFERED = 4
# Likewise the context kept behind a stretch: at most this many windows (a tool at rest for
# longer is measured against the path it rested on that long), so that memory stays bounded.
_MAX_BACK_WINDOWS = 2


def check_window_cycles(value: object, flag: str = "--window-cycles") -> int:
    """A window size from the command line or a caller: a whole number of samples >= 2."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 2:
        raise MachineSimError(
            f"{flag} = {value!r}: expected a whole number of servo cycles >= 2 "
            f"(default {DEFAULT_WINDOW_CYCLES:,})"
        )
    return int(value)


@dataclass
class _Part:
    start: int  # first sample of the part in its block
    n: int
    take: Callable[[int, int], dict[str, np.ndarray]]  # the part's samples [a, b)
    rest: np.ndarray | None = None  # the part's samples where the command is at rest


@dataclass(frozen=True)
class _Held:
    """A part's series held whole, sliced on demand (plain data: it pickles)."""

    series: dict[str, np.ndarray]

    def __call__(self, a: int, b: int) -> dict[str, np.ndarray]:
        return {k: v[a:b] for k, v in self.series.items()}

    def cutting_count(self, a: int, b: int) -> int:
        return int(np.count_nonzero(self.series["cutting"][a:b]))


@dataclass
class BlockCommand:
    """The commanded samples a block's servos follow without a restart: timed passes and the
    link moves between them, concatenated, each sliced on demand."""

    parts: list[_Part] = field(default_factory=list)

    @property
    def n(self) -> int:
        return sum(p.n for p in self.parts)

    def add(
        self,
        n: int,
        take: Callable[[int, int], dict[str, np.ndarray]],
        rest: np.ndarray | None = None,
    ) -> None:
        """A part of ``n`` samples; ``rest``: its samples where the command is at rest (a
        pass's exact stops, which the planner found), if known."""
        self.parts.append(_Part(self.n, n, take, rest))

    def add_arrays(self, series: dict[str, np.ndarray], rest: np.ndarray | None = None) -> None:
        """A part held whole (a link move: short)."""
        self.add(len(series["q"]), _Held(series), rest)

    def cutting_count(self, i0: int, i1: int) -> int:
        """How many of samples [i0, i1) cut: from a part's own count where it has one
        (``take.cutting_count``, without evaluating the command), else from its command."""
        total = 0
        for p in self.parts:
            a, b = max(i0, p.start) - p.start, min(i1, p.start + p.n) - p.start
            if a < b:
                count = getattr(p.take, "cutting_count", None)
                total += int(count(a, b)) if count else int(np.sum(p.take(a, b)["cutting"]))
        return total

    def rest_samples(self) -> np.ndarray:
        """The block's samples where the command is at rest, as the parts know them, sorted."""
        found = [
            p.start + np.asarray(p.rest, dtype=np.int64) for p in self.parts if p.rest is not None
        ]
        if not found:
            return np.zeros(0, dtype=np.int64)
        return np.unique(np.concatenate(found))

    def peek(self, i0: int, i1: int) -> dict[str, np.ndarray]:
        """The tip and limit ratio of samples [i0, i1), evaluated over that span alone where
        a part can (`blocks._PassTake.peek`): equal to `take`'s to rounding, cheaper on a
        short span (a split run's choice of its split points reads these)."""
        pieces: list[dict[str, np.ndarray]] = []
        for p in self.parts:
            a, b = max(i0, p.start), min(i1, p.start + p.n)
            if a < b:
                peek = getattr(p.take, "peek", None)
                got = peek(a - p.start, b - p.start) if peek else p.take(a - p.start, b - p.start)
                pieces.append({"tip": got["tip"], "limit_ratio": got["limit_ratio"]})
        if len(pieces) == 1:
            return pieces[0]
        return {k: np.concatenate([s[k] for s in pieces]) for k in ("tip", "limit_ratio")}

    def take(self, i0: int, i1: int) -> dict[str, np.ndarray]:
        """The command series of samples [i0, i1) of the block (`COMMAND_KEYS`)."""
        pieces: list[dict[str, np.ndarray]] = []
        for p in self.parts:
            a, b = max(i0, p.start), min(i1, p.start + p.n)
            if a < b:
                pieces.append(p.take(a - p.start, b - p.start))
        if len(pieces) == 1:
            return pieces[0]
        return {k: np.concatenate([s[k] for s in pieces]) for k in COMMAND_KEYS}


@dataclass
class WindowSignals:
    """Every per-sample signal of a stretch of samples, ``offset`` the first's index in the
    run, ``owned`` the samples the stretch reports (the others are context either side)."""

    offset: int
    owned: slice
    cmd: dict[str, np.ndarray]
    refs: AxisReferences
    sim: SimResult
    axes_cmd: AxisSignal
    axes_sim: AxisSignal
    tool_ref: ToolSignal
    drive_effort: np.ndarray  # (N, 5) the drives' force or torque over their limit
    errors: dict[str, np.ndarray]
    last: bool = False  # the stretch owns the run's last sample

    def __len__(self) -> int:
        return len(self.cmd["q"])

    def series(self, own: slice = _ALL) -> dict[str, Any]:
        """The per-sample `RunResult` fields of the stretch's samples ``own`` (default all;
        the errors apart)."""
        c, r, sim = self.cmd, self.refs, self.sim
        fields = {
            "drive_effort": _frozen(self.drive_effort),
            "saturated": _frozen(sim.saturated),
            "velocity_sensed": _frozen(sim.qd_sensed),
            "schedule": {k: _frozen(c[k]) for k in _SCHEDULE_KEYS},
            "cutting": _frozen(c["cutting"]),
            "pass_index": _frozen(c["pass_index"]),
            "axes_cmd": self.axes_cmd,
            "axes_ref": AxisSignal(_frozen(r.q), _frozen(r.qd), _frozen(r.qdd), _frozen(r.jerk)),
            "axes_sim": self.axes_sim,
            "tool_cmd": ToolSignal(_frozen(c["tip"]), _frozen(c["tool_axis"])),
            "tool_ref": self.tool_ref,
            "tool_sim": ToolSignal(_frozen(sim.tool_tip_mm), _frozen(sim.tool_axis)),
        }
        return fields if own == _ALL else {k: _owned(v, own) for k, v in fields.items()}

    def result(self, fields: dict[str, Any], own: slice = _ALL) -> RunResult:
        """The stretch's samples ``own`` (default all, its context included) as a
        `RunResult`, ``fields`` the run's own (scenario, method, period, surface, ...), its
        times the run's."""
        first, stop, _ = own.indices(len(self))
        t_s = (self.offset + first + np.arange(stop - first)) * fields["dt_s"]
        errors = {k: _frozen(v[own]) for k, v in self.errors.items()}
        return RunResult(t_s=t_s, errors=errors, **fields, **self.series(own))


class WindowSink(Protocol):
    def window(self, signals: WindowSignals) -> None: ...


ErrorFunction = Callable[..., dict[str, np.ndarray]]


@dataclass
class _Buffer:
    """The run's rolling signals from sample ``start``: the commands and references as far as
    ruckig has gone, the simulation one sample behind it (`SERVO_MARGIN_CYCLES`)."""

    start: int = 0
    cmd: dict[str, list[np.ndarray]] = field(default_factory=dict)
    ref: list[AxisReferences] = field(default_factory=list)
    sim: list[SimResult] = field(default_factory=list)

    def add_commands(self, cmd: dict[str, np.ndarray], refs: AxisReferences) -> None:
        for k, v in cmd.items():
            self.cmd.setdefault(k, []).append(v)
        self.ref.append(refs)

    def add_sim(self, sim: SimResult) -> None:
        self.sim.append(sim)

    @property
    def simulated(self) -> int:
        """The run's samples simulated so far (the end of the complete ones)."""
        return self.start + sum(len(s) for s in self.sim)

    def refs_from(self, index: int) -> AxisReferences:
        """The references from run sample ``index`` on, as ruckig has produced them."""
        refs = self._join_refs()
        return _slice_refs(refs, index - self.start, None)

    def _join_refs(self) -> AxisReferences:
        refs = _cat_refs(self.ref)
        self.ref = [refs]
        return refs

    def complete(self) -> dict[str, Any]:
        """The samples from ``start`` that every stage has produced, joined."""
        sim = _cat_sims(self.sim)
        self.sim = [sim]
        n = len(sim)
        cmd = {k: _cat(v) for k, v in self.cmd.items()}
        self.cmd = {k: [v] for k, v in cmd.items()}
        refs = self._join_refs()
        return {
            "cmd": {k: v[:n] for k, v in cmd.items()},
            "ref": _slice_refs(refs, 0, n),
            "sim": sim,
        }

    def drop_before(self, index: int) -> None:
        """Forget the run's samples before ``index``."""
        k = index - self.start
        if k <= 0:
            return
        self.complete()
        self.cmd = {key: [v[0][k:]] for key, v in self.cmd.items()}
        self.ref = [_slice_refs(self.ref[0], k, None)]
        self.sim = [_slice_sim(self.sim[0], k, None)]
        self.start = index


def _cat(parts: Sequence[np.ndarray]) -> np.ndarray:
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


_REF_FIELDS = ("t_s", "q", "qd", "qdd", "jerk", "target_clamped")
_SIM_FIELDS = (
    "t_s", "q", "qd", "qdd", "torque", "tool_tip_mm", "tool_axis", "saturated", "qd_sensed",
)  # fmt: skip


def _cat_refs(parts: Sequence[AxisReferences]) -> AxisReferences:
    if len(parts) == 1:
        return parts[0]
    f: dict[str, Any] = {k: np.concatenate([getattr(p, k) for p in parts]) for k in _REF_FIELDS}
    return AxisReferences(dt_s=parts[0].dt_s, **f)


def _slice_refs(r: AxisReferences, a: int | None, b: int | None) -> AxisReferences:
    f: dict[str, Any] = {k: getattr(r, k)[a:b] for k in _REF_FIELDS}
    return AxisReferences(dt_s=r.dt_s, **f)


def _cat_sims(parts: Sequence[SimResult]) -> SimResult:
    if len(parts) == 1:
        return parts[0]
    f: dict[str, Any] = {k: np.concatenate([getattr(p, k) for p in parts]) for k in _SIM_FIELDS}
    return SimResult(dt_s=parts[0].dt_s, axis_names=parts[0].axis_names, **f)


def _slice_sim(s: SimResult, a: int | None, b: int | None) -> SimResult:
    f: dict[str, Any] = {k: getattr(s, k)[a:b] for k in _SIM_FIELDS}
    return SimResult(dt_s=s.dt_s, axis_names=s.axis_names, **f)


def _arc(tip_mm: np.ndarray) -> np.ndarray:
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(tip_mm, axis=0), axis=1))))


def _context_end(arcs: Sequence[np.ndarray], done: int) -> int:
    """The end (exclusive, a buffer index) of the samples from ``done`` on whose forward
    context is complete: `CONTOUR_WINDOW_MM` of every path after them in the buffer, one more
    sample for the segment the window's edge cuts, and `_EDGE` samples for differences."""
    end = len(arcs[0]) - _EDGE
    for arc in arcs:
        end = min(end, int(np.searchsorted(arc, arc[-1] - CONTOUR_WINDOW_MM, side="left")) - 1)
    return max(end, done)


def _context_start(arcs: Sequence[np.ndarray], done: int) -> int:
    """The first buffer index that the samples from ``done`` on still need: the backward
    counterpart of `_context_end`."""
    start = max(done - _EDGE, 0)
    if done >= len(arcs[0]):
        return start
    for arc in arcs:
        first = int(np.searchsorted(arc, arc[done] - CONTOUR_WINDOW_MM, side="left")) - 1
        start = min(start, max(first, 0))
    return start


@dataclass
class FollowSettings:
    """What the stages after the feed timing need of the run."""

    machine: Machine
    dt_s: float
    limits_scale: np.ndarray  # (3, 1): velocity, acceleration, jerk
    settings: ServoSettings = IDEAL
    window_cycles: int = DEFAULT_WINDOW_CYCLES
    errors: ErrorFunction | None = None  # (WindowSignals) -> error series of the stretch


def _windows(n: int, size: int) -> Iterator[tuple[int, int]]:
    for i0 in range(0, n, size):
        yield i0, min(n, i0 + size)


Producer = Callable[[Sequence[BlockCommand], FollowSettings, _Buffer], Iterator[int]]


def follow_blocks(
    blocks: Sequence[BlockCommand],
    fs: FollowSettings,
    sinks: Sequence[WindowSink],
    progress: Callable[[int], None] | None = None,
    produce: Producer | None = None,
) -> int:
    """Follow every block window by window; each finished stretch of the run goes to every
    sink, its context either side included. ``progress(samples)`` after each stretch.
    ``produce`` runs ruckig and the servos into the buffer (default `_produce`; a split
    window's own, `machine_sim.split`). Returns the run's sample count."""
    n_run = sum(b.n for b in blocks)
    buf = _Buffer()
    size = fs.window_cycles
    done = 0  # the run's samples before `done` have gone to the sinks
    waiting = 0  # windows produced since the last stretch went out
    producer = _produce if produce is None else produce
    for produced in _with_buffered_partial(producer(blocks, fs, buf), buf):
        waiting += 1
        last = produced == n_run
        j = buf.complete()
        tool_ref = ToolSignal(*forward_kinematics(fs.machine, j["ref"].q))
        arcs = (_arc(j["cmd"]["tip"]), _arc(tool_ref.tip_mm))
        local_done = done - buf.start
        if last:
            end = len(arcs[0])
        else:
            end = _context_end(arcs, local_done)
            if end <= local_done:
                if waiting < _MAX_WINDOWS_BUFFERED:
                    continue  # at rest: wait for the path to move on
                end = len(arcs[0]) - _EDGE
        start = max(_context_start(arcs, local_done), local_done - _MAX_BACK_WINDOWS * size)
        hi = len(arcs[0])
        stretch = _stretch(j, tool_ref, fs, start, hi, slice(local_done - start, end - start))
        stretch.offset = buf.start + start
        stretch.last = last
        for sink in sinks:
            sink.window(stretch)
        done = buf.start + end
        waiting = 0
        if progress is not None:
            progress(done)
        if not last:
            keep_from = max(_context_start(arcs, end), end - _MAX_BACK_WINDOWS * size)
            buf.drop_before(buf.start + max(keep_from, 0))
            release_freed()  # the window's arrays (`machine_sim._memory`)
    return n_run


def _with_buffered_partial(produced: Iterator[int], buf: _Buffer) -> Iterator[int]:
    """``produced``, with a stage's failure holding, as its partial result, the stage's
    samples from the buffer's start (not the failing window's alone): what was computed is
    kept (the samples the sinks already took are theirs)."""
    try:
        yield from produced
    except SimulationError as exc:
        if isinstance(exc.partial, AxisReferences) and buf.ref:
            exc.partial = _cat_refs([*buf.ref, exc.partial])
        elif isinstance(exc.partial, SimResult) and buf.sim:
            exc.partial = _cat_sims([*buf.sim, exc.partial])
        raise


def _produce(blocks: Sequence[BlockCommand], fs: FollowSettings, buf: _Buffer) -> Iterator[int]:
    """Run ruckig and the servos window by window into ``buf``; yield the run's samples
    simulated after each window. Each block starts afresh (from its first command, the
    servos from rest on it, their clocks and cycles counted from it, as ever); within a
    block both carry their state."""
    offset = 0
    for block in blocks:
        windows = _windows(block.n, fs.window_cycles)
        for done in produce_block(block, fs, buf, windows, buffered=offset):
            yield offset + done
        offset += block.n


Reader = Callable[[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]]


def produce_block(
    block: BlockCommand,
    fs: FollowSettings,
    buf: _Buffer,
    windows: Iterable[tuple[int, int]],
    *,
    buffered: int = 0,
    ahead: Reader | None = None,
    start: int = 0,
    n_block: int | None = None,
) -> Iterator[int]:
    """Ruckig and the servos over one block's ``windows`` ([i0, i1) of ``block``) into
    ``buf`` (holding ``buffered`` samples before the block's first), both carrying their
    state from window to window; yield the block's samples simulated after each window.

    ``start``, ``n_block`` and ``ahead``: the block is a stretch of a longer one starting at
    that one's sample ``start`` (a split window, `machine_sim.split`): ruckig and the servos
    count their cycles from the longer block's start, and ruckig's look-ahead reads it
    through ``ahead`` (default: from each window's own commands, then the block)."""
    n = block.n
    n_block = n if n_block is None else n_block
    jerk_carry: Any = None
    servo_carry: Any = None
    servo_end = 0  # block samples simulated
    for i0, i1 in windows:
        cmd = block.take(i0, i1)
        reads = _Ahead(block, i0, cmd) if ahead is None else ahead
        refs = jerk_limited_window(
            fs.machine, reads, start + i0, start + i1, n_block, fs.dt_s, carry=jerk_carry,
            limits_scale=fs.limits_scale,
        )  # fmt: skip
        jerk_carry = refs.carry
        buf.add_commands(cmd, refs)
        # The servo window ends a sample short of ruckig's (its last held acceleration
        # reads the next reference), except at the block's end.
        s1 = n if i1 == n else i1 - SERVO_MARGIN_CYCLES
        if s1 <= servo_end:
            continue
        sim = simulate(
            fs.machine, buf.refs_from(buffered + servo_end), fs.dt_s, settings=fs.settings,
            carry=servo_carry, n_out=s1 - servo_end, cycle_offset=start + servo_end,
        )  # fmt: skip
        servo_carry = sim.carry
        buf.add_sim(sim)
        servo_end = s1
        yield servo_end


@dataclass
class _Ahead:
    """The commands ruckig reads, ``q, qd, qdd`` of block samples [a, b): from the window's
    own (``cmd``, from block sample ``start``) where it covers them, the look-ahead past it
    from the block (the next window's chunk, which the plan then holds for it)."""

    block: BlockCommand
    start: int
    cmd: dict[str, np.ndarray]

    def __call__(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        stop = self.start + len(self.cmd["q"])
        if self.start <= a and b <= stop:
            part = {k: v[a - self.start : b - self.start] for k, v in self.cmd.items()}
        elif self.start <= a < stop:
            ahead = self.block.take(stop, b)
            part = {k: np.concatenate((self.cmd[k][a - self.start :], ahead[k])) for k in _QS}
        else:
            part = self.block.take(a, b)
        return part["q"], part["qd"], part["qdd"]


def _stretch(
    j: dict[str, Any], tool_ref: ToolSignal, fs: FollowSettings, lo: int, hi: int, owned: slice
) -> WindowSignals:
    """Samples [lo, hi) of the buffer's complete signals ``j`` (``tool_ref`` their
    references' tool poses) as a stretch with its errors."""
    cmd = {k: v[lo:hi] for k, v in j["cmd"].items()}
    refs = _slice_refs(j["ref"], lo, hi)
    sim = _slice_sim(j["sim"], lo, hi)
    dt = fs.dt_s
    # The jerk by central differences over the stretch, its first and last samples one-sided:
    # at the run's ends as the all-at-once run has them, elsewhere outside what it owns.
    axes_cmd = AxisSignal(cmd["q"], cmd["qd"], cmd["qdd"], _gradient(cmd["qdd"], dt))
    axes_sim = AxisSignal(sim.q, sim.qd, sim.qdd, _gradient(sim.qdd, dt))
    ref_pose = _owned(tool_ref, slice(lo, hi))
    effort = sim.torque / np.asarray(fs.machine.force_max, dtype=float)
    out = WindowSignals(0, owned, cmd, refs, sim, axes_cmd, axes_sim, ref_pose, effort, {})
    if fs.errors is not None:
        out.errors = fs.errors(out)
    return out


def _gradient(values: np.ndarray, dt_s: float) -> np.ndarray:
    if len(values) < 2:
        return np.zeros_like(values)
    return np.gradient(values, dt_s, axis=0)


@dataclass(frozen=True)
class window_errors:  # called as the function it was; a class, so that it pickles
    """The error split of a stretch (`split_errors`): the samples it owns, its context
    searched but not measured. Plain data, so that a worker process can be sent it
    (`machine_sim.split`)."""

    surface: Any
    clamp: bool
    cutter: Any
    machine: Machine

    def __call__(self, w: WindowSignals) -> dict[str, np.ndarray]:
        c = w.cmd
        return split_errors(
            self.surface,
            c["cutting"],
            c["pass_index"],
            ToolSignal(c["tip"], c["tool_axis"]),
            w.tool_ref,
            ToolSignal(w.sim.tool_tip_mm, w.sim.tool_axis),
            tool_axis_of_axes=forward_kinematics(self.machine, c["q"])[1],
            clamp=self.clamp,
            cutter=self.cutter,
            owned=w.owned,
        )


@dataclass
class KeepSignals:
    """The sink that keeps every sample: the owned part of each stretch, joined at the end
    into the whole run's signals (what `RunResult` holds), for the outputs that need every
    sample (a recording, --arrays, the plots, the cut, the standard tests)."""

    parts: list[dict[str, Any]] = field(default_factory=list)

    def window(self, signals: WindowSignals) -> None:
        own = signals.owned
        errors = {k: v[own] for k, v in signals.errors.items()}
        self.parts.append({**signals.series(own), "errors": errors})

    def joined(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The run's signals (`RunResult` fields) and its error series."""
        if not self.parts:
            raise MachineSimError("the run produced no samples")
        sig = _join([{k: v for k, v in p.items() if k != "errors"} for p in self.parts])
        errors = {
            k: np.concatenate([p["errors"][k] for p in self.parts]) for k in self.parts[0]["errors"]
        }
        return sig, errors


def _frozen(values: Any) -> Any:
    """A read-only view of ``values`` (None stays None): the signals and the `RunResult` a
    sink builds from a stretch then hold views of the stretch's arrays instead of copying
    them (`machine_sim._arrays.readonly` copies a writable view, not a read-only one)."""
    if not isinstance(values, np.ndarray):
        return values
    view = values.view()
    view.setflags(write=False)
    return view


def _owned(value: Any, own: slice) -> Any:
    if value is None:
        return None
    if isinstance(value, np.ndarray):
        return value[own]
    if isinstance(value, dict):
        return {k: v[own] for k, v in value.items()}
    if isinstance(value, AxisSignal):
        return AxisSignal(value.q[own], value.qd[own], value.qdd[own], value.jerk[own])
    if isinstance(value, ToolSignal):
        return ToolSignal(value.tip_mm[own], value.tool_axis[own])
    raise TypeError(type(value))


def _join(parts: list[dict[str, Any]]) -> dict[str, Any]:
    first = parts[0]
    out: dict[str, Any] = {}
    for key, value in first.items():
        values = [p[key] for p in parts]
        if isinstance(value, np.ndarray):
            out[key] = _cat(values)
        elif isinstance(value, dict):
            out[key] = {k: _cat([v[k] for v in values]) for k in value}
        elif isinstance(value, AxisSignal):
            out[key] = AxisSignal(
                *(_cat([getattr(v, f) for v in values]) for f in ("q", "qd", "qdd", "jerk"))
            )
        elif isinstance(value, ToolSignal):
            out[key] = ToolSignal(
                _cat([v.tip_mm for v in values]), _cat([v.tool_axis for v in values])
            )
    return out


@dataclass
class SummarySink:
    """The sink that keeps the report's statistics online (`evaluate.online.RunSummary`),
    each stretch summarised and merged into the run's so far."""

    machine: Machine
    fields: dict[str, Any]
    summary: Any = None
    cutting_before: int = 0  # the run's cutting samples before the first stretch (a split window)

    def window(self, signals: WindowSignals) -> None:
        from machine_sim.evaluate.online import RunSummary  # noqa: PLC0415

        result = signals.result(self.fields)
        s = self.summary
        before = self.cutting_before if s is None else s.cutting_before + s.cutting
        part = RunSummary.of_window(
            result, self.machine, offset=signals.offset, owned=signals.owned,
            cutting_before=before, at_run_end=signals.last,
        )  # fmt: skip
        self.summary = part if self.summary is None else self.summary.merge(part)

    def parts(self, *args: Any) -> dict[str, Any]:
        """The report's per-sample statistics (`RunSummary.report_parts`)."""
        if self.summary is None:
            raise MachineSimError("the run produced no samples")
        return dict(self.summary.report_parts(*args))
