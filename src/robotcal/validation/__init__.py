"""Validation: held-out errors before and after calibration, with intervals and verdicts (layer 9)."""

from robotcal.validation._compare import (
    RESOLUTION_M,
    VERDICTS,
    Comparison,
    compare,
    compare_errors,
    comparison_warnings,
    describe_noise,
    error_stats,
    format_interval,
    heldout_residuals,
    predicted_model_rms,
)

__all__ = [
    "Comparison",
    "RESOLUTION_M",
    "VERDICTS",
    "compare",
    "compare_errors",
    "comparison_warnings",
    "describe_noise",
    "error_stats",
    "format_interval",
    "heldout_residuals",
    "predicted_model_rms",
]
