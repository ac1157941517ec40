"""The motion statements of the APT CL reader (`machine_sim.programs.apt`): GOTO, GODLTA,
CIRCLE, MSYS, TLAXIS, DELAY and FEDRAT, each applied to the reader's `State` (the meaning of
each: the reader's module docstring)."""

from __future__ import annotations

import re

import numpy as np

from machine_sim.programs._apt_state import (
    ARC_RADIUS_TOL_MM,
    ARC_RADIUS_TOL_REL,
    MM_PER_INCH,
    UNIT_TOL,
    Arc,
    State,
    numbers,
    pose,
    unit,
)
from machine_sim.programs.arcs import arc_sweep
from machine_sim.programs.program import MAX_DWELL_S, MIN_FEED, program_error

__all__ = ["circle", "delay", "fedrat", "godlta", "goto", "msys", "tlaxis"]


def godlta(state: State, args: str, line: int, source: str) -> None:
    """``GODLTA/dx, dy, dz`` (a move by that much, in the frame the points are given in) or
    ``GODLTA/d`` (d along the tool axis): a GOTO to the point it reaches."""
    values = numbers(args, line, "GODLTA", source)
    if len(values) not in (1, 3):
        raise program_error(
            source, line, "GODLTA", f"{len(values)} numbers; expected dx,dy,dz or d"
        )
    if state.start is None:
        raise program_error(source, line, "GODLTA", "a move by an increment before any point")
    scale = MM_PER_INCH if state.inch else 1.0
    here = state.tips[-1] if state.tips else state.start[0]
    if len(values) == 1:
        step = values[0] * scale * state.axis
    else:
        step = state.rotation @ (np.array(values) * scale)
    _move_to(state, here + step, line, source)


def goto(state: State, args: str, line: int, source: str) -> None:
    tip = pose(numbers(args, line, "GOTO", source), state, line, "GOTO", source)
    state.run_rapid, state.run_arc = state.rapid_next, state.arc
    _move_to(state, tip, line, source)
    state.more_points = True


def _move_to(state: State, tip: np.ndarray, line: int, source: str) -> None:
    """A move to ``tip`` (part frame) with the axis in force, or the start where none is."""
    if state.start is None:
        if state.arc is not None:
            raise program_error(source, state.arc.line, "CIRCLE", "an arc before any point")
        state.start = (tip, state.axis)
        state.rapid_next = False
        return
    rapid = state.rapid_next
    if not rapid and not np.isfinite(state.feed_mm_min):
        raise program_error(source, line, "GOTO", "a feed move before any FEDRAT")
    if state.arc is not None:
        if rapid:
            raise program_error(source, line, "GOTO", "a RAPID ends the CIRCLE before it")
        state.arcs[len(state.tips)] = _arc_of(
            state.arc, state.tips[-1] if state.tips else state.start[0], tip, line, source
        )
        state.arc = None
    state.tips.append(tip)
    state.axes.append(state.axis)
    state.kinds.append("rapid" if rapid else "feed")
    state.feeds.append(np.nan if rapid else state.feed_mm_min)
    state.lines.append(line)
    state.rapid_next = False


def _arc_of(
    arc: Arc, p0: np.ndarray, p1: np.ndarray, line: int, source: str
) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre (at the start's height along the axis), axis and sweep of a CIRCLE's arc."""
    n = arc.axis
    center = arc.center + float((p0 - arc.center) @ n) * n
    sweep, r0, r1 = (float(v[0]) for v in arc_sweep(p0[None], p1[None], center[None], n[None]))
    tol = max(ARC_RADIUS_TOL_MM, ARC_RADIUS_TOL_REL * arc.radius_mm)
    for name, r in (("start", r0), ("end", r1)):
        if abs(r - arc.radius_mm) > tol:
            raise program_error(
                source,
                arc.line,
                "CIRCLE",
                f"the arc's {name} (line {line} ends it) is {r:.4f} mm from its axis; the "
                f"radius is {arc.radius_mm:.4f} mm: not an arc through the points",
            )
    return center, n, sweep


def circle(state: State, args: str, line: int, source: str) -> None:
    values = numbers(args, line, "CIRCLE", source)
    if len(values) < 7 or values[6] <= 0.0:
        raise program_error(
            source, line, "CIRCLE", f"{args.strip()!r}: expected xc,yc,zc,i,j,k,r[,...], r > 0"
        )
    if state.arc is not None:
        raise program_error(source, line, "CIRCLE", "a second CIRCLE before the GOTO ending one")
    scale = MM_PER_INCH if state.inch else 1.0
    axis = state.rotation @ unit(values[3:6], line, "CIRCLE", source)
    center = state.to_part(np.array(values[:3]) * scale)
    state.arc = Arc(center, axis, values[6] * scale, line)


def msys(state: State, args: str, line: int, source: str) -> None:
    values = numbers(args, line, "MSYS", source)
    if len(values) != 9:
        raise program_error(
            source, line, "MSYS", f"{len(values)} numbers; expected x0,y0,z0,xi,xj,xk,yi,yj,yk"
        )
    x, y = np.array(values[3:6]), np.array(values[6:9])
    frame = np.column_stack((x, y, np.cross(x, y)))
    if not np.allclose(frame.T @ frame, np.eye(3), atol=UNIT_TOL):
        raise program_error(source, line, "MSYS", "its X and Y axes are not orthonormal (to 1e-4)")
    scale = MM_PER_INCH if state.inch else 1.0
    origin = np.array(values[:3]) * scale
    identity = not origin.any() and np.array_equal(frame, np.eye(3))
    state.origin, state.rotation, state.msys = origin, frame, None if identity else line
    state.axis = frame[:, 2]  # the local +z until a GOTO or TLAXIS gives the axis


def tlaxis(state: State, args: str, line: int, source: str) -> None:
    parts = [a.strip() for a in args.split(",") if a.strip()]
    if len(parts) != 3 or any(re.fullmatch(r"[-+0-9.eE]+", a) is None for a in parts):
        raise program_error(
            source, line, f"TLAXIS/{args.strip()}", "expected TLAXIS/i,j,k (a fixed tool axis); "
            "the forms that leave the axis to the post (NORMPS, ATANGL, ...) are not supported: "
            "output the tool axis on each GOTO"
        )  # fmt: skip
    state.axis = state.rotation @ unit(
        numbers(args, line, "TLAXIS", source), line, "TLAXIS", source
    )


def delay(state: State, args: str, line: int, source: str) -> None:
    values = numbers(args, line, "DELAY", source) if "REV" not in args.upper() else []
    if len(values) != 1 or not 0.0 <= values[0] <= MAX_DWELL_S:
        raise program_error(
            source,
            line,
            f"DELAY/{args.strip()[:24]}",
            f"expected DELAY/t, a dwell of 0 <= t <= {MAX_DWELL_S:g} seconds (a day)",
        )
    state.stops[state.point] = state.stops.get(state.point, 0.0) + values[0]


def fedrat(state: State, args: str, line: int, source: str) -> None:
    parts = [a.strip().upper() for a in args.split(",") if a.strip()]
    units = [p for p in parts if p in ("MMPM", "IPM")]
    values = numbers(",".join(p for p in parts if p not in ("MMPM", "IPM")), line, "FEDRAT", source)
    if len(values) != 1 or len(units) > 1 or values[0] < MIN_FEED:
        raise program_error(
            source,
            line,
            "FEDRAT",
            f"{args.strip()[:40]!r}: expected f[,MMPM|IPM], f >= {MIN_FEED:g} (a move of 1 mm "
            "at a slower feed would take over 1 000 min)",
        )
    inch = units[0] == "IPM" if units else state.inch
    state.feed_mm_min = values[0] * (MM_PER_INCH if inch else 1.0)
