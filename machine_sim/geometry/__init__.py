"""Geometry: design surfaces, precision poses, CI / MI pieces and the paper's §4 motions.

Imports only `g4` (and numpy / scipy): nothing here knows about a machine.
"""

from machine_sim.geometry.paper_motions import MotionPath, build_motion
from machine_sim.geometry.placement import part_rotation, place_patch
from machine_sim.geometry.surfaces import PAPER_SURFACES, BezierPatch, NearestPoints, paper_surface
from machine_sim.geometry.toolpath import (
    METHODS,
    ORDERS,
    LineSet,
    Pieces,
    build_pieces,
    grid_lines,
    method_label,
    parse_method_label,
    precision_params,
    precision_poses,
)

__all__ = [
    "METHODS",
    "ORDERS",
    "PAPER_SURFACES",
    "BezierPatch",
    "LineSet",
    "MotionPath",
    "NearestPoints",
    "Pieces",
    "build_motion",
    "build_pieces",
    "grid_lines",
    "method_label",
    "paper_surface",
    "parse_method_label",
    "part_rotation",
    "place_patch",
    "precision_params",
    "precision_poses",
]
