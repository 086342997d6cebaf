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

Other columns are ignored. Units are converted to SI at the edge; without a declaration SI is
assumed and the scale checks still apply: positions beyond ``max_position`` (20 m) look like
millimetres, and revolute joint values several beyond 2 pi and all within +-360 look like
degrees; both are errors with a hint. Joint values are checked against the limits by
:mod:`robotcal.limits`: by default a value beyond its limit by at most 1 mrad (revolute) or
0.5 mm (prismatic) is accepted and listed in ``ReadReport.warnings``, and one further out is an
error (``joint_limits="strict"`` refuses any, ``"ignore"`` checks none).

Every problem names the file, the row (the line in the file) and the column: an empty file, a
missing column, a wrong number of cells, a non-numeric or non-finite cell, a joint value
outside its limits, a pose that repeats an earlier one, a quaternion that is not of unit norm.
With ``drop_invalid=True`` the offending rows are dropped instead, and listed in the returned
:class:`ReadReport`; nothing is dropped silently.

Native format
-------------
``.npz`` (numpy, no pickles) with the arrays of a :class:`~robotcal.measurements.Measurements`
in SI and a JSON ``meta`` entry: format name and version, robot, units, device, date, noise,
joint names. :func:`write_native` writes it (atomically), :func:`read_measurements` reads both.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from robotcal.errors import DataError
from robotcal.files import write_npz_atomic
from robotcal.limits import MAX_POSITION_M, check_angle_scale, check_joint_limits, check_position_scale
from robotcal.measurements import Measurements
from robotcal.robot import RobotModel
from robotcal.transforms import rpy_to_matrix

LENGTH_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
NATIVE_FORMAT = "robotcal-measurements"
NATIVE_VERSION = 1


@dataclass
class ReadReport:
    """What a reader did with a file.

    Attributes
    ----------
    path : str
    rows : int
        Data rows in the file.
    used : int
        Poses returned.
    dropped : list of dict
        Rows dropped with ``drop_invalid`` (``row`` is the line in the file, ``reason`` why).
    missing_markers : list of dict
        Markers not seen (empty cells): ``row`` and ``marker`` (1-based).
    joint_limits : dict
        How the joint values were checked (``mode``, ``tolerance``) and the values accepted
        beyond a limit within the tolerance (``beyond``), see :mod:`robotcal.limits`.
    warnings : list of str
        What the reader accepted but the user should know (values beyond a limit).
    units : dict
        The units the file was read in.
    columns : dict
        Which columns held the joints, the position and the orientation.
    """

    path: str
    rows: int = 0
    used: int = 0
    dropped: list[dict[str, Any]] = field(default_factory=list)
    units: dict[str, str] = field(default_factory=dict)
    columns: dict[str, list[str]] = field(default_factory=dict)
    missing_markers: list[dict[str, int]] = field(default_factory=list)
    joint_limits: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "rows": self.rows, "used": self.used, "dropped": list(self.dropped),
                "units": dict(self.units), "columns": {k: list(v) for k, v in self.columns.items()},
                "missing_markers": list(self.missing_markers), "joint_limits": dict(self.joint_limits),
                "warnings": list(self.warnings)}

    def add_limit_check(self, check: Any) -> None:
        """Record a :class:`robotcal.limits.LimitCheck`: its mode, accepted values and warning."""
        self.joint_limits = check.to_dict()
        self.dropped += check.dropped
        if check.warning:
            self.warnings.append(check.warning)


def _units_line(text: str, path: str, line_no: int) -> dict[str, str]:
    out = {}
    for key, val in re.findall(r"(length|angle)\s*[=:]\s*([A-Za-z]+)", text):
        table = LENGTH_UNITS if key == "length" else ANGLE_UNITS
        if val not in table:
            raise DataError(f"{path}: line {line_no}: unknown {key} unit {val!r}; use one of {', '.join(table)}")
        out[key] = val
    if not out:
        raise DataError(f"{path}: line {line_no}: a units line needs length=m|mm|cm and/or angle=rad|deg")
    return out


def _resolve_unit(kind: str, declared: str | None, given: str | None, path: str) -> str:
    table = LENGTH_UNITS if kind == "length" else ANGLE_UNITS
    if given is not None and given not in table:
        raise DataError(f"unknown {kind} unit {given!r}; use one of {', '.join(table)}")
    if declared and given and declared != given:
        raise DataError(f"{path}: the file declares {kind} unit {declared!r} but {given!r} was given")
    return given or declared or ("m" if kind == "length" else "rad")


def _pick(header: list[str], names: Sequence[str] | None, defaults: list[list[str]], what: str, path: str,
          optional: bool = False) -> list[int] | None:
    where = {h: i for i, h in enumerate(header)}
    if names is not None:
        missing = [n for n in names if n not in where]
        if missing:
            raise DataError(f"{path}: no column {missing[0]!r} for the {what} (columns: {', '.join(header)})")
        return [where[n] for n in names]
    for cand in defaults:
        if all(c in where for c in cand):
            return [where[c] for c in cand]
    if optional:
        return None
    want = " or ".join(",".join(c) for c in defaults)
    raise DataError(f"{path}: no {what} columns; expected {want} (columns: {', '.join(header)}); name them with the column options")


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
) -> tuple[Measurements, ReadReport]:
    """Read a CSV measurement file (see the module docstring).

    Parameters
    ----------
    path : str or Path
    model : RobotModel
        The robot measured: its joint names, count, types and limits check the file.
    joints, position, orientation : sequence of str, optional
        Column names to use instead of the defaults (n, 3, and 4 for a quaternion w, x, y, z
        or 3 for roll, pitch, yaw).
    length_unit, angle_unit : str, optional
        Units of the file; must agree with a ``# units:`` line when both are present.
    drop_invalid : bool
        Drop and report bad rows instead of failing on the first.
    joint_limits : {"warn", "strict", "ignore"}
        Joint values beyond a limit: ``warn`` accepts and lists those within a tolerance of
        the joint type and refuses the rest, ``strict`` refuses any, ``ignore`` does not check
        (see :mod:`robotcal.limits`).
    max_position : float
        Positions beyond this, m, are taken for a unit mistake (default 20 m).

    Returns
    -------
    Measurements
        In SI units.
    ReadReport

    Raises
    ------
    DataError
        Naming the file, the row (line) and the column.
    """
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{src}: no such measurement file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DataError(f"{src}: cannot read it ({e})") from None
    declared: dict[str, str] = {}
    header: list[str] | None = None
    rows: list[tuple[int, list[str]]] = []
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            if re.match(r"#\s*units\s*:", line):
                declared.update(_units_line(line, src, line_no))
            continue
        cells = next(csv.reader(io.StringIO(line), skipinitialspace=True))
        cells = [c.strip() for c in cells]
        if header is None:
            header = cells
            dup = sorted({h for h in header if header.count(h) > 1})
            if dup:
                raise DataError(f"{src}: line {line_no}: column {dup[0]!r} appears twice in the header")
        else:
            rows.append((line_no, cells))
    if header is None:
        raise DataError(f"{src}: the file is empty (no header and no data rows)")
    if not rows:
        raise DataError(f"{src}: no data rows after the header")

    lu = _resolve_unit("length", declared.get("length"), length_unit, src)
    au = _resolve_unit("angle", declared.get("angle"), angle_unit, src)
    L, A = LENGTH_UNITS[lu], ANGLE_UNITS[au]
    n = model.n_joints
    jcols = _pick(header, joints, [list(model.joint_names), [f"q{i}" for i in range(1, n + 1)]], "joint", src)
    if len(jcols) != n:
        raise DataError(f"{src}: {len(jcols)} joint columns given, model {model.name!r} has {n} joints")
    numbered = []
    while all(f"{a}{len(numbered) // 3 + 1}" in header for a in "xyz"):  # x1, y1, z1, x2, ...
        numbered += [f"{a}{len(numbered) // 3 + 1}" for a in "xyz"]
    pcols = _pick(header, position, [["x", "y", "z"]] + ([numbered] if numbered else []), "position", src)
    if len(pcols) % 3 or not pcols:
        raise DataError(f"{src}: the position needs 3 columns per marker, {len(pcols)} given")
    n_markers = len(pcols) // 3
    ocols = _pick(header, orientation, [["qw", "qx", "qy", "qz"], ["roll", "pitch", "yaw"]], "orientation", src, optional=True)
    if ocols is not None and len(ocols) not in (3, 4):
        raise DataError(f"{src}: the orientation needs 4 (quaternion w, x, y, z) or 3 (roll, pitch, yaw) columns")
    if ocols is not None and n_markers > 1:
        raise DataError(f"{src}: orientation columns with several markers are not supported")
    tcols = _pick(header, None, [["t"], ["time"]], "time", src, optional=True)
    q_scale = np.array([A if j.revolute else L for j in model.independent_joints])

    report = ReadReport(path=src, rows=len(rows), units={"length": lu, "angle": au},
                        columns={"joints": [header[i] for i in jcols], "position": [header[i] for i in pcols],
                                 "orientation": [header[i] for i in ocols] if ocols else []})
    qs, ps, Rs, ts, lines, ks = [], [], [], [], [], []
    seen: dict[bytes, int] = {}

    def bad(line_no: int, msg: str) -> None:
        if not drop_invalid:
            raise DataError(f"{src}: row {line_no}: {msg}")
        report.dropped.append({"row": line_no, "reason": msg})

    for line_no, cells in rows:
        if len(cells) != len(header):
            bad(line_no, f"{len(cells)} cells, the header has {len(header)} columns")
            continue
        seen_markers = [m for m in range(n_markers) if any(cells[i] for i in pcols[3 * m : 3 * m + 3])]
        try:
            for m in seen_markers:
                empty = [header[i] for i in pcols[3 * m : 3 * m + 3] if not cells[i]]
                if empty:
                    raise DataError(f"column {empty[0]!r} is empty but the marker's other coordinates are not")
            if not seen_markers:
                raise DataError("no marker position in this row")
            used_p = [i for m in seen_markers for i in pcols[3 * m : 3 * m + 3]]
            vals = {}
            for i in {*jcols, *used_p, *(ocols or []), *(tcols or [])}:
                cell = cells[i]
                try:
                    v = float(cell)
                except ValueError:
                    raise DataError(f"column {header[i]!r}: {cell!r} is not a number") from None
                if not math.isfinite(v):
                    raise DataError(f"column {header[i]!r}: {cell!r} is not finite")
                vals[i] = v
        except DataError as e:
            bad(line_no, str(e))
            continue
        q = np.array([vals[i] for i in jcols]) * q_scale
        key = q.tobytes()
        if key in seen:
            bad(line_no, f"the joint values repeat row {seen[key]} (a duplicated pose)")
            continue
        R = None
        if ocols:
            o = np.array([vals[i] for i in ocols])
            if len(o) == 4:
                norm = float(np.linalg.norm(o))
                if abs(norm - 1.0) > 1e-3:
                    bad(line_no, f"columns {', '.join(header[i] for i in ocols)!r}: quaternion norm {norm:.6g} is not 1")
                    continue
                R = Rotation.from_quat(o[[1, 2, 3, 0]] / norm).as_matrix()
            else:
                R = rpy_to_matrix(o * A)
        seen[key] = line_no
        for m in range(n_markers):
            if m not in seen_markers:
                report.missing_markers.append({"row": line_no, "marker": m + 1})
                continue
            qs.append(q)
            ps.append(np.array([vals[i] for i in pcols[3 * m : 3 * m + 3]]) * L)
            Rs.append(R)
            ts.append(vals[tcols[0]] if tcols else None)
            lines.append(line_no)
            ks.append(m)
    jnames = [header[i] for i in jcols]
    if qs:  # joint limits and units, on the parsed arrays (robotcal.limits)
        lc = check_joint_limits(np.array(qs), model, joint_limits=joint_limits, rows=lines, columns=jnames, source=src,
                                angle_unit=au, length_unit=lu, drop_invalid=drop_invalid)
        report.add_limit_check(lc)
        if not lc.keep.all():
            qs, ps, Rs, ts, lines, ks = ([v for v, k in zip(a, lc.keep) if k] for a in (qs, ps, Rs, ts, lines, ks))
            kept = set(lines)
            seen = {key: line for key, line in seen.items() if line in kept}
    if not qs:
        raise DataError(f"{src}: no valid rows ({len(report.dropped)} dropped)")
    Q, P = np.array(qs), np.array(ps)
    check_position_scale(P, source=src, length_unit=lu, max_position=max_position)
    check_angle_scale(Q, model, columns=jnames, source=src, angle_unit=au)
    report.used = len(seen)
    meta = {"source": src, "rows": lines, "units_read": dict(report.units), "markers": n_markers}
    time = np.array(ts) if tcols else None
    orient = np.array(Rs) if ocols else None
    marker = np.array(ks, dtype=np.int64) if n_markers > 1 else None
    return Measurements(Q, P, time, None, meta, orient, marker), report


def write_native(path: str | Path, data: Measurements, model: RobotModel | None = None, **meta: Any) -> Path:
    """Write measurements in the native ``.npz`` format (SI units, JSON metadata), atomically.

    Parameters
    ----------
    path : str or Path
    data : Measurements
    model : RobotModel, optional
        The robot measured (its name and joint names go into the metadata).
    **meta
        More metadata (device, date, noise, ...); must be JSON-serialisable.
    """
    p = Path(path)
    info = {"format": NATIVE_FORMAT, "version": NATIVE_VERSION, "units": {"length": "m", "angle": "rad"},
            **dict(data.meta), **meta}
    if model is not None:
        info.update(robot=model.name, joint_names=list(model.joint_names))
    arrays: dict[str, Any] = {"q": data.q, "position": data.position, "meta": np.array(json.dumps(info, allow_nan=False))}
    for name in ("time", "command", "orientation", "marker"):
        if getattr(data, name) is not None:
            arrays[name] = getattr(data, name)
    write_npz_atomic(p, arrays)
    return p


def read_native(path: str | Path, model: RobotModel | None = None, *,
                joint_limits: str = "warn") -> tuple[Measurements, ReadReport]:
    """Read a native ``.npz`` measurement file; checks it against ``model`` when given.

    ``joint_limits`` is as for :func:`read_csv`; a native file's rows are numbered from 0.
    """
    p = Path(path)
    src = str(p)
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise DataError(f"{src}: no such measurement file") from None
    except (OSError, ValueError) as e:
        raise DataError(f"{src}: not a readable .npz file ({e})") from None
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, json.JSONDecodeError):
        raise DataError(f"{src}: no valid 'meta' entry: not a robotcal measurement file") from None
    if meta.get("format") != NATIVE_FORMAT:
        raise DataError(f"{src}: format {meta.get('format')!r} is not {NATIVE_FORMAT!r}")
    for k in ("q", "position"):
        if k not in arrays:
            raise DataError(f"{src}: the array {k!r} is missing")
    try:
        data = Measurements(arrays["q"], arrays["position"], arrays.get("time"), arrays.get("command"), meta,
                            arrays.get("orientation"), arrays.get("marker"))
    except DataError as e:
        raise DataError(f"{src}: {e}") from None
    if model is not None:
        if data.q.shape[1] != model.n_joints:
            raise DataError(f"{src}: {data.q.shape[1]} joints in the file, model {model.name!r} has {model.n_joints}")
        names = meta.get("joint_names")
        if names and list(names) != list(model.joint_names):
            raise DataError(f"{src}: joint names {names} differ from model {model.name!r}'s {list(model.joint_names)}")
    report = ReadReport(path=src, rows=len(data), used=len(data), units={"length": "m", "angle": "rad"},
                        columns={"joints": list(meta.get("joint_names", [])), "position": ["x", "y", "z"],
                                 "orientation": ["R"] if data.orientation is not None else []})
    if model is not None:
        report.add_limit_check(check_joint_limits(data.q, model, joint_limits=joint_limits, source=src))
    return data, report


def read_measurements(path: str | Path, model: RobotModel, **options: Any) -> tuple[Measurements, ReadReport]:
    """Read a measurement file by its extension: ``.npz`` native, anything else CSV."""
    if Path(path).suffix.lower() == ".npz":
        limits = options.pop("joint_limits", "warn")
        options.pop("max_position", None)  # native files are SI by construction: no unit guess to make
        unknown = {k for k, v in options.items() if v not in (None, False)}
        if unknown:
            raise DataError(f"{path}: column and unit options ({', '.join(sorted(unknown))}) do not apply to a native .npz file")
        return read_native(path, model, joint_limits=limits)
    return read_csv(path, model, **options)


def write_csv(path: str | Path, data: Measurements, model: RobotModel, *, length_unit: str = "m", angle_unit: str = "rad",
              columns: dict[str, Sequence[str]] | None = None) -> Path:
    """Write measurements as CSV in the given units, with a ``# units:`` line (for tests and exchange)."""
    from robotcal.files import write_text_atomic

    L, A = LENGTH_UNITS[length_unit], ANGLE_UNITS[angle_unit]
    cols = columns or {}
    jn = list(cols.get("joints", model.joint_names))
    pn = list(cols.get("position", ["x", "y", "z"]))
    q = data.q / np.array([A if j.revolute else L for j in model.independent_joints])
    lines = [f"# units: length={length_unit} angle={angle_unit}", ",".join(jn + pn)]
    lines += [",".join(f"{v:.17g}" for v in np.concatenate([qk, pk / L])) for qk, pk in zip(q, data.position)]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def write_poses(path: str | Path, q: NDArray[np.float64], model: RobotModel, *, angle_unit: str = "rad",
                comment: str = "") -> Path:
    """Write joint configurations (K, n) as a poses CSV: a comment, a ``# units:`` line, joint names."""
    from robotcal.files import write_text_atomic

    A = ANGLE_UNITS[angle_unit]
    scale = np.array([1.0 / A if j.revolute else 1.0 for j in model.independent_joints])
    lines = ([f"# {comment}"] if comment else []) + [f"# units: angle={angle_unit} length=m", ",".join(model.joint_names)]
    lines += [",".join(f"{v:.12g}" for v in row) for row in np.asarray(q) * scale]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def read_poses(path: str | Path, model: RobotModel, *, joint_limits: str = "warn",
               warnings: list[str] | None = None) -> NDArray[np.float64]:
    """Joint configurations (K, n), SI, of a poses CSV (``robotcal poses`` output).

    ``joint_limits`` is as for :func:`read_csv`; the warning about values accepted beyond a
    limit is appended to ``warnings`` when a list is given.

    Raises
    ------
    DataError
        Naming the file and the row: missing file, wrong header, non-numeric or non-finite
        values, a wrong count, values outside the joint limits.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataError(f"{p}: no such poses file") from None
    declared: dict[str, str] = {}
    body: list[tuple[int, str]] = []
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if re.match(r"#\s*units\s*:", line):
            declared.update(_units_line(line, str(p), line_no))
        elif line and not line.startswith("#"):
            body.append((line_no, line))
    if len(body) < 2:
        raise DataError(f"{p}: a poses file needs a header of joint names and at least one row")
    header = [h.strip() for h in body[0][1].split(",")]
    if header != list(model.joint_names):
        raise DataError(f"{p}: line {body[0][0]}: header {header} is not the joint names {list(model.joint_names)}")
    A, L = ANGLE_UNITS[declared.get("angle", "rad")], LENGTH_UNITS[declared.get("length", "m")]
    scale = np.array([A if j.revolute else L for j in model.independent_joints])
    rows, lines = [], []
    for line_no, line in body[1:]:
        try:
            vals = np.array([float(v) for v in line.split(",")])
        except ValueError:
            raise DataError(f"{p}: row {line_no}: not a list of numbers") from None
        if vals.shape != (model.n_joints,) or not np.all(np.isfinite(vals)):
            raise DataError(f"{p}: row {line_no}: expected {model.n_joints} finite values")
        rows.append(vals * scale)
        lines.append(line_no)
    q = np.array(rows)
    lc = check_joint_limits(q, model, joint_limits=joint_limits, rows=lines, source=str(p),
                            angle_unit=declared.get("angle", "rad"), length_unit=declared.get("length", "m"))
    if lc.warning and warnings is not None:
        warnings.append(lc.warning)
    return q
