"""``python -m machine_sim.bench cut``: material removal on the bicubic patch's raster finish
against the run that produced the poses (issue 22).

The scenario (`SCENARIO`, written here so that the figure does not move with the shipped
scenarios) is the paper's bicubic patch at 60 x 60 mm, finished by a raster of linear MI
with a bull-nose cutter D10 r2 at a lead of 5 deg on the machine. In the same process:

1. the run itself (`run_scenario` with ``[stock] cut = false``: path, feed, ruckig, MuJoCo
   servos, errors), wall and CPU seconds;
2. the cut of its simulated poses at every servo sample, as the run does it with a
   ``[stock]`` (`needles_on_patch`, `sweep_needles` in numba's threads, NUMBA_NUM_THREADS;
   `surface_deviation`; the default ``[stock] stages``, "sim" only), at 0.05 mm: its wall
   seconds against the run's, the time the user waits (target: at most 1x), its CPU
   seconds (all threads') against the run's, the cutter instances, the exact
   needle–cutter ray tests and the needles screened before them, per second; then the
   same cut in one thread, its times, and its heights and counts compared bit for bit;
3. the screen's worth: the kernel with ``screen = False`` (every needle near an instance
   ray-tested) on a window of the path, its time against the screened kernel's on the same
   window, and the heights compared bit for bit;
4. the cost against the resolution for this fixed surface: the cut at 0.4, 0.2, 0.1 and
   0.05 mm and the least-squares exponent of CPU time in 1/resolution (target: at most 2,
   quadratic), and the exponent between the two finest alone.

``--quick``: a 6 mm step-over and 0.4-0.1 mm (a smoke run; the 0.05 mm target is not
checked).

The kernel is compiled (or loaded from numba's cache) on a few poses before any timing. The
run is timed once: on a fresh checkout its own compiled kernels are built during it (numba
caches them), which flatters the ratio; run the benchmark a second time for the figure.
CPU seconds are the process's (`time.process_time`, every thread's): on a shared machine
they are the steadier figure, and the ratio is printed for both; the target is the wall
ratio, since the issue's "time" is what the user waits for. The run itself is mostly one
thread (MuJoCo's servo loop), the cut uses every core numba is given.
"""

from __future__ import annotations

import math
import os
import time
import tomllib
from dataclasses import dataclass

import numba
import numpy as np

from machine_sim._paths import SCENARIO_DIR
from machine_sim.evaluate.cut_kernel import Needles, Sweep, needles_on_patch, sweep_needles
from machine_sim.evaluate.cut_stats import SurfaceDeviation, surface_deviation
from machine_sim.evaluate.results import RunResult
from machine_sim.geometry.cutter import Cutter
from machine_sim.run import run_scenario
from machine_sim.scenario import parse_scenario

SCENARIO = """\
name = "bench_cut_finish_bicubic_bull"
description = "bicubic patch, raster finish, linear MI, bull D10 r2 at 5 deg lead (bench cut)"

[surface]
paper = "bicubic"
scale = 10.0

[toolpath]
method = "mi"
order = 2
pattern = "raster"
stepover_mm = {stepover}
pose_spacing_mm = 5.0
lead_deg = 5.0         # the cutter's heel lifted clear of the cut surface, as 5-axis finishing does

[tool]
shape = "bull"
diameter_mm = 10.0
corner_radius_mm = 2.0

[stock]
cut = false

[machine]
feed_mm_min = 3000
corner_tolerance_mm = 0.02
part_offset_mm = [-30.0, -30.0, 0.0]
"""
RESOLUTION_MM = 0.05
RESOLUTIONS_MM = (0.4, 0.2, 0.1, 0.05)
ALLOWANCE_MM = 0.5
BELOW_MM = 1.0
TARGET_RATIO = 1.0
TARGET_EXPONENT = 2.0
# What the sweep reads of a needle: base, normal (float64 x 3 each), height, sleep interval.
_BYTES_SWEPT = 72
# The unscreened baseline's window: this many servo samples from the middle of the run.
WINDOW = 6000


@dataclass(frozen=True)
class _Cut:
    """One timed cut: wall and CPU seconds, the sweep's counts and the figures."""

    resolution_mm: float
    needles: int
    wall_s: float
    cpu_s: float
    sweep: Sweep
    deviation: SurfaceDeviation


def _cut(
    result: RunResult, cutter: Cutter, resolution_mm: float, threads: int | None = None
) -> _Cut:
    """The run's cut at one resolution, as the run does it (module docstring, 2);
    ``threads`` as `sweep_needles` takes it (default numba's thread count, as the run)."""
    assert result.surface is not None
    tool = result.tool_sim
    wall, cpu = time.perf_counter(), time.process_time()
    needles = needles_on_patch(result.surface, resolution_mm, ALLOWANCE_MM, BELOW_MM)
    sweep = sweep_needles(
        needles, tool.tip_mm, tool.tool_axis, cutter, resolution_mm, threads=threads
    )
    deviation = surface_deviation(needles, sweep.height_mm, edge_margin_mm=cutter.radius_mm)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return _Cut(resolution_mm, len(needles), wall, cpu, sweep, deviation)


def _warm(result: RunResult, cutter: Cutter) -> None:
    """Compile the kernel (or load it from the cache) on a few poses."""
    assert result.surface is not None
    needles = needles_on_patch(result.surface, 1.0, ALLOWANCE_MM, BELOW_MM)
    tool = result.tool_sim
    for screen in (True, False):
        sweep_needles(needles, tool.tip_mm[:4], tool.tool_axis[:4], cutter, 1.0, screen=screen)
    sweep_needles(needles, tool.tip_mm[:4], tool.tool_axis[:4], cutter, 1.0, threads=1)


def _window(
    needles: Needles, result: RunResult, cutter: Cutter, screen: bool
) -> tuple[float, Sweep]:
    """CPU seconds and the sweep of the baseline's window (module docstring, 3)."""
    tool = result.tool_sim
    middle = len(tool.tip_mm) // 2
    part = slice(max(0, middle - WINDOW // 2), middle + WINDOW // 2)
    cpu = time.process_time()
    sweep = sweep_needles(
        needles, tool.tip_mm[part], tool.tool_axis[part], cutter, RESOLUTION_MM, screen=screen
    )
    return time.process_time() - cpu, sweep


def _exponent(cuts: list[_Cut]) -> tuple[float, float]:
    """The least-squares slope of log(CPU s) against log(1/resolution) over all the cuts,
    and the slope between the two finest."""
    x = np.log([1.0 / c.resolution_mm for c in cuts])
    y = np.log([c.cpu_s for c in cuts])
    fit = float(np.polyfit(x, y, 1)[0])
    last = float((y[-1] - y[-2]) / (x[-1] - x[-2]))
    return fit, last


def run(quick: bool = False) -> int:
    """Print the comparison (module docstring); 0 when every target holds, else 1."""
    scenario = parse_scenario(
        tomllib.loads(SCENARIO.format(stepover=6.0 if quick else 4.0)),
        where=str(SCENARIO_DIR / "<bench cut>"),
    )
    cutter = scenario.cutter()
    assert cutter is not None
    wall, cpu = time.perf_counter(), time.process_time()
    result = run_scenario(scenario)
    run_wall, run_cpu = time.perf_counter() - wall, time.process_time() - cpu
    samples = len(result.tool_sim.tip_mm)
    print(
        f"{scenario.description}: {samples:,} servo samples ({samples * result.dt_s:.1f} s "
        f"of machine time); the run {run_wall:.2f} s wall, {run_cpu:.2f} s CPU"
    )
    _warm(result, cutter)
    threads = numba.get_num_threads()
    resolutions = RESOLUTIONS_MM[:-1] if quick else RESOLUTIONS_MM
    cuts = [_cut(result, cutter, res) for res in resolutions]
    print(
        f"  {'res mm':>7}{'needles':>11}{'instances':>11}{'ray tests':>12}{'screened':>12}"
        f"{'wall s':>8}{'CPU s':>8}{'tests/s':>10}{'cut/run':>9}{'scallop um':>12}"
        f"{'gouge um':>10}"
    )
    for c in cuts:
        sw, dev = c.sweep, c.deviation
        print(
            f"  {c.resolution_mm:>7.3f}{c.needles:>11,}{sw.instances:>11,}{sw.ray_tests:>12,}"
            f"{sw.screened:>12,}{c.wall_s:>8.2f}{c.cpu_s:>8.2f}{sw.ray_tests / c.cpu_s:>10.2e}"
            f"{c.cpu_s / run_cpu:>9.3f}{dev.scallop_max_mm * 1e3:>12.2f}"
            f"{dev.max_gouge_mm * 1e3:>10.2f}"
        )
    final = cuts[-1]
    ratio_cpu, ratio_wall = final.cpu_s / run_cpu, final.wall_s / run_wall
    ok = ratio_wall <= TARGET_RATIO
    print(
        f"  the cut at {final.resolution_mm:g} mm / the run, in {threads} threads: "
        f"{ratio_wall:.3f} wall (the user's time; target <= {TARGET_RATIO:g}): "
        f"{'ok' if ok else 'MISSED'}; {ratio_cpu:.3f} CPU (both threads' seconds)"
    )
    if not quick:
        serial = _cut(result, cutter, RESOLUTION_MM, threads=1)
        same_serial = bool(np.array_equal(serial.sweep.height_mm, final.sweep.height_mm)) and (
            serial.sweep[1:] == final.sweep[1:]
        )
        print(
            f"  the same cut in 1 thread: {serial.wall_s:.2f} s wall, {serial.cpu_s:.2f} s CPU: "
            f"{serial.wall_s / run_wall:.3f} wall, {serial.cpu_s / run_cpu:.3f} CPU against "
            f"the run; wall speed-up of {threads} threads {serial.wall_s / final.wall_s:.2f}x "
            f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores); heights "
            f"and counts {'identical' if same_serial else 'DIFFER'}"
        )
    else:
        same_serial = True
    per_instance = final.cpu_s / final.sweep.instances * 1e6
    pairs = final.sweep.ray_tests + final.sweep.screened
    print(
        f"  {per_instance:.1f} us CPU a cutter instance; {final.sweep.ray_tests / final.cpu_s:.3g}"
        f" exact needle-cutter ray tests/s, {pairs / final.cpu_s:.3g} needle-cutter pairs "
        "(screened + tested)/s"
    )
    fit, last = _exponent(cuts)
    ok_exp = fit <= TARGET_EXPONENT
    print(
        f"  cost against 1/resolution: exponent {fit:.2f} (least squares over "
        f"{resolutions[0]:g}-{resolutions[-1]:g} mm; target <= {TARGET_EXPONENT:g}): "
        f"{'ok' if ok_exp else 'MISSED'}; {last:.2f} between the two finest (the needles' "
        f"arrays {final.needles * _BYTES_SWEPT / 2**20:.0f} MiB)"
    )
    assert result.surface is not None
    needles = needles_on_patch(result.surface, RESOLUTION_MM, ALLOWANCE_MM, BELOW_MM)
    t_screen, screened = _window(needles, result, cutter, screen=True)
    t_all, every = _window(needles, result, cutter, screen=False)
    same = bool(np.array_equal(screened.height_mm, every.height_mm))
    print(
        f"  the screen, on {screened.instances:,} instances mid-run at {RESOLUTION_MM:g} mm: "
        f"{every.ray_tests:,} ray tests unscreened in {t_all:.2f} s CPU, "
        f"{screened.ray_tests:,} + {screened.screened:,} screened in {t_screen:.2f} s: "
        f"{t_all / max(t_screen, 1e-9):.1f}x; heights {'identical' if same else 'DIFFER'}"
    )
    return 0 if ok and ok_exp and same and same_serial and math.isfinite(fit) else 1
