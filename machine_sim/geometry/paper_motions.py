"""The motions of the paper's §4 as machine moves: poses written in G4 notation, interpolated
by slerp (eq. 9), de Casteljau slerp (Table 1) or as a composed motion [Q^t][R^t] (§4.5).

A motion is one pass with a single piece (σ ∈ [0, 1]). Its poses are those of the tool in a
local frame placed at ``origin_mm`` in the workpiece frame; at the identity pose the tool axis
is the workpiece's +z. The paper's examples are a few units across: ``scale`` (mm per unit)
sizes them for the machine. Scaling lengths by λ multiplies an even element's e0-blades by λ.
There is no design surface: the commanded motion is itself the reference, so the interpolation
error is not defined and the total error is the simulated tip's distance from the commanded
path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

import g4
from machine_sim.errors import ScenarioError
from machine_sim.geometry.toolpath import LineSet

__all__ = ["MotionPath", "build_motion"]

Kind = Literal["slerp", "de_casteljau", "composed"]


@dataclass(frozen=True)
class MotionPath:
    """A §4 motion as one pass: ``poses`` are its control poses, already scaled and placed."""

    kind: str
    poses: g4.Element  # (k,)
    origin_mm: np.ndarray
    lines: LineSet
    method: str = "mi"
    order: int = 2
    # The motion turned about its own origin (a part set up at an angle), before the origin.
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    @property
    def label(self) -> str:
        return {
            "slerp": "slerp MI",
            "de_casteljau": f"order-{len(self.poses)} de Casteljau MI",
            "composed": "composed MI [Q^t][R^t]",
        }[self.kind]

    def motion(self, t: np.ndarray) -> g4.Element:
        if self.kind == "slerp":
            return g4.slerp(self.poses[0], self.poses[-1], t)
        if self.kind == "de_casteljau":
            return g4.de_casteljau(self.poses, t)
        return g4.compose_motions(*[self.poses[i] for i in range(len(self.poses))], t=t)

    def evaluate_line(self, line: int, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray, None]:
        """Tool tip and axis ``(M, 3)`` in the workpiece frame at motion parameters ``sigma``."""
        del line
        m = self.motion(np.clip(np.asarray(sigma, dtype=float), 0.0, 1.0)).as_matrix()
        r = self.rotation
        return m[:, :3, 3] @ r.T + self.origin_mm, m[:, :3, 2] @ r.T, None

    def frames(self) -> np.ndarray:
        """The given poses as tool frames ``(k, 4, 4)`` in the workpiece frame."""
        m = self.poses.as_matrix().copy()
        m[:, :3, :] = np.einsum("ij,kjl->kil", self.rotation, m[:, :3, :])
        m[:, :3, 3] += self.origin_mm
        return m


def build_motion(
    poses_text: list[str], kind: Kind, scale: float, origin_mm: list[float], where: str
) -> MotionPath:
    """Parse the poses (`g4.parse`), check them against ``kind`` and build the pass."""
    parsed = []
    for i, text in enumerate(poses_text):
        try:
            parsed.append(g4.parse(text).scale_lengths(scale))
        except g4.G4Error as exc:
            raise ScenarioError(f"{where}: [motion] poses[{i}] = {text!r}: {exc}") from None
    need = {"slerp": (2, 2), "de_casteljau": (2, 8), "composed": (1, 4)}[kind]
    if not need[0] <= len(parsed) <= need[1]:
        raise ScenarioError(
            f"{where}: [motion] poses: {len(parsed)} given; kind = {kind!r} takes "
            f"{need[0]} to {need[1]}"
        )
    stacked = g4.Element(np.stack([p.coeffs for p in parsed]))
    for i in range(len(parsed)):
        try:
            stacked[i].leading()
        except g4.G4Error as exc:
            raise ScenarioError(
                f"{where}: [motion] poses[{i}] = {poses_text[i]!r}: not a rigid transform: {exc}"
            ) from None
    lines = LineSet(1, np.array(["u"]), np.array([0.0]))
    return MotionPath(kind, stacked, np.asarray(origin_mm, dtype=float), lines)
