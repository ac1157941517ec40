"""A run's controller: the scenario's ``[servo]`` over the machine file's, as `ServoSettings`.

``[servo]`` names its per-axis tables by the machine's axes, each with the keys of its kind
(linear ``_mm``, rotary ``_rev`` / ``_deg``); a key of the wrong kind, an axis the machine does
not have or a cascade key on the ideal servo is an error naming the file and key."""

from __future__ import annotations

from typing import Any

import numpy as np

from machine_sim.control.cascade import check_rates
from machine_sim.control.sensing import ServoSettings
from machine_sim.errors import FileKeyError, MachineSimError
from machine_sim.machine.model import Machine
from machine_sim.machine.servo_schema import ServoSpec
from machine_sim.scenario import Scenario

__all__ = ["scenario_servo", "servo_settings"]


def servo_settings(spec: ServoSpec, machine: Machine, where: str) -> ServoSettings:
    """``[servo]`` on ``machine``: per-axis tables named by the machine's axes, each with the
    keys of its kind (linear ``_mm``, rotary ``_rev`` / ``_deg``)."""
    resolution, limit = np.zeros(5), np.full(5, np.inf)
    if spec.encoder_counts_per_mm is not None:
        resolution[machine.is_linear] = 1.0 / spec.encoder_counts_per_mm
    if spec.encoder_counts_per_rev is not None:
        resolution[~machine.is_linear] = 2.0 * np.pi / spec.encoder_counts_per_rev
    delay = np.full(5, spec.delay_cycles, dtype=int)
    gain = np.full(5, spec.position_gain_per_s)
    bandwidth = np.full(5, spec.velocity_bandwidth_hz)
    corner = np.full(5, spec.velocity_integral_hz)
    resonance, backlash = np.zeros(5), np.zeros(5)
    for name, axis in spec.axes.items():
        if name not in machine.axis_names:
            raise FileKeyError(
                where, f"[servo.axes.{name}]", name, f"an axis of {machine.name}: "
                + ", ".join(machine.axis_names),
            )  # fmt: skip
        k = machine.axis_names.index(name)
        linear = bool(machine.is_linear[k])
        wrong = (
            ("encoder_counts_per_rev", "following_error_limit_deg", "backlash_deg")
            if linear
            else ("encoder_counts_per_mm", "following_error_limit_mm", "backlash_mm")
        )
        for key in wrong:
            if getattr(axis, key) is not None:
                kind = "linear" if linear else "rotary"
                raise FileKeyError(
                    where, f"[servo.axes.{name}] {key}", getattr(axis, key),
                    f"the {'_mm' if linear else '_rev / _deg'} keys of a {kind} axis",
                )  # fmt: skip
        counts = axis.encoder_counts_per_mm if linear else axis.encoder_counts_per_rev
        if counts is not None:
            resolution[k] = 1.0 / counts if linear else 2.0 * np.pi / counts
        if axis.delay_cycles is not None:
            delay[k] = axis.delay_cycles
        bound = axis.following_error_limit_mm if linear else axis.following_error_limit_deg
        if bound is not None:
            limit[k] = bound if linear else np.radians(bound)
        tuning = (gain, bandwidth, corner, resonance, backlash)
        _cascade_axis(axis, k, linear, spec, where, name, tuning)
    return ServoSettings(
        resolution=resolution,
        velocity_filter_hz=spec.velocity_filter_hz,
        delay_cycles=delay,
        inertia_error=spec.inertia_error,
        friction_error=spec.friction_error,
        gravity_feed_forward=spec.gravity_feed_forward,
        following_error_limit=limit,
        disturbance_n=np.asarray(spec.disturbance_n, dtype=float),
        disturbance_hz=spec.disturbance_hz,
        structure=spec.structure,
        position_gain_per_s=gain,
        velocity_bandwidth_hz=bandwidth,
        velocity_integral_hz=corner,
        current_bandwidth_hz=spec.current_bandwidth_hz,
        velocity_feed_forward=_fraction(spec.velocity_feed_forward),
        acceleration_feed_forward=_fraction(spec.acceleration_feed_forward),
        friction_feed_forward=spec.friction_feed_forward,
        resonance_hz=resonance,
        resonance_damping_ratio=spec.resonance_damping_ratio,
        backlash=backlash,
    )


def _cascade_axis(
    axis: Any,
    k: int,
    linear: bool,
    spec: ServoSpec,
    where: str,
    name: str,
    into: tuple[np.ndarray, ...],
) -> None:
    """One ``[servo.axes.<name>]``'s cascade tuning and drive mechanics into column ``k`` of
    ``into`` (gain, bandwidth, corner, resonance, backlash)."""
    gain, bandwidth, corner, resonance, backlash = into
    for values, key in (
        (gain, "position_gain_per_s"),
        (bandwidth, "velocity_bandwidth_hz"),
        (corner, "velocity_integral_hz"),
        (resonance, "resonance_hz"),
    ):
        if getattr(axis, key) is not None:
            values[k] = getattr(axis, key)
    gap = axis.backlash_mm if linear else axis.backlash_deg
    if gap is not None:
        backlash[k] = gap if linear else np.radians(gap)
    if spec.structure != "cascade":
        for key in ("resonance_hz", "backlash_mm", "backlash_deg"):
            if getattr(axis, key) is not None:
                raise FileKeyError(
                    where, f"[servo.axes.{name}] {key}", getattr(axis, key),
                    '[servo] structure = "cascade": the drive mechanics are the cascade\'s '
                    "(the ideal servo drives a rigid axis)",
                )  # fmt: skip


def _fraction(value: float | None) -> np.ndarray | None:
    """A feed-forward fraction of ``[servo]`` on every axis (None: the machine file's)."""
    return None if value is None else np.full(5, float(value))


def scenario_servo(scenario: Scenario, machine: Machine) -> ServoSettings:
    """The controller of a run: the scenario's ``[servo]`` over the machine file's (its
    ``[servo]``, or the ``[servo_presets.<name>]`` the scenario's ``preset`` names)."""
    base, preset = machine.servo_defaults, scenario.servo.preset
    if preset is not None:
        if preset not in machine.servo_presets:
            names = ", ".join(f'"{k}"' for k in machine.servo_presets) or "none"
            raise FileKeyError(
                scenario.path, "[servo] preset", preset,
                f"a preset of {machine.name}'s limits file ([servo_presets.<name>]): {names}",
            )  # fmt: skip
        base = machine.servo_presets[preset].over(machine.servo_defaults)
    settings = servo_settings(scenario.servo.over(base), machine, scenario.path)
    if settings.cascade:
        try:
            check_rates(machine, settings, float(machine.model.opt.timestep))
        except MachineSimError as exc:
            raise exc.locate(scenario.path) from None
    return settings
