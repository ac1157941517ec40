"""``python -m machine_sim.render``: a picture of the machine, offscreen (no viewer).

Sets the axes by inverse kinematics for a tool tilted against the workpiece and renders the
model's ``overview`` camera to a PNG. Needs an OpenGL context without a display: set
``MUJOCO_GL=egl`` (or ``osmesa``) when there is no screen, as on a server.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from machine_sim.machine.kinematics import inverse_kinematics
from machine_sim.machine.model import load_machine


def render(out: Path, tilt_deg: float = 34.0, azimuth_deg: float = 46.0) -> Path:
    """Render the machine with the tool ``tilt_deg`` off the table normal to ``out``."""
    from PIL import Image  # noqa: PLC0415 (pillow comes with matplotlib)

    machine = load_machine()
    t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
    tip_mm = np.array([10.0, -5.0, 0.0])
    axis = np.array([np.sin(t) * np.sin(a), np.sin(t) * np.cos(a), np.cos(t)])
    q = inverse_kinematics(machine, tip_mm, axis)
    data = mujoco.MjData(machine.model)
    data.qpos[list(machine.qpos_adr)] = machine.q_to_si(q)
    mujoco.mj_forward(machine.model, data)
    with mujoco.Renderer(machine.model, 480, 640) as renderer:
        renderer.update_scene(data, camera="overview")
        pixels = renderer.render()
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m machine_sim.render", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("out/machine.png"))
    parser.add_argument("--tilt-deg", type=float, default=34.0)
    args = parser.parse_args(argv)
    print(f"wrote {render(args.out, args.tilt_deg)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
