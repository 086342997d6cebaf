"""Robot descriptions: immutable joints, links, inertias, base and tool frames (layer 1, above ``core``)."""

from robotcal.model._robot import (
    CONVENTIONS,
    FRAME_FIELDS,
    HAYATI_FIELDS,
    JOINT_FIELDS,
    JOINT_TYPES,
    Inertial,
    Joint,
    Mimic,
    RobotModel,
    check_name,
    inertia_problem,
    repair_inertia,
)

__all__ = [
    "CONVENTIONS",
    "FRAME_FIELDS",
    "HAYATI_FIELDS",
    "Inertial",
    "JOINT_FIELDS",
    "JOINT_TYPES",
    "Joint",
    "Mimic",
    "RobotModel",
    "check_name",
    "inertia_problem",
    "repair_inertia",
]
