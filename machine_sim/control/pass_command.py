"""The command of a timed pass at its servo samples, evaluated chunk by chunk.

A pass's plan is its path parameter σ at the servo samples (`machine_sim.control.feed`). What
the servos are given, and what the planner verifies against the limits, is the pass evaluated
there: tip, tool axis, axis values q, the spline commands qd and qdd through q
(`timing.spline_commands`), the tip's feed and each sample's ratios to the limits
(`feasibility.limit_ratios`). Held whole, that is ~1.7 kB a sample; here it is evaluated on a
fixed grid of chunks of `PLAN_CHUNK_SAMPLES` samples, each from the path function with
`SPLINE_MARGIN_SAMPLES` samples of margin either side, and only the chunk's own samples kept:

* the path function is pointwise in σ (tip, tool axis, and the axis values of the axis-space
  modes), and the differences need three samples before: the chunk's values are the whole
  pass's;
* the spline through the margin differs from the whole pass's spline only by the influence of
  its ends, which decays by 0.268 a sample: 48 samples make it rounding;
* inverse kinematics (modes that give no axis values) chooses branch and turns by continuity
  from the pass's first sample: a chunk's is solved after a few of the pass's fine samples
  (`pass_geometry.sample_pass`) from its first one up to the chunk, one every quarter turn
  of the rotary axes, so that it counts the same turns and gives the same values, bit for
  bit. A pass that comes within twice the pole cone of the pole is not cut (its cone blends
  read the samples either side of the cone): it is one chunk, as before.

A pass of at most one chunk is evaluated exactly as before this module (one spline through the
whole pass, at rest at both ends): bit for bit. Any window of a longer pass cut from this grid
holds the same values as the whole-pass arrays cut from it (`TimedPass.window`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.control.feasibility import (
    DIFFERENCE_SPAN,
    FEASIBLE_RTOL,
    LimitRatios,
    limit_ratios,
)
from machine_sim.control.timing import SPLINE_MARGIN_SAMPLES, Limits, spline_commands
from machine_sim.errors import UnreachablePoseError
from machine_sim.machine.kinematics import inverse_kinematics_path
from machine_sim.machine.model import Machine

__all__ = [
    "PLAN_CHUNK_SAMPLES",
    "SPLINE_MARGIN_SAMPLES",
    "FirstChunk",
    "PassCommand",
    "TimedWindow",
    "Violations",
]

PassFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray | None]]

FirstChunk = tuple[int, int, "TimedWindow"]

PLAN_CHUNK_SAMPLES = 1 << 16
"""Servo samples a chunk of a pass's command (65.5 s at 1 kHz): ~110 MB while evaluated."""

# A pass whose tool axis keeps this far from the pole (rad, beyond twice the pole cone's half
# angle) is cut into chunks: no chunk edge, and no margin, then lies in or next to a cone.
_POLE_CLEARANCE_RAD = 0.01
# The fine samples that lead a chunk's inverse kinematics from the pass's start: one each time
# the rotary axes have turned this far (rad, summed), well within the half turn that
# continuity's unwrapping tells apart.
_LEAD_TURN_RAD = np.pi / 4


@dataclass(frozen=True, eq=False)
class TimedWindow:
    """Samples ``[start, start + n)`` of a timed pass, the same fields as `TimedPass`
    (``t_s`` counted from the pass's start), all read-only."""

    start: int
    t_s: np.ndarray
    sigma: np.ndarray
    tip_mm: np.ndarray
    tool_axis: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    feed_mm_s: np.ndarray
    limit_ratio: np.ndarray
    binding_axis: np.ndarray
    binding_kind: np.ndarray

    def __post_init__(self) -> None:
        names = ("t_s", "sigma", "tip_mm", "tool_axis", "q", "qd", "qdd", "feed_mm_s")
        freeze_fields(self, (*names, "limit_ratio"))
        freeze_fields(self, ("binding_axis", "binding_kind"), None)

    def __len__(self) -> int:
        return len(self.t_s)

    @staticmethod
    def cat(parts: list[TimedWindow]) -> TimedWindow:
        """Consecutive windows joined into one."""
        if len(parts) == 1:
            return parts[0]
        names = [n for n in TimedWindow.__dataclass_fields__ if n != "start"]
        joined = {n: np.concatenate([getattr(p, n) for p in parts]) for n in names}
        return TimedWindow(start=parts[0].start, **joined)

    def cut(self, i0: int, i1: int) -> TimedWindow:
        """Samples ``[i0, i1)`` of the pass (within this window)."""
        a, b = i0 - self.start, i1 - self.start
        names = [n for n in TimedWindow.__dataclass_fields__ if n != "start"]
        return TimedWindow(start=i0, **{n: getattr(self, n)[a:b] for n in names})


@dataclass(frozen=True)
class Violations:
    """The samples of a pass over a limit, as the verification keeps them: their indices
    ``(V,)`` in the pass and their ratios ``(V, 5, 3)`` (axis, kind)."""

    samples: np.ndarray
    ratios: np.ndarray

    @staticmethod
    def none() -> Violations:
        return Violations(np.zeros(0, dtype=int), np.zeros((0, 5, 3)))

    @staticmethod
    def cat(parts: list[Violations]) -> Violations:
        if not parts:
            return Violations.none()
        return Violations(
            np.concatenate([p.samples for p in parts]), np.concatenate([p.ratios for p in parts])
        )

    def __len__(self) -> int:
        return len(self.samples)

    @property
    def worst_by_kind(self) -> np.ndarray:
        """``(V, 3)``: each sample's worst axis of each kind."""
        return self.ratios.max(axis=1)

    def worst(self) -> tuple[int, int, int, float]:
        """The (sample, axis, kind, ratio) of the largest ratio, the first such in the pass's
        order (as ``argmax`` over the whole pass's ratios finds it)."""
        flat = int(self.ratios.argmax())
        v, k, d = (int(x) for x in np.unravel_index(flat, self.ratios.shape))
        return int(self.samples[v]), k, d, float(self.ratios[v, k, d])


@dataclass(frozen=True, eq=False)
class PassCommand:
    """How a pass's command is evaluated at given servo samples (module docstring).

    ``ik_lead`` ``(L,)``: for a path whose function gives no axis values (None otherwise), the
    σ of the fine samples that lead a chunk's inverse kinematics from the pass's start.
    ``chunk`` is the chunk length; a pass that cannot be cut has ``chunk`` 0 (one chunk,
    whatever its length).
    """

    path: PassFunction
    machine: Machine
    limits: Limits
    dt_s: float
    pole_start_rad: float
    ik_lead: np.ndarray | None
    chunk: int

    def __post_init__(self) -> None:
        if self.ik_lead is not None:
            freeze_fields(self, ("ik_lead",))

    @classmethod
    def of(
        cls,
        path: PassFunction,
        machine: Machine,
        limits: Limits,
        dt_s: float,
        fine: tuple[np.ndarray, np.ndarray, float],
        chunk_samples: int = PLAN_CHUNK_SAMPLES,
    ) -> PassCommand:
        """The command of ``path`` whose fine samples ``fine`` are (σ ``(M,)``, axis values
        ``(M, 5)``, the tool axis's smallest angle to the pole (rad))."""
        if chunk_samples < 1:
            raise ValueError(f"chunk_samples = {chunk_samples}: expected a positive count")
        sigma, q, pole_clearance_rad = fine
        pole = machine.pole_axis
        ik_lead = None
        chunk = chunk_samples
        if path(sigma[:1])[2] is None:
            turned = np.abs(np.diff(q[:, 3:], axis=0)).sum(axis=1)
            total = np.concatenate(([0.0], np.cumsum(turned)))
            marks = np.arange(0.0, float(total[-1]), _LEAD_TURN_RAD)
            ik_lead = sigma[np.unique(np.searchsorted(total, marks, side="left"))]
            if pole_clearance_rad <= 2.0 * machine.pole_half_angle_rad + _POLE_CLEARANCE_RAD:
                chunk = 0
        return cls(path, machine, limits, dt_s, float(q[0, pole]), ik_lead, chunk)

    def chunks(self, n: int) -> list[tuple[int, int]]:
        """The chunk grid of a pass of ``n`` samples: ``[a, b)`` each."""
        if self.chunk == 0 or n <= self.chunk:
            return [(0, n)]
        edges = [*range(0, n, self.chunk), n]
        return list(itertools.pairwise(edges))

    def chunk_of(self, n: int, i: int) -> tuple[int, int]:
        """The chunk of a pass of ``n`` samples that holds sample ``i``."""
        if self.chunk == 0 or n <= self.chunk:
            return 0, n
        a = (i // self.chunk) * self.chunk
        return a, min(a + self.chunk, n)

    def _axis_values(
        self, sigma: np.ndarray, e0: int, tip: np.ndarray, tool_axis: np.ndarray
    ) -> np.ndarray:
        """Inverse kinematics of samples ``e0 …`` of the pass (σ ``sigma``), led from the
        pass's start by the fine samples `ik_lead` before them (module docstring)."""
        if self.ik_lead is None:
            raise ValueError("the path gives no axis values, and the pass no fine samples")
        lead = self.ik_lead[self.ik_lead < sigma[0]] if e0 > 0 else self.ik_lead[:0]
        if len(lead):
            tip_lead, axis_lead, _ = self.path(lead)
            tip = np.concatenate((tip_lead, tip))
            tool_axis = np.concatenate((axis_lead, tool_axis))
            sigma = np.concatenate((lead, sigma))
        try:
            q = inverse_kinematics_path(
                self.machine,
                tip,
                tool_axis,
                pole_start_rad=self.pole_start_rad,
                path_parameter=sigma,
            )
        except UnreachablePoseError as exc:
            if e0 > 0:
                exc.message += (
                    f" (pose index counted from {len(lead)} fine samples before servo sample "
                    f"{e0} of the pass)"
                )
            raise
        return q[len(lead) :]

    def evaluate(self, sigma: np.ndarray, a: int, b: int) -> tuple[TimedWindow, LimitRatios]:
        """Samples ``[a, b)`` of the pass whose servo samples' σ is ``sigma`` ``(N,)``: the
        window and its ratios to the limits ``(b − a, 5, 3)``. ``[a, b)`` is one chunk of the
        grid, or within one: evaluated with `SPLINE_MARGIN_SAMPLES` margin either side."""
        n = len(sigma)
        whole = self.chunk == 0 or n <= self.chunk
        e0 = 0 if whole else max(a - SPLINE_MARGIN_SAMPLES, 0)
        e1 = n if whole else min(b + SPLINE_MARGIN_SAMPLES, n)
        s = sigma[e0:e1]
        tip, tool_axis, q = self.path(s)
        if q is None:
            q = self._axis_values(s, e0, tip, tool_axis)
        qd, qdd = spline_commands(
            q, self.dt_s, first_index=e0, start_at_rest=e0 == 0, end_at_rest=e1 == n
        )
        own = slice(a - e0, b - e0)
        first = a - e0
        if first < DIFFERENCE_SPAN:  # a span from the pass's first samples: their own stencil
            ratios = limit_ratios(q, qd, qdd, self.dt_s, self.limits.as_tuple())
            ratios = LimitRatios(ratios.ratio[first:])
        else:
            ratios = limit_ratios(q, qd, qdd, self.dt_s, self.limits.as_tuple(), first=first)
        if b - e0 < len(q):
            ratios = LimitRatios(ratios.ratio[: b - a])
        if a == 0:
            step_mm = np.linalg.norm(np.diff(tip[: b - e0], axis=0), axis=1)
            feed = np.concatenate(([0.0], step_mm / self.dt_s))
        else:
            step_mm = np.linalg.norm(np.diff(tip[a - e0 - 1 : b - e0], axis=0), axis=1)
            feed = step_mm / self.dt_s
        axis, kind = ratios.binding()
        window = TimedWindow(
            start=a,
            t_s=np.arange(a, b) * self.dt_s,
            sigma=s[own],
            tip_mm=tip[own],
            tool_axis=tool_axis[own],
            q=q[own],
            qd=qd[own],
            qdd=qdd[own],
            feed_mm_s=feed,
            limit_ratio=ratios.ratio.max(axis=(1, 2)),
            binding_axis=axis,
            binding_kind=kind,
        )
        return window, ratios

    def violations(
        self,
        sigma: np.ndarray,
        ranges: list[tuple[int, int]] | None = None,
        skip: frozenset[int] = frozenset(),
    ) -> tuple[Violations, FirstChunk | None, list[int]]:
        """The samples over a limit in the chunks that meet ``ranges`` (default all) and do
        not start at a sample in ``skip``, chunk by chunk: only the violations are kept. The
        chunks are taken from the last, so that the first one evaluated, a pass's first, is
        returned too (``(a, b, window)``; None when it was not evaluated): a reader of the
        pass from its start needs it first. Last, the first samples of the chunks evaluated."""
        found = []
        first = None
        evaluated = []
        for a, b in reversed(self.chunks(len(sigma))):
            if a in skip:
                continue
            if ranges is not None and not any(lo < b and hi > a for lo, hi in ranges):
                continue
            window, ratios = self.evaluate(sigma, a, b)
            evaluated.append(a)
            bad = np.flatnonzero(window.limit_ratio > 1.0 + FEASIBLE_RTOL)
            if len(bad):
                found.append(Violations(bad + a, ratios.ratio[bad]))
            first = (a, b, window) if a == 0 else None
        return Violations.cat(found[::-1]), first, evaluated
