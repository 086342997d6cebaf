"""The registry of file columns: measurement type -> its :class:`~robotcal.io._columns.FileColumns`.

The readers and writers of CSV and native files iterate over it, in its order: the built-in points,
plane contacts and distances, then the registered types in the order they were registered. A file's
blocks come in that order too. :func:`register_columns` adds a type; registering one twice, or with
a block, column or array name that another type has (a built-in one included), is an error at
registration naming both.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from typing import Any

from robotcal.core import DataError
from robotcal.io._columns import CsvRules, FileColumns
from robotcal.io._declared import declared_rules
from robotcal.io._distances import COLUMNS as _DISTANCES
from robotcal.io._distances import CSV as _DISTANCES_CSV
from robotcal.io._planes import COLUMNS as _PLANES
from robotcal.io._planes import CSV as _PLANES_CSV
from robotcal.io._points import COLUMNS as _POINTS
from robotcal.io._points import CSV as _POINTS_CSV

_REGISTRY: dict[type, tuple[FileColumns, CsvRules]] = {
    spec.data_type: (spec, csv)
    for spec, csv in ((_POINTS, _POINTS_CSV), (_PLANES, _PLANES_CSV), (_DISTANCES, _DISTANCES_CSV))
}
_BUILTIN = (_POINTS.data_type, _PLANES.data_type, _DISTANCES.data_type)
_RESERVED = re.compile(r"q[0-9]+|[xyz][0-9]+")
"""The built-in columns found by pattern: joints ``q1 .. qn``, markers ``x1, y1, z1, x2, ...``."""


def _owner(spec: FileColumns) -> str:
    builtin = spec.data_type in _BUILTIN
    return f"{'the built-in' if builtin else 'the registered'} {spec.data_type.__name__} (block {spec.block!r})"


def _clash(spec: FileColumns) -> str | None:
    """What ``spec`` shares with a registered type, or None."""
    new = f"{spec.data_type.__name__} (block {spec.block!r})"
    for old, _ in _REGISTRY.values():
        if old.block == spec.block:
            return f"{new}: its block name {spec.block!r} is that of {_owner(old)}"
        columns = {c.name for c in old.columns} & {c.name for c in spec.columns}
        if columns:
            c = sorted(columns)[0]
            return f"{new}: its column {c!r} clashes with column {c!r} of {_owner(old)}"
        arrays = {*old.arrays, *old.optional_arrays} & {*spec.arrays, *spec.optional_arrays}
        if arrays:
            a = sorted(arrays)[0]
            return f"{new}: its array {a!r} clashes with array {a!r} of {_owner(old)}"
    reserved = [c.name for c in spec.columns if _RESERVED.fullmatch(c.name)]
    if reserved:
        return (
            f"{new}: its column {reserved[0]!r} clashes with the built-in joint and marker columns "
            "(q1, q2, ...; x1, y1, z1, x2, ...)"
        )
    if "meta" in (*spec.arrays, *spec.optional_arrays):
        return f"{new}: its array 'meta' clashes with the native file's meta entry"
    return None


def register_columns(spec: FileColumns) -> FileColumns:
    """Register the file columns of a measurement type, for every CSV and native reader and writer.

    Parameters
    ----------
    spec : FileColumns
        The type's columns and arrays, with ``to_rows`` and ``from_rows`` for CSV files.

    Returns
    -------
    FileColumns
        ``spec``, registered.

    Raises
    ------
    DataError
        When the type is registered already, or a block, column or array name clashes with that of
        another type (naming both).
    """
    if not isinstance(spec, FileColumns):
        raise DataError(f"register_columns: {spec!r} is not a FileColumns")
    if spec.data_type in _REGISTRY:
        old = _REGISTRY[spec.data_type][0]
        raise DataError(f"{spec.data_type.__name__} (block {spec.block!r}) is registered already, as {_owner(old)}")
    if spec.to_rows is None or spec.from_rows is None:
        raise DataError(f"{spec.data_type.__name__} (block {spec.block!r}): to_rows= and from_rows= are needed for CSV")
    problem = _clash(spec)
    if problem:
        raise DataError(problem)
    _REGISTRY[spec.data_type] = (spec, declared_rules(spec))
    return spec


def unregister_columns(data_type: type) -> None:
    """Remove a registered type (not a built-in one); nothing when it is not registered."""
    if data_type in _BUILTIN:
        raise DataError(f"{data_type.__name__} is built in; it cannot be unregistered")
    _REGISTRY.pop(data_type, None)


def registered_columns() -> list[FileColumns]:
    """The registered file columns, in the registry's order (the built-in ones first)."""
    return [spec for spec, _ in _REGISTRY.values()]


def _kinds() -> list[tuple[FileColumns, CsvRules]]:
    return list(_REGISTRY.values())


def _plugins() -> list[FileColumns]:
    """The registered types that are not built in (read by their declared columns)."""
    return [spec for t, (spec, _) in _REGISTRY.items() if t not in _BUILTIN]


def columns_of(data: Any) -> FileColumns:
    """The file columns of a block of data (by its exact type); DataError when its type is not registered."""
    entry = _REGISTRY.get(type(data))
    if entry is None:
        raise DataError(f"{type(data).__name__} is not a registered measurement type ({_type_list()})")
    return entry[0]


def _type_list() -> str:
    return ", ".join(spec.data_type.__name__ for spec, _ in _REGISTRY.values())


def _blocks(data: Any, what: str = "data") -> list[tuple[FileColumns, CsvRules, Any]]:
    """The blocks of ``data`` (one block or a list) with their columns, at most one of each type, in the
    registry's order."""
    blocks = list(data) if isinstance(data, (list, tuple)) else [data]
    entries = [_REGISTRY.get(type(b)) for b in blocks]
    kinds = [type(b) for b in blocks]
    if not blocks or None in entries or len(set(kinds)) != len(kinds):
        got = ", ".join(type(b).__name__ for b in blocks) or "nothing"
        raise DataError(f"{what}= must be {_type_list()} or a list of them (one of each), got {got}")
    order = list(_REGISTRY)
    ranked = sorted(zip(entries, blocks), key=lambda eb: order.index(eb[0][0].data_type))  # type: ignore[index]
    return [(e[0], e[1], b) for e, b in ranked if e is not None]


class _BlockNames(Mapping[type, str]):
    """The block name of each registered type (``type -> "points"``), as the registry has them now."""

    def __getitem__(self, key: type) -> str:
        return _REGISTRY[key][0].block

    def __iter__(self) -> Iterator[type]:
        return iter(list(_REGISTRY))

    def __len__(self) -> int:
        return len(_REGISTRY)


BLOCK_NAMES: Mapping[type, str] = _BlockNames()
