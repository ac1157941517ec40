"""The charts a program's corners are blended in, and the poses of points in them.

A chart is coordinates in which a mode's straight moves are straight lines at constant rate
(`machine_sim.programs.mode_blend`'s table): ``q`` the five axis values (mode axis; TCP off),
``tcp`` the tip (mm) with A and C (rad), ``vector`` the tip with the tool axis's exponential
chart at a base ``k_c`` (the corner's tool axis). A point is six coordinates (q: five and a
zero). Codes: `CHARTS`.
"""

from __future__ import annotations

import numpy as np

from machine_sim.machine.kinematics import forward_kinematics, linear_axes_mm
from machine_sim.machine.model import Machine
from machine_sim.programs.interpolate import tool_axis

__all__ = [
    "CHARTS",
    "chart_points",
    "chart_pose",
    "chart_rows",
    "chart_tip_axis",
    "q_pose",
    "sphere_exp",
    "sphere_log",
    "tcp_pose",
]

CHARTS = ("none", "q", "tcp", "vector")
NONE, Q, TCP, VECTOR = 0, 1, 2, 3
_SMALL_ANGLE = 1e-8  # below it, sin θ / θ and θ / sin θ are 1 to within 1e-17


def sphere_exp(k_c: np.ndarray, v: np.ndarray) -> np.ndarray:
    """exp_{k_c}(v): the unit vector at angle |v| from ``k_c`` towards the tangent ``v``."""
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    small = theta < _SMALL_ANGLE
    sinc = np.where(small, 1.0, np.sin(theta) / np.where(small, 1.0, theta))
    k = np.cos(theta) * k_c + sinc * v
    return k / np.linalg.norm(k, axis=-1, keepdims=True)


def sphere_log(k_c: np.ndarray, p: np.ndarray) -> np.ndarray:
    """log_{k_c}(p): the tangent at ``k_c`` of length the angle to ``p``, towards it."""
    dot = np.sum(k_c * p, axis=-1, keepdims=True)
    u = p - dot * k_c
    sin = np.linalg.norm(u, axis=-1, keepdims=True)
    theta = np.arctan2(sin, dot)
    small = sin < _SMALL_ANGLE
    return np.where(small, 1.0, theta / np.where(small, 1.0, sin)) * u


def chart_pose(
    machine: Machine, chart: np.ndarray, x: np.ndarray, k_c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tip, tool axis ``(..., 3)`` and axis values ``(..., 5)`` (NaN in the vector chart) of
    chart coordinates ``x`` ``(..., 6)``; ``chart`` and ``k_c`` broadcast against x's rows."""
    shape = x.shape[:-1]
    chart = np.broadcast_to(chart, shape).ravel()
    x, k_c = x.reshape(-1, 6), np.broadcast_to(k_c, (*shape, 3)).reshape(-1, 3)
    if len(chart) and np.all(chart == TCP):
        # One chart, TCP (a program in mode tcp): the same values as the rows picked below.
        tip, ac = x[:, :3], x[:, 3:5]
        q = np.concatenate((linear_axes_mm(machine, tip, ac), ac), axis=1)
        axis = tool_axis(machine, q)
        return tip.reshape(*shape, 3), axis.reshape(*shape, 3), q.reshape(*shape, 5)
    tip, axis = np.empty((len(x), 3)), np.empty((len(x), 3))
    q = np.full((len(x), 5), np.nan)
    rows = chart == Q
    if rows.any():
        q[rows] = x[rows, :5]
        tip[rows], axis[rows] = forward_kinematics(machine, q[rows])
    rows = chart == TCP
    if rows.any():
        tip[rows], ac = x[rows, :3], x[rows, 3:5]
        q[rows] = np.concatenate((linear_axes_mm(machine, tip[rows], ac), ac), axis=1)
        axis[rows] = tool_axis(machine, q[rows])
    rows = chart == VECTOR
    if rows.any():
        tip[rows] = x[rows, :3]
        axis[rows] = sphere_exp(k_c[rows], x[rows, 3:])
    return tip.reshape(*shape, 3), axis.reshape(*shape, 3), q.reshape(*shape, 5)


def chart_tip_axis(
    machine: Machine, chart: np.ndarray, x: np.ndarray, k_c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """`chart_pose`'s tip and tool axis alone: in the tcp chart without solving for X, Y, Z (the
    same values, `tcp_pose`), which a search measuring blends does not need."""
    if np.all(np.asarray(chart) == TCP):
        return tcp_pose(machine, x)
    tip, axis, _ = chart_pose(machine, chart, x, k_c)
    return tip, axis


def tcp_pose(machine: Machine, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip and tool axis of tcp chart coordinates ``x`` (…, 6): `chart_pose`'s, without solving
    for X, Y, Z (the tool axis turns with A and C alone)."""
    q = np.zeros((*x.shape[:-1], 5))
    q[..., 3:5] = x[..., 3:5]
    return x[..., :3], tool_axis(machine, q)


def q_pose(machine: Machine, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tip and tool axis of q chart coordinates ``x`` (…, 6): forward kinematics."""
    shape = x.shape[:-1]
    tip, axis = forward_kinematics(machine, x.reshape(-1, 6)[:, :5])
    return tip.reshape(*shape, 3), axis.reshape(*shape, 3)


def chart_points(
    chart: int, tip: np.ndarray, axis: np.ndarray, q: np.ndarray, k_c: np.ndarray
) -> np.ndarray:
    """Points ``(…, 6)`` in ``chart`` (the vector chart at bases ``k_c``)."""
    out = np.zeros((*tip.shape[:-1], 6))
    if chart == Q:
        out[..., :5] = q
    elif chart == TCP:
        out[..., :3], out[..., 3:5] = tip, q[..., 3:]
    else:
        out[..., :3], out[..., 3:] = tip, sphere_log(k_c, axis)
    return out


def chart_rows(
    chart: np.ndarray, tip: np.ndarray, axis: np.ndarray, q: np.ndarray, k_c: np.ndarray
) -> np.ndarray:
    """`chart_points` with a chart a row: points ``(…, 6)`` of tips, tool axes ``(…, 3)`` and
    axis values ``(…, 5)`` (``chart`` and the vector chart's bases ``k_c`` broadcast against
    the rows)."""
    shape = tip.shape[:-1]
    chart = np.broadcast_to(chart, shape)
    k_c = np.broadcast_to(k_c, (*shape, 3))
    out = np.zeros((*shape, 6))
    rows = chart == Q
    out[rows, :5] = q[rows]
    rows = chart == TCP
    out[rows, :3], out[rows, 3:5] = tip[rows], q[rows][..., 3:]
    rows = chart == VECTOR
    out[rows, :3], out[rows, 3:] = tip[rows], sphere_log(k_c[rows], axis[rows])
    return out
