"""Pose design: choosing the poses that make the parameters best determined; compensation: the joint
commands that put the calibrated arm where it is told (layer 8)."""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.design._compensate import Compensation, Verification, compensate, error_stats, verify
    from robotcal.design._excitation import (
        EXCITATION_CRITERIA,
        SMOOTHING,
        ExcitationDesign,
        ExcitationLimits,
        FourierTrajectory,
        base_columns,
        excitation_limits,
        fit_to_limits,
        limit_violations,
        optimise_excitation,
        random_excitation,
        reference_columns,
        regressor_score,
        sample_times,
        smooth_log_cond,
    )
    from robotcal.design._poses import (
        CRITERIA,
        design_poses,
        filter_candidates,
        select_from_trajectory,
    )
    from robotcal.kinematics import candidate_poses, position_sigma_min  # the sampler, public here too

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "Compensation",
    "Verification",
    "compensate",
    "error_stats",
    "verify",
    "CRITERIA",
    "candidate_poses",
    "design_poses",
    "filter_candidates",
    "position_sigma_min",
    "select_from_trajectory",
    "EXCITATION_CRITERIA",
    "SMOOTHING",
    "smooth_log_cond",
    "ExcitationDesign",
    "ExcitationLimits",
    "FourierTrajectory",
    "base_columns",
    "excitation_limits",
    "fit_to_limits",
    "limit_violations",
    "optimise_excitation",
    "random_excitation",
    "reference_columns",
    "regressor_score",
    "sample_times",
]
