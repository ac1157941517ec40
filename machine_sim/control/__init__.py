"""Control: axis-space paths, feed timing at the servo period, link moves, jerk limiting (ruckig)
and the MuJoCo servo simulation."""

from machine_sim.control.axis_path import AxisPieces, build_axis_pieces
from machine_sim.control.feed import TimedPass, time_pass
from machine_sim.control.jerk_limit import AxisReferences, jerk_limited_references
from machine_sim.control.links import link_move
from machine_sim.control.servo import SimResult, simulate

__all__ = [
    "AxisPieces",
    "AxisReferences",
    "SimResult",
    "TimedPass",
    "build_axis_pieces",
    "jerk_limited_references",
    "link_move",
    "simulate",
    "time_pass",
]
