"""Programs of the standard machine tests, generated here (nothing copied): the cone frustum
of NAS 979 as APT CL data. ``scenarios/programs/cone_frustum.cl`` is `cone_frustum_cl` with
its defaults (tests/test_cone_frustum.py checks that the file is what this writes)."""

from __future__ import annotations

import numpy as np

__all__ = ["cone_frustum_cl"]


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
