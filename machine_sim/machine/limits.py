"""The limits file beside a machine model: per-axis limits, servo gains and the pole cone.

``models/trunnion_ac.toml`` is read by `read_limits` through the shared helpers of
`machine_sim._validate`, as scenario files are: a strict pydantic schema (`LimitsFile`), unknown
keys are errors that list the valid keys, and every problem is one `ScenarioError` line naming
the file, the key (``[axes.X] velocity_mm_s``), the value and what was expected.

Units are in the key names (mm, deg, N, N m, s). Ranges: limits and gains finite and > 0,
feed-forward fractions finite and >= 0, the pole half-angle in (0, 45) deg. `read_limits`
converts to the units of `Machine` (mm, rad, N/mm, N m/rad).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from pydantic import AfterValidator, Field

from machine_sim._arrays import MM_PER_M, readonly
from machine_sim._validate import Finite, NonNegative, Positive, Strict, read_toml, validate
from machine_sim.errors import ScenarioError
from machine_sim.machine.friction_params import LinearFriction, RotaryFriction
from machine_sim.machine.servo_schema import ServoSpec

__all__ = [
    "AxesLimits",
    "KinematicsSettings",
    "LimitsFile",
    "LinearAxisLimits",
    "RotaryAxisLimits",
    "read_limits",
]

_DEG = math.pi / 180.0
# Beyond 45 deg the "pole" would swallow ordinary 5-axis work; it is a singularity cone.
_POLE_MAX_DEG = 45.0


def _pole_half_angle(value: float) -> float:
    if not 0.0 < value < _POLE_MAX_DEG:
        raise ValueError(f"expected a half-angle in (0, {_POLE_MAX_DEG:g}) deg")
    return value


PoleHalfAngleDeg = Annotated[Finite, AfterValidator(_pole_half_angle)]


class _AxisLimits(Strict):
    """One ``[axes.<name>]`` table; ``UNITS`` maps each key to (`Machine` field, factor from the
    file's unit to the internal one). The feed-forward fractions (1.0 = 100 %, 0 = off) are the
    same for both kinds of axis; each subclass declares them last, in the file's order."""

    UNITS: ClassVar[dict[str, tuple[str, float]]]

    def in_internal_units(self) -> dict[str, float]:
        """``{Machine field: value}`` in mm, rad, N/mm, N m/rad."""
        return {field: getattr(self, key) * factor for key, (field, factor) in self.UNITS.items()}


class LinearAxisLimits(_AxisLimits):
    """``[axes.X]``, ``[axes.Y]``, ``[axes.Z]``: mm and N."""

    UNITS: ClassVar[dict[str, tuple[str, float]]] = {
        "velocity_mm_s": ("velocity_max", 1.0),
        "acceleration_mm_s2": ("acceleration_max", 1.0),
        "jerk_mm_s3": ("jerk_max", 1.0),
        "kp_N_per_m": ("kp", 1.0 / MM_PER_M),  # -> N/mm
        "kd_N_s_per_m": ("kd", 1.0 / MM_PER_M),  # -> N s/mm
        "ff_velocity": ("ff_velocity", 1.0),
        "ff_acceleration": ("ff_acceleration", 1.0),
    }

    velocity_mm_s: Positive
    acceleration_mm_s2: Positive
    jerk_mm_s3: Positive
    kp_N_per_m: Positive
    kd_N_s_per_m: Positive
    ff_velocity: NonNegative
    ff_acceleration: NonNegative
    # The feed drive's friction (`machine_sim.machine.friction_params`); None: assumed.
    friction: LinearFriction | None = None


class RotaryAxisLimits(_AxisLimits):
    """``[axes.A]``, ``[axes.B]``, ``[axes.C]``: degrees and N m."""

    UNITS: ClassVar[dict[str, tuple[str, float]]] = {
        "velocity_deg_s": ("velocity_max", _DEG),
        "acceleration_deg_s2": ("acceleration_max", _DEG),
        "jerk_deg_s3": ("jerk_max", _DEG),
        "kp_N_m_per_rad": ("kp", 1.0),
        "kd_N_m_s_per_rad": ("kd", 1.0),
        "ff_velocity": ("ff_velocity", 1.0),
        "ff_acceleration": ("ff_acceleration", 1.0),
    }

    velocity_deg_s: Positive
    acceleration_deg_s2: Positive
    jerk_deg_s3: Positive
    kp_N_m_per_rad: Positive
    kd_N_m_s_per_rad: Positive
    ff_velocity: NonNegative
    ff_acceleration: NonNegative
    friction: RotaryFriction | None = None


class AxesLimits(Strict):
    """``[axes]``: one table per machine axis: X, Y, Z and exactly the model's two rotary axes
    (two of A, B, C; `read_limits` checks which)."""

    X: LinearAxisLimits
    Y: LinearAxisLimits
    Z: LinearAxisLimits
    A: RotaryAxisLimits | None = None
    B: RotaryAxisLimits | None = None
    C: RotaryAxisLimits | None = None


class KinematicsSettings(Strict):
    """``[kinematics]``: settings of the inverse kinematics (see ``docs/kinematics.md``)."""

    pole_half_angle_deg: PoleHalfAngleDeg = Field(
        description="cone about the C axis where path IK blends C instead of solving it"
    )


class LimitsFile(Strict):
    """A whole limits file. Travel limits are not here: they are the model's joint ranges."""

    status: str | None = Field(None, description='provenance of the values, e.g. "assumed"')
    # The plant's friction: the axes' LuGre tables, or MuJoCo's frictionloss constraint.
    friction_model: Literal["lugre", "mujoco"] = "lugre"
    axes: AxesLimits
    kinematics: KinematicsSettings
    # The controller's defaults for this machine; a scenario's [servo] overrides them.
    servo: ServoSpec = Field(default_factory=ServoSpec)
    # Named controllers a scenario may start from instead ([servo] preset = "<name>").
    servo_presets: dict[str, ServoSpec] = Field(default_factory=dict)


def read_limits(path: Path, axis_names: Sequence[str]) -> dict[str, Any]:
    """Per-axis limits and gains in internal units, keyed by `Machine` field name.

    Each value is a read-only ``(len(axis_names),)`` array in the order of ``axis_names``; the
    key ``pole_half_angle_rad`` is a float.

    Raises
    ------
    ScenarioError
        The file is missing, unreadable, not TOML, or a key is unknown, missing or out of range.
    """
    limits = validate(LimitsFile, read_toml(path, "machine limits"), str(path))
    given = [name for name in ("A", "B", "C") if getattr(limits.axes, name) is not None]
    wanted = [name for name in axis_names if name in ("A", "B", "C")]
    if given != wanted:
        missing = [f"[axes.{n}]" for n in wanted if n not in given]
        extra = [f"[axes.{n}]" for n in given if n not in wanted]
        said = "; ".join(
            part
            for part in (
                f"missing {', '.join(missing)}" if missing else "",
                f"{', '.join(extra)} is not an axis of the model" if extra else "",
            )
            if part
        )
        raise ScenarioError(
            f"{path}: {said}; expected one table per axis of the model: "
            + ", ".join(f"[axes.{n}]" for n in axis_names)
        )
    rows = [getattr(limits.axes, name).in_internal_units() for name in axis_names]
    result: dict[str, Any] = {field: readonly([row[field] for row in rows]) for field in rows[0]}
    result["pole_half_angle_rad"] = math.radians(limits.kinematics.pole_half_angle_deg)
    result["servo_defaults"] = limits.servo
    result["servo_presets"] = dict(limits.servo_presets)
    result["friction_model"] = limits.friction_model
    result["friction_tables"] = tuple(getattr(limits.axes, name).friction for name in axis_names)
    return result
