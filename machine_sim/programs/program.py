"""The `Program` value: what a G-code or APT CL file says, move by move, before any machine.

A program of ``M`` moves has ``P = M + 1`` points: point 0 is where the program starts, point
``j + 1`` the programmed end of move ``j``. Each point is given in the coordinates its move was
programmed in:

* TCP on (M428 / G43.4, and every APT point): ``tip_mm`` is the tool tip in the workpiece frame
  and ``tool_axis`` the unit tool axis there. A G-code point also carries its programmed rotary
  axis values in ``q[:, 3:]`` (A, C in rad, turn count as written), with ``q[:, :3]`` NaN: the
  linear axes come from the machine's kinematics. An APT point has ``q`` all NaN.
* TCP off (M429 / G49, identity kinematics): ``q`` holds the machine axis values X, Y, Z (mm),
  A, C (rad), and ``tip_mm`` / ``tool_axis`` are NaN: forward kinematics gives the pose.

`machine_sim.programs.program_poses` fills in the rest with a machine. Arcs keep their centre,
the unit normal about which they turn counter-clockwise (right-handed) and the swept angle, in
the coordinates of their points (the workpiece frame with TCP on, the linear axes with TCP off).

Feeds: ``feed[j]`` is mm/min when ``inverse_time[j]`` is false (G94; tip speed relative to the
workpiece with TCP on; degrees per minute for a purely rotary move), and 1/min when true (G93:
the move takes ``1 / feed`` minutes). Rapids have NaN feed: they run at the machine's rapid rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from machine_sim._arrays import freeze_fields
from machine_sim.errors import ScenarioError
from machine_sim.geometry.cutter import Cutter

__all__ = [
    "MAX_DWELL_S",
    "MIN_FEED",
    "MOVE_KINDS",
    "PATH_MODE_NAMES",
    "PATH_MODE_UNSET",
    "Program",
    "program_error",
    "tool_axis_of_ac",
]

MIN_FEED = 1e-3
"""The slowest F a program may give (mm/min, deg/min for a rotary move, 1/min under G93): at
1 µm/min a 1 mm move takes 1 000 min; below it is a typing mistake, and F1e-300 would ask for a
programmed time of 1e300 s."""
MAX_DWELL_S = 86_400.0
"""The longest dwell (G4 P, DELAY) a program may give: a day; longer is a typing mistake (a
dwell in ms where LinuxCNC reads s is 1 000 times too long, not 1e308)."""
MOVE_KINDS = ("rapid", "feed", "arc")
"""The kinds of a move: G0 / APT RAPID, G1 / GOTO at FEDRAT, G2 / G3."""
PATH_MODE_UNSET = "unset"
PATH_MODE_NAMES = ("exact_path", "exact_stop", "blend", PATH_MODE_UNSET)
"""The path control modes of a move (`Program.path_mode`): G61, G61.1, G64, none given."""


def program_error(source: str, line: int | None, word: str, what: str) -> ScenarioError:
    """The one error of a program file: ``file: line 12: G81: <what>`` (exit code 2).

    ``what`` says what was found and what is supported."""
    where = f"line {line}: " if line is not None else ""
    head = f"{word}: " if word else ""
    return ScenarioError(f"{where}{head}{what}", context=(source,))


def tool_axis_of_ac(a_rad: np.ndarray, c_rad: np.ndarray) -> np.ndarray:
    """Tool axis ``(..., 3)`` in the workpiece frame of an AC table machine at A, C (rad).

    ``(sin A sin C, sin A cos C, cos A)``: the tool axis part of
    `machine_sim.machine.kinematics.forward_kinematics` (README, "Sign conventions of the
    machine"); it does not depend on the machine's offsets."""
    a = np.asarray(a_rad, dtype=float)
    c = np.asarray(c_rad, dtype=float)
    sin_a = np.sin(a)
    return np.stack((sin_a * np.sin(c), sin_a * np.cos(c), np.cos(a)), axis=-1)


@dataclass(frozen=True, eq=False)
class Program:
    """A read program (module docstring): ``P = M + 1`` points, ``M`` moves; read-only arrays.

    Attributes
    ----------
    source : str
        The file it was read from (or ``"<text>"``), named in every error.
    format : str
        ``"ngc"`` (RS274NGC) or ``"apt"`` (APT CL).
    tcp : ndarray of bool, shape (P,)
        TCP state of each point (of the move that ends there; point 0: at the start).
    tip_mm, tool_axis : ndarray, shape (P, 3)
        Tip (mm) and unit tool axis in the workpiece frame; NaN where TCP is off.
    q : ndarray, shape (P, 5)
        X, Y, Z (mm), A, C (rad); all given where TCP is off, only A, C for TCP-on G-code.
    kind : ndarray of str, shape (M,)
        ``"rapid"``, ``"feed"`` or ``"arc"``.
    feed : ndarray, shape (M,)
        mm/min (G94) or 1/min (G93, ``inverse_time``); NaN for rapids.
    inverse_time : ndarray of bool, shape (M,)
    arc_center_mm, arc_normal : ndarray, shape (M, 3)
        Centre (at the start point's height along the normal) and the unit normal about which
        the arc turns right-handed; NaN for straight moves.
    arc_angle_rad : ndarray, shape (M,)
        Swept angle in (0, 2 pi]; NaN for straight moves.
    line : ndarray of int, shape (M,)
        1-based line of the file each move comes from.
    no_effect : tuple of str
        Words accepted that have no effect in the simulation (``"M3"``, ``"S"``, ``"PARTNO"``).
    tool_offset_mm : float
        The tool length in force on the moves (G43 / G43.4 H from the tool table), relative to
        the machine model's own tool: the run holds a tool that much longer
        (`Machine.with_tool_length`, the mechanism of ``[machine] tool_length_mm``). 0 for APT.
    cutter : Cutter or None
        The cutter the program names: APT ``CUTTER/d, r, ...``; for G-code the scenario's tool
        table entry of the tool in force (`machine_sim.programs.tooling`). None: not named.
    tool_numbers : tuple of int
        G-code: the tools in force on the moves (G43 H, or the T selected), in order of first
        use; () for APT and for G-code that selects none.
    path_mode : ndarray of str, shape (M,)
        The path control mode in force on each move (LinuxCNC's G-code reference, "G61, G61.1
        Exact Path" and "G64 Path Blending"; modal): ``"exact_path"`` (G61: stop where the
        path has a corner), ``"exact_stop"`` (G61.1: stop at the end of every move),
        ``"blend"`` (G64, with or without P) or ``"unset"`` (none given: the scenario's
        setting applies). Default all ``"unset"`` (APT).
    path_tolerance_mm : ndarray, shape (M,)
        G64 P in force on each move (mm): how far the path may leave a corner; +inf under a
        G64 without P (LinuxCNC: the best speed, no bound); NaN under G61 / G61.1 or unset
        (the move ends in an exact stop, or the scenario decides). Default all NaN.
    naive_cam_tolerance_mm : ndarray, shape (M,)
        G64 Q in force (mm), LinuxCNC's naive CAM detector (moves within Q of collinear are
        run as one), P where the G64 gave no Q; NaN where P is NaN or +inf. Default all NaN.
    stop_at : ndarray of bool, shape (P,)
        Points the machine comes to rest at whatever the path's shape: a dwell (G4, APT
        ``DELAY``) or a program stop (M0 / M1 / M60, APT ``STOP`` / ``OPSTOP``); the corner
        there is an exact stop (reason "dwell"). Default all False.
    dwell_s : ndarray, shape (P,)
        How long the machine is held at rest at each point (s, >= 0; non-zero only where
        ``stop_at``): G4 P. A program stop holds 0 s (the operator's time is not simulated).
        Default all 0.
    """

    source: str
    format: str
    tcp: np.ndarray
    tip_mm: np.ndarray
    tool_axis: np.ndarray
    q: np.ndarray
    kind: np.ndarray
    feed: np.ndarray
    inverse_time: np.ndarray
    arc_center_mm: np.ndarray
    arc_normal: np.ndarray
    arc_angle_rad: np.ndarray
    line: np.ndarray
    no_effect: tuple[str, ...] = ()
    tool_offset_mm: float = 0.0
    cutter: Cutter | None = None
    tool_numbers: tuple[int, ...] = ()
    path_mode: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=str))
    path_tolerance_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    naive_cam_tolerance_mm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stop_at: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    dwell_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        m = len(self.kind)
        if len(self.stop_at) == 0:
            object.__setattr__(self, "stop_at", np.zeros(m + 1, dtype=bool))
        if len(self.dwell_s) == 0:
            object.__setattr__(self, "dwell_s", np.zeros(m + 1))
        # Not given (APT, older callers): the program says nothing about its corners.
        for name, fill in (
            ("path_mode", PATH_MODE_UNSET),
            ("path_tolerance_mm", np.nan),
            ("naive_cam_tolerance_mm", np.nan),
        ):
            if len(getattr(self, name)) == 0 and m:
                object.__setattr__(self, name, np.full(m, fill))
        freeze_fields(self, ("tcp", "inverse_time", "stop_at"), bool)
        freeze_fields(self, ("kind", "path_mode"), None)
        freeze_fields(self, ("line",), np.int64)
        freeze_fields(
            self,
            (
                "tip_mm",
                "tool_axis",
                "q",
                "feed",
                "arc_center_mm",
                "arc_normal",
                "arc_angle_rad",
                "path_tolerance_mm",
                "naive_cam_tolerance_mm",
                "dwell_s",
            ),
        )
        shapes = {
            "tcp": (m + 1,),
            "tip_mm": (m + 1, 3),
            "tool_axis": (m + 1, 3),
            "q": (m + 1, 5),
            "feed": (m,),
            "inverse_time": (m,),
            "arc_center_mm": (m, 3),
            "arc_normal": (m, 3),
            "arc_angle_rad": (m,),
            "line": (m,),
            "path_mode": (m,),
            "path_tolerance_mm": (m,),
            "naive_cam_tolerance_mm": (m,),
            "stop_at": (m + 1,),
            "dwell_s": (m + 1,),
        }
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ScenarioError(
                    f"Program.{name}: shape {getattr(self, name).shape}; expected {shape} "
                    f"for {m} moves",
                    context=(self.source,),
                )
        bad_dwell = ~(np.isfinite(self.dwell_s) & (self.dwell_s >= 0.0))
        bad_dwell |= (self.dwell_s > 0.0) & ~self.stop_at
        if np.any(bad_dwell):
            raise ScenarioError(
                f"Program.dwell_s: {self.dwell_s[bad_dwell][0]!r} at point "
                f"{int(np.argmax(bad_dwell))}; expected a finite time >= 0 s at a stop",
                context=(self.source,),
            )
        bad_mode = ~np.isin(self.path_mode, PATH_MODE_NAMES)
        if np.any(bad_mode):
            raise ScenarioError(
                f"Program.path_mode: {self.path_mode[bad_mode][0]!r}; expected one of "
                f"{PATH_MODE_NAMES}",
                context=(self.source,),
            )
        bad = ~np.isin(self.kind, MOVE_KINDS)
        if np.any(bad):
            raise ScenarioError(
                f"Program.kind: {self.kind[bad][0]!r}; expected one of {MOVE_KINDS}",
                context=(self.source,),
            )

    @property
    def n_moves(self) -> int:
        return len(self.kind)

    @property
    def is_arc(self) -> np.ndarray:
        """``(M,)`` True for G2 / G3 moves."""
        return np.asarray(self.kind == "arc")

    @property
    def is_rapid(self) -> np.ndarray:
        """``(M,)`` True for G0 / RAPID moves."""
        return np.asarray(self.kind == "rapid")

    def summary(self) -> str:
        """One line: moves by kind, TCP share, G93 share and the words without effect."""
        counts = ", ".join(f"{int(np.sum(self.kind == k))} {k}" for k in MOVE_KINDS)
        text = (
            f"{self.source}: {self.n_moves} moves ({counts}); TCP on for "
            f"{int(np.sum(self.tcp[1:]))}, inverse time (G93) for {int(np.sum(self.inverse_time))}"
        )
        if self.stop_at.any():
            text += (
                f"; held at rest at {int(self.stop_at.sum())} points for "
                f"{float(self.dwell_s.sum()):g} s (dwells and program stops)"
            )
        if self.no_effect:
            text += f"; accepted, no effect in the simulation: {' '.join(self.no_effect)}"
        return text
