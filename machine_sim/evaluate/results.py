"""The finished results of one scenario run: what the report and the recorder read.

Every array is sampled at the servo period on one timeline. Positions are in the workpiece
frame in mm; axis values in mm and rad (X, Y, Z, A, C). The three axis-level signals are:

* ``cmd``: the commanded axis path (inverse kinematics of the timed, interpolated tool path);
* ``ref``: ruckig's jerk-limited references that the servos are asked to follow;
* ``sim``: the axis values the MuJoCo servo simulation actually reached.

Samples where the tool is not cutting (link moves between passes) have ``cutting = False``;
error statistics use cutting samples only.

The types are values: frozen, with read-only arrays (C-contiguous; float64, except ``cutting``
as bool and ``pass_index`` in its own integer type). An array the caller passes in is frozen in
place if it owns its data, and copied if it is a view of a writable one, so a result can never
change behind its reader's back. ``errors`` and ``report`` are read-only mappings
(`types.MappingProxyType`); ``report`` holds plain JSON data (nested dicts, lists, numbers)
whose nested values are not frozen: copy it (``dict(result.report)``) to extend it. A new
result with another report is ``dataclasses.replace(result, report=...)``. Equality is
identity (``eq=False``): comparing arrays field by field has no single truth value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from machine_sim._arrays import freeze_fields, readonly
from machine_sim.errors import MachineSimError
from machine_sim.geometry.surfaces import BezierPatch

if TYPE_CHECKING:
    from machine_sim.evaluate.cut import CutResult

__all__ = ["AXIS_FIELDS", "SIGNALS", "AxisSignal", "RunResult", "ToolSignal"]

SIGNALS: tuple[str, ...] = ("cmd", "ref", "sim")
"""Commanded, jerk-limited reference (ruckig) and simulated signals."""

AXIS_FIELDS: tuple[str, ...] = ("q", "qd", "qdd", "jerk")
"""The `AxisSignal` fields: position, velocity, acceleration and jerk."""


@dataclass(frozen=True, eq=False)
class AxisSignal:
    """Axis position, velocity, acceleration and jerk, each ``(N, 5)`` (mm, rad, per s^k)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        freeze_fields(self, AXIS_FIELDS)


@dataclass(frozen=True, eq=False)
class ToolSignal:
    """Tool tip ``(N, 3)`` mm and unit tool axis ``(N, 3)`` in the workpiece frame."""

    tip_mm: np.ndarray
    tool_axis: np.ndarray

    def __post_init__(self) -> None:
        freeze_fields(self, ("tip_mm", "tool_axis"))


@dataclass(frozen=True, eq=False)
class RunResult:
    """Everything one run computed. ``errors`` holds the per-sample error series (mm, deg)."""

    scenario: str
    method: str  # the paper's name, e.g. "linear MI"
    dt_s: float
    t_s: np.ndarray  # (N,)
    cutting: np.ndarray  # (N,) bool
    pass_index: np.ndarray  # (N,) int, −1 on link moves
    surface: BezierPatch | None  # None for a §4 motion, which has no design surface
    precision_poses: np.ndarray  # (P, 4, 4) tool frames in the workpiece frame
    tool_cmd: ToolSignal
    tool_ref: ToolSignal  # forward kinematics of the references
    tool_sim: ToolSignal  # measured from the model's sites
    axes_cmd: AxisSignal
    axes_ref: AxisSignal
    axes_sim: AxisSignal
    errors: Mapping[str, np.ndarray]  # e_interp_mm, e_jerk_mm, e_servo_mm, e_total_mm, ...
    report: Mapping[str, object] = field(default_factory=dict)
    model_path: str = ""
    # The machine's axis names in the order of every (N, 5) array, and the tool length (mm) the
    # run used ([machine] tool_length_mm or the model's own).
    axis_names: tuple[str, ...] = ("X", "Y", "Z", "A", "C")
    tool_length_mm: float | None = None
    # The feed schedule per sample: feed_mm_s (tip speed), limit_ratio (largest ratio of the
    # command to a limit), binding_axis and binding_kind (-1 on link moves); see control.feed.
    schedule: Mapping[str, np.ndarray] = field(default_factory=dict)
    # The drives per sample (N, 5): the force or torque delivered as a fraction of the drive's
    # peak (signed; ±1 where it saturated), and whether the servo asked for more.
    drive_effort: np.ndarray | None = None
    saturated: np.ndarray | None = None
    # The velocity the controller acted on (N, 5), mm/s and rad/s: its estimate from the
    # encoder (the simulated velocity itself for exact sensing).
    velocity_sensed: np.ndarray | None = None
    # The machined surface (`evaluate.cut`): with a [tool] on a design surface, else None.
    cut: CutResult | None = None

    def __post_init__(self) -> None:
        freeze_fields(self, ("t_s", "precision_poses"))
        if self.drive_effort is not None:
            freeze_fields(self, ("drive_effort",))
        if self.saturated is not None:
            freeze_fields(self, ("saturated",), bool)
        if self.velocity_sensed is not None:
            freeze_fields(self, ("velocity_sensed",))
        freeze_fields(self, ("cutting",), bool)
        freeze_fields(self, ("pass_index",), None)  # keeps the integer type
        errors = MappingProxyType({str(k): readonly(v) for k, v in self.errors.items()})
        object.__setattr__(self, "errors", errors)
        object.__setattr__(self, "report", MappingProxyType(dict(self.report)))
        schedule = {str(k): readonly(v, None) for k, v in self.schedule.items()}
        object.__setattr__(self, "schedule", MappingProxyType(schedule))

    def check_shapes(self) -> int:
        """The sample count N, after checking that every per-sample array has N rows.

        Raises
        ------
        MachineSimError
            ``t_s`` is not 1-D or not finite, or an array's shape is not the expected one;
            the message names the first such array, its shape and the expected one.
        """
        t_s = self.t_s
        if t_s.ndim != 1:
            raise MachineSimError(f"result.t_s has shape {t_s.shape}: expected (N,)")
        if not np.all(np.isfinite(t_s)):
            raise MachineSimError("result.t_s has non-finite times: expected finite seconds")
        n = len(t_s)
        expected: list[tuple[str, np.ndarray, tuple[int, ...]]] = [
            ("cutting", self.cutting, (n,)),
            ("pass_index", self.pass_index, (n,)),
        ]
        for signal in SIGNALS:
            tool: ToolSignal = getattr(self, f"tool_{signal}")
            expected += [(f"tool_{signal}.tip_mm", tool.tip_mm, (n, 3))]
            expected += [(f"tool_{signal}.tool_axis", tool.tool_axis, (n, 3))]
            axes: AxisSignal = getattr(self, f"axes_{signal}")
            for name in AXIS_FIELDS:
                expected += [(f"axes_{signal}.{name}", getattr(axes, name), (n, 5))]
        expected += [(f"errors[{key!r}]", value, (n,)) for key, value in self.errors.items()]
        expected += [(f"schedule[{k!r}]", value, (n,)) for k, value in self.schedule.items()]
        for name, value, shape in expected:
            if value.shape != shape:
                raise MachineSimError(
                    f"result.{name} has shape {value.shape}: expected {shape} "
                    f"(N = {n} samples of t_s)"
                )
        poses = self.precision_poses.shape
        if len(poses) != 3 or poses[1:] != (4, 4):
            raise MachineSimError(f"result.precision_poses has shape {poses}: expected (P, 4, 4)")
        return n
