"""The standard machine tests' figures for a run's report: ISO 230-4's circular test, the
NAS 979 cone frustum and the R-test (`circular_test`, `cone_frustum`, `r_test`), each without
the polar data its plot recomputes from the result."""

from __future__ import annotations

from typing import Any

from machine_sim.errors import ScenarioError
from machine_sim.evaluate.circular_test import circular_test_of
from machine_sim.evaluate.cone_frustum import cone_frustum_of
from machine_sim.evaluate.r_test import r_test_of
from machine_sim.evaluate.results import RunResult
from machine_sim.scenario import CircularTestSpec, ConeFrustumSpec, RTestSpec

__all__ = ["circular_test_figures", "cone_frustum_figures", "r_test_figures"]


def cone_frustum_figures(spec: ConeFrustumSpec, result: RunResult) -> dict[str, Any]:
    """The cone frustum's figures of ``[cone_frustum]`` (the polar data left out)."""
    figures = cone_frustum_of(result, spec)
    if not figures:
        raise ScenarioError(
            f"[cone_frustum]: no cutting sample has its tip at the base's height z = "
            f"{spec.centre_mm[2]:g} mm; expected the program's turn around the cone there"
        )
    del figures["theta_rad"], figures["deviation_mm"]
    return {"half_angle_deg": spec.half_angle_deg, **figures}


def circular_test_figures(spec: CircularTestSpec, result: RunResult) -> dict[str, Any]:
    """The ISO 230-4 figures of ``[circular_test]`` for each direction (the polar data left out:
    `evaluate.circular_plot` recomputes it from the result)."""
    runs = circular_test_of(result, spec)
    if not runs:
        raise ScenarioError(
            f"[circular_test]: no sample of the command runs on the circle of radius "
            f"{spec.radius_mm:g} mm about {list(spec.centre_mm)} in {spec.plane} at "
            f"{spec.feed_mm_min:g} mm/min; expected the program's circle and feed"
        )
    figures = {
        direction: {k: v for k, v in run.items() if k not in ("theta_rad", "dr_mm")}
        for direction, run in runs.items()
    }
    return {"plane": spec.plane, "radius_mm": spec.radius_mm, **figures}


def r_test_figures(spec: RTestSpec, result: RunResult, where: str) -> dict[str, Any]:
    """The R-test's figures of ``[r_test]`` (the deviation series left out)."""
    figures = r_test_of(result, spec)
    if not figures["sweeps"]:
        raise ScenarioError(
            "[r_test]: no rotary axis sweeps in this run; expected a program or motion "
            "that turns the rotary axes about the held point",
            context=(where,),
        )
    del figures["deviation_mm"]
    return {"point_mm": list(spec.point_mm), **figures}
