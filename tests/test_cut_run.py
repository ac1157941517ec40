"""The machined surface of a run (`evaluate.cut`): its split by stage, its outputs (surface
plot, STL / PLY mesh, needle arrays, recording), the report, ``[expect]`` and bad input.

One short scenario (the paper's bicubic patch scaled to 18 mm, three passes of a bull-nose
cutter, needles 0.2 mm apart) is run a few times; each run takes seconds.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from test_recording import Recording

from machine_sim import run as run_module
from machine_sim import window
from machine_sim.cli import main
from machine_sim.control.servo import SimResult
from machine_sim.evaluate.arrays import read_arrays, read_metadata
from machine_sim.evaluate.cut import SPLIT, cut_run
from machine_sim.evaluate.cut_outputs import (
    cut_arrays_path,
    cutter_mesh,
    machined_points,
    mesh_faces,
)
from machine_sim.geometry.cutter import Cutter
from machine_sim.machine.kinematics import forward_kinematics
from machine_sim.run import run_scenario
from machine_sim.scenario import load_scenario

TINY = """
name = "tiny_cut"
[surface]
paper = "bicubic"
scale = 3.0            # an 18 x 18 mm part
[toolpath]
n = 2
method = "mi"
order = 2
direction = "u"
lead_deg = 5.0
[machine]
feed_mm_min = 3000
part_offset_mm = [-9.0, -9.0, 0.0]
[tool]
shape = "bull"
diameter_mm = 4.0
corner_radius_mm = 1.0
[stock]
resolution_mm = 0.2
stages = ["cmd", "ref", "sim"]
"""
# Heights are compared to this: a tenth of the 10 µm a finish is held to, far above the
# kernel's rounding (the sweep's height tolerance is 1 µm; equal poses give equal heights).
UM = 1e-3


def _write(tmp_path: Path, text: str, name: str = "tiny_cut.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write(tmp_path_factory.mktemp("cut"), TINY)


@pytest.fixture(scope="module")
def result(tiny: Path):
    """The tiny scenario on the default machine, all three stages swept."""
    return run_scenario(load_scenario(tiny))


def _perfect_tracking(machine, refs, dt_s, progress=None, settings=None, **stream) -> SimResult:
    """A servo that follows its references exactly: the measured axes are the references and
    the measured tool pose is their forward kinematics."""
    n = stream.get("n_out") or len(refs.t_s)  # a window's own samples (machine_sim.window)
    tip, axis = forward_kinematics(machine, refs.q[:n])
    return SimResult(
        t_s=refs.t_s[:n], q=refs.q[:n], qd=refs.qd[:n], qdd=refs.qdd[:n], torque=np.zeros((n, 5)),
        tool_tip_mm=tip, tool_axis=axis, saturated=np.zeros((n, 5), dtype=bool), dt_s=dt_s,
    )  # fmt: skip


@pytest.fixture(scope="module")
def ideal(tiny: Path):
    """The tiny scenario with a perfectly tracking servo (its command is feasible: the feed
    schedule keeps every axis within its limits)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(window, "simulate", _perfect_tracking)
        return run_scenario(load_scenario(tiny))


def test_with_ideal_servos_the_commanded_surface_is_the_simulated_one(ideal) -> None:
    """A feasible command and a servo that tracks exactly: the jerk-limit and servo parts of
    the surface error are below 1 µm on every needle cut in both stages, the same needles
    are cut, and the simulated surface equals the commanded one to 1 µm."""
    cut = ideal.cut
    assert ideal.report["errors"]["e_jerk_mm"]["max_abs"] < UM  # ruckig had nothing to fix
    split = cut.split()
    assert split["jerk limit"]["needles"] > 1000 and split["servo"]["needles"] > 1000
    assert split["jerk limit"]["max_abs_mm"] < UM
    assert split["servo"]["max_abs_mm"] < UM
    np.testing.assert_array_equal(cut.cut_mask("cmd"), cut.cut_mask("sim"))
    both = cut.cut_mask("cmd", "sim")
    cmd, sim = cut.stages["cmd"].height_mm, cut.stages["sim"].height_mm
    assert np.max(np.abs(sim[both] - cmd[both])) < UM
    # And the interpolation part is the commanded surface itself (a bull nose at a lead
    # angle, its tip on the surface: it gouges, which the split must not hide).
    assert split["interpolation"]["max_neg_mm"] == pytest.approx(
        cut.stages["cmd"].deviation.max_gouge_mm, abs=1e-12
    )


def test_the_parts_add_up_to_the_simulated_surface(result) -> None:
    """Needle by needle, interpolation + jerk limit + servo = the simulated surface (exactly:
    each part is a difference of two stages' heights); on the real servo the servo part is
    not zero and of the size of the tool's own displacement from its references."""
    cut = result.cut
    both = cut.cut_mask("cmd", "ref", "sim")
    h = {s: cut.stages[s].height_mm for s in ("cmd", "ref", "sim")}
    parts = h["cmd"] + (h["ref"] - h["cmd"]) + (h["sim"] - h["ref"])
    np.testing.assert_allclose(parts[both], h["sim"][both], rtol=0, atol=1e-12)
    assert [name for name, _, _ in SPLIT] == list(cut.split())
    servo = cut.split()["servo"]["max_abs_mm"]
    # The tool's largest displacement from its references while it is near the part
    # (measured 20.2 µm; the servo part 22.6 µm: a needle on a flank reads a sideways shift
    # as a height, steeper flanks by more).
    moved = np.linalg.norm(result.tool_sim.tip_mm - result.tool_ref.tip_mm, axis=1).max()
    assert 0.25 * moved < servo < 3.0 * moved


def test_the_report_carries_the_cutter_and_every_stage(result) -> None:
    report = result.report["cut"]
    assert report["cutter"] == {
        "label": "bull D4 r1", "shape": "bull", "diameter_mm": 4.0, "corner_radius_mm": 1.0,
        "flute_length_mm": 12.0,
    }  # fmt: skip
    assert list(report["stages"]) == ["cmd", "ref", "sim"]
    assert report["final_stage"] == "sim"
    for stage, figures in report["stages"].items():
        assert figures == pytest.approx(
            {**result.cut.stages[stage].deviation.as_dict(), "wall_time_s": figures["wall_time_s"]}
        )
    assert report["needles"] == len(result.cut.needles)
    json.dumps(report)  # plain JSON


def test_cut_run_sweeps_only_the_stages_asked_for(result) -> None:
    """One stage: the same heights as that stage of the three-stage cut (the sweep of one
    stage does not depend on the others), and no split."""
    cutter = result.cut.cutter
    one = cut_run(result, cutter, resolution_mm=0.2, allowance_mm=0.5, below_mm=1.0, stages=["sim"])
    assert list(one.stages) == ["sim"] and one.split() is None
    np.testing.assert_array_equal(one.stages["sim"].height_mm, result.cut.stages["sim"].height_mm)


def _read_stl(path: Path) -> np.ndarray:
    data = path.read_bytes()
    (count,) = struct.unpack("<I", data[80:84])
    assert len(data) == 84 + 50 * count
    record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    return np.frombuffer(data[84:], dtype=record)["v"]


def _read_ply(path: Path) -> tuple[int, int, np.ndarray, np.ndarray]:
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[1] == "format binary_little_endian 1.0"
    n_vertex = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    n_face = int(next(h for h in header if h.startswith("element face")).split()[-1])
    vertex = np.dtype([("xyz", "<f4", 3), ("dev", "<f4"), ("rgba", "u1", 4)])
    vertices = np.frombuffer(data[end : end + n_vertex * vertex.itemsize], dtype=vertex)
    face = np.dtype([("count", "u1"), ("index", "<i4", 3)])
    faces = np.frombuffer(data[end + n_vertex * vertex.itemsize :], dtype=face)
    assert len(faces) == n_face and np.all(faces["count"] == 3)
    return n_vertex, n_face, vertices, faces["index"]


@pytest.fixture(scope="module")
def outputs(tiny: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The tiny scenario run from the command line with every output of the cut."""
    out = tmp_path_factory.mktemp("cut_outputs")
    paths = {
        "plot": out / "surface.png",
        "stl": out / "surface.stl",
        "ply": out / "surface.ply",
        "arrays": out / "run.npz",
        "rrd": out / "run.rrd",
        "report": out / "report.json",
    }
    common = ["run", str(tiny), "--quiet", "--report", str(paths["report"])]
    every = ["--surface-plot", paths["plot"], "--surface-out", paths["stl"]]
    every += ["--arrays", paths["arrays"], "--rrd", paths["rrd"]]
    assert main([*common, *map(str, every)]) == 0
    assert main([*common, "--surface-out", str(paths["ply"])]) == 0
    return paths


def test_the_surface_plot_is_a_png(outputs: dict[str, Path]) -> None:
    import matplotlib.image

    image = matplotlib.image.imread(outputs["plot"])
    # Three stages and the servo part: four panels side by side.
    assert image.shape[1] > 3 * image.shape[0]


def test_the_stl_and_ply_read_back_as_the_machined_surface(
    outputs: dict[str, Path], result
) -> None:
    """Every needle is a vertex, two triangles a grid cell; the vertices are the simulated
    stage's machined surface (float32), and the PLY's deviation its heights."""
    cut = result.cut
    nu, nv = cut.needles.grid_shape
    points = machined_points(cut, "sim")
    triangles = _read_stl(outputs["stl"])
    assert len(triangles) == 2 * (nu - 1) * (nv - 1)
    faces = mesh_faces((nu, nv))
    np.testing.assert_allclose(triangles, points[faces], rtol=0, atol=1e-4)
    n_vertex, n_face, vertices, index = _read_ply(outputs["ply"])
    assert (n_vertex, n_face) == (nu * nv, 2 * (nu - 1) * (nv - 1))
    np.testing.assert_allclose(vertices["xyz"], points, rtol=0, atol=1e-4)
    np.testing.assert_allclose(vertices["dev"], cut.stages["sim"].height_mm, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(index, faces)
    uncut = cut.stages["sim"].height_mm >= cut.needles.above_mm
    assert uncut.any() and np.all(vertices["rgba"][uncut] == (160, 160, 160, 255))


def test_the_needles_are_written_beside_the_arrays(outputs: dict[str, Path], result) -> None:
    needles = cut_arrays_path(outputs["arrays"])
    columns, metadata = read_arrays(needles), read_metadata(needles)
    assert metadata["cutter"] == "bull D4 r1"
    assert metadata["cutter_mm"] == {
        "shape": "bull", "diameter_mm": 4.0, "corner_radius_mm": 1.0, "flute_length_mm": 12.0
    }  # fmt: skip
    for stage in ("cmd", "ref", "sim"):
        np.testing.assert_array_equal(
            columns[f"height_{stage}_mm"], result.cut.stages[stage].height_mm
        )
    np.testing.assert_array_equal(columns["base_x_mm"], result.cut.needles.base_mm[:, 0])
    # The run's own arrays name the cutter too.
    run_cutter = read_metadata(outputs["arrays"])["cutter"]
    assert run_cutter["label"] == "bull D4 r1" and run_cutter["corner_radius_mm"] == 1.0


def test_the_recording_holds_the_machined_surface_and_the_cutter(
    outputs: dict[str, Path], result
) -> None:
    rec = Recording(outputs["rrd"])
    cut = result.cut
    nu, nv = cut.needles.grid_shape
    for stage in ("cmd", "ref", "sim"):
        entity = f"world/workpiece/machined/{stage}"
        positions = np.asarray(rec.static_value(entity, "Mesh3D:vertex_positions"))
        # Fewer than 512 needles a side: every needle is a vertex.
        np.testing.assert_allclose(positions, machined_points(cut, stage), rtol=0, atol=1e-4)
        assert len(rec.static_value(entity, "Mesh3D:triangle_indices")) == 2 * (nu - 1) * (nv - 1)
    cutter = "world/workpiece/tool/sim/cutter"
    vertices = np.asarray(rec.static_value(cutter, "Mesh3D:vertex_positions"))
    np.testing.assert_allclose(vertices, cutter_mesh(cut.cutter)[0], rtol=0, atol=1e-5)
    _, translation = rec.series(cutter, "Transform3D:translation")
    tips = np.asarray(result.tool_sim.tip_mm)
    # Each frame's translation is one of the simulated tips.
    nearest = np.min(np.linalg.norm(translation[:, None, :] - tips[None, ::7], axis=-1), axis=1)
    assert len(translation) > 10 and np.max(nearest) < 40.0


@pytest.mark.parametrize(
    ("cutter", "segments"),
    [(Cutter.of("ball", 6.0), 24), (Cutter.of("flat", 6.0), 24), (Cutter.of("bull", 6.0, 1.5), 12)],
)
def test_the_cutter_mesh_is_the_cutter(cutter: Cutter, segments: int) -> None:
    """Every vertex off the axis lies on the cutter's profile; the mesh is closed and wound
    outwards; a flat end's volume is the prism on its polygon, (n/2) sin(2π/n) R² L."""
    vertices, faces = cutter_mesh(cutter, segments)
    rho = np.hypot(vertices[:, 0], vertices[:, 1])
    h = vertices[:, 2]
    ring = rho > 0
    expected = cutter.profile_radius(h[ring])
    lowest = np.isclose(h[ring], 0.0)  # the bottom ring: the flat's edge, R - r
    expected[lowest] = cutter.radius_mm - cutter.corner_radius_mm or cutter.radius_mm
    np.testing.assert_allclose(rho[ring], expected, rtol=0, atol=1e-12)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # closed: every edge in two triangles
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    assert volume > 0.0
    if cutter.shape == "flat":
        n, big_r, length = segments, cutter.radius_mm, cutter.flute_length_mm
        assert volume == pytest.approx(0.5 * n * np.sin(2 * np.pi / n) * big_r**2 * length)


def test_expect_keys_decide_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A gouge is a result: bounds the run cannot meet exit 1 and name each failed figure;
    bounds it meets exit 0."""
    tight = TINY.replace('stages = ["cmd", "ref", "sim"]', 'stages = ["sim"]') + (
        "[expect]\nmax_gouge_mm = 1e-6\nmax_excess_mm = 1e-6\nmax_scallop_mm = 1e-6\n"
    )
    report = tmp_path / "r.json"
    assert main(["run", str(_write(tmp_path, tight)), "--quiet", "--report", str(report)]) == 1
    failed = {e["name"] for e in json.loads(report.read_text())["expectations"] if not e["ok"]}
    assert failed == {"max_gouge_mm", "max_excess_mm", "max_scallop_mm"}
    loose = tight.replace("= 1e-6", "= 0.9")
    assert main(["run", str(_write(tmp_path, loose)), "--quiet", "--report", str(report)]) == 0


def test_a_stock_too_fine_for_memory_exits_2_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def no_work(*args, **kwargs):
        raise AssertionError("the run went on past the stock's check")

    monkeypatch.setattr(run_module, "time_passes", no_work)
    fine = TINY.replace("resolution_mm = 0.2", "resolution_mm = 0.002")
    path = _write(tmp_path, fine)
    assert main(["run", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "[stock] resolution_mm = 0.002" in err
    assert "MiB" in err and "needles" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("text", "option", "value", "expected"),
    [
        (TINY.split("[tool]", maxsplit=1)[0], "--surface-plot", "s.png", "a scenario that cuts"),
        (TINY, "--surface-out", "s.obj", "expected .stl or .ply"),
    ],
)
def test_surface_outputs_refused_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, option: str, value: str,
    expected: str,
) -> None:  # fmt: skip
    path = _write(tmp_path, text)
    assert main(["run", str(path), "--quiet", option, str(tmp_path / value)]) == 2
    err = capsys.readouterr().err
    assert option in err and expected in err


def test_a_cut_is_skipped_with_its_reason(tmp_path: Path) -> None:
    text = TINY.replace('stages = ["cmd", "ref", "sim"]', "cut = false")
    result = run_scenario(load_scenario(_write(tmp_path, text)))
    assert result.cut is None
    assert result.report["cut"] == {"skipped": "[stock] cut = false"}


def test_a_result_without_a_surface_cannot_be_cut(result) -> None:
    from machine_sim.errors import MachineSimError

    bare = dataclasses.replace(result, surface=None)
    with pytest.raises(MachineSimError, match="needs a design surface"):
        cut_run(bare, result.cut.cutter, resolution_mm=0.2, allowance_mm=0.5, below_mm=1.0)


def test_a_program_on_a_surface_cuts_with_the_cutter_it_names(tmp_path: Path) -> None:
    """No [tool]: the G-code program's tool (T1 of [program] tool_table_mm, a D6 ball) is the
    cutter swept through the run (the program's points are CL data, never offset again)."""
    root = Path(__file__).parents[1] / "scenarios" / "programs"
    program = (root / "bicubic_mi.ngc").read_text()
    head = "G21 G90 G94 G17 G40\n"
    assert program.count(head) == 1
    (tmp_path / "prog.ngc").write_text(program.replace(head, head + "T1 M6\n"))
    text = (
        'name = "prog_cut"\n[program]\npath = "prog.ngc"\nmode = "mi"\n'
        "[program.tool_table_mm]\n"
        "1 = { length_mm = 0.0, diameter_mm = 6.0, corner_radius_mm = 3.0 }\n"
        '[surface]\npaper = "bicubic"\nscale = 10.0\n'
        "[machine]\npart_offset_mm = [-30.0, -30.0, 0.0]\n[stock]\nresolution_mm = 0.5\n"
    )
    result = run_scenario(load_scenario(_write(tmp_path, text, "prog.toml")))
    assert result.cut is not None and result.cut.cutter == Cutter.of("ball", 6.0)
    assert result.report["cut"]["cutter"]["label"] == "ball D6"
    assert result.cut.stages["sim"].deviation.needles_cut > 1000
