"""Identification: residuals, Gauss-Newton and Levenberg-Marquardt, identifiability, registration and covariance (layer 7)."""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.identification._batched import BATCH_PRIORS, BatchResult, identify_batch
    from robotcal.identification._chunked import CHUNK_POSES, identify_chunked
    from robotcal.identification._identifiability import (
        BASE_MARGIN,
        RANK_TOL,
        TIE_BREAK,
        IdentifiabilityReport,
        analyze_jacobian,
        observability_indices,
    )
    from robotcal.identification._measurement import (
        POSE_COMPONENTS,
        BlockStats,
        DistanceModel,
        MeasurementModel,
        MeasurementType,
        PlaneModel,
        PointModel,
        PoseModel,
        TorqueModel,
        fit_plane,
        is_data,
        kinds_text,
        measurement_model,
        measurement_type,
        measurement_types,
        register_measurement,
        type_kind,
        type_of,
        unregister_measurement,
    )
    from robotcal.identification._physical import PhysicalFit, physical_fit
    from robotcal.identification._planes import fixes_no_scale, scale_length, scale_warning
    from robotcal.identification._point import pose_groups
    from robotcal.identification._prior import (
        PRIOR_MODES,
        PriorState,
        estimate_prior,
        initial_prior,
    )
    from robotcal.identification._prior_scales import parse_param_scales
    from robotcal.identification._problem import LOSSES
    from robotcal.identification._protocol import MeasurementBase
    from robotcal.identification._registration import (
        Registration,
        register,
    )
    from robotcal.identification._result import without_fixed
    from robotcal.identification._solve import (
        IdentificationResult,
        identify,
    )
    from robotcal.identification._steps import STEPS, Iteration
    from robotcal.identification._uncertainty import (
        AccuracyMap,
        accuracy_map,
        position_covariance,
        position_std,
    )

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "CHUNK_POSES",
    "identify_chunked",
    "BATCH_PRIORS",
    "BatchResult",
    "identify_batch",
    "PhysicalFit",
    "physical_fit",
    "without_fixed",
    "fixes_no_scale",
    "scale_warning",
    "pose_groups",
    "is_data",
    "kinds_text",
    "type_kind",
    "type_of",
    "AccuracyMap",
    "BASE_MARGIN",
    "BlockStats",
    "DistanceModel",
    "Iteration",
    "LOSSES",
    "MeasurementBase",
    "MeasurementModel",
    "MeasurementType",
    "measurement_type",
    "measurement_types",
    "register_measurement",
    "unregister_measurement",
    "POSE_COMPONENTS",
    "PlaneModel",
    "PointModel",
    "PoseModel",
    "TorqueModel",
    "STEPS",
    "fit_plane",
    "measurement_model",
    "IdentifiabilityReport",
    "IdentificationResult",
    "RANK_TOL",
    "Registration",
    "TIE_BREAK",
    "accuracy_map",
    "analyze_jacobian",
    "identify",
    "observability_indices",
    "position_covariance",
    "position_std",
    "register",
    "scale_length",
    "PRIOR_MODES",
    "PriorState",
    "initial_prior",
    "estimate_prior",
    "parse_param_scales",
]
