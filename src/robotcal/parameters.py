"""Selecting the kinematic parameters to identify, by name or shell-style pattern."""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence

from robotcal.errors import ParameterError
from robotcal.robot import RobotModel


def select_parameters(model: RobotModel, spec: str | Sequence[str]) -> list[int]:
    """Indices into ``model.parameter_names`` chosen by names and patterns.

    Parameters
    ----------
    model : RobotModel
    spec : str or sequence of str
        Names (``d3``) and shell-style patterns (``d*``, ``alpha[2-4]``); a string may hold
        several separated by commas or spaces. Order and duplicates do not matter: the result
        follows the model's parameter order.

    Returns
    -------
    list of int
        Sorted parameter indices.

    Raises
    ------
    ParameterError
        If a name or pattern matches no parameter, or nothing is selected.
    """
    items = spec.replace(",", " ").split() if isinstance(spec, str) else [str(s).strip() for s in spec]
    if not items:
        raise ParameterError("no parameters selected")
    names = model.parameter_names
    chosen: set[int] = set()
    for item in items:
        hits = [i for i, n in enumerate(names) if fnmatch.fnmatchcase(n, item)]
        if not hits:
            raise ParameterError(
                f"parameter {item!r} matches no parameter of model {model.name!r} "
                f"(parameters: theta1..theta{model.n_joints}, d1.., a1.., alpha1.., base_x.., tool_x..)"
            )
        chosen.update(hits)
    return sorted(chosen)
