"""Decimation for the recording: extremes, changes, corners and NaN gaps kept, in time order."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.errors import MachineSimError
from machine_sim.evaluate.decimate import (
    PATH_TOLERANCE_MM,
    Decimation,
    DecimationTargets,
    animation_indices,
    bucket_size,
    change_indices,
    minmax_indices,
    path_indices,
)


def _random_walk(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    return np.cumsum(rng.normal(scale=scale, size=n))


def _assert_time_order(indices: np.ndarray, n: int) -> None:
    assert indices.dtype.kind == "i"
    assert np.all(np.diff(indices) > 0), "not strictly increasing"
    assert indices[0] >= 0
    assert indices[-1] < n


def _nan_runs(values: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) sample of every run of NaN."""
    nan = np.concatenate([[False], np.isnan(values), [False]])
    edges = np.flatnonzero(np.diff(nan.astype(int)))
    return [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2], strict=True)]


def _deviation_from_polyline(points: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Distance of every sample from the chord of the kept samples either side of it."""
    segment = np.searchsorted(kept, np.arange(len(points)), side="right") - 1
    segment = np.minimum(segment, len(kept) - 2)
    start = points[kept[segment]]
    chord = points[kept[segment + 1]] - start
    offset = points - start
    length = np.linalg.norm(chord, axis=1)
    return np.linalg.norm(np.cross(offset, chord), axis=1) / length


class TestMinMax:
    @pytest.mark.parametrize("seed", [0, 1, 2])
    def test_keeps_every_bucket_extreme_and_the_global_ones(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(50_000, 100_000))
        values = _random_walk(rng, n)
        bucket = bucket_size(n, 2_000)
        kept = minmax_indices(values, bucket)
        _assert_time_order(kept, n)
        assert len(kept) <= 2_000
        assert kept[0] == 0
        assert kept[-1] == n - 1
        assert values[kept].min() == values.min()
        assert values[kept].max() == values.max()
        # Each bucket's min and max, exactly (the recorded values are samples, not averages).
        for first in range(0, n, bucket):
            inside = kept[(kept >= first) & (kept < first + bucket)]
            assert values[inside].min() == values[first : first + bucket].min()
            assert values[inside].max() == values[first : first + bucket].max()

    def test_a_one_micron_spike_keeps_its_value_and_time(self) -> None:
        rng = np.random.default_rng(3)
        n = 900_000
        error_mm = np.abs(rng.normal(scale=1e-4, size=n))  # 0.1 µm noise
        spike = int(rng.integers(0, n))
        error_mm[spike] = 1e-3
        kept = minmax_indices(error_mm, bucket_size(n, 20_000))
        assert spike in kept
        assert error_mm[kept].max() == 1e-3

    def test_nan_gaps_stay_gaps_at_their_place(self) -> None:
        rng = np.random.default_rng(4)
        n = 50_000
        values = _random_walk(rng, n)
        for first, length in ((0, 300), (1_000, 5), (20_003, 4_000), (49_990, 10)):
            values[first : first + length] = np.nan  # starts, ends, inside and across buckets
        kept = minmax_indices(values, 97)
        _assert_time_order(kept, n)
        for first, last in _nan_runs(values):
            for edge in (first - 1, first, last, last + 1):
                if 0 <= edge < n:
                    assert edge in kept, (first, last, edge)
        # No finite sample is made up inside a gap, and no gap is invented.
        assert _nan_runs(values[kept]) == [
            (int(np.searchsorted(kept, a)), int(np.searchsorted(kept, b)))
            for a, b in _nan_runs(values)
        ]

    def test_a_short_or_undecimated_series_is_kept_whole(self) -> None:
        values = np.random.default_rng(5).normal(size=1_000)
        np.testing.assert_array_equal(minmax_indices(values, 1), np.arange(1_000))
        assert bucket_size(20_000, 20_000) == 1
        assert bucket_size(20_001, 20_000) == 3
        np.testing.assert_array_equal(minmax_indices(values[:2], 50), [0, 1])
        assert len(minmax_indices(values[:0], 50)) == 0

    def test_bad_input_is_named(self) -> None:
        with pytest.raises(MachineSimError, match=r"values has shape \(3, 2\): expected \(N,\)"):
            minmax_indices(np.zeros((3, 2)), 2)
        with pytest.raises(MachineSimError, match="bucket = 0: expected >= 1"):
            minmax_indices(np.zeros(3), 0)
        with pytest.raises(MachineSimError, match="max_points = 3: expected >= 4"):
            bucket_size(10, 3)


def test_change_indices_are_exact_for_a_step_plot() -> None:
    rng = np.random.default_rng(6)
    values = np.repeat(rng.integers(-1, 5, size=40), rng.integers(1, 3_000, size=40))
    kept = change_indices(values)
    _assert_time_order(kept, len(values))
    assert kept[-1] == len(values) - 1
    # Hold each kept value until the next kept sample: the series comes back exactly.
    held = np.repeat(values[kept], np.diff(np.append(kept, len(values))))
    np.testing.assert_array_equal(held, values)
    np.testing.assert_array_equal(change_indices(np.ones(5)), [0, 4])


class TestPath:
    def test_keeps_the_stride_the_cutting_changes_and_the_corners(self) -> None:
        rng = np.random.default_rng(7)
        n, stride = 60_000, 25
        # A smooth random path (integrated random velocity) with sharp kinks.
        velocity = np.cumsum(rng.normal(scale=1e-4, size=(n, 3)), axis=0)
        velocity[rng.integers(0, n, size=20)] += rng.normal(scale=2.0, size=(20, 3))
        points = np.cumsum(velocity, axis=0) * 1e-3
        cutting = (np.arange(n) // 7_001) % 2 == 0
        kept = path_indices(points, cutting, stride, max_points=n)
        _assert_time_order(kept, n)
        assert set(range(0, n, stride)) <= set(kept.tolist())
        changes = np.flatnonzero(np.diff(cutting))
        assert set(changes) | set(changes + 1) <= set(kept.tolist())
        assert kept[-1] == n - 1
        # With budget to spare every dropped sample lies within the tolerance of its chord.
        assert _deviation_from_polyline(points, kept).max() <= PATH_TOLERANCE_MM
        assert len(kept) < n // 2

    def test_a_sharp_corner_keeps_its_apex(self) -> None:
        t = np.linspace(0.0, 1.0, 1_001)
        apex = 487  # off the stride of 50
        x = np.where(np.arange(len(t)) <= apex, t, t[apex])
        y = np.where(np.arange(len(t)) <= apex, 0.0, t - t[apex])
        points = np.stack([x, y, np.zeros_like(t)], axis=-1) * 100.0  # an L, mm
        kept = path_indices(points, np.ones(len(t), dtype=bool), 50, max_points=1_000)
        assert apex in kept
        assert len(kept) == len(range(0, len(t), 50)) + 1  # the regular samples and the apex

    def test_the_budget_takes_the_farthest_first(self) -> None:
        rng = np.random.default_rng(8)
        n = 20_000
        points = np.cumsum(rng.normal(scale=1e-2, size=(n, 3)), axis=0)
        cutting = np.ones(n, dtype=bool)
        regular = path_indices(points, cutting, 10, max_points=0)
        assert len(regular) == len(range(0, n, 10)) + 1
        kept = path_indices(points, cutting, 10, max_points=3_000)
        _assert_time_order(kept, n)
        assert len(kept) == 3_000
        assert set(regular.tolist()) <= set(kept.tolist())

    def test_nan_points_are_kept_with_their_neighbours(self) -> None:
        n = 5_000
        points = np.stack([np.linspace(0, 50, n), np.zeros(n), np.zeros(n)], axis=-1)
        points[1_234:1_300] = np.nan
        kept = path_indices(points, np.ones(n, dtype=bool), 100, max_points=n)
        assert {1_233, 1_234, 1_299, 1_300} <= set(kept.tolist())
        assert np.isnan(points[kept]).any()

    def test_stride_one_keeps_every_sample(self) -> None:
        points = np.random.default_rng(9).normal(size=(300, 3))
        kept = path_indices(points, np.ones(300, dtype=bool), 1, max_points=10)
        np.testing.assert_array_equal(kept, np.arange(300))
        with pytest.raises(MachineSimError, match="stride = 0: expected >= 1"):
            path_indices(points, np.ones(300, dtype=bool), 0, max_points=10)


class TestDecimationForRun:
    def test_a_short_run_is_kept_whole(self) -> None:
        plan = Decimation.for_run(20_000, 1e-3)
        assert (plan.series_bucket, plan.path_stride, plan.steps_at_changes) == (1, 1, False)
        assert plan.animation_rate_hz == 100.0
        assert all(
            "every sample" in text for kind, text in plan.describe().items() if kind != "animation"
        )
        assert plan.describe()["animation"] == "1000 Hz; recorded 100 Hz (one sample in 10)"

    def test_a_fifteen_minute_run_is_cut_to_the_targets(self) -> None:
        n = 900_000
        plan = Decimation.for_run(n, 1e-3)
        assert plan.series_bucket == 91  # 2 ceil(n / 91) + 2 <= 20 000 points
        assert 2 * -(-n // plan.series_bucket) + 2 <= 20_000
        assert plan.path_stride == 18  # 50 000 regular samples, room for 50 000 corners
        assert plan.steps_at_changes
        frames = plan.frames(np.arange(n) * 1e-3)
        assert len(frames) <= 30_001  # 30 000 frames at 33 Hz
        rates = plan.describe()
        assert rates["series"] == "1000 Hz; recorded decimated min/max in buckets of 91 samples"
        assert rates["animation"] == "1000 Hz; recorded 33.3 Hz (one sample in 30)"
        assert rates["paths"].startswith("1000 Hz; recorded one sample in 18, each cutting")

    def test_long_runs_animate_at_least_at_the_floor(self) -> None:
        hour = Decimation.for_run(3_600_000, 1e-3)
        assert hour.animation_rate_hz == 30.0
        slow = Decimation.for_run(3_600_000, 1e-3, animation_rate_hz=10.0)
        assert slow.animation_rate_hz == 10.0  # never above the rate asked for

    def test_full_rate_keeps_everything(self) -> None:
        plan = Decimation.for_run(900_000, 1e-3, full_rate=True)
        assert (plan.series_bucket, plan.path_stride, plan.steps_at_changes) == (1, 1, False)
        assert plan.animation_rate_hz == 100.0
        values = np.random.default_rng(10).normal(size=1_000)
        np.testing.assert_array_equal(plan.series(values), np.arange(1_000))
        np.testing.assert_array_equal(plan.steps(values), np.arange(1_000))

    def test_targets_are_checked(self) -> None:
        with pytest.raises(MachineSimError, match="series_points = 3: expected an integer >= 4"):
            DecimationTargets(series_points=3)
        with pytest.raises(MachineSimError, match=r"path_points = 1\.5: expected an integer"):
            DecimationTargets(path_points=1.5)  # type: ignore[arg-type]
        with pytest.raises(MachineSimError, match=r"min_animation_rate_hz = 0\.0: expected a rate"):
            DecimationTargets(min_animation_rate_hz=0.0)
        with pytest.raises(MachineSimError, match=r"dt_s = 0\.0, rate_hz = 100\.0"):
            Decimation.for_run(10, 0.0)


def test_animation_indices_end_on_the_last_sample() -> None:
    t_s = np.arange(1_001) * 1e-3
    np.testing.assert_array_equal(animation_indices(t_s, 1e-3, 100.0), np.arange(0, 1_001, 10))
    with pytest.raises(MachineSimError, match=r"dt_s = 0\.001, rate_hz = -1"):
        animation_indices(t_s, 1e-3, -1.0)
