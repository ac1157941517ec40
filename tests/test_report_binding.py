"""The report's binding share: a sample binds on a limit only near it."""

from __future__ import annotations

import numpy as np
import pytest

from machine_sim.evaluate.report import BINDING_RATIO, binding_shares


def test_a_sample_binds_only_near_a_limit() -> None:
    names = ("X", "Y", "Z", "A", "C")
    # 10 samples: 2 at X velocity >= 0.9, 1 at C jerk = 0.9 exactly, 4 moving far from any
    # limit (one of them labelled X velocity at 29 %), 2 at rest, 1 a link move (NaN).
    ratio = np.array([0.95, 1.0, BINDING_RATIO, 0.29, 0.5, 0.1, 0.89, 0.0, 0.0, np.nan])
    axis = np.array([0, 0, 4, 0, 1, 2, 3, 0, 0, -1])
    kind = np.array([0, 0, 2, 0, 1, 2, 0, 0, 0, -1])
    shares = binding_shares(ratio, axis, kind, names)
    assert shares == {"X velocity": 0.2, "C jerk": 0.1, "feed": 0.4, "none": 0.3}
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-12)
    assert binding_shares(np.zeros(0), np.zeros(0, int), np.zeros(0, int), names) == {}
