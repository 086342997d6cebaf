"""Joint readings against the joint limits, and the unit checks on measured values.

A real joint can read slightly beyond its limit: an encoder at its end stop, a soft limit in a
simulator, a limit in a URDF rounded to two digits. TIAGo's torso reads 0.350184 m against a
URDF limit of 0.35 m. So by default (``joint_limits="warn"``) a value beyond its limit by at most
the tolerance of its joint type is accepted and listed in a warning, and only a value further
out is an error:

* revolute joints: :data:`REVOLUTE_TOLERANCE` = 1e-3 rad (0.057 deg);
* prismatic joints: :data:`PRISMATIC_TOLERANCE` = 0.5 mm.

``joint_limits="strict"`` refuses any value beyond its limit; ``"ignore"`` does not compare
values with the limits at all. The unit checks apply in every mode: revolute values that look
like degrees (several beyond 2 pi, all within +-360) for a joint that cannot turn beyond 2 pi,
and positions beyond ``max_position`` (20 m by default), are errors with a hint.

The functions work on parsed arrays, SI units, one row per measurement; the readers call them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, format_value, joint_unit
from robotcal.model import RobotModel

JOINT_LIMIT_MODES = ("strict", "warn", "ignore")
REVOLUTE_TOLERANCE = 1e-3
"""How far beyond its limit a revolute joint may read under ``joint_limits="warn"``, rad."""
PRISMATIC_TOLERANCE = 5e-4
"""How far beyond its limit a prismatic joint may read under ``joint_limits="warn"``, m."""
STRICT_TOLERANCE = 1e-12
"""Rounding allowance of ``joint_limits="strict"`` (unit conversions), rad or m."""
MAX_POSITION_M = 20.0
"""Default ``max_position``: positions beyond this (after unit conversion) are taken for a unit mistake."""
_WARN_LIST = 5  # joint values listed by name in a warning; the rest are counted
MAX_LISTED = 100
"""Values accepted beyond a limit that the report lists one by one; all are counted (``beyond_count``)."""

DEGREES_HINT = "; beyond 2 pi the values look like degrees: declare angle_unit='deg' or '# units: angle=deg'"
MILLIMETRES_HINT = "; the values look like millimetres: declare length_unit='mm' or '# units: length=mm'"
NEAR_HINT = (
    "; a reading this little past a limit is a joint pushed against its stop (gravity, a servo at the "
    "limit): joint_limits='ignore' accepts it, drop_invalid=True drops the row"
)
NEAR_FACTOR = 10.0
"""A value past a limit by at most this many tolerances (and no unit hint) gets :data:`NEAR_HINT`."""


@dataclass(kw_only=True)
class LimitCheck:
    """What :func:`check_joint_limits` found.

    Attributes
    ----------
    mode : str
        ``strict``, ``warn`` or ``ignore``.
    tolerance : dict
        ``revolute_rad`` and ``prismatic_m`` allowed beyond a limit (0 with ``strict``).
    beyond : list of dict
        Accepted values beyond a limit, within the tolerance: ``row`` (the file's line, or the
        row index), ``column``, ``value``, ``limit`` and ``excess`` (SI), ``unit``; the first
        :data:`MAX_LISTED`.
    beyond_count : int
        How many values were accepted beyond a limit.
    dropped : list of dict
        Rows dropped (with ``drop_invalid``): ``row`` and ``reason``.
    keep : ndarray of bool, shape (N,)
        Which rows of the array passed.
    source : str
        The file, for messages.
    """

    mode: str
    tolerance: dict[str, float]
    beyond: list[dict[str, Any]] = field(default_factory=list)
    beyond_count: int = 0
    dropped: list[dict[str, Any]] = field(default_factory=list)
    keep: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    source: str = ""

    @property
    def warning(self) -> str | None:
        """One line listing the accepted values beyond a limit, or None."""
        if not self.beyond_count:
            return None
        tol = self.tolerance
        items = [
            f"row {b['row']} {b['column']!r} {b['value']:.8g} {b['unit']}, {_fmt(b['excess'], b['unit'])} past its "
            f"{'lower' if b['value'] < b['limit'] else 'upper'} limit {b['limit']:.6g}"
            for b in self.beyond[:_WARN_LIST]
        ]
        more = self.beyond_count - min(len(self.beyond), _WARN_LIST)
        where = f"{self.source}: " if self.source else ""
        return (
            f"{where}{self.beyond_count} joint value{'s' if self.beyond_count > 1 else ''} beyond the joint limits "
            f"by at most the tolerance ({tol['revolute_rad'] * 1e3:g} mrad revolute, "
            f"{tol['prismatic_m'] * 1e3:g} mm prismatic) accepted: "
            + "; ".join(items)
            + (f"; and {more} more" if more > 0 else "")
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "tolerance": dict(self.tolerance),
            "beyond": list(self.beyond),
            "beyond_count": self.beyond_count,
        }


def _fmt(v: float, unit: str) -> str:
    return format_value(v, unit, ".3g", small=True)


def _looks_like_degrees(v: NDArray[np.float64]) -> bool:
    """A revolute column read as radians that looks like degrees: several beyond 2 pi, all within +-360."""
    beyond = np.abs(v) > 2 * math.pi + REVOLUTE_TOLERANCE
    return bool(beyond.sum() >= min(2, len(v)) and np.all(np.abs(v) <= 360.0 + 1e-9))


def _looks_like_millimetres(v: NDArray[np.float64], lo: float, hi: float) -> bool:
    """A prismatic column read as metres that looks like millimetres: several beyond the limits, all within them in mm."""
    tol = PRISMATIC_TOLERANCE
    far = (v < lo - tol) | (v > hi + tol)
    mm = v * 1e-3
    return bool(far.sum() >= min(2, len(v)) and np.all((mm >= lo - tol) & (mm <= hi + tol)))


def check_joint_limits(
    q: ArrayLike,
    model: RobotModel,
    *,
    joint_limits: str = "warn",
    rows: Sequence[int] | None = None,
    columns: Sequence[str] | None = None,
    source: str = "",
    angle_unit: str = "rad",
    length_unit: str = "m",
    drop_invalid: bool = False,
) -> LimitCheck:
    """Compare joint readings with the model's limits (see the module docstring).

    Parameters
    ----------
    q : array_like, shape (N, n)
        Joint values, SI (rad, m).
    model : RobotModel
        Its joint types and limits.
    joint_limits : {"strict", "warn", "ignore"}
        What to do with values beyond a limit.
    rows : sequence of int, optional
        The file's line of each row, for messages (default: the row index).
    columns : sequence of str, optional
        The column of each joint (default: the joint names).
    source : str
        The file, for messages.
    angle_unit, length_unit : str
        The units the file was read in: the degree and millimetre hints are given only when a
        file read in rad (m) has values that look like degrees (millimetres).
    drop_invalid : bool
        Drop rows beyond the tolerance (listed in ``dropped``) instead of raising.

    Returns
    -------
    LimitCheck

    Raises
    ------
    DataError
        For the first row beyond the tolerance, naming the file, the row, the column, the value
        and the limits (and the unit hint when it is plausible); or for an unknown mode.
    """
    if joint_limits not in JOINT_LIMIT_MODES:
        raise DataError(f"joint_limits= must be one of {', '.join(JOINT_LIMIT_MODES)}, got {joint_limits!r}")
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N, n = q.shape
    rows = list(range(N)) if rows is None else list(rows)
    columns = list(model.joint_names) if columns is None else list(columns)
    revolute = np.array([j.revolute for j in model.independent_joints], dtype=bool)
    strict = joint_limits == "strict"
    tol = np.where(revolute, REVOLUTE_TOLERANCE, PRISMATIC_TOLERANCE) * (0.0 if strict else 1.0)
    allowed = {"revolute_rad": REVOLUTE_TOLERANCE, "prismatic_m": PRISMATIC_TOLERANCE}
    allowed = {k: 0.0 if strict else v for k, v in allowed.items()}
    out = LimitCheck(mode=joint_limits, tolerance=allowed, keep=np.ones(N, dtype=bool), source=source)
    if joint_limits == "ignore" or N == 0:
        return out
    _judge_rows(out, q, model.joint_limits, revolute, tol, rows, columns, (angle_unit, length_unit), drop_invalid)
    return out


def _judge_rows(
    out: LimitCheck,
    q: NDArray[np.float64],
    lim: NDArray[np.float64],
    revolute: NDArray[np.bool_],
    tol: NDArray[np.float64],
    rows: list[int],
    columns: list[str],
    file_units: tuple[str, str],
    drop_invalid: bool,
) -> None:
    """Judge the rows of ``q`` (N, n) against ``lim`` (n, 2) with ``tol`` (n,), SI, and record it in ``out``.

    A row beyond the tolerance raises a DataError (or with ``drop_invalid`` is listed in ``out.dropped``
    and not kept); the values beyond a limit within it are counted and listed in ``out.beyond``.
    ``file_units`` are the file's angle and length units, for the unit hints.
    """
    strict = out.mode == "strict"
    source = out.source
    excess = np.maximum(lim[:, 0] - q, q - lim[:, 1])  # (N, n), > 0 beyond a limit
    far = excess > tol + STRICT_TOLERANCE
    near = (excess > STRICT_TOLERANCE) & ~far
    units = np.array([joint_unit(r) for r in revolute])
    bad_rows = np.flatnonzero(far.any(axis=1))
    if bad_rows.size:
        hints = _unit_hints(q, revolute, lim, *file_units)
        for i in bad_rows:
            msg = _outside(q[i], far[i], lim, tol, units, columns, hints, strict)
            if not drop_invalid:
                raise DataError(f"{source}: row {rows[i]}: {msg}" if source else f"row {rows[i]}: {msg}")
            out.dropped.append({"row": rows[i], "reason": msg})
        out.keep[bad_rows] = False
        near &= out.keep[:, None]
    out.beyond_count = int(near.sum())
    out.beyond = _beyond(near, q, lim, excess, rows, columns, units)


def _unit_hints(
    q: NDArray[np.float64], revolute: NDArray[np.bool_], lim: NDArray[np.float64], angle_unit: str, length_unit: str
) -> list[str]:
    """Per joint: the degree or millimetre hint when its column looks like that unit, else ''."""
    hints = [""] * q.shape[1]
    for k in range(q.shape[1]):
        if revolute[k] and angle_unit == "rad" and _looks_like_degrees(q[:, k]):
            hints[k] = DEGREES_HINT
        elif not revolute[k] and length_unit == "m" and _looks_like_millimetres(q[:, k], *lim[k]):
            hints[k] = MILLIMETRES_HINT
    return hints


def _outside(
    qi: NDArray[np.float64],
    far_i: NDArray[np.bool_],
    lim: NDArray[np.float64],
    tol: NDArray[np.float64],
    units: NDArray[np.str_],
    columns: list[str],
    hints: list[str],
    strict: bool,
) -> str:
    """Why one row is refused: its first joint beyond the tolerance, with the limits and the hint."""
    k = int(np.flatnonzero(far_i)[0])
    u = units[k]
    allowed = "" if strict else f" by more than the tolerance of {_fmt(tol[k], u)}"
    past = max(lim[k, 0] - qi[k], qi[k] - lim[k, 1])
    hint = hints[k] or (NEAR_HINT if not strict and past <= NEAR_FACTOR * tol[k] else "")
    return (
        f"column {columns[k]!r}: {qi[k]:.6g} {u} is outside the joint limits [{lim[k, 0]:.6g}, "
        f"{lim[k, 1]:.6g}] {u}{allowed}{hint}"
    )


def _beyond(
    near: NDArray[np.bool_],
    q: NDArray[np.float64],
    lim: NDArray[np.float64],
    excess: NDArray[np.float64],
    rows: list[int],
    columns: list[str],
    units: NDArray[np.str_],
) -> list[dict[str, Any]]:
    """The accepted values beyond a limit, the first :data:`MAX_LISTED` of them (all are counted)."""
    listed = []
    for i, k in np.argwhere(near)[:MAX_LISTED]:
        limit = lim[k, 0] if q[i, k] < lim[k, 0] else lim[k, 1]
        listed.append(
            {
                "row": rows[i],
                "column": columns[k],
                "value": float(q[i, k]),
                "limit": float(limit),
                "excess": float(excess[i, k]),
                "unit": str(units[k]),
            }
        )
    return listed


def check_angle_scale(
    q: ArrayLike, model: RobotModel, *, columns: Sequence[str] | None = None, source: str = "", angle_unit: str = "rad"
) -> None:
    """Refuse revolute readings that look like degrees in a file read in radians.

    A column looks like degrees when several of its values lie beyond 2 pi and all within
    +-360; it is refused only for a joint whose limits do not reach beyond 2 pi (a multi-turn
    joint may read beyond 2 pi).

    Raises
    ------
    DataError
        Naming the file and the column, with the hint to declare the unit.
    """
    if angle_unit != "rad":
        return
    q = np.atleast_2d(np.asarray(q, dtype=float))
    columns = list(model.joint_names) if columns is None else list(columns)
    for k, j in enumerate(model.independent_joints):
        if not j.revolute or max(abs(j.limits[0]), abs(j.limits[1])) > 2 * math.pi + REVOLUTE_TOLERANCE:
            continue
        v = q[:, k]
        if _looks_like_degrees(v):
            raise DataError(
                f"{source}: column {columns[k]!r} reaches {np.abs(v).max():.6g} rad, beyond 2 pi; the values "
                "look like degrees: declare the unit with angle_unit='deg' or a '# units: angle=deg' line"
            )


def check_position_scale(
    position: ArrayLike,
    *,
    source: str = "",
    length_unit: str = "m",
    max_position: float = MAX_POSITION_M,
    what: str = "positions",
) -> None:
    """Refuse measured positions (or distances: ``what``) beyond ``max_position`` (m): they look like a unit mistake.

    Raises
    ------
    DataError
        Naming the file, with the hint to declare the unit or to raise ``max_position``.
    """
    if not (isinstance(max_position, (int, float)) and math.isfinite(max_position) and max_position > 0):
        raise DataError(f"max_position= must be a positive finite distance in m, got {max_position!r}")
    p = np.asarray(position, dtype=float)
    big = float(np.abs(p).max()) if p.size else 0.0
    if big > max_position:
        hint = (
            "the values look like millimetres: declare the unit with length_unit='mm' or a '# units: length=mm' line, "
            "or raise the cap (max_position=) for a larger set-up"
            if length_unit == "m"
            else "no robot's measurements reach so far: check the unit and the rows, or raise the cap (max_position=) "
            "for a larger set-up"
        )
        raise DataError(
            f"{source}: {what} reach {big:.6g} m with the length unit {length_unit!r}, beyond {max_position:g} m; {hint}"
        )
