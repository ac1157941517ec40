"""The bodies of ``machine-sim run`` and ``machine-sim table``, with plain arguments.

`machine_sim.cli` parses the command line and calls these; they check every output path
before any work, run, and then write each output on its own, so that one output that cannot
be written loses none of the others.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from machine_sim._validate import read_toml
from machine_sim.errors import (
    FileKeyError,
    MachineSimError,
    OutputPathError,
    ScenarioError,
    SimulationError,
)
from machine_sim.evaluate.outputs import (
    atomic_path,
    check_output_path,
    write_bytes_atomic,
    write_text_atomic,
)
from machine_sim.evaluate.report import format_summary
from machine_sim.scenario import Scenario, load_scenario, parse_scenario

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_EXPECTATION",
    "EXIT_OK",
    "compare_command",
    "cut_table_command",
    "load_input",
    "post_command",
    "run_command",
    "split_settings",
    "table_command",
]

EXIT_OK, EXIT_EXPECTATION, EXIT_BAD_INPUT = 0, 1, 2


def _save_partial(partial: object, path: Path) -> str | None:
    """Save the arrays of a stage's partial result (AxisReferences or SimResult) as .npz."""
    if partial is None:
        return None
    arrays = {k: v for k, v in vars(partial).items() if isinstance(v, np.ndarray)}
    if not arrays:
        return None
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # type: ignore[arg-type]  # numpy stubs type kwargs as flags
    write_bytes_atomic("partial results", path, buffer.getvalue())
    return str(path)


def _keep_partial(scenario: Scenario, exc: SimulationError, base: Path) -> SimulationError:
    """Write the failed stage's arrays and a report naming the error; the error to raise."""
    kept = _save_partial(exc.partial, base.with_suffix(".partial.npz"))
    report = {"scenario": scenario.name, "error": str(exc), "partial": kept}
    write_text_atomic("--report", base.with_suffix(".json"), json.dumps(report, indent=2))
    exc.message += f"\n(partial results: {kept or 'none'})"
    return exc.locate(scenario.path)


def _write_outputs(writers: list[tuple[str, Callable[[], object]]]) -> list[OutputPathError]:
    """Run every writer; a failing one is collected, and the others still write."""
    failed: list[OutputPathError] = []
    for option, write in writers:
        try:
            write()
        except OutputPathError as exc:
            failed.append(exc)
        except OSError as exc:
            failed.append(OutputPathError(option, str(exc.filename or "?"), exc.strerror or ""))
    return failed


PROGRAM_SUFFIXES = (".ngc", ".nc", ".tap", ".cl", ".cls", ".apt", ".aptsource")


def load_input(
    file: str | Path,
    *,
    mode: str | None = None,
    order: int | None = None,
    machine: str | None = None,
    limits: str | None = None,
) -> Scenario:
    """A scenario file, or a program file run directly (a scenario of its ``[program]``
    alone); ``mode``, ``order``, ``machine`` and ``limits`` (a limits file, relative to the
    working directory) override the scenario's."""
    path = Path(file)
    if path.suffix.lower() in PROGRAM_SUFFIXES:
        if not path.is_file():  # named once, as `read_input` names a missing scenario
            why = "is a directory" if path.is_dir() else "no such program file"
            raise ScenarioError(
                f"{why}; expected a G-code or APT program file", context=(str(path),)
            )
        program: dict[str, Any] = {"path": str(path.resolve())}
        data: dict[str, Any] = {"name": path.stem, "program": program, "machine": {}}
    else:
        data = read_toml(path, "scenario")
        if (mode or order) and "program" not in data:
            raise ScenarioError(
                "--mode and --order choose a program's interpolation; this scenario has no "
                "[program]",
                context=(str(path),),
            )
    if mode:
        data["program"]["mode"] = mode
    if order:
        data["program"]["order"] = order
    if machine:
        data.setdefault("machine", {})["model"] = machine
    if limits:
        data.setdefault("machine", {})["limits_file"] = str(Path(limits).resolve())
    scenario = parse_scenario(data, where=str(path))
    if not scenario.name:
        scenario = scenario.model_copy(update={"name": path.stem})
    return scenario


def run_command(
    scenario_file: str | Path,
    *,
    mode: str | None = None,
    order: int | None = None,
    machine: str | None = None,
    limits: str | None = None,
    rrd: str | None = None,
    report: str | None = None,
    arrays: str | None = None,
    full_rate: bool = False,
    feed_plot: str | None = None,
    test_plot: str | None = None,
    surface_plot: str | None = None,
    surface_out: str | None = None,
    quiet: bool = False,
    window_cycles: int | None = None,
    workers: int | None = None,
    dask: str | None = None,
) -> int:
    """``machine-sim run``: exit 0 when every expectation holds, 1 when one fails.
    ``workers`` / ``dask``: the run split over a process pool or a Dask cluster
    (`machine_sim.split`), both checked before the scenario is read."""
    split = split_settings(workers, dask)
    scenario = load_input(scenario_file, mode=mode, order=order, machine=machine, limits=limits)
    report_path = report or (str(Path(rrd).with_suffix(".json")) if rrd else None)
    # Checked in the order the user named them (the report's default sits beside --rrd),
    # listed in the order a reader wants them.
    named = (("--rrd", rrd), ("--report", report_path), ("--arrays", arrays))
    surface = (("--surface-plot", surface_plot), ("--surface-out", surface_out))
    plots = (("--feed-plot", feed_plot), ("--test-plot", test_plot), *surface)
    _check_outputs(scenario, (*named, *plots))
    show = not quiet
    t0 = time.perf_counter()
    recording = _StreamedRecording(rrd, full_rate) if rrd else None
    try:
        result, stream = _run_for_outputs(
            scenario, named, plots, arrays, show, window_cycles, recording, split
        )
    except SimulationError as exc:
        base = Path(report_path or arrays or f"{scenario.name}.json")
        raise _keep_partial(scenario, exc, base) from None
    full: dict[str, Any] = {**result.report, "wall_time_s": time.perf_counter() - t0}
    if recording is not None:
        full["recording_rates"] = recording.sink.rates()
    writers: list[tuple[str, Callable[[], object]]] = []
    if report_path:
        text = json.dumps(full, indent=2)
        writers.append(("--report", lambda: write_text_atomic("--report", Path(report_path), text)))
    if arrays and not stream:
        from machine_sim.evaluate.arrays import write_arrays  # noqa: PLC0415

        writers.append(("--arrays", lambda: write_arrays(result, Path(arrays))))
    writers += _cut_writers(result.cut, arrays, surface_plot, surface_out)
    if recording is not None:
        writers.append(("--rrd", lambda: recording.finish(result)))
    if feed_plot:
        from machine_sim.evaluate.feed_plot import feed_plot as plot_feed  # noqa: PLC0415

        writers.append(("--feed-plot", lambda: plot_feed(result, Path(feed_plot))))
    if test_plot:
        writers.append(("--test-plot", _test_plot_writer(scenario, result, Path(test_plot))))
    failed = _write_outputs(writers)
    if show:
        outputs = {
            "--report": report_path,
            "--arrays": arrays,
            "--rrd": rrd,
            "--feed-plot": feed_plot,
            "--test-plot": test_plot,
            "--surface-plot": surface_plot,
            "--surface-out": surface_out,
        }
        if arrays and result.cut is not None:
            from machine_sim.evaluate.cut_outputs import cut_arrays_path  # noqa: PLC0415

            outputs["--arrays (needles)"] = str(cut_arrays_path(arrays))
        _print_run(full, {k: v for k, v in outputs.items() if v}, failed)
    if failed:
        raise MachineSimError(
            "\n".join(str(e) for e in failed) + "\n(the other outputs were written)"
        )
    bad = [e for e in full["expectations"] if not e["ok"]]
    for e in bad:
        print(
            f"{scenario_file}: expectation failed: [expect] {e['name']} = {e['value']:.6g}, "
            f"expected {e['op']} {e['threshold']:g}",
            file=sys.stderr,
        )
    return EXIT_EXPECTATION if bad else EXIT_OK


class _StreamedRecording:
    """``--rrd`` written as the run goes (`RecordingSink`) into a temporary beside the file:
    renamed when `finish` has closed it, deleted if the writing fails. A run that fails in
    its stages keeps the windows it finished as ``<rrd>.partial.rrd`` (the results computed
    are not lost); the file at ``rrd`` stays as it was."""

    def __init__(self, rrd: str, full_rate: bool) -> None:
        from machine_sim.evaluate.recording_stream import RecordingSink  # noqa: PLC0415

        self.partial_path = Path(rrd).with_suffix(".partial.rrd")
        self.stack = contextlib.ExitStack()
        temporary = self.stack.enter_context(atomic_path("--rrd", rrd))
        self.sink = RecordingSink(temporary, full_rate=full_rate)
        self.stack.callback(self.sink.disconnect)  # closed before the temporary goes

    def finish(self, result: Any) -> None:
        with self.stack:  # a failure here deletes the temporary (an OSError: OutputPathError)
            self.sink.finish(result)

    def abandon(self, exc: BaseException) -> None:
        """The run failed with ``exc``: a stage's failure (`SimulationError`) keeps the
        windows recorded as the partial recording, its error in the report (the message
        names the file); then the temporary is closed and deleted."""
        with contextlib.suppress(Exception):  # the run's error is the one to report
            if isinstance(exc, SimulationError):
                report = {"error": str(exc), "partial": True}
                if self.sink.finish_partial(report):
                    os.replace(self.sink.path, self.partial_path)
                    exc.message += f"\n(partial recording: {self.partial_path})"
        with contextlib.suppress(Exception):
            self.stack.__exit__(type(exc), exc, exc.__traceback__)


def _run_for_outputs(
    scenario: Scenario,
    named: tuple[tuple[str, str | None], ...],
    plots: tuple[tuple[str, str | None], ...],
    arrays: str | None,
    show: bool,
    window_cycles: int | None,
    recording: _StreamedRecording | None = None,
    split: Any = None,
) -> tuple[Any, bool]:
    """The run, keeping every sample only for the outputs that need them; and whether the
    arrays were streamed. Parquet arrays of a run that does not cut are written as it goes, a
    row group a window, and keep no sample in memory (npz, and a run that cuts, write the file
    whole at the end). The ``recording`` (--rrd) is written as the run goes, decimated, and
    keeps no sample either (the caller finishes it)."""
    from machine_sim.run import run_scenario  # noqa: PLC0415  (mujoco, ruckig: on demand)
    from machine_sim.window import DEFAULT_WINDOW_CYCLES  # noqa: PLC0415

    stream = bool(arrays) and Path(str(arrays)).suffix.lower() == ".parquet" and not _cuts(scenario)
    # Every output but the report and the recording reads every sample, the streamed arrays
    # excepted.
    kept = [(flag, value) for flag, value in (*named, *plots) if flag not in _STREAMED]
    kept = [(flag, value) for flag, value in kept if not (stream and flag == "--arrays")]
    try:
        with contextlib.ExitStack() as stack:
            rows = stack.enter_context(atomic_path("--arrays", str(arrays))) if stream else None
            result = run_scenario(
                scenario,
                progress=show and sys.stderr.isatty(),
                keep_for=tuple(flag for flag, value in kept if value),
                window_cycles=DEFAULT_WINDOW_CYCLES if window_cycles is None else window_cycles,
                stream_arrays=rows,
                stream_recording=None if recording is None else recording.sink,
                split=split,
            )
    except BaseException as exc:
        if recording is not None:
            recording.abandon(exc)
        raise
    return result, stream


_STREAMED = ("--report", "--rrd")  # outputs that keep no sample of the run


def split_settings(workers: int | None, dask: str | None) -> Any:
    """``--workers`` / ``--dask`` as `split.SplitSettings` (None: the run is not split),
    refused before any work if they cannot work (a scheduler nothing answers at)."""
    if workers is None and dask is None:
        return None
    from machine_sim.split import check_split, probe_scheduler  # noqa: PLC0415

    settings = check_split(workers, dask)
    probe_scheduler(dask, settings.connect_timeout_s)
    return settings


def _cut_writers(
    cut: Any, arrays: str | None, surface_plot: str | None, surface_out: str | None
) -> list[tuple[str, Callable[[], object]]]:
    """The writers of the machined surface's outputs (without a cut, a failure for each one
    asked for: a [program] on a [surface] that names no cutter)."""
    if cut is None:

        def refuse(option: str, out: str) -> Callable[[], object]:
            def fail() -> None:
                raise OutputPathError(
                    option, out, "the program names no cutter (CUTTER, or a [program] "
                    "tool_table_mm entry with diameter_mm) and the scenario has no [tool]",
                )  # fmt: skip

            return fail

        asked = (("--surface-plot", surface_plot), ("--surface-out", surface_out))
        return [(option, refuse(option, out)) for option, out in asked if out]
    from machine_sim.evaluate import cut_outputs  # noqa: PLC0415  (numba: on demand)

    writers: list[tuple[str, Callable[[], object]]] = []
    if arrays:
        needles = cut_outputs.cut_arrays_path(arrays)
        writers.append(("--arrays", lambda: cut_outputs.write_cut_arrays(cut, needles)))
    if surface_plot:
        from machine_sim.evaluate.cut_plot import surface_plot as plot  # noqa: PLC0415

        writers.append(("--surface-plot", lambda: plot(cut, Path(surface_plot))))
    if surface_out:
        mesh = Path(surface_out)
        writers.append(("--surface-out", lambda: cut_outputs.write_surface_mesh(cut, mesh)))
    return writers


def _test_plot_writer(scenario: Scenario, result: Any, path: Path) -> Callable[[], object]:
    """The writer of ``--test-plot``: the plot of the standard test the scenario runs."""
    if scenario.circular_test is not None:
        from machine_sim.evaluate.circular_plot import circular_plot  # noqa: PLC0415

        circle = scenario.circular_test
        return lambda: circular_plot(result, circle, path)
    if scenario.cone_frustum is not None:
        from machine_sim.evaluate.cone_plot import cone_plot  # noqa: PLC0415

        cone = scenario.cone_frustum
        return lambda: cone_plot(result, cone, path)
    from machine_sim.evaluate.r_test_plot import r_test_plot  # noqa: PLC0415

    assert scenario.r_test is not None  # checked with the outputs
    held = scenario.r_test
    return lambda: r_test_plot(result, held, path)


def _check_outputs(scenario: Scenario, outputs: tuple[tuple[str, str | None], ...]) -> None:
    """Every output path writable before the run starts, in the order the user named them."""
    given = dict(outputs)
    tests = (scenario.circular_test, scenario.r_test, scenario.cone_frustum)
    if given.get("--test-plot") and all(t is None for t in tests):
        raise FileKeyError(
            scenario.path,
            "--test-plot",
            given["--test-plot"],
            "a scenario with [circular_test], [r_test] or [cone_frustum]",
        )
    if (given.get("--surface-plot") or given.get("--surface-out")) and not _cuts(scenario):
        option = "--surface-plot" if given.get("--surface-plot") else "--surface-out"
        raise FileKeyError(
            scenario.path,
            option,
            given[option],
            "a scenario that cuts: a [tool] (or a program naming its cutter) on a "
            "[surface], with [stock] cut = true",
        )
    if given.get("--surface-out"):
        suffix = Path(str(given["--surface-out"])).suffix.lower()
        if suffix not in (".stl", ".ply"):
            found = f"suffix {suffix!r}" if suffix else "no suffix"
            raise OutputPathError(
                "--surface-out", str(given["--surface-out"]), f"{found}: expected .stl or .ply"
            )
    for option, out in outputs:
        if out:
            check_output_path(option, Path(out))
    if given.get("--arrays"):
        from machine_sim.evaluate.arrays import check_arrays_suffix  # noqa: PLC0415

        check_arrays_suffix(Path(str(given["--arrays"])))


def _cuts(scenario: Scenario) -> bool:
    """Whether the run may cut: a [tool] (or a [program], which may name its cutter) on a
    design surface, [stock] cut on."""
    named = scenario.cutter() is not None or scenario.program is not None
    return named and scenario.surface is not None and scenario.stock.cut


def _print_run(
    report: dict[str, Any], outputs: dict[str, str], failed: list[OutputPathError]
) -> None:
    print(format_summary(report))
    limits = report.get("machine", {}).get("limits")
    if limits:
        print(limits)
    print(f"wall time {report['wall_time_s']:.1f} s")
    split = report.get("split")
    if split:
        print(
            f"split: {split['windows']} windows on a {split['executor']} "
            f"({split['split_points_at_rest']} split points at rest, "
            f"{split['split_points_moving']} moving), each after a run-in of "
            f"{split['run_in_s']:.3f} s simulated again"
            + (" (servo loop sensitive below an encoder count: see the report)"
               if split["servo_sensitive"] else "")
        )  # fmt: skip
    not_written = {e.option for e in failed}
    names = {
        "--report": "report",
        "--arrays": "arrays",
        "--rrd": "recording",
        "--feed-plot": "feed plot",
        "--test-plot": "test plot",
        "--surface-plot": "surface plot",
        "--surface-out": "machined surface",
        "--arrays (needles)": "needles",
    }
    for option, out in outputs.items():
        if option.split(" ")[0] in not_written:  # "--arrays (needles)" with "--arrays"
            continue
        hint = f"  (open it with: rerun {out})" if option == "--rrd" else ""
        print(f"{names[option]}: {out}{hint}")


def table_command(
    scenario_files: Sequence[str | Path],
    *,
    json_file: str | None = None,
    plots_dir: str | None = None,
    samples: str | None = None,
) -> int:
    """``machine-sim table``: exit 1 if a cell differs from its expected value."""
    from machine_sim.table import (  # noqa: PLC0415
        compute_table,
        format_table,
        paper_scenarios,
        summary_line,
    )

    if json_file:
        check_output_path("--json", Path(json_file))
    if plots_dir:
        check_output_path("--plots", Path(plots_dir), directory=True)
    paths = [Path(p) for p in scenario_files] or paper_scenarios()
    scenarios = [load_scenario(p) for p in paths]  # all inputs checked before any work
    all_rows = []
    for sc in scenarios:
        rows = compute_table(sc, samples=samples)
        all_rows.extend(rows)
        title = f"{sc.name}: {sc.description}" if sc.description else sc.name
        print(format_table(title, rows))
        print()
        if plots_dir:
            _table_plots(sc, rows, Path(plots_dir))
    if json_file:
        text = json.dumps([r.as_json() for r in all_rows], indent=2)
        write_text_atomic("--json", Path(json_file), text)
        print(f"wrote {json_file}")
    line = summary_line(scenarios, all_rows)
    if line:
        print(line)
    failed = [r for r in all_rows if r.within is False]
    for r in failed:
        print(
            f"expectation failed: {r.scenario} {r.method} n={r.n} differs from its "
            "[[expect.cell]] beyond the tolerance",
            file=sys.stderr,
        )
    return EXIT_EXPECTATION if failed else EXIT_OK


def cut_table_command(
    scenario_file: str | Path,
    *,
    parts: Sequence[str] | None = None,
    cutters: Sequence[str] | None = None,
    methods: Sequence[str] | None = None,
    json_file: str | None = None,
    markdown: bool = False,
    quiet: bool = False,
) -> int:
    """``machine-sim cut-table``: the machined surface of CI against MI for each cutter."""
    from machine_sim import cut_table as ct  # noqa: PLC0415

    if json_file:
        check_output_path("--json", Path(json_file))
    done: list[Any] = []

    def keep(row: Any) -> None:
        """Each row to --json as it comes: a long table's rows survive a later failure."""
        done.append(row)
        if json_file:
            text = json.dumps([r.as_json() for r in done], indent=2)
            write_text_atomic("--json", Path(json_file), text)

    rows = ct.cut_table(
        scenario_file,
        parts=parts or ct.DEFAULT_PARTS,
        cutters=cutters or ct.CUTTERS,
        methods=methods or ct.DEFAULT_METHODS,
        progress=not quiet and sys.stderr.isatty(),
        on_row=keep,
    )
    title = (
        f"{Path(scenario_file).name}: the machined surface (max gouge, max excess, highest "
        "scallop, µm), commanded path and simulated machine, at equal pose counts"
    )
    print(ct.format_cut_table(title, rows, markdown=markdown))
    if json_file:
        print(f"wrote {json_file}")
    failed = [r for r in rows if r.error is not None]
    if failed:
        first = failed[0]
        raise MachineSimError(
            f"{len(failed)} of {len(rows)} cases failed (their rows say why); the first, "
            f"{first.part}, {first.cutter}, {first.method}: {first.error}"
        )
    return EXIT_OK


def _table_plots(scenario: Scenario, rows: list[Any], out: Path) -> None:
    from machine_sim.evaluate.table_plots import error_plot, grid_picture  # noqa: PLC0415

    png = error_plot(rows, out / f"{scenario.name}_errors.png", scenario.name)
    first = rows[0].pieces
    pic = grid_picture(
        first, out / f"{scenario.name}_grid.png", f"{scenario.name}: n = {first.lines.n}"
    )
    print(f"wrote {png} and {pic}")


_COMPARE_COLUMNS = (
    ("e_chord_mm", "chord mm"),
    ("e_axis_dev_deg", "axis dev deg"),
    ("e_interp_mm", "e_I mm"),
    ("e_jerk_mm", "e_J mm"),
    ("e_servo_mm", "e_S mm"),
    ("e_total_mm", "e_T mm"),
)


def _compare_row(report: dict[str, Any]) -> dict[str, float | None]:
    errs = report["errors"]
    row: dict[str, float | None] = {
        key: (errs[key]["max_abs"] if errs.get(key) else None) for key, _ in _COMPARE_COLUMNS
    }
    row["cycle_time_s"] = report["cycle_time_s"]
    row["programmed_time_s"] = report.get("programmed_time_s")
    axes = report["axes"]
    for name in ("A", "C"):
        row[f"{name}_peak_velocity_ratio"] = (
            axes[name]["peak_velocity_ref"] / axes[name]["velocity_limit"] if name in axes else None
        )
    return row


def _format_compare(title: str, rows: dict[str, dict[str, float | None]]) -> str:
    head = f"{'mode':<8}" + "".join(f"{label:>14}" for _, label in _COMPARE_COLUMNS)
    head += f"{'cycle s':>10}{'program s':>11}{'A v/V':>8}{'C v/V':>8}"
    lines = [title, head]
    for mode, row in rows.items():  # axis, tcp, vector, mi (mi:k for order k)
        cells = "".join(
            f"{row[key]:>14.6f}" if row[key] is not None else f"{'n/a':>14}"
            for key, _ in _COMPARE_COLUMNS
        )
        prog = row["programmed_time_s"]
        a, c = row["A_peak_velocity_ratio"], row["C_peak_velocity_ratio"]
        lines.append(
            f"{mode:<8}{cells}{row['cycle_time_s']:>10.3f}"
            + (f"{prog:>11.3f}" if prog is not None else f"{'':>11}")
            + (f"{a:>8.2f}" if a is not None else f"{'':>8}")
            + (f"{c:>8.2f}" if c is not None else f"{'':>8}")
        )
    return "\n".join(lines)


def compare_command(
    file: str | Path,
    *,
    modes: Sequence[str] = ("axis", "tcp", "vector", "mi"),
    machine: str | None = None,
    limits: str | None = None,
    json_file: str | None = None,
    plot: str | None = None,
) -> int:
    """``machine-sim compare``: one program under every interpolation a controller could use,
    side by side: the error split, the cycle time beside the programmed one, rotary peaks."""
    for option, out in (("--json", json_file), ("--plot", plot)):
        if out:
            check_output_path(option, Path(out))
    from machine_sim.run import run_scenario  # noqa: PLC0415

    rows: dict[str, dict[str, float | None]] = {}
    for spec in modes:
        mode, _, order = spec.partition(":")
        order_n = int(order) if order else None
        scenario = load_input(file, mode=mode, order=order_n, machine=machine, limits=limits)
        report = dict(run_scenario(scenario).report)
        rows[spec] = _compare_row(report)
    print(_format_compare(f"{Path(file).name}: every mode on one machine (max |error|)", rows))
    if json_file:
        write_text_atomic("--json", Path(json_file), json.dumps(rows, indent=2))
        print(f"wrote {json_file}")
    if plot:
        from machine_sim.evaluate.compare_plot import compare_plot  # noqa: PLC0415

        compare_plot(rows, Path(plot), title=Path(file).name)
        print(f"wrote {plot}")
    return EXIT_OK


def post_command(
    scenario_file: str | Path,
    out: str,
    *,
    format: str = "linuxcnc",
    feed_mode: str = "G94",
    chord_tol_mm: float | None = None,
) -> int:
    """``machine-sim post``: a scenario's precision poses (or, with a chordal tolerance, its
    interpolated path) written as a program."""
    check_output_path("--out", Path(out))
    scenario = load_scenario(scenario_file)
    from machine_sim.machine.model import load_machine  # noqa: PLC0415
    from machine_sim.programs import post  # noqa: PLC0415
    from machine_sim.run import build_path, model_path  # noqa: PLC0415

    machine = load_machine(model_path(scenario.machine.model, scenario.path))
    path, _, frames = build_path(scenario, machine)
    passes = len(path.lines.along)
    source: Any
    if chord_tol_mm is not None:
        source = path
    else:
        source = list(frames.reshape(passes, -1, 4, 4))
    text = post(
        source,
        machine,
        format=format,
        feed_mode=feed_mode,
        feed_mm_min=scenario.machine.feed_mm_min,
        header={"scenario": scenario.path, "name": scenario.name},
        chord_tol_mm=chord_tol_mm if chord_tol_mm is not None else 0.01,
    )
    write_text_atomic("--out", Path(out), text)
    print(f"wrote {out} ({len(text.splitlines())} lines, {format}, {feed_mode})")
    return EXIT_OK
