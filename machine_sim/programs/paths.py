"""A program run under one of the interpolations a controller could apply, as one pass.

`program_path(program, mode, machine, order)` returns a `ProgramPath` that the pipeline times
like any other pass: ``lines`` is one line of ``M`` pieces (the moves), and
``evaluate_line(0, sigma)`` gives the commanded tip, tool axis and (where the mode defines them)
axis values at path parameters σ ∈ [0, M]: move j = ⌊σ⌋ at t = σ - j.

What each mode does with a TCP-on straight move (G1 under M428 / G43.4, every APT GOTO):

======== ============================================================== ===================
mode     the move                                                        axis values
======== ============================================================== ===================
axis     straight in X, Y, Z, A, C between the end points' axis values    returned
tcp      tip straight, A and C linear (LinuxCNC TCP, Fanuc G43.4)         returned
vector   tip straight, tool axis on the great circle (TRAORI ORIVECT)    None: IK by the
mi       G4 slerp of the two poses (eq. 9); order 3-5: the de Casteljau    pipeline
         motion through consecutive poses (`_mi_pieces`); with blend, the
         corners between slerped moves blended (`corner_blend`)
======== ============================================================== ===================

In every mode, rapids (G0, RAPID) and moves programmed with TCP off are straight in the
machine's axis values: that is what the program asks for. Arcs (G2 / G3) follow their circle
in every mode - in the workpiece frame with TCP on (the tool axis with A, C linear in axis and
tcp, on the great circle in vector and mi), in the linear axes with TCP off (A, C linear).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

import g4
from machine_sim._arrays import freeze_fields
from machine_sim.errors import ScenarioError
from machine_sim.geometry.corner_blend import CornerBlends, blend_corners
from machine_sim.geometry.toolpath import BLEND_LABEL, LineSet, method_label
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import Machine
from machine_sim.programs._mi_pieces import MiPieces, build_mi_pieces
from machine_sim.programs.arcs import arc_points
from machine_sim.programs.chord import programmed_time
from machine_sim.programs.curved_blend import curved_corners
from machine_sim.programs.interpolate import (
    great_circle,
    great_circle_angle,
    joint_linear,
    tcp_linear,
)
from machine_sim.programs.mode_blend import (
    CHARTS,
    ModeBlends,
    blend_mode_corners,
    corner_reasons,
)
from machine_sim.programs.poses import ProgramPoses, linear_axes_mm, program_poses
from machine_sim.programs.program import Program, program_error

__all__ = ["MODES", "ProgramPath", "program_path"]

MODES = ("axis", "tcp", "vector", "mi")
_ORDERS = {"axis": (2,), "tcp": (2,), "vector": (2,), "mi": (2, 3, 4, 5)}
_LABELS = {
    "axis": "axis (joint space)",
    "tcp": "tcp (tip straight, A C linear)",
    "vector": "vector (tool axis on the great circle)",
}
# How each move is interpolated (module docstring).
_JOINT, _JOINT_ARC, _ARC, _MODE = 0, 1, 2, 3
_IN_BLEND = -1  # a sample inside a blended corner (`ProgramPath.evaluate_line`)
# The chart each mode's straight moves blend in (`mode_blend`); TCP-off moves in "q".
_CHART = {"axis": CHARTS.index("q"), "tcp": CHARTS.index("tcp"), "vector": CHARTS.index("vector")}
# The great circle between tool axes this close to antipodal (rad from pi) is not defined.
_ANTIPODAL = 1e-6


@dataclass(frozen=True, eq=False)
class ProgramPath:
    """A program's moves under one interpolation mode (module docstring)."""

    poses: ProgramPoses
    mode: str
    order: int
    lines: LineSet
    move_class: np.ndarray  # (M,) _JOINT, _JOINT_ARC, _ARC or _MODE
    # (P,) the poses as G4 elements, for mode mi (None in the other modes, which read none)
    elements: g4.Element | None
    mi: MiPieces | None = None
    method: str = field(default="program")
    blends: CornerBlends | None = None  # mi with its corners blended (`corner_blend`)
    # axis, tcp, vector with their corners blended within the path tolerance (`mode_blend`)
    mode_blends: ModeBlends | None = None
    # (M − 1,) why each corner keeps its exact stop, "" where it may blend (`corner_reasons`);
    # None where no path tolerance was asked for.
    corner_reason: np.ndarray | None = None
    # Moves merged away by G64 Q's naive CAM detector before blending (`naive_cam`).
    merged_moves: int = 0
    # Pieces a move: σ runs over [0, M · sub], move j over [j, j + 1] · sub (`subdivided`).
    sub: int = 1

    def __post_init__(self) -> None:
        freeze_fields(self, ("move_class",), None)

    @property
    def label(self) -> str:
        if self.blends is not None:
            return BLEND_LABEL
        if self.mode_blends is not None:
            return f"{_LABELS[self.mode]}, corners blended"
        return _LABELS.get(self.mode) or method_label("mi", self.order)

    @property
    def machine(self) -> Machine:
        return self.poses.machine

    @property
    def program(self) -> Program:
        return self.poses.program

    @property
    def n_moves(self) -> int:
        return self.program.n_moves

    def move_sigma(self, sigma: np.ndarray) -> np.ndarray:
        """The moves' parameter ``(N,)`` (move j = ⌊s⌋ at t = s − j, s in [0, M]) of path
        parameters ``sigma``: σ / `sub`."""
        return np.asarray(sigma, dtype=float).reshape(-1) / self.sub

    def move_index(self, sigma: np.ndarray) -> np.ndarray:
        """The move ``(N,)`` each path parameter falls in (move j = ⌊σ / sub⌋, the last at
        σ = M · sub)."""
        sig = self.move_sigma(sigma)
        return np.clip(np.floor(sig).astype(np.int64), 0, self.n_moves - 1)

    def subdivided(self, sub: int) -> ProgramPath:
        """This path with ``sub`` pieces a move, for a schedule whose fine grid (so many
        samples a piece) must resolve narrow blends: the same path, σ scaled by ``sub``."""
        lines = LineSet(self.n_moves * sub, np.array(["u"]), np.array([0.0]))
        return dataclasses.replace(self, lines=lines, sub=sub)

    def cutting(self, sigma: np.ndarray) -> np.ndarray:
        """``(N,)`` True where σ is in a move that cuts: not a rapid, not programmed with TCP
        off (positioning). The errors of a program are taken over these samples."""
        move = self.move_index(sigma)
        prog = self.program
        return np.asarray(~prog.is_rapid[move] & prog.tcp[1:][move])

    def feed_mm_min(
        self,
        sigma: np.ndarray,
        *,
        rapid_mm_min: float | None = None,
        rapid_deg_min: float | None = None,
    ) -> np.ndarray:
        """The programmed tip feed (mm/min) at path parameters ``sigma`` (N,): each move's
        `ProgrammedTime.tip_feed_mm_min` (G94, G93 and rapids alike), for a feed schedule
        that is a function of σ. Rapid rates as in `programmed_time`."""
        time = programmed_time(self.poses, rapid_mm_min=rapid_mm_min, rapid_deg_min=rapid_deg_min)
        return time.tip_feed_mm_min[self.move_index(sigma)]

    def rapid(self, sigma: np.ndarray) -> np.ndarray:
        """``(N,)`` True where σ is in a rapid (G0, RAPID): the planner times those by the
        joints' limits, not by a feed (`machine_sim.control.rapid`)."""
        return np.asarray(self.program.is_rapid[self.move_index(sigma)])

    @property
    def returns_axis_values(self) -> bool:
        """True where `evaluate_line` returns axis values (axis, tcp)."""
        return self.mode in ("axis", "tcp")

    def evaluate_line(
        self, line: int, sigma: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Tip, tool axis ``(N, 3)`` in the workpiece frame and axis values ``(N, 5)`` (or None)
        at path parameters ``sigma`` (N,) in [0, M]."""
        del line  # a program is one pass
        tip, axis, q = self._values(self.move_sigma(sigma))
        return tip, axis, (q if self.returns_axis_values else None)

    def _values(self, sig: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip, tool axis and axis values (NaN where a mode does not define them) at the
        moves' parameters ``sig`` (N,)."""
        move = np.clip(np.floor(sig).astype(np.int64), 0, self.n_moves - 1)
        t = np.clip(sig - move, 0.0, 1.0)
        tip, axis = np.zeros((len(sig), 3)), np.zeros((len(sig), 3))
        q = np.full((len(sig), 5), np.nan)
        kind = self.move_class[move]
        blends = self.mode_blends
        if blends is not None:
            # The rows inside a blend take the blend's pose: the moves' kernels skip them (a
            # kernel is row by row, so the other rows' values are the same).
            rows, tip_b, axis_b, q_b = blends.evaluate(sig)
            tip[rows], axis[rows], q[rows] = tip_b, axis_b, q_b
            kind = kind.copy()
            kind[rows] = _IN_BLEND
        for cls, kernel in (
            (_JOINT, self._joint),
            (_JOINT_ARC, self._joint_arc),
            (_ARC, self._arc),
            (_MODE, self._mode),
        ):
            rows = np.flatnonzero(kind == cls)
            if len(rows):
                tip[rows], axis[rows], q[rows] = kernel(move[rows], t[rows])
        if blends is not None and blends.curved is not None:
            # A blend beside an arc corrects the unblended path there (`curved_blend`).
            rows, corner, s = blends.curved_rows(sig)
            if len(rows):
                tip[rows], axis[rows], q[rows] = blends.curved_pose(
                    corner, s, tip[rows], axis[rows], q[rows]
                )
        return tip, axis, q

    # --- one kernel per class of move; each returns tip, axis, q (NaN where not defined) ---

    def smooth_joints(self, line: int, per_piece: int) -> np.ndarray | None:
        """The joints between moves across which the path is C² at a schedule's ``per_piece``
        samples a piece: the blended ones (`CornerBlends.smooth_joints`,
        `ModeBlends.smooth_joints`) and, with `sub` pieces a move, the joints inside moves;
        None unblended."""
        if self.mode_blends is not None:
            corners = self.mode_blends.smooth_joints(line, per_piece * self.sub)
        elif self.blends is not None:
            corners = self.blends.smooth_joints(line, per_piece * self.sub)
        else:
            return None
        if self.sub == 1:
            return corners
        smooth = np.ones(self.lines.n - 1, dtype=bool)
        smooth[self.sub - 1 :: self.sub] = corners
        return smooth

    def stop_joints(self) -> np.ndarray | None:
        """The joints between pieces ``(n − 1,)`` at which the schedule must stop whatever the
        path's shape: the end of every move under G61.1 (LinuxCNC's "exact stop": "movement
        will stop at the end of each programmed segment", collinear or not; G61 passes a
        collinear junction), and every point held at rest (`Program.stop_at`: a dwell, a
        program stop). None where there is none."""
        exact = self.program.path_mode[:-1] == "exact_stop"
        # A dwell (G4) or a program stop (M0 / M1) holds the machine at rest at its point.
        exact = exact | self.program.stop_at[1:-1]
        if not exact.any():
            return None
        out = np.zeros(self.lines.n - 1, dtype=bool)
        out[self.sub - 1 :: self.sub] = exact
        return out

    @property
    def _elements(self) -> g4.Element:
        if self.elements is None:
            raise ScenarioError(f"internal: a program path in mode {self.mode} has no G4 poses")
        return self.elements

    def _ends(self, name: str, move: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values = getattr(self.poses, name)
        return values[move], values[move + 1]

    def _from_q(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tip, axis = forward_kinematics(self.machine, q)
        return tip, axis, q

    def _joint(self, move: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        return self._from_q(joint_linear(*self._ends("q", move), t))

    def _arc_of(
        self, move: np.ndarray, p0: np.ndarray, p1: np.ndarray, t: np.ndarray
    ) -> np.ndarray:
        prog = self.program
        return arc_points(
            p0, p1, prog.arc_center_mm[move], prog.arc_normal[move], prog.arc_angle_rad[move], t
        )

    def _joint_arc(self, move: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        q0, q1 = self._ends("q", move)
        q = joint_linear(q0, q1, t)
        q[:, :3] = self._arc_of(move, q0[:, :3], q1[:, :3], t)
        return self._from_q(q)

    def _arc(self, move: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        tip = self._arc_of(move, *self._ends("tip_mm", move), t)
        if self.returns_axis_values:
            ac = joint_linear(*self._ends("q", move), t)[:, 3:]
            q = np.concatenate((linear_axes_mm(self.machine, tip, ac), ac), 1)
            return tip, forward_kinematics(self.machine, q)[1], q
        axis = great_circle(*self._ends("tool_axis", move), t)
        return tip, axis, np.full((len(move), 5), np.nan)

    def _mode(self, move: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        nan_q = np.full((len(move), 5), np.nan)
        if self.mode == "axis":
            return self._joint(move, t)
        if self.mode == "tcp":
            q0, q1 = self._ends("q", move)
            return tcp_linear(self.machine, *self._ends("tip_mm", move), q0[:, 3:], q1[:, 3:], t)
        if self.mode == "vector":
            tip = joint_linear(*self._ends("tip_mm", move), t)
            return tip, great_circle(*self._ends("tool_axis", move), t), nan_q
        if self.blends is not None:
            m = self.blends.matrices(np.zeros(len(move), int), move + t)
        elif self.mi is None:
            m = g4.slerp(self._elements[move], self._elements[move + 1], t).as_matrix()
        else:
            m = self.mi.evaluate(move, t)
        return m[:, :3, 3], m[:, :3, 2], nan_q


def _move_classes(program: Program) -> np.ndarray:
    joint = program.is_rapid | ~program.tcp[1:]
    return np.where(
        joint,
        np.where(program.is_arc & ~program.tcp[1:], _JOINT_ARC, _JOINT),
        np.where(program.is_arc, _ARC, _MODE),
    ).astype(np.int64)


def _check_great_circles(poses: ProgramPoses, classes: np.ndarray) -> None:
    """Vector and mi arcs need a great circle between consecutive tool axes."""
    moves = np.flatnonzero((classes == _MODE) | (classes == _ARC))
    angle = great_circle_angle(poses.tool_axis[moves], poses.tool_axis[moves + 1])
    bad = angle > np.pi - _ANTIPODAL
    if np.any(bad):
        move = int(moves[int(np.argmax(bad))])
        raise program_error(
            poses.program.source,
            int(poses.program.line[move]),
            "",
            "the tool axis turns by 180°: the great circle between the two axes is not defined",
        )


def program_path(
    program: Program | ProgramPoses,
    mode: str,
    machine: Machine | None = None,
    order: int = 2,
    *,
    pole_start_rad: float = 0.0,
    blend: tuple[float, float] | None = None,
    path_tolerance: tuple[float | np.ndarray, float] | None = None,
    stop_slow_blends: bool = True,
) -> ProgramPath:
    """``program`` under interpolation ``mode`` (module docstring) on ``machine``.

    ``program`` may already be placed on the machine (`program_poses`); ``order`` is 2 except
    for ``mi`` (2 to 5); ``pole_start_rad`` as in `program_poses`. ``blend`` (tip mm, tool
    axis deg), for mode ``mi`` of order 2 only: blend the corners between consecutive slerped
    moves within those tolerances (`machine_sim.geometry.corner_blend`); rapids, arcs and
    TCP-off moves keep theirs.

    ``path_tolerance`` (tip mm, one or one per move ``(M,)``, NaN where a move ends in an exact
    stop; tool axis deg), in every mode (mi of order 2): blend the corners between straight
    feed moves of one kind within them (`_blend`); with ``stop_slow_blends``, a straight
    corner whose blend the planner would run slower than its stop keeps it
    (`mode_blend.blend_mode_corners`, "slower than a stop")."""
    if mode not in MODES:
        raise ScenarioError(f"[program] mode = {mode!r}: expected one of {', '.join(MODES)}")
    if order not in _ORDERS[mode]:
        raise ScenarioError(
            f"[program] order = {order!r} for mode {mode!r}: expected one of {_ORDERS[mode]}"
        )
    if isinstance(program, ProgramPoses):
        poses = program
    elif machine is None:
        raise ScenarioError("program_path: a Program needs a machine (or give ProgramPoses)")
    else:
        poses = program_poses(program, machine, pole_start_rad=pole_start_rad)
    if poses.n_moves == 0:
        raise program_error(poses.program.source, None, "", "the program has no moves")
    classes = _move_classes(poses.program)
    if mode in ("vector", "mi"):
        _check_great_circles(poses, classes)
    # The G4 poses only where they are read (mode mi): building them costs ~0.1 ms a move.
    elements = poses.elements() if mode == "mi" else None
    modal = classes == _MODE
    mi = build_mi_pieces(elements, modal, order) if elements is not None and order > 2 else None
    lines = LineSet(poses.n_moves, np.array(["u"]), np.array([0.0]))
    blends = None
    if blend is not None:
        if mode != "mi" or order != 2:
            raise ScenarioError(
                f"[program] blend_corners = true with mode = {mode!r}, order = {order}: "
                "expected mode = 'mi' of order 2 (the corners between slerped moves)"
            )
        if poses.n_moves >= 2 and elements is not None:
            slerped = classes == _MODE
            joints = (slerped[:-1] & slerped[1:])[None]
            blends = blend_corners(elements[None], *blend, blendable=joints)
    path = ProgramPath(poses, mode, order, lines, classes, elements, mi, blends=blends)
    if path_tolerance is None:
        return path
    if blend is not None or order != 2:
        raise ScenarioError(
            f"[program] path_tolerance_mm with mode = {mode!r}, order = {order}"
            + (", blend_corners = true" if blend is not None else "")
            + ": expected order 2 and no blend_corners (path_tolerance_mm blends the corners)"
        )
    return _blend(path, *path_tolerance, stop_slow=stop_slow_blends)


def _blend(
    path: ProgramPath, tip_mm: float | np.ndarray, axis_deg: float, *, stop_slow: bool = True
) -> ProgramPath:
    """``path`` with its corners blended within the path tolerance (`program_path`).

    A corner between moves j − 1 and j blends where move j − 1 does (a tolerance, not NaN) and
    both are straight feed moves interpolated alike, within the smaller of the two moves'
    tolerances: LinuxCNC's planner blends where the segment ending at the corner is in G64,
    within the smaller tolerance of the two. Rapids and TCP switches keep their corners
    (`mode_blend.corner_reasons`); arcs blend where `curved_blend` can (`_curved_charts`)."""
    prog, poses, classes = path.program, path.poses, path.move_class
    m = prog.n_moves
    tol = np.broadcast_to(np.asarray(tip_mm, dtype=float), (m,))
    reason = corner_reasons(
        rapid=prog.is_rapid,
        arc=prog.is_arc,
        tcp=prog.tcp[1:],
        tolerance_mm=tol,
    )
    # A dwell or a program stop keeps its corner (the machine is at rest there).
    reason = np.where(prog.stop_at[1:-1], "dwell", reason) if m >= 2 else reason
    if m < 2:
        return dataclasses.replace(path, corner_reason=reason)
    corner_tol = np.fmin(tol[:-1], tol[1:])
    if path.mode == "mi":
        slerped = (classes[:-1] == _MODE) & (classes[1:] == _MODE)
        blendable = (reason == "") & slerped
        reason = np.where((reason == "") & ~slerped, "exact stop", reason)
        if not blendable.any():
            return dataclasses.replace(path, corner_reason=reason)
        blends = blend_corners(
            path._elements[None],
            np.where(blendable, corner_tol, 1.0)[None],
            axis_deg,
            blendable=blendable[None],
        )
        return dataclasses.replace(path, blends=blends, corner_reason=reason)
    joint = (classes[:-1] == _JOINT) & (classes[1:] == _JOINT)
    modal = (classes[:-1] == _MODE) & (classes[1:] == _MODE)
    chart = np.where(joint, _CHART["axis"], np.where(modal, _CHART[path.mode], 0))
    curved_chart = _curved_charts(path, reason)
    curved = None
    if curved_chart.any():
        curved = curved_corners(
            curved_chart,
            prog.is_arc,
            (poses.tip_mm, poses.tool_axis, poses.q),
            (prog.arc_center_mm, prog.arc_normal, prog.arc_angle_rad),
        )
    mode_blends, reason = blend_mode_corners(
        path.machine,
        poses.tip_mm,
        poses.tool_axis,
        poses.q,
        chart,
        reason,
        corner_tol,
        axis_deg,
        curved=curved,
        unblended=path._values,
        move_time_s=programmed_time(poses).time_s if stop_slow else None,
    )
    if mode_blends is None:
        return dataclasses.replace(path, corner_reason=reason)
    return dataclasses.replace(path, mode_blends=mode_blends, corner_reason=mode_blends.reason)


def _curved_charts(path: ProgramPath, reason: np.ndarray) -> np.ndarray:
    """The chart (`mode_blend.CHARTS`' code, 0: none) each corner kept for an arc blends in
    (`curved_blend`): between two feed moves of one TCP state whose derivatives are known
    in one chart. TCP off: the q chart; modes tcp and vector: theirs;
    mode axis: the tcp chart between two arcs (its straight moves are joint-linear)."""
    prog, classes = path.program, path.move_class
    before, after = classes[:-1], classes[1:]
    off = np.isin(before, (_JOINT, _JOINT_ARC)) & np.isin(after, (_JOINT, _JOINT_ARC))
    if path.mode == "axis":
        on = (before == _ARC) & (after == _ARC)
        code = _CHART["tcp"]
    else:
        on = np.isin(before, (_MODE, _ARC)) & np.isin(after, (_MODE, _ARC))
        code = _CHART[path.mode]
    chart = np.where(off, _CHART["axis"], np.where(on, code, 0))
    tcp = prog.tcp[1:]
    return np.where((reason == "arc") & (tcp[:-1] == tcp[1:]), chart, 0)
