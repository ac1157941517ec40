"""Seeded 5-axis programs with the shapes CAM output has, for tests and benchmarks.

Two generators, both LinuxCNC-dialect G-code for the AC trunnion (TCP on with M428, X Y Z the
tool tip on the part in mm, A C in degrees), deterministic for a seed:

* `property_program`: a short program made of the awkward cases real programs contain (issue
  23): zero-length moves first, last and repeated; moves of the rotary axes alone; C across
  many turns; G93 with tiny and huge F; arcs of tiny radius; G93 / G94 and TCP switches in
  the middle; moves shorter than one servo cycle; rapids, zero-length ones included (the
  Hermle ending ``G0 Z5`` then ``G0 X.. Y.. Z5`` to the same point); G61 / G61.1 / G64 P Q
  switches. Every program is valid G-code within the machine's travel: each must end in a
  timed result or a clear error, never a traceback.
* `finishing_program`: a long finishing program as CAM writes one: a raster over a curved
  part in short G1 moves (0.2 to 1 mm) at one G94 feed, the tool tilted 10 to 30 deg while C
  follows the tool's lead, rows linked by rapids over a clearance plane, under G64 P.
* `contour_program`: a wall finished in contours, as CAM writes a 3+2 profile: rounded
  rectangles of G1 sides and tangent G3 corners, each a stepover inside the last and a step
  down at its start, the tool tilted and fixed, under G64 P.

The words are printed to 4 decimals, as CAM post-processors print them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "contour_program",
    "finishing_program",
    "five_axis_words",
    "property_program",
    "tcp_program",
]

# The tip stays in this box on the part (mm) and the tilt within this range (deg): within the
# AC trunnion's travel with TCP on (A ±120 deg, Z down to -550 mm) with room to spare.
_BOX_MM = 40.0
_Z_RANGE_MM = (0.0, 10.0)
_A_RANGE_DEG = (-30.0, 30.0)
_FEED_MM_MIN = (300.0, 3000.0)
_FINISH_FEED_MM_MIN = 1500.0
_FINISH_STEP_MM = 0.6  # the mean move of a finishing row (0.2 to 1 mm, uniformly)
_CONTOUR_INNER_MM = 10.0  # a contour loop's smallest half-width (corner radii up to 8 mm)


def _num(value: float) -> str:
    """A word's value to 4 decimals, ``-0.0000`` printed as ``0.0000``."""
    text = f"{value:.4f}"
    return "0.0000" if text == "-0.0000" else text


def five_axis_words(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, a: np.ndarray, c: np.ndarray
) -> list[str]:
    """``X.. Y.. Z.. A.. C..`` for each point, to 4 decimals (mm, deg)."""
    return [
        f"X{_num(xi)} Y{_num(yi)} Z{_num(zi)} A{_num(ai)} C{_num(ci)}"
        for xi, yi, zi, ai, ci in zip(x, y, z, a, c, strict=True)
    ]


def tcp_program(comment: str, body: list[str], *, tolerance_mm: float) -> str:
    """A program around ``body``: metric, absolute, G94 (``body`` may switch to G93), under
    ``G64 P<tolerance_mm>``, a machine Z clear of the part, then TCP on (M428) until the end."""
    header = [
        f"({comment})",
        "G21 G90 G94 G17",
        f"G64 P{_num(tolerance_mm)}",
        "G0 Z-300.",
        "M428",
    ]
    return "\n".join([*header, *body, "M429", "M30"]) + "\n"


@dataclass
class _State:
    """Where the program is: the tip (mm), A and C (deg) as printed, the feed mode."""

    x: float
    y: float
    z: float
    a: float
    c: float
    inverse_time: bool = False
    feed: float = 1000.0

    def words(self) -> str:
        return f"X{_num(self.x)} Y{_num(self.y)} Z{_num(self.z)} A{_num(self.a)} C{_num(self.c)}"

    def f_word(self, rng: np.random.Generator) -> str:
        """The F of a feed move: on every line in G93 (a move of 1/F min), else none."""
        if not self.inverse_time:
            return ""
        return f" F{_num(float(rng.uniform(50.0, 500.0)))}"

    def snap(self) -> None:
        """The state as printed (the reader sees the 4-decimal words)."""
        self.x, self.y, self.z = (round(v, 4) for v in (self.x, self.y, self.z))
        self.a, self.c = round(self.a, 4), round(self.c, 4)


def _move(rng: np.random.Generator, s: _State) -> list[str]:
    """A G1 of all five axes, 0.1 to 20 mm, the tilt and C stepping a little."""
    step = float(rng.uniform(0.1, 20.0))
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    s.x = float(np.clip(s.x + step * direction[0], -_BOX_MM, _BOX_MM))
    s.y = float(np.clip(s.y + step * direction[1], -_BOX_MM, _BOX_MM))
    s.z = float(np.clip(s.z + step * direction[2], *_Z_RANGE_MM))
    s.a = float(np.clip(s.a + rng.uniform(-5.0, 5.0), *_A_RANGE_DEG))
    s.c += float(rng.uniform(-20.0, 20.0))
    s.snap()
    return [f"G1 {s.words()}{s.f_word(rng)}"]


def _zero_length(rng: np.random.Generator, s: _State) -> list[str]:
    """The same point again, once or a few times, as a G1 or a G0."""
    code = "G0" if rng.random() < 0.3 else "G1"
    f_word = "" if code == "G0" else s.f_word(rng)
    return [f"{code} {s.words()}{f_word}"] * int(rng.integers(1, 4))


def _rotary_only(rng: np.random.Generator, s: _State) -> list[str]:
    """A move of C alone, or of A and C, the tip held (F in deg/min under G94)."""
    s.c += float(rng.uniform(-90.0, 90.0))
    if rng.random() < 0.5:
        s.snap()
        return [f"G1 C{_num(s.c)}{s.f_word(rng)}"]
    s.a = float(np.clip(s.a + rng.uniform(-15.0, 15.0), *_A_RANGE_DEG))
    s.snap()
    return [f"G1 A{_num(s.a)} C{_num(s.c)}{s.f_word(rng)}"]


def _many_turns(rng: np.random.Generator, s: _State) -> list[str]:
    """C across two to five turns in one move of the tip by 5 to 20 mm (F in mm/min: C's
    limits, not the feed, set its time), the tilt held off the pole."""
    step = rng.uniform(-1.0, 1.0, size=2)
    step *= rng.uniform(5.0, 20.0) / np.linalg.norm(step)
    s.x = float(np.clip(s.x + step[0], -_BOX_MM, _BOX_MM))
    s.y = float(np.clip(s.y + step[1], -_BOX_MM, _BOX_MM))
    s.c += float(rng.choice([-1.0, 1.0]) * rng.uniform(720.0, 1800.0))
    s.a = float(rng.choice([-1.0, 1.0]) * rng.uniform(10.0, 30.0))
    s.snap()
    return [f"G1 {s.words()}{s.f_word(rng)}"]


def _inverse_time(rng: np.random.Generator, s: _State) -> list[str]:
    """A G93 block of one to three moves with a tiny (long) or a huge (instant) F, then back
    to G94 with a new F, as the reader requires after a change of feed mode."""
    lines = ["G93"]
    for _ in range(int(rng.integers(1, 4))):
        step = rng.uniform(-2.0, 2.0, size=2)
        s.x = float(np.clip(s.x + step[0], -_BOX_MM, _BOX_MM))
        s.y = float(np.clip(s.y + step[1], -_BOX_MM, _BOX_MM))
        s.c += float(rng.uniform(-10.0, 10.0))
        s.snap()
        # Tiny: the move takes 1/F min = 3 to 12 s; huge: 60 us, far below one servo cycle.
        f = float(rng.uniform(5.0, 20.0)) if rng.random() < 0.5 else 1.0e6
        lines.append(f"G1 {s.words()} F{_num(f)}")
    s.feed = float(rng.uniform(*_FEED_MM_MIN))
    lines.append(f"G94 F{_num(s.feed)}")
    return lines


def _tiny_arc(rng: np.random.Generator, s: _State) -> list[str]:
    """A half or quarter circle of 1 to 50 um radius in G17 at the tool's tilt."""
    r = float(rng.uniform(0.001, 0.05))
    code = "G2" if rng.random() < 0.5 else "G3"
    cx = s.x + r
    if rng.random() < 0.5:  # half circle: to the far side of the centre
        s.x = cx + r
        end_y = s.y
    else:  # quarter circle: the end r from the centre along ±Y (exact at 4 decimals)
        s.x = cx
        end_y = s.y + (r if code == "G3" else -r)
    # I, J from the start; the end is printed to 4 decimals, within the reader's arc tolerance.
    lines = [f"{code} X{_num(s.x)} Y{_num(end_y)} I{_num(r)} J0{s.f_word(rng)}"]
    s.y = end_y
    s.snap()
    return lines


def _tcp_switch(rng: np.random.Generator, s: _State) -> list[str]:
    """TCP off (M429) and on again (M428), with or without a move between in machine axis
    values (G91 Z up, incremental, so it needs no knowledge of where the machine is)."""
    if rng.random() < 0.5:
        return ["M429", "M428"]
    lift = float(rng.uniform(0.5, 3.0))
    # Z is the tool tip on the part under TCP; with A tilted the machine's Z move moves it
    # along the part's tilted axis: the next TCP move gives all five words again.
    s.snap()
    return ["M429", f"G91 G1 Z{_num(lift)}{s.f_word(rng)}", "G90", "M428", f"G1 {s.words()}"]


def _sub_cycle(rng: np.random.Generator, s: _State) -> list[str]:
    """One to three moves of 0.1 to 0.9 um, shorter than one servo cycle at the feed."""
    lines = []
    for _ in range(int(rng.integers(1, 4))):
        s.x = float(
            np.clip(s.x + rng.choice([-1.0, 1.0]) * rng.integers(1, 10) * 1e-4, -_BOX_MM, _BOX_MM)
        )
        s.snap()
        lines.append(f"G1 X{_num(s.x)}{s.f_word(rng)}")
    return lines


def _rapid(rng: np.random.Generator, s: _State) -> list[str]:
    """A retract, a rapid across and a plunge back to a feed move; sometimes the second rapid
    goes nowhere (the Hermle pattern)."""
    clear = _Z_RANGE_MM[1] + 5.0
    lines = [f"G0 Z{_num(clear)}"]
    if rng.random() < 0.3:
        lines.append(f"G0 X{_num(s.x)} Y{_num(s.y)} Z{_num(clear)}")  # zero length
    else:
        s.x, s.y = (float(v) for v in rng.uniform(-_BOX_MM, _BOX_MM, size=2))
        s.c += float(rng.uniform(-180.0, 180.0))
        s.snap()
        lines.append(f"G0 X{_num(s.x)} Y{_num(s.y)} Z{_num(clear)} A{_num(s.a)} C{_num(s.c)}")
    lines.append(f"G1 {s.words()}{s.f_word(rng)}")
    return lines


def _path_mode(rng: np.random.Generator, s: _State) -> list[str]:
    """G61, G61.1 or G64 with or without P and Q."""
    choice = int(rng.integers(0, 4))
    if choice == 0:
        return ["G61"]
    if choice == 1:
        return ["G61.1"]
    if choice == 2:
        return ["G64"]
    p = float(rng.uniform(0.005, 0.2))
    q = f" Q{_num(p * rng.uniform(0.0, 1.0))}" if rng.random() < 0.5 else ""
    return [f"G64 P{_num(p)}{q}"]


_Feature = Callable[[np.random.Generator, _State], list[str]]
_FEATURES: tuple[_Feature, ...] = (
    _move,
    _move,
    _move,
    _zero_length,
    _rotary_only,
    _many_turns,
    _inverse_time,
    _tiny_arc,
    _tcp_switch,
    _sub_cycle,
    _rapid,
    _path_mode,
)


def property_program(seed: int, n_features: int = 8) -> str:
    """A short program of ``n_features`` awkward cases (module docstring) between a header
    and ``M30``; seeded, so the same ``seed`` gives the same text."""
    rng = np.random.default_rng(seed)
    s = _State(
        x=float(rng.uniform(-_BOX_MM, _BOX_MM)),
        y=float(rng.uniform(-_BOX_MM, _BOX_MM)),
        z=float(rng.uniform(*_Z_RANGE_MM)),
        a=float(rng.uniform(*_A_RANGE_DEG)),
        c=float(rng.uniform(-180.0, 180.0)),
        feed=float(rng.uniform(*_FEED_MM_MIN)),
    )
    s.snap()
    lines = [
        f"(machine-sim property program, seed {seed})",
        "G21 G90 G94 G17",
        "G0 Z-300.",  # TCP off: a machine Z, clear of the part
        "M428",
        f"G0 {s.words()}",
    ]
    if rng.random() < 0.3:
        lines.append(f"G0 {s.words()}")  # a zero-length first move
    lines.append(f"G1 {s.words()} F{_num(s.feed)}")  # zero length, and sets the feed
    for k in rng.integers(0, len(_FEATURES), size=n_features):
        lines.extend(_FEATURES[int(k)](rng, s))
    ending = int(rng.integers(0, 3))
    if ending == 0:  # the Hermle ending: a retract, then a rapid to the same point
        lines += ["G0 Z15.0000", f"G0 X{_num(s.x)} Y{_num(s.y)} Z15.0000"]
    elif ending == 1:
        lines.append(f"G1 {s.words()}{s.f_word(rng)}")  # a zero-length last feed move
    lines += ["M429", "M30"]
    return "\n".join(lines) + "\n"


def finishing_program(n_moves: int = 5000, *, seed: int = 0, tolerance_mm: float = 0.01) -> str:
    """A finishing program (module docstring) of ``n_moves`` G1 moves, rounded up to whole
    rows of 133, under ``G64 P<tolerance_mm>``; seeded (the row spacing and the moves'
    lengths jitter)."""
    rng = np.random.default_rng(seed)
    width = 2.0 * _BOX_MM
    per_row = round(width / _FINISH_STEP_MM)
    n_rows = max(2, -(-n_moves // per_row))
    lines: list[str] = []
    clear = _Z_RANGE_MM[1] + 5.0
    for row in range(n_rows):
        y = -_BOX_MM + width * (row + rng.uniform(-0.1, 0.1) * (0 < row < n_rows - 1)) / (
            n_rows - 1
        )
        # Along the row: steps of 0.2 to 1 mm scaled to span the part, alternate directions.
        steps = rng.uniform(0.2, 1.0, size=per_row)
        x = -_BOX_MM + width * np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()
        if row % 2:
            x = x[::-1]
        # A curved part: z = 5 + 3 sin(x / 15) cos(y / 20); the tool tilted to 10-30 deg
        # in the row's direction, C turning with it (a lead that follows the surface).
        z = 5.0 + 3.0 * np.sin(x / 15.0) * np.cos(y / 20.0)
        a = 20.0 + 10.0 * np.sin(x / 25.0 + row)
        c = (180.0 if row % 2 else 0.0) + 15.0 * np.cos(x / 20.0)
        lines.append(f"G0 X{_num(x[0])} Y{_num(y)} Z{_num(clear)} A{_num(a[0])} C{_num(c[0])}")
        lines.append(f"G1 Z{_num(z[0])} F{_num(600.0)}")
        moves = [
            "G1 " + w for w in five_axis_words(x[1:], np.full(per_row, y), z[1:], a[1:], c[1:])
        ]
        moves[0] += f" F{_num(_FINISH_FEED_MM_MIN)}"
        lines.extend(moves)
        lines.append(f"G0 Z{_num(clear)}")
    comment = f"machine-sim finishing program, {n_rows} rows of {per_row} moves, seed {seed}"
    return tcp_program(comment, lines, tolerance_mm=tolerance_mm)


def contour_program(n_loops: int = 50, *, seed: int = 0, tolerance_mm: float = 0.01) -> str:
    """A contour program (module docstring) of ``n_loops`` rounded rectangles, 8 moves each
    (4 sides, 4 tangent quarter arcs of 2 to 8 mm radius), each 0.3 to 0.6 mm inside the last
    and 0.2 mm lower, linked by a G1 move of 12 mm that carries on along the bottom side; the
    tool at A 15, C 30 (deg); seeded. Past 10 mm of half-width the loops start again at the
    outer size, and past the bottom of the part at its top: any number of loops stays within
    the part and the machine's travel."""
    rng = np.random.default_rng(seed)
    half_x, half_y, z = _BOX_MM - 2.0, 0.75 * _BOX_MM, _Z_RANGE_MM[1]
    tilt = f"A{_num(15.0)} C{_num(30.0)}"
    lines = [f"G0 X{_num(-half_x - 4.0)} Y{_num(-half_y)} Z{_num(z + 5.0)} {tilt}"]
    lines.append(f"G1 Z{_num(z)} F{_num(600.0)}")
    first = True
    for _ in range(n_loops):
        r = float(rng.uniform(2.0, 8.0))
        x0, x1, y0, y1 = -half_x, half_x, -half_y, half_y
        feed = f" F{_num(_FINISH_FEED_MM_MIN)}" if first else ""
        first = False
        # The link: from the last loop's end (at its bottom side's start) along the bottom.
        lines.append(f"G1 X{_num(x0 + r + 12.0)} Y{_num(y0)} Z{_num(z)}{feed}")
        lines += [
            f"G1 X{_num(x1 - r)}",
            f"G3 X{_num(x1)} Y{_num(y0 + r)} I0 J{_num(r)}",
            f"G1 Y{_num(y1 - r)}",
            f"G3 X{_num(x1 - r)} Y{_num(y1)} I{_num(-r)} J0",
            f"G1 X{_num(x0 + r)}",
            f"G3 X{_num(x0)} Y{_num(y1 - r)} I0 J{_num(-r)}",
            f"G1 Y{_num(y0 + r)}",
            f"G3 X{_num(x0 + r)} Y{_num(y0)} I{_num(r)} J0",
        ]
        step = float(rng.uniform(0.3, 0.6))
        half_x, half_y, z = half_x - step, half_y - step, z - 0.2
        if half_y - step < _CONTOUR_INNER_MM:  # the wall is finished: the next one, lower down
            half_x, half_y = _BOX_MM - 2.0, 0.75 * _BOX_MM
        if z < _Z_RANGE_MM[0]:
            z = _Z_RANGE_MM[1]
    lines.append(f"G0 Z{_num(_Z_RANGE_MM[1] + 5.0)}")
    comment = f"machine-sim contour program, {n_loops} loops, seed {seed}"
    return tcp_program(comment, lines, tolerance_mm=tolerance_mm)
