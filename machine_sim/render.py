"""``python -m machine_sim.render``: a picture of a machine, offscreen (no viewer).

Sets the axes by inverse kinematics for a tool tilted against the workpiece and renders the
model's ``overview`` camera to a PNG. ``--model`` takes any packaged model or an MJCF path;
``--all DIR`` writes one picture per packaged model (the README's table of machines uses
``docs/machines/``). Needs an OpenGL context without a display: set ``MUJOCO_GL=egl`` (or
``osmesa``) when there is no screen, as on a server.

    MUJOCO_GL=egl python -m machine_sim.render --all docs/machines
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from machine_sim.machine.kinematics import inverse_kinematics
from machine_sim.machine.model import MODEL_NAMES, load_machine


def render(
    out: Path, tilt_deg: float = 34.0, azimuth_deg: float = 46.0, model: str | None = None
) -> Path:
    """Render ``model`` (default trunnion_ac) with the tool ``tilt_deg`` off the table normal."""
    from PIL import Image  # noqa: PLC0415 (pillow comes with matplotlib)

    machine = load_machine(model)
    t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
    tip_mm = np.array([10.0, -5.0, 0.0])
    axis = np.array([np.sin(t) * np.sin(a), np.sin(t) * np.cos(a), np.cos(t)])
    q = inverse_kinematics(machine, tip_mm, axis, branch=None)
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
    parser = argparse.ArgumentParser(
        prog="python -m machine_sim.render",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("out/machine.png"), help="the PNG")
    parser.add_argument("--model", default=None, help=f"one of {', '.join(MODEL_NAMES)}, or .xml")
    parser.add_argument("--all", type=Path, metavar="DIR", help="every packaged model into DIR")
    parser.add_argument("--tilt-deg", type=float, default=34.0, help="tool tilt (default 34)")
    args = parser.parse_args(argv)
    if args.all is not None:
        for name in MODEL_NAMES:
            print(f"wrote {render(args.all / f'{name}.png', args.tilt_deg, model=name)}")
        return 0
    print(f"wrote {render(args.out, args.tilt_deg, model=args.model)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
