"""Measurement files: CSV from laser trackers, CMMs and motion capture, and the native format.

CSV
---
One row per pose. Lines starting with ``#`` are comments; a comment ``# units: length=mm
angle=deg`` declares the units (``length`` m, mm or cm; ``angle`` rad or deg). The first other
line is the header. Columns are found by name:

* joints: the chain's joint names, else ``q1 .. qn``, or the names given (``joints=``);
* position: ``x, y, z``; or, for several markers, ``x1, y1, z1, x2, y2, z2, ...``; or the names
  given (``position=``, three per marker). A marker the device did not see in a row has
  three empty cells: that row then has no measurement of it, and the report counts it;
* orientation (optional): ``qw, qx, qy, qz`` (a unit quaternion) or ``roll, pitch, yaw``
  (URDF convention, in the angle unit), or the names given (``orientation=``);
* ``t`` or ``time`` (optional, s).

Plane contacts and ball-bar distances (:mod:`robotcal.measure._sets`) are declared by columns too:

* ``plane``: the plane a row's tool point touched, an integer label (``1``, ``2``, ...). A row
  with a label is a contact: its joint values, no ``x, y, z``. Each plane needs 3 contacts.
* ``pose, pose_a, pose_b, distance`` (all four): a row with a ``distance`` is a distance row,
  holding only ``pose_a, pose_b`` (integer pose ids) and the distance between the tool points
  at those two poses (in the length unit). A pose row gives its id in ``pose`` and its joint
  values; it may be a point or a contact too, or only an end of distances.
* ``pose, pose_a, pose_b, distance_change``: the same, for a bar of unknown length (a telescoping
  bar's readings, or the deviations from an uncalibrated nominal): each value is the distance
  minus the bar's length, in the length unit, and may be zero or negative. The block reads as
  :class:`~robotcal.measure._sets.DistanceData` with ``length_known=False``, and ``identify`` fits
  the bar's length as ``bar_length`` (distance = bar_length + change). A distance row then reads
  ``,,,,,,,1,2,-0.00153`` under ``pose,q1,q2,q3,q4,q5,q6,pose_a,pose_b,distance_change``. A file
  has ``distance`` or ``distance_change``, not both.

One file may mix points, contacts and distances: each row is of the kind its filled cells say,
and holds the cells of that kind only. Such a file reads as the list of its blocks (points,
plane contacts, distances); a file of one kind as that block. A ``# units:`` line may name
``position=`` and ``distance=`` units (``distance=`` is the unit of ``distance_change`` too): a
file has one length unit, and one that disagrees with ``length=`` (or with each other) is an
error naming both lines. Labels and ids are numbers, so the body still goes through the
streaming numeric parser below.

A registered measurement type (:func:`robotcal.io.register_columns`) adds its own columns: a row
that fills one of them is a row of that type, holding its joint values and the type's columns
(:mod:`robotcal.io._declared`); such a file reads as a mixed file too, and the type's block
follows the built-in ones.

Other columns are ignored; one named after a mimic follower of the chain (a joint whose value
the model computes from its leader's) is listed in the report's warnings and in
``meta["ignored_columns"]``, and joint columns ``q1 .. q{n+1}`` for a chain with followers (which
would be read shifted) are refused. Units are converted to SI at the edge; without a declaration SI is
assumed and the scale checks still apply: positions beyond ``max_position`` (20 m) look like
millimetres, and revolute joint values several beyond 2 pi and all within +-360 look like
degrees; both are errors with a hint. Joint values are checked against the limits by
:mod:`robotcal.measure._limits`: by default a value beyond its limit by at most 1 mrad (revolute) or
0.5 mm (prismatic) is accepted and listed in ``ReadReport.warnings``, and one further out is an
error (``joint_limits="strict"`` refuses any, ``"ignore"`` checks none).

Every problem names the file, the row (the line in the file) and the column: an empty file, a
missing column, a wrong number of cells, a non-numeric or non-finite cell, a joint value
outside its limits, a pose that repeats an earlier one, a quaternion that is not of unit norm.
With ``drop_invalid=True`` the offending rows are dropped instead, and listed in the returned
:class:`ReadReport`; nothing is dropped silently.

A number is a plain ASCII decimal with an optional exponent (:data:`robotcal.core._safe_io.NUMBER`):
``1_0``, non-ASCII digits, hex, ``nan`` and ``inf`` are refused. A column serves one role only
(``position=["x", "x", "z"]`` is an error), and two ``# units:`` lines that disagree are an
error naming both.

Files are read within the bounds of :mod:`robotcal.core._safe_io` (regular files only; size, line
length, column count), in 8 MiB blocks: a block of plain numbers is validated at once and
parsed by numpy; any other block goes through an exact line-by-line path.

The pieces: the bounded table reader (:mod:`robotcal.io._table`), column roles and units
(:mod:`robotcal.io._roles`), each measurement type's columns (:mod:`robotcal.io._points`,
:mod:`robotcal.io._planes`, :mod:`robotcal.io._distances`, registered ones by
:mod:`robotcal.io._declared`) in the registry (:mod:`robotcal.io._registry`), the rows of a mixed
file (:mod:`robotcal.io._mixed`), native files (:mod:`robotcal.io._native`) and pose lists
(:mod:`robotcal.io._poses`). This module reads and writes CSV and picks the reader by extension.

Native format
-------------
``.npz`` (numpy, no pickles) with each block's arrays in SI and a JSON ``meta`` entry (see
:mod:`robotcal.io._native`). :func:`write_native` writes it (atomically), :func:`read_measurements`
reads both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from robotcal.core import ANGLE_UNITS, COVARIATES, LENGTH_UNITS, DataError, Limits
from robotcal.io._mixed import _row_rules, _Rows
from robotcal.io._native import NATIVE_FORMAT, NATIVE_VERSION, npz_arrays, read_native, write_native
from robotcal.io._points import _point_data, _point_rows
from robotcal.io._poses import read_poses, write_poses
from robotcal.io._registry import BLOCK_NAMES, _blocks, _kinds, _plugins
from robotcal.io._roles import (
    ReadReport,
    _columns,
    _csv_roles,
    _csv_units,
    _Ctx,
    _limit_check,
    _raise_or_drop,
    _Roles,
)
from robotcal.io._table import _read_table, _Table
from robotcal.measure import MAX_POSITION_M, DistanceData, Measurements, PlaneContacts, check_angle_scale
from robotcal.model import RobotModel

__all__ = [
    "ANGLE_UNITS",
    "LENGTH_UNITS",
    "NATIVE_FORMAT",
    "NATIVE_VERSION",
    "MeasurementData",
    "MeasurementSet",
    "ReadReport",
    "npz_arrays",
    "read_csv",
    "read_measurements",
    "read_native",
    "read_poses",
    "write_csv",
    "write_native",
    "write_poses",
]

MeasurementSet = Measurements | DistanceData | PlaneContacts
"""One block of the built-in measurements: points (and poses), ball-bar distances or plane contacts
(a registered type's data is a block too)."""
MeasurementData = MeasurementSet | list[MeasurementSet]
"""What a measurement file holds: one block, or a list of blocks (points, planes, distances, registered types
in this order)."""

_BLOCK_NAME = BLOCK_NAMES
"""Each registered type's block name (``Measurements -> "points"``): the registry's view."""


def read_csv(
    path: str | Path,
    model: RobotModel,
    *,
    joints: Sequence[str] | None = None,
    position: Sequence[str] | None = None,
    orientation: Sequence[str] | None = None,
    length_unit: str | None = None,
    angle_unit: str | None = None,
    drop_invalid: bool = False,
    joint_limits: str = "warn",
    max_position: float = MAX_POSITION_M,
    limits: Limits | None = None,
) -> tuple[Any, ReadReport]:
    """Read a CSV measurement file (see the module docstring).

    Parameters
    ----------
    path : str or Path
        A regular file of at most ``limits.max_data_bytes``.
    model : RobotModel
        The robot measured: its joint names, count, types and limits check the file.
    joints, position, orientation : sequence of str, optional
        Column names to use instead of the defaults (n, 3, and 4 for a quaternion w, x, y, z
        or 3 for roll, pitch, yaw). A column may serve only one of these (and the time).
    length_unit, angle_unit : str, optional
        Units of the file; must agree with a ``# units:`` line when both are present.
    drop_invalid : bool
        Drop and report bad rows instead of failing on the first.
    joint_limits : {"warn", "strict", "ignore"}
        Joint values beyond a limit: ``warn`` accepts and lists those within a tolerance of
        the joint type and refuses the rest, ``strict`` refuses any, ``ignore`` does not check
        (see :mod:`robotcal.measure._limits`).
    max_position : float
        Positions (and distances) beyond this, m, are taken for a unit mistake (default 20 m).
    limits : robotcal.core._safe_io.Limits, optional
        File size, line length and column count bounds (default: the module constants of
        :mod:`robotcal.core._safe_io`, raised by the environment).

    Returns
    -------
    Measurements, DistanceData, PlaneContacts or list of them
        In SI units: a point file gives :class:`Measurements`; a file with a ``plane``, a
        ``distance`` or a ``distance_change`` column gives its one block, or the list of its blocks in the order points,
        plane contacts, distances (see :data:`MeasurementData`).
    ReadReport

    Raises
    ------
    DataError
        Naming the file, the row (line) and the column.
    """
    names = {"joints": joints, "position": position, "orientation": orientation}
    options = (length_unit, angle_unit, drop_invalid, joint_limits, max_position)
    return _read_csv(path, model, names, options, limits)


def _read_csv(
    path: str | Path, model: RobotModel, names: dict[str, Sequence[str] | None], options: tuple, limits: Limits | None
) -> tuple[Any, ReadReport]:
    """:func:`read_csv`'s reading (``options``: the units, ``drop_invalid``, ``joint_limits``, ``max_position``)."""
    length_unit, angle_unit, drop_invalid, joint_limits, max_position = options
    src = str(Path(path))
    got: list[_Roles] = []
    plugins = _plugins()

    def choose(header: list[str], line_no: int) -> tuple[list[int], set[int]]:
        got.append(_csv_roles(header, line_no, model, names, src, plugins))
        return got[0].used, got[0].may_be_empty

    table = _read_table(path, "measurement file", choose, limits)
    roles, header = got[0], table.header
    lu, au = _csv_units(table, length_unit, angle_unit, src)
    cu: dict[str, str] = {k: table.declared[k] for k in ("temperature", "time") if k in table.declared}
    report = ReadReport(
        path=src, rows=len(table.line), units={"length": lu, "angle": au, **cu}, columns=_columns(roles, header)
    )
    ctx = _Ctx(src=src, model=model, header=header, lu=lu, au=au, joint_limits=joint_limits,
               max_position=max_position, report=report, covariate_units=cu)  # fmt: skip
    report.warnings.extend(roles.ignored.values())  # never silently unused: a joint's column that is not read
    if roles.sets:
        return _noted(_read_sets(table, roles, ctx, drop_invalid), roles.ignored), report
    reason, state = _point_rows(table, roles, ctx, check_limits=True)
    _raise_or_drop(reason, table.line, drop_invalid, ctx)
    data = _point_data(table, roles, ctx, state)
    if data is None:
        raise no_valid_rows(src, report.dropped)
    return _noted(data, roles.ignored), report


def no_valid_rows(src: str, dropped: list[dict[str, Any]]) -> DataError:
    """The error of a file whose every row was dropped (``drop_invalid``), with why the first ones were: a
    wrong unit drops them all, and the count alone does not say so."""
    why = "; ".join(f"row {d.get('row')}: {d.get('reason')}" for d in dropped[:2])
    return DataError(f"{src}: no valid rows ({len(dropped)} dropped" + (f"; {why}" if why else "") + ")")


def _noted(data: Any, ignored: dict[str, str]) -> Any:
    """``data`` (a block or a list) with ``meta["ignored_columns"]``, when columns were not used."""
    if not ignored:
        return data
    if isinstance(data, list):
        return [_noted(b, ignored) for b in data]
    return replace(data, meta={**data.meta, "ignored_columns": dict(ignored)})


def _read_sets(table: _Table, roles: _Roles, ctx: _Ctx, drop_invalid: bool) -> Any:
    """A mixed file (plane contacts, distances, registered types, and maybe points): every row checked by
    the rules of its kind, then each kind's block built, in the registry's order."""
    kinds = [(spec, csv) for spec, csv in _kinds() if csv.key(roles)]
    rows = _Rows(table, roles, ctx, [(spec.block, csv) for spec, csv in kinds])
    _row_rules(rows, [(spec.block, csv) for spec, csv in kinds])
    q = table.vals[:, [rows.col[i] for i in roles.joints]] * ctx.q_scale()
    poses = rows.of(*rows.pose_kinds, rows.BARE)  # the one joint-limit check, on every pose row
    lc = _limit_check(q[poses], table.line[poses], roles, ctx)
    rows.refuse(poses[~lc.keep], [d["reason"] for d in lc.dropped])
    ctx.report.add_limit_check(lc)
    checked = {}
    for spec, csv in sorted(kinds, key=lambda k: not k[1].poses):  # pose rows first: the others name them
        checked[spec.block] = csv.check(rows, q)
    _raise_or_drop(rows.reason, table.line, drop_invalid, ctx, rows.consequent)
    blocks = [(spec.block, csv.build(rows, q, checked[spec.block], drop_invalid)) for spec, csv in kinds]
    blocks = [(name, b) for name, b in blocks if b is not None]
    if not blocks:
        raise no_valid_rows(ctx.src, ctx.report.dropped)
    check_angle_scale(
        np.vstack([b.q for _, b in blocks]),
        ctx.model,
        columns=[ctx.header[i] for i in roles.joints],
        source=ctx.src,
        angle_unit=ctx.au,
    )
    ctx.report.blocks = {name: len(b) for name, b in blocks}
    return blocks[0][1] if len(blocks) == 1 else [b for _, b in blocks]


def read_measurements(
    path: str | Path, model: RobotModel, *, limits: Limits | None = None, **options: Any
) -> tuple[Any, ReadReport]:
    """Read a measurement file by its extension: ``.npz`` native, anything else CSV (``limits`` bound both).

    Returns :class:`Measurements` for a points file, as always; a file with plane contacts or
    distances gives its one block, or the list of its blocks (:data:`MeasurementData`).
    """
    if Path(path).suffix.lower() == ".npz":
        mode = options.pop("joint_limits", "warn")
        options.pop("max_position", None)  # native files are SI by construction: no unit guess to make
        unknown = {k for k, v in options.items() if v not in (None, False)}
        if unknown:
            raise DataError(
                f"{path}: column and unit options ({', '.join(sorted(unknown))}) do not apply to a native .npz file"
            )
        return read_native(path, model, joint_limits=mode, limits=limits)
    return read_csv(path, model, limits=limits, **options)


def write_csv(
    path: str | Path,
    data: Any,
    model: RobotModel,
    *,
    length_unit: str = "m",
    angle_unit: str = "rad",
    columns: dict[str, Sequence[str]] | None = None,
) -> Path:
    """Write measurements as CSV in the given units, with a ``# units:`` line (for tests and exchange).

    ``data`` is :class:`Measurements` (columns: joints, ``x, y, z``), or plane contacts,
    distances, a registered type, or a list of blocks (:data:`MeasurementData`): the file then has
    the columns of its kinds (``plane``; ``pose, pose_a, pose_b, distance``; a registered type's),
    one row per point, contact, distance pose and distance (see the module docstring). Distances of
    an unknown bar length (``length_known=False``) go into a ``distance_change`` column instead of
    ``distance``. Plane names must be integers. Values are written with 17 significant digits: a
    file in m and rad reads back to the same numbers, bit for bit.
    """
    from robotcal.io._files import write_text_atomic

    units = {"length": LENGTH_UNITS[length_unit], "angle": ANGLE_UNITS[angle_unit], "": 1.0}
    cols = columns or {}
    jn = list(cols.get("joints", model.joint_names))
    q_unit = np.array([units["angle"] if j.revolute else units["length"] for j in model.independent_joints])
    blocks = _blocks(data)
    lead: list[str] = []
    trail: list[str] = []
    for _, csv, block in blocks:
        before, after = csv.header(block, cols)
        lead, trail = lead + before, trail + after
    header = lead + jn + trail
    at = {h: i for i, h in enumerate(header)}
    joint_cells = lambda q: dict(zip(jn, q / q_unit))  # noqa: E731
    si = "".join(f" {c}={u}" for c, u in COVARIATES.items() if c in header)  # the covariates are written in SI
    lines = [f"# units: length={length_unit} angle={angle_unit}{si}", ",".join(header)]
    for _, csv, block in blocks:
        for cells in csv.cells(block, joint_cells, units, cols):
            row = [""] * len(header)
            for k, v in cells.items():
                row[at[k]] = v if isinstance(v, str) else f"{v:.17g}"
            lines.append(",".join(row))
    return write_text_atomic(path, "\n".join(lines) + "\n")
