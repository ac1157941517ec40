"""The offscreen picture of the machine, rendered in a subprocess with MUJOCO_GL=egl (an
OpenGL context without a display), so the rest of the suite never depends on OpenGL."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


def test_render_writes_a_picture_of_the_machine(tmp_path: Path) -> None:
    out = tmp_path / "m.png"
    done = subprocess.run(
        [sys.executable, "-m", "machine_sim.render", "--out", str(out)],
        env={**os.environ, "MUJOCO_GL": "egl"},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    if done.returncode != 0 and ("OpenGL" in done.stderr or "EGL" in done.stderr):
        pytest.skip(f"no offscreen OpenGL context here: {done.stderr.strip()[-200:]}")
    assert done.returncode == 0, done.stderr
    from PIL import Image

    pixels = np.asarray(Image.open(out))
    assert pixels.shape == (480, 640, 3)
    # Not a blank frame: the machine's parts and shading give many distinct colours.
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 500
