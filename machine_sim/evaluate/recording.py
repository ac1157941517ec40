"""The rerun recording of one run: its layout (what is logged where, at which rate).

This module only reads results; no algorithm calls rerun. A run writes its recording as it
goes, window by window (`machine_sim.evaluate.recording_stream`, ``--rrd``);
`recording_stream.write_recording` writes the same file from a finished result, given to the
same `Recorder` in one part. Either
opens its own `rerun.RecordingStream`, saves it to a file and never spawns or connects a
viewer. Open the file
with ``rerun FILE``; it opens laid out by the blueprint sent with it. The file is whole or absent:
it is written under a temporary name beside the target and renamed when complete
(`machine_sim.evaluate.outputs.atomic_path`).

Units and frames
----------------
The scene is in **mm** (the project's internal unit): MuJoCo's SI body poses and geom sizes are
scaled by 1000. The root ``world`` is the machine (MuJoCo world) frame, +Z up. Rotary axes are
plotted in **degrees** (deg, deg/s, deg/s², deg/s³); linear axes in mm, mm/s, mm/s², mm/s³. Each
plotted series is named with its unit.

Entity layout
-------------
::

    world                              ViewCoordinates RIGHT_HAND_Z_UP (static)
    world/machine/<body>               Transform3D: body pose in world (static if fixed, else
                                       on sim_time at the animation rate)
    world/machine/<body>/<geom>        static Transform3D (geom in body frame) + Boxes3D,
                                       Cylinders3D, Ellipsoids3D, Capsules3D or Mesh3D
    world/workpiece                    Transform3D: the ``workpiece`` site's pose in world,
                                       on sim_time at the animation rate
    world/workpiece/surface            Mesh3D of the design surface (static)
    world/workpiece/poses              Arrows3D x/y/z of every precision pose (static)
    world/workpiece/machined/<stage>   Mesh3D of the machined surface of each swept stage, its
                                       vertices coloured by the deviation (static; with a cut)
    world/workpiece/path/{cmd,ref,sim} LineStrips3D of the whole tool-tip path (static)
    world/workpiece/tool/{cmd,ref,sim}/tip   Points3D: current tool tip (sim_time, animation rate)
    world/workpiece/tool/{cmd,ref,sim}/axis  Arrows3D: current tool axis (sim_time, animation rate)
    world/workpiece/tool/sim/cutter    Mesh3D of the cutter's real shape (static, its own frame:
                                       tip at the origin, axis +z) on the simulated tool pose's
                                       Transform3D (sim_time, animation rate; with a cut)
    axes/<X|Y|Z|A|C>/<position|velocity|acceleration|jerk>/<cmd|ref|sim>
                                       Scalars on sim_time (every sample, or min/max decimated)
    errors/<key>                       Scalars on sim_time, one per errors key (same rates)
    run/cutting, run/pass_index        Scalars on sim_time (1/0 and pass number, step lines)
    run/report                         TextDocument: the report dict as JSON (static)
    run/rates                          TextDocument: each group's servo and recorded rates (static)

Choices
-------
* **Paths.** A line strip that grows over time would be re-sent every frame (quadratic size), so
  each tool path is one *static* entity holding the whole (recorded) path, split into
  strips of at most ``max_points_per_strip`` points and at every change of ``cutting`` (link
  moves are drawn in a faded colour). Consecutive strips share their joining sample, so the path
  is recovered exactly as ``concat(strip_0, strip_1[1:], strip_2[1:], ...)`` (of the recorded
  samples). The current tool tip and axis move along them on ``sim_time``. Colours: cmd blue,
  ref orange, sim green.
* **Workpiece frame.** The paths, poses and surface are in the workpiece frame. They sit under
  ``world/workpiece``, whose transform is the ``workpiece`` site's pose in world computed by
  ``mj_kinematics`` from the *simulated* axes, so they tilt and turn with the table and the
  simulated tool tip meets the machine's tool in the 3-D view.
* **Decimation** (`machine_sim.evaluate.decimate`). A 15-minute run at 1 kHz sent whole is over
  1 GB, so by default each group is cut to what a viewer shows (`DecimationTargets`), in the way
  that keeps what an engineer looks for; a run within the targets is recorded whole, and
  ``full_rate=True`` records every sample of any run. Written as the run goes, the recording
  keeps the same samples (the decimation is fixed by the run's sample count before its first
  window), the tool paths' corners apart: each window adds them within its share of the path
  budget (`machine_sim.evaluate.decimate`, "Streamed"). The plots and error series keep each
  bucket's min and max (peaks keep their true value; plain striding would alias the jerk and
  hide error spikes); cutting and pass index keep their changes (exact as steps); the tool paths
  keep a sample every so often, every cutting start / stop and the corners. NaN gaps (error
  series on link moves) stay gaps. Body and workpiece transforms and the current tool point are
  sent every ``stride`` samples, ``stride = ceil(1 / (rate * dt_s))``, plus the last sample: the
  rate is ``animation_rate_hz`` (default 100 Hz, above a viewer's frame rate), lowered on long
  runs to keep ``DecimationTargets.animation_frames`` frames but not below 30 Hz. ``run/rates``
  and `recording_rates` say what each group holds.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from machine_sim._arrays import MM_PER_M
from machine_sim.errors import MachineSimError
from machine_sim.evaluate.decimate import Decimation, DecimationTargets, animation_indices
from machine_sim.evaluate.results import SIGNALS, AxisSignal, RunResult, ToolSignal
from machine_sim.machine.model import Machine

if TYPE_CHECKING:
    from machine_sim.geometry.cutter import Cutter

__all__ = [
    "APPLICATION_ID",
    "AXIS_QUANTITIES",
    "RATE_GROUPS",
    "SIGNALS",
    "TIMELINE",
    "DecimationTargets",
    "animation_indices",
    "recording_rates",
]

APPLICATION_ID = "machine-sim"
TIMELINE = "sim_time"
"""The one timeline: simulated machine time, a duration in seconds from the run's start."""

AXIS_QUANTITIES: tuple[str, ...] = ("position", "velocity", "acceleration", "jerk")
"""Per-axis plotted quantities, in the order of `AxisSignal` fields (q, qd, qdd, jerk)."""

_LINEAR_UNITS = ("mm", "mm/s", "mm/s²", "mm/s³")
_ROTARY_UNITS = ("deg", "deg/s", "deg/s²", "deg/s³")
_SIGNAL_COLORS = {"cmd": (31, 119, 180), "ref": (255, 127, 14), "sim": (44, 160, 44)}
# Link moves: the signal colour blended halfway to light grey, so cutting passes stand out.
_LINK_BLEND = 0.5
_LINK_GREY = np.array([200, 200, 200])
_POSE_AXIS_COLORS = ((220, 40, 40), (40, 180, 40), (40, 80, 230))
_SURFACE_COLOR = (170, 190, 215, 255)
# Negative radii are in UI points, independent of zoom (what rr.Radius.ui_points returns).
_PATH_RADIUS = -1.5
_POSE_ARROW_RADIUS = -1.0
_TOOL_POINT_RADIUS = -5.0
# The cutter's mesh: steel grey, a little transparent so that the machined surface under it
# stays visible.
_CUTTER_COLOR = (150, 155, 165, 200)
_CUTTER_ENTITY = "world/workpiece/tool/sim/cutter"
_ENTITY_PART = re.compile(r"[^A-Za-z0-9_\-]")

RATE_GROUPS: dict[str, tuple[str, str]] = {
    "paths": ("world/workpiece/path/{cmd,ref,sim}", "paths"),
    "animation": ("world/machine/<body>, world/workpiece, world/workpiece/tool/**", "animation"),
    "axes": ("axes/<axis>/<quantity>/{cmd,ref,sim}", "series"),
    "errors": ("errors/<key>", "series"),
    "run": ("run/cutting, run/pass_index", "steps"),
}
"""The groups of `recording_rates`: group -> (its entities, its kind in `Decimation.describe`)."""


def recording_rates(
    result: RunResult,
    full_rate: bool = False,
    *,
    targets: DecimationTargets | None = None,
    animation_rate_hz: float = 100.0,
) -> dict[str, str]:
    """What `write_recording` keeps of each entity group, for the run's JSON report.

    The same text as the recording's ``run/rates`` document, for the same arguments: group
    (`RATE_GROUPS`: paths, animation, axes, errors, run) -> ``"<servo rate>; recorded <what>"``,
    e.g. ``{"axes": "1000 Hz; recorded decimated min/max in buckets of 90 samples", ...}``.

    Raises
    ------
    MachineSimError
        The result's arrays have inconsistent shapes, or a rate is not positive.
    """
    decimation = Decimation.for_run(
        result.check_shapes(),
        result.dt_s,
        full_rate=full_rate,
        targets=targets,
        animation_rate_hz=animation_rate_hz,
    )
    return _rates(decimation)


def _rates(decimation: Decimation) -> dict[str, str]:
    kinds = decimation.describe()
    return {group: kinds[kind] for group, (_, kind) in RATE_GROUPS.items()}


def _log_rates(rec: rr.RecordingStream, decimation: Decimation) -> None:
    """Static ``run/rates``: a table of the entity groups and their servo and recorded rates."""
    rates = _rates(decimation)
    rows = [f"| {group} | `{RATE_GROUPS[group][0]}` | {rate} |" for group, rate in rates.items()]
    text = "\n".join(
        [
            "Signals on `sim_time`: the servo rate, then what the recording keeps.",
            "",
            "| group | entities | rates |",
            "|---|---|---|",
            *rows,
        ]
    )
    rec.log("run/rates", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def check_options(max_points_per_strip: int, animation_rate_hz: float, resolution: int) -> None:
    """The recording's options in range, or a `MachineSimError` naming the one that is not."""
    if max_points_per_strip < 2:
        raise MachineSimError(f"max_points_per_strip = {max_points_per_strip}: expected >= 2")
    if not (math.isfinite(animation_rate_hz) and animation_rate_hz > 0.0):
        raise MachineSimError(f"animation_rate_hz = {animation_rate_hz}: expected a rate > 0")
    if resolution < 2:
        raise MachineSimError(f"surface_resolution = {resolution}: expected >= 2")


def _log_static(
    rec: rr.RecordingStream,
    result: RunResult,
    machine: Machine,
    surface_resolution: int,
    pose_axis_length_mm: float | None,
) -> None:
    """Static, known before the run: view coordinates, the machine, the workpiece (the paths:
    `_log_paths`; the report and the machined surface: `_log_outcome`)."""
    rec.send_recording_name(f"{result.scenario} ({result.method})")
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    _log_machine_geometry(rec, machine.model)
    _log_workpiece_static(rec, result, surface_resolution, pose_axis_length_mm)


def _log_outcome(
    rec: rr.RecordingStream, result: RunResult | None, report: Mapping[str, object] | None = None
) -> None:
    """Static, known after the run: the report (``result``'s, or ``report`` of a run that
    failed), and the machined surface of a run that cut."""
    text = json.dumps(
        result.report if result is not None else report, indent=2, default=_json_default
    )
    rec.log(
        "run/report",
        rr.TextDocument(f"```json\n{text}\n```", media_type=rr.MediaType.MARKDOWN),
        static=True,
    )
    if result is not None and result.cut is not None:
        _log_machined(rec, result)


# The machined surface's mesh keeps at most this many needles a side (every k-th needle of
# the grid): 512² vertices are what a viewer turns smoothly; --surface-out has every needle.
_MACHINED_SIDE = 512


def _log_machined(rec: rr.RecordingStream, result: RunResult) -> None:
    """Static, in the workpiece frame: each stage's machined surface as a mesh coloured as
    the surface plot (red excess, blue gouge, grey uncut), on the shared scale."""
    from machine_sim.evaluate.cut_outputs import (  # noqa: PLC0415  (only with a cut)
        deviation_colours,
        deviation_limit_mm,
        machined_points,
        mesh_faces,
    )

    cut = result.cut
    shape = None if cut is None else cut.needles.grid_shape
    if cut is None or shape is None:
        return
    step = max(1, math.ceil(max(shape) / _MACHINED_SIDE))
    index = np.arange(shape[0] * shape[1]).reshape(shape)[::step, ::step]
    kept = index.ravel()
    faces = mesh_faces(index.shape)  # type: ignore[arg-type]
    limit = deviation_limit_mm(cut)
    for stage, stage_cut in cut.stages.items():
        height = stage_cut.height_mm[kept]
        rec.log(
            f"world/workpiece/machined/{stage}",
            rr.Mesh3D(
                vertex_positions=machined_points(cut, stage)[kept],
                vertex_colors=deviation_colours(height, limit, cut.needles.above_mm),
                triangle_indices=faces,
                face_rendering="DoubleSided",
            ),
            static=True,
        )


def _json_default(value: object) -> object:
    """JSON for what `json` does not know: read-only mappings, NumPy values; else ``str``."""
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    return str(value)


# --- static geometry --------------------------------------------------------------------------


def _entity_part(name: str) -> str:
    """A name usable as one entity-path part: characters other than ``[A-Za-z0-9_-]`` -> ``_``."""
    return _ENTITY_PART.sub("_", name) or "_"


def _xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions ``(..., 4)`` (w, x, y, z) -> rerun's (x, y, z, w)."""
    return np.roll(np.asarray(quat_wxyz, dtype=float), -1, axis=-1)


def _body_entities(model: mujoco.MjModel) -> list[str]:
    """Entity path of every body, ``world/machine/<name>`` (unnamed: ``body_<id>``)."""
    return [
        f"world/machine/{_entity_part(model.body(b).name or f'body_{b}')}"
        for b in range(model.nbody)
    ]


def _moving_bodies(model: mujoco.MjModel) -> list[int]:
    """Bodies with a joint in their kinematic chain (their pose depends on qpos)."""
    moving = []
    for body_id in range(1, model.nbody):
        chain = body_id
        while chain > 0 and model.body_jntnum[chain] == 0:
            chain = int(model.body_parentid[chain])
        if chain > 0:
            moving.append(body_id)
    return moving


def _geom_rgba(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """Colour as MuJoCo's renderer picks it: the material's rgba if the geom has one."""
    material = int(model.geom_matid[geom_id])
    rgba = model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom_id]
    return np.round(np.clip(rgba, 0.0, 1.0) * 255).astype(np.uint8)


# A geom builder: (model, geom id, size in mm, rgba as uint8) -> the rerun primitive.
_GeomBuilder = Callable[[mujoco.MjModel, int, np.ndarray, np.ndarray], rr.AsComponents]
_SOLID = rr.components.FillMode.Solid


def _box(
    model: mujoco.MjModel, geom_id: int, size_mm: np.ndarray, color: np.ndarray
) -> rr.AsComponents:
    return rr.Boxes3D(half_sizes=[size_mm], colors=[color], fill_mode=_SOLID)


def _cylinder(
    model: mujoco.MjModel, geom_id: int, size_mm: np.ndarray, color: np.ndarray
) -> rr.AsComponents:
    # MuJoCo: size = (radius, half-length) along the geom's z; rerun: centred, along z.
    return rr.Cylinders3D(
        lengths=[2 * size_mm[1]], radii=[size_mm[0]], colors=[color], fill_mode=_SOLID
    )


def _capsule(
    model: mujoco.MjModel, geom_id: int, size_mm: np.ndarray, color: np.ndarray
) -> rr.AsComponents:
    # rerun's capsule runs from its translation along +z; MuJoCo's is centred.
    return rr.Capsules3D(
        lengths=[2 * size_mm[1]],
        radii=[size_mm[0]],
        translations=[(0.0, 0.0, -size_mm[1])],
        colors=[color],
        fill_mode=_SOLID,
    )


def _sphere(
    model: mujoco.MjModel, geom_id: int, size_mm: np.ndarray, color: np.ndarray
) -> rr.AsComponents:
    return rr.Ellipsoids3D(half_sizes=[[size_mm[0]] * 3], colors=[color], fill_mode=_SOLID)


def _ellipsoid(
    model: mujoco.MjModel, geom_id: int, size_mm: np.ndarray, color: np.ndarray
) -> rr.AsComponents:
    return rr.Ellipsoids3D(half_sizes=[size_mm], colors=[color], fill_mode=_SOLID)


def _mesh(
    model: mujoco.MjModel, geom_id: int, size_mm: np.ndarray, color: np.ndarray
) -> rr.AsComponents:
    mesh = int(model.geom_dataid[geom_id])
    v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    return rr.Mesh3D(
        vertex_positions=model.mesh_vert[v0 : v0 + nv] * MM_PER_M,
        triangle_indices=model.mesh_face[f0 : f0 + nf],
        albedo_factor=color,
    )


# Planes (the floor) are infinite in the viewer's eyes and hide the machine; the 3-D view draws
# its own grid instead. Height fields and SDFs are not used by the models. Neither is here.
_GEOM_BUILDERS: dict[mujoco.mjtGeom, _GeomBuilder] = {
    mujoco.mjtGeom.mjGEOM_BOX: _box,
    mujoco.mjtGeom.mjGEOM_CYLINDER: _cylinder,
    mujoco.mjtGeom.mjGEOM_CAPSULE: _capsule,
    mujoco.mjtGeom.mjGEOM_SPHERE: _sphere,
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: _ellipsoid,
    mujoco.mjtGeom.mjGEOM_MESH: _mesh,
}


def _geom_archetype(model: mujoco.MjModel, geom_id: int) -> rr.AsComponents | None:
    """The geom as a rerun primitive in its own frame (mm), or None for planes / height fields."""
    builder = _GEOM_BUILDERS.get(mujoco.mjtGeom(model.geom_type[geom_id]))
    if builder is None:
        return None
    size_mm = model.geom_size[geom_id] * MM_PER_M
    return builder(model, geom_id, size_mm, _geom_rgba(model, geom_id))


def _log_machine_geometry(rec: rr.RecordingStream, model: mujoco.MjModel) -> None:
    """Static: every geom under its body, and the pose of bodies that never move."""
    bodies = _body_entities(model)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    moving = set(_moving_bodies(model))
    for body_id in range(1, model.nbody):
        if body_id not in moving:
            rec.log(
                bodies[body_id],
                rr.Transform3D(
                    translation=data.xpos[body_id] * MM_PER_M,
                    quaternion=rr.Quaternion(xyzw=_xyzw(data.xquat[body_id])),
                ),
                static=True,
            )
    for geom_id in range(model.ngeom):
        archetype = _geom_archetype(model, geom_id)
        if archetype is None:
            continue
        name = _entity_part(model.geom(geom_id).name or f"geom_{geom_id}")
        entity = f"{bodies[int(model.geom_bodyid[geom_id])]}/{name}"
        rec.log(
            entity,
            rr.Transform3D(
                translation=model.geom_pos[geom_id] * MM_PER_M,
                quaternion=rr.Quaternion(xyzw=_xyzw(model.geom_quat[geom_id])),
            ),
            archetype,
            static=True,
        )


def _log_workpiece_static(
    rec: rr.RecordingStream,
    result: RunResult,
    resolution: int,
    pose_axis_length_mm: float | None,
) -> None:
    """Static, in the workpiece frame: the surface mesh and the precision poses' axes."""
    if result.surface is None:  # a §4 motion: no design surface, only its poses
        positions_mm = np.asarray(result.precision_poses, dtype=float).reshape(-1, 4, 4)[:, :3, 3]
        _log_poses(rec, result, positions_mm, pose_axis_length_mm)
        return
    u = np.linspace(0.0, 1.0, resolution)
    grid_u, grid_v = np.meshgrid(u, u, indexing="ij")
    positions_mm = result.surface.position(grid_u, grid_v).reshape(-1, 3)
    try:
        normals = result.surface.normal(grid_u, grid_v).reshape(-1, 3)
    except MachineSimError:
        normals = None  # a collapsed edge: let the viewer shade from the triangles
    # Two triangles per grid cell, wound so that r_u x r_v is their front face.
    i, j = np.meshgrid(np.arange(resolution - 1), np.arange(resolution - 1), indexing="ij")
    a = (i * resolution + j).ravel()
    b, c, d = a + resolution, a + 1, a + resolution + 1
    triangles = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)])
    rec.log(
        "world/workpiece/surface",
        rr.Mesh3D(
            vertex_positions=positions_mm,
            vertex_normals=normals,
            triangle_indices=triangles,
            albedo_factor=_SURFACE_COLOR,
            face_rendering="DoubleSided",  # tool paths may run on either side of the patch
        ),
        static=True,
    )
    _log_poses(rec, result, positions_mm, pose_axis_length_mm)


def _log_poses(
    rec: rr.RecordingStream,
    result: RunResult,
    positions_mm: np.ndarray,
    pose_axis_length_mm: float | None,
) -> None:
    """The precision poses as x/y/z arrows, 5 % of the part's size unless given."""
    poses = np.asarray(result.precision_poses, dtype=float)
    if len(poses) == 0:
        return
    if pose_axis_length_mm is None:
        diagonal = float(np.linalg.norm(np.ptp(positions_mm, axis=0)))
        pose_axis_length_mm = 0.05 * diagonal if diagonal > 0 else 1.0
    origins = np.repeat(poses[:, :3, 3], 3, axis=0)
    vectors = np.swapaxes(poses[:, :3, :3], 1, 2).reshape(-1, 3) * pose_axis_length_mm
    rec.log(
        "world/workpiece/poses",
        rr.Arrows3D(
            origins=origins,
            vectors=vectors,
            colors=np.tile(_POSE_AXIS_COLORS, (len(poses), 1)),
            radii=_POSE_ARROW_RADIUS,
        ),
        static=True,
    )


def _tool_signals(result: RunResult) -> Iterator[tuple[str, ToolSignal]]:
    for signal in SIGNALS:
        yield signal, getattr(result, f"tool_{signal}")


def _strip_bounds(cutting: np.ndarray, max_points: int) -> list[tuple[int, int]]:
    """Inclusive sample ranges ``(start, stop)`` of the strips; neighbours share one sample.

    A strip ends where ``cutting`` changes (the sample before the change starts the next strip)
    and after ``max_points`` samples.
    """
    n = len(cutting)
    if n < 2:
        return [(0, n - 1)] if n else []
    changes = np.flatnonzero(np.diff(np.asarray(cutting, dtype=bool)))
    breaks = sorted({0, n - 1, *changes.tolist()})
    bounds = []
    for start, stop in itertools.pairwise(breaks):
        for s in range(start, stop, max_points - 1):
            bounds.append((s, min(s + max_points - 1, stop)))
    return bounds


def _log_path(
    rec: rr.RecordingStream,
    signal: str,
    tip_mm: np.ndarray,
    cutting: np.ndarray,
    max_points: int,
) -> None:
    """Static line strips of one tool path in the workpiece frame (see the module docstring)."""
    bounds = _strip_bounds(cutting, max_points)
    if not bounds:
        return
    tip_mm = np.asarray(tip_mm, dtype=float)
    cutting = np.asarray(cutting, dtype=bool)
    color = np.array(_SIGNAL_COLORS[signal])
    link = np.round(color + _LINK_BLEND * (_LINK_GREY - color)).astype(np.uint8)
    # A strip is a cutting strip when its second sample cuts (its first is the shared joint).
    colors = [color if cutting[min(s + 1, e)] else link for s, e in bounds]
    rec.log(
        f"world/workpiece/path/{signal}",
        rr.LineStrips3D(
            [tip_mm[s : e + 1] for s, e in bounds],
            colors=np.asarray(colors, dtype=np.uint8),
            radii=_PATH_RADIUS,
        ),
        static=True,
    )


# --- on the timeline --------------------------------------------------------------------------


def _log_tool_styles(rec: rr.RecordingStream, cutter: Cutter | None) -> None:
    """Static: the current tool tips' and axes' colours and sizes, and the cutter's mesh."""
    for signal in SIGNALS:
        color = _SIGNAL_COLORS[signal]
        base = f"world/workpiece/tool/{signal}"
        rec.log(
            f"{base}/tip",
            rr.Points3D.from_fields(colors=[color], radii=[_TOOL_POINT_RADIUS]),
            static=True,
        )
        rec.log(f"{base}/axis", rr.Arrows3D.from_fields(colors=[color]), static=True)
    if cutter is not None:
        from machine_sim.evaluate.cut_outputs import cutter_mesh  # noqa: PLC0415  (with a cut)

        vertices, triangles = cutter_mesh(cutter)
        rec.log(
            _CUTTER_ENTITY,
            rr.Mesh3D(
                vertex_positions=vertices,
                triangle_indices=triangles,
                albedo_factor=_CUTTER_COLOR,
            ),
            static=True,
        )


def _send_animation(
    rec: rr.RecordingStream,
    result: RunResult,
    machine: Machine,
    frames: np.ndarray,
    cutter: Cutter | None,
) -> None:
    """Body and workpiece poses in world, and the current tool tips, at the animation frames
    (indices into ``result``'s samples); with a ``cutter``, its pose."""
    model = machine.model
    q_sim = np.asarray(result.axes_sim.q, dtype=float)[frames]
    keep = np.all(np.isfinite(q_sim), axis=1)  # a diverged simulation: skip its NaN frames
    frames, q_sim = frames[keep], q_sim[keep]
    if len(frames) == 0:
        return
    moving = _moving_bodies(model)
    bodies = _body_entities(model)
    site = machine.workpiece_site_id
    body_pos = np.empty((len(frames), len(moving), 3))
    body_quat = np.empty((len(frames), len(moving), 4))
    site_pos = np.empty((len(frames), 3))
    site_quat = np.empty((len(frames), 4))
    data = mujoco.MjData(model)
    adr = list(machine.qpos_adr)
    q_si = machine.q_to_si(q_sim)
    for k in range(len(frames)):
        data.qpos[adr] = q_si[k]
        mujoco.mj_kinematics(model, data)
        body_pos[k] = data.xpos[moving]
        body_quat[k] = data.xquat[moving]
        site_pos[k] = data.site_xpos[site]
        mujoco.mju_mat2Quat(site_quat[k], data.site_xmat[site])

    times = rr.TimeColumn(TIMELINE, duration=np.asarray(result.t_s, dtype=float)[frames])
    for j, body_id in enumerate(moving):
        rec.send_columns(
            bodies[body_id],
            indexes=[times],
            columns=rr.Transform3D.columns(
                translation=body_pos[:, j] * MM_PER_M, quaternion=_xyzw(body_quat[:, j])
            ),
        )
    rec.send_columns(
        "world/workpiece",
        indexes=[times],
        columns=rr.Transform3D.columns(
            translation=site_pos * MM_PER_M, quaternion=_xyzw(site_quat)
        ),
    )
    axis_length_mm = 0.1 * machine.tool_length_mm
    for signal, tool in _tool_signals(result):
        base = f"world/workpiece/tool/{signal}"
        tip = np.asarray(tool.tip_mm, dtype=float)[frames]
        rec.send_columns(
            f"{base}/tip",
            indexes=[times],
            columns=rr.Points3D.columns(positions=tip),
        )
        rec.send_columns(
            f"{base}/axis",
            indexes=[times],
            columns=rr.Arrows3D.columns(
                origins=tip,
                vectors=np.asarray(tool.tool_axis, dtype=float)[frames] * axis_length_mm,
            ),
        )
    if cutter is not None:
        _send_cutter(rec, result, frames, times)


def _z_to(axis: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) (M, 4) of the shortest rotations taking +z to the unit
    ``axis`` (M, 3): (z × a, 1 + z·a), normalised; a turn about x where a = -z."""
    a = np.asarray(axis, dtype=float)
    q = np.stack([-a[:, 1], a[:, 0], np.zeros(len(a)), 1.0 + a[:, 2]], axis=-1)
    size = np.linalg.norm(q, axis=1, keepdims=True)
    q = np.where(size > 1e-12, q / np.where(size > 1e-12, size, 1.0), [1.0, 0.0, 0.0, 0.0])
    return q


def _send_cutter(
    rec: rr.RecordingStream, result: RunResult, frames: np.ndarray, times: rr.TimeColumn
) -> None:
    """The cutter (its real shape, `cut_outputs.cutter_mesh`: ball, flat or bull nose of its
    radii and flute length, static in its own frame: `_log_tool_styles`) carried on the
    simulated tool pose at the animation frames (the tip at the entity's origin, the axis its
    +z)."""
    rec.send_columns(
        _CUTTER_ENTITY,
        indexes=[times],
        columns=rr.Transform3D.columns(
            translation=np.asarray(result.tool_sim.tip_mm, dtype=float)[frames],
            quaternion=_z_to(np.asarray(result.tool_sim.tool_axis, dtype=float)[frames]),
        ),
    )


# A scalar series' sender: (entity, values at the part's samples, its static style or None).
SendScalars = Callable[[str, np.ndarray, "rr.AsComponents | None"], None]


def _send_axes(result: RunResult, machine: Machine, send: SendScalars) -> None:
    """Per axis and quantity, the cmd / ref / sim series (rotary axes in degrees)."""
    for signal in SIGNALS:
        axes: AxisSignal = getattr(result, f"axes_{signal}")
        fields = (axes.q, axes.qd, axes.qdd, axes.jerk)
        for i, axis_name in enumerate(machine.axis_names):
            linear = bool(machine.is_linear[i])
            units = _LINEAR_UNITS if linear else _ROTARY_UNITS
            for quantity, unit, values in zip(AXIS_QUANTITIES, units, fields, strict=True):
                entity = f"axes/{axis_name}/{quantity}/{signal}"
                series = np.asarray(values, dtype=float)[:, i]
                style = rr.SeriesLines(
                    names=f"{axis_name} {signal} [{unit}]", colors=_SIGNAL_COLORS[signal]
                )
                send(entity, series if linear else np.degrees(series), style)


def _send_drives(result: RunResult, machine: Machine, send: SendScalars) -> None:
    """Per axis: the drive effort (fraction of the drive's peak, ±1 saturated) and the
    following error, reference minus simulated (mm, or deg for rotary axes)."""
    following = result.axes_ref.q - result.axes_sim.q
    for i, axis_name in enumerate(machine.axis_names):
        linear = bool(machine.is_linear[i])
        series = {
            "following_error": (
                following[:, i] if linear else np.degrees(following[:, i]),
                "mm" if linear else "deg",
            ),
        }
        if result.drive_effort is not None:
            series["effort"] = (result.drive_effort[:, i], "fraction of peak")
        if result.velocity_sensed is not None:
            unit = "mm/s" if linear else "deg/s"
            scale = 1.0 if linear else float(np.degrees(1.0))
            estimated = result.velocity_sensed[:, i] * scale
            true = result.axes_sim.qd[:, i] * scale
            series["velocity_estimate/estimated"] = (estimated, unit)
            series["velocity_estimate/true"] = (true, unit)
        for quantity, (values, unit) in series.items():
            entity = f"axes/{axis_name}/{quantity}"
            label = quantity.replace("_", " ").replace("/", ": ")
            send(entity, values, rr.SeriesLines(names=f"{axis_name} {label} [{unit}]"))


# --- layout -----------------------------------------------------------------------------------


def _blueprint(result: RunResult) -> rrb.Blueprint:
    """3-D view beside tabs of per-axis plots (position ... jerk) and error plots."""
    axis_tabs = [
        rrb.Vertical(
            *(
                rrb.TimeSeriesView(
                    origin=f"axes/{axis_name}/{quantity}", name=f"{axis_name} {quantity}"
                )
                for quantity in (*AXIS_QUANTITIES, "following_error", "effort", "velocity_estimate")
            ),
            name=f"axis {axis_name}",
        )
        for axis_name in result.axis_names
    ]
    keys = [_entity_part(key) for key in result.errors]
    mm_keys = [key for key in keys if key.endswith("_mm")]
    other_keys = [key for key in keys if not key.endswith("_mm")]
    error_views: list[rrb.View] = [
        rrb.TimeSeriesView(name="errors (mm)", contents=_contents("errors", mm_keys)),
    ]
    if other_keys:
        error_views.append(
            rrb.TimeSeriesView(name="errors (other)", contents=_contents("errors", other_keys))
        )
    error_views.append(rrb.TimeSeriesView(name="cutting", contents="run/cutting"))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="machine", origin="world"),
            rrb.Vertical(
                rrb.Tabs(*axis_tabs, name="axes"),
                rrb.Tabs(
                    rrb.Vertical(*error_views, row_shares=[3] * (len(error_views) - 1) + [1]),
                    rrb.TextDocumentView(origin="run/report", name="report"),
                    rrb.TextDocumentView(origin="run/rates", name="rates"),
                    name="errors",
                ),
                row_shares=[3, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="expanded"),
        collapse_panels=False,
    )


def _contents(root: str, keys: Sequence[str]) -> list[str]:
    """View contents: the listed series under ``root`` (a never-matching path when empty)."""
    return [f"{root}/{key}" for key in keys] or [f"{root}/__none__"]
