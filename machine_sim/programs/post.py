"""The post-processor: precision poses, or an interpolated path sampled to a chordal tolerance,
written as a program for LinuxCNC, Fanuc or as APT CL data.

* TCP on (M428 for LinuxCNC, G43.4 H for Fanuc): X Y Z is the tool tip in the workpiece frame,
  the machine's two rotary words (A C, B C, ...) come from `inverse_kinematics_path` over each
  pass - branch continuity, the pole axis unwound (it may pass ±360°), the pole rule near the
  pole - and are negated for ``dialect="conventional"``. APT gets the tool axis as i, j, k
  (``MULTAX/ON``).
* Feeds: G94 with F = ``feed_mm_min``, or G93 with F = 1 / (the move's time in minutes) at
  that tip feed (a purely rotary move at that many degrees per minute). APT: ``FEDRAT``, G94
  only.
* A path of several passes is written pass by pass, each left and approached by a rapid
  ``retract_mm`` along the tool axis.
* The output is deterministic (no dates, no clock): a header of comments names the source
  scenario, the machine and the format, then fixed precision: X Y Z to 0.0001 mm, A C to
  0.0001°, i j k to 1e-7, F to 0.001 (G94) or 1e-6 (G93).

Round trip: reading the output back (`machine_sim.programs.read_program`) gives every posted
pose within `POST_TOLERANCE` - the rounding of the printed digits: tip 1e-4 mm, tool axis 1e-4°
(from A, C to 4 decimals) or 1e-5° (APT, i j k to 7 decimals). Inside the pole cone the pole
rule itself moves the tool axis from the given one (by at most the cone's half angle); the
header states the largest such deviation of the program.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from machine_sim.errors import ScenarioError
from machine_sim.machine.kinematics import forward_kinematics, inverse_kinematics_path
from machine_sim.machine.model import Machine
from machine_sim.programs.interpolate import great_circle, great_circle_angle
from machine_sim.programs.poses import linear_axes_mm

__all__ = ["FORMATS", "POST_TOLERANCE", "post", "sample_path"]

FORMATS = ("linuxcnc", "fanuc", "apt")
FEED_MODES = ("G94", "G93")
POST_TOLERANCE = {"tip_mm": 1e-4, "tool_axis_deg": 1e-4, "tool_axis_deg_apt": 1e-5}
"""What the printed precision keeps of a pose (module docstring)."""

# Refining a path stops after this many halvings of its sampling (2**24 per piece at most).
_MAX_ROUNDS = 24
_MAX_SAMPLES = 4_000_000


class _Path(Protocol):
    @property
    def lines(self) -> object: ...

    def evaluate_line(self, line: int, sigma: np.ndarray) -> tuple[np.ndarray, ...]: ...


@dataclass(frozen=True)
class _Rows:
    """The posted moves: kind ('rapid' / 'feed'), tip, tool axis and axis values."""

    kind: np.ndarray
    tip: np.ndarray
    axis: np.ndarray
    q: np.ndarray


def _deviation(
    path: _Path, line: int, sigma: np.ndarray, tip: np.ndarray, axis: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoints of each interval, their tip's distance from the chord and their axis's angle
    (deg) from the great circle's midpoint."""
    mid = 0.5 * (sigma[:-1] + sigma[1:])
    m_tip, m_axis = path.evaluate_line(line, mid)[:2]
    chord = 0.5 * (tip[:-1] + tip[1:])
    half = great_circle(axis[:-1], axis[1:], np.full(len(mid), 0.5))
    d_axis = np.degrees(great_circle_angle(m_axis, half))
    return mid, np.linalg.norm(m_tip - chord, axis=1), d_axis


def sample_path(
    path: _Path, chord_tol_mm: float, *, axis_tol_deg: float = 0.05
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each pass of ``path`` sampled so that the chord between neighbouring samples stays within
    ``chord_tol_mm`` of the path at its midpoint, and the tool axis within ``axis_tol_deg`` of
    the great circle; returns (σ, tip, tool axis) per pass. The ends of every piece are kept."""
    if not (np.isfinite(chord_tol_mm) and chord_tol_mm > 0):
        raise ScenarioError(f"chord_tol_mm = {chord_tol_mm!r}: expected a tolerance > 0 mm")
    lines = path.lines
    n = int(lines.n)  # type: ignore[attr-defined]
    out = []
    for line in range(len(lines.along)):  # type: ignore[attr-defined]
        sigma = np.linspace(0.0, n, 2 * n + 1)
        tip, axis = path.evaluate_line(line, sigma)[:2]
        for _ in range(_MAX_ROUNDS):
            mid, d_tip, d_axis = _deviation(path, line, sigma, tip, axis)
            bad = (d_tip > chord_tol_mm) | (d_axis > axis_tol_deg)
            if not np.any(bad):
                break
            sigma = np.sort(np.r_[sigma, mid[bad]])
            if len(sigma) > _MAX_SAMPLES:
                raise ScenarioError(
                    f"chord_tol_mm = {chord_tol_mm:g}: more than {_MAX_SAMPLES:,} samples in "
                    f"pass {line}; expected a coarser tolerance"
                )
            tip, axis = path.evaluate_line(line, sigma)[:2]
        out.append((sigma, tip, axis))
    return out


def _passes(source: object, chord_tol_mm: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(λ, tips, tool axes) of each pass: a sampled path, one array of frames, or a list of
    them (one per pass)."""
    if hasattr(source, "evaluate_line") and hasattr(source, "lines"):
        return sample_path(source, chord_tol_mm)  # type: ignore[arg-type]
    arrays = list(source) if isinstance(source, list | tuple) else [source]  # type: ignore[list-item]
    out = []
    for frames in (np.asarray(a, dtype=float) for a in arrays):
        if frames.ndim != 3 or frames.shape[1:] != (4, 4) or len(frames) < 1:
            raise ScenarioError(
                f"post: frames of shape {frames.shape}; expected (P, 4, 4) tool frames in the "
                "workpiece frame (or a list of them, one per pass), or a path with lines and "
                "evaluate_line"
            )
        out.append((np.arange(len(frames), dtype=float), frames[:, :3, 3], frames[:, :3, 2]))
    return out


def _solve(
    machine: Machine,
    passes: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    pole_start_rad: float,
) -> tuple[list[np.ndarray], float]:
    """Axis values of each pass, the pole axis continued from the pass before; the largest
    angle (deg) between a given tool axis and the posted one (the pole rule's deviation)."""
    qs, pole_prev, worst = [], pole_start_rad, 0.0
    for lam, tip, axis in passes:
        unit = axis / np.linalg.norm(axis, axis=1, keepdims=True)
        q = inverse_kinematics_path(
            machine, tip, unit, pole_start_rad=pole_prev, path_parameter=lam
        )
        posted = forward_kinematics(machine, q)[1]
        worst = max(worst, float(np.degrees(np.max(great_circle_angle(posted, unit)))))
        qs.append(q)
        pole_prev = float(q[-1, machine.pole_axis])
    return qs, worst


def _retract(machine: Machine, tip: np.ndarray, q: np.ndarray, distance: float) -> np.ndarray:
    """Axis values of the point ``distance`` up the tool axis from ``tip``, rotary axes held."""
    axis = forward_kinematics(machine, q)[1]
    up = tip + distance * axis
    return np.r_[linear_axes_mm(machine, up, q[3:]), q[3:]]


def _rows(
    machine: Machine,
    passes: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    qs: list[np.ndarray],
    retract_mm: float,
) -> _Rows:
    kinds, qq = [], []
    for i, ((_, tip, _), q) in enumerate(zip(passes, qs, strict=True)):
        if i > 0 and retract_mm > 0:
            kinds.append("rapid")
            qq.append(_retract(machine, tip[0], q[0], retract_mm)[None])
        # The approach to a pass's first pose is a rapid too, as the module docstring says: it
        # ends on the part, not in it, and a program measured against its surface then counts
        # only the passes as cutting.
        kinds += ["rapid"] + ["feed"] * (len(q) - 1)
        qq.append(q)
        if i < len(passes) - 1 and retract_mm > 0:
            kinds.append("rapid")
            qq.append(_retract(machine, tip[-1], q[-1], retract_mm)[None])
    q_all = np.concatenate(qq)
    tip_all, axis_all = forward_kinematics(machine, q_all)
    return _Rows(np.array(kinds), tip_all, axis_all, q_all)


def _g93_feeds(rows: _Rows, feed_mm_min: float) -> np.ndarray:
    """F of each move in inverse time (1/min): the move's time at the tip feed, or at that many
    degrees per minute for a purely rotary move."""
    length = np.concatenate(([0.0], np.linalg.norm(np.diff(rows.tip, axis=0), axis=1)))
    rotary = np.degrees(np.linalg.norm(np.diff(rows.q[:, 3:], axis=0), axis=1))
    rotary = np.concatenate(([0.0], rotary))
    moved = np.where(length > 1e-9, length, rotary)
    with np.errstate(divide="ignore"):
        return np.where(moved > 0, feed_mm_min / np.where(moved > 0, moved, 1.0), np.inf)


def _comment_lines(header: Mapping[str, object], style: str) -> list[str]:
    lines = []
    for key, value in header.items():
        text = f"{key}: {value}".replace("\n", " ").replace("(", "[").replace(")", "]")
        lines.append(f"$$ {text}" if style == "apt" else f"( {text} )")
    return lines


def _ngc_body(
    rows: _Rows, feed_mode: str, feed_mm_min: float, direction: float, rotary: tuple[str, str]
) -> list[str]:
    words_xyz = np.char.mod("%.4f", rows.tip)
    angles = np.char.mod("%.4f", np.degrees(rows.q[:, 3:]) * direction + 0.0)
    f_g93 = _g93_feeds(rows, feed_mm_min)
    out, previous, f_printed = [], None, False
    for i in range(len(rows.kind)):
        x, y, z = words_xyz[i]
        r1, r2 = angles[i]
        words = f"X{x} Y{y} Z{z} {rotary[0]}{r1} {rotary[1]}{r2}"
        if words == previous:
            continue  # the same pose to the printed precision: no move
        previous = words
        if rows.kind[i] == "rapid":
            out.append(f"G0 {words}")
        elif feed_mode == "G93":
            out.append(f"G1 {words} F{f_g93[i]:.6f}")
        else:
            out.append(f"G1 {words}" + ("" if f_printed else f" F{feed_mm_min:.3f}"))
            f_printed = True
    return out


def _apt_body(rows: _Rows, feed_mm_min: float) -> list[str]:
    out, previous, fed = [], None, False
    tips = np.char.mod("%.4f", rows.tip)
    axes = np.char.mod("%.7f", rows.axis + 0.0)
    for i in range(len(rows.kind)):
        words = "GOTO/" + ",".join([*tips[i], *axes[i]])
        if words == previous:
            continue
        previous = words
        if rows.kind[i] == "rapid":
            out.append("RAPID")
        elif not fed:
            out.append(f"FEDRAT/{feed_mm_min:.3f},MMPM")
            fed = True
        out.append(words)
    return out


def _check_options(fmt: str, feed_mode: str, feed_mm_min: float, dialect: str) -> None:
    for name, value, choices in (
        ("format", fmt, FORMATS),
        ("feed_mode", feed_mode, FEED_MODES),
        ("dialect", dialect, ("linuxcnc", "conventional")),
    ):
        if value not in choices:
            raise ScenarioError(f"post: {name} = {value!r}: expected one of {', '.join(choices)}")
    if not (np.isfinite(feed_mm_min) and feed_mm_min > 0):
        raise ScenarioError(f"post: feed_mm_min = {feed_mm_min!r}: expected a feed > 0 mm/min")
    if fmt == "apt" and feed_mode != "G94":
        raise ScenarioError("post: format 'apt' gives feeds as FEDRAT in mm/min: feed_mode 'G94'")


def post(
    source: np.ndarray | list[np.ndarray] | _Path,
    machine: Machine,
    *,
    format: str = "linuxcnc",
    feed_mode: str = "G94",
    feed_mm_min: float = 1000.0,
    header: Mapping[str, object] | None = None,
    chord_tol_mm: float = 0.01,
    dialect: str = "linuxcnc",
    tool: int = 1,
    retract_mm: float = 5.0,
    pole_start_rad: float = 0.0,
) -> str:
    """The program text of ``source`` (module docstring).

    ``source`` is tool frames ``(P, 4, 4)`` in the workpiece frame (one pass, x columns
    ignored), a list of them (one per pass), or a path with ``lines`` and ``evaluate_line``
    (sampled by `sample_path` to ``chord_tol_mm``). ``header`` entries (``{"scenario": ...}``)
    become comment lines after the machine-sim line; ``tool`` is the H of Fanuc's G43.4."""
    _check_options(format, feed_mode, feed_mm_min, dialect)
    passes = _passes(source, chord_tol_mm)
    qs, pole_dev_deg = _solve(machine, passes, pole_start_rad)
    rows = _rows(machine, passes, qs, retract_mm)
    tol = POST_TOLERANCE["tool_axis_deg_apt" if format == "apt" else "tool_axis_deg"]
    info: dict[str, object] = {"machine-sim post": f"format {format}, feed {feed_mode}"}
    info.update(header or {})
    info.setdefault("machine", machine.model_path.stem)
    info["precision"] = (
        f"read back within {POST_TOLERANCE['tip_mm']:g} mm and {tol:g} deg; the pole rule "
        f"moves the tool axis by at most {pole_dev_deg:.6f} deg"
    )
    if format == "apt":
        body = ["UNITS/MM", "MULTAX/ON", *_apt_body(rows, feed_mm_min), "FINI"]
        return "\n".join([*_comment_lines(info, "apt"), *body]) + "\n"
    direction = 1.0 if dialect == "linuxcnc" else -1.0
    primed = " ".join(f"{name}'" for name in machine.axis_names[3:])
    info["rotary words"] = f"{dialect} directions" + (
        f" = the machine's {primed}"
        if dialect == "linuxcnc"
        else f" = minus the machine's {primed}"
    )
    on, off = ("M428", "M429") if format == "linuxcnc" else (f"G43.4 H{tool}", "G49")
    feed_line = "G93" if feed_mode == "G93" else "G94"
    head = ["%", *_comment_lines(info, "ngc"), f"G21 G90 {feed_line} G17 G40", on]
    body = _ngc_body(rows, feed_mode, feed_mm_min, direction, machine.axis_names[3:])  # type: ignore[arg-type]
    return "\n".join([*head, *body, off, "M30", "%"]) + "\n"
