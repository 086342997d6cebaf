"""Selecting the kinematic parameters to identify: names, shell-style patterns and groups.

Groups
------
``all``
    every parameter of the model (joint rows, base frame, tool frame);
``dh``
    every joint-row parameter (theta, d, a, alpha and the Hayati beta);
``joint_offsets``
    the joint-value offsets: ``theta{i}`` of revolute joints, ``d{i}`` of prismatic ones;
``base``
    the base frame: ``base_x, base_y, base_z, base_rx, base_ry, base_rz``;
``tool``
    the tool point: ``tool_x, tool_y, tool_z`` (what position measurements can see);
``tool_frame``
    the tool frame, point and rotation (needs orientation measurements);
``markers``
    the offsets of markers 2, 3, ... on the tool (``marker{k}_x/y/z``).

Given a :class:`~robotcal.params.ParameterSpace` with nuisance blocks, every block's name is a
group too (``bar_length``, ``plane_table``), ``nuisance`` is all of them and ``all`` takes them
along; patterns match their names (``plane_*``).

An item starting with ``-`` removes what it matches: ``all,-tool_r*``.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Sequence

from robotcal.core._errors import ParameterError
from robotcal.model._robot import FRAME_FIELDS, RobotModel
from robotcal.params._space import ROBOT_BLOCK, ParameterSpace


def parameter_groups(model: RobotModel) -> dict[str, list[str]]:
    """The named groups of ``model``'s parameters (see the module docstring)."""
    names = list(model.parameter_names)
    n_rows = model.parameter_index("base_x")
    return {
        "all": names,
        "dh": names[:n_rows],
        "joint_offsets": [f"{j.offset_field}{i}" for i, j in enumerate(model.joints, start=1)],
        "base": [f"base_{f}" for f in FRAME_FIELDS],
        "tool": ["tool_x", "tool_y", "tool_z"],
        "tool_frame": [f"tool_{f}" for f in FRAME_FIELDS],
        "markers": [n for n in names if n.startswith("marker")],
    }


def _space_groups(space: ParameterSpace) -> dict[str, list[str]]:
    """The robot's groups, plus one per nuisance block, ``nuisance`` and an ``all`` that takes them along."""
    if space.model is None:
        raise ParameterError("a parameter space without its robot model has no groups")
    groups = parameter_groups(space.model)
    extra = [b for b in space.blocks if b.name != ROBOT_BLOCK]
    for b in extra:
        groups.setdefault(b.name, list(b.names))
    groups["nuisance"] = [n for b in extra for n in b.names]
    groups["all"] = list(space.names)
    return groups


def select_parameters(model: RobotModel | ParameterSpace, spec: str | Sequence[str]) -> list[int]:
    """Indices into ``model.parameter_names`` (or a space's names) chosen by names, patterns and groups.

    Parameters
    ----------
    model : RobotModel or ParameterSpace
        With a space, nuisance parameters can be chosen too (see the module docstring).
    spec : str or sequence of str
        Names (``d3``), shell-style patterns (``d*``, ``alpha[2-4]``) and groups (``all``,
        ``dh``, ``joint_offsets``, ``base``, ``tool``, ``tool_frame``); a string may hold several
        separated by commas or spaces; ``-item`` removes. The result follows the model's order.

    Returns
    -------
    list of int
        Sorted parameter indices.

    Raises
    ------
    ParameterError
        If an item matches no parameter, or nothing is left selected.
    """
    items = spec.replace(",", " ").split() if isinstance(spec, str) else [str(s).strip() for s in spec]
    if not items:
        raise ParameterError("no parameters selected")
    if isinstance(model, ParameterSpace):
        space, robot = model, model.model
        names, groups = space.names, _space_groups(space)
    else:
        space, robot = ParameterSpace.from_model(model), model
        names, groups = model.parameter_names, parameter_groups(model)
    assert robot is not None
    chosen: set[int] = set()
    for item in items:
        remove = item.startswith("-")
        pattern = item[1:] if remove else item
        if pattern in groups:
            hits = [space.index(n) for n in groups[pattern]]
        else:
            hits = [i for i, n in enumerate(names) if fnmatch.fnmatchcase(n, pattern)]
        if not hits:
            raise ParameterError(
                f"parameter {pattern!r} matches no parameter of model {robot.name!r} (parameters: "
                f"theta1..theta{robot.n_joints}, d1.., a1.., alpha1.., beta<i> on Hayati rows, base_x.., tool_x..; "
                f"groups: {', '.join(groups)})"
            )
        if remove:
            chosen.difference_update(hits)
        else:
            chosen.update(hits)
    if not chosen:
        raise ParameterError(f"the selection {' '.join(items)!r} leaves no parameter")
    return sorted(chosen)
