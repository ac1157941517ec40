"""Decimation of a long run for its recording: what a viewer can show, and what an engineer seeks.

A 15-minute run at the 1 kHz servo rate has 900 000 samples in each of ~70 plotted series; sent
whole, its recording is over 1 GB. A plot is a few thousand pixels wide and a 3-D line of 10⁵
points is finer than the screen, so by default the recording keeps about what can be shown, in
the way that keeps what an engineer looks for:

* **scalar series** (axis position ... jerk, every error series): `minmax_indices` keeps, in each
  bucket of ``k`` samples, the samples at the bucket's minimum and maximum, in time order. A 1 µm
  error spike or a jerk peak keeps its true value and its time; the global extremes are exact.
* **step series** (cutting, pass index): `change_indices` keeps the first sample of every new
  value (and the last sample): exact for a step plot.
* **3-D tool paths**: `path_indices` keeps a sample every ``stride``, both samples of every cutting
  start and stop, and then the corners: rounds of Douglas–Peucker refinement add, in every
  segment, the sample farthest from the segment's chord while it is farther than a tolerance
  and the budget lasts (sharpest first).
* **machine animation**: every ``stride``-th sample (`animation_indices`) at a rate a viewer plays.

Every selection keeps both sides of each NaN gap (the last finite sample and the first NaN, the
last NaN and the first finite sample): a gap (an error series on a link move) stays a gap at its
true place and is never drawn across. A run within the `DecimationTargets` is kept whole, so a
short run is recorded exactly as at full rate; `Decimation.for_run(..., full_rate=True)` keeps
every sample of any run.

All index arrays returned are increasing (time order) and unique.

Streamed (a run recorded window by window, `machine_sim.evaluate.recording_stream`): the run's
sample count is known before its first window, so `Decimation.for_run` fixes the bucket size,
the path stride and the animation rate up front, and the `Streamed*` selectors take the run's
samples part by part, in order. Where the decimation is local they keep exactly the samples
the whole-run functions keep: the buckets are aligned to the run's sample indices (a bucket a
window's edge cuts waits for the next window), the animation and the path's regular samples
are strided by the run's index, and a change of a step series, of ``cutting`` or of a NaN gap
across a window's edge keeps both its samples. The one global step is the paths'
Douglas–Peucker budget: `StreamedPath` gives each stretch its share of ``max_points``, in
proportion to its samples (what a stretch leaves unused goes to the next), so a streamed path
adds the same regular samples, cutting starts / stops and gap edges, and corners farther than
the tolerance while its share lasts; a run recorded in one part is the whole-run selection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from machine_sim.errors import MachineSimError

__all__ = [
    "PATH_TOLERANCE_MM",
    "Decimation",
    "DecimationTargets",
    "StreamedFrames",
    "StreamedPath",
    "StreamedSeries",
    "StreamedSteps",
    "animation_indices",
    "animation_stride",
    "bucket_size",
    "change_indices",
    "gap_edges",
    "minmax_indices",
    "path_indices",
]

PATH_TOLERANCE_MM = 1e-3
"""A decimated tool path stays within 1 µm of every sample it drops, while its budget lasts: a
tenth of the ~10 µm servo and total errors the cmd / ref / sim paths are compared for."""

# A chord shorter than this is a point (the tool dwells): measure the distance from that point.
_CHORD_EPS_MM = 1e-9
# Douglas–Peucker halves a segment per round in the typical case, so 32 rounds resolve segments
# of 2³² samples; the cap only guards against degenerate input.
_MAX_ROUNDS = 32


@dataclass(frozen=True)
class DecimationTargets:
    """The most a default recording keeps of one run; a run within them is kept whole.

    Attributes
    ----------
    series_points : int
        Points per scalar series (>= 4). 20 000: a plot pane is 1 000 - 4 000 px wide and min/max
        needs two points per pixel column, so 20 000 points hold every column's extremes on a
        4K screen with ~2.5x zoom to spare. About 70 series x 20 000 points x ~22 B (time,
        value, row id) is ~30 MB, whatever the run's length.
    path_points : int
        Points per 3-D tool path (>= 4): half for the regular samples, half for the corners.
        100 000: 3 paths x 100 000 x 12 B (float32 xyz) is ~3.6 MB, which a viewer draws
        without effort; a 15-minute run at 3000 mm/min keeps a sample every ~0.9 mm before the
        corners are added. A run up to 100 s at 1 kHz keeps its paths whole.
    animation_frames : int
        Frames of the machine animation (>= 2) before its rate drops below the highest rate
        (``animation_rate_hz``, 100 Hz). 30 000: 100 Hz for runs up to 5 minutes; a frame (5
        bodies, the workpiece, 3 tool tips and axes) is ~370 B, so ~11 MB.
    min_animation_rate_hz : float
        The animation never drops below this rate (> 0) to meet ``animation_frames``. 30 Hz:
        video rate, below which played-back motion stutters. A 15-minute run animates at 33 Hz;
        runs over 1000 s keep 30 Hz and grow by ~40 MB an hour.
    """

    series_points: int = 20_000
    path_points: int = 100_000
    animation_frames: int = 30_000
    min_animation_rate_hz: float = 30.0

    def __post_init__(self) -> None:
        for name, least in (("series_points", 4), ("path_points", 4), ("animation_frames", 2)):
            value = getattr(self, name)
            if not (isinstance(value, int | np.integer) and value >= least):
                raise MachineSimError(f"{name} = {value!r}: expected an integer >= {least}")
        rate = self.min_animation_rate_hz
        if not (math.isfinite(rate) and rate > 0.0):
            raise MachineSimError(f"min_animation_rate_hz = {rate}: expected a rate > 0")


@dataclass(frozen=True)
class Decimation:
    """How one run is recorded, per kind of series: every sample or its decimation.

    Build it with `for_run`. ``series_bucket`` and ``path_stride`` are 1 where every sample is
    kept; ``animation_rate_hz`` is the highest animation rate (the stride is
    `animation_stride` of it).
    """

    dt_s: float
    series_bucket: int
    steps_at_changes: bool
    path_stride: int
    path_points: int
    animation_rate_hz: float

    @classmethod
    def for_run(
        cls,
        n_samples: int,
        dt_s: float,
        *,
        full_rate: bool = False,
        targets: DecimationTargets | None = None,
        animation_rate_hz: float = 100.0,
    ) -> Decimation:
        """The decimation of a run of ``n_samples`` samples every ``dt_s`` seconds.

        ``full_rate`` keeps every sample of the series and paths, and animates at
        ``animation_rate_hz``. Otherwise each kind is decimated to its target in ``targets``
        (default `DecimationTargets()`) when the run exceeds it.
        """
        animation_stride(dt_s, animation_rate_hz)  # raises unless both are > 0
        if full_rate:
            return cls(dt_s, 1, False, 1, n_samples, animation_rate_hz)
        targets = targets or DecimationTargets()
        bucket = bucket_size(n_samples, targets.series_points)
        path_stride = 1
        if n_samples > targets.path_points:
            path_stride = math.ceil(n_samples / (targets.path_points // 2))
        rate_hz = animation_rate_hz
        duration_s = n_samples * dt_s
        if duration_s * rate_hz > targets.animation_frames:
            floor_hz = min(targets.min_animation_rate_hz, animation_rate_hz)
            rate_hz = max(floor_hz, targets.animation_frames / duration_s)
        return cls(dt_s, bucket, bucket > 1, path_stride, targets.path_points, rate_hz)

    def series(self, values: np.ndarray) -> np.ndarray:
        """Indices kept of one scalar series (`minmax_indices`)."""
        return minmax_indices(values, self.series_bucket)

    def steps(self, values: np.ndarray) -> np.ndarray:
        """Indices kept of one step series: at its changes when decimating, else every one."""
        if self.steps_at_changes:
            return change_indices(values)
        return np.arange(len(values))

    def path(self, points: np.ndarray, cutting: np.ndarray) -> np.ndarray:
        """Indices kept of one 3-D path (`path_indices`)."""
        return path_indices(points, cutting, self.path_stride, self.path_points)

    def frames(self, t_s: np.ndarray) -> np.ndarray:
        """Indices of the animation frames (`animation_indices`)."""
        return animation_indices(t_s, self.dt_s, self.animation_rate_hz)

    def describe(self) -> dict[str, str]:
        """The servo rate and what is kept, per kind: ``series``, ``steps``, ``paths``,
        ``animation``; e.g. ``"1000 Hz; recorded decimated min/max in buckets of 90 samples"``."""
        servo = f"{_hz(1.0 / self.dt_s)}; recorded "
        every = f"every sample ({_hz(1.0 / self.dt_s)})"
        series = every
        if self.series_bucket > 1:
            series = f"decimated min/max in buckets of {self.series_bucket} samples"
        steps = "at every change (exact for a step plot)" if self.steps_at_changes else every
        paths = every
        if self.path_stride > 1:
            paths = (
                f"one sample in {self.path_stride}, each cutting start / stop, and corners "
                f"farther than {PATH_TOLERANCE_MM:g} mm from the chord "
                f"(at most {self.path_points} points)"
            )
        stride = animation_stride(self.dt_s, self.animation_rate_hz)
        animation = f"{_hz(1.0 / (stride * self.dt_s))} (one sample in {stride})"
        if stride == 1:
            animation = every
        kinds = {"series": series, "steps": steps, "paths": paths, "animation": animation}
        return {kind: servo + text for kind, text in kinds.items()}


def _hz(rate_hz: float) -> str:
    return f"{rate_hz:.3g} Hz" if rate_hz < 100 else f"{rate_hz:.0f} Hz"


def bucket_size(n_samples: int, max_points: int) -> int:
    """Samples per min/max bucket so that ``n_samples`` fit in ``max_points`` (1: they fit).

    Two points per bucket plus the first and last sample make at most ``max_points``
    (``max_points >= 4``); NaN gap edges come on top (`minmax_indices`).
    """
    if max_points < 4:
        raise MachineSimError(f"max_points = {max_points}: expected >= 4")
    if n_samples <= max_points:
        return 1
    return math.ceil(n_samples / ((max_points - 2) // 2))


def gap_edges(values: np.ndarray) -> np.ndarray:
    """Both samples at every start and end of a NaN run, unsorted (rows of ``(N, 3)``: any NaN).

    Returns
    -------
    ndarray of int
        For each change between finite and NaN at samples ``i``, ``i + 1``: ``i`` and ``i + 1``.
    """
    nan = np.isnan(np.asarray(values, dtype=float))
    if nan.ndim > 1:
        nan = nan.any(axis=tuple(range(1, nan.ndim)))
    change = np.flatnonzero(nan[1:] != nan[:-1])
    return np.concatenate([change, change + 1])


def minmax_indices(values: np.ndarray, bucket: int) -> np.ndarray:
    """Indices of min/max decimation: each bucket's min and max, the ends and the NaN gap edges.

    Buckets are ``bucket`` consecutive samples from sample 0 (the last one may be shorter). A
    bucket's extremes are taken over its finite samples (the first occurrence on ties); a bucket
    of NaN only keeps nothing but its gap edges.

    Parameters
    ----------
    values : ndarray, shape (N,)
        One scalar series; NaN marks a gap.
    bucket : int
        Samples per bucket (>= 1); 1 keeps every sample.

    Returns
    -------
    ndarray of int, shape (M,)
        Increasing indices into ``values``; ``M <= 2 ceil(N / bucket) + 2 + 2 × (NaN edges)``.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 1:
        raise MachineSimError(f"values has shape {values.shape}: expected (N,)")
    if bucket < 1:
        raise MachineSimError(f"bucket = {bucket}: expected >= 1")
    n = len(values)
    if bucket == 1 or n <= 2:
        return np.arange(n)
    n_full = n // bucket * bucket
    picks = [np.array([0, n - 1]), gap_edges(values)]
    picks += _bucket_extremes(values[:n_full].reshape(-1, bucket), 0)
    if n_full < n:
        picks += _bucket_extremes(values[n_full:].reshape(1, -1), n_full)
    return np.unique(np.concatenate(picks))


def _bucket_extremes(buckets: np.ndarray, offset: int) -> list[np.ndarray]:
    """Sample indices of each row's min and max over its finite values (rows all NaN: none).

    The NaN-free case (the usual one) is a plain argmin / argmax on a view, with no copy."""
    rows = np.arange(len(buckets))
    nan = np.isnan(buckets)
    if nan.any():
        low = np.where(nan, np.inf, buckets).argmin(axis=1)
        high = np.where(nan, -np.inf, buckets).argmax(axis=1)
        finite = ~nan.all(axis=1)
        rows, low, high = rows[finite], low[finite], high[finite]
    else:
        low, high = buckets.argmin(axis=1), buckets.argmax(axis=1)
    start = offset + rows * buckets.shape[1]
    return [start + low, start + high]


def change_indices(values: np.ndarray) -> np.ndarray:
    """Indices of a step series' changes: sample 0, each sample whose value differs from the one
    before, and the last sample. Drawn as steps (held until the next change) it is exact.

    NaN differs from everything, so each NaN sample is kept.
    """
    values = np.asarray(values)
    n = len(values)
    if n == 0:
        return np.arange(0)
    changed = np.flatnonzero(values[1:] != values[:-1]) + 1
    return np.unique(np.concatenate([[0], changed, [n - 1]]))


def path_indices(
    points: np.ndarray,
    cutting: np.ndarray,
    stride: int,
    max_points: int,
    tolerance_mm: float = PATH_TOLERANCE_MM,
) -> np.ndarray:
    """Indices kept of a 3-D path: every ``stride``-th sample, the ends, both samples of every
    change of ``cutting`` and of every NaN gap, then corners while the budget lasts.

    Corners: rounds of Douglas–Peucker refinement. In each round every segment between kept
    samples whose farthest sample lies more than ``tolerance_mm`` from the segment's chord is
    split at that sample (the apex of a corner, the peak of an overshoot); when the budget
    ``max_points`` cannot take them all, the farthest go first.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        The path, mm.
    cutting : ndarray, shape (N,)
        Cutting flags; both samples at each change are kept so the strips split where they did.
    stride : int
        Regular spacing in samples (>= 1); 1 keeps every sample.
    max_points : int
        Most points the corners are added up to (the regular samples and changes come first).
    tolerance_mm : float, optional
        Distance from the chord beyond which a sample is a corner, mm.

    Returns
    -------
    ndarray of int
        Increasing indices into ``points``.
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    if stride < 1:
        raise MachineSimError(f"stride = {stride}: expected >= 1")
    if stride == 1 or n <= 2:
        return np.arange(n)
    changes = np.flatnonzero(np.diff(np.asarray(cutting, dtype=bool)))
    kept = np.unique(
        np.concatenate([np.arange(0, n, stride), [n - 1], changes, changes + 1, gap_edges(points)])
    )
    return _add_corners(points, kept, tolerance_mm, max_points)


def _add_corners(
    points: np.ndarray, kept: np.ndarray, tolerance_mm: float, max_points: int
) -> np.ndarray:
    """Douglas–Peucker rounds over all segments at once (see `path_indices`).

    Only segments split in the previous round are measured again: the others already lie
    within the tolerance, which keeps the rounds after the first cheap."""
    dirty = np.ones(len(kept) - 1, dtype=bool)
    for _ in range(_MAX_ROUNDS):
        room = max_points - len(kept)
        if room <= 0 or not dirty.any():
            break
        corners, distance = _farthest_samples(points, kept, dirty, tolerance_mm)
        if len(corners) == 0:
            break
        if len(corners) > room:
            corners = np.sort(corners[np.argsort(-distance, kind="stable")[:room]])
        kept = np.union1d(kept, corners)
        is_new = np.isin(kept, corners)
        dirty = is_new[:-1] | is_new[1:]
    return kept


def _farthest_samples(
    points: np.ndarray, kept: np.ndarray, dirty: np.ndarray, tolerance_mm: float
) -> tuple[np.ndarray, np.ndarray]:
    """In each dirty segment ``kept[m] .. kept[m + 1]``, the sample farthest from its chord, if
    farther than ``tolerance_mm``: (indices, distances). NaN samples are never chosen."""
    # Segment of every sample; the last sample closes the last segment.
    segment = np.repeat(np.arange(len(kept) - 1), np.diff(kept))
    segment = np.append(segment, len(kept) - 2)
    samples = np.flatnonzero(dirty[segment])
    segment = segment[samples]
    start = points[kept[segment]]
    chord = points[kept[segment + 1]] - start
    offset = points[samples] - start
    length = np.linalg.norm(chord, axis=1)
    is_point = ~(length > _CHORD_EPS_MM)  # also a NaN chord: its distances are NaN anyway
    across = np.linalg.norm(np.cross(offset, chord), axis=1) / np.where(is_point, 1.0, length)
    distance = np.where(is_point, np.linalg.norm(offset, axis=1), across)
    distance = np.where(np.isnan(distance), -1.0, distance)
    # Dirty segments are runs of consecutive samples: the max of each by reduceat at its start.
    firsts = np.flatnonzero(np.diff(segment, prepend=-1))
    longest = np.repeat(np.maximum.reduceat(distance, firsts), np.diff(firsts, append=len(segment)))
    candidates = np.flatnonzero((distance > tolerance_mm) & (distance >= longest))
    _, first = np.unique(segment[candidates], return_index=True)  # one per segment
    chosen = candidates[first]
    return samples[chosen], distance[chosen]


def animation_stride(dt_s: float, rate_hz: float) -> int:
    """Samples between animation frames: ``ceil(1 / (rate_hz dt_s))``, so at most ``rate_hz``."""
    if not (dt_s > 0.0 and rate_hz > 0.0):
        raise MachineSimError(f"dt_s = {dt_s}, rate_hz = {rate_hz}: expected both > 0")
    # The small tolerance keeps an exact ratio (1 kHz / 100 Hz = 10) from rounding up to 11.
    return max(1, math.ceil(1.0 / (rate_hz * dt_s) - 1e-9))


def animation_indices(t_s: np.ndarray, dt_s: float, rate_hz: float) -> np.ndarray:
    """Sample indices of the decimated animation: every ``stride``-th sample plus the last.

    ``stride = ceil(1 / (rate_hz * dt_s))`` (`animation_stride`), so the animation runs at most
    at ``rate_hz``.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Sample times, s.
    dt_s : float
        Sample period, s (> 0).
    rate_hz : float
        Highest animation rate, Hz (> 0).

    Returns
    -------
    ndarray of int, shape (M,)
        Increasing indices into ``t_s``, starting at 0 and ending at N - 1 (empty if N = 0).

    Raises
    ------
    MachineSimError
        ``dt_s`` or ``rate_hz`` is not positive.
    """
    n_samples = len(t_s)
    indices = np.arange(0, n_samples, animation_stride(dt_s, rate_hz))
    if n_samples and indices[-1] != n_samples - 1:
        indices = np.append(indices, n_samples - 1)
    return indices


# --- streamed: the run's samples part by part -------------------------------------------------


class StreamedSeries:
    """`minmax_indices` of one scalar series whose samples come part by part, in order.

    Each `add` returns the samples kept so far that are final: every whole bucket's min and
    max (buckets of ``bucket`` run samples from sample 0; the samples of a bucket a part's end
    cuts wait for the next part), the first sample, both samples of each NaN gap edge (an edge
    across parts keeps the sample before it, from the part before), and with ``last`` the
    trailing bucket and the last sample. The union over the parts is ``minmax_indices`` of the
    whole series; a part may return the one sample before its first (a gap edge's), so the
    returned times are increasing within a part, not across parts.
    """

    def __init__(self, bucket: int) -> None:
        if bucket < 1:
            raise MachineSimError(f"bucket = {bucket}: expected >= 1")
        self.bucket = bucket
        self.start = 0  # run index of the first pending sample (a multiple of bucket)
        self.pending_t = np.empty(0)
        self.pending_v = np.empty(0)
        self.before: tuple[float, float] | None = None  # (t, value) of sample start - 1
        self.last_kept = -1  # run index of the latest sample returned

    def add(self, t_s: np.ndarray, values: np.ndarray, last: bool) -> tuple[np.ndarray, np.ndarray]:
        """The times and values of the samples now known to be kept (see the class)."""
        t_s, values = np.asarray(t_s, dtype=float), np.asarray(values, dtype=float)
        if self.bucket == 1:
            self.start += len(values)
            return t_s, values
        t_all = np.concatenate((self.pending_t, t_s))
        v_all = np.concatenate((self.pending_v, values))
        m = len(v_all) if last else len(v_all) // self.bucket * self.bucket
        part = v_all[:m]
        picks: list[np.ndarray] = [np.arange(0)]
        if m:
            full = m // self.bucket * self.bucket
            picks += _bucket_extremes(part[:full].reshape(-1, self.bucket), 0)
            if full < m:
                picks += _bucket_extremes(part[full:].reshape(1, -1), full)
            picks.append(gap_edges(part))
            if self.start == 0:
                picks.append(np.array([0]))
            if last:
                picks.append(np.array([m - 1]))
        edge = m > 0 and self.before is not None and np.isnan(self.before[1]) != np.isnan(part[0])
        if edge:
            picks.append(np.array([0]))
        # A mask, not np.unique: one pass over the part, no sort of its picks.
        chosen = np.zeros(m, dtype=bool)
        chosen[np.concatenate(picks).astype(int)] = True
        kept = np.flatnonzero(chosen)
        out_t, out_v = t_all[kept], v_all[kept]
        if edge and self.before is not None and self.start - 1 > self.last_kept:
            # the gap edge's sample in the part before, not kept there
            out_t = np.concatenate(([self.before[0]], out_t))
            out_v = np.concatenate(([self.before[1]], out_v))
        if len(kept):
            self.last_kept = self.start + int(kept[-1])
        if m:
            self.before = (float(t_all[m - 1]), float(v_all[m - 1]))
        self.pending_t, self.pending_v = t_all[m:], v_all[m:]
        self.start += m
        return out_t, out_v


class StreamedSteps:
    """`Decimation.steps` of a step series whose samples come part by part, in order: at its
    changes (the first sample, each sample differing from the one before it, even across
    parts, and with ``last`` the last sample), or every sample when not decimating."""

    def __init__(self, at_changes: bool) -> None:
        self.at_changes = at_changes
        self.before: float | None = None

    def add(self, t_s: np.ndarray, values: np.ndarray, last: bool) -> tuple[np.ndarray, np.ndarray]:
        t_s, values = np.asarray(t_s, dtype=float), np.asarray(values, dtype=float)
        if not self.at_changes or len(values) == 0:
            return t_s, values
        previous = np.concatenate(([np.nan if self.before is None else self.before], values[:-1]))
        keep = values != previous
        if self.before is None:
            keep[0] = True
        if last:
            keep[-1] = True
        self.before = float(values[-1])
        return t_s[keep], values[keep]


class StreamedFrames:
    """`animation_indices` of a run of ``n_samples`` samples, part by part: the frames of each
    part, as indices into the part (every ``stride``-th run sample, and the run's last)."""

    def __init__(self, n_samples: int, dt_s: float, rate_hz: float) -> None:
        self.n = n_samples
        self.stride = animation_stride(dt_s, rate_hz)
        self.start = 0

    def add(self, n_part: int) -> np.ndarray:
        first = -self.start % self.stride
        frames = np.arange(first, n_part, self.stride)
        end = self.start + n_part
        if end == self.n and n_part and (len(frames) == 0 or frames[-1] != n_part - 1):
            frames = np.append(frames, n_part - 1)
        self.start = end
        return frames


class StreamedPath:
    """`path_indices` of one 3-D path whose samples come part by part, in order.

    The regular samples (every ``stride``-th run sample), the ends and both samples of each
    change of ``cutting`` and of each NaN gap are those of `path_indices`, also across parts.
    Douglas–Peucker runs on each stretch between the last such sample of the part before and
    the last of this part (the samples after it wait for the next part), with the stretch's
    share of the budget: after the run's sample ``e`` at most ``floor(max_points e / n)``
    points are kept, while the regular samples and changes allow (as in `path_indices`, they
    come first). A run in one part is `path_indices` exactly.
    """

    def __init__(
        self, n_samples: int, stride: int, max_points: int, tolerance_mm: float = PATH_TOLERANCE_MM
    ) -> None:
        if stride < 1:
            raise MachineSimError(f"stride = {stride}: expected >= 1")
        self.n, self.stride, self.max_points, self.tolerance_mm = (
            n_samples, stride, max_points, tolerance_mm,
        )  # fmt: skip
        self.start = 0  # run index of the first pending sample
        self.pending_p = np.empty((0, 3))
        self.pending_c = np.empty(0, dtype=bool)
        self.anchored = False  # the first pending sample was returned already
        self.kept = 0  # points returned so far

    def add(
        self, points: np.ndarray, cutting: np.ndarray, last: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run indices, points and cutting flags of the samples now known to be kept."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        cutting = np.asarray(cutting, dtype=bool)
        if self.stride == 1 or self.n <= 2:
            index = self.start + np.arange(len(points))
            self.start += len(points)
            self.kept += len(points)
            return index, points, cutting
        p_all = np.concatenate((self.pending_p, points))
        c_all = np.concatenate((self.pending_c, cutting))
        n = len(p_all)
        if n == 0:
            return np.arange(0), p_all, c_all
        changes = np.flatnonzero(np.diff(c_all))
        regular = np.arange(-self.start % self.stride, n, self.stride)
        ends = [n - 1] if last else []
        if self.anchored or self.start == 0:
            ends.append(0)
        base = np.unique(
            np.concatenate([regular, ends, changes, changes + 1, gap_edges(p_all)]).astype(int)
        )
        if len(base) == 0:  # no sample of the part is kept yet: all wait
            self.pending_p, self.pending_c = p_all, c_all
            return np.arange(0), p_all[:0], c_all[:0]
        end = int(base[-1])
        allowed = self.max_points if last else self.max_points * (self.start + end + 1) // self.n
        new = len(base) - (1 if self.anchored else 0)
        room = allowed - self.kept - new
        kept = base
        if room > 0:
            kept = _add_corners(p_all[: end + 1], base, self.tolerance_mm, len(base) + room)
        if self.anchored:
            kept = kept[1:]
        self.kept += len(kept)
        index = self.start + kept
        out = (index, p_all[kept], c_all[kept])
        self.pending_p, self.pending_c = p_all[end:], c_all[end:]
        self.start += end
        self.anchored = True
        return out
