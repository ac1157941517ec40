"""The machine: its MJCF model (`model`), its kinematic chain (`chain`), its limits file
(`limits`), and forward and inverse kinematics of any 5-axis chain with the pole rule and the
travel checks (`kinematics`; derived in ``docs/kinematics.md`` and
``docs/general_kinematics.md``)."""

from machine_sim.machine.kinematics import (
    TravelViolation,
    check_travel,
    forward_kinematics,
    forward_kinematics_matrix,
    inverse_kinematics,
    inverse_kinematics_path,
    jacobian,
    jacobian_condition,
    travel_violations,
)
from machine_sim.machine.model import (
    DEFAULT_MODEL_PATH,
    MACHINE_AXES,
    MODEL_NAMES,
    Machine,
    load_machine,
)

__all__ = [
    "DEFAULT_MODEL_PATH",
    "MACHINE_AXES",
    "MODEL_NAMES",
    "Machine",
    "TravelViolation",
    "check_travel",
    "forward_kinematics",
    "forward_kinematics_matrix",
    "inverse_kinematics",
    "inverse_kinematics_path",
    "jacobian",
    "jacobian_condition",
    "load_machine",
    "travel_violations",
]
