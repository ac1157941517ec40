"""The benchmarks' peak memory is the run's own: a child started by a large parent does not
report the parent's (``ru_maxrss`` does, on Linux: the long-program benchmark's children all
read 2.14 GiB, the size of the `bench programs` process that started them), and a stage of a
longer process can be measured from a reset."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from machine_sim.bench._memory import peak_rss_bytes, reset_peak

_MB = 1024.0**2
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def test_a_child_of_a_large_parent_reports_its_own_peak() -> None:
    ballast = np.ones(400 * 1024**2 // 8)  # 400 MB, every page touched
    parent = peak_rss_bytes()
    assert parent >= 400 * _MB
    code = "from machine_sim.bench._memory import peak_rss_bytes; print(peak_rss_bytes())"
    child = float(
        subprocess.run(
            [sys.executable, "-c", code], check=True, capture_output=True, text=True
        ).stdout
    )
    assert child < parent - 300 * _MB, (child / _MB, parent / _MB)
    del ballast


def test_a_reset_measures_what_comes_after_it() -> None:
    before = np.ones(300 * 1024**2 // 8)
    del before
    if not reset_peak():
        pytest.skip("this kernel cannot reset the peak")
    low = peak_rss_bytes()
    after = np.ones(100 * 1024**2 // 8)
    high = peak_rss_bytes()
    assert 80 * _MB <= high - low <= 200 * _MB, (high - low) / _MB
    del after
