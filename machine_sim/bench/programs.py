"""``python -m machine_sim.bench programs``: reading programs, and replaying one end to end.

* a 100 000-line program read and converted to precision poses, against `gcodeparser`'s
  tokenising of the same text in the same run (`machine_sim.bench.program_reading`; target ≥ 3×);
* a 4 500-move program replayed through the whole testbed (feed schedule, IK, ruckig, MuJoCo,
  errors) and recorded: real-time factor, peak memory and recording size (targets: ≥ 20× real
  time, under 2 GiB, a recording under 200 MB);
* corners blended within G64 P against exact stops, on ``five_axis_demo.ngc`` and a long
  generated finishing program, at the AC trunnion's limits and at LinuxCNC-like ones
  (`machine_sim.bench.program_blending`: cycle against the programmed time, the speed-up, the
  largest ratio to a joint limit);
* 1 000 generated programs of CAM's awkward shapes, each read, built and planned: how many end
  in a result, a clear error, a traceback (`machine_sim.bench.program_property`);
* whole production programs in windows (`machine_sim.bench.long`, also on its own as
  ``python -m machine_sim.bench long``): the 4 500-move program and the generated 15-minute
  and 2-hour ones, each in its own process, real time and peak memory against their targets.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from machine_sim.bench._memory import peak_rss_bytes, reset_peak
from machine_sim.bench.long import run as run_long
from machine_sim.bench.program_blending import run as run_blending
from machine_sim.bench.program_property import run as run_property
from machine_sim.bench.program_reading import make_program
from machine_sim.bench.program_reading import run as run_reading
from machine_sim.evaluate.recording_stream import write_recording
from machine_sim.run import run_scenario
from machine_sim.scenario import parse_scenario


def _peak_rss_gib() -> float:
    return peak_rss_bytes() / 1024**3


def run(quick: bool = False) -> int:
    run_reading(quick=quick)
    n_moves = 500 if quick else 4_500
    reset_peak()  # the replay's own peak, not the reading benchmark's before it
    with tempfile.TemporaryDirectory() as tmp:
        program = Path(tmp) / "replay.ngc"
        program.write_text(make_program(n_moves, seed=1))
        scenario = parse_scenario({"program": {"path": str(program), "mode": "tcp"}}, str(program))
        t0 = time.perf_counter()
        result = run_scenario(scenario)
        wall = time.perf_counter() - t0
        t1 = time.perf_counter()
        rrd = write_recording(result, Path(tmp) / "replay.rrd")
        t_rec = time.perf_counter() - t1
        size_mb = rrd.stat().st_size / 1e6
    machine_s = float(result.t_s[-1] + result.dt_s)
    print(f"replay: a {n_moves:,}-move TCP program, {machine_s:.1f} s of machine time")
    print(f"  run {wall:.1f} s: {machine_s / wall:.1f}x real time (target >= 20)")
    print(f"  recording {t_rec:.1f} s, {size_mb:.0f} MB (target < 200 MB)")
    print(f"  peak memory of the replay {_peak_rss_gib():.2f} GiB (target < 2 GiB)")
    run_blending(quick=quick)
    run_property(quick=quick)
    run_long(quick=quick)
    return 0
