"""The recording written as the run goes (`evaluate.recording_stream`, issue 25): read back
with `rerun.chunk.RrdReader`, a run streamed window by window holds the same entities and, per
entity, the same samples as the whole-run recording of the same result wherever the decimation
is local; the tool paths' Douglas–Peucker corners (each window its share of the budget) keep
every cutting start / stop and stay within the path tolerance; what the recorder holds stays
bounded however long the run.

The runs are short scenarios in small windows (1 237 cycles) under lowered targets, so that
every kind of decimation is at work on them; no viewer is started.
"""

from __future__ import annotations

import itertools
import json
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
from test_cut_run import TINY
from test_recording import Recording, random_walk_result

from machine_sim.cli import main
from machine_sim.evaluate.decimate import (
    PATH_TOLERANCE_MM,
    Decimation,
    DecimationTargets,
    StreamedFrames,
    StreamedPath,
    StreamedSeries,
    StreamedSteps,
    animation_indices,
    change_indices,
    minmax_indices,
    path_indices,
)
from machine_sim.evaluate.recording import SIGNALS
from machine_sim.evaluate.recording_stream import Recorder, RecordingSink, write_recording
from machine_sim.evaluate.results import RunResult
from machine_sim.machine.model import load_machine
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

ROOT = Path(__file__).parents[1]
WINDOW = 1237
# Lowered targets: a run of ~16 000 - 25 000 samples is decimated in every group (min/max
# buckets of ~13-20 samples, a path stride of ~8-13, the animation at its 30 Hz floor).
SMALL = DecimationTargets(series_points=2_500, path_points=4_000, animation_frames=300)
# The cut's run is 4 359 samples: smaller windows and targets.
TINY_WINDOW = 397
TINY_TARGETS = DecimationTargets(series_points=500, path_points=1_000, animation_frames=100)
# The values are the same float64 numbers: equal within 1e-12 (float32 components exactly).
ATOL = 1e-12
# What a path's float32 points are compared to: ~6e-8 relative on coordinates < 1 m.
ATOL_MM = 1e-4


class _Parts(RecordingSink):
    """A `RecordingSink` that notes the run samples each window gave it."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.sizes: list[int] = []
        self.held: list[int] = []

    def window(self, signals: Any) -> None:
        start, stop, _ = signals.owned.indices(len(signals))
        self.sizes.append(stop - start)
        super().window(signals)
        assert self.recorder is not None
        self.held.append(self.recorder.held_bytes())


def _streamed_and_whole(
    scenario: Any, tmp: Path, window: int, targets: DecimationTargets
) -> dict[str, Any]:
    """One run in windows, its recording streamed; the whole-run recording of its result."""
    streamed, whole = tmp / "streamed.rrd", tmp / "whole.rrd"
    sink = _Parts(streamed, targets=targets)
    result = run_scenario(scenario, window_cycles=window, stream_recording=sink)
    sink.finish(result)
    write_recording(result, whole, targets=targets)
    return {
        "result": result,
        "sizes": sink.sizes,
        "held": sink.held,
        "streamed": Recording(streamed),
        "whole": Recording(whole),
        "rates": sink.rates(),
        "targets": targets,
    }


@pytest.fixture(
    scope="module",
    params=["programs/five_axis_demo_tcp.toml", "machine_bicubic_mi.toml", "tiny_cut"],
)
def run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("stream")
    if request.param == "tiny_cut":
        path = tmp / "tiny_cut.toml"
        path.write_text(TINY)
        return _streamed_and_whole(load_scenario(path), tmp, TINY_WINDOW, TINY_TARGETS)
    path = ROOT / "scenarios" / request.param
    return _streamed_and_whole(load_scenario(path), tmp, WINDOW, SMALL)


def _splits(rng: np.random.Generator, n: int) -> list[tuple[int, int]]:
    """Up to 12 random consecutive parts of ``n`` samples, some a single sample."""
    cuts = rng.choice(np.arange(1, n), size=min(n - 1, int(rng.integers(0, 12))), replace=False)
    bounds = [0, *sorted(int(c) for c in cuts), n]
    return list(itertools.pairwise(bounds))


def test_the_streamed_selectors_are_the_whole_run_functions() -> None:
    """Seeded: 60 series of 5 - 3 000 samples (NaN gaps, ties, steps, cutting changes) cut in
    random parts: the min/max, change and frame selections are the whole-run ones sample for
    sample, with no sample twice; a path keeps every regular sample, change and gap edge, in
    order, within its budget; in one part it is `path_indices` itself."""
    rng = np.random.default_rng(20261224)
    for trial in range(60):
        n = int(rng.integers(5, 3000))
        t_s = np.arange(n) * 1e-3
        values = np.cumsum(rng.normal(size=n))
        if trial % 2:  # NaN gaps, some across the parts' edges
            for start in rng.integers(0, n, 5):
                values[start : start + int(rng.integers(1, 50))] = np.nan
        if trial % 3 == 0:
            values = np.round(values)  # ties within buckets
        parts = _splits(rng, n)
        bucket = int(rng.integers(1, 40))
        series, kept = StreamedSeries(bucket), []
        for a, b in parts:
            kept.append(series.add(t_s[a:b], values[a:b], b == n)[0])
        got = np.round(np.concatenate(kept) / 1e-3).astype(int)
        assert len(np.unique(got)) == len(got), trial
        np.testing.assert_array_equal(np.sort(got), minmax_indices(values, bucket), str(trial))

        steps_values = (np.arange(n) // int(rng.integers(1, 300))) % 3
        steps, kept = StreamedSteps(True), []
        for a, b in parts:
            kept.append(steps.add(t_s[a:b], steps_values[a:b], b == n)[0])
        got = np.round(np.concatenate(kept) / 1e-3).astype(int)
        np.testing.assert_array_equal(got, change_indices(steps_values), str(trial))

        frames = StreamedFrames(n, 1e-3, 30.0)
        got = np.concatenate([a + frames.add(b - a) for a, b in parts])
        np.testing.assert_array_equal(got, animation_indices(t_s, 1e-3, 30.0), str(trial))

        points = np.cumsum(rng.normal(size=(n, 3)), axis=0)
        cutting = steps_values > 0
        stride, budget = int(rng.integers(1, 30)), int(rng.integers(4, n + 10))
        whole = path_indices(points, cutting, stride, budget, 0.5)
        one = StreamedPath(n, stride, budget, 0.5).add(points, cutting, True)[0]
        np.testing.assert_array_equal(one, whole, str(trial))
        path = StreamedPath(n, stride, budget, 0.5)
        got = np.concatenate([path.add(points[a:b], cutting[a:b], b == n)[0] for a, b in parts])
        base = path_indices(points, cutting, stride, 0, 0.5)
        assert np.all(np.diff(got) > 0), trial
        assert np.isin(base, got).all(), trial
        assert len(got) <= max(budget, len(base)), trial


def _columns(batches: list[pa.RecordBatch]) -> dict[str, tuple[np.ndarray, list]]:
    """Each component of an entity's temporal chunks: (times in ns, rows), in time order."""
    times: dict[str, list[np.ndarray]] = {}
    rows: dict[str, list] = {}
    for batch in batches:
        t_ns = batch.column("sim_time").cast(pa.int64()).to_numpy()
        for name in batch.schema.names:
            if name == "sim_time" or name.startswith("rerun."):
                continue
            column = batch.column(name)
            present = np.asarray(column.is_valid())
            times.setdefault(name, []).append(t_ns[present])
            values = column.to_pylist()
            rows.setdefault(name, []).extend(values[i] for i in np.flatnonzero(present))
    out = {}
    for name, parts in times.items():
        t_ns = np.concatenate(parts)
        order = np.argsort(t_ns, kind="stable")
        out[name] = (t_ns[order], [rows[name][i] for i in order])
    return out


def _flat(rows: list) -> np.ndarray:
    return np.array([np.asarray(r, dtype=float).ravel() for r in rows], dtype=float)


def test_a_run_in_windows_is_decimated_as_the_whole_run(run: dict) -> None:
    """Every temporal entity: the same components, times and values (axes, errors, drives,
    cutting, pass index, the animation, the cutter's pose)."""
    streamed, whole = run["streamed"], run["whole"]
    assert len(run["sizes"]) >= 5  # the run came in many windows
    assert set(streamed.temporal) == set(whole.temporal)
    assert set(streamed.static) == set(whole.static)
    assert "decimated" in run["rates"]["axes"] and "one sample in" in run["rates"]["paths"]
    _same_temporal(streamed, whole)


def _same_temporal(got: Recording, whole: Recording) -> None:
    """Every temporal entity of ``whole`` in ``got``: the same components, times and values."""
    for entity in whole.temporal:
        mine, want = _columns(got.temporal[entity]), _columns(whole.temporal[entity])
        assert set(mine) == set(want), entity
        for name, (t_ns, rows) in want.items():
            got_t, got_rows = mine[name]
            np.testing.assert_array_equal(got_t, t_ns, err_msg=f"{entity} {name}")
            a, b = _flat(got_rows), _flat(rows)
            assert a.shape == b.shape, (entity, name)
            np.testing.assert_allclose(a, b, rtol=0, atol=ATOL, err_msg=f"{entity} {name}")


def test_the_static_parts_are_the_whole_runs(run: dict) -> None:
    """The machine, surface, poses, report, rates, machined surface (with a cut) and the
    cutter's mesh: logged once, the same as the whole-run recording's."""
    streamed, whole = run["streamed"], run["whole"]
    for entity, batches in whole.static.items():
        if entity.startswith("world/workpiece/path/"):
            continue  # the corners differ: test_the_paths_keep_every_start_stop_and_the_tolerance
        assert len(streamed.static[entity]) == len(batches) == 1, entity
        a, b = streamed.static[entity][0], batches[0]
        names = [n for n in b.schema.names if not n.startswith("rerun.")]
        for name in names:
            assert a.column(name).to_pylist() == b.column(name).to_pylist(), (entity, name)
    if run["result"].cut is not None:
        assert "world/workpiece/machined/sim" in streamed.static
        assert "world/workpiece/tool/sim/cutter" in streamed.temporal


def _unstrip(strips: list) -> np.ndarray:
    arrays = [np.asarray(s, dtype=float) for s in strips]
    return np.concatenate([arrays[0], *(a[1:] for a in arrays[1:])])


def _chord_distance_mm(points: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Each sample's distance from the chord of the kept samples either side of it."""
    segment = np.clip(np.searchsorted(kept, np.arange(len(points)), side="right") - 1, 0, None)
    segment = np.minimum(segment, len(kept) - 2)
    a, b = points[kept[segment]], points[kept[segment + 1]]
    chord = b - a
    length = np.linalg.norm(chord, axis=1)
    offset = points - a
    across = np.linalg.norm(np.cross(offset, chord), axis=1) / np.where(length > 0, length, 1)
    return np.where(length > 1e-9, across, np.linalg.norm(offset, axis=1))


def test_the_paths_keep_every_start_stop_and_the_tolerance(run: dict) -> None:
    """Each recorded path is the streamed selection (the windows the run gave): the regular
    samples, both samples of every cutting start and stop, and corners until every dropped
    sample lies within `PATH_TOLERANCE_MM` of its chord (the budget was not spent)."""
    result: RunResult = run["result"]
    n = len(result.t_s)
    d = Decimation.for_run(n, result.dt_s, targets=run["targets"])
    assert d.path_stride > 1
    bounds = np.concatenate(([0], np.cumsum(run["sizes"])))
    assert bounds[-1] == n
    changes = np.flatnonzero(np.diff(result.cutting))
    for signal in SIGNALS:
        tip = getattr(result, f"tool_{signal}").tip_mm
        selector = StreamedPath(n, d.path_stride, d.path_points)
        kept = np.concatenate(
            [
                selector.add(tip[a:b], result.cutting[a:b], b == n)[0]
                for a, b in itertools.pairwise(bounds)
            ]
        )
        entity = f"world/workpiece/path/{signal}"
        strips = run["streamed"].static_value(entity, "LineStrips3D:strips")
        np.testing.assert_allclose(_unstrip(strips), tip[kept], rtol=0, atol=ATOL_MM)
        assert np.all(np.diff(kept) > 0)
        base = path_indices(tip, result.cutting, d.path_stride, 0)  # no corners: the base
        assert np.isin(base, kept).all()
        assert np.isin(np.concatenate([changes, changes + 1]), kept).all()
        assert len(kept) < d.path_points  # the budget lasted: the tolerance holds everywhere
        assert _chord_distance_mm(tip, kept).max() <= PATH_TOLERANCE_MM
        whole = path_indices(tip, result.cutting, d.path_stride, d.path_points)
        # Douglas-Peucker by window keeps about as many corners as over the whole path.
        assert len(kept) <= 1.5 * len(whole)


def test_a_run_holds_only_what_its_recording_keeps(run: dict) -> None:
    """Between windows the recorder holds the paths' kept points (float32 xyz and a flag, at
    most the budget, whatever the run's length), a bucket of each series and a stride of
    each path: far less than the ~1.8 kB a cycle of keeping every sample."""
    targets, n = run["targets"], len(run["result"].t_s)
    d = Decimation.for_run(n, run["result"].dt_s, targets=targets)
    series = len(run["streamed"].temporal)
    bound = 3 * (targets.path_points + 2 * d.path_stride) * 13 + series * 16 * d.series_bucket
    assert max(run["held"]) <= bound, (max(run["held"]), bound)
    assert bound < n * 1800 / 10


def test_full_rate_streams_every_sample(tmp_path: Path) -> None:
    """``--full-rate`` streamed: every sample of the plots and paths, as the whole run's."""
    scenario = load_scenario(ROOT / "scenarios" / "machine_bicubic_mi.toml")
    path = tmp_path / "full.rrd"
    sink = RecordingSink(path, full_rate=True, targets=SMALL)
    result = run_scenario(scenario, window_cycles=WINDOW, stream_recording=sink)
    sink.finish(result)
    recording = Recording(path)
    t_ns, jerk = recording.series("axes/X/jerk/sim", "Scalars:scalars")
    # sim_time is a duration in integer ns: rerun truncates t_s * 1e9 (1.025 s: 1024999999).
    np.testing.assert_allclose(t_ns, np.round(result.t_s * 1e9), rtol=0, atol=1)
    np.testing.assert_allclose(jerk[:, 0], result.axes_sim.jerk[:, 0], rtol=0, atol=ATOL)
    strips = recording.static_value("world/workpiece/path/sim", "LineStrips3D:strips")
    np.testing.assert_allclose(_unstrip(strips), result.tool_sim.tip_mm, rtol=0, atol=ATOL_MM)


def test_the_command_line_streams_the_recording(tmp_path: Path) -> None:
    """``--rrd`` (and the report beside it) of a run in windows: the file written whole, the
    report's recording rates those of the file (25 308 samples: min/max in buckets of 3)."""
    scenario = ROOT / "scenarios" / "programs" / "five_axis_demo_tcp.toml"
    rrd = tmp_path / "run.rrd"
    args = ["run", str(scenario), "--quiet", "--window-cycles", str(WINDOW), "--rrd", str(rrd)]
    assert main(args) in (0, 1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json", "run.rrd"]
    recording = Recording(rrd)
    report = json.loads((tmp_path / "run.json").read_text())
    rates = report["recording_rates"]
    assert rates["axes"] == "1000 Hz; recorded decimated min/max in buckets of 3 samples"
    (document,) = recording.static_value("run/rates", "TextDocument:text")
    assert all(rate in document for rate in rates.values())
    t_ns, _ = recording.series("errors/e_total_mm", "Scalars:scalars")
    # Two samples a bucket of 3, none in the link moves' NaN buckets but their gap edges.
    assert report["samples"] // 3 < len(t_ns) <= DecimationTargets().series_points


def test_the_memory_check_counts_no_sample_for_a_recording(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Under a budget of 5 MB the run (22 s programmed, 21 834 cycles at least: its plan
    ~1.4 MB, every sample ~39 MB) is refused with --arrays FILE.npz, naming it and the
    streamed outputs, and runs with --rrd, which keeps no sample."""
    from machine_sim import run_size

    monkeypatch.setattr(run_size, "memory_budget_bytes", lambda: 5e6)
    scenario = str(ROOT / "scenarios" / "programs" / "five_axis_demo_tcp.toml")
    args = ["run", scenario, "--quiet"]
    assert main([*args, "--arrays", str(tmp_path / "a.npz")]) == 2
    err = capsys.readouterr().err
    assert "keeping every sample for --arrays" in err and "--rrd" in err, err
    assert main([*args, "--rrd", str(tmp_path / "r.rrd")]) in (0, 1)
    assert (tmp_path / "r.rrd").stat().st_size > 0


def test_a_run_failing_in_a_later_window_keeps_its_partial_recording(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The servo simulation fails in its fourth window: the run exits 2, no recording is at
    ``--rrd`` (an old one stays as it was), and the windows recorded before the failure are
    kept as ``run.partial.rrd``, its report naming the error; the message names the file."""
    from machine_sim import window
    from machine_sim.errors import SimulationError

    real, calls = window.simulate, []

    def failing(*args: Any, **kwargs: Any) -> Any:
        sim = real(*args, **kwargs)
        calls.append(len(sim))
        if len(calls) == 4:
            raise SimulationError("servo simulation: cycle 3500, axis X diverged", sim)
        return sim

    monkeypatch.setattr(window, "simulate", failing)
    rrd = tmp_path / "run.rrd"
    rrd.write_bytes(b"an old recording")
    scenario = str(ROOT / "scenarios" / "machine_bicubic_mi.toml")
    args = ["run", scenario, "--quiet", "--window-cycles", "1000", "--rrd", str(rrd)]
    assert main(args) == 2
    err = capsys.readouterr().err
    partial = tmp_path / "run.partial.rrd"
    assert f"partial recording: {partial}" in err
    assert rrd.read_bytes() == b"an old recording"
    recording = Recording(partial)
    (text,) = recording.static_value("run/report", "TextDocument:text")
    assert "cycle 3500" in text
    t_ns, _ = recording.series("axes/X/position/sim", "Scalars:scalars")
    # Every sample (the run is within the targets) of the windows before the failing one,
    # less the samples still waiting for their errors' context.
    assert 1000 <= len(t_ns) <= sum(calls[:-1])
    assert np.all(np.diff(t_ns) > 0)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "run.json", "run.partial.npz", "run.partial.rrd", "run.rrd",
    ]  # fmt: skip


# --- memory: bounded by the decimation, not by the run ---------------------------------------


def _walk_parts(n_samples: int, part: int, seed: int) -> Any:
    """A long random-walk run given part by part (`random_walk_result` of each part, its
    times the run's): the whole run is never in memory."""
    for start in range(0, n_samples, part):
        stop = min(n_samples, start + part)
        piece = random_walk_result(stop - start, seed + start)
        t_s = (start + np.arange(stop - start)) * piece.dt_s
        yield RunResult(**{**vars(piece), "t_s": t_s}), stop == n_samples


def _feed(n_samples: int, tmp: Path) -> tuple[int, int]:
    """Peak traced memory while a run of ``n_samples`` is recorded in parts of 10 000 under
    the `SMALL` targets, and the most the recorder held between parts."""
    machine = load_machine()
    decimation = Decimation.for_run(n_samples, 1e-3, targets=SMALL)
    recorder = Recorder(tmp / f"{n_samples}.rrd", machine, decimation, n_samples)
    held = 0
    tracemalloc.start()
    try:
        for part, last in _walk_parts(n_samples, 10_000, seed=3):
            recorder.add(part, last)
            held = max(held, recorder.held_bytes())
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
        recorder.disconnect()
    return peak, held


def test_a_long_recording_holds_what_its_decimation_keeps(tmp_path: Path) -> None:
    """Recording 120 000 samples holds no more than 40 000 do (the peak: a part's arrays and
    their selections; measured 16.9 MB and 16.8 MB traced), and what the recorder keeps
    between parts is the paths' kept points and a bucket per series, bounded by the targets
    (~0.2 MB here)."""
    _feed(10_000, tmp_path)  # the imports and caches of a first recording, not measured
    short_peak, short_held = _feed(40_000, tmp_path)
    long_peak, long_held = _feed(120_000, tmp_path)
    d = Decimation.for_run(120_000, 1e-3, targets=SMALL)
    # 3 paths x (path_points + a stride pending) x (12 B float32 xyz + 1 B flag), and ~100
    # series' pending buckets (time and value).
    bound = 3 * (SMALL.path_points + d.path_stride) * 13 + 100 * 16 * d.series_bucket
    assert short_held > 0
    assert long_held <= bound, (long_held, bound)
    # Three times the samples, not three times the memory.
    assert long_peak <= 1.1 * short_peak + bound, (long_peak, short_peak)


def test_a_finished_run_is_recorded_in_parts_as_in_one(
    run: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`write_recording` hands a finished run to the recorder a part at a time (its memory a
    part's): in parts of 397 samples, the same entities, times and values as in one part."""
    from machine_sim.evaluate import recording_stream as stream

    monkeypatch.setattr(stream, "_PART_SAMPLES", 397)
    assert len(stream._parts(len(run["result"].t_s))) >= 10
    written = write_recording(run["result"], tmp_path / "parts.rrd", targets=run["targets"])
    parts = Recording(written)
    whole = run["whole"]
    assert set(parts.temporal) == set(whole.temporal)
    assert set(parts.static) == set(whole.static)
    _same_temporal(parts, whole)
