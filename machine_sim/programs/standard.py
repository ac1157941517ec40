"""Programs of the standard machine tests and a production-length one, generated here (nothing
copied).

* `cone_frustum_cl`: the cone frustum of NAS 979 as APT CL data.
  ``scenarios/programs/cone_frustum.cl`` is it with its defaults (tests/test_cone_frustum.py
  checks that the file is what this writes).
* `long_finishing_program`: a 5-axis finishing program of a chosen number of minutes (issue 25):
  a zigzag raster over a seeded random part (`machine_sim.geometry.random_parts`), posted for
  the AC trunnion with TCP (M428) and G93 inverse-time feeds. Write one with
  ``machine-sim generate long --minutes 120 --seed 1 --out out/long.ngc``
  (``--help`` for the options). ``scenarios/programs/long_finish.ngc`` is a 1-minute one (seed 1).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from machine_sim.errors import ScenarioError
from machine_sim.geometry.random_parts import PartKind, random_part
from machine_sim.programs.generate import _num, five_axis_words, tcp_program

__all__ = ["cone_frustum_cl", "long_finishing_program", "write_long_program"]

# The long finishing program's defaults: a 6 mm ball-end cutter at about 1 200 mm/min along
# rows of 48 moves (about 0.85 mm each on the 40 mm part), 20 deg of side tilt (towards +y: C
# stays near 0, A near 20 deg, away from the pole where C is undefined), and a step-over of at
# least 0.2 mm: a program longer than one pass at that step-over makes several passes over
# the part, each shifted by a seeded fraction of a step-over, up and down the part in turn.
_BALL_RADIUS_MM = 3.0
_NOMINAL_FEED_MM_MIN = 1200.0
_MOVES_PER_ROW = 48
_TILT_DEG = 20.0
_MIN_STEP_OVER_MM = 0.2
_PART_HEIGHT_MM = 30.0  # the random part's extent along v (random_parts._SIZE_MM)
_CLEARANCE_MM = 5.0  # above the highest tip, for the rapids in and out


def cone_frustum_cl(
    *,
    half_angle_deg: float = 15.0,
    base_radius_mm: float = 40.0,
    base_z_mm: float = 5.0,
    tool_radius_mm: float = 5.0,
    step_deg: int = 1,
    feed_mm_min: float = 1000.0,
) -> str:
    """APT CL text of one counter-clockwise turn around a cone about the workpiece's z axis,
    narrowing upwards: the tool's axis along the generator, its centre ``ρ / cos α`` outside
    the cone so that its flank touches it, the tip at ``base_z_mm``; a rapid in and out."""
    alpha = np.radians(half_angle_deg)
    centre_radius = base_radius_mm + tool_radius_mm / np.cos(alpha)

    def pose(phi: float, z: float) -> str:
        k = np.array([-np.sin(alpha) * np.cos(phi), -np.sin(alpha) * np.sin(phi), np.cos(alpha)])
        p = np.array([centre_radius * np.cos(phi), centre_radius * np.sin(phi), z])
        return ",".join([*(f"{v:.4f}" for v in p + 0.0), *(f"{v:.7f}" for v in k + 0.0)])

    lines = [
        f"$$ cone_frustum.cl - the cone frustum test of NAS 979: the tool's flank along a "
        f"{half_angle_deg:g} deg cone",
        f"$$ (radius {base_radius_mm:g} mm at z = {base_z_mm:g} of the work offset, narrowing "
        f"upwards), a {2 * tool_radius_mm:g} mm tool",
        "$$ with its axis along the generator; one turn counter-clockwise in "
        f"{step_deg} deg steps.",
        "$$ Written by machine_sim.programs.standard.cone_frustum_cl.",
        "PARTNO/CONE FRUSTUM, MACHINE-SIM",
        "UNITS/MM",
        "MULTAX/ON",
        f"CUTTER/{2 * tool_radius_mm:.6f}",
        "FROM/" + pose(0.0, base_z_mm + 20.0),
        "RAPID",
        "GOTO/" + pose(0.0, base_z_mm + 5.0),
        f"FEDRAT/{feed_mm_min:.3f},MMPM",
        *("GOTO/" + pose(np.radians(deg), base_z_mm) for deg in range(0, 361, step_deg)),
        "RAPID",
        "GOTO/" + pose(0.0, base_z_mm + 20.0),
        "FINI",
    ]
    return "\n".join(lines) + "\n"


def _check_minutes(minutes: float) -> float:
    value = float(minutes)
    if not math.isfinite(value) or value <= 0.0:
        raise ScenarioError(
            f"minutes = {minutes!r}: expected a finite number of minutes > 0 (the programmed "
            "time of the finishing program)"
        )
    return value


def _raster_uv(n_rows: int, n_passes: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """(u, v) of every point of the zigzag, row after row, shape (n_passes * n_rows, moves + 1):
    pass k's rows at v = (j + phase_k) / n_rows, up the part on even passes and down on odd
    ones, each row reversed from the one before (a continuous path: rows are joined by one
    feed move along the part's edge)."""
    phase = rng.uniform(0.0, 1.0, size=n_passes)
    j = np.arange(n_rows)
    v_rows = np.concatenate(
        [((j if k % 2 == 0 else j[::-1]) + phase[k]) / n_rows for k in range(n_passes)]
    )
    u_row = np.linspace(0.0, 1.0, _MOVES_PER_ROW + 1)
    u = np.where((np.arange(v_rows.size) % 2 == 1)[:, None], u_row[::-1], u_row)
    v = np.broadcast_to(v_rows[:, None], u.shape)
    return u, v


def _tip_and_ac(
    part_seed: int, kind: PartKind, u: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, ...]:
    """The tip (mm, part frame), A and C (deg) at each (u, v): the tool axis the normal tilted
    by `_TILT_DEG` towards +y, the ball touching the part (centre = p + r n, tip = centre - r
    k); A = acos(k_z) and C = atan2(k_x, k_y) from the axis (sin A sin C, sin A cos C, cos A)
    of `machine_sim.programs.program.tool_axis_of_ac`, C unwrapped along the path."""
    part = random_part(part_seed, kind)
    p = part.position(u, v)
    n = part.normal(u, v)
    k = n + np.tan(np.radians(_TILT_DEG)) * np.array([0.0, 1.0, 0.0])
    k /= np.linalg.norm(k, axis=-1, keepdims=True)
    tip = p + _BALL_RADIUS_MM * (n - k)
    a_deg = np.degrees(np.arccos(np.clip(k[..., 2], -1.0, 1.0)))
    c_deg = np.degrees(np.unwrap(np.arctan2(k[..., 0], k[..., 1]).ravel())).reshape(a_deg.shape)
    return tip, a_deg, c_deg


def long_finishing_program(
    minutes: float, seed: int = 0, *, kind: PartKind = "tilted", tolerance_mm: float = 0.01
) -> str:
    """A 5-axis finishing program (module docstring) whose feed moves take ``minutes`` of
    programmed time, under ``G64 P<tolerance_mm>``; seeded (the part and the passes' shifts).

    The length comes from the number of rows (step-over, then passes); the feed is then set,
    within a few per cent of `_NOMINAL_FEED_MM_MIN`, so that the G93 times (1/F min per move,
    the printed tip lengths over the feed) add up to ``minutes``. The rapids (the header's
    machine Z-300 with TCP off, over the start, out) add 0.9 s on the AC trunnion: the whole
    program is within 2 % of ``minutes`` from one minute on. Raises ScenarioError for
    ``minutes`` not finite or not > 0."""
    minutes = _check_minutes(minutes)
    rng = np.random.default_rng(seed)
    # Estimate one row's tip length on the part to choose the number of rows.
    u0, v0 = _raster_uv(3, 1, np.random.default_rng(seed))
    tip0, _, _ = _tip_and_ac(seed, kind, u0, v0)
    row_mm = float(np.mean(np.sum(np.linalg.norm(np.diff(tip0, axis=1), axis=-1), axis=1)))
    rows_total = max(2, round(_NOMINAL_FEED_MM_MIN * minutes / row_mm))
    max_rows_per_pass = int(_PART_HEIGHT_MM / _MIN_STEP_OVER_MM)
    n_passes = -(-rows_total // max_rows_per_pass)
    n_rows = max(2, round(rows_total / n_passes))
    u, v = _raster_uv(n_rows, n_passes, rng)
    tip, a_deg, c_deg = _tip_and_ac(seed, kind, u, v)
    tip, a_deg, c_deg = tip.reshape(-1, 3), a_deg.ravel(), c_deg.ravel()
    # Lengths and times from the words as printed: what the reader will see.
    tip_printed = np.round(tip, 4)
    clear_z = float(np.max(tip_printed[:, 2])) + _CLEARANCE_MM
    start = np.r_[tip_printed[0, :2], clear_z]
    path = np.vstack([start, tip_printed])
    length_mm = np.linalg.norm(np.diff(path, axis=0), axis=1)
    feed_mm_min = float(np.sum(length_mm)) / minutes
    inverse_f = feed_mm_min / length_mm  # G93: the move takes 1/F min
    words = five_axis_words(tip[:, 0], tip[:, 1], tip[:, 2], a_deg, c_deg)
    first_ac = f"A{_num(a_deg[0])} C{_num(c_deg[0])}"
    body = [
        f"G0 X{_num(start[0])} Y{_num(start[1])} Z{_num(clear_z)} {first_ac}",
        "G93",
        *(f"G1 {w} F{_num(f)}" for w, f in zip(words, inverse_f, strict=True)),
        f"G0 Z{_num(clear_z)}",
        "G94",
    ]
    step_over = _PART_HEIGHT_MM / n_rows
    comment = (
        f"machine-sim long finishing program: {minutes:g} min of G93 feed moves at "
        f"{feed_mm_min:.1f} mm/min, {kind} random part seed {seed}, {n_passes} passes of "
        f"{n_rows} rows of {_MOVES_PER_ROW} moves, step-over about {step_over:.3f} mm, "
        f"{2 * _BALL_RADIUS_MM:g} mm ball-end, {_TILT_DEG:g} deg side tilt"
    )
    return tcp_program(comment, body, tolerance_mm=tolerance_mm)


def write_long_program(
    path: Path,
    minutes: float,
    seed: int = 0,
    *,
    kind: PartKind = "tilted",
    tolerance_mm: float = 0.01,
) -> int:
    """Write `long_finishing_program` to ``path`` (its folder made); the number of feed moves.
    ``machine-sim generate long`` is its command line."""
    text = long_finishing_program(minutes, seed, kind=kind, tolerance_mm=tolerance_mm)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return text.count("\nG1 ")
