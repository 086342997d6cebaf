"""The CSV rows of a registered measurement type, read and written by its declared columns.

A row is of the type when it fills one of its columns. It then holds every joint value (it is a
pose row, and may give a ``pose`` id for distances), every required column of the type, and none
of the other kinds' cells (position, orientation, time, plane, another type's columns). Cells are
numbers (the one number grammar of :mod:`robotcal.core._safe_io`), converted to SI by the column's
unit; an integer column holds whole numbers; the type's own ``check`` then runs on the rows left.
Every refusal names the file, the row and the column, and ``drop_invalid`` drops the rows instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.io._columns import CsvRules, FileColumns
from robotcal.io._mixed import _Rows
from robotcal.io._table import _integral, _label
from robotcal.measure import check_position_scale


def _scale(rows: _Rows) -> dict[str, float]:
    return {"": 1.0, "length": rows.ctx.L, "angle": rows.ctx.A}


def _values(spec: FileColumns, rows: _Rows, kept: NDArray[np.int64]) -> dict[str, NDArray[np.float64]]:
    """Each declared column's values (R,) at the rows ``kept``, SI; NaN where empty or absent."""
    mine, scale = rows.roles.declared.get(spec.block, {}), _scale(rows)
    return {
        c.name: rows.value(mine[c.name])[kept] * scale[c.unit] if c.name in mine else np.full(len(kept), np.nan)
        for c in spec.columns
    }


def declared_rules(spec: FileColumns) -> CsvRules:
    """The CSV reading and writing of a registered type ``spec`` by its declared columns."""
    block = spec.block
    names = ", ".join(c.name for c in spec.columns)

    def rules(rows: _Rows) -> None:
        r, mine = rows.roles, rows.roles.declared.get(block, {})
        need = [mine[c.name] for c in spec.columns if c.required]
        rows.cells([block], need, False, f"column {{col!r}} is empty; a {spec.row} needs it")
        others = [i for b, cols in r.declared.items() if b != block for i in cols.values()]
        foreign = (r.position or []) + (r.orientation or []) + (r.time or []) + [r.plane] + others
        rows.cells(
            [block],
            [c for c in foreign if c is not None],
            True,
            f"column {{col!r}} holds a value, but a {spec.row} holds only the joint values and {names}",
        )

    def check(rows: _Rows, q: NDArray[np.float64]) -> None:
        mine = rows.roles.declared.get(block, {})
        for c in spec.columns:
            if c.integer and c.name in mine:
                kept = rows.of(block)
                v = rows.value(mine[c.name])[kept]
                bad = ~_integral(v) & ~np.isnan(v)  # an empty optional cell is NaN
                rows.refuse(kept[bad], [f"column {c.name!r}: {_label(x)} is not an integer" for x in v[bad]])
        if spec.check is not None:
            kept = rows.of(block)
            found = spec.check(q[kept], _values(spec, rows, kept))
            rows.refuse(kept[sorted(found)], [found[k] for k in sorted(found)])

    return CsvRules(
        key=lambda roles: list(roles.declared.get(block, {}).values()),
        rules=rules,
        check=check,
        build=lambda rows, q, state, drop_invalid: _build(spec, rows, q),
        header=lambda data, columns: ([], [c.name for c in spec.columns]),
        cells=lambda data, joints, units, columns: _cells(spec, data, joints, units),
    )


def _build(spec: FileColumns, rows: _Rows, q: NDArray[np.float64]) -> Any:
    """The data of the type's valid rows (None when none is left)."""
    kept = rows.of(spec.block)
    if not kept.size:
        return None
    values = _values(spec, rows, kept)
    for c in spec.columns:
        if c.unit == "length":
            v = values[c.name]
            check_position_scale(
                v[np.isfinite(v)],
                source=rows.ctx.src,
                length_unit=rows.ctx.lu,
                max_position=rows.ctx.max_position,
                what=f"the values of column {c.name!r}",
            )
    rows.ctx.report.used += int(kept.size)
    meta = {"source": rows.ctx.src, "rows": rows.table.line[kept].tolist(), "units_read": dict(rows.ctx.report.units)}
    assert spec.from_rows is not None
    return spec.from_rows(q[kept], values, meta)


def _cells(spec: FileColumns, data: Any, joints: Any, units: dict[str, float]) -> list[dict[str, Any]]:
    """One dict of cells per row of ``data``: its joint cells and its columns in the file's units (NaN: empty)."""
    assert spec.to_rows is not None
    q, values = spec.to_rows(data)
    scaled = {c.name: np.asarray(values[c.name], dtype=float) / units[c.unit] for c in spec.columns}
    out = []
    for k, qk in enumerate(np.asarray(q, dtype=float)):
        row = joints(qk)
        row.update({name: v[k] for name, v in scaled.items() if not np.isnan(v[k])})
        out.append(row)
    return out
