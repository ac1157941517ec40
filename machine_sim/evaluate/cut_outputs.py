"""The machined surface written out: its needles as columns (``--arrays``), and as a mesh
(``--surface-out FILE.stl|.ply``).

The machined surface of a stage is each needle's base moved along the design normal by the
material height left on it: ``base_mm + height_mm * normal``. A needle the cutter never reached
stands at the stock's top (``allowance_mm``). The mesh joins the needles of the (u, v) grid
`needles_on_patch` lays (row-major, ``grid_shape = (nu, nv)``) into two triangles a cell.

Both mesh formats are binary little-endian, written with NumPy (no mesh library is needed for
two fixed layouts): STL (triangles only; what CAM and slicers read), and PLY with each vertex's
signed deviation (``deviation_mm``, + excess, − gouge) and its colour on the plot's colour map,
so that a mesh viewer (MeshLab, ParaView) shows the CMM colour report in 3-D.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from machine_sim.errors import MachineSimError, OutputPathError
from machine_sim.evaluate.arrays import _WRITERS, check_arrays_suffix
from machine_sim.evaluate.cut import CutResult
from machine_sim.evaluate.outputs import atomic_path
from machine_sim.geometry.cutter import Cutter

__all__ = [
    "MESH_SUFFIXES",
    "check_mesh_suffix",
    "cut_arrays_path",
    "cut_columns",
    "cutter_mesh",
    "deviation_colours",
    "deviation_limit_mm",
    "machined_points",
    "mesh_faces",
    "write_cut_arrays",
    "write_surface_mesh",
]

MESH_SUFFIXES: tuple[str, ...] = (".stl", ".ply")
"""The accepted ``--surface-out`` suffixes."""

CUT_FORMAT = "machine-sim cut needles 1"
"""The ``format`` entry of the needle file's metadata."""


def machined_points(cut: CutResult, stage: str) -> np.ndarray:
    """The machined surface of ``stage`` at every needle, ``(N, 3)`` mm, workpiece frame."""
    needles = cut.needles
    height = cut.stages[stage].height_mm
    return needles.base_mm + height[:, None] * needles.normal


def cutter_mesh(cutter: Cutter, segments: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """The cutter as a closed mesh of revolution in its own frame (tip at the origin, axis
    +z, mm): rings at heights up the corner (eight a corner, where the profile curves) and at
    the flute length, each of ``segments`` vertices on `Cutter.profile_radius`, capped at the
    bottom and the top by a centre vertex. Returns ``(vertices (V, 3), triangles (F, 3))``,
    wound outwards."""
    if segments < 3:
        raise MachineSimError(f"cutter_mesh: segments = {segments}: expected 3 or more")
    r = cutter.corner_radius_mm
    # Heights up the corner at equal angles of its arc, then the flute length (a flat end
    # has no corner: one ring at the tip, of radius R, and the top).
    corner = r * (1.0 - np.cos(np.linspace(0.0, 0.5 * np.pi, 9))) if r > 0.0 else np.zeros(1)
    heights = np.append(corner, cutter.flute_length_mm)
    radii = cutter.profile_radius(heights)
    if r > 0.0:
        radii[0] = cutter.radius_mm - r  # the corner's lowest point: the flat's edge
    theta = 2.0 * np.pi * np.arange(segments) / segments
    rings = np.stack(
        [
            radii[:, None] * np.cos(theta)[None, :],
            radii[:, None] * np.sin(theta)[None, :],
            np.broadcast_to(heights[:, None], (len(heights), segments)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    bottom, top = len(rings), len(rings) + 1
    vertices = np.concatenate([rings, [[0.0, 0.0, 0.0], [0.0, 0.0, cutter.flute_length_mm]]])
    k = np.arange(segments)
    k1 = (k + 1) % segments
    faces = [np.stack([np.full(segments, bottom), k1, k], 1)]  # the bottom, seen from below
    for ring in range(len(heights) - 1):
        a, b = ring * segments + k, ring * segments + k1
        c, d = a + segments, b + segments
        faces += [np.stack([a, b, d], 1), np.stack([a, d, c], 1)]
    last = (len(heights) - 1) * segments
    faces.append(np.stack([np.full(segments, top), last + k, last + k1], 1))
    return vertices, np.concatenate(faces).astype(np.int64)


def mesh_faces(grid_shape: tuple[int, int] | None) -> np.ndarray:
    """Two triangles per cell of a row-major ``(nu, nv)`` needle grid, ``(F, 3)`` indices,
    wound so that their normals point along the grid's u × v (out of the material when the
    design normal is r_u × r_v)."""
    if grid_shape is None:
        raise MachineSimError("the needles form no (u, v) grid: expected grid_shape (nu, nv)")
    nu, nv = grid_shape
    if nu < 2 or nv < 2:
        raise MachineSimError(f"the needle grid {nu} x {nv} has no cell: expected 2 x 2 or more")
    index = np.arange(nu * nv).reshape(nu, nv)
    a, b = index[:-1, :-1].ravel(), index[1:, :-1].ravel()  # (i, j), (i + 1, j)
    c, d = index[1:, 1:].ravel(), index[:-1, 1:].ravel()  # (i + 1, j + 1), (i, j + 1)
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def deviation_limit_mm(cut: CutResult) -> float:
    """The colour scale's half range, shared by every stage: the largest |height| of a cut
    needle in any stage (at least 1 µm, so that a perfect surface still has a scale)."""
    top = cut.needles.above_mm
    largest = [
        float(np.abs(s.height_mm[s.height_mm < top]).max(initial=0.0)) for s in cut.stages.values()
    ]
    return max([*largest, 1e-3])


def deviation_colours(height_mm: np.ndarray, limit_mm: float, top_mm: float) -> np.ndarray:
    """RGBA bytes ``(N, 4)``: the diverging map of the plot (blue gouge, white on size, red
    excess) over ±``limit_mm``; uncut needles (at the stock's top) grey."""
    from matplotlib import colormaps  # noqa: PLC0415  (only when colours are wanted)

    scaled = 0.5 + 0.5 * np.clip(np.asarray(height_mm) / limit_mm, -1.0, 1.0)
    rgba = (255 * colormaps["RdBu_r"](scaled)).round().astype(np.uint8)
    rgba[np.asarray(height_mm) >= top_mm] = (160, 160, 160, 255)
    return rgba


def cut_columns(cut: CutResult) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The needle file's columns (one row per needle) and their units: the needle's base,
    design normal and area, then each stage's material height ``height_<stage>_mm``."""
    needles = cut.needles
    columns: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for i, xyz in enumerate("xyz"):
        columns[f"base_{xyz}_mm"], units[f"base_{xyz}_mm"] = needles.base_mm[:, i], "mm"
    for i, ijk in enumerate("ijk"):
        columns[f"normal_{ijk}"], units[f"normal_{ijk}"] = needles.normal[:, i], "1"
    columns["area_mm2"], units["area_mm2"] = needles.area_mm2, "mm^2"
    for stage, stage_cut in cut.stages.items():
        columns[f"height_{stage}_mm"], units[f"height_{stage}_mm"] = stage_cut.height_mm, "mm"
    return columns, units


def cut_arrays_path(arrays_path: str | Path) -> Path:
    """Where ``--arrays FILE`` puts the needles: beside it, ``<stem>_cut<suffix>`` (one row per
    needle, where FILE has one per servo cycle)."""
    p = Path(arrays_path)
    return p.with_name(f"{p.stem}_cut{p.suffix}")


def write_cut_arrays(cut: CutResult, path: str | Path, *, option: str = "--arrays") -> Path:
    """The needle columns (`cut_columns`) as ``.parquet`` or ``.npz`` at ``path``, read back
    by `evaluate.arrays.read_arrays`; written atomically."""
    suffix = check_arrays_suffix(path, option)
    columns, units = cut_columns(cut)
    metadata: dict[str, Any] = {
        "format": CUT_FORMAT,
        "cutter": cut.cutter.label,
        "cutter_mm": cut.cutter.sizes(),
        "resolution_mm": cut.resolution_mm,
        "allowance_mm": cut.needles.above_mm,
        "below_mm": cut.needles.below_mm,
        "grid_shape": list(cut.needles.grid_shape or ()),
        "units": units,
    }
    with atomic_path(option, path) as temporary:
        _WRITERS[suffix](temporary, columns, metadata)
    return Path(path)


def check_mesh_suffix(path: str | Path, option: str = "--surface-out") -> str:
    """The mesh format's suffix of ``path``, or `OutputPathError` naming the choices."""
    suffix = Path(path).suffix.lower()
    if suffix not in MESH_SUFFIXES:
        found = f"suffix {Path(path).suffix!r}" if Path(path).suffix else "no suffix"
        raise OutputPathError(option, str(path), f"{found}: expected .stl or .ply")
    return suffix


def write_surface_mesh(
    cut: CutResult, path: str | Path, stage: str | None = None, *, option: str = "--surface-out"
) -> Path:
    """The machined surface of ``stage`` (default the final one) as a binary STL or PLY."""
    suffix = check_mesh_suffix(path, option)
    stage = cut.final.stage if stage is None else stage
    vertices = machined_points(cut, stage).astype(np.float32)
    faces = mesh_faces(cut.needles.grid_shape)
    height = cut.stages[stage].height_mm
    with atomic_path(option, path) as temporary:
        if suffix == ".stl":
            _write_stl(temporary, vertices, faces, f"machine-sim {cut.cutter.label} {stage}")
        else:
            colours = deviation_colours(height, deviation_limit_mm(cut), cut.needles.above_mm)
            _write_ply(temporary, vertices, faces, height.astype(np.float32), colours)
    return Path(path)


_STL_TRIANGLE = np.dtype(
    [("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")]
)  # the 50-byte record of binary STL


def _write_stl(path: Path, vertices: np.ndarray, faces: np.ndarray, title: str) -> None:
    corners = vertices[faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    size = np.linalg.norm(normal, axis=1, keepdims=True)
    records = np.zeros(len(faces), dtype=_STL_TRIANGLE)
    records["normal"] = normal / np.where(size > 0.0, size, 1.0)
    records["vertices"] = corners
    header = title.encode("ascii", "replace")[:80].ljust(80, b" ")
    with path.open("wb") as file:
        file.write(header + np.uint32(len(faces)).tobytes())
        file.write(records.tobytes())


def _write_ply(
    path: Path, vertices: np.ndarray, faces: np.ndarray, deviation: np.ndarray, rgba: np.ndarray
) -> None:
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment machine-sim machined surface: "
        "deviation_mm + excess, - gouge\n"
        f"element vertex {len(vertices)}\nproperty float x\nproperty float y\n"
        "property float z\nproperty float deviation_mm\nproperty uchar red\n"
        "property uchar green\nproperty uchar blue\nproperty uchar alpha\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    vertex = np.zeros(
        len(vertices),
        dtype=[("xyz", "<f4", 3), ("dev", "<f4"), ("rgba", "u1", 4)],
    )
    vertex["xyz"], vertex["dev"], vertex["rgba"] = vertices, deviation, rgba
    face = np.zeros(len(faces), dtype=[("count", "u1"), ("index", "<i4", 3)])
    face["count"], face["index"] = 3, faces
    with path.open("wb") as file:
        file.write(header.encode("ascii"))
        file.write(vertex.tobytes())
        file.write(face.tobytes())
