"""Selecting the kinematic parameters to identify: names, shell-style patterns and groups.

Groups
------
``all``
    every geometric parameter of the model and its set-up (joint rows, tool frame, the device
    frame ``base_*``, markers): every
    parameter but the encoder gains, which change what a joint reading means and are asked for
    by name (``all,gains``);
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
    the offsets of markers 2, 3, ... on the tool (``marker{k}_x/y/z``);
``gains``
    the encoder gains ``gain{i}``, one per independent joint (``gain*`` selects them too).

Given a :class:`~robotcal.params.ParameterSpace` with nuisance blocks, every block's name is a
group too (``bar_length``, ``plane_table``), ``nuisance`` is all of them and ``all`` takes them
along; patterns match their names (``plane_*``).

An item starting with ``-`` removes what it matches: ``all,-tool_r*``.
"""

from __future__ import annotations

import fnmatch
import functools
import re
from collections.abc import Callable, Sequence

from robotcal.core import ParameterError
from robotcal.model import RobotModel, gain_problem
from robotcal.params._space import ROBOT_BLOCK, ParameterSpace


def parameter_groups(model: RobotModel) -> dict[str, list[str]]:
    """The named groups of the parameters of ``model`` and its set-up (see the module docstring).

    Each parameter family gives its group (``Family.group``, a plug-in's by default its kind),
    and ``all`` takes every family's but those with ``in_all`` false (the encoder gains).
    """
    groups: dict[str, list[str]] = {
        k: [] for k in ("all", "dh", "joint_offsets", "base", "tool", "tool_frame", "markers", "gains")
    }
    for lay in (model.layout, model.setup_layout):
        for f, idx in sorted(lay.members, key=lambda m: m[1][0] if len(m[1]) else -1):
            names = [lay.names[i] for i in idx]
            groups.setdefault(f.group or f.kind, []).extend(names)
            if f.in_all:
                groups["all"].extend(names)
    order = {n: k for k, n in enumerate(model.parameter_names + model.setup_names)}
    groups = {g: sorted(names, key=order.__getitem__) for g, names in groups.items()}
    groups["joint_offsets"] = [f"{j.offset_field}{i}" for i, j in enumerate(model.joints, start=1)]
    groups["tool"] = ["tool_x", "tool_y", "tool_z"]
    return groups


def _space_groups(space: ParameterSpace) -> dict[str, list[str]]:
    """The robot's groups, plus one per nuisance block, ``nuisance`` and an ``all`` that takes them along."""
    if space.model is None:
        raise ParameterError("a parameter space without its robot model has no groups")
    model = space.model  # the robot's groups are found once per (immutable) model; copied, as they are extended
    groups = {g: list(names) for g, names in model.derived("params.groups", lambda: parameter_groups(model)).items()}
    extra = [b for b in space.blocks if b.name != ROBOT_BLOCK]
    for b in extra:
        groups.setdefault(b.name, list(b.names))
    groups["nuisance"] = [n for b in extra for n in b.names]
    # the frame and the markers are in both; the gains stay out, as for the robot alone
    groups["all"] = list(dict.fromkeys(groups["all"] + groups["nuisance"]))
    return groups


def _no_match(robot: RobotModel, pattern: str, groups: dict[str, list[str]]) -> str:
    """Why ``pattern`` selects nothing, with what the model has."""
    if pattern == "markers":
        return (
            f"group 'markers' is empty: model {robot.name!r} has no marker besides the tool point (list them under "
            "'markers:' in its YAML file; calibrate() adds those the data hold)"
        )
    if pattern in ("inertia", "friction"):
        return (
            f"group {pattern!r}: model {robot.name!r} has no dynamic parameters in its vector; "
            "robotcal.model.with_dynamics(model) adds the inertia and friction families"
        )
    rows = ", ".join(f"{f}<i>" for f in dict.fromkeys(f for j in robot.joints for f in j.fields))
    return (
        f"parameter {pattern!r} matches no parameter of model {robot.name!r} (parameters: {rows} for rows 1.."
        f"{len(robot.joints)}, gain<i>, tool_x.., and the set-up's base_x..; groups: {', '.join(groups)})"
    )


@functools.lru_cache(maxsize=256)
def _matcher(pattern: str) -> Callable[[str], object]:
    """The match of a shell-style pattern (what :func:`fnmatch.fnmatchcase` tries), compiled once."""
    return re.compile(fnmatch.translate(pattern)).match


def select_names(model: RobotModel | ParameterSpace, spec: str | Sequence[str]) -> list[str]:
    """The names :func:`select_parameters` chooses, in the space's order."""
    space = model if isinstance(model, ParameterSpace) else ParameterSpace.from_model(model)
    return [space.names[i] for i in select_parameters(space, spec)]


def select_parameters(model: RobotModel | ParameterSpace, spec: str | Sequence[str]) -> list[int]:
    """Indices into a parameter space's names chosen by names, patterns and groups.

    Parameters
    ----------
    model : RobotModel or ParameterSpace
        A robot stands for its calibration space, ``ParameterSpace.from_model(model)``: its own
        parameters, then the set-up's frame ``base_*`` and markers ``marker*``. A space with
        further blocks lets nuisance parameters be chosen too (see the module docstring).
    spec : str or sequence of str
        Names (``d3``), shell-style patterns (``d*``, ``alpha[2-4]``) and groups (``all``,
        ``dh``, ``joint_offsets``, ``base``, ``tool``, ``tool_frame``, ``markers``, ``gains``); a string may hold several
        separated by commas or spaces; ``-item`` removes. The result follows the model's order.

    Returns
    -------
    list of int
        Sorted indices into the space's names (the robot's own parameters come first, so an index
        below ``len(model.parameter_names)`` is one of the robot's).

    Raises
    ------
    ParameterError
        If an item matches no parameter, or nothing is left selected.
    """
    items = spec.replace(",", " ").split() if isinstance(spec, str) else [str(s).strip() for s in spec]
    if not items:
        raise ParameterError("no parameters selected")
    space = model if isinstance(model, ParameterSpace) else ParameterSpace.from_model(model)
    robot = space.model
    names, groups = space.names, _space_groups(space)
    assert robot is not None
    chosen: set[int] = set()
    for item in items:
        remove = item.startswith("-")
        pattern = item[1:] if remove else item
        if pattern in groups:
            hits = [space.index(n) for n in groups[pattern]]
        elif not any(c in pattern for c in "*?[") and pattern in space.names:
            hits = [space.index(pattern)]  # a plain name matches itself only: no pattern to try on every name
        else:
            match = _matcher(pattern)
            hits = [i for i, n in enumerate(names) if match(n)]
        if not hits:
            raise ParameterError(gain_problem(robot, pattern) or _no_match(robot, pattern, groups))
        if remove:
            chosen.difference_update(hits)
        else:
            chosen.update(hits)
    if not chosen:
        raise ParameterError(f"the selection {' '.join(items)!r} leaves no parameter")
    return sorted(chosen)
