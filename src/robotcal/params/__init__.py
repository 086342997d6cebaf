"""The parameter vector: its blocks (robot and nuisance) and the groups and patterns that select parameters by name (layer 2)."""

from robotcal.core import TYPE_CHECKING, lazy_exports

if TYPE_CHECKING:  # the public names, imported on first use (robotcal.core._lazy)
    from robotcal.params._groups import (
        parameter_groups,
        select_names,
        select_parameters,
    )
    from robotcal.params._space import FRAME_BLOCK, MARKERS_BLOCK, ROBOT_BLOCK, Block, ParameterSpace

__getattr__, __dir__ = lazy_exports(__name__, __file__)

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
