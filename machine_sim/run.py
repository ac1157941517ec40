"""``machine-sim run``: one scenario through the whole testbed (DESIGN.md, "The data flow").

surface → precision poses → CI / MI / axis pieces → passes timed by feed → inverse kinematics
→ ruckig references → MuJoCo servo simulation → errors → report (and a rerun recording).

Each stage takes whole arrays and returns whole arrays; this module only strings them together.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from g4 import G4Error
from machine_sim._paths import MODEL_DIR
from machine_sim.control.axis_path import AxisPieces, build_axis_pieces
from machine_sim.control.feed import TimedPass, time_pass
from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_references
from machine_sim.control.links import link_move
from machine_sim.control.servo import SimResult, simulate
from machine_sim.errors import (
    MachineSimError,
    ScenarioError,
    SimulationError,
    UnreachablePoseError,
)
from machine_sim.evaluate.metrics import (
    angle_between_deg,
    arc_length_by_group,
    contour_error,
    error_stats,
)
from machine_sim.evaluate.results import AxisSignal, RunResult, ToolSignal
from machine_sim.geometry.paper_motions import MotionPath, build_motion
from machine_sim.geometry.surfaces import BezierPatch
from machine_sim.geometry.toolpath import Pieces, build_pieces
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import MACHINE_AXES, Machine, load_machine
from machine_sim.scenario import Scenario, load_scenario

__all__ = ["main_run", "run_scenario"]

ERROR_KEYS = ("e_interp_mm", "e_jerk_mm", "e_servo_mm", "e_total_mm", "e_orient_deg", "lag_mm")


@dataclass
class _Block:
    """Commanded samples that the servos follow without a restart."""

    q: list[np.ndarray] = field(default_factory=list)
    qd: list[np.ndarray] = field(default_factory=list)
    qdd: list[np.ndarray] = field(default_factory=list)
    tip: list[np.ndarray] = field(default_factory=list)
    axis: list[np.ndarray] = field(default_factory=list)
    cutting: list[np.ndarray] = field(default_factory=list)
    pass_index: list[np.ndarray] = field(default_factory=list)

    def add(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        qdd: np.ndarray,
        tip: np.ndarray,
        axis: np.ndarray,
        pass_index: int,
    ) -> None:
        """Append a segment; ``pass_index`` −1 marks a link move (not cutting)."""
        for buf, v in zip(
            (self.q, self.qd, self.qdd, self.tip, self.axis), (q, qd, qdd, tip, axis), strict=True
        ):
            buf.append(v)
        self.cutting.append(np.full(len(q), pass_index >= 0))
        self.pass_index.append(np.full(len(q), pass_index))


@contextlib.contextmanager
def _in_file(path: str, where: str) -> Iterator[None]:
    """Name the scenario file and its section in any error a stage raises without them."""
    try:
        yield
    except (MachineSimError, G4Error) as exc:
        text = str(exc)
        if text.startswith(path):
            raise
        message = f"{path}: {where}: {text}"
        if isinstance(exc, UnreachablePoseError):
            raise UnreachablePoseError(message, exc.violations) from None
        if isinstance(exc, SimulationError):
            raise SimulationError(message, exc.partial) from None
        raise type(exc)(message) from None


def _model_path(name: str, where: str) -> Path:
    p = Path(name)
    if p.suffix == ".xml":
        return p if p.is_absolute() else (Path(where).parent / p)
    candidate = MODEL_DIR / f"{name}.xml"
    if not candidate.is_file():
        choices = sorted(f.stem for f in MODEL_DIR.glob("*.xml"))
        raise ScenarioError(f"{where}: [machine] model = {name!r}: expected one of {choices}")
    return candidate


def _placed_surface(scenario: Scenario) -> BezierPatch:
    if scenario.surface is None:
        raise ScenarioError(f"{scenario.path}: no [surface]")
    surface = scenario.surface.build()
    offset = np.asarray(scenario.machine.part_offset_mm, dtype=float)
    h = surface.to_homogeneous()
    h[..., :3] += h[..., 3:4] * offset
    return BezierPatch.from_homogeneous(h, name=surface.name)


def _passes(
    scenario: Scenario, pieces: Pieces | AxisPieces | MotionPath, machine: Machine, dt_s: float
) -> list[TimedPass]:
    ms = scenario.machine
    timed = []
    c_prev = 0.0
    scale = (ms.limits.velocity_scale, ms.limits.acceleration_scale, ms.limits.jerk_scale)
    for line in range(len(pieces.lines.along)):
        label = (
            f"pass {line} (line {pieces.lines.along[line]}, level {pieces.lines.level[line]:.3f})"
        )
        with _in_file(scenario.path, label):
            try:
                tp = time_pass(
                    lambda s, ln=line: pieces.evaluate_line(ln, s),  # type: ignore[misc]
                    pieces.lines.n,
                    machine,
                    ms.feed_mm_min,
                    dt_s,
                    scheduling=ms.feed_scheduling,
                    corner_tolerance_mm=ms.corner_tolerance_mm,
                    c_start_rad=c_prev,
                    limits_scale=scale,
                )
            except UnreachablePoseError as exc:
                raise UnreachablePoseError(
                    f"{exc} — move the part with [machine] part_offset_mm or scale it with "
                    "[surface] scale",
                    exc.violations,
                ) from None
        c_prev = float(tp.q[-1, 4])
        timed.append(tp)
    return timed


def _blocks(
    scenario: Scenario, timed: list[TimedPass], machine: Machine, dt_s: float
) -> list[_Block]:
    blocks: list[_Block] = []
    block = _Block()
    for i, tp in enumerate(timed):
        if i > 0 and scenario.machine.link == "separate":
            blocks.append(block)
            block = _Block()
        elif i > 0:
            q, qd, qdd = link_move(
                machine, timed[i - 1].q[-1], tp.q[0], scenario.machine.retract_mm, dt_s
            )
            block.add(q, qd, qdd, *forward_kinematics(machine, q), pass_index=-1)
        block.add(tp.q, tp.qd, tp.qdd, tp.tip_mm, tp.tool_axis, pass_index=i)
    blocks.append(block)
    return blocks


class _Progress:
    """A tqdm bar per stage over all servo cycles of the run (none when disabled)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self.bars: dict[str, object] = {}
        self.base = 0

    def callback(self, stage: str) -> Callable[[int, int], None] | None:
        if not self.enabled:
            return None
        from tqdm import tqdm  # noqa: PLC0415

        bar = self.bars.get(stage)
        if bar is None:
            bar = tqdm(total=self.total, desc=stage, unit="cycle", unit_scale=True, leave=False)
            self.bars[stage] = bar
        base = self.base
        step = max(1, self.total // 200)

        def update(i: int, n: int) -> None:
            if i % step == 0 or i == n - 1:
                bar.n = base + i + 1  # type: ignore[attr-defined]
                bar.refresh()  # type: ignore[attr-defined]

        return update

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()  # type: ignore[attr-defined]


def run_scenario(
    scenario: Scenario, *, progress: bool = False, machine: Machine | None = None
) -> RunResult:
    """Run one scenario end to end and return everything it computed.

    ``machine`` replaces the scenario's model (tests use it for a machine with other gains)."""
    ms = scenario.machine
    if machine is None:
        with _in_file(scenario.path, f"[machine] model = {ms.model!r}"):
            machine = load_machine(_model_path(ms.model, scenario.path))
    dt_s = 1.0 / ms.servo_rate_hz
    tp_spec = scenario.toolpath
    pieces: Pieces | AxisPieces | MotionPath
    surface: BezierPatch | None = None
    if scenario.motion is not None:
        mo = scenario.motion
        offset = np.asarray(ms.part_offset_mm) + np.asarray(mo.origin_mm)
        with _in_file(scenario.path, "[motion]"):
            pieces = build_motion(mo.poses, mo.kind, mo.scale, list(offset), scenario.path)
            frames = pieces.frames()
    elif tp_spec.method == "axis":
        with _in_file(scenario.path, "[surface]"):
            surface = _placed_surface(scenario)
        with _in_file(scenario.path, "[toolpath] precision poses"):
            pieces = build_axis_pieces(surface, tp_spec.n, machine, direction=tp_spec.direction)
        frames = pieces.precision_frames.reshape(-1, 4, 4)
    else:
        with _in_file(scenario.path, "[surface]"):
            surface = _placed_surface(scenario)
        with _in_file(scenario.path, "[toolpath]"):
            pieces = build_pieces(
                surface,
                tp_spec.n,
                tp_spec.method,
                tp_spec.order,
                direction=tp_spec.direction,
                control=tp_spec.quadratic_control,
            )
            frames = _precision_frames(pieces)
    timed = _passes(scenario, pieces, machine, dt_s)
    blocks = _blocks(scenario, timed, machine, dt_s)

    refs_all: list[AxisReferences] = []
    sims_all: list[SimResult] = []
    bars = _Progress(sum(sum(len(q) for q in b.q) for b in blocks), progress)
    scale = (ms.limits.velocity_scale, ms.limits.acceleration_scale, ms.limits.jerk_scale)
    try:
        for b in blocks:
            q, qd, qdd = (np.concatenate(x) for x in (b.q, b.qd, b.qdd))
            refs = jerk_limited_references(
                machine,
                q,
                qd,
                qdd,
                dt_s,
                limits_scale=np.array(scale)[:, None],
                progress=bars.callback("ruckig"),
            )
            sims_all.append(simulate(machine, refs, dt_s, progress=bars.callback("mujoco")))
            refs_all.append(refs)
            bars.base += len(q)
    finally:
        bars.close()

    cat = np.concatenate
    q_cmd = cat([cat(b.q) for b in blocks])
    qd_cmd = cat([cat(b.qd) for b in blocks])
    qdd_cmd = cat([cat(b.qdd) for b in blocks])
    tip_cmd = cat([cat(b.tip) for b in blocks])
    axis_cmd = cat([cat(b.axis) for b in blocks])
    cutting = cat([cat(b.cutting) for b in blocks])
    pass_index = cat([cat(b.pass_index) for b in blocks])
    n_samples = len(q_cmd)
    t_s = np.arange(n_samples) * dt_s
    ref = AxisSignal(
        cat([r.q for r in refs_all]),
        cat([r.qd for r in refs_all]),
        cat([r.qdd for r in refs_all]),
        cat([r.jerk for r in refs_all]),
    )
    jerk_cmd = np.gradient(qdd_cmd, dt_s, axis=0)
    cmd = AxisSignal(q_cmd, qd_cmd, qdd_cmd, jerk_cmd)
    q_sim = cat([s.q for s in sims_all])
    qd_sim = cat([s.qd for s in sims_all])
    qdd_sim = cat([s.qdd for s in sims_all])
    sim_sig = AxisSignal(q_sim, qd_sim, qdd_sim, np.gradient(qdd_sim, dt_s, axis=0))
    tip_ref, axis_ref = forward_kinematics(machine, ref.q)
    tool_sim = ToolSignal(
        cat([s.tool_tip_mm for s in sims_all]), cat([s.tool_axis for s in sims_all])
    )
    errors = _errors(
        surface,
        cutting,
        pass_index,
        tip_cmd,
        axis_cmd,
        tip_ref,
        tool_sim,
        clamp=scenario.surface is not None and scenario.surface.clamp,
    )
    result = RunResult(
        scenario=scenario.name,
        method=pieces.label,
        dt_s=dt_s,
        t_s=t_s,
        cutting=cutting,
        pass_index=pass_index,
        surface=surface,
        precision_poses=frames,
        tool_cmd=ToolSignal(tip_cmd, axis_cmd),
        tool_ref=ToolSignal(tip_ref, axis_ref),
        tool_sim=tool_sim,
        axes_cmd=cmd,
        axes_ref=ref,
        axes_sim=sim_sig,
        errors=errors,
        model_path=str(_model_path(ms.model, scenario.path)),
    )
    report = _report(scenario, result, machine, timed)
    return RunResult(**{**result.__dict__, "report": report})


def _precision_frames(pieces: Pieces) -> np.ndarray:
    from machine_sim.geometry.toolpath import precision_poses  # noqa: PLC0415

    n = pieces.lines.n
    s = np.broadcast_to(np.arange(n + 1) / n, (len(pieces.lines.along), n + 1))
    _, _, poses = precision_poses(pieces.surface, pieces.lines, s)
    return poses.as_matrix().reshape(-1, 4, 4)


def _errors(
    surface: BezierPatch | None,
    cutting: np.ndarray,
    pass_index: np.ndarray,
    tip_cmd: np.ndarray,
    axis_cmd: np.ndarray,
    tip_ref: np.ndarray,
    tool_sim: ToolSignal,
    clamp: bool,
) -> dict[str, np.ndarray]:
    """The error series of DESIGN.md "Errors, kept apart", NaN where the tool is not cutting."""
    n = len(cutting)
    out = {k: np.full(n, np.nan) for k in ERROR_KEYS}
    c = np.flatnonzero(cutting)
    groups = pass_index[c]
    if surface is not None:
        out["e_interp_mm"][c] = surface.signed_distance(tip_cmd[c], clamp=clamp)
    e_j, foot = contour_error(tip_ref[c], tip_cmd[c], groups)
    out["e_jerk_mm"][c] = e_j
    out["lag_mm"][c] = arc_length_by_group(tip_cmd[c], groups) - foot
    out["e_servo_mm"][c], _ = contour_error(tool_sim.tip_mm[c], tip_ref[c], groups)
    if surface is not None:
        out["e_total_mm"][c] = surface.signed_distance(tool_sim.tip_mm[c], clamp=clamp)
    else:
        # A §4 motion: the commanded motion is exact, so the total error is the simulated tip's
        # distance from the commanded path (and the interpolation error is not defined).
        out["e_total_mm"][c], _ = contour_error(tool_sim.tip_mm[c], tip_cmd[c], groups)
    out["e_orient_deg"][c] = angle_between_deg(axis_cmd[c], tool_sim.tool_axis[c])
    return out


def _report(
    scenario: Scenario, result: RunResult, machine: Machine, timed: list[TimedPass]
) -> dict[str, Any]:
    cut = result.cutting
    errs: dict[str, object] = {}
    for key, series in result.errors.items():
        values = series[cut]
        if np.all(np.isnan(values)):
            errs[key] = None  # not defined for this scenario (a §4 motion has no surface)
            continue
        st = error_stats(values)
        errs[key] = {**st.as_dict(), "max_abs": max(st.max_neg, st.max_pos)}
    axes = {}
    for i, name in enumerate(MACHINE_AXES):
        unit = "mm" if machine.is_linear[i] else "rad"
        axes[name] = {
            "unit": unit,
            "peak_velocity_ref": float(np.abs(result.axes_ref.qd[:, i]).max()),
            "velocity_limit": float(machine.velocity_max[i]),
            "peak_acceleration_ref": float(np.abs(result.axes_ref.qdd[:, i]).max()),
            "acceleration_limit": float(machine.acceleration_max[i]),
            "peak_jerk_ref": float(np.abs(result.axes_ref.jerk[:, i]).max()),
            "jerk_limit": float(machine.jerk_max[i]),
        }
    cycle = float(result.t_s[-1] + result.dt_s)
    report: dict[str, Any] = {
        "scenario": scenario.name,
        "file": scenario.path,
        "method": result.method,
        "n": scenario.toolpath.n if scenario.motion is None else None,
        "feed_mm_min": scenario.machine.feed_mm_min,
        "feed_scheduling": scenario.machine.feed_scheduling,
        "servo_rate_hz": scenario.machine.servo_rate_hz,
        "samples": len(result.t_s),
        "passes": len(timed),
        "cycle_time_s": cycle,
        "cutting_time_s": float(sum(tp.cycle_time_s for tp in timed)),
        "cutting_time_unscheduled_s": float(sum(tp.cycle_time_unscheduled_s for tp in timed)),
        "errors": errs,
        "axes": axes,
    }
    report["expectations"] = _expectations(scenario, report)
    return report


_EXPECT = {
    "max_interpolation_error_mm": ("e_interp_mm", "max_abs", "<="),
    "max_jerk_error_mm": ("e_jerk_mm", "max_abs", "<="),
    "max_servo_error_mm": ("e_servo_mm", "max_abs", "<="),
    "max_total_error_mm": ("e_total_mm", "max_abs", "<="),
    "max_orientation_error_deg": ("e_orient_deg", "max_abs", "<="),
    "min_jerk_error_mm": ("e_jerk_mm", "max_abs", ">="),
    "min_interpolation_error_mm": ("e_interp_mm", "max_abs", ">="),
}


def _expectations(scenario: Scenario, report: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    exp = scenario.expect
    errs = report["errors"]
    for key, (series, stat, op) in _EXPECT.items():
        threshold = getattr(exp, key)
        if threshold is None:
            continue
        if errs[series] is None:
            raise ScenarioError(
                f"{scenario.path}: [expect] {key}: the {series} error is not defined for this "
                "scenario (a [motion] has no design surface)"
            )
        value = float(errs[series][stat])
        ok = value <= threshold if op == "<=" else value >= threshold
        out.append({"name": key, "threshold": threshold, "value": value, "op": op, "ok": ok})
    if exp.max_cycle_time_s is not None:
        value = float(report["cycle_time_s"])
        out.append(
            {
                "name": "max_cycle_time_s",
                "threshold": exp.max_cycle_time_s,
                "value": value,
                "op": "<=",
                "ok": value <= exp.max_cycle_time_s,
            }
        )
    return out


def format_summary(report: dict[str, Any]) -> str:
    """A short table: each error's max −, max +, range and RMS; cycle time; expectations."""
    lines = [
        f"{report['scenario']}: {report['method']}, "
        + (f"n = {report['n']}, " if report["n"] is not None else "")
        + f"feed {report['feed_mm_min']:g} mm/min, {report['passes']} passes, "
        f"{report['samples']:,} servo cycles",
        f"{'error':<16}{'max -':>12}{'max +':>12}{'range':>12}{'rms':>12}",
    ]
    names = {
        "e_interp_mm": "interpolation",
        "e_jerk_mm": "jerk limit",
        "e_servo_mm": "servo",
        "e_total_mm": "total",
        "e_orient_deg": "orientation deg",
        "lag_mm": "tracking lag",
    }
    errs = report["errors"]
    for key, label in names.items():
        e = errs[key]
        if e is None:
            lines.append(f"{label:<16}{'n/a (no design surface)':>48}")
            continue
        lines.append(
            f"{label:<16}{e['max_neg']:>12.6f}{e['max_pos']:>12.6f}{e['range']:>12.6f}{e['rms']:>12.6f}"
        )
    lines.append(
        f"cycle time {report['cycle_time_s']:.3f} s (cutting {report['cutting_time_s']:.3f} s; "
        f"without feed scheduling {report['cutting_time_unscheduled_s']:.3f} s)"
    )
    for e in report["expectations"]:
        mark = "ok  " if e["ok"] else "FAIL"
        lines.append(
            f"{mark} {e['name']} = {e['value']:.6g} (expected {e['op']} {e['threshold']:g})"
        )
    return "\n".join(lines)


def _save_partial(partial: object, path: Path) -> str | None:
    """Save the arrays of a stage's partial result (AxisReferences or SimResult) as .npz."""
    if partial is None:
        return None
    arrays = {k: v for k, v in vars(partial).items() if isinstance(v, np.ndarray)}
    if not arrays:
        return None
    np.savez(path, **arrays)  # type: ignore[arg-type]  # numpy stubs type the kwargs as flags
    return str(path)


def main_run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    show = not args.quiet
    t0 = time.perf_counter()
    try:
        result = run_scenario(scenario, progress=show and sys.stderr.isatty())
    except SimulationError as exc:
        # Keep what was computed: the stage's partial arrays beside the report (or the rrd).
        base = Path(args.report or args.rrd or f"{scenario.name}.json")
        base.parent.mkdir(parents=True, exist_ok=True)
        kept = _save_partial(exc.partial, base.with_suffix(".partial.npz"))
        base.with_suffix(".json").write_text(
            json.dumps({"scenario": scenario.name, "error": str(exc), "partial": kept}, indent=2)
        )
        raise SimulationError(
            f"{scenario.path}: {exc}\n(partial results: {kept or 'none'})", exc.partial
        ) from None
    wall = time.perf_counter() - t0
    report: dict[str, Any] = dict(result.report)
    report["wall_time_s"] = wall
    report_path = args.report or (str(Path(args.rrd).with_suffix(".json")) if args.rrd else None)
    if report_path:
        Path(report_path).parent.mkdir(parents=True, exist_ok=True)
        Path(report_path).write_text(json.dumps(report, indent=2))
    if args.rrd:
        from machine_sim.evaluate.recording import write_recording  # noqa: PLC0415

        write_recording(result, Path(args.rrd))
    if show:
        print(format_summary(report))
        print(f"wall time {wall:.1f} s")
        if report_path:
            print(f"report: {report_path}")
        if args.rrd:
            print(f"recording: {args.rrd}  (open it with: rerun {args.rrd})")
    failed = [e for e in report["expectations"] if not e["ok"]]
    for e in failed:
        print(
            f"expectation failed: {e['name']} = {e['value']:.6g}, "
            f"expected {e['op']} {e['threshold']:g}",
            file=sys.stderr,
        )
    return 1 if failed else 0
