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

Native format
-------------
``.npz`` (numpy, no pickles) with the arrays of a :class:`~robotcal.measure._measurements.Measurements`
in SI and a JSON ``meta`` entry: format name and version, robot, units, device, date, noise,
joint names. Plane contacts add ``plane_q`` and ``plane_index`` (names in ``meta['planes']``),
distances ``distance_q``, ``distance_pairs`` and ``distance_length`` (``meta['distances']``),
and ``meta['blocks']`` then lists the blocks. :func:`write_native` writes it (atomically), :func:`read_measurements` reads both.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Any, Literal, overload

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from robotcal.core._errors import DataError
from robotcal.core._safe_io import NUMBER, Limits, current_limits, open_regular, parse_number, short
from robotcal.core._units import ANGLE_UNITS, LENGTH_UNITS  # the file units (also importable from here)
from robotcal.io._files import write_npz_atomic
from robotcal.measure._limits import (
    MAX_POSITION_M,
    LimitCheck,
    check_angle_scale,
    check_joint_limits,
    check_position_scale,
)
from robotcal.measure._measurements import Measurements
from robotcal.measure._sets import DistanceData, PlaneContacts
from robotcal.model._robot import RobotModel

NATIVE_FORMAT = "robotcal-measurements"
NATIVE_VERSION = 1


@dataclass(kw_only=True)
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
        beyond a limit within the tolerance (``beyond``), see :mod:`robotcal.measure._limits`.
    warnings : list of str
        What the reader accepted but the user should know (values beyond a limit).
    units : dict
        The units the file was read in.
    blocks : dict
        For a file with plane contacts or distances: the count of each block read (``points``
        rows, ``planes`` contacts, ``distances``); empty for a points file.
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
    blocks: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        blocks = {"blocks": dict(self.blocks)} if self.blocks else {}
        return {
            "path": self.path,
            "rows": self.rows,
            "used": self.used,
            "dropped": list(self.dropped),
            "units": dict(self.units),
            "columns": {k: list(v) for k, v in self.columns.items()},
            "missing_markers": list(self.missing_markers),
            "joint_limits": dict(self.joint_limits),
            "warnings": list(self.warnings),
            **blocks,
        }

    def add_limit_check(self, check: LimitCheck) -> None:
        """Record a :class:`robotcal.measure._limits.LimitCheck`: its mode, accepted values and warning
        (rows it drops are the reader's to record, among the others)."""
        self.joint_limits = check.to_dict()
        if check.warning:
            self.warnings.append(check.warning)


def _units_line(text: str, path: str, line_no: int) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, val in re.findall(r"(length|angle|position|distance)\s*[=:]\s*([A-Za-z]+)", text):
        table = ANGLE_UNITS if key == "angle" else LENGTH_UNITS
        if val not in table:
            raise DataError(f"{path}: line {line_no}: unknown {key} unit {val!r}; use one of {', '.join(table)}")
        if out.get(key, val) != val:
            raise DataError(f"{path}: line {line_no}: {key} unit {val!r} contradicts {out[key]!r} on the same line")
        out[key] = val
    if not out:
        raise DataError(
            f"{path}: line {line_no}: a units line needs length=m|mm|cm and/or angle=rad|deg "
            "(position= and distance= may name the length unit of those columns)"
        )
    return out


def _resolve_unit(kind: str, declared: str | None, given: str | None, path: str) -> str:
    table = LENGTH_UNITS if kind == "length" else ANGLE_UNITS
    if given is not None and given not in table:
        raise DataError(f"{kind}_unit= {given!r} is not a {kind} unit; use one of {', '.join(table)}")
    if declared and given and declared != given:
        raise DataError(f"{path}: the file declares {kind} unit {declared!r} but {given!r} was given ({kind}_unit=)")
    return given or declared or ("m" if kind == "length" else "rad")


# --------------------------------------------------------------------------- bounded CSV reading

_BLOCK = 8 * 2**20
"""Bytes read at a time; the body is validated and parsed one block (of whole lines) at a time."""
_NUM = rb"[ \t]*" + NUMBER.encode() + rb"[ \t]*"  # the one number grammar (robotcal.core._safe_io)
_EMPTY_OR_NUM = rb"(?:" + _NUM + rb"|[ \t]*)"
_OTHER = rb"[\t\x20-\x21\x24-\x2b\x2d-\x7e]*"  # printable ASCII except '"', '#' and ','
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_NUMERIC_BYTES = b"0123456789+-.eE \t,\n"


Chooser = Callable[[list[str], int], tuple[list[int], set[int]]]
"""``choose(header, line)``: the columns used (sorted) and those of them that may be empty."""


def _cells(line: str) -> list[str]:
    return [c.strip(" \t") for c in next(csv.reader([line], skipinitialspace=True))]


def _count_lines(chunk: bytes) -> int:
    return chunk.count(b"\n") + chunk.count(b"\r") - chunk.count(b"\r\n")


@dataclass(kw_only=True)
class _Table:
    """The cells a CSV reader uses, for every data row (Python-side checks done, numbers parsed).

    ``line`` (N,) is each row's line in the file, increasing; ``vals`` (N, U) holds the used
    columns in the file's units, NaN where a cell is empty or refused; ``empty`` (N, U) marks
    empty cells; ``count_errors`` and ``cell_errors`` map a row index to the first problem
    found while reading it.
    """

    header: list[str]
    header_line: int
    used: list[int]
    declared: dict[str, str]
    line: NDArray[np.int64]
    vals: NDArray[np.float64]
    empty: NDArray[np.bool_]
    count_errors: dict[int, str]
    cell_errors: dict[int, str]
    declared_at: dict[str, tuple[int, str]] = field(default_factory=dict)


class _TableReader:
    """Streaming reader of a CSV file: ``#`` lines and the header in Python, the body by blocks.

    A block whose every line is ``n`` plain ASCII numbers (or empty cells where allowed) is
    validated at once (its byte set, or one regular expression when other columns hold text)
    and parsed by numpy's C parser. Any other block (quoted cells, comments, blank lines,
    CR-only line ends, bad cells) is split into lines in Python; its plain lines are then parsed
    together the same way, and only lines that still fail are read one by one, naming the row
    and the column of every problem.
    """

    def __init__(self, src: str, what: str, lim: Limits, choose: Chooser):
        self.src, self.what, self.lim, self.choose = src, what, lim, choose
        self.header: list[str] | None = None
        self.header_line = 0
        self.declared: dict[str, str] = {}
        self.declared_at: dict[str, tuple[int, str]] = {}
        self.parts: list[tuple[NDArray, NDArray, NDArray]] = []
        self.count_errors: dict[int, str] = {}
        self.cell_errors: dict[int, str] = {}
        self.n_rows = 0

    # ---- lines handled in Python
    def _units(self, line: str, line_no: int) -> None:
        for key, val in _units_line(line, self.src, line_no).items():
            if key in self.declared_at and self.declared_at[key][1] != val:
                first, old = self.declared_at[key]
                raise DataError(
                    f"{self.src}: line {line_no}: {key} unit {val!r} contradicts line {first}, which declares {old!r}"
                )
            self.declared_at.setdefault(key, (line_no, val))
            self.declared[key] = val

    def _set_header(self, line: str, line_no: int) -> None:
        try:
            cells = _cells(line)
        except csv.Error as e:
            raise DataError(f"{self.src}: line {line_no}: the header cannot be read as CSV ({e})") from None
        if len(cells) > self.lim.max_columns:
            raise DataError(
                f"{self.src}: line {line_no}: {len(cells)} columns, more than the limit of "
                f"{self.lim.max_columns}; {self.lim.hint('max_columns')}"
            )
        first: dict[str, int] = {}
        for c in cells:
            if c in first:
                raise DataError(f"{self.src}: line {line_no}: column {short(c)} appears twice in the header")
            first[c] = 1
        self.header, self.header_line = cells, line_no
        self.used, self.may_be_empty = self.choose(cells, line_no)
        self._fast_rx: re.Pattern[bytes] | None = None
        self.required = [u for u, i in enumerate(self.used) if i not in self.may_be_empty]

    @property
    def fast(self) -> re.Pattern[bytes]:
        """One regular expression for a block of data lines: numbers in the used columns (or
        empty where allowed), any printable ASCII but '"', '#' and ',' in the others."""
        if self._fast_rx is None:
            assert self.header is not None
            col = {i: (_EMPTY_OR_NUM if i in self.may_be_empty else _NUM) for i in self.used}
            cells_rx = rb",".join(col.get(i, _OTHER) for i in range(len(self.header)))
            self._fast_rx = re.compile(rb"(?:" + cells_rx + rb"\n)*+(?:" + cells_rx + rb")?+")  # possessive: fails fast
        return self._fast_rx

    def _exact(self, text: str, line0: int) -> None:
        """The exact path: comments, blank lines and quotes handled line by line in Python.

        The plain data lines of the block (quoted cells unquoted) are then parsed together by
        the vectorised path when they pass its check, else one at a time by :meth:`_rows`.
        """
        lines = _LINE_BREAK.split(text)
        if lines and lines[-1] == "":
            lines.pop()
        plain: list[str] = []
        plain_no: list[int] = []
        hard: list[tuple[int, str]] = []
        for k, raw in enumerate(lines):
            line_no = line0 + k
            line = raw.strip(" \t")
            if not line:
                continue
            if line.startswith("#"):
                if re.match(r"#\s*units\s*:", line):
                    self._units(line, line_no)
                continue
            if self.header is None:
                self._set_header(line, line_no)
                continue
            if '"' in line:
                try:
                    cells = _cells(line)
                except csv.Error:
                    hard.append((line_no, line))
                    continue
                if len(cells) != len(self.header) or any("," in c or '"' in c for c in cells):
                    hard.append((line_no, line))
                    continue
                line = ",".join(cells)
            plain.append(line)
            plain_no.append(line_no)
        if plain:
            body = "\n".join(plain).encode("utf-8")
            if not self._fast(body, np.array(plain_no, dtype=np.int64)):
                hard.extend(zip(plain_no, plain))
        if hard:
            self._rows(hard)

    def _rows(self, rows: list[tuple[int, str]]) -> None:
        """Each row on its own, recording the first problem of each (the exact path)."""
        n_used = len(self.used)
        vals = np.full((len(rows), n_used), np.nan)
        empty = np.ones((len(rows), n_used), dtype=bool)
        header = self.header
        assert header is not None
        for r, (line_no, line) in enumerate(rows):
            try:
                cells = _cells(line)
            except csv.Error as e:
                self.count_errors[line_no] = f"cannot be read as CSV ({e})"
                continue
            if len(cells) != len(header):
                self.count_errors[line_no] = f"{len(cells)} cells, the header has {len(header)} columns"
                continue
            for u, i in enumerate(self.used):
                cell = cells[i]
                if cell == "" and i in self.may_be_empty:
                    continue
                empty[r, u] = False
                v = parse_number(cell) if cell else "is not a number"
                if isinstance(v, float) and not math.isfinite(v):
                    v = "is not finite"
                if isinstance(v, str):
                    self.cell_errors.setdefault(line_no, f"column {header[i]!r}: {short(cell)} {v}")
                else:
                    vals[r, u] = v
        self.parts.append((np.array([r[0] for r in rows], dtype=np.int64), vals, empty))
        self.n_rows += len(rows)

    def _fast(self, chunk: bytes, line0: int | NDArray[np.int64]) -> bool:
        """The vectorised path; False when the block needs the exact one.

        ``line0`` is the line of the block's first line (consecutive lines), or the lines of
        each of its lines.
        """
        body = chunk.replace(b"\r\n", b"\n") if b"\r" in chunk else chunk
        if b"\r" in body or not body.strip():
            return False  # CR-only line ends, or only blank lines
        numeric = not body.translate(None, _NUMERIC_BYTES)
        # Only digits, signs, dots, e, blanks and commas: numpy's parser then accepts exactly the
        # plain decimal grammar. Otherwise (text in other columns) one regular expression checks it.
        if not numeric and (b"#" in body or b'"' in body or self.fast.fullmatch(body) is None):
            return False
        if b",," in body or b",\n" in body or b"\n," in body or body[:1] == b"," or body[-1:] == b",":
            body = b"\n" + body  # empty cells become nan, which no valid cell is
            for _ in range(2):
                body = body.replace(b",,", b",nan,")
            body = body.replace(b",\n", b",nan\n").replace(b"\n,", b"\nnan,")[1:]
            if body.endswith(b","):
                body += b"nan"
        try:
            vals = np.loadtxt(
                io.StringIO(body.decode("ascii")),
                delimiter=",",
                usecols=None if numeric else self.used,
                dtype=np.float64,
                comments=None,
                ndmin=2,
            )
        except ValueError:
            return False
        n = body.count(b"\n") + (0 if body.endswith(b"\n") else 1)
        lines = line0 + np.arange(n, dtype=np.int64) if isinstance(line0, int) else line0
        if numeric:
            assert self.header is not None  # _fast runs on data lines, after the header
            if vals.shape[1] != len(self.header):
                return False
            vals = vals[:, self.used]
        if vals.shape[0] != n or len(lines) != n:
            return False  # blank lines, which numpy skips
        empty = np.isnan(vals)
        if empty[:, self.required].any() or np.isinf(vals).any():
            return False  # an empty required cell, or an overflow such as 1e400: the exact path names it
        self.parts.append((lines, vals, empty))
        self.n_rows += n
        return True

    def _chunk(self, chunk: bytes, line0: int) -> None:
        starts = np.flatnonzero((np.frombuffer(chunk, np.uint8) == 10) | (np.frombuffer(chunk, np.uint8) == 13))
        if starts.size:
            gaps = np.diff(np.concatenate([[-1], starts, [len(chunk)]]))
            longest = int(np.argmax(gaps))
            if gaps[longest] - 1 > self.lim.max_line_bytes:
                raise DataError(
                    f"{self.src}: line {line0 + _count_lines(chunk[: starts[longest - 1] + 1]) if longest else line0}: "
                    f"longer than the limit of {self.lim.max_line_bytes} bytes; {self.lim.hint('max_line_bytes')}"
                )
        elif len(chunk) > self.lim.max_line_bytes:
            raise DataError(
                f"{self.src}: line {line0}: longer than the limit of {self.lim.max_line_bytes} bytes; "
                f"{self.lim.hint('max_line_bytes')}"
            )
        if self.header is None:  # comments and the header, one line at a time
            pos, line_no = 0, line0
            for m in re.finditer(rb"\r\n|\r|\n", chunk):
                raw = chunk[pos : m.end()]
                self._exact(self._decode(raw, line_no), line_no)
                pos, line_no = m.end(), line_no + 1
                if self.header is not None:
                    break
            else:
                if pos < len(chunk):
                    self._exact(self._decode(chunk[pos:], line_no), line_no)
                return
            chunk, line0 = chunk[pos:], line_no
            if not chunk:
                return
        if not self._fast(chunk, line0):
            self._exact(self._decode(chunk, line0), line0)

    def _decode(self, chunk: bytes, line0: int) -> str:
        try:
            return chunk.decode("utf-8")
        except UnicodeDecodeError as e:
            raise DataError(
                f"{self.src}: line {line0 + _count_lines(chunk[: e.start])}: not UTF-8 text "
                f"(byte {chunk[e.start]:#04x}); save the file as UTF-8"
            ) from None

    def read(self, f: Any) -> _Table:
        cap, line_no, buf, total, first = self.lim.max_data_bytes, 1, b"", 0, True
        while True:
            data = f.read(_BLOCK)
            total += len(data)
            if total > cap:
                raise DataError(
                    f"{self.src}: more than the limit of {cap} bytes for a {self.what}; "
                    f"{self.lim.hint('max_data_bytes')}"
                )
            buf += data
            if first and len(buf) >= 3 or not data:
                if first and buf.startswith(b"\xef\xbb\xbf"):
                    buf = buf[3:]
                first = False
            if not data:
                cut = len(buf)
            else:
                body = buf[:-1] if buf.endswith(b"\r") else buf  # a CR may be the first half of a CRLF
                cut = max(body.rfind(b"\n"), body.rfind(b"\r")) + 1
            if cut > 0:
                chunk, buf = buf[:cut], buf[cut:]
                self._chunk(chunk, line_no)
                line_no += _count_lines(chunk)
            if len(buf) > self.lim.max_line_bytes:
                raise DataError(
                    f"{self.src}: line {line_no}: longer than the limit of {self.lim.max_line_bytes} bytes; "
                    f"{self.lim.hint('max_line_bytes')}"
                )
            if not data:
                break
        if self.header is None:
            raise DataError(f"{self.src}: the file is empty (no header and no data rows)")
        if not self.n_rows:
            raise DataError(f"{self.src}: no data rows after the header")
        u = len(self.used)
        line = np.empty(self.n_rows, dtype=np.int64)
        vals = np.empty((self.n_rows, u))
        empty = np.empty((self.n_rows, u), dtype=bool)
        k = 0
        self.parts.reverse()
        while self.parts:  # one block at a time, so that the memory is not held twice
            pl, pv, pe = self.parts.pop()
            line[k : k + len(pl)], vals[k : k + len(pl)], empty[k : k + len(pl)] = (
                pl,
                pv.reshape(-1, u),
                pe.reshape(-1, u),
            )
            k += len(pl)
        if np.any(np.diff(line) < 0):  # a block's plain and hard lines came back apart
            order = np.argsort(line, kind="stable")
            line, vals, empty = line[order], vals[order], empty[order]
        row = lambda errors: {int(np.searchsorted(line, k)): v for k, v in errors.items()}  # noqa: E731
        return _Table(
            header=self.header,
            header_line=self.header_line,
            used=list(self.used),
            declared=self.declared,
            line=line,
            vals=vals,
            empty=empty,
            count_errors=row(self.count_errors),
            cell_errors=row(self.cell_errors),
            declared_at=dict(self.declared_at),
        )


def _read_table(path: str | Path, what: str, choose: Chooser, limits: Limits | None) -> _Table:
    """Read a CSV file within the limits; ``choose(header, line) -> (used columns, columns that may be empty)``."""
    lim = current_limits(limits)
    src = str(path)
    with open_regular(path, what, lim.max_data_bytes, error=DataError, limit_name="max_data_bytes") as f:
        return _TableReader(src, what, lim, choose).read(f)


def _same_rows(a: NDArray[np.float64]) -> NDArray[np.int64]:
    """Group labels (N,) of the rows of ``a`` (N, n): equal rows share one (by sorting; linear memory)."""
    if not len(a):
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort(a.T[::-1])
    differs = np.zeros(len(a) - 1, dtype=bool)
    for c in range(a.shape[1]):
        col = a[order, c]
        differs |= col[1:] != col[:-1]
    group = np.empty(len(a), dtype=np.int64)
    group[order] = np.concatenate([[0], np.cumsum(differs)])
    return group


@overload
def _pick(
    header: list[str],
    where: dict[str, int],
    names: Sequence[str] | None,
    defaults: list[list[str]],
    what: str,
    path: str,
    optional: Literal[False] = False,
) -> list[int]: ...
@overload
def _pick(
    header: list[str],
    where: dict[str, int],
    names: Sequence[str] | None,
    defaults: list[list[str]],
    what: str,
    path: str,
    optional: bool = False,
) -> list[int] | None: ...
def _pick(
    header: list[str],
    where: dict[str, int],
    names: Sequence[str] | None,
    defaults: list[list[str]],
    what: str,
    path: str,
    optional: bool = False,
) -> list[int] | None:
    if names is not None:
        missing = [n for n in names if n not in where]
        if missing:
            raise DataError(f"{path}: no column {missing[0]!r} for the {what} (columns: {_listing(header)})")
        return [where[n] for n in names]
    for cand in defaults:
        if all(c in where for c in cand):
            return [where[c] for c in cand]
    if optional:
        return None
    want = " or ".join(",".join(c) for c in defaults)
    raise DataError(
        f"{path}: no {what} columns; expected {want} (columns: {_listing(header)}); name them with the column options"
    )


def _listing(header: list[str], n: int = 20) -> str:
    names = [h if h.isprintable() and len(h) <= 40 else short(h) for h in header[:n]]  # no control characters
    return ", ".join(names) + (f", ... ({len(header)} columns)" if len(header) > n else "")


MeasurementSet = Measurements | DistanceData | PlaneContacts
"""One block of measurements: points (and poses), ball-bar distances or plane contacts."""
MeasurementData = MeasurementSet | list[MeasurementSet]
"""What a measurement file holds: one block, or a list of blocks (points, planes, distances in this order)."""

_PAIR = ("pose_a", "pose_b", "distance")
_CHANGE = "distance_change"
"""The column that replaces ``distance`` for changes from an unknown bar length (``length_known=False``)."""


@dataclass(kw_only=True)
class _Roles:
    """The columns of a CSV measurement file by role (indices into the header)."""

    joints: list[int]
    position: list[int] | None
    orientation: list[int] | None
    time: list[int] | None
    pose: int | None
    plane: int | None
    pair: list[int] | None  # pose_a, pose_b, distance (or distance_change)
    used: list[int]
    may_be_empty: set[int]
    length_known: bool = True  # False: the distance column is distance_change
    ignored: dict[str, str] = field(default_factory=dict)  # a column named after a joint that has no column: why

    @property
    def sets(self) -> bool:
        """True when the file declares plane contacts or distances (a mixed file)."""
        return self.plane is not None or self.pair is not None


@dataclass(kw_only=True)
class _Ctx:
    """What every row check of one CSV file needs."""

    src: str
    model: RobotModel
    header: list[str]
    lu: str
    au: str
    joint_limits: str
    max_position: float
    report: ReadReport

    @property
    def L(self) -> float:
        return LENGTH_UNITS[self.lu]

    @property
    def A(self) -> float:
        return ANGLE_UNITS[self.au]

    def q_scale(self) -> NDArray[np.float64]:
        return np.array([self.A if j.revolute else self.L for j in self.model.independent_joints])


def _set_columns(
    header: list[str], where: dict[str, int], line_no: int, src: str
) -> tuple[int | None, list[int] | None]:
    """The ``plane`` column and the ``pose_a, pose_b, distance`` (or ``distance_change``) columns, when the
    header has them."""
    plane = where.get("plane")
    if not any(c in where for c in (*_PAIR, _CHANGE)):
        return plane, None
    if _PAIR[2] in where and _CHANGE in where:
        raise DataError(
            f"{src}: line {line_no}: the header has both columns 'distance' and 'distance_change'; a file's "
            "distances are either bar lengths (distance) or changes from an unknown bar length (distance_change)"
        )
    name = _CHANGE if _CHANGE in where else _PAIR[2]
    missing = [c for c in ("pose", *_PAIR[:2], name) if c not in where]
    if missing:
        which = name if name in where else "distance (or distance_change)"
        raise DataError(
            f"{src}: line {line_no}: distance rows need the columns pose, pose_a, pose_b and {which}; "
            f"no column {missing[0]!r} (columns: {_listing(header)})"
        )
    return plane, [where[c] for c in (*_PAIR[:2], name)]


def _csv_roles(
    header: list[str],
    line_no: int,
    model: RobotModel,
    names: dict[str, Sequence[str] | None],
    src: str,
) -> _Roles:
    """Which column serves which role (``names``: the ``joints``, ``position``, ``orientation`` given)."""
    n = model.n_joints
    where = {h: i for i, h in enumerate(header)}
    default_joints = [list(model.joint_names), [f"q{i}" for i in range(1, n + 1)]]
    jcols = _pick(header, where, names["joints"], default_joints, "joint", src)
    assert jcols is not None
    if len(jcols) != n:
        raise DataError(f"{src}: {len(jcols)} joint columns given, model {model.name!r} has {n} joints")
    ignored = _mimic_columns(header, where, jcols, model, src)
    plane, pair = _set_columns(header, where, line_no, src)
    sets = plane is not None or pair is not None
    numbered: list[str] = []
    while all(f"{a}{len(numbered) // 3 + 1}" in where for a in "xyz"):  # x1, y1, z1, x2, ...
        numbered += [f"{a}{len(numbered) // 3 + 1}" for a in "xyz"]
    defaults = [["x", "y", "z"]] + ([numbered] if numbered else [])
    pcols = _pick(header, where, names["position"], defaults, "position", src, optional=sets)
    if pcols is not None and (len(pcols) % 3 or not pcols):
        raise DataError(f"{src}: the position needs 3 columns per marker, {len(pcols)} given")
    taken = {*jcols, *(pcols or [])}
    # Columns found by their default names are a guess: one already taken is not used again.
    free = lambda cands: [c for c in cands if not any(where.get(x) in taken for x in c)]  # noqa: E731
    orient_defaults = free([["qw", "qx", "qy", "qz"], ["roll", "pitch", "yaw"]])
    ocols = _pick(header, where, names["orientation"], orient_defaults, "orientation", src, optional=True)
    if ocols is not None and len(ocols) not in (3, 4):
        raise DataError(f"{src}: the orientation needs 4 (quaternion w, x, y, z) or 3 (roll, pitch, yaw) columns")
    if ocols is not None and (pcols is None or len(pcols) > 3):
        what = "with several markers are not supported" if pcols else "need the position columns x, y, z"
        raise DataError(f"{src}: orientation columns {what}")
    taken.update(ocols or [])
    tcols = _pick(header, where, None, free([["t"], ["time"]]), "time", src, optional=True)
    pose = where["pose"] if pair is not None else None
    role_of: dict[int, str] = {}
    for role, cols in (
        ("joints", jcols),
        ("position", pcols or []),
        ("orientation", ocols or []),
        ("time", tcols or []),
        ("pose", [] if pose is None else [pose]),
        ("plane", [] if plane is None else [plane]),
        ("distance", pair or []),
    ):
        for i in cols:
            if i in role_of:
                again = "twice in the " + role if role_of[i] == role else f"for both the {role_of[i]} and the {role}"
                raise DataError(f"{src}: column {header[i]!r} is used {again}; each column may serve once")
            role_of[i] = role
    # a mixed file: a row holds the cells of its kind only, checked by the row rules (_classify)
    empty = set(role_of) - (set() if pair is not None else set(jcols)) if sets else set(pcols or [])
    known = pair is None or header[pair[2]] != _CHANGE
    return _Roles(
        joints=jcols,
        position=pcols,
        orientation=ocols,
        time=tcols,
        pose=pose,
        plane=plane,
        pair=pair,
        used=sorted(role_of),
        may_be_empty=empty,
        length_known=known,
        ignored=ignored,
    )


def _mimic_columns(
    header: list[str], where: dict[str, int], jcols: list[int], model: RobotModel, src: str
) -> dict[str, str]:
    """The columns named after a mimic follower of the chain, which has no column: each with why it is not used.

    A file whose joint columns are numbered ``q1 .. q{n+k}`` for the chain's ``n + k`` joints (followers
    included) would be read shifted: it is refused."""
    followers = [(i, j) for i, j in enumerate(model.joints) if j.mimic is not None]
    if not followers:
        return {}
    n = model.n_joints
    numbered = [f"q{i}" for i in range(1, len(model.joints) + 1)]
    if [header[c] for c in jcols] == numbered[:n] and numbered[n] in where:
        i, j = followers[0]
        raise DataError(
            f"{src}: the file has joint columns q1 .. q{n + 1} or more, but model {model.name!r} has {n} joints "
            f"of its own: joint {j.name!r} (the chain's joint {i + 1}) follows {j.mimic.joint!r} as a mimic and has no "  # type: ignore[union-attr]
            f"column, so the columns would be read shifted; name the joint columns after the model's joints "
            f"({', '.join(model.joint_names)}) or list them with joints="
        )
    out = {}
    for _, j in followers:
        if j.name in where and where[j.name] not in jcols:
            m = j.mimic
            assert m is not None
            out[j.name] = (
                f"column {j.name!r} is not used: joint {j.name!r} of model {model.name!r} follows {m.joint!r} as a "
                f"mimic (its value is {m.multiplier:g} times {m.joint!r} plus the row's offset), so the file's "
                f"values for it are ignored; if the joint moves on its own, remove the mimic from the model"
            )
    return out


def _csv_units(table: _Table, length_unit: str | None, angle_unit: str | None, src: str) -> tuple[str, str]:
    """The length and angle units of a CSV file: one length unit for its positions and distances."""
    lengths = [(k, *table.declared_at[k]) for k in ("length", "position", "distance") if k in table.declared_at]
    for key, line_no, val in lengths[1:]:
        k0, line0, val0 = lengths[0]
        if val != val0:
            dname = _CHANGE if _CHANGE in table.header else _PAIR[2]
            column = {"length": "every length column", "position": "columns x, y, z", "distance": f"column {dname!r}"}
            raise DataError(
                f"{src}: line {line_no}: {key} unit {val!r} ({column[key]}) disagrees with {k0} unit {val0!r} "
                f"(line {line0}); the positions and distances of one file share one length unit"
            )
    declared = lengths[0][2] if lengths else None
    lu = _resolve_unit("length", declared, length_unit, src)
    au = _resolve_unit("angle", table.declared.get("angle"), angle_unit, src)
    return lu, au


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
    src = str(Path(path))
    got: list[_Roles] = []
    names = {"joints": joints, "position": position, "orientation": orientation}

    def choose(header: list[str], line_no: int) -> tuple[list[int], set[int]]:
        got.append(_csv_roles(header, line_no, model, names, src))
        return got[0].used, got[0].may_be_empty

    table = _read_table(path, "measurement file", choose, limits)
    roles, header = got[0], table.header
    lu, au = _csv_units(table, length_unit, angle_unit, src)
    report = ReadReport(
        path=src, rows=len(table.line), units={"length": lu, "angle": au}, columns=_columns(roles, header)
    )
    ctx = _Ctx(src=src, model=model, header=header, lu=lu, au=au, joint_limits=joint_limits,
               max_position=max_position, report=report)  # fmt: skip
    report.warnings.extend(roles.ignored.values())  # never silently unused: a joint's column that is not read
    if roles.sets:
        return _noted(_read_sets(table, roles, ctx, drop_invalid), roles.ignored), report
    reason, state = _point_rows(table, roles, ctx, check_limits=True)
    _raise_or_drop(reason, table.line, drop_invalid, ctx)
    data = _point_data(table, roles, ctx, state)
    if data is None:
        raise DataError(f"{src}: no valid rows ({len(report.dropped)} dropped)")
    return _noted(data, roles.ignored), report


def _noted(data: Any, ignored: dict[str, str]) -> Any:
    """``data`` (a block or a list) with ``meta["ignored_columns"]``, when columns were not used."""
    if not ignored:
        return data
    if isinstance(data, list):
        return [_noted(b, ignored) for b in data]
    return replace(data, meta={**data.meta, "ignored_columns": dict(ignored)})


def _columns(roles: _Roles, header: list[str]) -> dict[str, list[str]]:
    """The columns of each role, for the read report."""
    columns = {
        "joints": [header[i] for i in roles.joints],
        "position": [header[i] for i in roles.position or []],
        "orientation": [header[i] for i in roles.orientation or []],
    }
    if roles.plane is not None:
        columns["plane"] = [header[roles.plane]]
    if roles.pair is not None:
        columns["distance"] = ["pose", *_PAIR[:2], header[roles.pair[2]]]
    return columns


def _raise_or_drop(
    reason: dict[int, str],
    line: NDArray[np.int64],
    drop_invalid: bool,
    ctx: _Ctx,
    consequent: dict[int, str] | None = None,
) -> None:
    """Fail on the first row with a reason, or (``drop_invalid``) list them all as dropped.

    ``consequent`` reasons follow from others (a distance naming a refused pose): a failure names
    the first row of ``reason`` while there is one.
    """
    later = consequent or {}
    if reason or later:
        if not drop_invalid:
            first = min(reason) if reason else min(later)
            raise DataError(f"{ctx.src}: row {line[first]}: {(reason or later)[first]}")
        both = {**later, **reason}
        ctx.report.dropped = [{"row": int(line[r]), "reason": both[r]} for r in sorted(both)]


def _point_rows(
    table: _Table, roles: _Roles, ctx: _Ctx, *, check_limits: bool
) -> tuple[dict[int, str], dict[str, Any]]:
    """Every check of the point rows at once; a row's reason is the first check it fails, in this order.

    Returns the reasons (row index: message) and what :func:`_point_data` builds from.
    """
    header, line, vals, empty = table.header, table.line, table.vals, table.empty
    col = {i: u for u, i in enumerate(table.used)}
    assert roles.position is not None
    ju, pu = [col[i] for i in roles.joints], [col[i] for i in roles.position]
    ou = [col[i] for i in roles.orientation or []]
    n_markers, N = len(pu) // 3, len(line)
    reason: dict[int, str] = dict(table.count_errors)
    ok = np.ones(N, dtype=bool)
    ok[list(reason)] = False
    E = empty[:, pu].reshape(N, n_markers, 3)
    seen = ~np.all(E, axis=2)  # (N, markers)
    partial = seen & np.any(E, axis=2)
    for r in np.flatnonzero(ok & partial.any(axis=1)).tolist():
        m = int(np.argmax(partial[r]))
        c = int(np.argmax(E[r, m]))
        reason[int(r)] = (
            f"column {header[roles.position[3 * m + c]]!r} is empty but the marker's other coordinates are not"
        )
    ok &= ~partial.any(axis=1)
    for r in np.flatnonzero(ok & ~seen.any(axis=1)).tolist():
        reason[int(r)] = "no marker position in this row"
    ok &= seen.any(axis=1)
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
    return reason, {"ok": ok, "q": q, "seen": seen}


def _limit_check(q: NDArray[np.float64], rows: NDArray[np.int64], roles: _Roles, ctx: _Ctx) -> LimitCheck:
    return check_joint_limits(
        q,
        ctx.model,
        joint_limits=ctx.joint_limits,
        rows=rows.tolist(),
        columns=[ctx.header[i] for i in roles.joints],
        source=ctx.src,
        angle_unit=ctx.au,
        length_unit=ctx.lu,
        drop_invalid=True,
    )


def _point_data(table: _Table, roles: _Roles, ctx: _Ctx, state: dict[str, Any]) -> Measurements | None:
    """The :class:`Measurements` of the rows that passed :func:`_point_rows` (None when none did)."""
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
    check_position_scale(P, source=src, length_unit=ctx.lu, max_position=ctx.max_position)
    check_angle_scale(Q, ctx.model, columns=[header[i] for i in roles.joints], source=src, angle_unit=ctx.au)
    orient = None
    if ou:
        o = vals[rows_of][:, ou]
        if len(ou) == 4:
            orient = Rotation.from_quat(o[:, [1, 2, 3, 0]] / np.linalg.norm(o, axis=1, keepdims=True)).as_matrix()
        else:  # URDF roll, pitch, yaw: Rz(yaw) Ry(pitch) Rx(roll)
            orient = Rotation.from_euler("ZYX", o[:, ::-1] * ctx.A).as_matrix()
    report.used += int(kept.size)
    meta = {"source": src, "rows": line[rows_of].tolist(), "units_read": dict(report.units), "markers": n_markers}
    time = vals[rows_of, col[roles.time[0]]] if roles.time else None
    marker = mm.astype(np.int64) if n_markers > 1 else None
    return Measurements(Q, P, time=time, command=None, meta=meta, orientation=orient, marker=marker)


# --------------------------------------------------------------------------- mixed files: planes, distances


def _subtable(table: _Table, idx: NDArray[np.int64]) -> _Table:
    """The rows ``idx`` (increasing) of a table, their errors renumbered."""
    new = {int(r): k for k, r in enumerate(idx)}
    pick = lambda errors: {new[r]: m for r, m in errors.items() if r in new}  # noqa: E731
    return replace(
        table,
        line=table.line[idx],
        vals=table.vals[idx],
        empty=table.empty[idx],
        count_errors=pick(table.count_errors),
        cell_errors=pick(table.cell_errors),
    )


def _integral(v: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which values are integers (pose ids, plane labels): finite, whole, within 2**53."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(v) & (v == np.round(v)) & (np.abs(v) < 2.0**53)


def _label(v: float) -> str:
    return f"{v:.0f}" if math.isfinite(v) and v == round(v) else f"{v:.17g}"


class _Rows:
    """A mixed file's rows being checked: each row's kind and the first reason it is refused for."""

    POINT, CONTACT, BARE, DISTANCE, UNREADABLE = "p", "c", "b", "d", "x"

    def __init__(self, table: _Table, roles: _Roles, ctx: _Ctx):
        self.table, self.roles, self.ctx = table, roles, ctx
        self.col = {i: u for u, i in enumerate(table.used)}
        N = len(table.line)
        filled = lambda cols: (~table.empty[:, [self.col[i] for i in cols]]).any(axis=1)  # noqa: E731
        is_d = filled(roles.pair[2:]) if roles.pair else np.zeros(N, dtype=bool)
        is_c = ~is_d & (filled([roles.plane]) if roles.plane is not None else False)
        is_p = ~is_d & ~is_c & (filled(roles.position) if roles.position else False)
        self.kind = np.full(N, self.BARE)
        self.kind[is_p], self.kind[is_c], self.kind[is_d] = self.POINT, self.CONTACT, self.DISTANCE
        self.reason: dict[int, str] = dict(table.count_errors)
        self.kind[list(self.reason)] = self.UNREADABLE
        self.consequent: dict[int, str] = {}  # refused because another row is

    def of(self, *kinds: str) -> NDArray[np.int64]:
        """The rows of these kinds not refused so far."""
        rows = np.flatnonzero(np.isin(self.kind, kinds))
        refused = [*self.reason, *self.consequent]
        return rows[~np.isin(rows, refused)] if refused else rows

    def refuse(self, rows: Any, message: str | Sequence[str]) -> None:
        """Give each row its first reason (one message for all, or one each)."""
        for k, r in enumerate(np.asarray(rows, dtype=np.int64).ravel()):
            self.reason.setdefault(int(r), message if isinstance(message, str) else message[k])

    def cells(self, kinds: Sequence[str], cols: Sequence[int], refuse_filled: bool, message: str) -> None:
        """Refuse the rows of ``kinds`` with a filled (``refuse_filled``) or else an empty cell among ``cols``."""
        if not cols:
            return
        rows = self.of(*kinds)
        E = self.table.empty[np.ix_(rows, np.array([self.col[i] for i in cols], dtype=np.intp))]
        bad = ~E if refuse_filled else E
        hit = bad.any(axis=1)
        where = np.argmax(bad, axis=1)
        names = [self.ctx.header[cols[c]] for c in where[hit]]
        self.refuse(rows[hit], [message.format(col=c) for c in names])

    def value(self, column: int | None) -> NDArray[np.float64]:
        assert column is not None
        return self.table.vals[:, self.col[column]]


def _row_rules(rows: _Rows) -> None:
    """Each kind holds the cells of its kind only, and every cell it needs."""
    r, P, C, B, D = rows.roles, rows.POINT, rows.CONTACT, rows.BARE, rows.DISTANCE
    others = r.joints + (r.position or []) + (r.orientation or []) + (r.time or []) + [r.pose, r.plane]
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
    rows.cells([P, C, B], pair[:2], True, f"column {{col!r}} holds a value, but column {dname!r} is empty")
    rows.cells([P, C, B], r.joints, False, "column {col!r} is empty; a pose row needs every joint value")
    rows.cells(
        [C],
        (r.position or []) + (r.orientation or []),
        True,
        "column {col!r} holds a value, but a plane contact row (column 'plane' filled) measures no position",
    )
    rows.cells([P], (r.orientation or []) + (r.time or []), False, "column {col!r} is empty")
    if r.pose is None:
        rows.refuse(rows.of(B), "nothing is measured in this row: no x, y, z, plane or distance")
    else:
        rows.cells(
            [B], [r.pose], False, "nothing is measured in this row: no x, y, z, plane, or pose id for a distance"
        )
    for k, msg in rows.table.cell_errors.items():  # unreadable cells (the point rows' are the point checks')
        if rows.kind[k] != P:
            rows.refuse([k], msg)


def _pose_ids(rows: _Rows) -> dict[float, int]:
    """The pose ids of the pose rows: integers, each given once. Returns id -> row."""
    assert rows.roles.pose is not None
    pose_rows = np.flatnonzero(np.isin(rows.kind, [rows.POINT, rows.CONTACT, rows.BARE]))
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


def _read_sets(table: _Table, roles: _Roles, ctx: _Ctx, drop_invalid: bool) -> MeasurementData:
    """A file with plane contacts or distances, and maybe points: every row checked, then the blocks built."""
    rows = _Rows(table, roles, ctx)
    _row_rules(rows)
    q = table.vals[:, [rows.col[i] for i in roles.joints]] * ctx.q_scale()
    poses = rows.of(rows.POINT, rows.CONTACT, rows.BARE)  # the one joint-limit check, on every pose row
    lc = _limit_check(q[poses], table.line[poses], roles, ctx)
    rows.refuse(poses[~lc.keep], [d["reason"] for d in lc.dropped])
    ctx.report.add_limit_check(lc)
    points = rows.of(rows.POINT)
    state = None
    if points.size:
        sub = _subtable(table, points)
        found, state = _point_rows(sub, roles, ctx, check_limits=False)
        rows.refuse(points[sorted(found)], [found[k] for k in sorted(found)])
    if roles.plane is not None:
        _contact_rules(rows, q)
    ends = None
    if roles.pair is not None:
        ends = _distance_rules(rows, _pose_ids(rows))
    _raise_or_drop(rows.reason, table.line, drop_invalid, ctx, rows.consequent)
    blocks: list[Any] = []
    if state is not None:
        pts = _point_data(_subtable(table, points), roles, ctx, state)
        blocks += [pts] if pts is not None else []
    if roles.plane is not None and rows.of(rows.CONTACT).size:
        contacts = _contacts(rows, q, drop_invalid)
        blocks += [contacts] if contacts is not None else []
    if ends is not None and (ends[:, 0] >= 0).any():
        blocks.append(_distances(rows, q, ends))
    if not blocks:
        raise DataError(f"{ctx.src}: no valid rows ({len(ctx.report.dropped)} dropped)")
    check_angle_scale(
        np.vstack([b.q for b in blocks]),
        ctx.model,
        columns=[ctx.header[i] for i in roles.joints],
        source=ctx.src,
        angle_unit=ctx.au,
    )
    ctx.report.blocks = {_BLOCK_NAME[type(b)]: len(b) for b in blocks}
    return blocks[0] if len(blocks) == 1 else blocks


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
    return PlaneContacts(q[kept], index.astype(np.int64), tuple(_label(v) for v in names), meta)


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
    return DistanceData(q[pose_rows], pairs, length, length_known=rows.roles.length_known, meta=meta)


_BLOCK_NAME: dict[type, str] = {Measurements: "points", PlaneContacts: "planes", DistanceData: "distances"}


def _blocks(data: Any, what: str = "data") -> list[Any]:
    """The blocks of ``data`` (one block or a list), at most one of each kind, in the order points, planes,
    distances."""
    blocks = list(data) if isinstance(data, (list, tuple)) else [data]
    kinds = [_BLOCK_NAME.get(type(b)) for b in blocks]
    if not blocks or None in kinds or len(set(kinds)) != len(kinds):
        got = ", ".join(type(b).__name__ for b in blocks) or "nothing"
        raise DataError(
            f"{what}= must be Measurements, PlaneContacts, DistanceData or a list of them (one of each), got {got}"
        )
    order = list(_BLOCK_NAME.values())
    return sorted(blocks, key=lambda b: order.index(_BLOCK_NAME[type(b)]))


def write_native(path: str | Path, data: Any, model: RobotModel | None = None, **meta: Any) -> Path:
    """Write measurements in the native ``.npz`` format (SI units, JSON metadata), atomically.

    Parameters
    ----------
    path : str or Path
    data : Measurements, PlaneContacts, DistanceData or list of them
        One block of each kind at most (:data:`MeasurementData`). A points-only file is as it
        always was; plane contacts add the arrays ``plane_q`` (N, n) and ``plane_index`` (N,),
        distances ``distance_q`` (P, n), ``distance_pairs`` (M, 2) and ``distance_length`` (M,),
        and the metadata then lists the ``blocks``.
    model : RobotModel, optional
        The robot measured (its name and joint names go into the metadata).
    **meta
        More metadata (device, date, noise, ...); must be JSON-serialisable.
    """
    p = Path(path)
    blocks = {_BLOCK_NAME[type(b)]: b for b in _blocks(data)}
    points = blocks.get("points")
    info = {
        "format": NATIVE_FORMAT,
        "version": NATIVE_VERSION,
        "units": {"length": "m", "angle": "rad"},
        **(dict(points.meta) if points is not None else {}),
        **meta,
    }
    if list(blocks) != ["points"]:
        info["blocks"] = list(blocks)
    if model is not None:
        info.update(robot=model.name, joint_names=list(model.joint_names))
    arrays: dict[str, Any] = {}
    if points is not None:
        arrays.update(q=points.q, position=points.position)
        for name in ("time", "command", "orientation", "marker"):
            if getattr(points, name) is not None:
                arrays[name] = getattr(points, name)
    if "planes" in blocks:
        c = blocks["planes"]
        arrays.update(plane_q=c.q, plane_index=c.plane)
        info["planes"] = {"names": list(c.names), "meta": dict(c.meta)}
    if "distances" in blocks:
        d = blocks["distances"]
        arrays.update(distance_q=d.q, distance_pairs=d.pairs, distance_length=d.length)
        info["distances"] = {"length_known": d.length_known, "meta": dict(d.meta)}
    arrays["meta"] = np.array(json.dumps(info, allow_nan=False))
    write_npz_atomic(p, arrays)
    return p


def _npz_arrays(path: str | Path, lim: Limits) -> dict[str, NDArray]:
    """The arrays of an ``.npz`` file, refusing pickles and more than ``max_data_bytes`` in all."""
    cap = lim.max_data_bytes
    with open_regular(path, "measurement file", cap, error=DataError, limit_name="max_data_bytes") as f:
        return npz_arrays(f, str(path), lim)


def npz_arrays(f: IO[bytes], src: str, lim: Limits, what: str = "robotcal measurement file") -> dict[str, NDArray]:
    """The arrays of an opened ``.npz`` file (or bytes in a ``BytesIO``), read as untrusted input.

    At most 64 entries, each a numpy array (``.npy``) without Python objects, and at most the
    ``max_data_bytes`` limit in all once decompressed (no zip bomb).

    Raises
    ------
    DataError
        Naming ``src`` and what is wrong.
    """
    cap = lim.max_data_bytes
    try:
        arrays: dict[str, NDArray] = {}
        total = 0
        with zipfile.ZipFile(f) as zf:
            infos = zf.infolist()
            if len(infos) > 64:
                raise DataError(f"{src}: {len(infos)} entries: not a {what}")
            for info in infos:
                if not info.filename.endswith(".npy"):
                    raise DataError(f"{src}: entry {info.filename!r} is not a numpy array")
                with zf.open(info) as m:
                    version = np.lib.format.read_magic(m)
                    read_header = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read_header(m)
                    if dtype.hasobject:
                        raise DataError(f"{src}: entry {info.filename!r} holds Python objects (pickles are refused)")
                    total += int(np.prod(shape, dtype=object)) * dtype.itemsize
                    if total > cap:
                        raise DataError(
                            f"{src}: the arrays hold more than the limit of {cap} bytes; {lim.hint('max_data_bytes')}"
                        )
                with zf.open(info) as m:
                    arrays[info.filename[:-4]] = np.lib.format.read_array(m, allow_pickle=False)
        return arrays
    except DataError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, RuntimeError) as e:
        raise DataError(f"{src}: not a readable .npz file ({' '.join(str(e).split())[:200]})") from None


_NATIVE_ARRAYS = {
    "points": ("q", "position"),
    "planes": ("plane_q", "plane_index"),
    "distances": ("distance_q", "distance_pairs", "distance_length"),
}


def _native_blocks(arrays: dict[str, NDArray], meta: dict[str, Any], src: str) -> list[Any]:
    """The blocks of a native file's arrays and metadata (``blocks`` absent: points only)."""
    kinds = meta.get("blocks", ["points"])
    if not (isinstance(kinds, list) and kinds and all(k in _NATIVE_ARRAYS for k in kinds)):
        raise DataError(f"{src}: meta 'blocks' {short(kinds)} is not a list of {', '.join(_NATIVE_ARRAYS)}")
    for k in (k for kind in kinds for k in _NATIVE_ARRAYS[kind]):
        if k not in arrays:
            raise DataError(f"{src}: the array {k!r} is missing")
    for k, a in arrays.items():
        if a.dtype.kind not in ("f", "i", "u") and not (k == "marker" and a.dtype.kind == "b"):
            raise DataError(f"{src}: the array {k!r} holds {a.dtype} values, not real numbers")
    blocks: list[Any] = []
    try:
        if "points" in kinds:
            blocks.append(
                Measurements(
                    arrays["q"],
                    arrays["position"],
                    time=arrays.get("time"),
                    command=arrays.get("command"),
                    meta=meta,
                    orientation=arrays.get("orientation"),
                    marker=arrays.get("marker"),
                )
            )
        if "planes" in kinds:
            info: dict[str, Any] = meta["planes"] if isinstance(meta.get("planes"), dict) else {}
            names = info.get("names")
            if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
                raise DataError("meta 'planes' has no list of plane 'names'")
            blocks.append(PlaneContacts(arrays["plane_q"], arrays["plane_index"], tuple(names), info.get("meta", {})))
        if "distances" in kinds:
            info = meta["distances"] if isinstance(meta.get("distances"), dict) else {}
            known = info.get("length_known", True)
            if not isinstance(known, bool):
                raise DataError("meta 'distances' 'length_known' is not true or false")
            blocks.append(
                DistanceData(
                    arrays["distance_q"],
                    arrays["distance_pairs"],
                    arrays["distance_length"],
                    length_known=known,
                    meta=info.get("meta", {}),
                )
            )
    except (DataError, ValueError, TypeError) as e:
        raise DataError(f"{src}: {' '.join(str(e).split())[:200]}") from None
    return blocks


def read_native(
    path: str | Path, model: RobotModel | None = None, *, joint_limits: str = "warn", limits: Limits | None = None
) -> tuple[Any, ReadReport]:
    """Read a native ``.npz`` measurement file; checks it against ``model`` when given.

    ``joint_limits`` is as for :func:`read_csv`; a native file's rows are numbered from 0.
    Returns what :func:`write_native` was given: :class:`Measurements` for a points file, else
    the one block or the list of blocks (points, plane contacts, distances).

    The file must be a regular file within ``limits`` (file size, and the arrays' total size:
    no zip bomb); object arrays (pickles) are refused.
    """
    p = Path(path)
    src = str(p)
    arrays = _npz_arrays(p, current_limits(limits))
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, ValueError, RecursionError):
        meta = None
    if not isinstance(meta, dict):
        raise DataError(f"{src}: no valid 'meta' entry: not a robotcal measurement file")
    if meta.get("format") != NATIVE_FORMAT:
        raise DataError(f"{src}: format {short(meta.get('format'))} is not {NATIVE_FORMAT!r}")
    names = meta.get("joint_names")
    if names is not None and not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        raise DataError(f"{src}: meta 'joint_names' is not a list of names")
    blocks = _native_blocks(arrays, meta, src)
    q = np.vstack([b.q for b in blocks]) if len({b.q.shape[1] for b in blocks}) == 1 else None
    if q is None:
        raise DataError(f"{src}: the blocks hold different numbers of joints")
    if model is not None:
        if q.shape[1] != model.n_joints:
            raise DataError(f"{src}: {q.shape[1]} joints in the file, model {model.name!r} has {model.n_joints}")
        if names and list(names) != list(model.joint_names):
            raise DataError(
                f"{src}: joint names {short(names, 200)} differ from those of model {model.name!r} "
                f"{list(model.joint_names)}"
            )
    rows = sum(len(b) for b in blocks)
    points = blocks[0] if isinstance(blocks[0], Measurements) else None
    report = ReadReport(
        path=src,
        rows=rows,
        used=rows,
        units={"length": "m", "angle": "rad"},
        columns={
            "joints": list(meta.get("joint_names", [])),
            "position": ["x", "y", "z"] if points is not None else [],
            "orientation": ["R"] if points is not None and points.orientation is not None else [],
        },
    )
    if "blocks" in meta:
        report.blocks = {_BLOCK_NAME[type(b)]: len(b) for b in blocks}
    if model is not None:
        report.add_limit_check(check_joint_limits(q, model, joint_limits=joint_limits, source=src))
    return (blocks[0] if len(blocks) == 1 else blocks), report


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
    distances, or a list of blocks (:data:`MeasurementData`): the file then has the columns of
    its kinds (``plane``; ``pose, pose_a, pose_b, distance``), one row per point, contact,
    distance pose and distance (see the module docstring). Distances of an unknown bar length
    (``length_known=False``) go into a ``distance_change`` column instead of ``distance``. Plane
    names must be integers. Values are written with 17 significant digits: a file in m and rad
    reads back to the same numbers, bit for bit.
    """
    from robotcal.io._files import write_text_atomic

    L, A = LENGTH_UNITS[length_unit], ANGLE_UNITS[angle_unit]
    cols = columns or {}
    jn = list(cols.get("joints", model.joint_names))
    q_unit = np.array([A if j.revolute else L for j in model.independent_joints])
    units = f"# units: length={length_unit} angle={angle_unit}"
    if isinstance(data, Measurements):
        pn = list(cols.get("position", ["x", "y", "z"]))
        lines = [units, ",".join(jn + pn)]
        q = data.q / q_unit
        lines += [",".join(f"{v:.17g}" for v in np.concatenate([qk, pk / L])) for qk, pk in zip(q, data.position)]
        return write_text_atomic(path, "\n".join(lines) + "\n")
    blocks = {_BLOCK_NAME[type(b)]: b for b in _blocks(data)}
    known = "distances" not in blocks or blocks["distances"].length_known
    dname = _PAIR[2] if known else _CHANGE  # changes from an unknown bar length: distance_change
    header = (["pose"] if "distances" in blocks else []) + jn
    header += ["x", "y", "z"] if "points" in blocks else []
    header += ["plane"] if "planes" in blocks else []
    header += [*_PAIR[:2], dname] if "distances" in blocks else []
    at = {h: i for i, h in enumerate(header)}
    table: list[list[str]] = []

    def add(cells: dict[str, Any]) -> None:
        row = [""] * len(header)
        for k, v in cells.items():
            row[at[k]] = v if isinstance(v, str) else f"{v:.17g}"
        table.append(row)

    fmt = lambda q: dict(zip(jn, q / q_unit))  # noqa: E731
    if "points" in blocks:
        for qk, pk in zip(blocks["points"].q, blocks["points"].position / L):
            add({**fmt(qk), "x": pk[0], "y": pk[1], "z": pk[2]})
    if "planes" in blocks:
        c = blocks["planes"]
        bad = [n for n in c.names if not re.fullmatch(r"-?[0-9]+", n)]
        if bad:
            raise DataError(f"plane contacts: plane {bad[0]!r}: a CSV names planes by integers; write a .npz file")
        for qk, k in zip(c.q, c.plane):
            add({**fmt(qk), "plane": c.names[k]})
    if "distances" in blocks:
        d = blocks["distances"]
        for k, qk in enumerate(d.q):
            add({"pose": str(k + 1), **fmt(qk)})
        for (a, b), length in zip(d.pairs, d.length / L):
            add({"pose_a": str(a + 1), "pose_b": str(b + 1), dname: length})
    lines = [units, ",".join(header)] + [",".join(r) for r in table]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def write_poses(
    path: str | Path, q: NDArray[np.float64], model: RobotModel, *, angle_unit: str = "rad", comment: str = ""
) -> Path:
    """Write joint configurations (K, n) as a poses CSV: a comment, a ``# units:`` line, joint names."""
    from robotcal.io._files import write_text_atomic

    A = ANGLE_UNITS[angle_unit]
    scale = np.array([1.0 / A if j.revolute else 1.0 for j in model.independent_joints])
    lines = ([f"# {comment}"] if comment else []) + [
        f"# units: angle={angle_unit} length=m",
        ",".join(model.joint_names),
    ]
    lines += [",".join(f"{v:.12g}" for v in row) for row in np.asarray(q) * scale]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def read_poses(
    path: str | Path,
    model: RobotModel,
    *,
    joint_limits: str = "warn",
    warnings: list[str] | None = None,
    limits: Limits | None = None,
) -> NDArray[np.float64]:
    """Joint configurations (K, n), SI, of a poses CSV (``robotcal poses`` output).

    ``joint_limits`` is as for :func:`read_csv`; the warning about values accepted beyond a
    limit is appended to ``warnings`` when a list is given.

    Parameters
    ----------
    path : str or Path
        A regular file within ``limits`` (see :func:`read_csv`).
    model : RobotModel
    limits : robotcal.core._safe_io.Limits, optional

    Raises
    ------
    DataError
        Naming the file and the row: missing file, wrong header, non-numeric or non-finite
        values, a wrong count, values outside the joint limits.
    """
    src = str(Path(path))

    def choose(header: list[str], line_no: int) -> tuple[list[int], set[int]]:
        if header != list(model.joint_names):
            raise DataError(
                f"{src}: line {line_no}: header {_listing(header)!r} is not the joint names {list(model.joint_names)}"
            )
        return list(range(len(header))), set()

    try:
        table = _read_table(path, "poses file", choose, limits)
    except DataError as e:
        if "no data rows" in str(e) or "the file is empty" in str(e):
            raise DataError(f"{src}: a poses file needs a header of joint names and at least one row") from None
        raise
    for r, msg in sorted({**table.cell_errors, **table.count_errors}.items())[:1]:
        raise DataError(f"{src}: row {table.line[r]}: {msg}")
    A = ANGLE_UNITS[table.declared.get("angle", "rad")]
    L = LENGTH_UNITS[table.declared.get("length", "m")]
    q = table.vals * np.array([A if j.revolute else L for j in model.independent_joints])
    lc = check_joint_limits(
        q,
        model,
        joint_limits=joint_limits,
        rows=table.line.tolist(),
        source=src,
        angle_unit=table.declared.get("angle", "rad"),
        length_unit=table.declared.get("length", "m"),
    )
    if lc.warning and warnings is not None:
        warnings.append(lc.warning)
    check_angle_scale(q, model, source=src, angle_unit=table.declared.get("angle", "rad"))  # in every mode, as read_csv
    return q
