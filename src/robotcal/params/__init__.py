"""The parameter vector: groups and patterns that select parameters by name (layer 2)."""

from robotcal.params._groups import (
    parameter_groups,
    select_parameters,
)

__all__ = [
    "parameter_groups",
    "select_parameters",
]
