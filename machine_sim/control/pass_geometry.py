"""A pass sampled finely along its path parameter: tip, tool axis, axis values, the axis path's
derivatives with respect to the path parameter, and where the pass must stop.

A pass is a function of its path parameter σ ∈ [0, n] (piece j = ⌊σ⌋, t = σ − j) returning
tool tip, tool axis and, for the axis-space method, the axis values. It is sampled at
`fine_per_piece` samples a piece, and inverse kinematics is solved there once. Within each
piece the derivatives q', q'', q''' with respect to σ come from second-order differences on
the uniform grid, and r' = |d tip / dσ| gives the tip's speed, r' σ̇.

The schedule is planned in σ, not in the tip's arc length: where the tip barely moves while
the axes turn (an axis-space move past the pole, a reorientation about the tip), arc length
is a singular parameter and σ is not.

Joints between pieces. The axis path is only C0 there (linear pieces) or C1: a jump Δq' is a
velocity step at any rate σ̇ > 0, Δq'·σ̇ in one servo cycle; a jump Δq'' an acceleration step
Δq''·σ̇². A step of Δv in one cycle is a finite-difference jerk of Δv/dt², so the limits allow
it only while |Δq'_k| σ̇ ≤ J_k dt² and |Δq''_k| σ̇² ≤ J_k dt: at any feed worth the name a
stop. Rounding such a corner within a tolerance is the path's business (a blend), not the
schedule's: `stop_nodes` lists every joint the schedule must stop at.

Smooth joints. Where the path is C² across a joint by construction (the C² spline; a blended
corner whose blend the fine grid resolves), the caller says so (``smooth_joints``) and the
derivatives there are differences across the joint, as inside a piece: the joint is no
longer the edge of two one-sided stencils, whose estimates of one smooth motion differ and,
inside a narrow blend where the third derivative is large, read as jumps that would stop the
pass at a corner the blend has already rounded.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import inverse_kinematics_path
from machine_sim.machine.model import Machine

__all__ = ["PassFunction", "PassGeometry", "fine_per_piece", "fine_sigma", "sample_pass"]

PassFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray | None]]

# Samples a piece: the limits vary on the scale of a piece, and 32 resolves them to a few per
# cent while keeping IK of a 10-piece pass cheap. A pass gets at least 512 in all, so that a
# pass of one or a few pieces (a §4 motion) still resolves what happens within a piece, such
# as C's swing out of the pole cone.
_FINE_MIN_PER_PIECE = 32
_FINE_MIN_PER_PASS = 512
# The tip stands still where it moves less than this per unit σ (mm; feed.py's _STILL_TIP_MM).
_STILL_RATE_MM = 1e-6
# The share of each axis's jerk limit a joint's jumps may take in one cycle (module docstring).
_JOINT_JERK_SHARE = 0.5
# Fine samples the path function is evaluated at in one call: its own temporaries (~0.5 kB a
# sample for a program's blended moves) then stay bounded, whatever the pass's length. The
# path is a function of σ sample by sample, so the values are the same as in one call.
_FINE_CHUNK_NODES = 1 << 15
_TINY = 1e-12  # a third derivative below this (per unit σ³) puts no bound on the rate
# Where two blends meet (λ = ½ each side of a short move) the path's third derivative flips
# sign, and differences across the flip read it as nought: the jerk cap takes the largest
# within this many fine nodes either side (the stencils of three differences reach three).
_JERK_REACH = 4


def fine_per_piece(n_pieces: int) -> int:
    """Fine samples per piece for a pass of ``n_pieces`` pieces."""
    return max(_FINE_MIN_PER_PIECE, -(-_FINE_MIN_PER_PASS // n_pieces))


def fine_sigma(n_pieces: int) -> np.ndarray:
    """The fine nodes of a pass of ``n_pieces`` pieces: σ from 0 to n, uniform."""
    return np.linspace(0.0, n_pieces, fine_per_piece(n_pieces) * n_pieces + 1)


@dataclass(frozen=True, eq=False)
class PassGeometry:
    """The fine samples of one pass ``(M, …)``, all read-only: what the planner reads of them.

    ``q1``, ``q2`` are dq/dσ, d²q/dσ² at each node and ``tip_rate_mm`` is |d tip/dσ|; at a
    joint between pieces, the one-sided values of the piece after it (a stop node takes none
    of them: the speed is zero there). ``s_mm`` is the tip's arc length. ``stop_nodes`` are the
    node indices where the pass stops, its first and last included. ``jerk_cap`` is the cap on
    σ̇² (1/s²) from the path's own jerk (`sample_pass`), ∞ where none was asked for;
    ``pole_clearance_rad`` the smallest angle between the tool axis and the pole."""

    sigma: np.ndarray
    q: np.ndarray
    s_mm: np.ndarray
    q1: np.ndarray
    q2: np.ndarray
    tip_rate_mm: np.ndarray
    stop_nodes: np.ndarray
    jerk_cap: np.ndarray
    pole_clearance_rad: float

    def __post_init__(self) -> None:
        freeze_fields(self, ("sigma", "q", "s_mm", "q1", "q2", "tip_rate_mm", "jerk_cap"))
        freeze_fields(self, ("stop_nodes",), None)

    @property
    def length_mm(self) -> float:
        return float(self.s_mm[-1])

    def segments(self) -> list[slice]:
        """Node ranges between consecutive stops, each including both of its stops."""
        return [slice(a, b + 1) for a, b in itertools.pairwise(self.stop_nodes.tolist())]


def _piece_derivatives(
    values: np.ndarray,
    n_pieces: int,
    order: int,
    smooth_joints: np.ndarray | None,
    *,
    f: int,
    h: float,
) -> list[np.ndarray]:
    """d^k values / dσ^k ``(n, F + 1, c)`` within each piece, k = 1 … ``order``, from
    second-order differences on the piece's uniform grid of ``f`` steps of ``h``; ``values``
    is ``(M, c)``. Across a joint where ``smooth_joints`` (n − 1,) holds, the grid runs on into
    the next piece (module docstring), and both pieces take the same values at the joint."""
    d = _pieces(values, n_pieces, f)
    out = []
    for _ in range(order):
        d = np.gradient(d, h, axis=1, edge_order=2)
        out.append(d)
    if smooth_joints is None or not np.any(smooth_joints):
        return out
    # Runs of pieces joined smoothly, each differenced on its own contiguous grid.
    cuts = np.flatnonzero(~np.asarray(smooth_joints, dtype=bool)) + 1
    for a, b in itertools.pairwise([0, *cuts.tolist(), n_pieces]):
        if b - a < 2:
            continue
        run = values[a * f : b * f + 1]
        for k in range(order):
            run = np.gradient(run, h, axis=0, edge_order=2)
            out[k][a:b] = _pieces(run, b - a, f)
    return out


def _pieces(values: np.ndarray, n: int, f: int) -> np.ndarray:
    """``(n, f + 1, c)``: the nodes of each of ``n`` pieces of ``f`` steps in ``values``
    ``(n f + 1, c)``, the joint nodes in both pieces: a strided view, no copy."""
    windows = np.lib.stride_tricks.sliding_window_view(values[: n * f + 1], f + 1, axis=0)
    return np.moveaxis(windows[::f], -1, 1)


def _dilated(values: np.ndarray, reach: int) -> np.ndarray:
    """The largest of ``values`` ``(M, c)`` within ``reach`` nodes either side of each."""
    padded = np.pad(values, ((reach, reach), (0, 0)), mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * reach + 1, axis=0)
    return windows.max(axis=-1)


def _pole_angle(machine: Machine, tool_axis: np.ndarray) -> np.ndarray:
    """The angle ``(M,)`` between each tool axis ``(M, 3)`` and the pole (the direction of the
    chain's first rotary factor)."""
    chain = machine.chain
    u1 = np.asarray(chain.direction[chain.rotary_factors[0]], dtype=float)
    cos = np.abs(tool_axis @ u1)
    sin = np.linalg.norm(np.cross(tool_axis, u1), axis=-1)
    return np.arctan2(sin, cos)


@dataclass
class _Fine:
    """The per-node arrays `sample_pass` fills a group of pieces at a time."""

    q: np.ndarray
    steps: np.ndarray  # |tip(k + 1) − tip(k)|
    q1: np.ndarray
    q2: np.ndarray
    rate: np.ndarray
    jerk_cap: np.ndarray
    jumps: np.ndarray  # (2, n − 1, 5): q' and q'' across each joint
    pole_rad: float = np.inf

    @classmethod
    def empty(cls, m: int, n_pieces: int, c: int) -> _Fine:
        q1, q2, q = (np.empty((m, c)) for _ in range(3))
        jumps = np.empty((2, max(n_pieces - 1, 0), c))
        return cls(q, np.empty(m - 1), q1, q2, np.empty(m), np.full(m, np.inf), jumps)


def _fill_group(
    fine: _Fine,
    values: tuple[np.ndarray, np.ndarray, np.ndarray],
    pieces: tuple[int, int, int, int],
    n_pieces: int,
    smooth_joints: np.ndarray | None,
    jerk: tuple[float, bool, np.ndarray] | None,
    machine: Machine,
) -> None:
    """One group of pieces ``[j0, j1)``, given the tip, tool axis and axis values of pieces
    ``[a, b)`` (one of margin either side): a difference reaches three nodes (three
    applications of a 3-point stencil), a piece has at least 32, so the group's own nodes take
    the whole pass's values."""
    j0, j1, a, b = pieces
    tip, tool_axis, q = values
    f, m = fine_per_piece(n_pieces), len(fine.rate)
    h = float(fine_sigma(n_pieces)[1])
    sj = None if smooth_joints is None else np.asarray(smooth_joints)[a : b - 1]
    own = slice((j0 - a) * f, (j1 - a) * f + (1 if j1 == n_pieces else 0))  # in the group
    out = slice(j0 * f, j0 * f + own.stop - own.start)  # in the pass
    fine.q[out] = q[own]
    last = min(out.stop, m - 1)  # the steps from the group's own nodes
    fine.steps[out.start : last] = np.linalg.norm(
        np.diff(tip[own.start : own.start + last - out.start + 1], axis=0), axis=1
    )
    fine.pole_rad = min(fine.pole_rad, float(_pole_angle(machine, tool_axis[own]).min()))
    p = _piece_derivatives(q, b - a, 3, sj, f=f, h=h)
    joints = np.arange(j0, min(j1, n_pieces - 1)) - a  # between piece j and j + 1
    for k in range(2):
        fine.jumps[k][joints + a] = p[k][joints + 1, 0] - p[k][joints, -1]
    q_nodes = [_nodes(d) for d in p]  # the group's nodes, margin included
    del p
    fine.q1[out], fine.q2[out] = q_nodes[0][own], q_nodes[1][own]
    r = _piece_derivatives(tip, b - a, 3, sj, f=f, h=h)
    fine.rate[out] = _nodes(np.linalg.norm(r[0], axis=-1))[own]
    if jerk is None:
        return
    gamma, at_feed, j_max = jerk
    if at_feed:
        r_nodes = [_nodes(d) for d in r]
        q3 = _dilated(np.abs(_jerk_at_feed(*q_nodes, *r_nodes)), _JERK_REACH)
    else:
        q3 = np.abs(q_nodes[2])
    with np.errstate(divide="ignore"):
        x_j = (gamma * j_max / np.maximum(q3[own], _TINY)) ** (2.0 / 3.0)
    fine.jerk_cap[out] = x_j.min(axis=1)


def _nodes(per_piece: np.ndarray) -> np.ndarray:
    """Node values ``(M, …)`` of per-piece values ``(n, F + 1, …)``: each piece its own, the
    piece after a joint taking the joint node."""
    inner = per_piece[:, :-1].reshape(-1, *per_piece.shape[2:])
    return np.concatenate((inner, per_piece[-1, -1:]))


def _joint_rate(jump1: np.ndarray, jump2: np.ndarray, j_max: np.ndarray, dt_s: float) -> np.ndarray:
    """The rate σ̇ (n − 1,) at which each joint's jumps stay within a share of the jerk limits
    in one servo cycle (module docstring)."""
    budget = _JOINT_JERK_SHARE * j_max
    with np.errstate(divide="ignore"):
        v1 = np.where(jump1 != 0, budget * dt_s**2 / np.abs(jump1), np.inf)
        v2 = np.where(jump2 != 0, np.sqrt(budget * dt_s / np.abs(jump2)), np.inf)
    return np.minimum(v1, v2).min(axis=1)


def sample_pass(
    path: PassFunction,
    n_pieces: int,
    machine: Machine,
    *,
    pole_start_rad: float,
    feed_mm_s: float | np.ndarray,
    j_max: np.ndarray,
    dt_s: float,
    smooth_joints: np.ndarray | None = None,
    stop_joints: np.ndarray | None = None,
    jerk_cap: tuple[float, bool] | None = None,
) -> PassGeometry:
    """The fine samples of a pass, its derivatives and its stops (module docstring).
    ``feed_mm_s`` is one feed, or one per node of `fine_sigma` (a program's F per move);
    ``smooth_joints`` (n − 1,), optional, the joints across which the path is C²;
    ``stop_joints`` (n − 1,), optional, joints the pass stops at whatever its shape there (a
    program's move ending under G61.1). ``jerk_cap`` (γ, at_feed), optional: the cap on σ̇²
    from |q'''_k| σ̇³ ≤ γ J_k (``j_max``), of q''' in σ or, with at_feed, of the motion at a
    constant tip speed (`_jerk_at_feed`, the largest within `_JERK_REACH` nodes).

    A group of pieces at a time (`_FINE_CHUNK_NODES` nodes): a path that gives axis values is
    evaluated group by group, and only what the planner reads is kept (19 values a node); a
    path solved by inverse kinematics is evaluated whole (continuity), then differenced by
    groups. The values are those of the whole pass at once."""
    sigma = fine_sigma(n_pieces)
    f = fine_per_piece(n_pieces)
    whole = None
    if path(sigma[:1])[2] is None:
        tip, tool_axis, _ = _evaluate(path, sigma)
        q = inverse_kinematics_path(
            machine, tip, tool_axis, pole_start_rad=pole_start_rad, path_parameter=sigma
        )
        whole = (tip, tool_axis, q)
    fine = _Fine.empty(len(sigma), n_pieces, 5)
    jerk = None if jerk_cap is None else (jerk_cap[0], jerk_cap[1], np.asarray(j_max))
    group = max(1, _FINE_CHUNK_NODES // f)
    for j0 in range(0, n_pieces, group):
        j1 = min(j0 + group, n_pieces)
        a, b = max(j0 - 1, 0), min(j1 + 1, n_pieces)
        nodes = slice(a * f, b * f + 1)
        if whole is None:
            values = path(sigma[nodes])
        else:
            values = (whole[0][nodes], whole[1][nodes], whole[2][nodes])
        if values[2] is None:
            raise ScenarioError("the pass's path gave axis values for some samples only")
        fine_values = (values[0], values[1], values[2])
        _fill_group(fine, fine_values, (j0, j1, a, b), n_pieces, smooth_joints, jerk, machine)
    del whole
    s = np.concatenate(([0.0], np.cumsum(fine.steps)))
    if s[-1] <= 0:
        raise ScenarioError(
            "feed timing: the tool tip does not move in this pass (zero length); a pure "
            "reorientation about the tip cannot be timed by tip feed: give it a translation"
        )
    rate = fine.rate
    stops = [0, len(sigma) - 1]
    if n_pieces > 1:
        jump1, jump2 = fine.jumps
        joint = f * np.arange(1, n_pieces)
        # A joint that the feed would pass faster than its jumps allow is a stop.
        feed_at_joint = np.broadcast_to(feed_mm_s, sigma.shape)[joint]
        # A joint with no jump where the tip stands still (inside a rotary-only move cut into
        # pieces) gives ∞ · 0 = NaN: no bound, not a stop.
        with np.errstate(invalid="ignore"):
            slow = _joint_rate(jump1, jump2, j_max, dt_s) * rate[joint] < feed_at_joint
        if stop_joints is not None:
            slow |= np.asarray(stop_joints, dtype=bool)
        stops += [int(k) for k in joint[slow]]
    stop_nodes = np.array(sorted(stops))
    return PassGeometry(
        sigma, fine.q, s, fine.q1, fine.q2, rate, stop_nodes, fine.jerk_cap, fine.pole_rad
    )


def _evaluate(
    path: PassFunction, sigma: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The path at the fine samples ``sigma`` (M,), `_FINE_CHUNK_NODES` at a time."""
    step = _FINE_CHUNK_NODES
    if len(sigma) <= step:
        return path(sigma)
    tip, tool_axis, q0 = path(sigma[:step])
    out_tip, out_axis = np.empty((len(sigma), 3)), np.empty((len(sigma), 3))
    out_tip[:step], out_axis[:step] = tip, tool_axis
    out_q = None if q0 is None else np.empty((len(sigma), q0.shape[1]))
    if out_q is not None and q0 is not None:
        out_q[:step] = q0
    for a in range(step, len(sigma), step):
        tip, tool_axis, q = path(sigma[a : a + step])
        out_tip[a : a + step], out_axis[a : a + step] = tip, tool_axis
        if out_q is not None and q is not None:
            out_q[a : a + step] = q
    return out_tip, out_axis, out_q


def _jerk_at_feed(
    q1: np.ndarray,
    q2: np.ndarray,
    q3: np.ndarray,
    r1: np.ndarray,
    r2: np.ndarray,
    r3: np.ndarray,
) -> np.ndarray:
    """d³q/dσ³ ``(M, 5)`` of the motion at a constant tip speed, in units of σ. With s the
    tip's arc length, s1 = |r1|, s2 = r1·r2 / s1 and s3 = (|r2|² + r1·r3 − s2²) / s1 its
    derivatives in σ (r1, r2, r3 the tip's), and u = s2 / s1, w = s3 / s1:

        q_sss s1³ = q3 − 3 (q2 − q1 u) u − q1 w,

    and the axes' jerk at tip speed ṡ = v is q_sss v³, that times σ̇³ at σ̇ = v / s1. It is the
    path's own jerk whatever its parameter: a program's σ runs one move a unit, so moves of
    different lengths give q3 a parametric part (the rate s1 changes across each blend)
    that the motion at the feed does not have. Where the tip stands still (s1 below
    `_STILL_RATE_MM`), q3 itself."""
    s1 = np.linalg.norm(r1, axis=-1)
    moving = s1 >= _STILL_RATE_MM
    safe = np.where(moving, s1, 1.0)
    s2 = np.sum(r1 * r2, axis=-1) / safe
    s3 = (np.sum(r2 * r2, axis=-1) + np.sum(r1 * r3, axis=-1) - s2**2) / safe
    u, w = (s2 / safe)[:, None], (s3 / safe)[:, None]
    out = q3 - 3.0 * (q2 - q1 * u) * u - q1 * w
    return np.where(moving[:, None], out, q3)
