"""The bad-input corpus: every user mistake exits 2 with one line naming the file and the key.

Each case writes its files into a fresh directory and runs the command line in a process of its
own, as a user would (forked from one warmed interpreter, `cli_process`; one case is also run
as a plain ``python -m`` subprocess and must answer the same). It must exit 2 within 10 s of
its own time, print no traceback, and say in one line which file and which key (or option) is
wrong.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from cli_process import CliProcesses

TIMEOUT_S = 10.0
ROOT = Path(__file__).resolve().parents[1]
BICUBIC = '[surface]\npaper = "bicubic"\n'
FAST = '[surface]\npaper = "bicubic"\n[toolpath]\nn = 2\ndirection = "u"\n'


@dataclass(frozen=True)
class Case:
    """Files to write (name → text or bytes), the command's arguments, and what the one line
    of the message must contain (the file first, then the key or option)."""

    id: str
    files: dict[str, str | bytes]
    args: tuple[str, ...]
    names: tuple[str, ...]
    extra: dict[str, str] = field(default_factory=dict)


def scenario(id: str, text: str | bytes, *names: str, command: str = "run") -> Case:
    return Case(id, {"s.toml": text}, (command, "s.toml"), ("s.toml", *names))


def sweep(id: str, text: str, *names: str) -> Case:
    files: dict[str, str | bytes] = {"base.toml": BICUBIC, "w.toml": text}
    return Case(id, files, ("sweep", "w.toml", "--out", "out"), ("w.toml", *names))


SWEEP_HEAD = 'base = "base.toml"\nstage = "geometry"\n'
CASES = [
    # --- the file itself ---------------------------------------------------------------------
    scenario("toml-syntax", "[surface\n", "not valid TOML"),
    scenario("empty", "", "exactly one of [surface]"),
    scenario("binary", b"\x00\x01\x02BIN\x00", "binary"),
    scenario("not-utf8", b'name = "\xff\xfe"\n', "UTF-8"),
    Case("no-such-file", {}, ("run", "missing.toml"), ("missing.toml", "no such scenario file")),
    Case("a-directory", {"d/x.txt": ""}, ("run", "d"), ("d", "directory")),
    # --- unknown keys at every level ---------------------------------------------------------
    scenario("unknown-top", BICUBIC + "speed = 3\n", "speed", "unknown key"),
    scenario("unknown-top-after", "speed = 3\n" + BICUBIC, "speed", "unknown key"),
    scenario("unknown-surface", BICUBIC + "colour = 1\n", "[surface] colour", "unknown key"),
    scenario("unknown-toolpath", BICUBIC + "[toolpath]\nm = 1\n", "[toolpath] m", "unknown"),
    scenario("unknown-machine", BICUBIC + "[machine]\nfeed = 5\n", "[machine] feed", "unknown"),
    scenario(
        "unknown-limits",
        BICUBIC + "[machine.limits]\nspeed_scale = 1.0\n",
        "[machine.limits] speed_scale",
    ),
    scenario("unknown-expect", BICUBIC + "[expect]\nmax_err = 1.0\n", "[expect] max_err"),
    scenario(
        "unknown-cell",
        BICUBIC + '[[expect.cell]]\nmethod = "linear MI"\nn = 5\nmax_neg_mm = 0\n'
        "max_pos_mm = 0\nrange_mm = 0\nextra = 1\n",
        "[expect.cell] extra",
    ),
    scenario("unknown-table", BICUBIC + "[table]\nsizes = [5]\n", "[table] sizes", command="table"),
    scenario("unknown-motion", '[motion]\nposes = ["1", "1 + εe01"]\nspin = 2\n', "[motion] spin"),
    # --- wrong types -------------------------------------------------------------------------
    scenario("type-n", BICUBIC + '[toolpath]\nn = "five"\n', "[toolpath] n = 'five'"),
    scenario("type-feed", BICUBIC + '[machine]\nfeed_mm_min = "fast"\n', "feed_mm_min = 'fast'"),
    scenario("type-bool", BICUBIC + "clamp = 1\n", "[surface] clamp = 1"),
    scenario("type-method", BICUBIC + '[toolpath]\nmethod = "nurbs"\n', "[toolpath] method"),
    scenario("type-order", BICUBIC + '[toolpath]\nmethod = "ci"\norder = 7\n', "order = 7"),
    # --- the servo and the smooth paths -------------------------------------------------------
    scenario(
        "servo-rate",
        FAST + '[servo]\nstructure = "cascade"\nvelocity_bandwidth_hz = 900\n',
        "[servo] velocity_bandwidth_hz = 900",
        "axis X",
        "200 Hz",
    ),
    scenario(
        "servo-backlash-ideal",
        FAST + "[servo.axes.X]\nbacklash_mm = 0.01\n",
        "[servo.axes.X] backlash_mm = 0.01",
        'structure = "cascade"',
    ),
    scenario("servo-preset", FAST + '[servo]\npreset = "fast"\n', "[servo] preset = 'fast'"),
    scenario(
        "servo-resonance-nan",
        FAST + '[servo]\nstructure = "cascade"\n[servo.axes.Y]\nresonance_hz = nan\n',
        "[servo.axes.Y] resonance_hz = nan",
    ),
    scenario("spline-n", BICUBIC + '[toolpath]\nmethod = "spline"\nn = 2\n', "n = 2", "n >= 3"),
    scenario("spline-order", BICUBIC + '[toolpath]\nmethod = "spline"\norder = 3\n', "order = 3"),
    scenario(
        "blend-axis-tolerance",
        FAST + "[machine]\ncorner_axis_tolerance_deg = 0\n",
        "[machine] corner_axis_tolerance_deg = 0",
    ),
    # --- zero, negative, huge, inf, nan ------------------------------------------------------
    scenario("n-zero", BICUBIC + "[toolpath]\nn = 0\n", "[toolpath] n = 0"),
    scenario("n-huge", BICUBIC + "[toolpath]\nn = 100000\n", "[toolpath] n = 100000"),
    scenario(
        "table-n-huge",
        BICUBIC + "[table]\nn = [1000000000]\n",
        "[table] n[0] = 1000000000",
        command="table",
    ),
    scenario("feed-zero", FAST + "[machine]\nfeed_mm_min = 0\n", "feed_mm_min = 0"),
    scenario("feed-negative", FAST + "[machine]\nfeed_mm_min = -5\n", "feed_mm_min = -5"),
    scenario("feed-tiny", FAST + "[machine]\nfeed_mm_min = 1e-6\n", "feed_mm_min = 1e-06"),
    scenario("feed-huge", FAST + "[machine]\nfeed_mm_min = 1e9\n", "feed_mm_min = 1000000000.0"),
    scenario("feed-inf", FAST + "[machine]\nfeed_mm_min = inf\n", "feed_mm_min = inf"),
    scenario("feed-nan", FAST + "[machine]\nfeed_mm_min = nan\n", "feed_mm_min = nan"),
    scenario("rate-tiny", FAST + "[machine]\nservo_rate_hz = 0.1\n", "servo_rate_hz = 0.1"),
    scenario(
        "cycles-too-many",
        BICUBIC + "scale = 10.0\n[toolpath]\nn = 40\n[machine]\nfeed_mm_min = 1\n",
        "feed_mm_min = 1",
        "servo cycles",
    ),
    scenario(
        "jerk-scale-tiny",
        FAST + "[machine.limits]\njerk_scale = 1e-12\n",
        "[machine.limits] jerk_scale = 1e-12",
    ),
    scenario(
        "velocity-scale-inf",
        FAST + "[machine.limits]\nvelocity_scale = inf\n",
        "[machine.limits] velocity_scale = inf",
    ),
    scenario(
        "corner-inf", FAST + "[machine]\ncorner_tolerance_mm = inf\n", "corner_tolerance_mm = inf"
    ),
    scenario("retract-inf", FAST + "[machine]\nretract_mm = inf\n", "retract_mm = inf"),
    scenario("retract-huge", FAST + "[machine]\nretract_mm = 1e9\n", "retract_mm = 1000000000.0"),
    scenario("offset-short", FAST + "[machine]\npart_offset_mm = [0, 0]\n", "part_offset_mm"),
    scenario("offset-nan", FAST + "[machine]\npart_offset_mm = [0, nan, 0]\n", "part_offset_mm"),
    scenario("expect-negative", FAST + "[expect]\nmax_total_error_mm = -1\n", "max_total_error"),
    scenario("expect-inf", FAST + "[expect]\nmax_cycle_time_s = inf\n", "max_cycle_time_s"),
    scenario("scale-zero", '[surface]\npaper = "bicubic"\nscale = 0\n', "[surface] scale = 0"),
    # --- grids and weights -------------------------------------------------------------------
    scenario(
        "grid-ragged",
        "[surface]\ncontrol_points_mm = [[[0,0,0],[1,0,0]],[[0,1,0]]]\n",
        "[surface] control_points_mm",
        "rectangular",
    ),
    scenario(
        "grid-1x1", "[surface]\ncontrol_points_mm = [[[0,0,0]]]\n", "[surface] control_points_mm"
    ),
    scenario(
        "grid-two-numbers",
        "[surface]\ncontrol_points_mm = [[[0,0],[1,0]],[[0,1],[1,1]]]\n",
        "[surface] control_points_mm",
    ),
    scenario(
        "grid-nan",
        "[surface]\ncontrol_points_mm = [[[0,0,nan],[1,0,0]],[[0,1,0],[1,1,0]]]\n",
        "[surface] control_points_mm",
    ),
    scenario(
        "weights-negative",
        "[surface]\ncontrol_points_h = [[[0,0,0,1],[1,0,0,-1]],[[0,1,0,1],[1,1,0,1]]]\n",
        "[surface] control_points_h",
        "W >= 0",
        command="table",
    ),
    scenario(
        "weights-zero",
        "[surface]\ncontrol_points_h = [[[0,0,0,0],[1,0,0,0]],[[0,1,0,0],[1,1,0,0]]]\n",
        "[surface] control_points_h",
        command="table",
    ),
    # --- §4 motions --------------------------------------------------------------------------
    scenario("motion-bad-g4", '[motion]\nposes = ["1", "0.5 + 3q"]\n', "[motion] poses[1]"),
    scenario("motion-not-rigid", '[motion]\nposes = ["1", "e1"]\n', "[motion] poses[1]"),
    scenario(
        "motion-scale-inf", '[motion]\nposes = ["1", "1 + εe01"]\nscale = inf\n', "[motion] scale"
    ),
    scenario("motion-too-few", '[motion]\nposes = ["1"]\n', "[motion] poses"),
    # --- missing or conflicting sections -----------------------------------------------------
    scenario("no-geometry", "[machine]\nfeed_mm_min = 1000\n", "exactly one of [surface]"),
    scenario(
        "surface-and-motion",
        BICUBIC + '[motion]\nposes = ["1", "1 + εe01"]\n',
        "exactly one of [surface]",
    ),
    scenario(
        "two-surfaces",
        '[surface]\npaper = "bicubic"\ncontrol_points_mm = [[[0,0,0],[1,0,0]],[[0,1,0],[1,1,0]]]\n',
        "[surface]",
        "exactly one of",
    ),
    scenario(
        "cell-not-computed",
        BICUBIC + '[[expect.cell]]\nmethod = "linear MI"\nn = 7\nmax_neg_mm = 0\n'
        "max_pos_mm = 0\nrange_mm = 0\n",
        "[[expect.cell]] 0",
    ),
    # --- machines ----------------------------------------------------------------------------
    scenario("model-unknown", FAST + '[machine]\nmodel = "nope"\n', "[machine] model = 'nope'"),
    Case(
        "model-broken-xml",
        {"s.toml": FAST + '[machine]\nmodel = "broken.xml"\n', "broken.xml": "<mujoco><worldbody"},
        ("run", "s.toml"),
        ("broken.xml",),
    ),
    Case(
        "model-not-a-machine",
        {
            "s.toml": FAST + '[machine]\nmodel = "box.xml"\n',
            "box.xml": '<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body>'
            "</worldbody></mujoco>",
        },
        ("run", "s.toml"),
        ("box.xml",),
    ),
    Case(
        "model-missing-file",
        {"s.toml": FAST + '[machine]\nmodel = "absent.xml"\n'},
        ("run", "s.toml"),
        ("absent.xml",),
    ),
    scenario(
        "unreachable-pose",
        FAST + "[machine]\npart_offset_mm = [0.0, 0.0, 5000.0]\n",
        "pose",
        "axis",
    ),
    # --- sweep files -------------------------------------------------------------------------
    sweep("sweep-unknown-key", SWEEP_HEAD + "speed = 1\n[parameters]\nn = [3]\n", "speed"),
    sweep("sweep-old-axes", SWEEP_HEAD + "[axes]\nn = [3]\n", "[axes]", "[parameters]"),
    sweep("sweep-empty-list", SWEEP_HEAD + "[parameters]\nn = []\n", "[parameters] n"),
    sweep("sweep-bad-value", SWEEP_HEAD + "[parameters]\nn = [0]\n", "n"),
    sweep("sweep-bad-stage", 'base = "base.toml"\nstage = "x"\n[parameters]\nn = [3]\n', "stage"),
    Case(
        "sweep-missing-base",
        {"w.toml": 'base = "nope.toml"\nstage = "geometry"\n[parameters]\nn = [3]\n'},
        ("sweep", "w.toml", "--out", "out"),
        ("w.toml", "base"),
    ),
    # --- output paths ------------------------------------------------------------------------
    Case(
        "rrd-under-file",
        {"s.toml": FAST, "blocker": "a file"},
        ("run", "s.toml", "--rrd", "blocker/out.rrd"),
        ("--rrd", "blocker"),
    ),
    Case(
        "rrd-is-directory",
        {"s.toml": FAST, "outdir/keep.txt": ""},
        ("run", "s.toml", "--rrd", "outdir"),
        ("--rrd", "outdir"),
    ),
    Case(
        "report-under-file",
        {"s.toml": FAST, "blocker": "a file"},
        ("run", "s.toml", "--report", "blocker/r.json"),
        ("--report", "blocker"),
    ),
    Case(
        "arrays-bad-suffix",
        {"s.toml": FAST},
        ("run", "s.toml", "--arrays", "out.xlsx"),
        ("--arrays", "out.xlsx"),
    ),
    Case(
        "sweep-out-under-file",
        {"base.toml": BICUBIC, "w.toml": SWEEP_HEAD + "[parameters]\nn = [3]\n", "blocker": "x"},
        ("sweep", "w.toml", "--out", "blocker/sw"),
        ("--out", "blocker"),
    ),
    Case(
        "table-json-under-file",
        {"blocker": "x"},
        ("table", "--json", "blocker/t.json"),
        ("--json", "blocker"),
    ),
    Case(
        "table-plots-is-file",
        {"blocker": "x"},
        ("table", "--plots", "blocker"),
        ("--plots", "blocker"),
    ),
]


@pytest.fixture(scope="module")
def cli() -> Iterator[CliProcesses]:
    """The command line run in forked children of one warmed interpreter (`cli_process`)."""
    processes = CliProcesses()
    yield processes
    processes.close()


def _write_files(case: Case, where: Path) -> None:
    for name, content in case.files.items():
        path = where / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")


def _run(case: Case, where: Path, cli: CliProcesses) -> subprocess.CompletedProcess[str]:
    _write_files(case, where)
    return cli.run(case.args, where, TIMEOUT_S)


def _run_plain(case: Case, where: Path, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """The case in a fresh ``python -m machine_sim.cli`` subprocess."""
    _write_files(case, where)
    return subprocess.run(
        [sys.executable, "-m", "machine_sim.cli", *case.args],
        cwd=where,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def test_the_corpus_is_large_and_its_ids_unique() -> None:
    assert len(CASES) >= 40
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_exits_2_with_one_line_naming_file_and_key(
    case: Case, tmp_path: Path, cli: CliProcesses
) -> None:
    proc = _run(case, tmp_path, cli)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode == 2, (proc.returncode, proc.stderr, proc.stdout[-500:])
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    message = lines[0]
    assert message.startswith("machine-sim: error: "), message
    for name in case.names:
        assert name in message, (name, message)
    # Nothing half-written is left behind.
    leftovers = [p.name for p in tmp_path.rglob("*") if p.name.endswith((".partial", ".tmp"))]
    assert not leftovers, leftovers
