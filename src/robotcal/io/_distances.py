"""The file columns of ball-bar distances: :class:`~robotcal.measure._sets.DistanceData`.

CSV: a row with a ``distance`` (or ``distance_change``, for a bar of unknown length) holds only
``pose_a, pose_b``, the integer ids of two pose rows (given in ``pose``), and the distance between
the tool points at those poses. Native: ``distance_q``, ``distance_pairs``, ``distance_length``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError
from robotcal.io._columns import Column, CsvRules, FileColumns
from robotcal.io._mixed import _Rows
from robotcal.io._roles import _CHANGE, _PAIR
from robotcal.io._table import _integral, _label
from robotcal.measure import DistanceData, check_position_scale


def _pose_ids(rows: _Rows) -> dict[float, int]:
    """The pose ids of the pose rows: integers, each given once. Returns id -> row."""
    assert rows.roles.pose is not None
    pose_rows = np.flatnonzero(np.isin(rows.kind, [*rows.pose_kinds, rows.BARE]))
    pose_rows = pose_rows[~rows.table.empty[pose_rows, rows.col[rows.roles.pose]]]
    ids = rows.value(rows.roles.pose)[pose_rows]
    whole = _integral(ids)
    rows.refuse(pose_rows[~whole], [f"column 'pose': {_label(v)} is not a pose id (an integer)" for v in ids[~whole]])
    pose_rows, ids = pose_rows[whole], ids[whole]
    _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    again = first[inverse] != np.arange(len(ids))
    line = rows.table.line
    rows.refuse(
        pose_rows[again],
        [
            f"column 'pose': pose {_label(v)} is given again (row {line[pose_rows[first[i]]]})"
            for v, i in zip(ids[again], inverse[again])
        ],
    )
    return {float(ids[k]): int(pose_rows[k]) for k in first}


def _distance_rules(rows: _Rows, ids: dict[float, int]) -> NDArray[np.int64]:
    """Each distance row names two valid, different poses and a positive length (any change of length in a
    ``distance_change`` column); a bare pose that no valid distance names is refused. Returns the pose rows
    (M, 2) of every row (-1 where not a valid distance)."""
    assert rows.roles.pair is not None
    a_col, b_col, d_col = rows.roles.pair
    line = rows.table.line
    ends = np.full((len(line), 2), -1, dtype=np.int64)
    for r in rows.of(rows.DISTANCE):  # one row at a time: a distance file holds a few hundred pairs
        named = []
        for c in (a_col, b_col):
            v = float(rows.table.vals[r, rows.col[c]])
            name = rows.ctx.header[c]
            if not _integral(np.array([v]))[0]:
                rows.refuse([r], f"column {name!r}: {_label(v)} is not a pose id (an integer)")
            elif v not in ids:
                rows.refuse([r], f"column {name!r}: pose {_label(v)} does not exist (no row has it in column 'pose')")
            elif ids[v] in rows.reason:
                rows.consequent.setdefault(int(r), f"column {name!r}: pose {_label(v)} (row {line[ids[v]]}) is refused")
            named.append(v)
        if r in rows.reason or r in rows.consequent:
            continue
        if named[0] == named[1]:
            rows.refuse([r], f"column 'pose_b': pose {_label(named[1])} is joined to itself")
            continue
        d = float(rows.table.vals[r, rows.col[d_col]])
        if rows.roles.length_known and not d > 0:  # a change from an unknown bar length may be <= 0
            rows.refuse([r], f"column 'distance': {d:g} is not a positive length")
            continue
        ends[r] = ids[named[0]], ids[named[1]]
    named_rows = set(ends[ends[:, 0] >= 0].ravel().tolist())
    named_ids = set(rows.value(a_col)[rows.kind == rows.DISTANCE]) | set(rows.value(b_col)[rows.kind == rows.DISTANCE])
    for r in rows.of(rows.BARE):
        if int(r) not in named_rows:
            v = float(rows.value(rows.roles.pose)[r])
            if v in named_ids:  # named by refused distance rows only: theirs is the error
                rows.consequent[int(r)] = f"column 'pose': pose {_label(v)} is named by refused distance rows only"
            elif rows.reason:  # a refused row (a mistyped pose id, an empty cell) may be the one that named it
                rows.consequent[int(r)] = f"column 'pose': pose {_label(v)} is named by no valid distance row"
            else:
                rows.refuse(
                    [r], f"column 'pose': pose {_label(v)} is named by no distance row, and nothing else is measured"
                )
    return ends


def _distances(rows: _Rows, q: NDArray[np.float64], ends: NDArray[np.int64]) -> DistanceData:
    """The distances of the valid distance rows, between the poses they name (in file order)."""
    assert rows.roles.pair is not None
    kept = np.flatnonzero(ends[:, 0] >= 0)
    pose_rows, pairs = np.unique(ends[kept], return_inverse=True)
    length = rows.value(rows.roles.pair[2])[kept] * rows.ctx.L
    src, line = rows.ctx.src, rows.table.line
    what = f"the values of column {rows.table.header[rows.roles.pair[2]]!r}"
    check_position_scale(length, source=src, length_unit=rows.ctx.lu, max_position=rows.ctx.max_position, what=what)
    rows.ctx.report.used += int(kept.size + (rows.kind[pose_rows] == rows.BARE).sum())
    meta = {
        "source": src,
        "rows": line[kept].tolist(),
        "pose_rows": line[pose_rows].tolist(),
        "pose_ids": [_label(float(v)) for v in rows.value(rows.roles.pose)[pose_rows]],
        "units_read": dict(rows.ctx.report.units),
    }
    pairs = pairs.reshape(-1, 2).astype(np.int64)
    return DistanceData(q=q[pose_rows], pairs=pairs, length=length, length_known=rows.roles.length_known, meta=meta)


def _rules(rows: _Rows) -> None:
    """A distance row holds only pose_a, pose_b and the distance; a pose row none of them."""
    r, D = rows.roles, rows.DISTANCE
    declared = [i for cols in r.declared.values() for i in cols.values()]
    others = r.joints + (r.position or []) + (r.orientation or []) + (r.time or []) + [r.pose, r.plane] + declared
    pair = r.pair or []
    dname = rows.ctx.header[pair[2]] if pair else _PAIR[2]
    rows.cells(
        [D],
        [c for c in others if c is not None],
        True,
        f"column {{col!r}} holds a value, but a distance row (column {dname!r} filled) holds only pose_a, pose_b "
        f"and {dname}",
    )
    rows.cells([D], pair[:2], False, "column {col!r} is empty; a distance row names two poses")
    poses = [*rows.pose_kinds, rows.BARE]
    rows.cells(poses, pair[:2], True, f"column {{col!r}} holds a value, but column {dname!r} is empty")


def _build(rows: _Rows, q: NDArray[np.float64], ends: Any, drop_invalid: bool) -> DistanceData | None:
    return _distances(rows, q, ends) if (ends[:, 0] >= 0).any() else None


def _header(data: DistanceData, columns: dict[str, Any]) -> tuple[list[str], list[str]]:
    return ["pose"], [*_PAIR[:2], _PAIR[2] if data.length_known else _CHANGE]


def _cells(data: DistanceData, joints: Any, units: dict[str, float], columns: dict[str, Any]) -> list[dict[str, Any]]:
    dname = _header(data, columns)[1][2]  # changes from an unknown bar length: distance_change
    out = [{"pose": str(k + 1), **joints(qk)} for k, qk in enumerate(data.q)]
    out += [
        {"pose_a": str(a + 1), "pose_b": str(b + 1), dname: v}
        for (a, b), v in zip(data.pairs, data.length / units["length"])
    ]
    return out


def _to_arrays(data: DistanceData) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    arrays = {"distance_q": data.q, "distance_pairs": data.pairs, "distance_length": data.length}
    return arrays, {"length_known": data.length_known, "meta": dict(data.meta)}


def _from_arrays(arrays: dict[str, NDArray[Any]], info: dict[str, Any], meta: dict[str, Any]) -> DistanceData:
    known = info.get("length_known", True)
    if not isinstance(known, bool):
        raise DataError("meta 'distances' 'length_known' is not true or false")
    q, pairs, length = arrays["distance_q"], arrays["distance_pairs"], arrays["distance_length"]
    return DistanceData(q=q, pairs=pairs, length=length, length_known=known, meta=info.get("meta", {}))


COLUMNS = FileColumns(
    data_type=DistanceData,
    block="distances",
    row="distance row",
    columns=(
        Column(name="pose", integer=True),
        Column(name="pose_a", integer=True),
        Column(name="pose_b", integer=True),
        Column(name="distance", unit="length"),
        Column(name="distance_change", unit="length"),
    ),
    arrays=("distance_q", "distance_pairs", "distance_length"),
    to_arrays=_to_arrays,
    from_arrays=_from_arrays,
)

CSV = CsvRules(
    key=lambda roles: list(roles.pair[2:]) if roles.pair else [],
    rules=_rules,
    check=lambda rows, q: _distance_rules(rows, _pose_ids(rows)),
    build=_build,
    header=_header,
    cells=_cells,
    poses=False,
)
