"""The rerun recording: written from a synthetic run, read back with `rerun.chunk.RrdReader`.

No viewer is started. The synthetic run is a short smooth axis path through the real machine
model; the tool signals are its forward kinematics, so the recorded workpiece frame can be
checked against MuJoCo's tool tip.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections import defaultdict
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader
from scipy.spatial.transform import Rotation

from machine_sim.errors import MachineSimError, OutputPathError
from machine_sim.evaluate import recording as recording_module
from machine_sim.evaluate.recording import (
    AXIS_QUANTITIES,
    RATE_GROUPS,
    SIGNALS,
    TIMELINE,
    DecimationTargets,
    animation_indices,
    recording_rates,
)
from machine_sim.evaluate.recording_stream import write_recording
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.geometry.surfaces import paper_surface
from machine_sim.machine.kinematics import forward_kinematics, forward_kinematics_matrix
from machine_sim.machine.model import MACHINE_AXES, Machine, load_machine

N_SAMPLES = 400
DT_S = 1e-3
MAX_POINTS = 64
# Positions are stored as float32: ~6e-8 relative, i.e. < 1e-4 mm for coordinates < 1 m.
ATOL_MM = 1e-4
ATOL_NS = 1  # sim_time is a duration in integer nanoseconds


def _axis_signal(t_s: np.ndarray, q0: np.ndarray, amp: np.ndarray, omega: np.ndarray) -> AxisSignal:
    """q = q0 + amp sin(omega t) and its exact derivatives, each (N, 5)."""
    phase = omega * t_s[:, None]
    return AxisSignal(
        q=q0 + amp * np.sin(phase),
        qd=amp * omega * np.cos(phase),
        qdd=-amp * omega**2 * np.sin(phase),
        jerk=-amp * omega**3 * np.cos(phase),
    )


def _tool_signal(machine: Machine, q: np.ndarray) -> ToolSignal:
    tip_mm, axis = forward_kinematics(machine, q)
    return ToolSignal(tip_mm=tip_mm, tool_axis=axis)


def synthetic_result(machine: Machine, n_samples: int, seed: int) -> RunResult:
    """A smooth run: cmd a sine per axis, ref lagging 2 ms, sim = ref plus seeded noise."""
    rng = np.random.default_rng(seed)
    t_s = np.arange(n_samples) * DT_S
    q0 = np.array([10.0, -20.0, -300.0, 0.3, 0.5])  # mm, mm, mm, rad, rad: inside travel
    amp = np.array([20.0, 15.0, 10.0, 0.2, 0.8]) * rng.uniform(0.8, 1.2, 5)
    omega = 2 * np.pi * rng.uniform(0.5, 2.0, 5)  # rad/s
    axes_cmd = _axis_signal(t_s, q0, amp, omega)
    axes_ref = _axis_signal(t_s - 2e-3, q0, amp, omega)
    noise = rng.normal(scale=[1e-3, 1e-3, 1e-3, 1e-5, 1e-5], size=(n_samples, 5))
    axes_sim = AxisSignal(
        q=axes_ref.q + noise, qd=axes_ref.qd, qdd=axes_ref.qdd, jerk=axes_ref.jerk
    )
    cutting = np.ones(n_samples, dtype=bool)
    cutting[: n_samples // 5] = False  # a link move, then one pass
    tool_cmd = _tool_signal(machine, axes_cmd.q)
    tool_sim = _tool_signal(machine, axes_sim.q)
    e_total_mm = np.linalg.norm(tool_sim.tip_mm - tool_cmd.tip_mm, axis=1)
    return RunResult(
        scenario="synthetic",
        method="linear MI",
        dt_s=DT_S,
        t_s=t_s,
        cutting=cutting,
        pass_index=np.where(cutting, 0, -1),
        surface=paper_surface("biquadratic"),
        precision_poses=forward_kinematics_matrix(machine, axes_cmd.q[:: n_samples // 8]),
        tool_cmd=tool_cmd,
        tool_ref=_tool_signal(machine, axes_ref.q),
        tool_sim=tool_sim,
        axes_cmd=axes_cmd,
        axes_ref=axes_ref,
        axes_sim=axes_sim,
        errors={
            "e_interp_mm": rng.normal(scale=1e-3, size=n_samples),
            "e_total_mm": e_total_mm,
            "e_orient_deg": rng.uniform(0.0, 0.01, n_samples),
        },
        report={"cycle_time_s": float(t_s[-1])},
    )


class Recording:
    """The chunks of a ``.rrd`` file by entity path, with column read-outs."""

    def __init__(self, path: Path) -> None:
        reader = RrdReader(path)
        self.blueprints = reader.blueprints()
        self.static: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.temporal: dict[str, list[pa.RecordBatch]] = defaultdict(list)
        self.timelines: set[str] = set()
        for chunk in reader.store().stream():
            entity = chunk.entity_path.lstrip("/")
            if chunk.is_static:
                self.static[entity].append(chunk.to_record_batch())
            else:
                self.timelines.update(chunk.timeline_names)
                self.temporal[entity].append(chunk.to_record_batch())

    def static_value(self, entity: str, component: str) -> list:
        """The (last) static value of one component, as Python lists."""
        for batch in reversed(self.static[entity]):
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[-1]
        raise KeyError(f"{entity}: no static {component}")

    def series(self, entity: str, component: str) -> tuple[np.ndarray, np.ndarray]:
        """Times (ns) and values (rows, ...) of one temporal component, in time order."""
        times, values = [], []
        for batch in self.temporal[entity]:
            if component in batch.schema.names:
                times.append(batch.column(TIMELINE).cast(pa.int64()).to_numpy())
                values += [np.asarray(row, dtype=float) for row in batch.column(component)]
        if not times:
            raise KeyError(f"{entity}: no temporal {component}")
        t_ns = np.concatenate(times)
        order = np.argsort(t_ns, kind="stable")
        return t_ns[order], np.stack(values)[order]


@pytest.fixture(scope="module")
def machine() -> Machine:
    return load_machine()


@pytest.fixture(scope="module")
def result(machine: Machine) -> RunResult:
    return synthetic_result(machine, N_SAMPLES, seed=5)


@pytest.fixture(scope="module")
def recording(
    machine: Machine, result: RunResult, tmp_path_factory: pytest.TempPathFactory
) -> Recording:
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    written = write_recording(result, path, machine=machine, max_points_per_strip=MAX_POINTS)
    assert written == path
    return Recording(path)


def _t_ns(t_s: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t_s) * 1e9)


def _unstrip(strips: list) -> np.ndarray:
    """Rejoin strips that share their joining sample: strip_0 + strip_1[1:] + ..."""
    arrays = [np.asarray(s, dtype=float) for s in strips]
    return np.concatenate([arrays[0], *(a[1:] for a in arrays[1:])])


def test_entities_timeline_and_blueprint(recording: Recording, machine: Machine) -> None:
    static = {
        "world",
        "world/workpiece/surface",
        "world/workpiece/poses",
        "run/report",
        *(f"world/workpiece/path/{s}" for s in SIGNALS),
    }
    temporal = {
        "world/workpiece",
        "world/machine/x_saddle",
        "world/machine/y_ram",
        "world/machine/z_head",
        "world/machine/a_cradle",
        "world/machine/c_table",
        "errors/e_interp_mm",
        "errors/e_total_mm",
        "errors/e_orient_deg",
        "run/cutting",
        "run/pass_index",
        *(f"world/workpiece/tool/{s}/{part}" for s in SIGNALS for part in ("tip", "axis")),
        *(
            f"axes/{a}/{quantity}/{s}"
            for a in MACHINE_AXES
            for quantity in AXIS_QUANTITIES
            for s in SIGNALS
        ),
    }
    assert static <= set(recording.static), static - set(recording.static)
    assert temporal <= set(recording.temporal), temporal - set(recording.temporal)
    assert recording.timelines == {TIMELINE}
    # Static machine geometry: every geom but the floor plane, under its body.
    assert "world/machine/world/bed" in recording.static
    assert "world/machine/c_table/blank" in recording.static
    assert "world/machine/world/floor" not in recording.static
    assert len(recording.blueprints) == 1


def test_report_is_the_results_report(recording: Recording, result: RunResult) -> None:
    (text,) = recording.static_value("run/report", "TextDocument:text")
    body = text.removeprefix("```json\n").removesuffix("\n```")
    assert json.loads(body) == dict(result.report)


def test_paths_equal_the_result(recording: Recording, result: RunResult) -> None:
    for signal in SIGNALS:
        entity = f"world/workpiece/path/{signal}"
        strips = recording.static_value(entity, "LineStrips3D:strips")
        assert max(len(s) for s in strips) <= MAX_POINTS
        tip_mm = getattr(result, f"tool_{signal}").tip_mm
        np.testing.assert_allclose(_unstrip(strips), tip_mm, rtol=0, atol=ATOL_MM)
        # The link move ends in its own strip: one strip boundary at the change of cutting.
        change = int(np.flatnonzero(np.diff(result.cutting))[0])
        ends = np.cumsum([len(s) - 1 for s in strips])
        assert change in ends


def test_current_tool_point_follows_the_path(recording: Recording, result: RunResult) -> None:
    frames = animation_indices(result.t_s, result.dt_s, 100.0)
    assert np.all(np.diff(result.t_s[frames])[:-1] >= 0.01 - 1e-12)  # <= 100 Hz
    assert frames[0] == 0
    assert frames[-1] == N_SAMPLES - 1
    for signal in ("cmd", "sim"):
        tool = getattr(result, f"tool_{signal}")
        t_ns, tip = recording.series(f"world/workpiece/tool/{signal}/tip", "Points3D:positions")
        np.testing.assert_allclose(t_ns, _t_ns(result.t_s[frames]), rtol=0, atol=ATOL_NS)
        np.testing.assert_allclose(tip[:, 0], tool.tip_mm[frames], rtol=0, atol=ATOL_MM)
        _, axis_origin = recording.series(f"world/workpiece/tool/{signal}/axis", "Arrows3D:origins")
        np.testing.assert_allclose(axis_origin[:, 0], tool.tip_mm[frames], rtol=0, atol=ATOL_MM)


def test_axis_and_error_series_equal_the_result(
    recording: Recording, result: RunResult, machine: Machine
) -> None:
    t_expected = _t_ns(result.t_s)
    for signal in SIGNALS:
        axes = getattr(result, f"axes_{signal}")
        for quantity, values in zip(
            AXIS_QUANTITIES, (axes.q, axes.qd, axes.qdd, axes.jerk), strict=True
        ):
            for i, name in enumerate(MACHINE_AXES):
                t_ns, recorded = recording.series(
                    f"axes/{name}/{quantity}/{signal}", "Scalars:scalars"
                )
                expected = values[:, i] if machine.is_linear[i] else np.degrees(values[:, i])
                np.testing.assert_allclose(t_ns, t_expected, rtol=0, atol=ATOL_NS)
                np.testing.assert_allclose(recorded[:, 0], expected, rtol=1e-12, atol=1e-12)
    for key, values in result.errors.items():
        _, recorded = recording.series(f"errors/{key}", "Scalars:scalars")
        np.testing.assert_allclose(recorded[:, 0], values, rtol=0, atol=1e-12)
    _, cutting = recording.series("run/cutting", "Scalars:scalars")
    np.testing.assert_array_equal(cutting[:, 0], result.cutting.astype(float))


def test_workpiece_frame_carries_the_sim_tip_to_the_machine_tool(
    recording: Recording, result: RunResult, machine: Machine
) -> None:
    """world/workpiece ∘ tool_sim.tip == MuJoCo's tool_tip site in world, at each frame."""
    frames = animation_indices(result.t_s, result.dt_s, 100.0)
    t_ns, translation_mm = recording.series("world/workpiece", "Transform3D:translation")
    _, quaternion_xyzw = recording.series("world/workpiece", "Transform3D:quaternion")
    np.testing.assert_allclose(t_ns, _t_ns(result.t_s[frames]), rtol=0, atol=ATOL_NS)
    rotation = Rotation.from_quat(quaternion_xyzw[:, 0])
    tip_in_world_mm = rotation.apply(result.tool_sim.tip_mm[frames]) + translation_mm[:, 0]

    data = mujoco.MjData(machine.model)
    expected_mm = np.empty_like(tip_in_world_mm)
    for k, q in enumerate(machine.q_to_si(result.axes_sim.q[frames])):
        data.qpos[list(machine.qpos_adr)] = q
        mujoco.mj_kinematics(machine.model, data)
        expected_mm[k] = data.site_xpos[machine.tool_site_id] * 1e3
    # float32 quaternions: ~1e-7 rad on lever arms < 1 m, so well under 1e-3 mm.
    np.testing.assert_allclose(tip_in_world_mm, expected_mm, rtol=0, atol=1e-3)


def test_machine_geometry_in_mm(recording: Recording, machine: Machine) -> None:
    model = machine.model
    geom = model.geom("blank")
    translation = recording.static_value("world/machine/c_table/blank", "Transform3D:translation")
    half_sizes = recording.static_value("world/machine/c_table/blank", "Boxes3D:half_sizes")
    np.testing.assert_allclose(translation, [geom.pos * 1e3], rtol=0, atol=ATOL_MM)
    np.testing.assert_allclose(half_sizes, [geom.size * 1e3], rtol=0, atol=ATOL_MM)
    tool = model.geom("tool")
    lengths = recording.static_value("world/machine/z_head/tool", "Cylinders3D:lengths")
    np.testing.assert_allclose(lengths, [2e3 * tool.size[1]], rtol=0, atol=ATOL_MM)


def test_bad_input_is_named(machine: Machine, result: RunResult, tmp_path: Path) -> None:
    short = dataclasses.replace(result, cutting=result.cutting[:-1])
    with pytest.raises(MachineSimError, match=r"result\.cutting has shape \(399,\)"):
        write_recording(short, tmp_path / "bad.rrd", machine=machine)
    bad_errors = dataclasses.replace(result, errors={"e_total_mm": np.zeros(3)})
    with pytest.raises(MachineSimError, match=r"errors\['e_total_mm'\]"):
        write_recording(bad_errors, tmp_path / "bad.rrd", machine=machine)
    with pytest.raises(MachineSimError, match="max_points_per_strip = 1"):
        write_recording(result, tmp_path / "bad.rrd", machine=machine, max_points_per_strip=1)
    assert not (tmp_path / "bad.rrd").exists()


def test_animation_indices_decimate_to_the_rate() -> None:
    t_s = np.arange(1001) * 1e-3
    frames = animation_indices(t_s, 1e-3, 100.0)
    np.testing.assert_array_equal(frames, np.arange(0, 1001, 10))
    frames = animation_indices(t_s[:1000], 1e-3, 30.0)  # stride 34, last sample appended
    assert frames[1] == 34
    assert frames[-1] == 999
    assert len(animation_indices(t_s[:0], 1e-3, 100.0)) == 0


def test_a_failed_recording_leaves_no_file(
    machine: Machine, result: RunResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A failure halfway (here in the axis plots) deletes the temporary; an old file stays."""

    def broken(*args: object) -> None:
        raise RuntimeError("failed halfway")

    monkeypatch.setattr(recording_module, "_send_axes", broken)
    with pytest.raises(RuntimeError, match="failed halfway"):
        write_recording(result, tmp_path / "new" / "run.rrd", machine=machine)
    assert os.listdir(tmp_path / "new") == []
    old = tmp_path / "old.rrd"
    old.write_bytes(b"the previous recording")
    with pytest.raises(RuntimeError, match="failed halfway"):
        write_recording(result, old, machine=machine)
    assert old.read_bytes() == b"the previous recording"
    assert sorted(os.listdir(tmp_path)) == ["new", "old.rrd"]


def test_a_path_that_cannot_be_written_is_named(
    machine: Machine, result: RunResult, tmp_path: Path
) -> None:
    with pytest.raises(OutputPathError, match=r"^--rrd .*: is a directory") as info:
        write_recording(result, tmp_path, machine=machine)
    assert info.value.option == "--rrd"
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(OutputPathError, match=r"^--rrd .*notes\.txt is a file, not a directory"):
        write_recording(result, tmp_path / "notes.txt" / "run.rrd", machine=machine)
    assert sorted(os.listdir(tmp_path)) == ["notes.txt"]


def test_a_recording_replaces_an_old_file_whole(
    machine: Machine, result: RunResult, tmp_path: Path
) -> None:
    path = tmp_path / "run.rrd"
    path.write_bytes(b"an old recording")
    short = synthetic_result(machine, 50, seed=2)
    write_recording(short, path, machine=machine, option="--out")
    assert os.listdir(tmp_path) == ["run.rrd"]
    t_ns, _ = Recording(path).series("errors/e_total_mm", "Scalars:scalars")
    assert len(t_ns) == 50


# --- long runs: decimated by default, every sample on request ---------------------------------

FIFTEEN_MINUTES = 900_000  # samples at 1 kHz


def random_walk_result(n_samples: int, seed: int) -> RunResult:
    """A long run of seeded random walks: axes, tool tips and errors (NaN on link moves).

    Each field is its own walk, shared by cmd, ref and sim to keep the memory of a 15-minute
    run low (~250 MB); the recorder decimates each series on its own either way. One 1 µm spike
    (above the walk's maximum) is planted in ``e_total_mm``.
    """
    rng = np.random.default_rng(seed)
    t_s = np.arange(n_samples) * DT_S

    def walk(scale: float, *shape: int) -> np.ndarray:
        return np.cumsum(rng.normal(scale=scale, size=(n_samples, *shape)), axis=0)

    q0 = np.array([10.0, -20.0, -300.0, 0.3, 0.5])  # mm, mm, mm, rad, rad: inside travel
    axes = AxisSignal(q=q0 + walk(1e-3, 5), qd=walk(1e-2, 5), qdd=walk(0.1, 5), jerk=walk(1.0, 5))
    tool_axis = np.zeros((n_samples, 3))
    tool_axis[:, 2] = 1.0
    tool = ToolSignal(tip_mm=walk(5e-3, 3), tool_axis=tool_axis)
    cutting = (np.arange(n_samples) // (n_samples // 15 + 1)) % 3 != 1  # 5 link moves
    e_total_mm = np.abs(walk(1e-5))
    e_total_mm[int(n_samples * 0.4) + 17] = 1e-3 + float(e_total_mm.max())
    e_orient_deg = np.abs(walk(1e-4))
    for series in (e_total_mm, e_orient_deg):
        series[~cutting] = np.nan
    return RunResult(
        scenario="long",
        method="linear MI",
        dt_s=DT_S,
        t_s=t_s,
        cutting=cutting,
        pass_index=np.where(cutting, np.cumsum(np.diff(cutting, prepend=False) & cutting), -1),
        surface=paper_surface("biquadratic"),
        precision_poses=np.repeat(np.eye(4)[None], 3, axis=0),
        tool_cmd=tool,
        tool_ref=tool,
        tool_sim=tool,
        axes_cmd=axes,
        axes_ref=axes,
        axes_sim=axes,
        errors={"e_total_mm": e_total_mm, "e_orient_deg": e_orient_deg},
    )


def _rates_document(recording: Recording) -> str:
    (text,) = recording.static_value("run/rates", "TextDocument:text")
    return str(text)


def test_a_fifteen_minute_run_records_small(machine: Machine, tmp_path: Path) -> None:
    """900 000 samples: under 100 MB, each plot within its target, peaks and gaps kept."""
    result = random_walk_result(FIFTEEN_MINUTES, seed=11)
    path = write_recording(result, tmp_path / "long.rrd", machine=machine)
    assert path.stat().st_size < 100e6, f"{path.stat().st_size / 1e6:.1f} MB"
    recording = Recording(path)

    rates = recording_rates(result)
    assert set(rates) == set(RATE_GROUPS)
    document = _rates_document(recording)
    for group, rate in rates.items():
        assert f"| {group} |" in document
        assert rate in document
    assert "decimated min/max in buckets of 91 samples" in rates["axes"]
    assert rates["errors"] == rates["axes"]
    assert "33.3 Hz" in rates["animation"]

    t_ns, jerk = recording.series("axes/X/jerk/sim", "Scalars:scalars")
    assert len(t_ns) <= DecimationTargets().series_points
    assert np.all(np.diff(t_ns) > 0)
    assert jerk.max() == result.axes_sim.jerk[:, 0].max()  # the peaks at their true value
    assert jerk.min() == result.axes_sim.jerk[:, 0].min()
    t_ns, error = recording.series("errors/e_total_mm", "Scalars:scalars")
    peak = int(np.nanargmax(result.errors["e_total_mm"]))
    at_peak = error[t_ns == _t_ns(result.t_s[peak]), 0]
    np.testing.assert_array_equal(at_peak, [result.errors["e_total_mm"][peak]])
    # The link moves stay NaN gaps: as many as in the result, none drawn across.
    recorded_gaps = np.flatnonzero(np.diff(np.isnan(error[:, 0]).astype(int)) == 1)
    result_gaps = np.flatnonzero(np.diff(np.isnan(result.errors["e_total_mm"]).astype(int)) == 1)
    assert len(recorded_gaps) == len(result_gaps) == 5

    _, cutting = recording.series("run/cutting", "Scalars:scalars")
    assert len(cutting) == 2 + 2 * 5  # the ends and every start and end of a link move
    strips = recording.static_value("world/workpiece/path/sim", "LineStrips3D:strips")
    assert len(_unstrip(strips)) <= DecimationTargets().path_points + 2 * 10
    t_ns, _ = recording.series("world/workpiece", "Transform3D:translation")
    assert len(t_ns) <= DecimationTargets().animation_frames + 1


def test_full_rate_keeps_every_sample(machine: Machine, tmp_path: Path) -> None:
    """A run over the (here lowered) targets: decimated by default, whole with full_rate."""
    n_samples = 20_000
    result = random_walk_result(n_samples, seed=12)
    small = DecimationTargets(series_points=2_000, path_points=4_000, animation_frames=100)
    paths = {}
    for full_rate in (False, True):
        paths[full_rate] = write_recording(
            result,
            tmp_path / f"{full_rate}.rrd",
            machine=machine,
            full_rate=full_rate,
            targets=small,
        )
    decimated, whole = Recording(paths[False]), Recording(paths[True])
    t_ns, _ = decimated.series("axes/Y/velocity/ref", "Scalars:scalars")
    assert len(t_ns) <= 2_000
    assert "decimated" in _rates_document(decimated)

    t_expected = _t_ns(result.t_s)
    for entity, expected in (
        ("axes/Y/velocity/ref", result.axes_ref.qd[:, 1]),  # Y is linear: mm/s as it is
        ("errors/e_orient_deg", result.errors["e_orient_deg"]),  # with its NaN gaps
        ("run/pass_index", result.pass_index.astype(float)),
    ):
        t_ns, values = whole.series(entity, "Scalars:scalars")
        np.testing.assert_allclose(t_ns, t_expected, rtol=0, atol=ATOL_NS)
        np.testing.assert_array_equal(values[:, 0], expected)
    strips = whole.static_value("world/workpiece/path/cmd", "LineStrips3D:strips")
    np.testing.assert_allclose(_unstrip(strips), result.tool_cmd.tip_mm, rtol=0, atol=ATOL_MM)
    fewer = decimated.static_value("world/workpiece/path/cmd", "LineStrips3D:strips")
    assert len(_unstrip(fewer)) <= 4_000 < n_samples
    t_ns, _ = whole.series("world/workpiece", "Transform3D:translation")
    frames = animation_indices(result.t_s, DT_S, 100.0)
    np.testing.assert_allclose(t_ns, t_expected[frames], rtol=0, atol=ATOL_NS)
    rates = recording_rates(result, full_rate=True, targets=small)
    assert rates == recording_rates(result, full_rate=True)  # full rate ignores the targets
    assert rates["axes"] == "1000 Hz; recorded every sample (1000 Hz)"
    for rate in rates.values():
        assert rate in _rates_document(whole)


def test_a_short_run_says_every_sample(recording: Recording, result: RunResult) -> None:
    rates = recording_rates(result)
    for group in ("paths", "axes", "errors", "run"):
        assert rates[group] == "1000 Hz; recorded every sample (1000 Hz)"
    assert rates["animation"] == "1000 Hz; recorded 100 Hz (one sample in 10)"
    assert all(rate in _rates_document(recording) for rate in rates.values())
