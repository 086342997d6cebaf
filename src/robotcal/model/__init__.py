"""Robot descriptions: immutable joints, links, inertias, base and tool frames (layer 1, above ``core``).

Each joint's row is one of the row kinds :class:`ModifiedDH`, :class:`StandardDH` and
:class:`OriginAxis` (``joint.row``), which know their parameter fields, their elementary motions
(:class:`Motion`) and their entries in a description file. The parameter vector is laid out by
parameter families (:class:`Family`, :func:`register_family`), each with its contribution to
the kinematics.
"""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.model._drift import Drift
    from robotcal.model._dynamic import (
        FRICTION_FIELDS,
        INERTIA_FIELDS,
        MOTOR_FIELDS,
        Friction,
        Inertia,
        Inertial,
        Motors,
        coupled_motors,
        dynamic_names,
        from_pseudo_inertia,
        inertial_parameters,
        joint_friction,
        mass_properties,
        pseudo_inertia,
        standard_parameters,
        torque_families,
        turns_with_motor,
        with_dynamics,
        with_motors,
    )
    from robotcal.model._families import (
        ROBOT_FAMILIES,
        SETUP_FAMILIES,
        Family,
        Param,
        family_class,
        register_family,
    )
    from robotcal.model._robot import (
        ANGLE_SCALE,
        JOINT_TYPES,
        LENGTH_SCALE,
        Joint,
        Mimic,
        RobotModel,
        check_name,
        gain_problem,
        inertia_problem,
        repair_inertia,
    )
    from robotcal.model._rows import (
        CONVENTIONS,
        FIXED,
        FRAME_FIELDS,
        HAYATI_FIELDS,
        JOINT_FIELDS,
        ROT_X,
        ROT_Y,
        ROT_Z,
        ROW_KINDS,
        TRANS_X,
        TRANS_Y,
        TRANS_Z,
        ModifiedDH,
        Motion,
        OriginAxis,
        Row,
        StandardDH,
        frame_doc,
    )

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "FRICTION_FIELDS",
    "INERTIA_FIELDS",
    "Friction",
    "MOTOR_FIELDS",
    "Motors",
    "coupled_motors",
    "turns_with_motor",
    "torque_families",
    "with_motors",
    "Inertia",
    "dynamic_names",
    "from_pseudo_inertia",
    "inertial_parameters",
    "joint_friction",
    "mass_properties",
    "pseudo_inertia",
    "standard_parameters",
    "with_dynamics",
    "frame_doc",
    "ANGLE_SCALE",
    "LENGTH_SCALE",
    "gain_problem",
    "CONVENTIONS",
    "FIXED",
    "ROT_X",
    "ROT_Y",
    "ROT_Z",
    "TRANS_X",
    "TRANS_Y",
    "TRANS_Z",
    "Drift",
    "Family",
    "Param",
    "ROBOT_FAMILIES",
    "SETUP_FAMILIES",
    "family_class",
    "register_family",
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
