"""The registry of measurement types: data type -> model builder, with the words messages and reports use.

The built-ins (point and pose, distance, plane) register themselves in their own modules, which
:mod:`robotcal.identification._measurement` imports (so every use goes through that module, and
finds them registered); a new type registers the same way, from any module::

    register_measurement(MeasurementType(kind="direction", data_type=DirectionData, build=build, ...))

Registering a data type twice, a kind (or alias) already taken, or nuisance names that clash with
a built-in's or with the robot's and the set-up's parameters raises a :class:`~robotcal.core.DataError`
naming both.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from numpy.typing import ArrayLike

from robotcal.core import DataError
from robotcal.identification._protocol import MeasurementModel
from robotcal.model import RobotModel

Builder = Callable[..., MeasurementModel]
"""``build(robot, data, params, **options) -> model``: the model of ``data`` with its nuisance started
from ``robot`` at ``params`` (None: nominal); ``options`` are identify's (``use_orientation``, ``mask``) and
``checked=False`` (a look at the data, without the checks against the robot); a builder ignores the others."""

RESERVED = re.compile(r"(base|tool|marker\d*)_.*|(d|a|theta|alpha|beta|gain|mimic|[xyz]|r[xyz])\d+(_.*)?")
"""Names of the robot's and the set-up's parameters, which a plug-in's nuisance parameters must not take."""


@dataclass(frozen=True, kw_only=True)
class MeasurementType:
    """One registered measurement type.

    Attributes
    ----------
    kind : str
        Its name (``point``, ``distance``, ``plane``): the models' and the result's ``kind``.
    data_type : type
        The data container it models (``Measurements``, ``DistanceData``, ...).
    build : Builder
        The data's model (see :data:`Builder`).
    label : str
        What it measures, for messages (``ball-bar distance``).
    row : str
        What one of its rows is, plural (``poses``, ``pairs``, ``contacts``).
    error : str
        The error its comparison tables show (``distance error [mm]``).
    nuisance : tuple of str
        Names, or prefixes ending in ``_``, of the nuisance parameters its models add.
    aliases : tuple of str
        Other kinds its models take (a point type's ``pose``).
    scale_note : str
        Why its data fix no scale, when they do not (the warning's parenthesis).
    """

    kind: str
    data_type: type
    build: Builder
    label: str
    row: str
    error: str
    nuisance: tuple[str, ...] = ()
    aliases: tuple[str, ...] = ()
    scale_note: str = ""


_TYPES: dict[type, MeasurementType] = {}
_KINDS: dict[str, MeasurementType] = {}


def _overlap(a: str, b: str) -> bool:
    return a == b or (a.endswith("_") and b.startswith(a)) or (b.endswith("_") and a.startswith(b))


def register_measurement(mtype: MeasurementType) -> MeasurementType:
    """Add a measurement type to the registry; returns it.

    Raises
    ------
    DataError
        Its data type or kind is registered already, or a nuisance name clashes with another
        type's or with the robot's parameters (the error names both).
    """
    if not (isinstance(mtype.kind, str) and re.fullmatch(r"[a-z][a-z0-9_]*", mtype.kind)):
        raise DataError(f"measurement type {mtype.kind!r}: kind must be a lower-case name (letters, digits, _)")
    if not isinstance(mtype.data_type, type) or not callable(mtype.build):
        raise DataError(f"measurement type {mtype.kind!r}: data_type must be a class and build a callable")
    old = _TYPES.get(mtype.data_type)
    if old is not None:
        raise DataError(
            f"measurement type {mtype.kind!r}: data type {mtype.data_type.__name__} is registered already, "
            f"by measurement type {old.kind!r}"
        )
    for kind in (mtype.kind, *mtype.aliases):
        if kind in _KINDS:
            raise DataError(f"measurement type {mtype.kind!r}: kind {kind!r} is taken by {_KINDS[kind].kind!r}")
    for name in mtype.nuisance:
        if RESERVED.fullmatch(name):
            raise DataError(
                f"measurement type {mtype.kind!r}: nuisance name {name!r} clashes with the robot's or the set-up's "
                "parameters (base_*, tool_*, marker*, d1, theta1, gain1, ...)"
            )
        for other in _KINDS.values():
            hit = next((n for n in other.nuisance if _overlap(n, name)), None)
            if hit is not None:
                raise DataError(
                    f"measurement type {mtype.kind!r}: nuisance name {name!r} clashes with {hit!r} "
                    f"of measurement type {other.kind!r}"
                )
    _TYPES[mtype.data_type] = mtype
    for kind in (mtype.kind, *mtype.aliases):
        _KINDS[kind] = mtype
    return mtype


def unregister_measurement(kind: str) -> None:
    """Remove a registered type by kind (for tests of plug-ins); a built-in cannot be removed."""
    mtype = _KINDS.get(kind)
    if mtype is None or mtype.kind in BUILTIN_KINDS:
        raise DataError(f"no plug-in measurement type {kind!r} is registered")
    del _TYPES[mtype.data_type]
    for k in (mtype.kind, *mtype.aliases):
        del _KINDS[k]


BUILTIN_KINDS = ("point", "distance", "plane", "torque")


def measurement_types() -> tuple[MeasurementType, ...]:
    """Every registered type, the built-ins first."""
    order = {k: i for i, k in enumerate(BUILTIN_KINDS)}
    return tuple(sorted(_TYPES.values(), key=lambda t: order.get(t.kind, len(order))))


def measurement_type(kind: str) -> MeasurementType | None:
    """The registered type of a kind (or alias), or None."""
    return _KINDS.get(kind)


def type_of(data: Any) -> MeasurementType | None:
    """The registered type of a data container (its class or a base class), or None."""
    return next((_TYPES[t] for t in type(data).__mro__ if t in _TYPES), None)


def type_kind(model: MeasurementModel) -> str:
    """The kind of a model's registered type (a pose model's is ``point``), or the model's own kind."""
    mtype = _KINDS.get(model.kind)
    return mtype.kind if mtype is not None else model.kind


def is_model(data: Any) -> bool:
    """Whether ``data`` is a measurement model already (it has the protocol's members)."""
    return isinstance(data, MeasurementModel)


def is_data(data: Any) -> bool:
    """Whether ``data`` is a data set: a measurement model, or data of a registered type."""
    return type_of(data) is not None or is_model(data)  # the registry first: the protocol's check is slow


def kinds_text() -> str:
    """The registered data types, for messages: ``Measurements, DistanceData, PlaneContacts``."""
    names = [t.data_type.__name__ for t in measurement_types()]
    return ", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0]


def measurement_model(
    model: RobotModel,
    data: Any,
    params: ArrayLike | None = None,
    **options: Any,
) -> MeasurementModel:
    """The measurement model of a data set, with the closed-form start of its nuisance parameters.

    Parameters
    ----------
    model : RobotModel
        The nominal robot (the nuisance starting values are computed from it).
    data : data of a registered type, or a measurement model (returned as it is)
    params : array_like, shape (P,), optional
        Robot parameters for the starting values; default nominal.
    **options
        The builder's options: for Measurements ``use_orientation`` (a pose model) and ``mask``
        (the pose components measured, x, y, z, rx, ry, rz).

    Returns
    -------
    MeasurementModel
    """
    if is_model(data):
        return data
    mtype = type_of(data)
    if mtype is None:
        raise DataError(f"data= must be {kinds_text()} or a list of them, got {type(data).__name__}")
    return mtype.build(model, data, params, **{k: v for k, v in options.items() if v is not None})
