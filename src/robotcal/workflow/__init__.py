"""Workflows: file-to-calibrated-robot calibration, cross-validation and the result bundle (layer 10)."""

from robotcal.workflow._bundle import (
    RESULT_FILES,
    Bundle,
    read_bundle,
    write_bundle,
)
from robotcal.workflow._calibrate import (
    CalibrationResult,
    calibrate,
    pose_groups,
    position_errors,
)
from robotcal.workflow._validate import frame_warning, validate, validation_blocks

__all__ = [
    "Bundle",
    "CalibrationResult",
    "RESULT_FILES",
    "calibrate",
    "pose_groups",
    "position_errors",
    "read_bundle",
    "validate",
    "validation_blocks",
    "frame_warning",
    "write_bundle",
]
