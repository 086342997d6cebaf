"""Pose lists: joint configurations (K, n) as a CSV of joint names (``robotcal poses`` output, ``--poses`` input)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robotcal.core import ANGLE_UNITS, LENGTH_UNITS, DataError, Limits
from robotcal.io._table import _listing, _read_table
from robotcal.measure import check_angle_scale, check_joint_limits
from robotcal.model import RobotModel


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
