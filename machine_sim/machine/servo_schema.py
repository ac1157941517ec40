"""The schema of ``[servo]``: what the controller senses and assumes, in a machine's limits
file (its defaults) and in a scenario (which overrides them key by key; `ServoSpec.over`).

The keys and their meaning are those of `machine_sim.control.sensing.ServoSettings`; the
defaults here are the ideal controller.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from machine_sim._validate import NonNegative, Strict

__all__ = ["ServoAxisSpec", "ServoSpec"]


# Kv of the position loop, 1/s: CNC drives run 15 to 100 (1 to 6 m/min per mm).
_Gain = Annotated[float, Field(gt=0.0, le=1000.0, allow_inf_nan=False)]
_Hz = Annotated[float, Field(gt=0.0, le=1e4, allow_inf_nan=False)]
_Corner = Annotated[float, Field(ge=0.0, le=1e4, allow_inf_nan=False)]  # 0: no integral
_Fraction = Annotated[float, Field(ge=0.0, le=2.0, allow_inf_nan=False)]


class ServoAxisSpec(Strict):
    """``[servo.axes.<axis>]``: one axis's encoder, delay and following-error alarm. Linear
    axes take the ``_mm`` keys, rotary axes the ``_rev`` / ``_deg`` ones."""

    # 1 count per mm (coarse) to 1e7 (0.1 nm: beyond any linear scale).
    encoder_counts_per_mm: Annotated[float, Field(ge=1.0, le=1e7, allow_inf_nan=False)] | None = (
        None
    )
    encoder_counts_per_rev: Annotated[float, Field(ge=4.0, le=1e10, allow_inf_nan=False)] | None = (
        None
    )
    following_error_limit_mm: (
        Annotated[float, Field(gt=0.0, le=1000.0, allow_inf_nan=False)] | None
    ) = None
    following_error_limit_deg: (
        Annotated[float, Field(gt=0.0, le=360.0, allow_inf_nan=False)] | None
    ) = None
    delay_cycles: Annotated[int, Field(ge=0, le=100)] | None = None  # default: [servo]'s
    # The cascade's per-axis tuning (default: [servo]'s) and drive mechanics.
    position_gain_per_s: _Gain | None = None
    velocity_bandwidth_hz: _Hz | None = None
    velocity_integral_hz: _Corner | None = None
    resonance_hz: _Hz | None = None
    backlash_mm: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)] | None = None
    backlash_deg: Annotated[float, Field(gt=0.0, le=1.0, allow_inf_nan=False)] | None = None


class ServoSpec(Strict):
    """``[servo]``: what the controller senses and assumes (`machine_sim.control.sensing`);
    the defaults are the ideal controller."""

    delay_cycles: int = Field(0, ge=0, le=100, description="servo cycles of computation delay")
    velocity_filter_hz: NonNegative = Field(0.0, le=1e5, description="0: no filter")
    inertia_error: float = Field(0.0, ge=-0.9, le=10.0, allow_inf_nan=False)
    friction_error: float = Field(0.0, ge=-1.0, le=10.0, allow_inf_nan=False)
    gravity_feed_forward: bool = True
    # A force at the tool tip standing in for cutting (N, machine frame), constant or at a
    # tooth-passing frequency; 100 kN is beyond any milling force.
    disturbance_n: Annotated[
        list[Annotated[float, Field(ge=-1e5, le=1e5, allow_inf_nan=False)]],
        Field(min_length=3, max_length=3),
    ] = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    disturbance_hz: NonNegative = Field(0.0, le=1e5, description="0: a constant force")
    # A scenario's: start from the machine file's [servo_presets.<name>] instead of its [servo].
    preset: str | None = Field(None, min_length=1, max_length=64)
    # Every linear / rotary axis's encoder, unless the axis's table sets its own (None: exact).
    encoder_counts_per_mm: Annotated[float, Field(ge=1.0, le=1e7, allow_inf_nan=False)] | None = (
        None
    )
    encoder_counts_per_rev: Annotated[float, Field(ge=4.0, le=1e10, allow_inf_nan=False)] | None = (
        None
    )
    structure: Literal["ideal", "cascade"] = "ideal"
    # The cascade (machine_sim.control.cascade): its tuning on every axis, unless the axis's
    # table sets its own.
    position_gain_per_s: _Gain = 40.0
    velocity_bandwidth_hz: _Hz = 100.0
    velocity_integral_hz: _Corner = 20.0
    current_bandwidth_hz: _Hz = 1000.0
    # Feed-forward fractions over the machine file's ff_velocity / ff_acceleration (None:
    # the file's), and of the nominal friction (the cascade's).
    velocity_feed_forward: _Fraction | None = None
    acceleration_feed_forward: _Fraction | None = None
    friction_feed_forward: _Fraction = 1.0
    resonance_damping_ratio: float = Field(0.05, ge=0.0, le=1.0, allow_inf_nan=False)
    axes: dict[str, ServoAxisSpec] = Field(default_factory=dict)

    def over(self, defaults: ServoSpec) -> ServoSpec:
        """These settings over ``defaults``: every key this one sets replaces the default's,
        per axis table too."""
        top = {k: getattr(self, k) for k in self.model_fields_set if k != "axes"}
        axes = dict(defaults.axes)
        for name, axis in self.axes.items():
            base = axes.get(name, ServoAxisSpec())
            axes[name] = base.model_copy(
                update={k: getattr(axis, k) for k in axis.model_fields_set}
            )
        return defaults.model_copy(update={**top, "axes": axes})
