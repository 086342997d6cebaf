"""The bounded CSV table reader under every measurement and poses file.

A file is read within the bounds of :mod:`robotcal.core._safe_io` (regular files only; size, line
length, column count), in 8 MiB blocks: a block of plain numbers is validated at once and parsed
by numpy; any other block goes through an exact line-by-line path. Lines starting with ``#`` are
comments, and a comment ``# units: ...`` declares units; the first other line is the header.
What the columns mean is the callers' (:mod:`robotcal.io._roles`): the reader is given a
:data:`Chooser` that picks the columns it parses.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import (
    ANGLE_UNITS,
    LENGTH_UNITS,
    NUMBER,
    TEMPERATURE_UNITS,
    TIME_UNITS,
    DataError,
    Limits,
    current_limits,
    open_regular,
    parse_number,
    short,
)


def _units_line(text: str, path: str, line_no: int) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, val in re.findall(r"(length|angle|position|distance|temperature|time)\s*[=:]\s*([A-Za-z]+)", text):
        tables: dict[str, Any] = {"angle": ANGLE_UNITS, "temperature": TEMPERATURE_UNITS, "time": TIME_UNITS}
        table = tables.get(key, LENGTH_UNITS)
        if val not in table:
            raise DataError(f"{path}: line {line_no}: unknown {key} unit {val!r}; use one of {', '.join(table)}")
        if out.get(key, val) != val:
            raise DataError(f"{path}: line {line_no}: {key} unit {val!r} contradicts {out[key]!r} on the same line")
        out[key] = val
    if not out:
        raise DataError(
            f"{path}: line {line_no}: a units line needs length=m|mm|cm and/or angle=rad|deg "
            "(position= and distance= may name the length unit of those columns; temperature=K|degC and "
            "time=s|min|h the units of the covariates)"
        )
    return out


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
        self.taken = 0  # rows handed out by stream()
        self.block = _BLOCK  # bytes read at a time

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
        """The table of the open file ``f``, read in blocks within the limits."""
        for _ in self._blocks(f):
            pass
        return self._assemble()

    def stream(self, f: Any, rows: int) -> Iterator[_Table]:
        """The tables of ``rows`` consecutive data rows each (the last may be shorter) of the open file ``f``.

        Memory holds one read block and one table of ``rows`` rows, whatever the file's size; each
        table's errors are numbered by its own rows, as :meth:`read`'s are. The read block is about
        256 bytes a row of a table (at least 64 KiB, at most the 8 MiB of :meth:`read`)."""
        self.block = min(self.block, max(2**16, 256 * rows))
        for _ in self._blocks(f):
            while self.n_rows >= rows:
                yield self._take(rows)
        while self.n_rows:
            yield self._take(rows)

    def _take(self, rows: int) -> _Table:
        """The first ``rows`` rows read and not yet taken; the others stay for the next table."""
        table = self._assemble()
        self.n_rows, self.count_errors, self.cell_errors = 0, {}, {}
        if len(table.line) <= rows:
            self.taken += len(table.line)
            return table
        line = table.line
        self.parts = [(line[rows:], table.vals[rows:], table.empty[rows:])]
        self.n_rows = len(line) - rows
        self.count_errors = {int(line[r]): m for r, m in table.count_errors.items() if r >= rows}
        self.cell_errors = {int(line[r]): m for r, m in table.cell_errors.items() if r >= rows}
        self.taken += rows
        head = lambda errors: {r: m for r, m in errors.items() if r < rows}  # noqa: E731
        return replace(table, line=line[:rows], vals=table.vals[:rows], empty=table.empty[:rows],
                       count_errors=head(table.count_errors), cell_errors=head(table.cell_errors))  # fmt: skip

    def _blocks(self, f: Any) -> Iterator[None]:
        """Read ``f`` within the limits, one block of whole lines at a time (a step after each block)."""
        cap, line_no, buf, total, first = self.lim.max_data_bytes, 1, b"", 0, True
        while True:
            data = f.read(self.block)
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
                yield
            if len(buf) > self.lim.max_line_bytes:
                raise DataError(
                    f"{self.src}: line {line_no}: longer than the limit of {self.lim.max_line_bytes} bytes; "
                    f"{self.lim.hint('max_line_bytes')}"
                )
            if not data:
                break
        if self.header is None:
            raise DataError(f"{self.src}: the file is empty (no header and no data rows)")
        if not (self.n_rows or self.taken):
            raise DataError(f"{self.src}: no data rows after the header")

    def _assemble(self) -> _Table:
        """The table of the blocks read, one block at a time (so that the memory is not held twice)."""
        u = len(self.used)
        line = np.empty(self.n_rows, dtype=np.int64)
        vals = np.empty((self.n_rows, u))
        empty = np.empty((self.n_rows, u), dtype=bool)
        k = 0
        self.parts.reverse()
        while self.parts:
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
        assert self.header is not None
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


def _listing(header: list[str], n: int = 20) -> str:
    names = [h if h.isprintable() and len(h) <= 40 else short(h) for h in header[:n]]  # no control characters
    return ", ".join(names) + (f", ... ({len(header)} columns)" if len(header) > n else "")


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
