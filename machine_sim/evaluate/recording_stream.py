"""The rerun recording written as the run goes (``--rrd``; issue 25): part by part, decimated.

`Recorder` writes one ``.rrd`` file from a run's samples given in consecutive parts (a window's
own samples, `machine_sim.window`, or a whole `RunResult` in one part: `write_recording`), in
the layout of `machine_sim.evaluate.recording`. The run's sample count is known before its
first part, so the decimation (`Decimation.for_run`) is fixed up front and each part's samples
are selected by the streamed selectors of `machine_sim.evaluate.decimate`: the same samples as
a whole-run recording, the tool paths' Douglas–Peucker corners apart (each stretch its share
of the budget). What the recorder holds between parts is bounded by the decimation, not by the
run: a bucket's samples per plotted series, the kept points of the tool paths (at most the
path budget, ~100 000 points each; every sample under ``full_rate``) and a stride's samples of
each path. Each part is flushed to the file before the next.

Static parts are logged once: the machine's geometry, the design surface and the precision
poses with the first part; the report, the machined surface of a run that cut and the tool
paths (static line strips: see the recording module) when the run is done (`Recorder.close`).

`RecordingSink` is the run's sink (`machine_sim.window.WindowSink`): told the run's size and
machine before the first window (`begin`), it passes each window's own samples on.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr

from machine_sim.errors import MachineSimError
from machine_sim.evaluate import recording as rec_module
from machine_sim.evaluate.decimate import (
    Decimation,
    DecimationTargets,
    StreamedFrames,
    StreamedPath,
    StreamedSeries,
    StreamedSteps,
)
from machine_sim.evaluate.outputs import atomic_path, check_output_path
from machine_sim.evaluate.results import AXIS_FIELDS, SIGNALS, AxisSignal, RunResult, ToolSignal
from machine_sim.machine.model import Machine, load_machine

if TYPE_CHECKING:
    from machine_sim.geometry.cutter import Cutter
    from machine_sim.window import WindowSignals

__all__ = ["Recorder", "RecordingSink", "write_recording"]

# `write_recording` hands a finished run to the recorder in parts of this many samples (a
# run's default window, `window.DEFAULT_WINDOW_CYCLES`).
_PART_SAMPLES = 65_536

_STEP_SERIES = ("cutting", "pass_index")


class Recorder:
    """One ``.rrd`` file written from a run's samples in consecutive parts (module docstring).

    Parameters
    ----------
    path : Path
        The file to write (a temporary the caller renames when `close` has returned).
    machine : Machine
        The machine the run used (its geometry and kinematics for the animation).
    decimation : Decimation
        What is kept, fixed for the whole run (`Decimation.for_run` of its sample count).
    n_samples : int
        The run's sample count: the parts add up to it.
    cutter : Cutter, optional
        The cutter of a run that cuts: its mesh is carried on the simulated tool pose.
    max_points_per_strip, surface_resolution, pose_axis_length_mm
        As `write_recording`.
    """

    def __init__(
        self,
        path: str | Path,
        machine: Machine,
        decimation: Decimation,
        n_samples: int,
        *,
        cutter: Cutter | None = None,
        max_points_per_strip: int = 4096,
        surface_resolution: int = 41,
        pose_axis_length_mm: float | None = None,
    ) -> None:
        rec_module.check_options(
            max_points_per_strip, decimation.animation_rate_hz, surface_resolution
        )
        self.path, self.machine, self.decimation = Path(path), machine, decimation
        self.n_samples, self.cutter = int(n_samples), cutter
        self.max_points_per_strip = max_points_per_strip
        self.surface_resolution = surface_resolution
        self.pose_axis_length_mm = pose_axis_length_mm
        self.frames = StreamedFrames(self.n_samples, decimation.dt_s, decimation.animation_rate_hz)
        self.selectors: dict[str, StreamedSeries | StreamedSteps] = {}
        self.paths = {
            s: StreamedPath(self.n_samples, decimation.path_stride, decimation.path_points)
            for s in SIGNALS
        }
        # The kept points of each path (float32: what the recording stores) and cutting flags.
        self.path_points: dict[str, list[np.ndarray]] = {s: [] for s in SIGNALS}
        self.path_cutting: dict[str, list[np.ndarray]] = {s: [] for s in SIGNALS}
        self.samples = 0  # the run's samples added so far
        self.rec: rr.RecordingStream | None = None

    def rates(self) -> dict[str, str]:
        """What each entity group keeps (`recording_rates`)."""
        return rec_module._rates(self.decimation)

    def held_bytes(self) -> int:
        """The bytes the recorder holds between parts (its selectors' pending samples and the
        paths' kept points): bounded by the decimation, not by the run."""
        held = sum(p.nbytes for ps in self.path_points.values() for p in ps)
        held += sum(c.nbytes for cs in self.path_cutting.values() for c in cs)
        for path in self.paths.values():
            held += path.pending_p.nbytes + path.pending_c.nbytes
        for sel in self.selectors.values():
            if isinstance(sel, StreamedSeries):
                held += sel.pending_t.nbytes + sel.pending_v.nbytes
        return held

    def _open(self, first: RunResult) -> rr.RecordingStream:
        rec = rr.RecordingStream(rec_module.APPLICATION_ID, send_properties=False)
        self.rec = rec
        rec.save(self.path, default_blueprint=rec_module._blueprint(first))
        rec_module._log_static(
            rec, first, self.machine, self.surface_resolution, self.pose_axis_length_mm
        )
        rec_module._log_rates(rec, self.decimation)
        rec_module._log_tool_styles(rec, self.cutter)
        return rec

    def add(self, part: RunResult, last: bool = False) -> None:
        """The run's next samples (``part``: a `RunResult` of them, its times the run's);
        ``last``: they end the run."""
        n = part.check_shapes()
        if self.samples + n > self.n_samples or (last and self.samples + n != self.n_samples):
            raise MachineSimError(
                f"recording: samples {self.samples} + {n} of a run of {self.n_samples} "
                f"({'the last part' if last else 'a part'}): the parts must add up to the run"
            )
        rec = self.rec if self.rec is not None else self._open(part)
        self.samples += n
        t_s = np.asarray(part.t_s, dtype=float)

        def send(entity: str, values: np.ndarray, style: Any, steps: bool = False) -> None:
            selector = self.selectors.get(entity)
            if selector is None:
                d = self.decimation
                selector = (
                    StreamedSteps(d.steps_at_changes) if steps else StreamedSeries(d.series_bucket)
                )
                self.selectors[entity] = selector
                if style is not None:
                    rec.log(entity, style, static=True)
            t_kept, v_kept = selector.add(t_s, values, last)
            if len(t_kept):
                rec.send_columns(
                    entity,
                    indexes=[rr.TimeColumn(rec_module.TIMELINE, duration=t_kept)],
                    columns=rr.Scalars.columns(scalars=v_kept),
                )

        rec_module._send_animation(rec, part, self.machine, self.frames.add(n), self.cutter)
        rec_module._send_axes(part, self.machine, send)
        rec_module._send_drives(part, self.machine, send)
        for key, series in part.errors.items():
            send(f"errors/{rec_module._entity_part(key)}", series, None)
        for name in _STEP_SERIES:
            style = rr.SeriesLines(names=name, interpolation_mode="StepAfter")
            send(f"run/{name}", np.asarray(getattr(part, name), dtype=float), style, steps=True)
        for signal, tool in rec_module._tool_signals(part):
            _, points, cutting = self.paths[signal].add(tool.tip_mm, part.cutting, last)
            self.path_points[signal].append(points.astype(np.float32))
            self.path_cutting[signal].append(cutting)
        rec.flush()

    def close(self, result: RunResult) -> None:
        """Finish the file: the report and machined surface of the finished run ``result``
        (its per-sample arrays are not read: they may be empty), the tool paths, the footer."""
        rec = self.rec if self.rec is not None else self._open(result)
        rec_module._log_outcome(rec, result)
        self._close_paths(rec)

    def close_partial(self, report: dict[str, Any]) -> bool:
        """Finish the file of a run that failed after some parts: those parts (their samples a
        bucket or a path stride short of the last, which waited for the part that never came),
        ``report`` as its report. False if no part came (nothing to keep)."""
        if self.rec is None:
            return False
        rec_module._log_outcome(self.rec, None, report)
        self._close_paths(self.rec)
        return True

    def _close_paths(self, rec: rr.RecordingStream) -> None:
        """The tool paths' static strips of the kept points, then the file's footer."""
        for signal in SIGNALS:
            points = self.path_points[signal]
            tip = np.concatenate(points) if points else np.zeros((0, 3), dtype=np.float32)
            cutting = self.path_cutting[signal]
            flags = np.concatenate(cutting) if cutting else np.zeros(0, dtype=bool)
            rec_module._log_path(rec, signal, tip, flags, self.max_points_per_strip)
        rec.flush()
        self.disconnect()

    def disconnect(self) -> None:
        """Close the file (its footer: the manifest `RrdReader` reads); idempotent."""
        if self.rec is not None:
            self.rec.disconnect()
            self.rec = None


class RecordingSink:
    """``--rrd`` written as the run goes: the run's sink (`machine_sim.window.WindowSink`).

    ``path`` is the file to write (the caller's temporary, renamed when `finish` returns);
    ``full_rate`` and ``targets`` as `write_recording`. `begin` is called with the run's
    sample count, machine and `RunResult` fields before the first window; `finish` with the
    finished run (its report and cut)."""

    def __init__(
        self,
        path: str | Path,
        *,
        full_rate: bool = False,
        targets: DecimationTargets | None = None,
        animation_rate_hz: float = 100.0,
    ) -> None:
        self.path, self.full_rate, self.targets = Path(path), full_rate, targets
        self.animation_rate_hz = animation_rate_hz
        self.fields: dict[str, Any] = {}
        self.recorder: Recorder | None = None

    def begin(
        self, n_samples: int, machine: Machine, fields: dict[str, Any], cutter: Cutter | None
    ) -> None:
        """Fix the decimation for a run of ``n_samples`` samples; ``fields`` the run's own
        `RunResult` fields (scenario, method, dt_s, surface, poses, ...)."""
        self.fields = fields
        decimation = Decimation.for_run(
            n_samples,
            fields["dt_s"],
            full_rate=self.full_rate,
            targets=self.targets,
            animation_rate_hz=self.animation_rate_hz,
        )
        self.recorder = Recorder(self.path, machine, decimation, n_samples, cutter=cutter)

    def _started(self) -> Recorder:
        if self.recorder is None:
            raise MachineSimError("RecordingSink: begin() was not called before the run")
        return self.recorder

    def window(self, signals: WindowSignals) -> None:
        part = signals.result(self.fields, signals.owned)
        self._started().add(part, last=signals.last)

    def rates(self) -> dict[str, str]:
        """What each entity group of the recording keeps (`recording_rates`)."""
        return self._started().rates()

    def finish(self, result: RunResult) -> None:
        """Close the file with the finished run's report (and machined surface)."""
        self._started().close(result)

    def finish_partial(self, report: dict[str, Any]) -> bool:
        """Close the file of a run that failed: the windows it finished (`Recorder.close_partial`).
        False if none was recorded."""
        return self.recorder is not None and self.recorder.close_partial(report)

    def disconnect(self) -> None:
        """Close the file whatever happened (a failed run: the caller deletes it)."""
        if self.recorder is not None:
            self.recorder.disconnect()


def _parts(n_samples: int) -> list[tuple[int, int]]:
    """The samples ``[a, b)`` of each part of a run of ``n_samples`` (one, empty, for none)."""
    if n_samples == 0:
        return [(0, 0)]
    return [(a, min(a + _PART_SAMPLES, n_samples)) for a in range(0, n_samples, _PART_SAMPLES)]


def _part(result: RunResult, a: int, b: int) -> RunResult:
    """The run's samples ``[a, b)`` as a `RunResult` (views; the rest of it as it is)."""
    n = len(result.t_s)
    if (a, b) == (0, n):
        return result

    def cut(v: Any) -> Any:
        return v[a:b] if isinstance(v, np.ndarray) and v.ndim and len(v) == n else v

    def axes(s: AxisSignal) -> AxisSignal:
        return AxisSignal(**{f: getattr(s, f)[a:b] for f in AXIS_FIELDS})

    return dataclasses.replace(
        result,
        t_s=result.t_s[a:b],
        cutting=result.cutting[a:b],
        pass_index=result.pass_index[a:b],
        tool_cmd=ToolSignal(result.tool_cmd.tip_mm[a:b], result.tool_cmd.tool_axis[a:b]),
        tool_ref=ToolSignal(result.tool_ref.tip_mm[a:b], result.tool_ref.tool_axis[a:b]),
        tool_sim=ToolSignal(result.tool_sim.tip_mm[a:b], result.tool_sim.tool_axis[a:b]),
        axes_cmd=axes(result.axes_cmd),
        axes_ref=axes(result.axes_ref),
        axes_sim=axes(result.axes_sim),
        errors={k: cut(v) for k, v in result.errors.items()},
        schedule={k: cut(v) for k, v in result.schedule.items()},
        drive_effort=cut(result.drive_effort),
        saturated=cut(result.saturated),
        velocity_sensed=cut(result.velocity_sensed),
    )


def write_recording(
    result: RunResult,
    path: str | Path,
    *,
    machine: Machine | None = None,
    max_points_per_strip: int = 4096,
    animation_rate_hz: float = 100.0,
    surface_resolution: int = 41,
    pose_axis_length_mm: float | None = None,
    option: str = "--rrd",
    full_rate: bool = False,
    targets: DecimationTargets | None = None,
) -> Path:
    """Write the rerun recording of one run to a ``.rrd`` file, whole or not at all.

    The file is written beside ``path`` under a temporary name and renamed to ``path`` when
    complete; on any failure the temporary is deleted and an existing ``path`` is untouched.

    Parameters
    ----------
    result : RunResult
        The finished run. Only read.
    path : str or Path
        Output file; parent directories are created. Overwritten if it exists.
    machine : Machine, optional
        The machine the run used; default the result's model with its tool length.
    max_points_per_strip : int, optional
        Longest line strip of a static tool path, in samples (>= 2).
    animation_rate_hz : float, optional
        Highest rate of the machine animation and the current tool point, Hz (> 0).
    surface_resolution : int, optional
        Parameter-grid samples per side of the surface mesh on [0, 1]² (>= 2).
    pose_axis_length_mm : float, optional
        Length of the precision-pose axis arrows; default 5 % of the surface's bounding-box
        diagonal.
    option : str, optional
        The command-line option that named ``path``, for error messages.
    full_rate : bool, optional
        Record every sample of the paths, plots and error series (and animate at
        ``animation_rate_hz``) however long the run. By default a long run is decimated to
        ``targets``; a run within them is recorded whole either way.
    targets : DecimationTargets, optional
        The most a default recording keeps (default `DecimationTargets()`: 20 000 points per
        plotted series, 100 000 per tool path, 30 000 animation frames but at least 30 Hz).

    Returns
    -------
    Path
        The file written. What it holds at which rate is `recording_rates` (also in the
        recording, ``run/rates``).

    Raises
    ------
    MachineSimError
        The result's arrays have inconsistent shapes or non-finite times, or an option is out
        of range.
    OutputPathError
        ``path`` cannot be written (a directory, a parent that is a file, no permission, ...);
        checked before anything is computed.
    """
    n_samples = result.check_shapes()
    rec_module.check_options(max_points_per_strip, animation_rate_hz, surface_resolution)
    check_output_path(option, Path(path))
    decimation = Decimation.for_run(
        n_samples,
        result.dt_s,
        full_rate=full_rate,
        targets=targets,
        animation_rate_hz=animation_rate_hz,
    )
    if machine is None:
        machine = load_machine(result.model_path or None, tool_length_mm=result.tool_length_mm)
    # The recording as a run streams it, in one part: one code path.
    with atomic_path(option, path) as temporary:
        recorder = Recorder(
            temporary,
            machine,
            decimation,
            n_samples,
            cutter=None if result.cut is None else result.cut.cutter,
            max_points_per_strip=max_points_per_strip,
            surface_resolution=surface_resolution,
            pose_axis_length_mm=pose_axis_length_mm,
        )
        try:
            # A part at a time, as a run streams it: the recorder's per-part temporaries
            # (the animation's forward kinematics, the series' buckets) are a part's, not the
            # run's (a 4 500-move replay's recording held 0.49 GiB more than its run).
            for a, b in _parts(n_samples):
                recorder.add(_part(result, a, b), last=b == n_samples)
            recorder.close(result)
        finally:
            recorder.disconnect()
    return Path(path)
