"""The machined surface's figures (`machine_sim.evaluate.cut_stats`) on heights made by hand,
each expected value counted here; the patch's area against closed forms; and the refusal of
a resolution too fine for memory, with its estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_cut_kernel import cylinder, plane

from machine_sim.errors import ScenarioError, SurfaceError
from machine_sim.evaluate.cut_kernel import Needles, needles_on_patch
from machine_sim.evaluate.cut_stats import (
    BYTES_PER_NEEDLE,
    STOCK_MEMORY_LIMIT_MIB,
    check_stock_memory,
    edge_distance_mm,
    patch_area_mm2,
    surface_deviation,
)
from machine_sim.geometry.surfaces import BezierPatch


def test_figures_of_hand_made_heights() -> None:
    """Ten needles of area 2 mm²: two uncut, one gouged 0.3 mm, one 5e-5 mm (under the gouge
    tolerance), the rest left standing; every figure counted here."""
    count = 10
    needles = Needles(np.zeros((count, 3)), np.tile([0.0, 0.0, 1.0], (count, 1)),
                      np.full(count, 2.0), 0.5, 1.0)  # fmt: skip
    s = np.array([0.5, 0.5, -0.3, -5e-5, 0.01, 0.02, 0.03, 0.04, 0.2, 0.0])
    dev = surface_deviation(needles, s, gouge_tol_mm=1e-4)
    assert dev.max_gouge_mm == pytest.approx(0.3, abs=1e-15)
    assert dev.gouge_area_mm2 == 2.0  # one needle deeper than 1e-4
    assert dev.max_excess_mm == pytest.approx(0.2, abs=1e-15)
    assert dev.scallop_max_mm == pytest.approx(0.2, abs=1e-15)
    # the cut needles' max(s, 0), sorted: 0, 0, 0, 0.01, 0.02, 0.03, 0.04, 0.2 (equal areas):
    # 95 % of the weight is first reached at the last one
    assert dev.scallop_p95_mm == pytest.approx(0.2, abs=1e-15)
    assert dev.removed_volume_mm3 == pytest.approx(float(np.sum((0.5 - s) * 2.0)), abs=1e-12)
    assert dev.cut_fraction == pytest.approx(0.8, abs=1e-15)
    assert dev.needles_cut == 8
    assert set(dev.as_dict()) == {
        "max_gouge_mm", "gouge_area_mm2", "max_excess_mm", "scallop_max_mm", "scallop_p95_mm",
        "removed_volume_mm3", "cut_fraction", "needles_cut",
    }  # fmt: skip


def test_p95_is_by_area() -> None:
    """One heavy needle carries 96 % of the cut area: the area's 95th percentile is its height."""
    needles = Needles(np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1)),
                      np.array([96.0, 2.0, 2.0]), 0.5, 1.0)  # fmt: skip
    dev = surface_deviation(needles, np.array([0.01, 0.3, 0.2]))
    assert dev.scallop_p95_mm == pytest.approx(0.01, abs=1e-15)
    assert dev.scallop_max_mm == pytest.approx(0.3, abs=1e-15)


def test_nothing_cut_and_no_gouge() -> None:
    needles = needles_on_patch(plane(0.0, 2.0, 0.0, 2.0), 0.5, 0.5, 0.5)
    dev = surface_deviation(needles, needles.stock_height())
    assert (dev.max_gouge_mm, dev.cut_fraction, dev.removed_volume_mm3) == (0.0, 0.0, 0.0)
    low = surface_deviation(needles, np.full(len(needles), 0.1))
    assert low.max_gouge_mm == 0.0 and math.copysign(1.0, low.max_gouge_mm) == 1.0
    assert low.removed_volume_mm3 == pytest.approx(0.4 * 4.0, rel=1e-12)


def test_edge_margin_keeps_the_rim_out_of_the_scallop() -> None:
    """On a 10 x 6 mm plane at 0.5 mm, the distance of each needle to the grid's edge is
    min(x, 10 - x, y, 6 - y) of its centre; a margin of 1 mm keeps a 1 mm rim out of the
    scallop figures but not out of the excess."""
    needles = needles_on_patch(plane(0.0, 10.0, 0.0, 6.0), 0.5, 0.5, 0.5)
    x, y = needles.base_mm[:, 0], needles.base_mm[:, 1]
    expect = np.minimum.reduce([x, 10.0 - x, y, 6.0 - y])
    np.testing.assert_allclose(edge_distance_mm(needles), expect, rtol=0.0, atol=1e-12)
    s = np.where(expect < 1.0, 0.3, 0.01)
    dev = surface_deviation(needles, s, edge_margin_mm=1.0)
    assert dev.scallop_max_mm == pytest.approx(0.01, abs=1e-15)
    assert dev.max_excess_mm == pytest.approx(0.3, abs=1e-15)


def test_bad_heights_are_named() -> None:
    needles = needles_on_patch(plane(0.0, 1.0, 0.0, 1.0), 0.5, 0.5, 0.5)
    with pytest.raises(SurfaceError, match=r"height_mm: expected shape \(4,\), found \(3,\)"):
        surface_deviation(needles, np.zeros(3))
    with pytest.raises(SurfaceError, match=r"height_mm: expected finite heights"):
        surface_deviation(needles, np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(SurfaceError, match=r"edge_margin_mm = -1\.0: expected >= 0 mm"):
        surface_deviation(needles, np.zeros(4), edge_margin_mm=-1.0)
    loose = Needles(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], [1.0], 0.5, 0.5)
    with pytest.raises(SurfaceError, match=r"edge_margin_mm needs needles on a grid"):
        surface_deviation(loose, np.zeros(1), edge_margin_mm=1.0)


def test_patch_area_against_closed_forms() -> None:
    """A 7 x 3 mm plane, a quarter of a cylinder of radius 20 mm and length 6 mm
    (pi/2 * 20 * 6), and the paragraph's sum of the needles' areas agreeing with both."""
    assert patch_area_mm2(plane(0.0, 7.0, 1.0, 4.0)) == pytest.approx(21.0, rel=1e-13)
    quarter = cylinder(20.0, 6.0, convex=True)
    assert patch_area_mm2(quarter) == pytest.approx(math.pi / 2 * 20.0 * 6.0, rel=1e-10)
    needles = needles_on_patch(quarter, 0.1, 0.5, 0.5)
    assert needles.area_mm2.sum() == pytest.approx(math.pi / 2 * 20.0 * 6.0, rel=1e-5)
    skew = BezierPatch.from_cartesian(
        np.array([[[0, 0, 0], [4, 0, 0]], [[1, 3, 0], [5, 3, 0]]], dtype=float)
    )
    assert patch_area_mm2(skew) == pytest.approx(12.0, rel=1e-13)  # a parallelogram


def test_stock_memory_estimate_and_refusal() -> None:
    assert check_stock_memory(3600.0, 0.05) == 1_440_000  # the 60 x 60 mm part at 0.05 mm
    limit_needles = STOCK_MEMORY_LIMIT_MIB * 2**20 // BYTES_PER_NEEDLE
    coarsest = math.sqrt(3600.0 / limit_needles)
    check_stock_memory(3600.0, coarsest * 1.001)
    with pytest.raises(ScenarioError) as info:
        check_stock_memory(3600.0, 0.001)
    text = str(info.value)
    assert "[stock] resolution_mm = 0.001: 3,600,000,000 needles on 3600 mm²" in text
    mib = 3_600_000_000 * BYTES_PER_NEEDLE / 2**20
    assert f"about {mib:,.0f} MiB" in text and f"at most {STOCK_MEMORY_LIMIT_MIB} MiB" in text
    assert f"at least {coarsest:.3g} mm" in text
    with pytest.raises(ScenarioError, match=r"\[tool\] x = 0\.0: expected a length > 0 mm"):
        check_stock_memory(3600.0, 0.0, key="[tool] x")
    with pytest.raises(ScenarioError, match=r"resolution_mm = nan: expected a length > 0"):
        check_stock_memory(3600.0, math.nan)
