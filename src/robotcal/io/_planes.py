"""The file columns of plane contacts: :class:`~robotcal.measure._sets.PlaneContacts`.

CSV: a row with an integer label in ``plane`` is a contact, holding its joint values and no position;
each plane needs 3 contacts. Native: ``plane_q``, ``plane_index`` and the plane names in the meta.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError
from robotcal.io._columns import Column, CsvRules, FileColumns
from robotcal.io._mixed import _Rows
from robotcal.io._table import _integral, _label, _same_rows
from robotcal.measure import PlaneContacts


def _contact_rules(rows: _Rows, q: NDArray[np.float64]) -> None:
    """A contact's plane is an integer label; a contact repeating an earlier one's joint values is refused."""
    cand = rows.of(rows.CONTACT)
    label = rows.value(rows.roles.plane)[cand]
    whole = _integral(label)
    rows.refuse(cand[~whole], [f"column 'plane': {_label(v)} is not a plane label (an integer)" for v in label[~whole]])
    cand = cand[whole]
    group = _same_rows(q[cand])
    _, first, inverse = np.unique(group, return_index=True, return_inverse=True)
    again = first[inverse] != np.arange(len(cand))
    line = rows.table.line
    rows.refuse(
        cand[again],
        [f"the joint values repeat row {line[cand[first[i]]]} (a duplicated contact)" for i in inverse[again]],
    )


def _contacts(rows: _Rows, q: NDArray[np.float64], drop_invalid: bool) -> PlaneContacts | None:
    """The plane contacts of the valid contact rows; a plane with fewer than three is an error naming them
    (with ``drop_invalid``, its rows are dropped; None when no plane is left)."""
    kept = rows.of(rows.CONTACT)
    label = rows.value(rows.roles.plane)[kept]
    names, index, counts = np.unique(label, return_inverse=True, return_counts=True)
    line, src = rows.table.line, rows.ctx.src
    for k in np.flatnonzero(counts < 3):
        at = line[kept[index == k]].tolist()
        msg = (
            f"column 'plane': plane {_label(names[k])} has {counts[k]} contact"
            f"{'s' if counts[k] != 1 else ''} (rows {', '.join(map(str, at))}); a plane needs at least 3"
        )
        if not drop_invalid:
            raise DataError(f"{src}: row {at[0]}: {msg}")
        rows.ctx.report.dropped += [{"row": r, "reason": msg} for r in at]
    if drop_invalid and (counts < 3).any():
        enough = counts[index] >= 3
        kept, label = kept[enough], label[enough]
        if not kept.size:
            return None
        names, index = np.unique(label, return_inverse=True)
    rows.ctx.report.used += int(kept.size)
    meta = {"source": src, "rows": line[kept].tolist(), "units_read": dict(rows.ctx.report.units)}
    return PlaneContacts(q=q[kept], plane=index.astype(np.int64), names=tuple(_label(v) for v in names), meta=meta)


def _rules(rows: _Rows) -> None:
    r = rows.roles
    rows.cells(
        [rows.CONTACT],
        (r.position or []) + (r.orientation or []),
        True,
        "column {col!r} holds a value, but a plane contact row (column 'plane' filled) measures no position",
    )


def _build(rows: _Rows, q: NDArray[np.float64], checked: Any, drop_invalid: bool) -> PlaneContacts | None:
    return _contacts(rows, q, drop_invalid) if rows.of(rows.CONTACT).size else None


def _cells(data: PlaneContacts, joints: Any, units: dict[str, float], columns: dict[str, Any]) -> list[dict[str, Any]]:
    bad = [n for n in data.names if not re.fullmatch(r"-?[0-9]+", n)]
    if bad:
        raise DataError(f"plane contacts: plane {bad[0]!r}: a CSV names planes by integers; write a .npz file")
    return [{**joints(qk), "plane": data.names[k]} for qk, k in zip(data.q, data.plane)]


def _to_arrays(data: PlaneContacts) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    return {"plane_q": data.q, "plane_index": data.plane}, {"names": list(data.names), "meta": dict(data.meta)}


def _from_arrays(arrays: dict[str, NDArray[Any]], info: dict[str, Any], meta: dict[str, Any]) -> PlaneContacts:
    names = info.get("names")
    if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise DataError("meta 'planes' has no list of plane 'names'")
    return PlaneContacts(
        q=arrays["plane_q"], plane=arrays["plane_index"], names=tuple(names), meta=info.get("meta", {})
    )


COLUMNS = FileColumns(
    data_type=PlaneContacts,
    block="planes",
    row="plane contact row",
    columns=(Column(name="plane", integer=True),),
    arrays=("plane_q", "plane_index"),
    to_arrays=_to_arrays,
    from_arrays=_from_arrays,
)

CSV = CsvRules(
    key=lambda roles: [] if roles.plane is None else [roles.plane],
    rules=_rules,
    check=lambda rows, q: _contact_rules(rows, q),
    build=_build,
    header=lambda data, columns: ([], ["plane"]),
    cells=_cells,
)
