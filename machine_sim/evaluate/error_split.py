"""The errors kept apart (DESIGN.md, "Errors, kept apart"), per servo cycle, in mm and deg.

Each series is NaN where the tool is not cutting (link moves between passes).
"""

from __future__ import annotations

import numpy as np

from machine_sim.evaluate.metrics import angle_between_deg, arc_length_by_group, contour_error
from machine_sim.evaluate.results import ToolSignal
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import BezierPatch

__all__ = ["ERROR_KEYS", "split_errors"]

ERROR_KEYS = (
    "e_interp_mm",
    "e_jerk_mm",
    "e_servo_mm",
    "e_total_mm",
    "e_orient_deg",
    "e_pole_deg",
    "lag_mm",
)
"""The error series of a run, in the order the report lists them."""


def split_errors(
    surface: BezierPatch | None,
    cutting: np.ndarray,
    pass_index: np.ndarray,
    tool_cmd: ToolSignal,
    tool_ref: ToolSignal,
    tool_sim: ToolSignal,
    *,
    tool_axis_of_axes: np.ndarray | None = None,
    clamp: bool,
    cutter: Cutter | None = None,
    owned: slice | None = None,
) -> dict[str, np.ndarray]:
    """Every error series ``(N,)``: interpolation (commanded tip against the design surface),
    jerk limit and servo (contour errors against the path one stage up), total (simulated tip
    against the surface), orientation, and the tracking lag along the path. The pole
    deviation (with ``tool_axis_of_axes``, the tool axis the commanded machine axes give) is
    what the pole rule costs: the path's tool axis against it.

    Without a design surface (a §4 motion) the commanded motion is exact: the interpolation
    error is undefined (NaN) and the total error is the simulated tip's contour error against
    the commanded path.

    With a ``cutter`` (CL poses) the interpolation and total errors are the cutter's signed
    clearance to the surface near its contact (`Cutter.clearance_mm`: for a ball its centre's
    distance minus r), not the tip's distance, which is the CL offset itself.

    ``owned``, optional: measure only these samples (a window's own, `machine_sim.window`),
    the others searched as the paths' context and left NaN."""
    n = len(cutting)
    out = {k: np.full(n, np.nan) for k in ERROR_KEYS}
    c = np.flatnonzero(cutting)
    if c.size == 0:
        return out  # no sample cuts (a link move alone, or a window of one)
    mine = np.ones(len(c), dtype=bool)
    if owned is not None:
        mine = (c >= owned.start) & (c < owned.stop)
    # Each unbroken run of cutting samples is one path to measure against: a pass, or the
    # stretch of a program between two rapids.
    groups = np.cumsum(np.r_[True, (np.diff(c) != 1) | (np.diff(pass_index[c]) != 0)])
    c_all = c
    tip_cmd, tip_ref, tip_sim = tool_cmd.tip_mm[c], tool_ref.tip_mm[c], tool_sim.tip_mm[c]
    only = None if owned is None else mine
    e_j, foot = contour_error(tip_ref, tip_cmd, groups, only=only)
    out["e_jerk_mm"][c] = e_j
    out["lag_mm"][c] = arc_length_by_group(tip_cmd, groups) - foot
    out["e_servo_mm"][c], _ = contour_error(tip_sim, tip_ref, groups, only=only)
    # The per-sample errors of the samples measured only.
    c, tip_cmd, tip_sim = c[mine], tip_cmd[mine], tip_sim[mine]
    if surface is not None and cutter is not None:
        axis_cmd, axis_sim = tool_cmd.tool_axis[c], tool_sim.tool_axis[c]
        gap_cmd = cutter.clearance(surface, tip_cmd, axis_cmd, clamp=clamp)
        out["e_interp_mm"][c] = gap_cmd.gap_mm
        # Searched afresh, not from the commanded cutter's least point: near a contact another
        # part of the corner can dip lower once the pose moves by microns.
        out["e_total_mm"][c] = cutter.clearance(
            surface, tip_sim, axis_sim, clamp=clamp, start_uv=gap_cmd.uv
        ).gap_mm
    elif surface is not None:
        out["e_interp_mm"][c], uv_cmd = surface.signed_distance_and_uv(tip_cmd, clamp=clamp)
        # The simulated tip is within the servo error of the commanded one: its foot is found
        # from the commanded tip's, in a Newton step or two instead of from the grid.
        out["e_total_mm"][c] = surface.signed_distance(tip_sim, clamp=clamp, start_uv=uv_cmd)
    else:
        out["e_total_mm"][c] = contour_error(
            tool_sim.tip_mm[c_all], tool_cmd.tip_mm[c_all], groups, only=only
        )[0][mine]
    out["e_orient_deg"][c] = angle_between_deg(tool_cmd.tool_axis[c], tool_sim.tool_axis[c])
    if tool_axis_of_axes is not None:
        out["e_pole_deg"][c] = angle_between_deg(tool_cmd.tool_axis[c], tool_axis_of_axes[c])
    return out
