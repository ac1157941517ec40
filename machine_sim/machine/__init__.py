"""The machine: its MJCF model (`model`) and limits file (`limits`), forward and inverse
kinematics, the pole rule and the travel checks (`kinematics`; derived in
``docs/kinematics.md``)."""

from machine_sim.machine.kinematics import (
    TravelViolation,
    check_travel,
    forward_kinematics,
    forward_kinematics_matrix,
    inverse_kinematics,
    inverse_kinematics_path,
    travel_violations,
)
from machine_sim.machine.model import DEFAULT_MODEL_PATH, MACHINE_AXES, Machine, load_machine

__all__ = [
    "DEFAULT_MODEL_PATH",
    "MACHINE_AXES",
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
