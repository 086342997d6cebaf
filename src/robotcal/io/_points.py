"""The file columns of points (and poses): :class:`~robotcal.measure._measurements.Measurements`.

CSV: the joint values, ``x, y, z`` (or ``x1, y1, z1, x2, ...`` for several markers, or the names
given), optionally ``qw, qx, qy, qz`` or ``roll, pitch, yaw``, ``t`` or ``time`` and the per-pose
covariate ``temperature`` (units ``# units: temperature=degC time=min``; K and s by default, SI
inside; a gap in a covariate column is an error naming the row and the column). Native: ``q``,
``position`` and the optional ``time``, ``command``, ``orientation``, ``marker`` and
``covariate_<name>`` arrays, with the points' meta as the file's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError, covariate_to_si
from robotcal.io._columns import Column, CsvRules, FileColumns
from robotcal.io._mixed import _Rows
from robotcal.io._roles import _Ctx, _limit_check, _Roles
from robotcal.io._table import _same_rows, _subtable, _Table
from robotcal.measure import Measurements, check_angle_scale, check_position_scale


def _markers_seen(
    table: _Table, roles: _Roles, pu: list[int], ok: NDArray[np.bool_], reason: dict[int, str]
) -> NDArray[np.bool_]:
    """Which markers (N, markers) each row saw; a row with a marker's coordinates in part, or none at
    all, gets its reason (and ``ok`` is cleared for it)."""
    N, n_markers = len(table.line), len(pu) // 3
    assert roles.position is not None
    E = table.empty[:, pu].reshape(N, n_markers, 3)
    seen = ~np.all(E, axis=2)  # (N, markers)
    partial = seen & np.any(E, axis=2)
    for r in np.flatnonzero(ok & partial.any(axis=1)).tolist():
        m = int(np.argmax(partial[r]))
        c = int(np.argmax(E[r, m]))
        reason[int(r)] = (
            f"column {table.header[roles.position[3 * m + c]]!r} is empty but the marker's other coordinates are not"
        )
    ok &= ~partial.any(axis=1)
    for r in np.flatnonzero(ok & ~seen.any(axis=1)).tolist():
        reason[int(r)] = "no marker position in this row"
    return seen


def _point_rows(
    table: _Table, roles: _Roles, ctx: _Ctx, *, check_limits: bool
) -> tuple[dict[int, str], dict[str, Any]]:
    """Every check of the point rows at once; a row's reason is the first check it fails, in this order.

    Returns the reasons (row index: message) and what :func:`_point_data` builds from.
    """
    header, line, vals = table.header, table.line, table.vals
    col = {i: u for u, i in enumerate(table.used)}
    assert roles.position is not None
    ju, pu = [col[i] for i in roles.joints], [col[i] for i in roles.position]
    ou = [col[i] for i in roles.orientation or []]
    N = len(line)
    reason: dict[int, str] = dict(table.count_errors)
    ok = np.ones(N, dtype=bool)
    ok[list(reason)] = False
    seen = _markers_seen(table, roles, pu, ok, reason)
    ok &= seen.any(axis=1)
    for name, i in roles.covariates.items():  # a gap in a covariate: never a pose without its temperature
        for r in np.flatnonzero(ok & table.empty[:, col[i]]).tolist():
            reason[r] = f"column {header[i]!r} is empty: every pose needs its {name} (a gap in the covariate)"
            ok[r] = False
    for r, msg in table.cell_errors.items():
        if ok[r]:
            reason[r] = msg
            ok[r] = False
    q = vals[:, ju] * ctx.q_scale()
    if check_limits:  # the one joint-limit check (robotcal.measure._limits), on the rows that passed so far
        cand = np.flatnonzero(ok)
        lc = _limit_check(q[cand], line[cand], roles, ctx)
        for r, d in zip(cand[~lc.keep], lc.dropped):
            reason[int(r)] = d["reason"]
        ok[cand[~lc.keep]] = False
        ctx.report.add_limit_check(lc)
    quat_ok = np.ones(N, dtype=bool)
    if len(ou) == 4:
        norm = np.linalg.norm(np.where(ok[:, None], vals[:, ou], 1.0), axis=1)
        quat_ok = np.abs(norm - 1.0) <= 1e-3
    # A repeated pose: the same joint values as an earlier row that passed every other check.
    cand = np.flatnonzero(ok)
    group = _same_rows(q[cand])
    first_kept = np.full(group.max() + 1 if group.size else 0, len(cand))
    good = quat_ok[cand]
    np.minimum.at(first_kept, group[good], np.flatnonzero(good))
    dup = first_kept[group] < np.arange(len(cand))
    for k in np.flatnonzero(dup):
        reason[int(cand[k])] = f"the joint values repeat row {line[cand[first_kept[group[k]]]]} (a duplicated pose)"
    for k in np.flatnonzero(~dup & ~good):
        r = int(cand[k])
        names = ", ".join(header[i] for i in roles.orientation or [])
        reason[r] = f"columns {names!r}: quaternion norm {np.linalg.norm(vals[r, ou]):.6g} is not 1"
    ok[cand[dup | ~good]] = False
    return reason, {"ok": ok, "q": q, "seen": seen, "quaternion": cand[~dup & ~good]}


def _point_data(
    table: _Table, roles: _Roles, ctx: _Ctx, state: dict[str, Any], *, scale_checks: bool = True
) -> Measurements | None:
    """The :class:`Measurements` of the rows that passed :func:`_point_rows` (None when none did); the unit
    checks of whole columns are a streamed file's to make at its end (``scale_checks=False``)."""
    header, line, vals, report, src = table.header, table.line, table.vals, ctx.report, ctx.src
    col = {i: u for u, i in enumerate(table.used)}
    assert roles.position is not None
    pu, ou = [col[i] for i in roles.position], [col[i] for i in roles.orientation or []]
    n_markers, N = len(pu) // 3, len(line)
    kept = np.flatnonzero(state["ok"])
    if not kept.size:
        return None
    sk = state["seen"][kept]
    miss_r, miss_m = np.nonzero(~sk)
    report.missing_markers += [{"row": int(line[kept[r]]), "marker": int(m) + 1} for r, m in zip(miss_r, miss_m)]
    rr, mm = np.nonzero(sk)  # row-major: a row's markers together, in order
    rows_of = kept[rr]
    Q = state["q"][rows_of]
    P = vals[:, pu].reshape(N, n_markers, 3)[rows_of, mm] * ctx.L
    if scale_checks:
        check_position_scale(P, source=src, length_unit=ctx.lu, max_position=ctx.max_position)
        check_angle_scale(Q, ctx.model, columns=[header[i] for i in roles.joints], source=src, angle_unit=ctx.au)
    orient = None
    if ou:
        from scipy.spatial.transform import Rotation  # imported here: slow to import, and only orientations need it

        o = vals[rows_of][:, ou]
        if len(ou) == 4:
            orient = Rotation.from_quat(o[:, [1, 2, 3, 0]] / np.linalg.norm(o, axis=1, keepdims=True)).as_matrix()
        else:  # URDF roll, pitch, yaw: Rz(yaw) Ry(pitch) Rx(roll)
            orient = Rotation.from_euler("ZYX", o[:, ::-1] * ctx.A).as_matrix()
    report.used += int(kept.size)
    meta = {"source": src, "rows": line[rows_of].tolist(), "units_read": dict(report.units), "markers": n_markers}
    cov = {
        name: vals[rows_of, col[i]] for name, i in [*(("time", t) for t in roles.time or []), *roles.covariates.items()]
    }
    marker = mm.astype(np.int64) if n_markers > 1 else None
    covariates = _si(cov, ctx, check=scale_checks)
    return Measurements(q=Q, position=P, meta=meta, orientation=orient, marker=marker, covariates=covariates)


def _si(cov: dict[str, NDArray[np.float64]], ctx: _Ctx, *, check: bool = True) -> dict[str, NDArray[np.float64]]:
    """The covariates in SI (K, s) from the file's declared units; a temperature read in K by default that
    cannot be one (below 100 K) is taken for degrees Celsius written without their unit, and refused
    (:func:`check_kelvin`; a stream checks the whole column at its end, ``check=False``)."""
    out = {}
    for name, v in cov.items():
        unit = ctx.covariate_units.get(name)
        if check and name == "temperature" and len(v):
            check_kelvin(float(np.min(v)), unit, ctx.src)
        out[name] = covariate_to_si(name, v, unit or ("K" if name == "temperature" else "s"))
    return out


def check_kelvin(lowest: float, unit: str | None, src: str) -> None:
    """Refuse a temperature column read in K by default (``unit`` None) whose ``lowest`` value is below 100 K."""
    if unit is None and lowest < 100.0:
        raise DataError(
            f"{src}: column 'temperature' holds {lowest:g}, read in K (the default): "
            "declare the unit with a line '# units: temperature=degC' (or K)"
        )


# --------------------------------------------------------------------------- in a mixed file, and written


def _rules(rows: _Rows) -> None:
    r = rows.roles
    cols = (r.orientation or []) + (r.time or []) + list(r.covariates.values())
    rows.cells([rows.POINT], cols, False, "column {col!r} is empty")


def _check(rows: _Rows, q: NDArray[np.float64]) -> tuple[NDArray[np.int64], dict[str, Any]] | None:
    """The point rows' checks (:func:`_point_rows`; the joint limits are checked for every pose row)."""
    points = rows.of(rows.POINT)
    if not points.size:
        return None
    found, state = _point_rows(_subtable(rows.table, points), rows.roles, rows.ctx, check_limits=False)
    rows.refuse(points[sorted(found)], [found[k] for k in sorted(found)])
    return points, state


def _build(rows: _Rows, q: NDArray[np.float64], checked: Any, drop_invalid: bool) -> Measurements | None:
    if checked is None:
        return None
    points, state = checked
    return _point_data(_subtable(rows.table, points), rows.roles, rows.ctx, state)


def _header(data: Measurements, columns: dict[str, Any]) -> tuple[list[str], list[str]]:
    return [], [*columns.get("position", ["x", "y", "z"]), *data.covariate_values]


def _cells(data: Measurements, joints: Any, units: dict[str, float], columns: dict[str, Any]) -> list[dict[str, Any]]:
    x, y, z = _header(data, columns)[1][:3]
    rows = [{**joints(qk), x: pk[0], y: pk[1], z: pk[2]} for qk, pk in zip(data.q, data.position / units["length"])]
    for name, v in data.covariate_values.items():  # SI (s, K): the writer declares time=s temperature=K
        for row, value in zip(rows, v.tolist()):
            row[name] = value
    return rows


_OPTIONAL = ("time", "command", "orientation", "marker")


COVARIATE_ARRAY = "covariate_"
"""Prefix of a covariate's native array (``covariate_temperature``, K)."""


def _to_arrays(data: Measurements) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    arrays = {"q": data.q, "position": data.position}
    arrays.update({name: getattr(data, name) for name in _OPTIONAL if getattr(data, name) is not None})
    arrays.update({COVARIATE_ARRAY + k: v for k, v in data.covariates.items()})
    return arrays, dict(data.meta)


def _from_arrays(arrays: dict[str, NDArray[Any]], info: dict[str, Any], meta: dict[str, Any]) -> Measurements:
    optional: dict[str, Any] = {name: arrays.get(name) for name in _OPTIONAL}
    cov = {k[len(COVARIATE_ARRAY) :]: v for k, v in arrays.items() if k.startswith(COVARIATE_ARRAY)}
    return Measurements(q=arrays["q"], position=arrays["position"], meta=meta, covariates=cov, **optional)


COLUMNS = FileColumns(
    data_type=Measurements,
    block="points",
    row="point row",
    columns=(
        *(Column(name=c, unit="length") for c in "xyz"),
        *(Column(name=c, required=False) for c in ("qw", "qx", "qy", "qz")),
        *(Column(name=c, unit="angle", required=False) for c in ("roll", "pitch", "yaw")),
        *(Column(name=c, required=False) for c in ("t", "time", "temperature")),
    ),
    arrays=("q", "position"),
    optional_arrays=_OPTIONAL,
    to_arrays=_to_arrays,
    from_arrays=_from_arrays,
    file_meta=True,
)
"""Points: their columns (the names found by default; ``position=`` and ``orientation=`` may name others)."""

CSV = CsvRules(
    key=lambda roles: list(roles.position or []),
    rules=_rules,
    check=_check,
    build=_build,
    header=_header,
    cells=_cells,
)
