"""Robot descriptions: immutable joints, links, inertias, base and tool frames (layer 1, above ``core``).

Each joint's row is one of the row kinds :class:`ModifiedDH`, :class:`StandardDH` and
:class:`OriginAxis` (``joint.row``), which know their parameter fields, their elementary motions
(:class:`Motion`) and their entries in a description file.
"""

from robotcal.model._robot import (
    JOINT_TYPES,
    Inertial,
    Joint,
    Mimic,
    RobotModel,
    check_name,
    inertia_problem,
    repair_inertia,
)
from robotcal.model._rows import (
    CONVENTIONS,
    FRAME_FIELDS,
    HAYATI_FIELDS,
    JOINT_FIELDS,
    ROW_KINDS,
    ModifiedDH,
    Motion,
    OriginAxis,
    Row,
    StandardDH,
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
    "ModifiedDH",
    "Motion",
    "OriginAxis",
    "ROW_KINDS",
    "RobotModel",
    "Row",
    "StandardDH",
    "check_name",
    "inertia_problem",
    "repair_inertia",
]
