"""The parameter vector: its blocks (robot and nuisance) and the groups and patterns that select parameters by name (layer 2)."""

from robotcal.params._groups import (
    parameter_groups,
    select_parameters,
)
from robotcal.params._space import ROBOT_BLOCK, Block, ParameterSpace

__all__ = [
    "Block",
    "ParameterSpace",
    "ROBOT_BLOCK",
    "parameter_groups",
    "select_parameters",
]
