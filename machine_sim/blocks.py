"""A run's blocks: the timed passes joined by their link moves into the commanded samples the
servos follow without a restart (`window.BlockCommand`), and the run's progress bar."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from machine_sim.control.feed import TimedPass
from machine_sim.control.links import link_move
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.machine.model import Machine
from machine_sim.programs import ProgramPath
from machine_sim.scenario import Scenario
from machine_sim.window import BlockCommand

__all__ = ["Progress", "run_blocks"]

_PROGRESS_MIN_S = 10.0  # machine seconds: a shorter run shows no progress bar
Located = Callable[[str], contextlib.AbstractContextManager[None]]

_PASS_FIELDS = {
    "q": "q",
    "qd": "qd",
    "qdd": "qdd",
    "tip": "tip_mm",
    "tool_axis": "tool_axis",
    "feed_mm_s": "feed_mm_s",
    "limit_ratio": "limit_ratio",
    "binding_axis": "binding_axis",
    "binding_kind": "binding_kind",
    "sigma": "sigma",
}


def _link_schedule(tip_mm: np.ndarray, dt_s: float) -> dict[str, np.ndarray]:
    """The schedule series of a link move (ruckig's own time-optimal plan, not a schedule)."""
    n = len(tip_mm)
    step = np.linalg.norm(np.diff(tip_mm, axis=0), axis=1)
    return {
        "feed_mm_s": np.concatenate(([0.0], step / dt_s))[:n],
        "limit_ratio": np.full(n, np.nan),
        "binding_axis": np.full(n, -1),
        "binding_kind": np.full(n, -1),
        "sigma": np.full(n, np.nan),
    }


@dataclass(frozen=True)
class _PassTake:
    """Samples [a, b) of a timed pass as command series (`window.COMMAND_KEYS`), evaluated
    from its compact plan (`TimedPass.window`). Plain data, so that a block pickles (a split
    run's workers evaluate their own windows' commands, `machine_sim.split`)."""

    tp: TimedPass
    index: int
    path: Any

    def __call__(self, a: int, b: int) -> dict[str, np.ndarray]:
        source = self.tp.window(a, b)
        out = {key: getattr(source, name) for key, name in _PASS_FIELDS.items()}
        n = len(out["q"])
        out["cutting"] = self._cutting(out["sigma"], n)
        out["pass_index"] = np.full(n, self.index)
        return out

    def _cutting(self, sigma: np.ndarray, n: int) -> np.ndarray:
        if isinstance(self.path, ProgramPath):
            return np.asarray(self.path.cutting(sigma), dtype=bool)
        return np.ones(n, dtype=bool)

    def cutting_count(self, a: int, b: int) -> int:
        """How many of samples [a, b) cut, from σ alone (no command evaluated)."""
        return int(np.count_nonzero(self._cutting(self.tp.sigma[a:b], b - a)))

    def peek(self, a: int, b: int) -> dict[str, np.ndarray]:
        """The tip and the limit ratio of samples [a, b), evaluated over that span alone
        (`TimedPass.span`): what a split run reads to choose its split points."""
        window = self.tp.span(a, b)
        return {"tip": window.tip_mm, "limit_ratio": window.limit_ratio}


def run_blocks(
    scenario: Scenario,
    timed: list[TimedPass],
    machine: Machine,
    dt_s: float,
    path: Any,
    located: Located,
) -> list[BlockCommand]:
    """The passes joined by link moves into blocks (one block unless ``link = "separate"``)."""
    blocks: list[BlockCommand] = []
    block = BlockCommand()
    for i, tp in enumerate(timed):
        if i > 0 and scenario.machine.link == "separate":
            blocks.append(block)
            block = BlockCommand()
        elif i > 0:
            with located(f"link move before pass {i}"):
                q, qd, qdd = link_move(
                    machine, timed[i - 1].q_end, tp.q_start, scenario.machine.retract_mm, dt_s
                )
            tip, tool_axis = forward_kinematics(machine, q)
            n = len(q)
            block.add_arrays(
                {
                    "q": q, "qd": qd, "qdd": qdd, "tip": tip, "tool_axis": tool_axis,
                    **_link_schedule(tip, dt_s),
                    "cutting": np.zeros(n, dtype=bool), "pass_index": np.full(n, -1),
                },
                rest=np.array([0, n - 1]),  # from the pass's last stop to the next one's first
            )  # fmt: skip
        block.add(len(tp.sigma), _PassTake(tp, i, path), rest=tp.stop_samples)
    blocks.append(block)
    return blocks


class Progress:
    """One bar over the run's machine time, with the time done and an ETA (none when
    disabled, or for a run shorter than `_PROGRESS_MIN_S`)."""

    def __init__(self, total: int, dt_s: float, enabled: bool) -> None:
        self.bar: Any = None
        self.dt_s = dt_s
        if enabled and total * dt_s >= _PROGRESS_MIN_S:
            from tqdm import tqdm  # noqa: PLC0415  (only on a terminal)

            self.bar = tqdm(
                total=round(total * dt_s, 3), desc="machine time", unit="s", leave=False,
                bar_format="{desc}: {n:.0f}/{total:.0f} s {bar} {elapsed}<{remaining}, {rate_fmt}",
            )  # fmt: skip

    def update(self, samples: int) -> None:
        if self.bar is not None:
            self.bar.n = round(samples * self.dt_s, 3)
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
