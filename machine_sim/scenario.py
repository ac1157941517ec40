"""Scenario files: TOML, strict, units in the key names.

A scenario names a surface, a tool path over it and (for ``machine-sim run``) the machine
that follows it, plus the expectations a CI run checks. Every key is checked: an unknown key,
a value of the wrong type or outside its range is a `ScenarioError` that names the file, the
key, the value found and what was expected. See ``scenarios/*.toml`` for examples and the
README for the full format.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from machine_sim._validate import (
    Finite,
    NonNegative,
    Place,
    Positive,
    Strict,
    Vec3,
    read_toml,
    validate,
)
from machine_sim.errors import FileKeyError, MachineSimError, ScenarioError
from machine_sim.geometry.cutter import Cutter
from machine_sim.geometry.surfaces import PAPER_SURFACES, BezierPatch
from machine_sim.geometry.toolpath import ORDERS, parse_method_label
from machine_sim.machine.servo_schema import ServoSpec

__all__ = [
    "MAX_N",
    "STAGES",
    "ProgramSpec",
    "Scenario",
    "StockSpec",
    "load_scenario",
    "parse_scenario",
    "program_file",
    "program_places",
]

PAPER_METHODS = ["linear CI", "linear MI", "quadratic CI", "quadratic MI"]
MAX_N = 200
"""Largest grid n: (n + 1)² precision poses and n² pieces a direction; n = 200 already takes
minutes on the machine, and the paper's convergence is measured well below it."""
GridN = Annotated[int, Field(ge=1, le=MAX_N)]
# A patch's control points, (nv+1) rows of (nu+1) points of 3 (cartesian) or 4 (homogeneous),
# each coordinate within ±1 km (times [surface] scale <= 1e4 still far from overflow).
Grid = list[list[list[Annotated[float, Field(ge=-1e6, le=1e6, allow_inf_nan=False)]]]]
# A scale factor of the machine file's limits: beyond 1/100 or 100 the limits no longer describe
# the same machine (and 1e-12 would plan a cycle of centuries).
LimitScale = Annotated[float, Field(ge=0.01, le=100.0, allow_inf_nan=False)]


def _grid_shape(grid: Grid, coords: int, key: str) -> None:
    """A rectangular (rows × points × coords) grid of at least 2 × 2 points, or ValueError."""
    rows = len(grid)
    lengths = [len(r) for r in grid]
    for i, length in enumerate(lengths):
        if length != lengths[0]:
            raise ValueError(
                f"expected a rectangular grid: row {i} has {length} points, row 0 has "
                f"{lengths[0]} (a row runs along u, successive rows step in v)"
            )
    if rows < 2 or min(lengths, default=0) < 2:
        raise ValueError(
            f"expected a grid of at least 2 rows of 2 points; found {rows} row(s) of "
            f"{lengths[0] if lengths else 0} point(s)"
        )
    for i, row in enumerate(grid):
        for j, point in enumerate(row):
            if len(point) != coords:
                what = "[x, y, z]" if coords == 3 else "[X, Y, Z, W]"
                raise ValueError(f"expected {what} at {key}[{i}][{j}]; found {len(point)} numbers")


class SurfaceSpec(Strict):
    """``[surface]``: one of ``paper``, ``control_points_mm`` or ``control_points_h``."""

    paper: Literal["biquadratic", "bicubic"] | None = None
    control_points_mm: Grid | None = None
    control_points_h: Grid | None = None
    scale: Positive = Field(1.0, le=1e4, description="uniform scale of the control points")
    clamp: bool = Field(False, description="nearest points on the trimmed patch only")

    @field_validator("control_points_mm")
    @classmethod
    def _cartesian_grid(cls, grid: Grid | None) -> Grid | None:
        if grid is not None:
            _grid_shape(grid, 3, "control_points_mm")
        return grid

    @field_validator("control_points_h")
    @classmethod
    def _homogeneous_grid(cls, grid: Grid | None) -> Grid | None:
        if grid is None:
            return grid
        _grid_shape(grid, 4, "control_points_h")
        weights = np.array([[pt[3] for pt in row] for row in grid])
        if np.any(weights < 0):
            i, j = (int(k) for k in np.argwhere(weights < 0)[0])
            raise ValueError(
                f"weight W = {weights[i, j]:g} at [{i}][{j}]: expected W >= 0 (W = 0 is a point "
                "at infinity, as in the paper's Table 3)"
            )
        if not np.any(weights):
            raise ValueError("every weight W is 0: expected at least one W > 0")
        return grid

    @model_validator(mode="after")
    def _exactly_one(self) -> SurfaceSpec:
        given = [
            k
            for k in ("paper", "control_points_mm", "control_points_h")
            if getattr(self, k) is not None
        ]
        if len(given) != 1:
            raise ValueError(
                "expected exactly one of paper, control_points_mm, control_points_h; found "
                + (", ".join(given) if given else "none")
            )
        return self

    def build(self) -> BezierPatch:
        name: str
        if self.paper is not None:
            h = PAPER_SURFACES[self.paper].to_homogeneous()
            name = self.paper
        elif self.control_points_mm is not None:
            h = BezierPatch.from_cartesian(np.array(self.control_points_mm)).to_homogeneous()
            name = "control_points_mm"
        else:
            h = BezierPatch.from_homogeneous(np.array(self.control_points_h)).to_homogeneous()
            name = "control_points_h"
        h[..., :3] *= self.scale
        return BezierPatch.from_homogeneous(h, name=name)


class ToolpathSpec(Strict):
    """``[toolpath]``: the grid, the interpolation method and how errors are sampled."""

    n: GridN = 5
    method: Literal["ci", "mi", "spline", "blend", "axis"] = "mi"
    order: int = Field(2, ge=2, le=5, validate_default=True)
    direction: Literal["u", "v", "both"] = "both"
    quadratic_control: Literal["additive", "solved"] = "additive"
    samples: Literal["paper", "dense"] = "paper"
    # The tool axis inclined from the normal along the motion (lead) and across it (tilt); the
    # paper's poses are 0 and 0. Beyond 60° a flat-end tool no longer cuts with its end.
    lead_deg: Finite = Field(0.0, ge=-60.0, le=60.0)
    tilt_deg: Finite = Field(0.0, ge=-60.0, le=60.0)
    # What the precision poses put on the surface: the cutter's contact point ("cutter", the
    # tip offset by the [tool]'s shape: docs/cutter_contact.md) or the tip itself ("tip", the
    # paper's). Default "cutter" with a [tool], "tip" without.
    contact: Literal["cutter", "tip"] | None = None
    # The lines: the paper's isoparametric grid of n, or a finishing raster at a constant
    # step-over (machine_sim/geometry/raster.py).
    pattern: Literal["grid", "raster"] = "grid"
    # The raster's distance between passes and between poses along a pass, in arc length on
    # the surface; 1 µm to 100 mm.
    stepover_mm: Annotated[float, Field(ge=1e-3, le=100.0, allow_inf_nan=False)] | None = None
    pose_spacing_mm: Annotated[float, Field(ge=1e-3, le=100.0, allow_inf_nan=False)] | None = None
    poses_per_line: Annotated[int, Field(ge=2, le=MAX_N + 1)] | None = None
    raster: Literal["zigzag", "oneway"] = "zigzag"
    raster_direction: Literal["u", "v"] = "u"

    @model_validator(mode="after")
    def _raster_keys(self) -> ToolpathSpec:
        raster_keys = ("stepover_mm", "pose_spacing_mm", "poses_per_line")
        if self.pattern == "grid":
            # A key counts as given where it is set to other than its default: a whole dump
            # of a scenario (a sweep's case) sets every key, to its default.
            fields = type(self).model_fields
            given = [k for k in (*raster_keys, "raster", "raster_direction")
                     if k in self.model_fields_set
                     and getattr(self, k) != fields[k].default]  # fmt: skip
            if given:
                raise ValueError(
                    f'{", ".join(given)}: a raster\'s keys; expected pattern = "raster" '
                    '(pattern = "grid" is the paper\'s lines of n)'
                )
            return self
        if self.stepover_mm is None:
            raise ValueError('pattern = "raster" needs stepover_mm (the distance between passes)')
        if (self.pose_spacing_mm is None) == (self.poses_per_line is None):
            raise ValueError(
                'pattern = "raster" needs exactly one of pose_spacing_mm (arc length between '
                "poses) and poses_per_line"
            )
        if "n" in self.model_fields_set or "direction" in self.model_fields_set:
            raise ValueError(
                'pattern = "raster": n and direction are the grid\'s; the raster takes '
                "stepover_mm, pose_spacing_mm or poses_per_line and raster_direction"
            )
        return self

    @field_validator("order")
    @classmethod
    def _order_for_method(cls, order: int, info: Any) -> int:
        method = info.data.get("method", "mi")
        if method == "spline" and order == 2:
            return 4  # the default order (or a base's linear one): the spline is a cubic
        valid = ORDERS.get(method, (2,))
        if order not in valid:
            raise ValueError(f"expected one of {valid} for method {method!r}")
        return order


def _paper_n() -> list[int]:
    return [5, 10]


def _paper_methods() -> list[str]:
    return list(PAPER_METHODS)


class TableSpec(Strict):
    """``[table]``: what ``machine-sim table`` computes for this scenario."""

    n: list[GridN] = Field(default_factory=_paper_n, min_length=1, max_length=50)
    methods: list[str] = Field(default_factory=_paper_methods, min_length=1)

    @field_validator("methods")
    @classmethod
    def _known_methods(cls, labels: list[str]) -> list[str]:
        for label in labels:
            base = label.removesuffix(" (eq. 20)")
            try:
                parse_method_label(base)
            except ScenarioError as exc:
                raise ValueError(str(exc)) from None
        return labels


class Cell(Strict):
    """``[[expect.cell]]``: one row of the paper's Tables 4 and 6."""

    method: str
    n: GridN
    max_neg_mm: NonNegative
    max_pos_mm: NonNegative
    range_mm: NonNegative


# A threshold of [expect]: finite and > 0 (a bound nobody can meet or miss is no expectation).
Threshold = Annotated[float, Field(gt=0, allow_inf_nan=False)]
LowerBound = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class MachineExpect(Strict):
    """The thresholds of ``[expect]``; alone, ``[expect.machine.<model>]``: any of them, for
    one model."""

    max_interpolation_error_mm: Threshold | None = None
    max_jerk_error_mm: Threshold | None = None
    max_servo_error_mm: Threshold | None = None
    max_total_error_mm: Threshold | None = None
    max_orientation_error_deg: Threshold | None = None
    max_cycle_time_s: Threshold | None = None
    # The cutting time over the time at the programmed feed alone: what the schedule costs.
    max_schedule_slowdown: Annotated[float, Field(ge=1.0, allow_inf_nan=False)] | None = None
    # The commanded path's largest ratio to a velocity, acceleration or jerk limit.
    max_command_limit_ratio: Threshold | None = None
    min_jerk_error_mm: LowerBound | None = None
    # A program's own measures: the commanded tip against the programmed path, and the tool
    # axis against the programmed axes.
    max_chord_error_mm: Threshold | None = None
    min_chord_error_mm: LowerBound | None = None
    max_axis_deviation_deg: Threshold | None = None
    min_interpolation_error_mm: LowerBound | None = None
    # The circular test's figures ([circular_test]), the worse of the two directions.
    max_circular_deviation_mm: Threshold | None = None
    max_radius_deviation_mm: Threshold | None = None
    max_reversal_spike_mm: Threshold | None = None
    # The R-test's ([r_test]): the largest |deviation| of the tip, any sweep and direction.
    max_r_test_deviation_mm: Threshold | None = None
    # The cone frustum's ([cone_frustum]): the flank's largest |deviation| from the cone.
    max_cone_deviation_mm: Threshold | None = None
    # The machined surface's ([tool] and [stock]; the last of [stock] stages, normally "sim"):
    # the deepest gouge below the design surface, the most material left on the cut part,
    # and the highest scallop between passes.
    max_gouge_mm: Threshold | None = None
    max_excess_mm: Threshold | None = None
    max_scallop_mm: Threshold | None = None


class ExpectSpec(MachineExpect):
    """``[expect]``: thresholds that decide the exit code (0 hold, 1 one fails)."""

    cell: list[Cell] = Field(default_factory=list)
    cell_rtol: NonNegative = Field(0.002, le=1.0, description="relative tolerance of a cell")
    cell_atol_mm: NonNegative = Field(1e-6, le=1.0, description="absolute tolerance of a cell")
    # [expect.machine.<model>]: thresholds that replace the ones above when the scenario runs on
    # that model (``--machine``, a sweep over machine.model): one part, each machine's bounds.
    machine: dict[str, MachineExpect] = Field(default_factory=dict)

    def for_machine(self, name: str) -> ExpectSpec:
        """These expectations with ``[expect.machine.<name>]``'s thresholds in place."""
        override = self.machine.get(name)
        if override is None:
            return self
        return self.model_copy(update={k: getattr(override, k) for k in override.model_fields_set})


class LimitsSpec(Strict):
    """``[machine.limits]``: scale the machine file's limits (1 = as given, 0.01 to 100)."""

    velocity_scale: LimitScale = 1.0
    acceleration_scale: LimitScale = 1.0
    jerk_scale: LimitScale = 1.0


def _zero3() -> list[float]:
    return [0.0, 0.0, 0.0]


class MachineSpec(Strict):
    """``[machine]``: the machine, the feed and where the part sits on the table."""

    model: str = Field("trunnion_ac", min_length=1)
    # 1 mm/min is the slowest feed a controller's F word takes in practice; 120 m/min is beyond
    # the fastest high-speed spindles' feed axes.
    feed_mm_min: Positive = Field(3000.0, ge=1.0, le=120_000)
    # A CNC position loop runs at 0.5-20 kHz; below 50 Hz it is no servo.
    servo_rate_hz: Positive = Field(1000.0, ge=50.0, le=20_000)
    feed_scheduling: bool = True
    corner_tolerance_mm: Positive = Field(
        0.02, le=10.0, description="deviation allowed at the C0/C1 joints between pieces"
    )
    # The tool axis's allowance at a blended corner ([toolpath] method = "blend"), degrees.
    corner_axis_tolerance_deg: Positive = Field(0.5, le=10.0)
    link: Literal["retract", "separate"] = "retract"
    # A retract beyond 1 m leaves every machine's Z travel.
    retract_mm: NonNegative = Field(5.0, le=1000.0)
    part_offset_mm: Vec3 = Field(default_factory=_zero3)
    # [machine.part_offset_by_model_mm] <model> = [x, y, z]: where the part sits on that model
    # instead (machines differ in travel: one scenario, each machine's setup).
    part_offset_by_model_mm: dict[str, Vec3] = Field(default_factory=dict)
    # The tool's length, gauge line to tip; default the model's own tool. 1 mm to 1 m.
    tool_length_mm: Annotated[float, Field(ge=1.0, le=1000.0, allow_inf_nan=False)] | None = None
    # The part turned about the workpiece frame's X, then Y, then Z axis (before the offset):
    # a setup on a fixture at an angle.
    part_rotation_deg: Annotated[
        list[Annotated[float, Field(ge=-360.0, le=360.0, allow_inf_nan=False)]],
        Field(min_length=3, max_length=3),
    ] = Field(default_factory=_zero3)
    # Inside the pole cone of this half-angle the tool axis may deviate from the commanded one
    # by at most this much, so that C moves smoothly and slowly; default the machine file's.
    pole_tolerance_deg: Annotated[float, Field(gt=0.0, lt=45.0, allow_inf_nan=False)] | None = None
    feed_planner: Literal["optimal", "heuristic"] = "optimal"
    limits: LimitsSpec = Field(default_factory=LimitsSpec)
    # A controller's velocity, acceleration and jerk limits laid over the model's: a LinuxCNC
    # .ini or a .toml of [axes.<axis>] (machine_sim/machine/controller_limits.py), relative to
    # the scenario. machine-sim run --limits FILE sets it.
    limits_file: str | None = Field(None, min_length=1)


class MotionSpec(Strict):
    """``[motion]``: a §4 motion instead of a surface: poses in the paper's G4 notation."""

    poses: list[str] = Field(min_length=1, max_length=8)
    kind: Literal["slerp", "de_casteljau", "composed"] = "slerp"
    scale: Positive = Field(1.0, le=1e4, description="mm per unit of the poses' translations")
    origin_mm: Vec3 = Field(default_factory=_zero3)


def _no_offsets() -> dict[str, list[float]]:
    return {}


def _no_tools() -> dict[str, float | ToolTableEntry]:
    return {}


class ToolTableEntry(Strict):
    """A G-code tool of ``[program] tool_table_mm`` with its cutter: ``length_mm`` (for G43 H,
    relative to the machine model's tool, as a bare number is), ``diameter_mm``,
    ``corner_radius_mm`` (0: a flat end, the default; D/2: a ball; between: a bull nose) and
    ``flute_length_mm`` (default 3 D)."""

    length_mm: NonNegative
    diameter_mm: Positive = Field(ge=0.1, le=100.0)
    corner_radius_mm: NonNegative = 0.0
    flute_length_mm: Positive | None = Field(None, le=1000.0)

    @model_validator(mode="after")
    def _sizes(self) -> ToolTableEntry:
        self.cutter()
        return self

    def cutter(self) -> Cutter:
        """The tool's cutter (shape from the corner radius); ValueError naming the key."""
        d, r = self.diameter_mm, self.corner_radius_mm
        shape = "flat" if r == 0.0 else "ball" if abs(r - d / 2.0) <= 1e-9 * d else "bull"
        try:
            return Cutter.of(shape, d, r if shape == "bull" else None, self.flute_length_mm)
        except ScenarioError as exc:
            raise ValueError(exc.message) from None


# A machine's five axis values (mm, deg), each within ±PLACE_MM (deg: ±27 turns).
AxisValues = Annotated[list[Place], Field(min_length=5, max_length=5)]
_WORK_OFFSETS = ("G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3")


class ProgramSpec(Strict):
    """``[program]``: a G-code or APT CL program instead of (or beside) a ``[surface]``."""

    path: str = Field(min_length=1, description="the program file, relative to the scenario")
    format: Literal["ngc", "apt"] | None = None  # default: by the file's suffix
    mode: Literal["axis", "tcp", "vector", "mi"] = "tcp"
    order: int = Field(2, ge=2, le=5, validate_default=True)
    dialect: Literal["linuxcnc", "conventional"] = "linuxcnc"
    tcp_at_start: bool = False
    # Mode mi of order 2: blend the corners between slerped moves within [machine]
    # corner_tolerance_mm and corner_axis_tolerance_deg (machine_sim/geometry/corner_blend.py).
    blend_corners: bool = False
    # Every mode: blend the corners between straight feed moves within this deviation from the
    # programmed corner (mm; LinuxCNC's G64 P), the tool axis within path_axis_tolerance_deg,
    # where the program gives no G64 P of its own (machine_sim/programs/mode_blend.py).
    # Default None: the corners are exact stops unless the program blends them.
    path_tolerance_mm: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] | None = None
    path_axis_tolerance_deg: Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False)] = 0.5
    # Every corner an exact stop whatever the program's G64 says (as under G61.1 throughout):
    # the baseline a blended run is compared with.
    exact_stops: bool = False
    # A corner whose blend within the tolerance the planner would run slower than its stop
    # (a tight 90° corner of short moves: a zigzag raster's row end) keeps the stop
    # (machine_sim/programs/blend_cost.py); false blends every corner the tolerance allows,
    # as LinuxCNC's planner does.
    stop_slow_blends: bool = True
    work_offsets_mm: dict[str, Vec3] = Field(default_factory=_no_offsets)
    # G28 / G30's stored positions, { G28 = [x, y, z, a, c], G30 = [...] }: the machine's axis
    # values in machine coordinates (mm, then deg, in the machine's axis order), as LinuxCNC
    # keeps them in parameters 5161-5166 (G28: X Y Z A B C) and 5181-5186 (G30) (LinuxCNC
    # G-code reference, "G28, G28.1", "G30, G30.1"; "Numbered Parameters"), without the axis
    # the machine does not have. Default: the machine zero, as those parameters are before
    # any G28.1 / G30.1.
    reference_positions: dict[str, AxisValues] = Field(default_factory=_no_offsets)
    # Tool number -> its length (mm), or a table with its cutter too (`ToolTableEntry`).
    tool_table_mm: dict[str, NonNegative | ToolTableEntry] = Field(default_factory=_no_tools)

    @field_validator("order")
    @classmethod
    def _order_for_mode(cls, order: int, info: Any) -> int:
        mode = info.data.get("mode", "tcp")
        if mode != "mi" and order != 2:
            raise ValueError(f"expected 2 for mode {mode!r} (orders 3 to 5 are MI's)")
        return order

    @field_validator("work_offsets_mm")
    @classmethod
    def _known_offsets(cls, offsets: dict[str, list[float]]) -> dict[str, list[float]]:
        unknown = sorted(set(offsets) - set(_WORK_OFFSETS))
        if unknown:
            raise ValueError(f"expected keys among {', '.join(_WORK_OFFSETS)}; found {unknown}")
        return offsets

    @field_validator("reference_positions")
    @classmethod
    def _g28_g30(cls, positions: dict[str, list[float]]) -> dict[str, list[float]]:
        unknown = sorted(set(positions) - {"G28", "G30"})
        if unknown:
            raise ValueError(f"expected keys G28 and G30; found {unknown}")
        return positions

    @field_validator("tool_table_mm")
    @classmethod
    def _tool_numbers(
        cls, table: dict[str, float | ToolTableEntry]
    ) -> dict[str, float | ToolTableEntry]:
        bad = [k for k in table if not (k.isdigit() and 0 < int(k) < 10_000)]
        if bad:
            raise ValueError(f"expected tool numbers 1 to 9999 as keys; found {bad}")
        return table

    def tool_lengths_mm(self) -> dict[int, float]:
        """Tool number -> length (mm) of the tool table, for G43 H."""
        return {
            int(k): v.length_mm if isinstance(v, ToolTableEntry) else float(v)
            for k, v in self.tool_table_mm.items()
        }

    def tool_cutters(self) -> dict[int, Cutter]:
        """Tool number -> cutter, for the tools the table gives a diameter."""
        return {
            int(k): v.cutter()
            for k, v in self.tool_table_mm.items()
            if isinstance(v, ToolTableEntry)
        }


class CircularTestSpec(Strict):
    """``[circular_test]``: measure the run as the ISO 230-4 circular test (a ballbar) would:
    the simulated tip's radius about ``centre_mm`` in ``plane`` (`evaluate.circular_test`)."""

    plane: Literal["XY", "YZ", "ZX"] = "XY"
    centre_mm: Vec3
    # A ballbar's length is 50 to 600 mm; smaller circles are run with a short bar or a grid.
    radius_mm: Positive = Field(le=1000.0)
    feed_mm_min: Positive = Field(le=120_000, description="the programmed feed on the circle")
    magnification: NonNegative = Field(
        0.0, description="polar plot: deviation scale (0: fit the largest to 20 % of R)"
    )


class RTestSpec(Strict):
    """``[r_test]``: measure the run as the R-test of ISO 10791-6: the simulated tip against
    the point it is held at while the rotary axes sweep (`evaluate.r_test`)."""

    point_mm: Vec3 = Field(description="the sphere's centre in the workpiece frame")


class ConeFrustumSpec(Strict):
    """``[cone_frustum]``: measure the run as the cone frustum test (NAS 979): the simulated
    tool's flank against the ideal cone (`evaluate.cone_frustum`)."""

    centre_mm: Vec3 = Field(description="on the cone's axis (the workpiece's z), at the base")
    half_angle_deg: float = Field(gt=0.0, lt=90.0, allow_inf_nan=False)
    base_radius_mm: Positive = Field(le=1000.0)
    tool_radius_mm: NonNegative = Field(le=100.0)
    flank_length_mm: NonNegative = Field(20.0, le=500.0, description="up the tool from the tip")


Stage = Literal["cmd", "ref", "sim"]


def _sim_only() -> list[Stage]:
    return ["sim"]


STAGES: tuple[str, ...] = ("cmd", "ref", "sim")
"""The tool poses a cut can sweep, in the pipeline's order: commanded, ruckig's references and
the simulated machine's (the same names as `evaluate.results.SIGNALS`)."""


class StockSpec(Strict):
    """``[stock]``: the material the cutter removes (`machine_sim.evaluate.cut`).

    The stock is the design surface raised by ``allowance_mm``, measured by needles along the
    design normals (point-vector / N-buffer) spaced ``resolution_mm`` apart on the surface."""

    # 0.05 mm: a fifth of a 0.25 mm finishing scallop, and the benchmark's figure (issue 22).
    # A 60 x 60 mm part then has 1.44 M needles (about 90 MB); CI scenarios use 0.2-0.5 mm.
    # Below 1 µm the needles of even a 1 mm² part pass the memory check's bound.
    resolution_mm: Positive = Field(0.05, ge=0.001, le=10.0)
    # The finishing allowance: the stock's top above the design surface. A needle the cutter
    # never comes within this of is "uncut"; a scallop higher than it reads as uncut.
    allowance_mm: Positive = Field(0.5, le=100.0)
    # How deep below the design surface a gouge is still measured (deeper reads as this).
    below_mm: Positive = Field(1.0, le=100.0)
    # Which tool poses to sweep: the machined part is "sim"; all three split the surface error
    # into interpolation (cmd), jerk limit (ref - cmd) and servo (sim - ref).
    stages: list[Stage] = Field(default_factory=_sim_only, min_length=1, max_length=3)
    # false: no cut even with a [tool] (the point errors alone, faster).
    cut: bool = True

    @field_validator("stages")
    @classmethod
    def _stages_once(cls, stages: list[str]) -> list[str]:
        if len(set(stages)) != len(stages):
            raise ValueError(f"expected each of {', '.join(STAGES)} at most once")
        return [s for s in STAGES if s in stages]


class ToolSpec(Strict):
    """``[tool]``: the cutter (`machine_sim.geometry.cutter.Cutter`): ``shape``, its diameter,
    the corner radius of a bull-nose (a ball's is D/2, a flat end's 0) and its flute length
    (default 3 D)."""

    shape: Literal["ball", "flat", "bull"]
    # 0.1 mm micro end mills to 100 mm face mills.
    diameter_mm: Positive = Field(ge=0.1, le=100.0)
    corner_radius_mm: NonNegative | None = None
    flute_length_mm: Positive | None = Field(None, le=1000.0)

    @model_validator(mode="after")
    def _sizes(self) -> ToolSpec:
        self.cutter()
        return self

    def cutter(self) -> Cutter:
        """The cutter; its checks (`Cutter.of`) raise ValueError naming the key."""
        try:
            return Cutter.of(
                self.shape, self.diameter_mm, self.corner_radius_mm, self.flute_length_mm
            )
        except ScenarioError as exc:
            raise ValueError(exc.message) from None


class Scenario(Strict):
    """A whole scenario file: a ``[surface]`` with a ``[toolpath]`` over it, or a ``[motion]``."""

    name: str = ""
    description: str = ""
    surface: SurfaceSpec | None = None
    motion: MotionSpec | None = None
    program: ProgramSpec | None = None
    toolpath: ToolpathSpec = Field(default_factory=ToolpathSpec)
    table: TableSpec = Field(default_factory=TableSpec)
    machine: MachineSpec = Field(default_factory=MachineSpec)
    expect: ExpectSpec = Field(default_factory=ExpectSpec)
    circular_test: CircularTestSpec | None = None
    r_test: RTestSpec | None = None
    cone_frustum: ConeFrustumSpec | None = None
    servo: ServoSpec = Field(default_factory=ServoSpec)
    stock: StockSpec = Field(default_factory=StockSpec)
    tool: ToolSpec | None = None
    path: str = Field("", exclude=True)

    def cutter(self) -> Cutter | None:
        """The ``[tool]``'s cutter, or None without one."""
        return None if self.tool is None else self.tool.cutter()

    @property
    def contact(self) -> Literal["cutter", "tip"]:
        """``[toolpath] contact``, its default "cutter" with a ``[tool]``, "tip" without."""
        if self.toolpath.contact is not None:
            return self.toolpath.contact
        return "tip" if self.tool is None else "cutter"


def _check_cells(scenario: Scenario, where: str) -> None:
    """Every ``[[expect.cell]]`` names a method and n that ``[table]`` computes."""
    for k, cell in enumerate(scenario.expect.cell):
        try:
            parse_method_label(cell.method.removesuffix(" (eq. 20)"))
        except ScenarioError as exc:
            raise ScenarioError(f"[[expect.cell]] {k} method: {exc}", context=(where,)) from None
        if cell.method not in scenario.table.methods or cell.n not in scenario.table.n:
            raise ScenarioError(
                f"[[expect.cell]] {k} (method = {cell.method!r}, n = {cell.n}) is not "
                f"computed: [table] has n = {scenario.table.n} and methods = "
                f"{scenario.table.methods}; an expectation nobody checks is an error",
                context=(where,),
            )


def program_file(program: ProgramSpec, where: str) -> Path:
    """The ``[program] path``, relative to the scenario file."""
    p = Path(program.path)
    return p if p.is_absolute() else Path(where).parent / p


def program_places(program: ProgramSpec, where: str) -> tuple[str, ...]:
    """Where an error in the program file is said to be, each file named once: the program
    alone when it is run directly (the scenario ``where`` is the program file itself:
    ``x.ngc: line 3: ...``), else the scenario and its key (``s.toml: [program] path =
    'x.ngc': line 3: ...``)."""
    if program_file(program, where).resolve() == Path(where).resolve():
        return (where,)
    return (where, f"[program] path = {program.path!r}")


def _check_program_file(program: ProgramSpec, where: str) -> None:
    path = program_file(program, where)
    if not path.is_file():
        why = "is a directory" if path.is_dir() else "no such file"
        raise FileKeyError(where, "[program] path", program.path, f"a program file ({path}: {why})")


def _check_contact(scenario: Scenario, where: str) -> None:
    """``contact = "cutter"`` needs a ``[tool]`` and a tool path over a ``[surface]``: a
    program's moves are already cutter locations (CL data), never offset again."""
    contact = scenario.toolpath.contact
    if contact == "cutter" and scenario.tool is None:
        raise FileKeyError(
            where, "[toolpath] contact", contact, 'a [tool] to offset by, or contact = "tip"'
        )
    if contact is not None and scenario.program is not None:
        raise FileKeyError(
            where, "[toolpath] contact", contact,
            "no contact with a [program]: its moves are cutter locations already (CL data)",
        )  # fmt: skip
    if scenario.toolpath.pattern == "raster" and scenario.surface is None:
        raise FileKeyError(
            where, "[toolpath] pattern", "raster", "a [surface] to raster (a program has its own)"
        )


def parse_scenario(data: dict[str, Any], where: str = "<scenario>") -> Scenario:
    """Validate a scenario given as a dict (as read from TOML)."""
    scenario = validate(Scenario, data, where, path=where)
    given = [k for k in ("surface", "motion", "program") if getattr(scenario, k) is not None]
    if given not in (["surface"], ["motion"], ["program"], ["surface", "program"]):
        raise ScenarioError(
            "needs exactly one of [surface] (a tool path over a patch), [motion] (a §4 motion "
            "given by its poses) or [program] (a G-code or APT file; a [surface] beside it is "
            f"its design surface); found {', '.join(f'[{k}]' for k in given) or 'none'}",
            context=(where,),
        )
    _check_contact(scenario, where)
    if scenario.program is not None:
        _check_program_file(scenario.program, where)
    if scenario.motion is not None:
        from machine_sim.geometry.paper_motions import build_motion  # noqa: PLC0415

        mo = scenario.motion
        build_motion(mo.poses, mo.kind, mo.scale, mo.origin_mm, where)
        return scenario
    if scenario.surface is None:
        return scenario  # a program alone
    try:
        scenario.surface.build()
    except MachineSimError as exc:  # a SurfaceError from the patch checks
        raise exc.locate(where, "[surface]") from None
    _check_cells(scenario, where)
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; every problem is a `ScenarioError` naming the file."""
    p = Path(path)
    scenario = parse_scenario(read_toml(p, "scenario"), where=str(p))
    if not scenario.name:
        scenario = scenario.model_copy(update={"name": p.stem})
    return scenario
