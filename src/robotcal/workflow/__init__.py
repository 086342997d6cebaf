"""Workflows: file-to-calibrated-robot calibration, cross-validation, the result bundle and its records (layer 10)."""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.identification import pose_groups  # the hold-out's groups, public here too
    from robotcal.workflow._bundle import (
        RESULT_FILES,
        Bundle,
        read_bundle,
        write_bundle,
    )
    from robotcal.workflow._calibrate import calibrate
    from robotcal.workflow._cluster import CONNECT_TIMEOUT, dask_runner
    from robotcal.workflow._dynamics import (
        DynamicsCase,
        DynamicsPlan,
        dynamics_start,
        file_coupling,
        physical_entry,
        simulable_xml,
        simulated_dynamics,
        torque_errors,
    )
    from robotcal.workflow._pose_study import STATUS_CODES, StudyPlan, plan_study, run_chunk
    from robotcal.workflow._records import (
        AccuracySummary,
        CvPoint,
        ErrorComparison,
        Holdout,
        Outliers,
        Poses,
        ResultSummary,
    )
    from robotcal.workflow._result import CalibrationResult, position_errors
    from robotcal.workflow._streamed import NOT_COMPUTED, StreamedResult, read_result
    from robotcal.workflow._study_result import PoseStudy, StudyIncomplete, local_runner, pose_study, run_study
    from robotcal.workflow._tolerances import load_tolerances, tolerance_vector
    from robotcal.workflow._validate import frame_warning, validate, validation_blocks

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "DynamicsCase",
    "DynamicsPlan",
    "dynamics_start",
    "file_coupling",
    "physical_entry",
    "simulable_xml",
    "simulated_dynamics",
    "torque_errors",
    "CONNECT_TIMEOUT",
    "dask_runner",
    "STATUS_CODES",
    "PoseStudy",
    "StudyIncomplete",
    "StudyPlan",
    "load_tolerances",
    "local_runner",
    "plan_study",
    "pose_study",
    "run_chunk",
    "run_study",
    "tolerance_vector",
    "AccuracySummary",
    "CvPoint",
    "Bundle",
    "CalibrationResult",
    "ErrorComparison",
    "Holdout",
    "Outliers",
    "Poses",
    "RESULT_FILES",
    "calibrate",
    "pose_groups",
    "position_errors",
    "ResultSummary",
    "read_bundle",
    "read_result",
    "StreamedResult",
    "NOT_COMPUTED",
    "validate",
    "validation_blocks",
    "frame_warning",
    "write_bundle",
]
