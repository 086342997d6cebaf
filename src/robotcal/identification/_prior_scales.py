"""The stated prior's scales: each parameter's family and nominal uncertainty, and ``param_scales=``.

:func:`family` names what a parameter's unit measures (lengths, angles, gains, ...), the family whose
factor :mod:`robotcal.identification._prior` estimates; :func:`prior_scales` gives every parameter its scale
(the robot's block only; the set-up's and the dynamic families' are flat, :func:`untoleranced`), and
:func:`parse_param_scales` reads the command line's ``--param-scales`` text.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import SI_PER, DataError, kind
from robotcal.core import si_unit as unit_of
from robotcal.params import ROBOT_BLOCK, ParameterSpace

_GAIN = re.compile(r"gain\d+")


def family(name: str, unit: str) -> str:
    """The prior family of a parameter: ``gain`` for encoder gains, else what its unit measures.

    Parameters
    ----------
    name : str
        Parameter name (``d3``, ``gain2``, ``tool_x``).
    unit : str
        Its SI unit (``'m'``, ``'rad'``, ``'1'``, ...).

    Returns
    -------
    str
        ``'length'``, ``'angle'``, ``'gain'``, ``'ratio'`` (mimic multipliers) or the unit's kind.
    """
    if _GAIN.fullmatch(name):
        return "gain"
    return kind(unit)


def prior_scales(
    space: ParameterSpace, param_scales: Mapping[str, float] | None
) -> tuple[NDArray[np.float64], tuple[str, ...]]:
    """Each parameter's prior scale (S,) and family (S,): the robot's block only, the rest flat (0, '').

    Parameters
    ----------
    space : ParameterSpace
    param_scales : mapping of str to float, optional
        Prior scales (SI) by family (``length``, ``angle``, ``gain``, ...), parameter name or
        pattern (``d*``); a name or pattern wins over a family.

    Raises
    ------
    DataError
        A key that names no family or parameter of the robot, or a scale that is not a positive
        finite number (naming ``param_scales=``).
    """
    robot = space.slice(ROBOT_BLOCK)
    tau = np.zeros(len(space))
    tau[robot] = space.scales[robot]
    fams = [""] * len(space)
    fams[robot] = _families(space, robot)
    flat = untoleranced(space)
    if flat:  # the dynamic families': no prior unless param_scales= names them
        tau[[i for i in range(robot.start, robot.stop) if space.names[i] in flat]] = 0.0
    if not param_scales:
        return tau, tuple(f if t > 0 else "" for f, t in zip(fams, tau))
    names = space.names[robot]
    present = set(fams) - {""}
    by_name: dict[int, float] = {}
    for key, value in param_scales.items():
        v = _scale_value(key, value)
        if key in present:
            for i in range(robot.start, robot.stop):
                if fams[i] == key and i not in by_name:
                    tau[i] = v
            continue
        hits = [robot.start + j for j, n in enumerate(names) if fnmatch.fnmatchcase(n, key)]
        if not hits:
            raise DataError(
                f"param_scales= names {key!r}, which is no family ({', '.join(sorted(present))}) and no parameter "
                f"of the robot ({', '.join(names[:8])}{', ...' if len(names) > 8 else ''})"
            )
        for i in hits:
            by_name[i] = v
    for i, v in by_name.items():
        tau[i] = v
    return tau, tuple(f if t > 0 else "" for f, t in zip(fams, tau))


def untoleranced(space: ParameterSpace) -> set[str]:
    """The robot's parameters of families without a tolerance (:attr:`robotcal.model.Family.toleranced`: the
    inertia, friction and motor families), which the prior leaves flat unless ``param_scales=`` names them."""
    model = space.model
    if model is None:
        return set()
    return {p.name for f in model.families if not type(f).toleranced for p in f.params(model)}


def _families(space: ParameterSpace, robot: slice) -> tuple[str, ...]:
    """The family of each of the robot's parameters (its block ``robot`` of ``space``), found once per model."""
    find = lambda: tuple(family(space.names[i], space.units[i]) for i in range(robot.start, robot.stop))  # noqa: E731
    model = space.model
    if model is None or tuple(space.names[robot]) != tuple(model.parameter_names):
        return find()
    return model.derived("identification.prior_families", find)


_VALUE = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z%/() ]*?)\s*")


def parse_param_scales(text: str, space: ParameterSpace) -> dict[str, float]:
    """Prior scales from text such as ``"length=2mm, angle=0.5mrad, d3=5mm, gain=500ppm"``, SI.

    Each item is ``KEY=VALUE UNIT`` with KEY a family (``length``, ``angle``, ``gain``, ...), a
    parameter name or a pattern of the robot, and UNIT one that fits it (``mm``, ``m``, ``um``;
    ``mrad``, ``deg``, ``rad``; ``ppm``, ``%``, ``1``). A bare number is SI.

    Raises
    ------
    DataError
        A malformed item, an unknown key, a unit that does not fit the key's parameters, or a scale
        that is not positive and finite (naming ``param_scales=``).
    """
    robot = space.slice(ROBOT_BLOCK)
    out: dict[str, float] = {}
    for item in (t for t in text.split(",") if t.strip()):
        key, sep, value = item.partition("=")
        key = key.strip()
        m = _VALUE.fullmatch(value) if sep else None
        if not key or m is None:
            raise DataError(f"param_scales= item {item.strip()!r} is not KEY=VALUE UNIT (as 'length=2mm')")
        units = {
            space.units[i]
            for i in range(robot.start, robot.stop)
            if family(space.names[i], space.units[i]) == key or fnmatch.fnmatchcase(space.names[i], key)
        }
        if not units:
            prior_scales(space, {key: 1.0})  # the error that names the families and parameters
        number, unit = float(m.group(1)), m.group(2).strip() or None
        if unit is None:
            out[key] = _scale_value(key, number)
            continue
        fits = [u for u in units if SI_PER.get(unit) is not None and unit_of(unit) == u]
        if len(fits) != len(units):
            raise DataError(
                f"param_scales= gives {key!r} in {unit!r}, which is not a unit of its parameters ({', '.join(sorted(units))})"
            )
        out[key] = _scale_value(key, number * SI_PER[unit])
    return out


def _scale_value(key: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DataError(f"param_scales= gives {key!r} the value {value!r}, not a number") from None
    if not (np.isfinite(v) and v > 0):
        raise DataError(f"param_scales= gives {key!r} the scale {value!r}: a prior scale must be positive and finite")
    return v
