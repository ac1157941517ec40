"""The machine: its MJCF model and limits file, forward and inverse kinematics, the pole rule
and the travel checks."""

from machine_sim.machine.kinematics import (
    TravelViolation,
    check_travel,
    forward_kinematics,
    forward_kinematics_matrix,
    inverse_kinematics,
    inverse_kinematics_path,
    travel_violations,
)
from machine_sim.machine.model import AXIS_NAMES, DEFAULT_MODEL_PATH, Machine, load_machine

__all__ = [
    "AXIS_NAMES",
    "DEFAULT_MODEL_PATH",
    "Machine",
    "TravelViolation",
    "check_travel",
    "forward_kinematics",
    "forward_kinematics_matrix",
    "inverse_kinematics",
    "inverse_kinematics_path",
    "load_machine",
    "travel_violations",
]
