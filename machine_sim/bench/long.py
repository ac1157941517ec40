"""``python -m machine_sim.bench long``: whole production programs in windows (issue 25).

Each run is a fresh process (``python -m machine_sim.bench.long_child``), so that its peak
memory is its own; it runs the program in mode tcp as ``machine-sim run PROGRAM --report``
does (the report only: no sample kept), and reports its wall time, its machine time and its
peak resident memory. Printed, each against its baseline in this run:

* the 4 500-move program of ``bench programs``: the real-time factor (machine time over
  wall time; target >= 30) and the peak memory (target <= 1 GiB), beside the same program
  kept whole (every sample held, as before issue 25) for the ratio;
* the long-program generator's 15-minute and 2-hour programs (seed 1): the real-time factor
  (target >= 30) and peak memory of each (targets: the 2-hour one <= 1.5 GiB and <= 1.25x
  the 15-minute one's);
* each stage's share of the 15-minute run's wall time (`machine_sim.bench.long_child`);
* the 15-minute and the 2-hour programs split over workers: 1 and 2 on the process pool, 2
  on a Dask LocalCluster (`machine_sim.bench.split`; targets, on the 2-hour one: 2 workers
  >= 1.8x faster than 1, Dask within 1.15x of the pool), and the serial share that bounds
  the ratio.

``--quick``: a 500-move program and 2- and 6-minute generated ones (a smoke run; the
targets are not checked). The 2-hour runs take about 20 minutes.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from machine_sim.bench.long_child import run_child as _child
from machine_sim.bench.program_reading import make_program
from machine_sim.programs.standard import long_finishing_program

_GIB = 1024.0**3


def _line(label: str, got: dict[str, Any]) -> str:
    factor = got["machine_s"] / got["wall_s"]
    return (
        f"  {label}: {got['machine_s']:,.1f} s of machine time in {got['wall_s']:,.1f} s: "
        f"{factor:.1f}x real time; peak memory {got['peak_bytes'] / _GIB:.2f} GiB"
    )


def run(quick: bool = False) -> int:
    moves = 500 if quick else 4_500
    short_min, long_min = (2.0, 6.0) if quick else (15.0, 120.0)
    with tempfile.TemporaryDirectory() as tmp:
        replay = Path(tmp) / "replay.ngc"
        replay.write_text(make_program(moves, seed=1))
        kept, windowed = _child(replay, keep=True), _child(replay, keep=False)
        print(f"the {moves:,}-move program of `bench programs` (mode tcp):")
        print(_line("every sample kept (as before)", kept))
        print(_line("report only, in windows", windowed))
        print(
            f"  memory {windowed['peak_bytes'] / kept['peak_bytes']:.2f}x of kept (target <= "
            f"1 GiB), speed {kept['wall_s'] / windowed['wall_s']:.2f}x of kept (target >= 30x "
            "real time)"
        )
        figures = {}
        for minutes in (short_min, long_min):
            path = Path(tmp) / f"long_{minutes:g}.ngc"
            path.write_text(long_finishing_program(minutes, seed=1))
            figures[minutes] = _child(path, keep=False, stages=minutes == short_min)
        print("the long-program generator (seed 1, mode tcp, report only):")
        for minutes, got in figures.items():
            print(_line(f"{minutes:g} min programmed", got))
        ratio = figures[long_min]["peak_bytes"] / figures[short_min]["peak_bytes"]
        print(
            f"  peak memory {long_min:g} min / {short_min:g} min: {ratio:.2f}x "
            "(target <= 1.25x; the 2-hour one <= 1.5 GiB)"
        )
        shares: dict[str, float] = figures[short_min].get("stages") or {}
        if shares:
            total = sum(shares.values())
            print(f"  stage shares of the {short_min:g}-minute run's wall time:")
            for stage, seconds in sorted(shares.items(), key=lambda kv: -kv[1]):
                print(f"    {stage:<22} {seconds:7.1f} s  {seconds / total:6.1%}")
        from machine_sim.bench.split import section  # noqa: PLC0415

        section(Path(tmp) / f"long_{short_min:g}.ngc", short_min)
        long_path = Path(tmp) / f"long_{long_min:g}.ngc"
        section(long_path, long_min, sequential=figures[long_min])
    return 0
