"""The rows of a mixed CSV measurement file: each row's kind (a point, a plane contact, a distance, a
registered type's row, or a bare pose), and the first reason each is refused for.

A row is of the first kind whose key columns it fills: the kinds whose rows hold no joint values
(distances) first, then the others, the last registered first (points, the base kind, last). The
rules each kind sets on its cells are its own (:class:`robotcal.io._columns.CsvRules`); the rule all
pose rows share (every joint value) and the rule on bare rows are here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.io._columns import CsvRules
from robotcal.io._roles import _Ctx, _Roles
from robotcal.io._table import _Table


class _Rows:
    """A mixed file's rows being checked: each row's kind and the first reason it is refused for.

    ``kinds`` are the (block name, rules) of the kinds the file has, in the registry's order.
    """

    POINT, CONTACT, DISTANCE, BARE, UNREADABLE = "points", "planes", "distances", "", "!"

    def __init__(self, table: _Table, roles: _Roles, ctx: _Ctx, kinds: Sequence[tuple[str, CsvRules]]):
        self.table, self.roles, self.ctx = table, roles, ctx
        self.col = {i: u for u, i in enumerate(table.used)}
        self.pose_kinds = [name for name, rules in kinds if rules.poses]
        N = len(table.line)
        width = max([len(self.UNREADABLE), *(len(name) for name, _ in kinds)])
        self.kind = np.full(N, self.BARE, dtype=f"<U{width}")
        taken = np.zeros(N, dtype=bool)
        precedence = [k for k in kinds if not k[1].poses] + [k for k in kinds if k[1].poses][::-1]
        for name, rules in precedence:
            cols = rules.key(roles)
            mine = ~taken & (~table.empty[:, [self.col[i] for i in cols]]).any(axis=1)
            self.kind[mine] = name
            taken |= mine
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


def _row_rules(rows: _Rows, kinds: Sequence[tuple[str, CsvRules]]) -> None:
    """Each kind holds the cells of its kind only, and every cell it needs: the rules of the kinds whose
    rows are no poses, every joint value of a pose row, the pose kinds' rules, then the bare rows."""
    r, B = rows.roles, rows.BARE
    for _, rules in kinds:
        if not rules.poses:
            rules.rules(rows)
    rows.cells([*rows.pose_kinds, B], r.joints, False, "column {col!r} is empty; a pose row needs every joint value")
    for _, rules in kinds:
        if rules.poses:
            rules.rules(rows)
    if r.pose is None:
        rows.refuse(rows.of(B), "nothing is measured in this row: no x, y, z, plane or distance")
    else:
        rows.cells(
            [B], [r.pose], False, "nothing is measured in this row: no x, y, z, plane, or pose id for a distance"
        )
    for k, msg in rows.table.cell_errors.items():  # unreadable cells (the point rows' are the point checks')
        if rows.kind[k] != rows.POINT:
            rows.refuse([k], msg)
