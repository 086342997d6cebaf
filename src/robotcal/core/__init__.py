"""Foundations every layer uses.

The error types, rigid transforms, and the bounds on untrusted input (:class:`Limits`).
"""

from robotcal.core._lazy import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.core._errors import (
        EXTRAS,
        DataError,
        IdentifiabilityError,
        ImplausibleError,
        MissingExtraError,
        ModelError,
        ParameterError,
        RobotcalError,
        RobotcalNote,
        RobotcalWarning,
        SimulationError,
    )
    from robotcal.core._safe_io import (
        MAX_COLUMNS,
        MAX_DATA_BYTES,
        MAX_DEPTH,
        MAX_LINE_BYTES,
        MAX_MODEL_BYTES,
        MAX_YAML_NODES,
        Limits,
        raised_limits,
    )
    from robotcal.core._transforms import (
        align_z,
        axis_angle_matrix,
        matrix_to_rpy,
        rot_x,
        rot_y,
        rot_z,
        rotation_angle,
        rpy_to_matrix,
        xyz_rpy_to_matrix,
    )
    from robotcal.core._units import (
        ANGLE_UNITS,
        LENGTH_UNITS,
        QUANTITY_UNITS,
        UNITS,
        check_unit,
        display_unit,
        file_factor,
        format_value,
        from_si,
        is_angle,
        is_length,
        joint_unit,
        kind,
        quotient,
        table_units,
        to_si,
    )

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "ANGLE_UNITS",
    "LENGTH_UNITS",
    "QUANTITY_UNITS",
    "UNITS",
    "check_unit",
    "display_unit",
    "file_factor",
    "format_value",
    "from_si",
    "is_angle",
    "is_length",
    "joint_unit",
    "kind",
    "quotient",
    "table_units",
    "to_si",
    "DataError",
    "EXTRAS",
    "MissingExtraError",
    "IdentifiabilityError",
    "ImplausibleError",
    "Limits",
    "MAX_COLUMNS",
    "MAX_DATA_BYTES",
    "MAX_DEPTH",
    "MAX_LINE_BYTES",
    "MAX_MODEL_BYTES",
    "MAX_YAML_NODES",
    "ModelError",
    "ParameterError",
    "RobotcalError",
    "RobotcalNote",
    "RobotcalWarning",
    "SimulationError",
    "align_z",
    "axis_angle_matrix",
    "matrix_to_rpy",
    "raised_limits",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation_angle",
    "rpy_to_matrix",
    "xyz_rpy_to_matrix",
]
