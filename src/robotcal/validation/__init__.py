"""Validation: held-out errors before and after calibration, with intervals and verdicts (layer 9)."""

from robotcal.core._lazy import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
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

__getattr__, __dir__ = lazy_exports(__name__, __file__)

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
