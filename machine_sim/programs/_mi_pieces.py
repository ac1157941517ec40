"""Order-k motion interpolation through a program's consecutive poses, for `ProgramPath`.

Each run of consecutive moves that the mode interpolates is cut into pieces of ``k - 1``
moves; a piece is the de Casteljau motion (Table 1) through its ``k`` poses at ``T = m / (k -
1)``, its interior control poses solved so that it passes through every one
(`g4.interpolating_controls`, eq. 20 and its order-k generalisation). A run whose length is not
a multiple of ``k - 1`` ends with a piece of lower order (order 2 is the slerp). Move ``m`` of
a piece runs over ``T`` in ``[m, m + 1] / (k - 1)``. Where Newton's method cannot solve a
piece's controls (poses far apart in angle), the piece is cut into pieces of lower order, and
``MiPieces.lowered`` counts them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import g4

__all__ = ["MiPieces", "build_mi_pieces"]

# A piece whose motion misses one of its poses by more than this (mm) is not used: Newton's
# method converges to ~1e-13 mm where it converges at all, and fails by millimetres otherwise.
_MISS_MM = 1e-6


@dataclass(frozen=True, eq=False)
class MiPieces:
    """Per move: its piece's order (0 for moves outside the runs), the piece's index among
    those of its order, and the move's place in it; the control poses of each order."""

    order: np.ndarray  # (M,)
    piece: np.ndarray  # (M,)
    place: np.ndarray  # (M,)
    controls: dict[int, g4.Element]  # order -> (order, pieces)
    residual_mm: float
    lowered: int = 0  # pieces cut into lower orders because their controls did not converge

    def evaluate(self, move: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Tool frames ``(N, 4, 4)`` of moves ``move`` (N,) at parameters ``t`` (N,)."""
        out = np.zeros((len(move), 4, 4))
        for k, controls in self.controls.items():
            rows = np.flatnonzero(self.order[move] == k)
            if len(rows) == 0:
                continue
            big_t = (self.place[move[rows]] + t[rows]) / (k - 1)
            ctrl = g4.Element(controls.coeffs[:, self.piece[move[rows]]])
            out[rows] = g4.de_casteljau(ctrl, big_t).as_matrix()
        return out


def _runs(member: np.ndarray) -> list[tuple[int, int]]:
    """(first, end) of each run of consecutive True in ``member``."""
    edges = np.diff(np.r_[0, member.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _cut(first: int, end: int, order: int) -> list[tuple[int, int]]:
    """(first move, order) of the pieces of ``order`` over moves [first, end), the last one
    of lower order when ``order - 1`` does not divide the run."""
    size = order - 1
    return [(lo, min(size, end - lo) + 1) for lo in range(first, end, size)]


def _solve(poses: g4.Element, firsts: np.ndarray, k: int) -> tuple[g4.Element, np.ndarray]:
    """Control poses ``(k, n)`` of the pieces starting at ``firsts`` and each one's miss (mm)."""
    items = [poses[firsts + i] for i in range(k)]
    if k == 2:
        return g4.Element(np.stack([p.coeffs for p in items])), np.zeros(len(firsts))
    solved = g4.interpolating_controls(items, solve=True)
    return solved.controls, np.asarray(solved.residual_distance).reshape(-1)


def build_mi_pieces(poses: g4.Element, member: np.ndarray, order: int) -> MiPieces:
    """Pieces of order ``order`` (2 to 5) over the runs of ``member`` (M,) moves; ``poses``
    are the program's ``M + 1`` poses. A piece whose controls cannot be solved to pass through
    its poses (Newton's method misses by more than `_MISS_MM`, as between poses far apart in
    angle) is cut into pieces of the order below, and counted in ``lowered``."""
    m = len(member)
    pieces = [p for first, end in _runs(member) for p in _cut(int(first), int(end), order)]
    lowered = 0
    while True:
        by_order: dict[int, list[int]] = {}
        for lo, k in pieces:
            by_order.setdefault(k, []).append(lo)
        solved = {k: _solve(poses, np.asarray(los), k) for k, los in by_order.items()}
        failed = {
            (lo, k)
            for k, los in by_order.items()
            for lo, miss in zip(los, solved[k][1], strict=True)
            if miss > _MISS_MM
        }
        if not failed:
            break
        lowered += len(failed)
        pieces = [
            q
            for p in pieces
            for q in (_cut(p[0], p[0] + p[1] - 1, p[1] - 1) if p in failed else [p])
        ]
    order_of = np.zeros(m, dtype=np.int64)
    piece = np.zeros(m, dtype=np.int64)
    place = np.zeros(m, dtype=np.int64)
    for k, los in by_order.items():
        moves = np.asarray(los)[:, None] + np.arange(k - 1)
        order_of[moves] = k
        piece[moves] = np.arange(len(los))[:, None]
        place[moves] = np.arange(k - 1)
    residual = max((float(np.max(r)) for _, r in solved.values()), default=0.0)
    return MiPieces(
        order_of, piece, place, {k: c for k, (c, _) in solved.items()}, residual, lowered
    )
