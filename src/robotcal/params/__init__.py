"""The parameter vector: its blocks (robot and nuisance) and the groups and patterns that select parameters by name (layer 2)."""

from robotcal.params._groups import (
    parameter_groups,
    select_names,
    select_parameters,
)
from robotcal.params._space import FRAME_BLOCK, MARKERS_BLOCK, ROBOT_BLOCK, Block, ParameterSpace

__all__ = [
    "Block",
    "FRAME_BLOCK",
    "MARKERS_BLOCK",
    "ParameterSpace",
    "ROBOT_BLOCK",
    "parameter_groups",
    "select_names",
    "select_parameters",
]
