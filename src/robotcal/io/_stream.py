"""A CSV points file read as a stream of :class:`~robotcal.measure.Measurements` chunks, in bounded memory.

:func:`stream_csv` reads what :func:`~robotcal.io.read_csv` reads from a file of points (joint values and
``x, y, z``, or several markers, orientations, times and covariates; not plane contacts, distances or a
registered type, whose rows name each other across the file), with the same options, checks and messages,
``chunk`` rows at a time: the bounded table reader (:mod:`robotcal.io._table`) hands out tables of ``chunk``
data rows, and each goes through the point rows' checks (:func:`~robotcal.io._points._point_rows`) and
becomes one :class:`Measurements` (:func:`~robotcal.io._points._point_data`). Memory holds one 8 MiB read
block and one chunk, plus what the checks of the whole file need:

* a repeated pose (the joint values of an earlier row, in any earlier chunk) is found by a 128-bit
  fingerprint of each pose kept, 24 bytes a row (24 MB for 10^6 rows); two different poses share a
  fingerprint with a probability of about N^2 / 2^129;
* the checks of a whole column, positions beyond ``max_position``
  (:func:`~robotcal.measure.check_position_scale`), degrees read as radians
  (:func:`~robotcal.measure.check_angle_scale`) and degrees Celsius read as kelvin, keep a few numbers
  per column and are decided at the end of the pass, before it ends: the last chunk is handed out, then
  the pass raises. A consumer (``identify_chunked``) has nothing final before the pass is complete.

A bad row fails the pass at its chunk, with the message the whole-file reader gives (file, row, column);
with ``drop_invalid=True`` it is dropped and listed in the pass's :class:`ReadReport`, never skipped
silently. A ``# units:`` line must come before the data rows it would apply to: one met after the first
chunk, declaring what the first chunk was read without, is an error naming its line (the whole-file
reader applies it to every row). Each call of the stream (``stream()``, or ``iter(stream)``) is a fresh
pass over the file, giving the same chunks; :attr:`CsvStream.report` is the report of the first pass
read to its end. A stream reads one version of its file: a pass finding it changed (size,
modification time) since the first complete pass, or while it reads it, is an error. With
``spill=True`` the first complete pass also writes its chunks (their arrays and meta, ``.npy``) to an
anonymous temporary file, and the later passes read them from there: a pass of identification then
costs a read of about 90 bytes a point instead of parsing the CSV again.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import DataError, Limits, current_limits, open_regular
from robotcal.io._datafiles import _noted, no_valid_rows
from robotcal.io._points import _from_arrays, _point_data, _point_rows, _to_arrays, check_kelvin
from robotcal.io._registry import _plugins
from robotcal.io._roles import ReadReport, _columns, _csv_roles, _csv_units, _Ctx, _raise_or_drop, _Roles
from robotcal.io._table import _Table, _TableReader
from robotcal.measure import (
    MAX_LISTED,
    MAX_POSITION_M,
    REVOLUTE_TOLERANCE,
    LimitCheck,
    Measurements,
    check_angle_scale,
    check_position_scale,
)
from robotcal.model import RobotModel

__all__ = ["STREAM_ROWS", "CsvStream", "stream_csv"]

STREAM_ROWS = 5_000
"""Rows per chunk by default (the chunk of :func:`~robotcal.identification.identify_chunked`)."""

_SEEDS = (np.uint64(0x9E3779B97F4A7C15), np.uint64(0xD1B54A32D192ED03))


def _mix(z: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """The splitmix64 finaliser, element-wise (wrapping uint64 arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _fingerprints(q: NDArray[np.float64]) -> NDArray[np.uint64]:
    """Two 64-bit hashes (N, 2) of each row of ``q`` (N, n): equal rows (``-0.0 == 0.0``) hash equal."""
    v = np.ascontiguousarray(q + 0.0).view(np.uint64)
    out = np.empty((len(q), 2), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for s, seed in enumerate(_SEEDS):
            h = np.full(len(q), seed, dtype=np.uint64)
            for c in range(v.shape[1]):
                h = _mix(h ^ v[:, c])
            out[:, s] = h
    return out


@dataclass(kw_only=True)
class _Seen:
    """The poses kept so far, by fingerprint: levels of sorted arrays (a level merged into the one before
    while it is at least as long), so that a pass of N rows costs O(N log N)."""

    levels: list[list[NDArray[Any]]] = field(default_factory=list)  # each [hash 1 sorted, hash 2, line]

    def first(self, keys: NDArray[np.uint64]) -> NDArray[np.int64]:
        """The file line of the earlier pose of each key (N, 2), or -1."""
        out = np.full(len(keys), -1, dtype=np.int64)
        for h1, h2, line in self.levels:
            i = np.minimum(np.searchsorted(h1, keys[:, 0]), len(h1) - 1)
            hit = (h1[i] == keys[:, 0]) & (h2[i] == keys[:, 1])
            out[hit] = line[i[hit]]
        return out

    def add(self, keys: NDArray[np.uint64], line: NDArray[np.int64]) -> None:
        order = np.argsort(keys[:, 0], kind="stable")
        self.levels.append([keys[order, 0], keys[order, 1], line[order]])
        while len(self.levels) > 1 and len(self.levels[-2][0]) <= len(self.levels[-1][0]):
            b, a = self.levels.pop(), self.levels.pop()
            merged: list[NDArray[Any]] = []
            for j in range(3):  # one array at a time, each freed once merged: about 48 bytes a row at the peak
                both = np.concatenate([a[j], b[j]])
                if j == 0:
                    order = np.argsort(both, kind="stable")  # two sorted runs: a linear merge
                merged.append(both[order])
                del both
                a[j] = b[j] = merged[-1][:0]
            self.levels.append(merged)


@dataclass(kw_only=True)
class _Column:
    """What the checks of whole columns need of the rows kept so far: the largest position, and per joint
    column the signed value of largest magnitude, the count of values beyond 2 pi (at most 2) and one of them."""

    rows: int = 0
    position: float = 0.0
    temperature: float = float("inf")
    extreme: NDArray[np.float64] | None = None
    beyond: NDArray[np.int64] | None = None
    some: NDArray[np.float64] | None = None

    def add(self, m: Measurements) -> None:
        q = m.q
        if not len(q):
            return
        self.rows += len(q)
        self.position = max(self.position, float(np.abs(m.position).max()))
        if "temperature" in m.covariates:  # in K: read in K by default, the lowest is the file's value
            self.temperature = min(self.temperature, float(np.min(m.covariates["temperature"])))
        k = np.argmax(np.abs(q), axis=0)
        big = q[k, np.arange(q.shape[1])]
        far = np.abs(q) > 2 * np.pi + REVOLUTE_TOLERANCE
        first = q[np.argmax(far, axis=0), np.arange(q.shape[1])]
        if self.extreme is None or self.beyond is None or self.some is None:
            self.extreme, self.beyond, self.some = big, np.zeros(q.shape[1], np.int64), np.zeros(q.shape[1])
        self.extreme = np.where(np.abs(big) > np.abs(self.extreme), big, self.extreme)
        self.some = np.where((self.beyond == 0) & far.any(axis=0), first, self.some)
        self.beyond = np.minimum(self.beyond + far.sum(axis=0), 2)

    def summary(self) -> NDArray[np.float64]:
        """Rows on which :func:`check_angle_scale` decides as on every row kept (1 or 2 rows)."""
        assert self.extreme is not None and self.beyond is not None and self.some is not None
        if self.rows == 1:
            return self.extreme[None]
        return np.vstack([np.where(self.beyond >= 2, self.some, 0.0), self.extreme])


@dataclass(kw_only=True)
class _Pass:
    """One pass over the file: its context, roles, report, and the state of the whole-file checks."""

    ctx: _Ctx
    roles: _Roles
    drop_invalid: bool
    units_at: dict[str, tuple[int, str]]
    seen: _Seen = field(default_factory=_Seen)
    columns: _Column = field(default_factory=_Column)
    limits: LimitCheck | None = None


class CsvStream:
    """A CSV points file as chunks of :class:`Measurements` (see the module docstring).

    Calling it (or iterating it) starts a pass over the file: an iterator of the chunks, each of at
    most ``chunk`` rows of the file (fewer when rows are dropped), in SI units. ``report`` is the
    :class:`ReadReport` of the first pass read to its end (None before). With ``spill``, that pass
    also writes its chunks to an anonymous temporary file, from which the later passes read them.
    """

    def __init__(
        self, path: str | Path, model: RobotModel, chunk: int, names: dict[str, Sequence[str] | None],
        options: tuple, limits: Limits | None, spill: bool = False,
    ) -> None:  # fmt: skip
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise DataError(f"chunk= must be a positive number of rows, got {chunk!r}")
        self.path, self.model, self.chunk, self.names, self.options = Path(path), model, chunk, names, options
        self.limits, self.spill = limits, spill
        self.report: ReadReport | None = None
        self._version: tuple[int, ...] | None = None  # the file read by the first complete pass
        self._spilled: tuple[Any, int] | None = None  # its chunks (a temporary file) and their count

    def __call__(self) -> Iterator[Measurements]:
        return self._pass()

    def __iter__(self) -> Iterator[Measurements]:
        return self._pass()

    def close(self) -> None:
        """Remove the temporary file of the chunks (a later pass reads the CSV file again)."""
        if self._spilled is not None:
            self._spilled[0].close()
            self._spilled = None

    def _pass(self) -> Iterator[Measurements]:
        now = _version(self.path)
        if self._version is not None and now != self._version:
            raise DataError(
                f"{self.path}: the file changed since the first pass over it (size or modification time); a stream "
                "reads one version of its file"
            )
        if self._spilled is not None:
            yield from _replay(*self._spilled)
            return
        # kept open after the pass (the later passes read it), closed by close() or when the pass fails
        spill = tempfile.TemporaryFile(prefix="robotcal-stream-") if self.spill else None  # noqa: SIM115
        count = 0
        try:
            for data in self._read():
                if spill is not None:
                    _write_chunk(spill, data)
                count += 1
                yield data
            if _version(self.path) != now:
                raise DataError(f"{self.path}: the file changed while it was read")
        except BaseException:  # an error, or a pass left before its end: no spill of a part
            if spill is not None:
                spill.close()
            raise
        self._version = now
        if spill is not None:
            self._spilled = (spill, count)

    def _read(self) -> Iterator[Measurements]:
        src, lim = str(self.path), current_limits(self.limits)
        got: list[_Roles] = []

        def choose(header: list[str], line_no: int) -> tuple[list[int], set[int]]:
            got.append(_csv_roles(header, line_no, self.model, self.names, src, _plugins()))
            if got[0].sets:
                raise DataError(
                    f"{src}: line {line_no}: a streamed file holds points only (joint values and positions); this "
                    "one has plane, distance or registered-type columns, whose rows name each other: read it whole"
                )
            return got[0].used, got[0].may_be_empty

        state: _Pass | None = None
        with open_regular(self.path, "measurement file", lim.max_data_bytes, error=DataError,
                          limit_name="max_data_bytes") as f:  # fmt: skip
            for table in _TableReader(src, "measurement file", lim, choose).stream(f, self.chunk):
                state = state or self._start(table, got[0])
                data = _chunk(table, state)
                if data is not None:
                    yield data
        assert state is not None  # the reader refuses a file without data rows
        self.report = _finish(state, self.model)

    def _start(self, table: _Table, roles: _Roles) -> _Pass:
        """The context of a pass, from its first table (the header and the units declared before it)."""
        length_unit, angle_unit, drop_invalid, joint_limits, max_position = self.options
        src = str(self.path)
        lu, au = _csv_units(table, length_unit, angle_unit, src)
        cu: dict[str, str] = {k: table.declared[k] for k in ("temperature", "time") if k in table.declared}
        report = ReadReport(path=src, units={"length": lu, "angle": au, **cu}, columns=_columns(roles, table.header))
        report.warnings.extend(roles.ignored.values())
        ctx = _Ctx(src=src, model=self.model, header=table.header, lu=lu, au=au, joint_limits=joint_limits,
                   max_position=max_position, report=report, covariate_units=cu)  # fmt: skip
        return _Pass(ctx=ctx, roles=roles, drop_invalid=drop_invalid, units_at=dict(table.declared_at))


def _version(path: Path) -> tuple[int, ...]:
    """What tells one version of a file from another: device, inode, size, modification time (ns)."""
    try:
        st = path.stat()
    except OSError as e:
        raise DataError(f"{path}: cannot be read ({e.strerror})") from None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def _write_chunk(f: Any, data: Measurements) -> None:
    """One chunk to the spill file: a JSON head (its arrays' names and its meta), then each array (.npy)."""
    arrays, meta = _to_arrays(data)
    head = json.dumps({"arrays": list(arrays), "meta": meta}).encode("utf-8")
    np.save(f, np.frombuffer(head, dtype=np.uint8), allow_pickle=False)
    for name in arrays:
        np.save(f, arrays[name], allow_pickle=False)


def _replay(f: Any, count: int) -> Iterator[Measurements]:
    """The ``count`` chunks of a spill file, one at a time."""
    f.seek(0)
    for _ in range(count):
        head = json.loads(np.load(f, allow_pickle=False).tobytes().decode("utf-8"))
        arrays = {name: np.load(f, allow_pickle=False) for name in head["arrays"]}
        yield _from_arrays(arrays, {}, head["meta"])


def _chunk(table: _Table, s: _Pass) -> Measurements | None:
    """The Measurements of one table of the stream (None when every row was dropped); its rows recorded."""
    for key, (line_no, val) in table.declared_at.items():
        if s.units_at.get(key) != (line_no, val):
            raise DataError(
                f"{s.ctx.src}: line {line_no}: a '# units:' line ({key}={val}) after data rows already streamed; "
                "in a streamed file the units are declared before the data"
            )
    report = s.ctx.report
    s.ctx.report = ReadReport(path=report.path, units=report.units)  # this chunk's; merged below
    reason, state = _point_rows(table, s.roles, s.ctx, check_limits=True)
    _repeats(table, s, reason, state)
    _raise_or_drop(reason, table.line, s.drop_invalid, s.ctx)
    data = _point_data(table, s.roles, s.ctx, state, scale_checks=False) if state["ok"].any() else None
    if data is not None:
        s.seen.add(_fingerprints(state["q"][state["ok"]]), table.line[state["ok"]])
        s.columns.add(data)
    part, s.ctx.report = s.ctx.report, report
    report.rows += len(table.line)
    report.used += part.used
    report.dropped += part.dropped
    report.missing_markers += part.missing_markers
    s.limits = _merged(s.limits, part.joint_limits, report.path)
    return None if data is None else _noted(data, s.roles.ignored)


def _repeats(table: _Table, s: _Pass, reason: dict[int, str], state: dict[str, Any]) -> None:
    """Refuse the rows that repeat a pose of an earlier chunk (the chunk's own repeats are refused already); a
    repeat is named before a quaternion that is not of unit norm, as the whole-file reader names it."""
    cand = np.union1d(np.flatnonzero(state["ok"]), state["quaternion"])
    earlier = s.seen.first(_fingerprints(state["q"][cand]))
    for r, line in zip(cand[earlier >= 0].tolist(), earlier[earlier >= 0].tolist()):
        reason[int(r)] = f"the joint values repeat row {line} (a duplicated pose)"
    state["ok"][cand[earlier >= 0]] = False


def _merged(acc: LimitCheck | None, part: dict[str, Any], src: str) -> LimitCheck | None:
    """The joint-limit check of the rows so far and one chunk's (its ``to_dict``)."""
    if not part:
        return acc
    if acc is None:
        acc = LimitCheck(mode=part["mode"], tolerance=dict(part["tolerance"]), source=src)
    acc.beyond = (acc.beyond + list(part["beyond"]))[:MAX_LISTED]
    acc.beyond_count += int(part["beyond_count"])
    return acc


def _finish(s: _Pass, model: RobotModel) -> ReadReport:
    """The whole-file checks at the end of a pass; its report."""
    report, ctx = s.ctx.report, s.ctx
    if s.limits is not None:
        report.add_limit_check(s.limits)
    if not report.used:
        raise no_valid_rows(ctx.src, report.dropped)
    check_position_scale(np.array([s.columns.position]), source=ctx.src, length_unit=ctx.lu,
                         max_position=ctx.max_position)  # fmt: skip
    columns = [ctx.header[i] for i in s.roles.joints]
    check_angle_scale(s.columns.summary(), model, columns=columns, source=ctx.src, angle_unit=ctx.au)
    if s.columns.temperature < float("inf"):
        check_kelvin(s.columns.temperature, ctx.covariate_units.get("temperature"), ctx.src)
    return report


def stream_csv(
    path: str | Path,
    model: RobotModel,
    *,
    chunk: int = STREAM_ROWS,
    joints: Sequence[str] | None = None,
    position: Sequence[str] | None = None,
    orientation: Sequence[str] | None = None,
    length_unit: str | None = None,
    angle_unit: str | None = None,
    drop_invalid: bool = False,
    joint_limits: str = "warn",
    max_position: float = MAX_POSITION_M,
    limits: Limits | None = None,
    spill: bool = False,
) -> CsvStream:
    """A CSV points file as a re-readable stream of :class:`Measurements` chunks, in memory bounded by ``chunk``.

    Parameters
    ----------
    path : str or Path
        A regular file of at most ``limits.max_data_bytes`` (the limit bounds the file, not the memory:
        raise it for a large stream).
    model : RobotModel
        The robot measured.
    chunk : int
        Data rows of the file per chunk (a chunk holds fewer when rows are dropped).
    joints, position, orientation, length_unit, angle_unit, drop_invalid, joint_limits, max_position, limits
        As :func:`~robotcal.io.read_csv`.
    spill : bool
        Keep the chunks of the first complete pass in an anonymous temporary file of the temporary
        folder (``TMPDIR``; about 90 bytes a point; removed by :meth:`CsvStream.close` or at exit), from
        which the later passes read them instead of parsing the CSV again.

    Returns
    -------
    CsvStream
        Call or iterate it for a pass over the file; nothing is read before.

    Raises
    ------
    DataError
        ``chunk=`` not a positive integer; during a pass, what :func:`~robotcal.io.read_csv` raises, naming
        the file, the row and the column, and a file of plane contacts, distances or a registered type.
    """
    names = {"joints": joints, "position": position, "orientation": orientation}
    options = (length_unit, angle_unit, drop_invalid, joint_limits, max_position)
    return CsvStream(path, model, chunk, names, options, limits, spill)
