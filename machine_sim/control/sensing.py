"""What the servo controller senses and assumes: encoder quantisation, the velocity estimate,
the computation delay, the nominal model of its feed-forward, and the following-error alarm.

`ServoSettings` holds them per run (``[servo]`` of a scenario). Its default is the *ideal*
controller of `machine_sim.control.servo`: exact position and velocity, no delay, feed-forward
from the simulated model itself; `simulate` then runs its original loop, bit for bit.

Otherwise, each servo cycle ``i`` the controller sees (per axis, SI):

* position ``p_i = r round(q_i / r)`` with ``r`` the encoder's resolution (one count; 0 = exact);
* velocity: the backward difference ``(p_i - p_{i-1}) / dt`` of those positions, through a
  first-order low-pass of cut-off ``velocity_filter_hz`` (0: unfiltered), the usual estimator of
  a position-only encoder; exact when neither quantisation nor a filter is set;
* both ``delay_cycles`` cycles late, per axis (the computation and communication delay of a
  drive bus);

and its feed-forward uses a nominal model: inertia ``(1 + inertia_error)`` times the true one,
damping and Coulomb friction ``(1 + friction_error)`` times the true ones, and gravity
compensation only with ``gravity_feed_forward``.

The loop's structure is ``ideal`` (PD with feed-forward at the servo rate,
`machine_sim.control.servo`) or ``cascade`` (`machine_sim.control.cascade`: position P at the
servo rate, velocity PI in the physics substeps, the current loop a first-order lag), whose
gains and drive mechanics (two-mass compliance, backlash) are the ``cascade`` fields here.

A disturbance at the tool tip stands in for cutting: the force ``disturbance_N`` (machine frame)
on the tool and its reaction on the workpiece, at the tip, constant or ``F cos(2 pi f t)`` at
``disturbance_hz`` (a tooth-passing frequency); the controller does not know it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.control.servo_kernel import sense

__all__ = ["IDEAL", "Sensor", "ServoSettings"]


def _zeros() -> np.ndarray:
    return np.zeros(5)


def _infinite() -> np.ndarray:
    return np.full(5, np.inf)


@dataclass(frozen=True, eq=False)
class ServoSettings:
    """The controller's sensing and nominal model (module docstring).

    Attributes
    ----------
    resolution : ndarray, shape (5,)
        One encoder count per axis, mm (linear) or rad (rotary); 0 senses exactly.
    velocity_filter_hz : float
        Cut-off of the velocity estimate's first-order low-pass; 0 leaves it unfiltered.
    delay_cycles : ndarray of int, shape (5,)
        Servo cycles between sensing each axis and applying the command computed from it.
    inertia_error, friction_error : float
        Relative error of the nominal model's inertia and drive losses (0: exact).
    gravity_feed_forward : bool
        Compensate gravity (MuJoCo's bias force) in the feed-forward.
    following_error_limit : ndarray, shape (5,)
        The alarm: the largest |reference - position| per axis (mm, rad); inf: no alarm.
    disturbance_n : ndarray, shape (3,)
        The force at the tool tip (N, machine frame; its reaction on the workpiece).
    disturbance_hz : float
        0: constant; else the force is ``disturbance_n cos(2 pi f t)``.
    structure : str
        ``"ideal"`` or ``"cascade"``; the fields below act on the cascade only.
    position_gain_per_s : ndarray, shape (5,)
        Kv of the position loop, 1/s (velocity command per unit of position error).
    velocity_bandwidth_hz, velocity_integral_hz : ndarray, shape (5,)
        The velocity PI: crossover ``f_v`` on the nominal inertia (``kvp = J 2 pi f_v``) and the
        PI corner ``f_i`` (``ki = kvp 2 pi f_i``; 0: P only).
    current_bandwidth_hz : float
        The current loop's first-order lag, Hz.
    velocity_feed_forward, acceleration_feed_forward : ndarray or None, shape (5,)
        Feed-forward fractions replacing the machine file's ``ff_velocity`` /
        ``ff_acceleration``; None keeps the file's.
    friction_feed_forward : float
        Fraction of the nominal damping and Coulomb friction fed forward (cascade).
    resonance_hz : ndarray, shape (5,)
        Two-mass drive: the resonance of the motor (the joint's armature) against the axis
        body through the transmission's spring-damper, Hz; 0: a rigid drive.
    resonance_damping_ratio : float
        The transmission's damping ratio.
    backlash : ndarray, shape (5,)
        The transmission's total backlash, mm / rad (0: none); needs a two-mass drive.
    """

    resolution: np.ndarray = field(default_factory=_zeros)
    velocity_filter_hz: float = 0.0
    delay_cycles: np.ndarray = field(default_factory=lambda: np.zeros(5, dtype=int))
    inertia_error: float = 0.0
    friction_error: float = 0.0
    gravity_feed_forward: bool = True
    following_error_limit: np.ndarray = field(default_factory=_infinite)
    disturbance_n: np.ndarray = field(default_factory=lambda: np.zeros(3))
    disturbance_hz: float = 0.0
    structure: str = "ideal"
    position_gain_per_s: np.ndarray = field(default_factory=lambda: np.full(5, 40.0))
    velocity_bandwidth_hz: np.ndarray = field(default_factory=lambda: np.full(5, 100.0))
    velocity_integral_hz: np.ndarray = field(default_factory=lambda: np.full(5, 20.0))
    current_bandwidth_hz: float = 1000.0
    velocity_feed_forward: np.ndarray | None = None
    acceleration_feed_forward: np.ndarray | None = None
    friction_feed_forward: float = 1.0
    resonance_hz: np.ndarray = field(default_factory=_zeros)
    resonance_damping_ratio: float = 0.05
    backlash: np.ndarray = field(default_factory=_zeros)

    def __post_init__(self) -> None:
        freeze_fields(self, ("resolution", "following_error_limit", "disturbance_n"))
        freeze_fields(self, ("position_gain_per_s", "velocity_bandwidth_hz"))
        freeze_fields(self, ("velocity_integral_hz", "resonance_hz", "backlash"))
        freeze_fields(self, ("delay_cycles",), np.int64)
        for name in ("velocity_feed_forward", "acceleration_feed_forward"):
            if getattr(self, name) is not None:
                freeze_fields(self, (name,))
        if self.structure not in ("ideal", "cascade"):
            raise ValueError(f"structure = {self.structure!r}: expected 'ideal' or 'cascade'")

    def fractions(
        self, ff_velocity: np.ndarray, ff_acceleration: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The velocity and acceleration feed-forward fractions in force: these settings'
        where set, else the machine file's ``ff_velocity`` / ``ff_acceleration`` given."""
        v = ff_velocity if self.velocity_feed_forward is None else self.velocity_feed_forward
        a = (
            ff_acceleration
            if self.acceleration_feed_forward is None
            else self.acceleration_feed_forward
        )
        return np.asarray(v, dtype=float), np.asarray(a, dtype=float)

    @property
    def cascade(self) -> bool:
        """The cascade structure (`machine_sim.control.cascade`)."""
        return self.structure == "cascade"

    @property
    def compliant(self) -> np.ndarray:
        """Per axis: a two-mass drive (a resonance, or backlash, is set)."""
        return (np.asarray(self.resonance_hz) > 0.0) | (np.asarray(self.backlash) > 0.0)

    @property
    def exact_sensing(self) -> bool:
        """Position and velocity read exactly and at once (the ideal loop's sensing)."""
        return (
            not np.any(self.resolution > 0.0)
            and self.velocity_filter_hz == 0.0
            and not np.any(self.delay_cycles > 0)
        )

    @property
    def disturbed(self) -> bool:
        """A force acts at the tool tip."""
        return bool(np.any(self.disturbance_n != 0.0))

    @property
    def ideal(self) -> bool:
        """The ideal controller: exact sensing and the simulated model as the nominal one."""
        return (
            not self.cascade
            and self.velocity_feed_forward is None
            and self.acceleration_feed_forward is None
            and self.exact_sensing
            and self.inertia_error == 0.0
            and self.friction_error == 0.0
            and self.gravity_feed_forward
        )


IDEAL = ServoSettings()
"""The ideal controller: `simulate`'s default."""


class Sensor:
    """The measurement pipeline of `ServoSettings` for one run: call `measure` once per cycle
    with the true state (SI); it returns the state the controller acts on this cycle. The
    arithmetic is compiled (`machine_sim.control.servo_kernel.sense`, which the servo loop
    calls with `state`); this class holds its arrays."""

    def __init__(self, settings: ServoSettings, si_per_unit: np.ndarray, dt_s: float) -> None:
        resolution = np.ascontiguousarray(np.asarray(settings.resolution) * si_per_unit, float)
        estimate = bool(np.any(resolution > 0.0)) or settings.velocity_filter_hz > 0.0
        hz = settings.velocity_filter_hz
        alpha = 1.0 if hz <= 0.0 else dt_s / (dt_s + 1.0 / (2.0 * np.pi * hz))
        delay = np.ascontiguousarray(settings.delay_cycles, dtype=np.int64)
        n = len(delay)
        self.state = (
            resolution,
            estimate,
            float(alpha),
            float(dt_s),
            delay,
            np.zeros((int(delay.max()) + 1, 2 * n)),  # the last `depth` sensed states
            np.zeros(2, dtype=np.int64),  # the cycle count; whether a position was sensed
            np.zeros(n),  # the velocity estimate
            np.zeros(n),  # the last sensed positions
        )
        self.scratch = np.zeros((2, 2 * n))

    def memory(self) -> tuple[np.ndarray, ...]:
        """A copy of what the pipeline carries from one cycle to the next: the delay line,
        the counters, the velocity estimate and the last sensed positions (`restore` puts it
        back, to continue in the next window of cycles)."""
        ring, counters, velocity, previous = self.state[5:9]
        return tuple(np.array(a) for a in (ring, counters, velocity, previous))

    def restore(self, memory: tuple[np.ndarray, ...]) -> None:
        """Continue from ``memory`` (`memory` of the previous window's sensor), in place."""
        ring, counters, velocity, previous = self.state[5:9]
        for mine, carried in zip((ring, counters, velocity, previous), memory, strict=True):
            mine[...] = carried

    def measure(self, state: np.ndarray) -> np.ndarray:
        """The sensed state (q, qd) the controller uses now: each axis's of ``delay`` cycles
        ago (before the first ones: the first sensed state)."""
        out = np.empty(len(self.scratch[0]))
        sense(np.ascontiguousarray(state, dtype=float), self.state, self.scratch[0], out)
        return out
