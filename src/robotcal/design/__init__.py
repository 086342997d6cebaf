"""Pose design: choosing the poses that make the parameters best determined (layer 8)."""

from robotcal.design._poses import (
    CRITERIA,
    candidate_poses,
    design_poses,
    filter_candidates,
    position_sigma_min,
    select_from_trajectory,
)

__all__ = [
    "CRITERIA",
    "candidate_poses",
    "design_poses",
    "filter_candidates",
    "position_sigma_min",
    "select_from_trajectory",
]
