"""Programs in and out: RS274NGC (LinuxCNC dialect) and APT CL readers, the precision poses of
a program on a machine, the interpolation modes a controller could apply to its moves, the
chord error against the programmed path, and the post-processor back to a program.

    >>> from machine_sim.programs import parse_ngc
    >>> program = parse_ngc("G21 G90 G94\\nG0 X10 Y  -11.560 Z5\\nG1 Z-1 F600\\nM30\\n")
    >>> program.kind.tolist(), program.q[2, :3].tolist(), program.no_effect
    (['rapid', 'feed'], [10.0, -11.56, -1.0], ('M30',))

The data flow: file -> `Program` (what the file says) -> `ProgramPoses` (on a machine: tip, tool
axis, axis values and a full §6 frame at every point) -> `ProgramPath` (one mode's
interpolation, timed by the pipeline like any pass) -> `e_chord_mm` / `e_axis_dev_deg` and the
programmed time; `post` writes poses or a path back as a program.
"""

from machine_sim.programs.apt import SUPPORTED_APT, parse_apt, read_apt
from machine_sim.programs.arcs import arc_length_mm, arc_points
from machine_sim.programs.chord import (
    ProgrammedTime,
    e_axis_dev_deg,
    e_chord_mm,
    programmed_time,
)
from machine_sim.programs.frames import motion_x_axes, tool_frames
from machine_sim.programs.ngc import DIALECTS, parse_ngc, read_ngc
from machine_sim.programs.paths import MODES, ProgramPath, program_path
from machine_sim.programs.poses import ProgramPoses, linear_axes_mm, program_poses
from machine_sim.programs.post import FORMATS, POST_TOLERANCE, post, sample_path
from machine_sim.programs.program import MOVE_KINDS, Program, tool_axis_of_ac
from machine_sim.programs.read import PROGRAM_FORMATS, read_program

__all__ = [
    "DIALECTS",
    "FORMATS",
    "MODES",
    "MOVE_KINDS",
    "POST_TOLERANCE",
    "PROGRAM_FORMATS",
    "SUPPORTED_APT",
    "Program",
    "ProgramPath",
    "ProgramPoses",
    "ProgrammedTime",
    "arc_length_mm",
    "arc_points",
    "e_axis_dev_deg",
    "e_chord_mm",
    "linear_axes_mm",
    "motion_x_axes",
    "parse_apt",
    "parse_ngc",
    "post",
    "program_path",
    "program_poses",
    "programmed_time",
    "read_apt",
    "read_ngc",
    "read_program",
    "sample_path",
    "tool_axis_of_ac",
    "tool_frames",
]
