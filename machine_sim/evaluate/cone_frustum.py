"""The cone frustum test (NAS 979; ISO 10791-6 annex): simultaneous 5-axis flank motion
around a cone, the tool's side along the cone's generator.

The ideal: a cone about the workpiece frame's z axis through ``centre_mm``, of half-angle
``half_angle_deg`` narrowing upwards, of radius ``base_radius_mm`` at the centre's height. A
cylindrical tool of radius ``tool_radius_mm`` whose flank touches it along a generator has its
axis on the offset cone of radius ``r(z) + ρ / cos α``. For each cutting sample the simulated
tool's axis line is measured at the tip and ``flank_length_mm`` up the tool: the deviation
along the cone's normal, ``(d(z) - r_axis(z)) cos α`` with ``d`` the point's distance from the
cone's axis, is the flank's deviation from the cone (positive: outside, too little cut).
The samples measured are the cutting ones whose commanded tip is at the base's height (to
`BASE_ATOL_MM`): the turn around the cone, not the approach down to it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from machine_sim.evaluate.results import RunResult

__all__ = ["BASE_ATOL_MM", "cone_frustum", "cone_frustum_of"]

BASE_ATOL_MM = 1e-3
"""The commanded tip is on the base's plane within this (mm): the interpolation keeps it there
to rounding, while the approach leaves it within one servo cycle."""


def cone_frustum(
    tip_sim_mm: np.ndarray,
    axis_sim: np.ndarray,
    cutting: np.ndarray,
    tip_cmd_mm: np.ndarray,
    *,
    centre_mm: np.ndarray,
    half_angle_deg: float,
    base_radius_mm: float,
    tool_radius_mm: float,
    flank_length_mm: float,
) -> dict[str, Any]:
    """The cone frustum's figures (module docstring): per flank point (``tip`` and ``top``)
    the largest deviation outside and inside the cone and their range; ``theta_rad`` and
    ``deviation_mm`` (S, 2) of the cutting samples for the polar plot."""
    alpha = np.radians(half_angle_deg)
    centre = np.asarray(centre_mm, dtype=float)
    rows = np.flatnonzero(cutting & (np.abs(tip_cmd_mm[:, 2] - centre[2]) <= BASE_ATOL_MM))
    if rows.size == 0:
        return {}
    tip, axis = tip_sim_mm[rows], axis_sim[rows]
    out: dict[str, Any] = {}
    deviations = []
    for name, s in (("tip", 0.0), ("top", flank_length_mm)):
        point = tip + s * axis - centre
        distance = np.hypot(point[:, 0], point[:, 1])
        ideal = base_radius_mm - point[:, 2] * np.tan(alpha) + tool_radius_mm / np.cos(alpha)
        deviation = (distance - ideal) * np.cos(alpha)
        deviations.append(deviation)
        out[name] = {
            "max_outside_mm": float(deviation.max()),
            "max_inside_mm": float(-deviation.min()),
            "range_mm": float(np.ptp(deviation)),
        }
    relative = tip - centre
    out["theta_rad"] = np.arctan2(relative[:, 1], relative[:, 0])
    out["deviation_mm"] = np.stack(deviations, axis=-1)
    out["range_mm"] = float(np.ptp(out["deviation_mm"]))
    return out


def cone_frustum_of(result: RunResult, spec: Any) -> dict[str, Any]:
    """`cone_frustum` of a run, the cone given by a ``[cone_frustum]`` spec."""
    return cone_frustum(
        result.tool_sim.tip_mm,
        result.tool_sim.tool_axis,
        result.cutting,
        result.tool_cmd.tip_mm,
        centre_mm=np.asarray(spec.centre_mm),
        half_angle_deg=spec.half_angle_deg,
        base_radius_mm=spec.base_radius_mm,
        tool_radius_mm=spec.tool_radius_mm,
        flank_length_mm=spec.flank_length_mm,
    )
