"""The ``machine-sim`` command line.

Exit codes: 0 when every expectation holds, 1 when one fails (the message names it), 2 for bad
input (the message names the file, key and value) or a stage that could not go on (the message
names the cycle and axis; partial results are saved). A user's mistake never ends in a traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from typing import Any

from g4 import G4Error
from machine_sim.errors import (
    FollowingErrorAlarm,
    InfeasibleScheduleError,
    MachineSimError,
    SplitWindowLost,
)

__all__ = ["exit_code", "main"]

EXIT_OK, EXIT_INFEASIBLE, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED = 130

_DESCRIPTION = """\
A 5-axis machining testbed for Cripps & Mullineux (2016): precision poses on a surface,
curve (CI) or motion (MI) interpolation in the geometric algebra G4, and a simulated
AC-trunnion mill that follows the result.

examples:
  machine-sim table                         reproduce the paper's Tables 4 and 6
  machine-sim table --plots out/figures     ... and write Figures 10, 12 and 14 as PNG
  machine-sim table my_surface.toml         the same table for your own scenario
  machine-sim run scenarios/machine_bicubic_mi.toml --rrd out/run.rrd
  machine-sim run scenarios/pole_pass.toml --arrays out/pole.parquet
  machine-sim run scenarios/finish_bicubic_bull.toml --surface-plot out/bull.png
  machine-sim sweep scenarios/sweep_convergence.toml --out out/sweep
  machine-sim run scenarios/programs/five_axis_demo.ngc --mode vector
  machine-sim compare scenarios/programs/five_axis_demo.ngc --plot out/modes.png
  machine-sim cut-table scenarios/finish_table.toml --parts bicubic,wavy:7 --markdown
  machine-sim post scenarios/machine_bicubic_mi.toml --out out/bicubic.ngc

exit codes: 0 every expectation holds; 1 one failed (named); 2 bad input (the file, key and
value named) or a stage that could not go on (the cycle and axis named, partial results kept).
"""


def _whole_at_least_2(text: str) -> int:
    """An argparse type: a whole number >= 2 (a bad one exits 2 naming the flag and value)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number >= 2") from None
    if value < 2:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number >= 2")
    return value


MAX_WORKERS = 1024
"""The most worker processes ``--workers`` takes: a process each (beyond it the operating
system's own limits answer, with a traceback)."""
MAX_MINUTES = 1440.0
"""The longest program ``generate long`` writes: a day of machining (about 2 million moves,
130 MB of G-code); a longer job is several programs."""
MAX_TOLERANCE_MM = 10.0
"""The largest path tolerance (G64 P) taken: beyond 10 mm it is no longer a finishing
tolerance but a typing mistake (issue 23, "Bad input")."""
_MODES = ("axis", "tcp", "vector", "mi")


def _whole_at_least_1(text: str) -> int:
    """An argparse type: a number of worker processes, 1 to `MAX_WORKERS`."""
    expected = f"expected a whole number of worker processes from 1 to {MAX_WORKERS}"
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {expected}") from None
    if not 1 <= value <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"{text!r}: {expected}")
    return value


def _order(text: str) -> int:
    """An argparse type: an MI order, a whole number from 2 to 5."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 2 <= value <= 5:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a whole number from 2 (slerp) to 5, with --mode mi"
        )
    return value


def _seed(text: str) -> int:
    """An argparse type: a seed, a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number >= 0")
    return value


def _finite_in(low: float, high: float, what: str) -> Callable[[str], float]:
    """An argparse type: a finite number in (``low``, ``high``], ``what`` it is."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and low < value <= high):
            top = "" if high == math.inf else f" and <= {high:g}"
            raise argparse.ArgumentTypeError(f"{text!r}: expected {what} > {low:g}{top}")
        return value

    return parse


def _modes(text: str) -> list[str]:
    """An argparse type: ``--modes``, comma-separated modes, ``mi:K`` for MI of order K."""
    modes = [m.strip() for m in text.split(",") if m.strip()]
    expected = f"expected comma-separated modes among {', '.join(_MODES)} (mi:3 for order 3)"
    if not modes:
        raise argparse.ArgumentTypeError(f"{text!r}: {expected}")
    for spec in modes:
        mode, colon, order = spec.partition(":")
        if mode not in _MODES:
            raise argparse.ArgumentTypeError(f"{spec!r}: {expected}")
        if colon and (mode != "mi" or order not in ("2", "3", "4", "5")):
            raise argparse.ArgumentTypeError(
                f"{spec!r}: an order (2 to 5) goes with mi only, as mi:3"
            )
    return modes


def _cmd_table(args: argparse.Namespace) -> int:
    from machine_sim.commands import table_command  # noqa: PLC0415

    return table_command(
        args.scenarios, json_file=args.json, plots_dir=args.plots, samples=args.samples
    )


def _cmd_run(args: argparse.Namespace) -> int:
    from machine_sim.commands import run_command  # noqa: PLC0415

    return run_command(
        args.scenario,
        mode=args.mode,
        order=args.order,
        machine=args.machine,
        limits=args.limits,
        rrd=args.rrd,
        report=args.report,
        arrays=args.arrays,
        full_rate=args.full_rate,
        feed_plot=args.feed_plot,
        test_plot=args.test_plot,
        surface_plot=args.surface_plot,
        surface_out=args.surface_out,
        quiet=args.quiet,
        window_cycles=args.window_cycles,
        workers=args.workers,
        dask=args.dask,
    )


def _cmd_cut_table(args: argparse.Namespace) -> int:
    from machine_sim.commands import cut_table_command  # noqa: PLC0415

    def listed(text: str | None) -> list[str] | None:
        return [x.strip() for x in text.split(",") if x.strip()] if text else None

    return cut_table_command(
        args.scenario,
        parts=listed(args.parts),
        cutters=listed(args.cutters),
        methods=listed(args.methods),
        json_file=args.json,
        markdown=args.markdown,
        quiet=args.quiet,
    )


def _cmd_compare(args: argparse.Namespace) -> int:
    from machine_sim.commands import compare_command  # noqa: PLC0415

    return compare_command(
        args.file,
        modes=args.modes,
        machine=args.machine,
        limits=args.limits,
        json_file=args.json,
        plot=args.plot,
    )


def _cmd_generate(args: argparse.Namespace) -> int:
    from pathlib import Path  # noqa: PLC0415

    from machine_sim.programs.standard import write_long_program  # noqa: PLC0415

    if not (math.isfinite(args.minutes) and 0.0 < args.minutes <= MAX_MINUTES):
        print(
            f"machine-sim: error: --minutes {args.minutes:g}: expected a finite number of "
            f"minutes > 0 and <= {MAX_MINUTES:g} (a day)",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    out = Path(args.out)
    try:
        n_moves = write_long_program(
            out, args.minutes, args.seed, kind=args.kind, tolerance_mm=args.tolerance_mm
        )
    except OSError as err:
        print(f"machine-sim: error: --out {out}: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"wrote {out}: {n_moves} feed moves, {args.minutes:g} min programmed")
    return EXIT_OK


def _cmd_post(args: argparse.Namespace) -> int:
    from machine_sim.commands import post_command  # noqa: PLC0415

    return post_command(
        args.scenario,
        args.out,
        format=args.format,
        feed_mode=args.feed_mode,
        chord_tol_mm=args.chord_tol_mm,
    )


def _cmd_sweep(args: argparse.Namespace) -> int:
    from machine_sim.sweep import main_sweep  # noqa: PLC0415

    return main_sweep(
        args.sweep,
        args.out,
        workers=args.workers,
        dask=args.dask,
        fail_on_error=args.fail_on_error,
        quiet=args.quiet,
    )


def _add_cut_table(sub: Any) -> None:
    """The ``cut-table`` subcommand."""
    ct = sub.add_parser(
        "cut-table",
        help="the machined surface of CI against MI, for ball, flat and bull-nose cutters",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="""\
What a CMM would see after a finish pass: for every part x cutter x method, the scenario is
run on the simulated machine and its real cutter is swept through the poses twice, along the
commanded path alone (the interpolation's surface) and along the simulated machine's poses.
Each row gives the deepest gouge (cut below the design surface), the most excess material
left and the highest scallop between passes, in µm, and the cycle time.

  parts    the scenario's own [surface] ("own"), the paper's two patches ("bicubic",
           "biquadratic": at the own part's scale if that is a paper patch, else 60 mm;
           placed as the machine_* scenarios place them) and seeded random parts 40 x 30 mm
           ("wavy:7", "tilted:3", "flat:1": kind and seed)
  cutters  ball, flat end and bull nose, all of the [tool]'s diameter (the bull's corner
           radius is the [tool]'s, else D/5), at the [toolpath]'s lead angle (5 deg if it has
           none: a flat end at no lead cuts with its whole bottom, not its edge)
  methods  CI and MI of each order at EQUAL POSE COUNTS on the same raster passes: order k
           uses n / (k - 1) pieces of k poses, so every method interpolates the same n + 1
           precision poses a pass (an order k - 1 does not divide n is left out)

The scenario needs a [surface], a [tool] and [toolpath] pattern = "raster"; its [stock]
sets the needles' resolution (a coarse one, 0.1-0.2 mm, keeps a full table to minutes).
The machine, servo and feed are the scenario's. --markdown prints the table for the README.""",
        epilog="example: machine-sim cut-table scenarios/finish_table.toml "
        '--parts own,wavy:7 --methods "linear CI,linear MI" --markdown',
    )
    ct.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file with a [tool]")
    ct.add_argument(
        "--parts",
        help="comma-separated: own, bicubic, biquadratic, <flat|tilted|wavy>:<seed> "
        "(default bicubic,biquadratic,wavy:7,tilted:3)",
    )
    ct.add_argument("--cutters", help="comma-separated among ball,flat,bull (default all)")
    ct.add_argument(
        "--methods",
        help="comma-separated method names (default linear CI,quadratic CI,linear MI,"
        "quadratic MI; also cubic MI, quartic MI)",
    )
    ct.add_argument("--markdown", action="store_true", help="print a markdown table")
    ct.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    ct.add_argument("--quiet", action="store_true", help="no progress bar")
    ct.set_defaults(func=_cmd_cut_table)


def _add_generate(sub: Any) -> None:
    g = sub.add_parser(
        "generate",
        help="write a generated program (a production-length finishing program)",
        description="Write a generated program to a file.",
    )
    gsub = g.add_subparsers(dest="program", required=True, metavar="PROGRAM")
    long = gsub.add_parser(
        "long",
        help="a production-length 5-axis finishing program (TCP, G93)",
        description=(
            "A zigzag finishing raster over a seeded random part, posted for the AC trunnion "
            "with TCP (M428) and G93 inverse-time feeds, whose feed moves take MINUTES of "
            "programmed time (rows, then passes, make the length; the feed, about 1200 "
            "mm/min, is set to hit the minutes). Example: machine-sim generate long "
            "--minutes 120 --seed 1 --out out/long.ngc, then: machine-sim run out/long.ngc "
            "--mode tcp (a run with only --report, --rrd or --arrays FILE.parquet keeps no "
            "sample: memory bounded by its window)."
        ),
    )
    long.add_argument(
        "--minutes",
        type=float,
        required=True,
        help=f"programmed time, min (> 0, at most {MAX_MINUTES:g}: a day)",
    )
    long.add_argument("--seed", type=_seed, default=0, help="the part's and passes' seed (0)")
    long.add_argument(
        "--kind",
        choices=("flat", "tilted", "wavy"),
        default="tilted",
        help=(
            "the random part (tilted: the tool axis stays 18 deg or more off the pole; on wavy "
            "parts it passes near the pole, where C whirls)"
        ),
    )
    long.add_argument(
        "--tolerance-mm",
        type=_finite_in(0.0, MAX_TOLERANCE_MM, "a path tolerance in mm"),
        default=0.01,
        help=f"the G64 P path tolerance, mm (0.01; > 0, at most {MAX_TOLERANCE_MM:g})",
    )
    long.add_argument("--out", required=True, help="the .ngc file to write")
    long.set_defaults(func=_cmd_generate)


def _add_compare(sub: Any) -> None:
    c = sub.add_parser(
        "compare",
        help="one program under every interpolation a controller could use, side by side",
        description="Run a program (or a scenario with a [program]) in each mode and print the "
        "error split, the cycle time beside the programmed time and the rotary peaks.",
    )
    c.add_argument("file", metavar="PROGRAM", help="program or scenario file")
    c.add_argument(
        "--modes",
        type=_modes,
        default="axis,tcp,vector,mi",
        help="comma-separated; mi:3 for order 3",
    )
    c.add_argument("--machine", metavar="NAME", help="a model in models/")
    _add_limits(c)
    c.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    c.add_argument("--plot", metavar="PNG", help="write the side-by-side plot")
    c.set_defaults(func=_cmd_compare)


def _add_limits(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--limits",
        metavar="FILE",
        help="your controller's axis limits instead of the model's: a LinuxCNC .ini "
        "([JOINT_n] / [AXIS_L] MAX_VELOCITY, MAX_ACCELERATION, MAX_JERK; [TRAJ] COORDINATES, "
        "LINEAR_UNITS) or a .toml of [axes.X] velocity_mm_s, acceleration_mm_s2, jerk_mm_s3 "
        "(rotary: _deg_s ...). Without a jerk, 100/s x the acceleration (LinuxCNC 2.9 has "
        "none). Same as [machine] limits_file",
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="machine-sim",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    t = sub.add_parser(
        "table",
        help="reproduce Tables 4 and 6, or the same table for your scenarios",
        description="Compute the interpolation-error table (max -, max +, range in mm) of each "
        "scenario's [table] section. With no scenario, the paper's two patches, each cell shown "
        "as 'paper | ours | relative difference'. Exits 1 if a cell differs from the paper by "
        "more than the scenario's [expect] tolerance.",
    )
    t.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="scenario TOML files")
    t.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    t.add_argument("--plots", metavar="DIR", help="write Figure 10/12/14-style PNGs here")
    t.add_argument(
        "--samples",
        choices=("paper", "dense"),
        help="paper: n + 1 samples a piece (§6); dense: the true extremes (default: scenario's)",
    )
    t.set_defaults(func=_cmd_table)

    r = sub.add_parser(
        "run",
        help="run one scenario on the simulated machine (headless)",
        description="Interpolate the scenario's tool path, time it by feed, run inverse "
        "kinematics, ruckig jerk limits and the MuJoCo servo simulation, and report the "
        "interpolation, jerk-limit, servo and total errors. Exits 1 if an [expect] threshold "
        "fails, 2 for bad input.",
    )
    r.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="scenario TOML file, or a program (.ngc .nc .tap: G-code; .cl .cls .apt .aptsource: "
        "APT CL)",
    )
    r.add_argument(
        "--mode",
        choices=("axis", "tcp", "vector", "mi"),
        help="a program's interpolation: axis (joint space), tcp (tip straight, A C linear: "
        "LinuxCNC M428, Fanuc G43.4), vector (tip straight, tool axis on a great circle), "
        "mi (G4 slerp of the poses); default tcp",
    )
    r.add_argument("--order", type=_order, help="with --mode mi: 2 (slerp) to 5")
    r.add_argument("--machine", metavar="NAME", help="a model in models/ (default trunnion_ac)")
    _add_limits(r)
    r.add_argument("--rrd", metavar="FILE", help="write a rerun recording (open: rerun FILE)")
    r.add_argument("--report", metavar="FILE", help="JSON report (default: next to --rrd or none)")
    r.add_argument(
        "--arrays",
        metavar="FILE",
        help="every per-sample series (time, axes cmd/ref/sim, tool tips and axes, errors) as "
        ".parquet or .npz, units in the column names",
    )
    r.add_argument(
        "--full-rate",
        action="store_true",
        help="record every servo sample in --rrd (default: long runs are decimated to what a "
        "viewer shows, every peak kept; the report says each signal's rate). Streamed too; "
        "its tool paths are held to the end (~40 B a cycle)",
    )
    r.add_argument(
        "--feed-plot",
        metavar="PNG",
        help="plot the tip feed along the path, coloured by the axis and limit that binds",
    )
    r.add_argument(
        "--test-plot",
        metavar="PNG",
        help="the plot of the scenario's standard test: with [circular_test] the ballbar's polar "
        "plot, both directions overlaid; with [r_test] the tip's deviation against the angle; "
        "with [cone_frustum] the flank's deviation from the cone, polar",
    )
    r.add_argument(
        "--surface-plot",
        metavar="PNG",
        help="with a [tool]: the machined surface's deviation from the design surface as a CMM "
        "colour map, one panel per [stock] stage (red + excess, blue - gouge, grey uncut, µm)",
    )
    r.add_argument(
        "--surface-out",
        metavar="FILE",
        help="with a [tool]: the simulated machine's machined surface as a mesh, .stl or .ply "
        "(the PLY carries each vertex's deviation and colour)",
    )
    r.add_argument(
        "--window-cycles",
        type=_whole_at_least_2,
        metavar="N",
        help="servo cycles the stages after the feed timing take at a time (default 65536, "
        "65.5 s at 1 kHz): a long program runs in memory bounded by the window; --rrd and "
        "--arrays FILE.parquet are written as it goes; only npz arrays, a plot, a cut or a "
        "standard test keep every sample. The results do not depend on it",
    )
    r.add_argument(
        "--workers",
        type=_whole_at_least_1,
        metavar="N",
        help="split the run over N local processes: the feed timing runs here, then the "
        "windows between split points (the command's exact stops where it has them, else "
        "where it moves within the axis limits) follow in parallel, each after a run-in "
        "simulated again and discarded. The report's 'split' says how. e_S and e_T equal the "
        "run without it within 0.1 um on the ideal servo and a cascade with friction; with "
        "encoder counts and a drive resonance (the realistic preset) the run itself moves by "
        "microns under a change of 1e-12, and the report flags it. With --dask local: "
        "the cluster's size",
    )
    r.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="split the run (as --workers) over a Dask cluster: 'local' starts one on this "
        "machine (--workers N processes, default: the cores), tcp://host:8786 uses a running "
        "scheduler (refused at once if nothing answers there)",
    )
    r.add_argument("--quiet", action="store_true", help="no summary table or progress bar")
    r.set_defaults(func=_cmd_run)

    _add_compare(sub)

    _add_cut_table(sub)
    po = sub.add_parser(
        "post",
        help="write a scenario's precision poses (or its interpolated path) as a program",
        description="The post-processor: TCP on, the rotary axes from the machine's inverse "
        "kinematics (branch continuity, C unwinding, the pole rule), deterministic output.",
    )
    po.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file")
    po.add_argument("--out", metavar="FILE", required=True, help="the program to write")
    po.add_argument("--format", choices=("linuxcnc", "fanuc", "apt"), default="linuxcnc")
    po.add_argument("--feed-mode", choices=("G94", "G93"), default="G94")
    po.add_argument(
        "--chord-tol-mm",
        type=_finite_in(0.0, math.inf, "a chordal tolerance in mm"),
        help="post the interpolated path sampled to this chordal tolerance (default: the "
        "precision poses)",
    )
    po.set_defaults(func=_cmd_post)

    _add_generate(sub)

    s = sub.add_parser(
        "sweep",
        help="run the cartesian product of scenario parameters",
        description="Run every case of a sweep file on a local process pool or a Dask cluster, "
        "appending each result as it finishes (rerun to resume).",
    )
    s.add_argument("sweep", metavar="SWEEP", help="sweep TOML file")
    s.add_argument("--out", metavar="DIR", required=True, help="results directory")
    s.add_argument(
        "--workers", type=_whole_at_least_1, default=None, help="local processes (default: cores)"
    )
    s.add_argument("--dask", metavar="ADDRESS", help="'local' or tcp://host:8786")
    s.add_argument("--fail-on-error", action="store_true", help="exit 1 if any case failed")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_sweep)
    return parser


def exit_code(func: Callable[[], int]) -> int:
    """``func()``'s exit code, with every error a user can cause as the command line prints
    it: its message on stderr and exit 1 (what the path, the servo or the workers do on this
    machine) or 2 (bad input), never a traceback."""
    try:
        return func()
    except (InfeasibleScheduleError, FollowingErrorAlarm, SplitWindowLost) as exc:
        # What the path, the servo or the workers do on this machine, not a malformed input:
        # exit 1.
        print(f"machine-sim: {exc}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except (MachineSimError, G4Error) as exc:
        print(f"machine-sim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        # Every size a user sets is bounded before allocation; this is the last line of defence.
        print(
            "machine-sim: error: out of memory: the run is larger than this machine; lower "
            "[toolpath] n or [machine] servo_rate_hz, or raise feed_mm_min",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("machine-sim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader of our output went away (`machine-sim run ... | head`): not an error.
        sys.stdout = open(os.devnull, "w")  # silences the flush at exit
        return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    return exit_code(lambda: func(args))


if __name__ == "__main__":
    raise SystemExit(main())
