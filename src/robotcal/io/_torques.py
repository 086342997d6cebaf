"""Torque logs in CSV: a time column, per-joint positions, optional velocities, and torques or currents.

A log is one CSV (or a position file and an effort file, each with its own time column), read by
the bounded table reader of every measurement file. Its columns are, by default, ``time``,
``q_<joint>`` (positions), ``qd_<joint>`` (velocities, optional) and ``tau_<joint>`` (torques) or
``current_<joint>`` (currents), for the model's joint names; each group may be renamed by the
caller. A ``# units: angle=deg`` line (or ``angle_unit=``) gives the angle unit of positions and
velocities; ``time_unit=`` the time column's. How the log's columns relate to the joints (motor-side
positions with reduction ratios, a coupling matrix, drive gains of currents, sign flips, zero
offsets) is a :class:`robotcal.measure.Drive`.

The torque-log columns are not declared in the io column registry (:mod:`robotcal.io._columns`): that
registry describes one row per *pose* with a fixed set of named columns per measurement type, while a
torque log has a column per joint and per quantity, and a time column whose sampling is checked.

Checks, each naming the file, the row (file line) and the column or joint: a missing column; a
non-monotonic time column; a sample time (``sample_time=``) that disagrees with the time column by more
than ``time_tolerance=``; an unevenly sampled log without a sample time; position and effort files of
different lengths or times; currents without drive gains; an all-zero effort (or position) column,
unless its joint is excluded by name (``exclude=``); positions beyond the joint limits.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import ANGLE_UNITS, DataError, Limits
from robotcal.io._table import _listing, _read_table, _Table
from robotcal.measure import SAMPLE_TIME_TOLERANCE, Drive, TorqueLog, check_joint_limits
from robotcal.model import RobotModel

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
"""Units of a time column, in s."""

EFFORTS = ("torque", "current")

_MOTOR_HINT = (
    "; or the log holds motor-side encoder angles (a real drive's log), which need the reduction ratios "
    "(Drive ratios=, and coupling= for a coupled wrist)"
)


def write_torque_log(
    path: str | Path,
    time: NDArray[np.float64],
    position: NDArray[np.float64],
    effort: NDArray[np.float64],
    joint_names: Sequence[str],
    *,
    currents: bool = False,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write a torque log CSV: ``time``, ``q_<joint>``, then ``tau_<joint>`` (or ``current_<joint>``); rad, s.

    ``meta`` is written as one JSON comment line (``# meta: {...}``), for the record; the reader skips it.
    """
    from robotcal.io._files import write_text_atomic

    kind = "current" if currents else "tau"
    head = ["time", *(f"q_{j}" for j in joint_names), *(f"{kind}_{j}" for j in joint_names)]
    lines = ["# robotcal torque log", "# units: angle=rad"]
    if meta:
        lines.append("# meta: " + json.dumps(meta, sort_keys=True, separators=(",", ":")))
    lines.append(",".join(head))
    table = np.column_stack([time, position, effort])
    lines += [",".join(f"{v:.12g}" for v in row) for row in table]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def _columns(table_header: list[str], wanted: list[str], src: str, line: int, what: str) -> list[int]:
    missing = [c for c in wanted if c not in table_header]
    if missing:
        raise DataError(
            f"{src}: line {line}: no {what} column {missing[0]!r} (the header has {_listing(table_header)}); "
            "name the columns with the column options"
        )
    return [table_header.index(c) for c in wanted]


def _read(path: str | Path, groups: dict[str, list[str]], limits: Limits | None) -> _Table:
    """The table of ``path``, its values the columns of each group, in the groups' order."""
    src = str(path)
    index: dict[str, list[int]] = {}

    def choose(header: list[str], line_no: int) -> tuple[list[int], set[int]]:
        for g, names in groups.items():
            index[g] = _columns(header, names, src, line_no, g)
        flat = [i for g in groups for i in index[g]]
        return sorted(set(flat)), set()

    table = _read_table(path, "torque log", choose, limits)
    for r, msg in sorted({**table.cell_errors, **table.count_errors}.items())[:1]:
        raise DataError(f"{src}: row {table.line[r]}: {msg}")
    order = {c: k for k, c in enumerate(table.used)}
    cols = [order[i] for g in groups for i in index[g]]
    return replace(table, vals=table.vals[:, cols])


def _times(t: NDArray[np.float64], line: NDArray[np.int64], src: str, sample_time: float | None, tol: float | None):
    """The log's sample times: the time column checked; evenly spaced at ``sample_time`` when one is given."""
    step = np.diff(t)
    back = np.flatnonzero(step < 0) if sample_time is not None else np.flatnonzero(step <= 0)
    if back.size:
        k = int(back[0]) + 1
        hint = (
            "; if its timestamps jitter, give its nominal sample time (sample_time=) and the jitter (time_tolerance=)"
            if t[k] == t[k - 1]
            else ": a torque log's samples must be in time order"
        )
        raise DataError(
            f"{src}: row {line[k]}: column 'time' is not increasing ({t[k - 1]:.9g} then {t[k]:.9g} s){hint}"
        )
    if sample_time is None:
        dt = float(np.median(step))
        off = np.abs(step - dt) > SAMPLE_TIME_TOLERANCE * dt
        if off.any():
            k = int(np.flatnonzero(off)[0]) + 1
            raise DataError(
                f"{src}: row {line[k]}: column 'time' steps by {step[k - 1]:.6g} s where the median step is "
                f"{dt:.6g} s: the log is not evenly sampled; give its nominal sample time (sample_time=) "
                "and the timestamps' jitter (time_tolerance=)"
            )
        return t - t[0], dt
    if not (np.isfinite(sample_time) and sample_time > 0):
        raise DataError(f"sample_time= must be a positive number of seconds, got {sample_time!r}")
    tol = 0.5 * sample_time if tol is None else float(tol)
    nominal = t[0] + np.arange(len(t)) * sample_time
    late = np.abs(t - nominal) > tol
    if late.any():
        k = int(np.flatnonzero(late)[0])
        raise DataError(
            f"{src}: row {line[k]}: column 'time' is {t[k]:.9g} s where sample_time= {sample_time:g} s puts sample "
            f"{k} at {nominal[k]:.9g} s, off by more than time_tolerance= {tol:g} s: the sample time disagrees with "
            "the time column"
        )
    return nominal - nominal[0], float(sample_time)


@dataclass(frozen=True, kw_only=True)
class _Options:
    """The reading options of :func:`read_torque_log` that shape the values."""

    sample_time: float | None
    time_tolerance: float | None
    time_unit: str
    angle_unit: str | None
    exclude: tuple[str, ...]
    joint_limits: str
    effort: str


def _groups(
    names: tuple[str, ...], effort: str, columns: dict[str, Sequence[str]] | None, exclude: Sequence[str]
) -> dict[str, list[str]]:
    """The column names of each group: the defaults, or those given (one per joint; one time column)."""
    prefix = "tau" if effort == "torque" else "current"
    out = {"time": ["time"], "position": [f"q_{j}" for j in names], "effort": [f"{prefix}_{j}" for j in names]}
    given = dict(columns or {})
    bad = [g for g in given if g not in ("time", "position", "velocity", "effort")]
    if bad:
        raise DataError(f"columns=: unknown group {bad[0]!r}; the groups are time, position, velocity, effort")
    for g, cols in given.items():
        if g == "time" and cols is None:  # no time column: the rows are evenly sampled at sample_time=
            out[g] = []
            continue
        cols = [str(c) for c in ([cols] if isinstance(cols, str) else cols)]
        want = 1 if g == "time" else len(names)
        if len(cols) != want:
            raise DataError(f"columns=: {g} needs {want} column name{'s' if want > 1 else ''}, got {len(cols)}")
        out[g] = cols
    out["effort"] = [c for c, j in zip(out["effort"], names) if j not in exclude]
    return out


def _same_times(a: _Table, b: _Table, src: str, other: str, timed: bool = True) -> None:
    """The position and effort files hold the same samples: as many rows, the same times (if ``timed``)."""
    if len(a.vals) != len(b.vals):
        raise DataError(
            f"{src} has {len(a.vals)} samples and {other} {len(b.vals)}: the position and effort files must "
            "have the same length and sampling"
        )
    if not timed:
        return
    ta, tb = a.vals[:, 0], b.vals[:, 0]
    off = np.abs(ta - tb) > 1e-9 * np.maximum(1.0, np.abs(ta))
    if off.any():
        k = int(np.flatnonzero(off)[0])
        raise DataError(
            f"{other}: row {b.line[k]}: time {tb[k]:.9g} differs from {src} row {a.line[k]} ({ta[k]:.9g}): the "
            "position and effort files must have the same sampling"
        )


def _all_zero(v: NDArray[np.float64], cols: list[str], joints: list[str], src: str, what: str) -> None:
    for j in range(v.shape[1]):
        if not np.any(v[:, j]):
            raise DataError(
                f"{src}: {what} column {cols[j]!r} (joint {joints[j]!r}) is zero in every row: the joint was not "
                f"logged; exclude it by name (exclude=, --exclude {joints[j]})"
            )


def _assemble(
    model: RobotModel, drive: Drive, tables: tuple[_Table, _Table], groups: dict[str, list[str]], srcs, o: _Options
) -> TorqueLog:
    """The TorqueLog of the tables read: times checked, units and the drive applied, zero columns and limits checked."""
    table, etable = tables
    names = model.joint_names
    n = len(names)
    sl = np.cumsum([0, *(len(groups[g]) for g in ("time", "position", "velocity") if g in groups)])
    if groups["time"]:
        t = table.vals[:, 0] * TIME_UNITS[o.time_unit]
        time, dt = _times(t, table.line, srcs[0], o.sample_time, o.time_tolerance)
    else:  # no time column (read_torque_log checked that sample_time is given)
        time, dt = np.arange(len(table.vals)) * float(o.sample_time or 0.0), float(o.sample_time or 0.0)
    A = ANGLE_UNITS[o.angle_unit or table.declared.get("angle", "rad")]
    unit = np.array([A if j.revolute else 1.0 for j in model.independent_joints])
    theta = table.vals[:, sl[1] : sl[2]] * unit
    logged = [k for k, j in enumerate(names) if j not in o.exclude]
    _all_zero(
        theta[:, logged], [groups["position"][k] for k in logged], [names[k] for k in logged], srcs[0], "position"
    )
    e = np.full((len(time), n), np.nan)
    e[:, logged] = etable.vals[:, -len(logged) :] if logged else e[:, logged]
    _all_zero(e[:, logged], groups["effort"], [names[k] for k in logged], srcs[1], o.effort)
    q, tau = drive.from_log(theta, e)
    qd = None
    if "velocity" in groups:
        qd = np.linalg.solve(drive.transmission, (table.vals[:, sl[2] : sl[3]] * unit).T).T
    try:
        check_joint_limits(
            q, model, joint_limits=o.joint_limits, rows=table.line.tolist(), columns=groups["position"], source=srcs[0]
        )
    except DataError as e:
        raise DataError(str(e) + _MOTOR_HINT if np.all(drive.ratios == 1) else str(e)) from None
    excluded = tuple(j for k, j in enumerate(names) if np.isnan(tau[:, k]).any())
    meta = {
        "source": srcs[0] if srcs[0] == srcs[1] else list(srcs),
        "effort": o.effort,
        "drive": drive.to_dict(),
        "sample_time_s": dt,
        "time": _time_source(bool(groups["time"]), o.sample_time),
        "excluded": list(excluded),
    }
    return TorqueLog(time, q, tau, names, qd=qd, excluded=excluded, meta=meta)


def _check_untimed(path: str | Path, sample_time: float | None, time_tolerance: float | None) -> None:
    """A log without a time column needs its nominal sample time, and has no timestamps to jitter."""
    if not (sample_time is not None and np.isfinite(sample_time) and sample_time > 0):
        raise DataError(
            f"{path}: the log has no time column, so its rows need a nominal sample time: give sample_time= (s), "
            f"got {sample_time!r}"
        )
    if time_tolerance is not None:
        raise DataError(
            f"{path}: time_tolerance= bounds the jitter of a time column, and the log has none: leave it out"
        )


def _time_source(timed: bool, sample_time: float | None) -> str:
    """How the log's times were made, for its meta."""
    if not timed:
        return "rows at the nominal sample time (sample_time=): the log has no time column"
    return "nominal (sample_time=), the time column checked" if sample_time else "the time column"


def _check_options(
    path: str | Path,
    model: RobotModel,
    drive: Drive | None,
    effort: str,
    exclude: Sequence[str],
    time_unit: str,
    angle_unit: str | None,
) -> Drive:
    """The drive of the reading (joint-side by default), the options checked."""
    names = model.joint_names
    if effort not in EFFORTS:
        raise DataError(f"effort= must be one of {', '.join(EFFORTS)}, got {effort!r}")
    unknown = [j for j in exclude if j not in names]
    if unknown:
        raise DataError(f"exclude=: {unknown[0]!r} is not a joint of {model.name!r} (joints: {', '.join(names)})")
    if set(exclude) >= set(names):
        raise DataError("exclude= names every joint: a torque log needs some joint's efforts")
    drive = drive or Drive.of(names)
    if tuple(drive.joint_names) != tuple(names):
        raise DataError(f"the drive's joints {list(drive.joint_names)} are not the model's {list(names)}")
    if effort == "current" and drive.gains is None:
        raise DataError(
            f"{path}: the efforts are currents but no drive gains were given (N m per A, one per joint: gains=); "
            "a current cannot be turned into a torque without them"
        )
    if time_unit not in TIME_UNITS:
        raise DataError(f"time_unit= must be one of {', '.join(TIME_UNITS)}, got {time_unit!r}")
    if angle_unit is not None and angle_unit not in ANGLE_UNITS:
        raise DataError(f"angle_unit= must be one of {', '.join(ANGLE_UNITS)}, got {angle_unit!r}")
    return drive


def _tables(path: str | Path, effort_path: str | Path | None, g: dict[str, list[str]], limits: Limits | None):
    """The position and effort tables (one table twice without ``effort_path``) and their sources."""
    pos: dict[str, list[str]] = {k: g[k] for k in ("time", "position", "velocity") if k in g}
    if effort_path is None:
        table = _read(path, {**pos, "effort": g["effort"]}, limits)
        return (table, table), (str(path), str(path))
    tables = (_read(path, pos, limits), _read(effort_path, {"time": g["time"], "effort": g["effort"]}, limits))
    srcs = (str(path), str(effort_path))
    _same_times(*tables, *srcs, timed=bool(g["time"]))
    return tables, srcs


def read_torque_log(
    path: str | Path,
    model: RobotModel,
    *,
    drive: Drive | None = None,
    effort: str = "torque",
    effort_path: str | Path | None = None,
    sample_time: float | None = None,
    time_tolerance: float | None = None,
    exclude: Sequence[str] = (),
    time_unit: str = "s",
    angle_unit: str | None = None,
    columns: dict[str, Sequence[str]] | None = None,
    joint_limits: str = "strict",
    limits: Limits | None = None,
) -> TorqueLog:
    """A torque log of ``model`` from CSV: joint positions and torques, SI, model zero (see the module).

    Parameters
    ----------
    path, model : str or Path, RobotModel
        The log (with ``effort_path``, its positions only); the model names the default columns.
    drive : Drive, optional
        Ratios, coupling, gains, signs and offsets; default: joint-side positions and torques.
    effort : {"torque", "current"}
        What the effort columns hold (N m; A, which need ``drive.gains``).
    effort_path : str or Path, optional
        A separate file of efforts with its own time column, which must match the positions'.
    sample_time : float, optional
        The nominal sample time, s: the time column is then checked against it (within
        ``time_tolerance``, s, default half a sample) and the even times are used.
    exclude : sequence of str
        Joints whose efforts are not logged: their columns are not read, their torques NaN (and
        those of the joints coupled to them).
    time_unit, angle_unit : str, optional
        s, ms or us; rad or deg (of positions and velocities; default: the ``# units:`` line, else rad).
    columns : dict, optional
        Column names per group ``"time"`` (one), ``"position"``, ``"velocity"``, ``"effort"`` (one per
        joint, excluded ones included); default ``time``, ``q_<joint>``, no velocities, ``tau_<joint>``
        or ``current_<joint>``. ``"time": None``: the log has no time column, its rows are evenly
        sampled at ``sample_time`` (which is then needed), and ``effort_path``'s rows are paired by
        order (the files must have as many rows).
    joint_limits : {"strict", "warn", "ignore"}
        As for :func:`robotcal.io.read_csv`.

    Raises
    ------
    DataError
        Naming the file, the row and the column or joint (the module lists the checks).
    """
    drive = _check_options(path, model, drive, effort, exclude, time_unit, angle_unit)
    g = _groups(model.joint_names, effort, columns, exclude)
    if not g["time"]:
        _check_untimed(path, sample_time, time_tolerance)
    tables, srcs = _tables(path, effort_path, g, limits)
    opts = _Options(sample_time=sample_time, time_tolerance=time_tolerance, time_unit=time_unit, angle_unit=angle_unit, exclude=tuple(exclude), joint_limits=joint_limits, effort=effort)  # fmt: skip
    return _assemble(model, drive, tables, g, srcs, opts)


def write_trajectory(
    path: str | Path,
    time: NDArray[np.float64],
    q: NDArray[np.float64],
    qd: NDArray[np.float64],
    qdd: NDArray[np.float64],
    joint_names: Sequence[str],
    *,
    trajectory: dict[str, Any],
    comment: str = "",
) -> Path:
    """Write a sampled trajectory CSV: ``time``, ``q_<joint>``, ``qd_<joint>``, ``qdd_<joint>``; rad, s.

    ``trajectory`` (its ``to_dict()``: for a Fourier series, its coefficients) is written as the
    comment line ``# trajectory: {...}``, which :func:`read_trajectory_header` reads back exactly.
    """
    from robotcal.io._files import write_text_atomic

    head = ["time", *(f"{p}_{j}" for p in ("q", "qd", "qdd") for j in joint_names)]
    lines = ([f"# {comment}"] if comment else []) + [
        "# units: angle=rad",
        "# trajectory: " + json.dumps(trajectory, sort_keys=True, separators=(",", ":")),
        ",".join(head),
    ]
    lines += [",".join(f"{v:.12g}" for v in row) for row in np.column_stack([time, q, qd, qdd])]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def read_trajectory_header(path: str | Path, limits: Limits | None = None) -> dict[str, Any]:
    """The ``# trajectory: {...}`` comment of a trajectory CSV (:func:`write_trajectory`), as a dict.

    Raises
    ------
    DataError
        If the file has no such line before its header, or the line is not a JSON mapping.
    """
    from robotcal.core import current_limits, open_regular

    lim = current_limits(limits)
    src = str(path)
    with open_regular(path, "trajectory file", lim.max_data_bytes, error=DataError, limit_name="max_data_bytes") as f:
        for line_no, raw in enumerate(f, start=1):
            if len(raw) > lim.max_line_bytes:
                raise DataError(f"{src}: line {line_no}: longer than the limit of {lim.max_line_bytes} bytes")
            line = raw.decode("utf-8", errors="replace").strip()
            if not line.startswith("#"):
                break
            if line.startswith("# trajectory:"):
                try:
                    d = json.loads(line[len("# trajectory:") :])
                except ValueError as e:
                    raise DataError(f"{src}: line {line_no}: the trajectory is not valid JSON ({e})") from None
                if not isinstance(d, dict):
                    raise DataError(f"{src}: line {line_no}: the trajectory is not a mapping")
                return d
    raise DataError(f"{src}: no '# trajectory:' line before the header: not a trajectory of robotcal excite")
