"""How a measurement type is stored in files: its CSV columns and its native arrays (the declarations).

A measurement type declares a :class:`FileColumns`: the name of its block, the CSV columns its rows
fill (each a :class:`Column`: name, unit, required or optional, integer or real) and the arrays it
writes to a native ``.npz`` file, with the functions that turn its data into rows and arrays and
back. :func:`robotcal.io.register_columns` adds it to the registry (:mod:`robotcal.io._registry`),
over which the readers and writers of :mod:`robotcal.io._datafiles` and :mod:`robotcal.io._native`
iterate. The built-in types (points, plane contacts, distances) are declared the same way, with
their own row rules (column options, markers, pose ids); a registered type's rows are read by the
generic rules of :mod:`robotcal.io._declared`.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError

COLUMN_UNITS = ("", "length", "angle")
"""What a column's values are: a plain number (``""``: an id, a label, a unit vector's component), a
length (read in the file's length unit) or an angle (in its angle unit)."""

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True, kw_only=True)
class Column:
    """One CSV column of a measurement type's rows.

    Attributes
    ----------
    name : str
        The header name (letters, digits and ``_``, not starting with a digit).
    unit : {"", "length", "angle"}
        ``length`` and ``angle`` values are converted from the file's units (``# units:``) to m and
        rad when read, and back when written; ``""`` is a plain number, read as it is.
    required : bool
        A row of the type must fill it, and the header must have it. An optional column may be
        absent from the header or empty in a row: its value is then NaN.
    integer : bool
        An id or a label: a whole number (refused otherwise, naming the row and the column).
    """

    name: str
    unit: str = ""
    required: bool = True
    integer: bool = False

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and _NAME.fullmatch(self.name)):
            raise DataError(f"column name {self.name!r} is not a name (letters, digits and _)")
        if self.unit not in COLUMN_UNITS:
            raise DataError(
                f"column {self.name!r}: unit {self.unit!r} is not one of {', '.join(map(repr, COLUMN_UNITS))}"
            )


RowsOut = Callable[[Any], tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]]
"""``to_rows(data) -> (q, cells)``: the joint values (R, n) of its rows, SI, and each column's values (R,), SI."""
RowsIn = Callable[[NDArray[np.float64], dict[str, NDArray[np.float64]], dict[str, Any]], Any]
"""``from_rows(q, cells, meta) -> data``: the data of its valid rows (as ``to_rows`` gives them) and their ``meta``."""
RowCheck = Callable[[NDArray[np.float64], dict[str, NDArray[np.float64]]], dict[int, str]]
"""``check(q, cells) -> {row index: reason}``: the rows (indices into the arrays given) that are invalid, and why."""
ArraysOut = Callable[[Any], tuple[dict[str, NDArray[Any]], dict[str, Any]]]
"""``to_arrays(data) -> (arrays, info)``: its native arrays and its JSON-serialisable entry in the file's meta."""
ArraysIn = Callable[[dict[str, NDArray[Any]], dict[str, Any], dict[str, Any]], Any]
"""``from_arrays(arrays, info, meta) -> data``: the data of a native file's arrays, its ``info`` entry and the meta."""


@dataclass(frozen=True, kw_only=True)
class FileColumns:
    """The file columns and native arrays of one measurement type.

    Attributes
    ----------
    data_type : type
        The measurement type's data class. Its instances have ``q`` (P, n), the joint values (rad or
        m) of their poses, ``meta`` (dict) and ``len()``.
    block : str
        Its name in read reports, in a native file's ``blocks`` and in its meta (a name: letters,
        digits and ``_``).
    row : str
        What one of its rows is called in messages (``"direction row"``).
    columns : tuple of Column
        The CSV columns its rows fill, besides the joint values. A row is of this type when one of
        them is filled.
    arrays : tuple of str
        The native arrays it writes (all required on reading), e.g. ``("direction_q",
        "direction_u")``; ``optional_arrays`` those it may write.
    to_rows, from_rows : callable
        Its data to CSV rows and back (:data:`RowsOut`, :data:`RowsIn`); values in SI.
    to_arrays, from_arrays : callable
        Its data to native arrays and back (:data:`ArraysOut`, :data:`ArraysIn`).
    check : callable, optional
        More row checks (:data:`RowCheck`), after the cells are read and the joint limits checked.
    file_meta : bool
        The native writer puts the ``info`` of ``to_arrays`` into the file's meta itself rather than
        under ``block`` (the built-in points, as native files always were).
    """

    data_type: type
    block: str
    row: str
    columns: tuple[Column, ...]
    arrays: tuple[str, ...]
    to_arrays: ArraysOut
    from_arrays: ArraysIn
    to_rows: RowsOut | None = None
    from_rows: RowsIn | None = None
    check: RowCheck | None = None
    optional_arrays: tuple[str, ...] = ()
    file_meta: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.data_type, type):
            raise DataError(f"data_type= {self.data_type!r} is not a class")
        if not (isinstance(self.block, str) and _NAME.fullmatch(self.block)):
            raise DataError(
                f"{self.data_type.__name__}: block name {self.block!r} is not a name (letters, digits and _)"
            )
        names = [c.name for c in self.columns]
        again = sorted({n for n in names if names.count(n) > 1})
        if again:
            raise DataError(f"{self.data_type.__name__}: column {again[0]!r} is declared twice")
        arrays = [*self.arrays, *self.optional_arrays]
        bad = [a for a in arrays if not (isinstance(a, str) and _NAME.fullmatch(a)) or arrays.count(a) > 1]
        if bad:
            raise DataError(f"{self.data_type.__name__}: array name {bad[0]!r} is not a name, or is declared twice")


@dataclass(frozen=True, kw_only=True)
class CsvRules:
    """How the rows of one measurement type are read from and written to CSV (the reader's hooks).

    Each function takes the reader's state: ``roles`` (:class:`robotcal.io._roles._Roles`), ``rows``
    (:class:`robotcal.io._mixed._Rows`), the joint values ``q`` (N, n) of every row, SI.

    Attributes
    ----------
    key : callable
        ``key(roles) -> columns``: the header columns whose filled cells make a row of this type
        (empty: the file has none of its columns).
    rules : callable
        ``rules(rows)``: the cells its rows must and must not fill.
    check : callable
        ``check(rows, q) -> state``: its value checks, after the joint limits.
    build : callable
        ``build(rows, q, state, drop_invalid) -> data or None``: the data of its valid rows.
    header : callable
        ``header(data, columns) -> (leading, trailing)``: the columns it writes before and after the
        joints (``columns``: the writer's column names).
    cells : callable
        ``cells(data, joint_cells, units, columns) -> rows``: a dict of cells per row
        (``joint_cells(q)`` gives a pose's joint cells); ``units`` the SI value of the file's units
        by :class:`Column` unit (``"length"``, ``"angle"``, ``""``: 1).
    poses : bool
        Its rows hold joint values (False for distances, whose rows name pose rows).
    """

    key: Callable[[Any], list[int]]
    rules: Callable[[Any], None]
    check: Callable[[Any, NDArray[np.float64]], Any]
    build: Callable[[Any, NDArray[np.float64], Any, bool], Any]
    header: Callable[[Any, dict[str, Any]], tuple[list[str], list[str]]]
    cells: Callable[
        [Any, Callable[[NDArray[np.float64]], dict[str, Any]], dict[str, float], dict[str, Any]], list[dict[str, Any]]
    ]
    poses: bool = True
