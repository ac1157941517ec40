"""The schema of ``[servo]``: what the controller senses and assumes, in a machine's limits
file (its defaults) and in a scenario (which overrides them key by key; `ServoSpec.over`).

The keys and their meaning are those of `machine_sim.control.sensing.ServoSettings`; the
defaults here are the ideal controller.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from machine_sim._validate import NonNegative, Strict

__all__ = ["ServoAxisSpec", "ServoSpec"]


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
