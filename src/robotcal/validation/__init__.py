"""Validation: held-out errors before and after calibration, with intervals and verdicts (layer 9)."""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.validation._compare import (
        NO_INTERVAL,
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
    from robotcal.validation._outliers import OUTLIER_LEVEL, outlier_comparison, outlier_rows, outlier_warning
    from robotcal.validation._plausible import Plausibility, check_extent, check_fit

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "OUTLIER_LEVEL",
    "outlier_comparison",
    "outlier_rows",
    "outlier_warning",
    "Plausibility",
    "check_extent",
    "check_fit",
    "NO_INTERVAL",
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
