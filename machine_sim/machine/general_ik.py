"""Inverse kinematics of any 5-axis `Chain`: independent poses and continuous paths.

The rotary angles come from the tool axis by Paden–Kahan subproblem 2 (`subproblems`): the pole
factor R1(α) and the tilt factor R2(β) must carry the home tool axis v onto the tool axis k,
``R1(α) R2(β) v = k``; the slides never turn the tool. The linear axes then come from the tip:
for fixed angles the tip is affine in (X, Y, Z), a 3x3 system solved by Cramer's rule.

Branches: the two solutions are labelled by the sign of sin β when v lies in the plane of the
two rotary axes (every packaged model): ``branch = +1`` is β in [0, pi]. On the AC trunnion this
is the sign of A, as in `machine_sim.machine.kinematics`.

Along a path (`inverse_kinematics_path`) the branch follows by continuity, continuous axes
unwind, and the pole rule of ``docs/kinematics.md`` is applied about the pole axis, generalised
in ``docs/general_kinematics.md``: inside the cone of half-angle h about the pole axis (either
sense) α is the quintic Hermite blend in the path parameter between its entry and exit states,
β the best tilt for that α, and the tip stays exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from machine_sim.errors import PoseInputError, UnreachablePoseError
from machine_sim.machine.chain import Chain
from machine_sim.machine.pole_blend import (
    best_change,
    crossing,
    layer_widths,
    one_sided_state,
    quintic_blend,
)
from machine_sim.machine.pose_input import TravelViolation, as_path_parameter, as_pose, pose_label
from machine_sim.machine.subproblems import (
    G2_ATOL,
    Vec,
    _cross,
    _dot,
    rotate,
    rotate_components,
    subproblem1,
    subproblem2,
)

__all__ = [
    "check_travel",
    "inverse_kinematics",
    "inverse_kinematics_path",
    "linear_axes",
    "rotary_solutions",
    "travel_violations",
]

_TWO_PI = 2.0 * np.pi
# Below this sine of the angle between the tool axis and the pole axis, the pole angle is
# rounding noise (as _EXACT_POLE_SIN of the AC solver): it is held, not solved.
_EXACT_POLE_SIN = 1e-12
# Axis values within this of a travel limit are accepted (round trips move values ~1e-12).
_TRAVEL_ATOL = 1e-9
_MAX_LISTED = 20


def travel_violations(
    chain: Chain, q: np.ndarray, *, first_only: bool = False
) -> list[TravelViolation]:
    """Every axis value of ``q`` (``(..., 5)``) outside the chain's travel, in index order (only
    the first with ``first_only``)."""
    q = np.asarray(q, dtype=float)
    below = q < chain.travel_min - _TRAVEL_ATOL
    outside = below | (q > chain.travel_max + _TRAVEL_ATOL)
    if not outside.any():
        return []
    bad = np.argwhere(outside)
    return [
        TravelViolation(
            tuple(int(i) for i in index),
            chain.axis_names[axis],
            float(q[(*index, axis)]),
            float(chain.travel_min[axis] if below[(*index, axis)] else chain.travel_max[axis]),
        )
        for *index, axis in (bad[:1] if first_only else bad)
    ]


def check_travel(chain: Chain, q: np.ndarray, *, all_violations: bool = False) -> None:
    """Raise `UnreachablePoseError` naming pose, axis, value and limit of the first (or every)
    axis value of ``q`` (``(..., 5)``) outside the chain's travel."""
    violations = travel_violations(chain, q, first_only=not all_violations)
    if not violations:
        return
    lines = [v.describe() for v in violations[:_MAX_LISTED]]
    if all_violations:
        more = f"\n  ... and {len(violations) - _MAX_LISTED} more" if len(violations) > 20 else ""
        message = f"{len(violations)} axis values outside travel:\n  " + "\n  ".join(lines) + more
    else:
        message = lines[0] + " (the first pose outside travel)"
    raise UnreachablePoseError(message, violations)


# --- the rotary axes ------------------------------------------------------------------------


def _branch_gain(chain: Chain) -> float:
    """The sign of g that gives branch +1 (sin β >= 0): sign of (u2 × v) · (u1 × u2)."""
    first, second = chain.rotary_factors
    u1, u2, v = chain.direction[first], chain.direction[second], chain.tool_axis_home
    kappa = float(np.cross(u2, v) @ np.cross(u1, u2))
    return -1.0 if kappa < 0.0 else 1.0


def rotary_solutions(
    chain: Chain, tool_axis: np.ndarray, branches: tuple[int, ...] = (1, -1)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solutions of subproblem 2 for unit tool axes ``(..., 3)`` in the workpiece frame.

    Returns
    -------
    alpha, beta : ndarray, shape (len(branches), ...)
        Pole-axis and tilt-axis angles in (-pi, pi] of each branch asked for (default +1, -1).
    g2 : ndarray, shape (...)
        Below ``-G2_ATOL`` the tool axis is outside the reachable cone.
    """
    first, second = chain.rotary_factors
    gain = _branch_gain(chain)
    alpha, beta, g2 = subproblem2(
        chain.direction[first],
        chain.direction[second],
        chain.tool_axis_home,
        tool_axis,
        tuple(gain * b for b in branches),
    )
    return np.stack(alpha), np.stack(beta), g2


def _raise_unreachable(chain: Chain, axis: np.ndarray, g2: np.ndarray) -> None:
    """`UnreachablePoseError` for the first tool axis outside the reachable cone."""
    bad = g2 < -G2_ATOL
    if not np.any(bad):
        return
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    first, second = chain.rotary_factors
    u1, u2, v = chain.direction[first], chain.direction[second], chain.tool_axis_home
    # k · u1 = (v·u2)(u1·u2) + |v - (v·u2) u2| |u1 - (u1·u2) u2| cos(...): its range. Shown
    # for the sense of the pole axis that the home tool axis leans to.
    centre = (v @ u2) * (u1 @ u2)
    radius = np.linalg.norm(v - (v @ u2) * u2) * np.linalg.norm(u1 - (u1 @ u2) * u2)
    sense = 1.0 if centre >= 0.0 else -1.0
    band = (abs(centre) + radius, abs(centre) - radius)
    lo, hi = (float(np.degrees(np.arccos(np.clip(x, -1.0, 1.0)))) for x in band)
    found = np.degrees(np.arccos(np.clip(sense * (axis[index] @ u1), -1.0, 1.0)))
    names = chain.axis_names
    raise UnreachablePoseError(
        f"{pose_label(index)}: tool axis {np.round(axis[index], 9).tolist()} is an unreachable "
        f"orientation: it is {found:.3f} deg from the {names[chain.pole_axis]} axis, outside the "
        f"cone {lo:.3f} to {hi:.3f} deg that axes {names[chain.pole_axis]} and "
        f"{names[chain.tilt_axis]} can reach"
    )


def _best_tilt(chain: Chain, axis: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """β that brings the tool axis closest to ``axis`` for a given α (the pole rule's tilt):
    subproblem 1 between v and R1(-α) k."""
    first, second = chain.rotary_factors
    target = rotate(chain.direction[first], -alpha, axis)
    return subproblem1(chain.direction[second], chain.tool_axis_home, target)


def _pole_cosine(chain: Chain, axis: np.ndarray) -> np.ndarray:
    """k · u1: the pole axis' direction is the same in ``W`` at every q (it is leftmost)."""
    u1 = chain.direction[chain.rotary_factors[0]]
    return axis[..., 0] * u1[0] + axis[..., 1] * u1[1] + axis[..., 2] * u1[2]


def _centre(chain: Chain, axis: int) -> float:
    """Middle of an axis' travel (0 for a continuous axis): the default value to start near."""
    if chain.continuous[axis]:
        return 0.0
    return 0.5 * float(chain.travel_min[axis] + chain.travel_max[axis])


def _near(value: np.ndarray, target: np.ndarray | float) -> np.ndarray:
    """``value + 2 pi m`` nearest ``target``."""
    return value + _TWO_PI * np.round((target - value) / _TWO_PI)


# --- the linear axes ------------------------------------------------------------------------


def linear_axes(chain: Chain, q: np.ndarray, tip: np.ndarray) -> Vec:
    """X, Y, Z (mm) putting the tool tip at ``tip`` for the rotary values in ``q``.

    For fixed angles the tip is affine in the slides. When the three slides are neighbours in
    the product (every packaged model), ``tip = L (D d + R home)``: L the rotary factors left of
    the slides, R those right of them, D the slides' directions. So ``d = D⁻¹ (L⁻¹ tip - R home)``
    (L⁻¹ applied as each factor turned back, D⁻¹ a constant 3x3). Otherwise Cramer's rule on
    the columns (`_linear_axes_cramer`). Component form (`subproblems.rotate_components`).
    """
    slides = [i for i in range(5) if chain.is_linear[chain.order[i]]]
    if slides != list(range(slides[0], slides[0] + 3)):
        return _linear_axes_cramer(chain, q, tip)
    b: Vec = tuple(float(v) for v in chain.tool_home[:3, 3])  # type: ignore[assignment]
    for i in reversed(range(slides[-1] + 1, 5)):  # R home
        b = _turn(chain, i, q, b, 1.0)
    r: Vec = (tip[..., 0], tip[..., 1], tip[..., 2])
    for i in range(slides[0]):  # L⁻¹ tip: the leftmost factor undone first
        r = _turn(chain, i, q, r, -1.0)
    d_matrix = np.array([chain.direction[i] for i in slides]).T  # columns in axis order below
    d_inverse = np.linalg.inv(d_matrix)
    v = tuple(r[j] - b[j] for j in range(3))
    out = [
        sum(
            (float(d_inverse[k, j]) * v[j] for j in range(3) if d_inverse[k, j] != 0.0),
            start=np.zeros(np.shape(r[0])),
        )
        for k in range(3)
    ]
    by_axis = dict(zip((chain.order[i] for i in slides), out, strict=True))
    return by_axis[0], by_axis[1], by_axis[2]


def _turn(chain: Chain, i: int, q: np.ndarray, x: Vec, sense: float) -> Vec:
    """Factor ``i`` (a rotation about its line) applied to the point ``x`` (``sense`` -1: its
    inverse)."""
    u, p = chain.direction[i], chain.point[i]
    angle = q[..., chain.order[i]]
    c, s = np.cos(angle), sense * np.sin(angle)
    moved = rotate_components(u, c, s, tuple(xj - pj for xj, pj in zip(x, p, strict=True)))  # type: ignore[arg-type]
    return tuple(m + pj for m, pj in zip(moved, p, strict=True))  # type: ignore[return-value]


def _linear_axes_cramer(chain: Chain, q: np.ndarray, tip: np.ndarray) -> Vec:
    """`linear_axes` for any order of the factors: the tip is b + sum_i d_i c_i, b the home tip
    carried by the rotations, c_i slide i's direction turned by the rotations left of it."""
    b: Vec = tuple(float(v) for v in chain.tool_home[:3, 3])  # type: ignore[assignment]
    columns: dict[int, Vec] = {}
    for i in reversed(range(5)):
        a = chain.order[i]
        if chain.is_linear[a]:
            columns[a] = tuple(float(v) for v in chain.direction[i])  # type: ignore[assignment]
            continue
        u, p = chain.direction[i], chain.point[i]
        c, s = np.cos(q[..., a]), np.sin(q[..., a])
        moved = rotate_components(u, c, s, tuple(bj - pj for bj, pj in zip(b, p, strict=True)))  # type: ignore[arg-type]
        b = tuple(x + pj for x, pj in zip(moved, p, strict=True))  # type: ignore[assignment]
        columns = {k: rotate_components(u, c, s, v) for k, v in columns.items()}
    r: Vec = tuple(tip[..., j] - b[j] for j in range(3))  # type: ignore[assignment]
    n12, n20, n01 = (
        _cross(columns[1], columns[2]),
        _cross(columns[2], columns[0]),
        _cross(columns[0], columns[1]),
    )
    inverse_det = 1.0 / _dot(columns[0], n12)
    return _dot(r, n12) * inverse_det, _dot(r, n20) * inverse_det, _dot(r, n01) * inverse_det


def _finish(
    chain: Chain,
    tip: np.ndarray,
    alpha: np.ndarray,
    beta: np.ndarray,
    check_limits: bool,
    all_violations: bool,
) -> np.ndarray:
    q = np.zeros((*tip.shape[:-1], 5))
    q[..., chain.pole_axis] = alpha
    q[..., chain.tilt_axis] = beta
    q[..., 0], q[..., 1], q[..., 2] = linear_axes(chain, q, tip)
    if check_limits:
        check_travel(chain, q, all_violations=all_violations)
    return q


# --- independent poses ----------------------------------------------------------------------


def inverse_kinematics(
    chain: Chain,
    tool_in_workpiece: np.ndarray,
    tool_axis: np.ndarray | None = None,
    *,
    branch: int | None = 1,
    near_rad: tuple[float | np.ndarray | None, float | np.ndarray | None] | None = None,
    check_limits: bool = True,
    all_violations: bool = False,
) -> np.ndarray:
    """Axis values for independent tool poses in the workpiece frame (no path continuity).

    Parameters
    ----------
    chain : Chain
    tool_in_workpiece, tool_axis : array_like
        Tips ``(..., 3)`` mm with unit tool axes ``(..., 3)``, or frames ``(..., 4, 4)`` whose z
        column is the tool axis (as `machine_sim.machine.kinematics.inverse_kinematics`).
    branch : {1, -1, None}
        Sign of sin β (β the tilt axis). None takes branch +1 where it is within travel and
        -1 elsewhere.
    near_rad : (float or array_like, float or array_like), optional
        Values (scalars, or per pose (...)) near which the pole and tilt axes take their
        turn count (None: the default); default 0 for a continuous axis, the middle of its
        travel otherwise. At
        the exact pole the pole axis is held at its value.

    Returns
    -------
    q : ndarray, shape (..., 5)
        In the order of ``chain.axis_names``.

    Raises
    ------
    UnreachablePoseError
        An orientation outside the reachable cone, or an axis value outside travel.
    """
    if branch not in (1, -1, None):
        raise PoseInputError(f"branch = {branch!r}: expected 1, -1 or None (the sign of sin β)")
    tip, axis = as_pose(tool_in_workpiece, tool_axis)
    branches = (1, -1) if branch is None else (branch,)
    alpha2, beta2, g2 = rotary_solutions(chain, axis, branches)
    _raise_unreachable(chain, axis, g2)
    near_pole, near_tilt = near_rad or (None, None)
    near = (
        _centre(chain, chain.pole_axis) if near_pole is None else near_pole,
        _centre(chain, chain.tilt_axis) if near_tilt is None else near_tilt,
    )
    alpha2, beta2 = _near(alpha2, near[0]), _near(beta2, near[1])
    u1 = chain.direction[chain.rotary_factors[0]]
    pole = np.flatnonzero(_sine_to(axis, u1).ravel() < _EXACT_POLE_SIN)
    if pole.size:  # hold the pole axis at its near value; the best tilt for it
        flat_alpha, flat_beta = alpha2.reshape(len(branches), -1), beta2.reshape(len(branches), -1)
        held = np.broadcast_to(near[0], axis.shape[:-1]).ravel()[pole]
        flat_alpha[:, pole] = held
        tilt = _best_tilt(chain, axis.reshape(-1, 3)[pole], held)
        flat_beta[:, pole] = _near(tilt, np.broadcast_to(near[1], axis.shape[:-1]).ravel()[pole])
    if branch is not None:
        return _finish(chain, tip, alpha2[0], beta2[0], check_limits, all_violations)
    q_plus = _finish(chain, tip, alpha2[0], beta2[0], False, False)
    inside = np.all(
        (q_plus >= chain.travel_min - _TRAVEL_ATOL) & (q_plus <= chain.travel_max + _TRAVEL_ATOL),
        axis=-1,
    )
    alpha, beta = np.where(inside, alpha2[0], alpha2[1]), np.where(inside, beta2[0], beta2[1])
    return _finish(chain, tip, alpha, beta, check_limits, all_violations)


# --- paths: branch tracks -------------------------------------------------------------------


def _wrapped_distance(x: np.ndarray, y: np.ndarray | float) -> np.ndarray:
    """|x - y| modulo 2 pi, in [0, pi]."""
    return np.abs((x - y + np.pi) % _TWO_PI - np.pi)


def _sine_to(axis: np.ndarray, u: np.ndarray) -> np.ndarray:
    """|k × u| for unit tool axes ``(..., 3)`` and the constant unit ``u``: the sine of the
    angle between them, exact near 0 (no 1 - cos²), components that ``u`` zeroes skipped."""
    k: Vec = (axis[..., 0], axis[..., 1], axis[..., 2])
    w = [float(v) for v in u]
    squares = np.zeros(axis.shape[:-1])
    for i in range(3):
        j, m = (i + 1) % 3, (i + 2) % 3
        if w[j] == 0.0 and w[m] == 0.0:
            continue
        component = w[j] * k[m] - w[m] * k[j]
        squares += component * component
    return np.sqrt(squares)


def _principal_distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """`_wrapped_distance` for angles both in (-pi, pi] (the raw solutions): min(|d|, 2 pi -
    |d|), without the modulo."""
    d = np.abs(x - y)
    return np.minimum(d, _TWO_PI - d)


def _unwrap(x: np.ndarray) -> np.ndarray:
    """``np.unwrap(x, period=2 pi, axis=-1)`` for angles in (-pi, pi]: each step taken in
    [-pi, pi), the turns added by a cumulative sum (one pass, no general-period bookkeeping)."""
    turns = np.floor((np.diff(x, axis=-1) + np.pi) / _TWO_PI)
    out = x.copy()
    out[..., 1:] -= _TWO_PI * np.cumsum(turns, axis=-1)
    return out


def _branch_tracks(
    alpha2: np.ndarray, beta2: np.ndarray, held: np.ndarray | None, unwrap_beta: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two continuous tracks through the solutions of the held samples (B, N).

    Between consecutive samples the pairing of the two solutions with the two tracks is the
    one with the smaller total angle change (the labels swap where the solutions meet, g = 0).
    Returns the α and β tracks, shape (2, B, N), unwrapped (β only with ``unwrap_beta``: a
    tilt axis of less than a turn is put in its window afterwards), and the branch (±1) of
    track 0.
    """
    if held is None:  # every sample solved: each holds itself
        a, b = alpha2, beta2
    else:
        a = np.take_along_axis(alpha2, np.broadcast_to(held, alpha2.shape), axis=-1)
        b = np.take_along_axis(beta2, np.broadcast_to(held, beta2.shape), axis=-1)
    step = (slice(None), slice(1, None))
    back = (slice(None), slice(None, -1))
    same = (
        _principal_distance(a[0][step], a[0][back])
        + _principal_distance(b[0][step], b[0][back])
        + _principal_distance(a[1][step], a[1][back])
        + _principal_distance(b[1][step], b[1][back])
    )
    cross = (
        _principal_distance(a[1][step], a[0][back])
        + _principal_distance(b[1][step], b[0][back])
        + _principal_distance(a[0][step], a[1][back])
        + _principal_distance(b[0][step], b[1][back])
    )
    parity = np.pad(np.cumsum(cross < same, axis=-1) % 2 == 1, ((0, 0), (1, 0)))
    alpha = np.stack((np.where(parity, a[1], a[0]), np.where(parity, a[0], a[1])))
    beta = np.stack((np.where(parity, b[1], b[0]), np.where(parity, b[0], b[1])))
    return (
        _unwrap(alpha),
        _unwrap(beta) if unwrap_beta else beta,
        np.where(parity, -1, 1),
    )


def _start_tracks(
    alpha: np.ndarray,
    beta: np.ndarray,
    branch0: np.ndarray,
    first: np.ndarray,
    branch: int | None,
    start: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Tracks reordered so that track 0 is taken at the first solved sample ``first`` (B,):
    the given branch, or the candidate α + 2 pi m nearest ``start[0]``; its turns follow."""
    rows = np.arange(alpha.shape[1])
    at_first = alpha[:, rows, first]  # (2, B)
    if branch is None:
        swap = _wrapped_distance(at_first[1], start[0]) < _wrapped_distance(at_first[0], start[0])
    else:
        swap = branch0[rows, first] != branch
    alpha = np.where(swap[None, :, None], alpha[::-1], alpha)
    beta = np.where(swap[None, :, None], beta[::-1], beta)
    alpha = alpha + _TWO_PI * np.round((start[0] - alpha[:, rows, first]) / _TWO_PI)[..., None]
    beta = beta + _TWO_PI * np.round((start[1] - beta[:, rows, first]) / _TWO_PI)[..., None]
    return alpha, beta


# --- paths: the pole cones ------------------------------------------------------------------


@dataclass(frozen=True)
class _Cones:
    """The pole cones of (B, N) paths: cone k spans samples first[k]..last[k] of path[k]."""

    path: np.ndarray
    first: np.ndarray
    last: np.ndarray
    entered: np.ndarray
    leaves: np.ndarray
    lam_left: np.ndarray
    lam_right: np.ndarray
    available_before: np.ndarray
    available_after: np.ndarray


def _find_cones(lam: np.ndarray, solved: np.ndarray, outside: np.ndarray) -> _Cones:
    """Runs of unsolved samples and their boundaries in λ (as `kinematics._blend_cones`)."""
    n = lam.shape[-1]
    inside = ~solved
    starts = inside & ~np.pad(inside[:, :-1], ((0, 0), (1, 0)))
    ends = inside & ~np.pad(inside[:, 1:], ((0, 0), (0, 1)))
    path, first = np.nonzero(starts)
    _, last = np.nonzero(ends)
    index = np.arange(n)
    unsolved_before = np.maximum.accumulate(np.where(inside, index, -1), axis=-1)
    unsolved_after = np.flip(
        np.minimum.accumulate(np.flip(np.where(inside, index, n), -1), axis=-1), -1
    )
    entered, leaves = first > 0, last < n - 1
    lam_left, lam_right = lam[path, first].copy(), lam[path, last].copy()
    e, x = np.flatnonzero(entered), np.flatnonzero(leaves)
    lam_left[e] = crossing(lam, outside, path[e], first[e] - 1, outside_at_lo=True)
    lam_right[x] = crossing(lam, outside, path[x], last[x], outside_at_lo=False)
    lam_left[~entered] = lam[path[~entered], 0]
    lam_right[~leaves] = lam[path[~leaves], n - 1]
    before = np.maximum(first - 1, 0)
    after = np.minimum(last + 1, n - 1)
    return _Cones(
        path,
        first,
        last,
        entered,
        leaves,
        lam_left,
        lam_right,
        np.where(entered, before - unsolved_before[path, before], 0),
        np.where(leaves, unsolved_after[path, after] - after, 0),
    )


def _cone_states(lam: np.ndarray, track: np.ndarray, cones: _Cones) -> tuple[np.ndarray, ...]:
    """(value, d/dλ, d²/dλ²) of ``track`` (B, N) at each cone's entry and exit, (K, 3) each;
    zero where the path starts or ends in the cone."""
    left = np.zeros((cones.path.size, 3))
    right = np.zeros((cones.path.size, 3))
    e, x = np.flatnonzero(cones.entered), np.flatnonzero(cones.leaves)
    left[e] = one_sided_state(
        lam,
        track,
        cones.path[e],
        cones.first[e] - 1,
        -1,
        cones.available_before[e],
        cones.lam_left[e],
    )
    right[x] = one_sided_state(
        lam,
        track,
        cones.path[x],
        cones.last[x] + 1,
        1,
        cones.available_after[x],
        cones.lam_right[x],
    )
    return left, right


def _transitions(
    width: np.ndarray, left: list[np.ndarray], right: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """For each cone and track a before it: the track b after it and the turns added.

    The exit value taken is the candidate R_b + 2 pi m nearest L_a + Δ*_ab, Δ* the change that
    minimises ∫ α'² of the blend (``docs/kinematics.md``, step 3); shapes (K, 2)."""
    best = np.zeros((width.size, 2), dtype=int)
    turns = np.zeros((width.size, 2))
    for a in range(2):
        residual, increment = [], []
        for b in range(2):
            change = best_change(width, left[a], right[b], layer_widths(width, left[a], right[b]))
            target = left[a][:, 0] + change - right[b][:, 0]
            m = np.round(target / _TWO_PI)
            increment.append(m)
            residual.append(np.abs(target - _TWO_PI * m))
        best[:, a] = residual[1] < residual[0]
        turns[:, a] = np.where(best[:, a] == 1, increment[1], increment[0])
    return best, turns


def _run_states(
    cones: _Cones, best: np.ndarray, alpha_turns: np.ndarray, beta_turns: np.ndarray
) -> np.ndarray:
    """(track, α turns, β turns) of the solved run after each cone, (K, 3): a 2-state walk
    along each path's cones (a few per path; scalar work per cone)."""
    after = np.zeros((cones.path.size, 3))
    paths, entered = cones.path.tolist(), cones.entered.tolist()
    best_l, alpha_l, beta_l = best.tolist(), alpha_turns.tolist(), beta_turns.tolist()
    state = (0, 0.0, 0.0)
    for k in range(len(paths)):
        if k == 0 or paths[k] != paths[k - 1]:
            state = (0, 0.0, 0.0)  # the first solved run of the path
        if entered[k]:
            a = state[0]
            state = (best_l[k][a], state[1] + alpha_l[k][a], state[2] + beta_l[k][a])
        after[k] = state
    return after


def _apply_cones(
    chain: Chain,
    axis: np.ndarray,
    lam: np.ndarray,
    alpha: np.ndarray,
    beta: np.ndarray,
    cones: _Cones,
) -> tuple[np.ndarray, np.ndarray]:
    """α and β (B, N) with the branch and turns re-chosen after each cone and the quintic
    blend of α (β its best tilt) inside each cone."""
    n = lam.shape[-1]
    states = [_cone_states(lam, alpha[t], cones) for t in range(2)]
    width = cones.lam_right - cones.lam_left
    best, alpha_turns = _transitions(width, [s[0] for s in states], [s[1] for s in states])
    before, after = np.maximum(cones.first - 1, 0), np.minimum(cones.last + 1, n - 1)
    beta_turns = np.stack(
        [
            np.round((beta[a][cones.path, before] - beta[best[:, a], cones.path, after]) / _TWO_PI)
            for a in range(2)
        ],
        axis=-1,
    )
    run = np.vstack((np.zeros((1, 3)), _run_states(cones, best, alpha_turns, beta_turns)))
    marker = np.zeros(lam.shape, dtype=int)
    exits = np.flatnonzero(cones.leaves)
    marker[cones.path[exits], cones.last[exits] + 1] = exits + 1
    run_id = np.maximum.accumulate(marker, axis=-1)
    state = run[run_id]  # (B, N, 3): the run each sample belongs to (cones: the run before)
    track = state[..., 0] == 1
    alpha_out = np.where(track, alpha[1], alpha[0]) + _TWO_PI * state[..., 1]
    beta_out = np.where(track, beta[1], beta[0]) + _TWO_PI * state[..., 2]

    k = np.arange(cones.path.size)
    prior = run[run_id[cones.path, before]]
    left = np.stack([s[0] for s in states])[prior[:, 0].astype(int), k]
    right = np.stack([s[1] for s in states])[run[k + 1, 0].astype(int), k]
    left[:, 0] += _TWO_PI * prior[:, 1]
    right[:, 0] += _TWO_PI * run[k + 1, 1]
    right[~cones.leaves] = left[~cones.leaves] * (1.0, 0.0, 0.0)
    left[~cones.entered] = right[~cones.entered] * (1.0, 0.0, 0.0)

    starts = np.zeros(lam.shape, dtype=int)
    starts[cones.path, cones.first] = 1
    ends = np.zeros(lam.shape, dtype=int)
    ends[cones.path, cones.last] = 1
    inside = (np.cumsum(starts, -1) - np.cumsum(ends, -1) + ends) > 0
    rows, cols = np.nonzero(inside)
    cone = np.cumsum(starts.ravel())[inside.ravel()] - 1
    safe = np.where(width > 0.0, width, 1.0)[cone]
    t = np.clip((lam[rows, cols] - cones.lam_left[cone]) / safe, 0.0, 1.0)
    layers = layer_widths(width, left, right)
    blended = quintic_blend(
        t, width[cone], left[cone], right[cone], (layers[0][cone], layers[1][cone])
    )
    alpha_out[rows, cols] = blended
    tilt = _best_tilt(chain, axis[rows, cols], blended)
    beta_out[rows, cols] = _near(tilt, beta_out[rows, cols])
    return alpha_out, beta_out


def _solve_path(
    chain: Chain,
    solutions: tuple[np.ndarray, np.ndarray],
    axis: np.ndarray,
    lam: np.ndarray,
    solved: np.ndarray,
    outside: np.ndarray,
    branch: int | None,
    start: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """α, β along (B, N) paths (tool axes ``axis`` (B, N, 3); ``solutions`` the two
    branches' α and β from `rotary_solutions`, (2, B, N) each)."""
    alpha2, beta2 = solutions
    first = np.argmax(solved, axis=-1)
    held = None
    if not solved.all():
        index = np.arange(lam.shape[-1])
        before = np.maximum.accumulate(np.where(solved, index, -1), axis=-1)
        held = np.where(before < 0, first[:, None], before)
    alpha, beta, branch0 = _branch_tracks(
        alpha2, beta2, held, bool(chain.continuous[chain.tilt_axis])
    )
    alpha, beta = _start_tracks(alpha, beta, branch0, first, branch, start)
    if np.all(solved):
        return alpha[0], _tilt_window(chain, beta[0])
    cones = _find_cones(lam, solved, outside)
    alpha_out, beta_out = _apply_cones(chain, axis, lam, alpha, beta, cones)
    none = ~solved.any(axis=-1)
    if np.any(none):
        alpha_out[none] = start[0]
        beta_out[none] = _near(_best_tilt(chain, axis[none], alpha_out[none]), start[1])
    return alpha_out, _tilt_window(chain, beta_out)


def _tilt_window(chain: Chain, beta: np.ndarray) -> np.ndarray:
    """β as is on a continuous tilt axis; otherwise in the turn centred on its travel.

    A tilt axis with less than a turn of travel has one value per orientation inside it: a
    path whose β leaves that window leaves the travel, and the travel check says so, instead
    of β unwinding a turn (as a random batch of poses read as a path would make it)."""
    if chain.continuous[chain.tilt_axis]:
        return beta
    centre = _centre(chain, chain.tilt_axis)
    return centre + (beta - centre + np.pi) % _TWO_PI - np.pi


def inverse_kinematics_path(
    chain: Chain,
    tool_in_workpiece: np.ndarray,
    tool_axis: np.ndarray | None = None,
    *,
    start_rad: float | None = None,
    branch: int | None = None,
    pole_half_angle_rad: float | None = None,
    path_parameter: np.ndarray | None = None,
    check_limits: bool = True,
    all_violations: bool = False,
) -> np.ndarray:
    """Axis values along tool paths: branch and turns by continuity, the pole rule in cones.

    The general form of `machine_sim.machine.kinematics.inverse_kinematics_path` (same
    arguments; ``start_rad`` is its ``c_start_rad`` for the pole axis). On the AC trunnion it
    gives the same axis values.

    Parameters
    ----------
    chain : Chain
    tool_in_workpiece, tool_axis : array_like, shape (..., N, 3) or (..., N, 4, 4)
    start_rad : float, optional
        The first solved sample takes the pole-axis candidate nearest this (default 0 for a
        continuous axis, the middle of its travel otherwise); the tilt axis starts nearest the
        middle of its travel.
    branch : {None, 1, -1}
        Force the sign of sin β at that sample; later samples follow by continuity.
    pole_half_angle_rad : float, optional
        Default ``chain.pole_half_angle_rad``.
    path_parameter : array_like, shape (..., N), optional
        Strictly increasing λ in which the blend is defined; default the sample index.
    check_limits, all_violations : bool

    Returns
    -------
    q : ndarray, shape (..., N, 5)

    Raises
    ------
    UnreachablePoseError
        An unreachable orientation, or an axis value outside travel.
    """
    if branch not in (1, -1, None):
        raise PoseInputError(f"branch = {branch!r}: expected 1, -1 or None (the sign of sin β)")
    h = chain.pole_half_angle_rad if pole_half_angle_rad is None else pole_half_angle_rad
    if not (np.isfinite(h) and 0.0 <= h < np.pi / 4):
        raise PoseInputError(f"pole_half_angle_rad = {h!r}: expected 0 <= value < pi/4")
    start0 = _centre(chain, chain.pole_axis) if start_rad is None else float(start_rad)
    if not np.isfinite(start0):
        raise PoseInputError(f"start_rad = {start_rad!r}: expected a finite angle")
    tip, axis = as_pose(tool_in_workpiece, tool_axis)
    if tip.ndim < 2:
        raise PoseInputError(f"tool path: shape {tip.shape}; expected (..., N, 3) samples")
    alpha2, beta2, g2 = rotary_solutions(chain, axis)
    _raise_unreachable(chain, axis, g2)
    shape, n = axis.shape[:-1], axis.shape[-2]
    u1 = chain.direction[chain.rotary_factors[0]]
    cos_pole = np.abs(_pole_cosine(chain, axis))
    sin_pole = _sine_to(axis, u1)
    solved = (np.arctan2(sin_pole, cos_pole) >= h) & (sin_pole >= _EXACT_POLE_SIN)
    lam = as_path_parameter(path_parameter, shape)
    alpha, beta = _solve_path(
        chain,
        (alpha2.reshape(2, -1, n), beta2.reshape(2, -1, n)),
        axis.reshape(-1, n, 3),
        lam.reshape(-1, n),
        solved.reshape(-1, n),
        (np.cos(h) - cos_pole).reshape(-1, n),
        branch,
        (start0, _centre(chain, chain.tilt_axis)),
    )
    return _finish(
        chain, tip, alpha.reshape(shape), beta.reshape(shape), check_limits, all_violations
    )
