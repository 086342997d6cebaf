"""Batched forward kinematics and analytic Jacobians of a robot description (layer 3)."""

from robotcal.kinematics._chain import (
    Chain,
    compile_chain,
    forward_kinematics,
    joint_jacobian,
    joint_values,
    link_frames,
    marker_jacobian,
    marker_points,
    parameter_jacobian,
    row_at_zero,
)

__all__ = [
    "Chain",
    "compile_chain",
    "forward_kinematics",
    "joint_jacobian",
    "joint_values",
    "link_frames",
    "marker_jacobian",
    "marker_points",
    "parameter_jacobian",
    "row_at_zero",
]
