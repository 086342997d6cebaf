"""Held-out outliers: rows whose error no noise explains, and the comparison without them.

The held-out figures and the verdict (:func:`~robotcal.validation.compare_errors`) are those of every
held-out row: an outlier is counted as it is, never dropped silently. Beside them,
:func:`outlier_comparison` names the rows whose error after calibration is above the 99.9 % point
of a clean error's norm (the rule that flags a fit's own outliers: the norm of d Gaussian components
of one noise level follows a chi distribution of d degrees of freedom), with the noise level that
the median error norm implies (the median fit residual's, when given and larger), and gives the same
figures, intervals and verdict without them. The verdict of a calibration or a validation is the one
on all rows; :func:`outlier_warning` says which rows were flagged, the figures without them, and
when the two verdicts differ.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.special
from numpy.typing import ArrayLike, NDArray

from robotcal.validation._compare import VERDICTS, compare_errors, describe_comparison

OUTLIER_LEVEL = 0.999
"""The point of a clean error norm's distribution above which a held-out row is flagged."""


def _chi_point(p: float, d: int) -> float:
    """The p-point of the chi distribution of ``d`` degrees of freedom (a unit-noise error norm)."""
    return float(np.sqrt(2.0 * scipy.special.gammaincinv(d / 2.0, p)))


def outlier_rows(
    after: ArrayLike, fit_residuals: ArrayLike | None = None, level: float = OUTLIER_LEVEL
) -> tuple[NDArray[np.intp], float]:
    """The rows of ``after`` whose error norm no noise explains, and the limit they are above.

    Parameters
    ----------
    after : array_like, shape (N, d)
        Errors after calibration (model minus measured), m.
    fit_residuals : array_like, shape (M, d), optional
        The fit's residuals: their median norm is a floor on the noise level (the held-out errors
        carry the parameters' errors too, the fit's do not).
    level : float
        The point of a clean norm's distribution (0.999).

    Returns
    -------
    rows : ndarray of int
        Indices of ``after`` flagged, ascending (none for fewer than 2 rows or no error).
    limit : float
        The error norm above which a row is flagged, m.
    """
    e = np.asarray(after, dtype=float)
    if e.ndim != 2 or len(e) < 2:
        return np.zeros(0, dtype=np.intp), float("inf")
    d = e.shape[1]
    norms = np.linalg.norm(e, axis=1)
    median = float(np.median(norms))
    if fit_residuals is not None and len(r := np.asarray(fit_residuals, dtype=float)):
        median = max(median, float(np.median(np.linalg.norm(r[:, :d], axis=1))))
    scale = median / _chi_point(0.5, d)
    if not scale > 0:
        return np.zeros(0, dtype=np.intp), float("inf")
    limit = _chi_point(level, d) * scale
    return np.flatnonzero(norms > limit).astype(np.intp), limit


def outlier_comparison(
    before: ArrayLike,
    after: ArrayLike,
    groups: ArrayLike | None = None,
    *,
    fit_residuals: ArrayLike | None = None,
    rows: ArrayLike | None = None,
    seed: int = 0,
) -> dict[str, Any] | None:
    """The held-out outliers (:func:`outlier_rows`) and the comparison without them; None without any.

    Parameters
    ----------
    before, after : array_like, shape (N, d)
        The errors of the frames-only (or nominal) and the calibrated model on the same rows, m.
    groups : array_like of int, shape (N,), optional
        Pose number of every row (:func:`~robotcal.validation.compare_errors`).
    fit_residuals : array_like, optional
        As :func:`outlier_rows`.
    rows : array_like of int, shape (N,), optional
        The data's row number of every row (default: 0..N-1), to name the outliers.
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    dict or None
        ``rows`` (the data's rows flagged), ``limit_mm`` (the error norm above which they are)
        and ``without`` (:func:`~robotcal.validation.compare_errors` of the other rows, mm);
        None when no row is flagged, or every row would be.
    """
    b, a = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    flagged, limit = outlier_rows(a, fit_residuals)
    if not len(flagged) or len(flagged) == len(a):
        return None
    keep = np.ones(len(a), dtype=bool)
    keep[flagged] = False
    g = np.arange(len(a)) if groups is None else np.asarray(groups)
    _, kept_groups = np.unique(g[keep], return_inverse=True)  # the poses left, numbered 0..P'-1
    names = np.arange(len(a)) if rows is None else np.asarray(rows)
    without = compare_errors(b[keep], a[keep], kept_groups.astype(np.intp), seed=seed)
    return {"rows": [int(r) for r in names[flagged]], "limit_mm": limit * 1e3, "without": without}


def outlier_warning(c: dict[str, Any], what: str, rows_word: str, where: str = "") -> list[str]:
    """The warning of a comparison ``c`` with held-out outliers (its ``outliers``): which rows, and the
    figures without them; the verdict stays the one on every row (and the warning says so when the one
    without them differs). ``what`` names the poses (``held-out poses``), ``rows_word`` the rows
    (``held-out row(s)``), ``where`` their file lines."""
    o = c.get("outliers")
    if not o:
        return []
    w = o["without"]
    rows = o["rows"]
    said = VERDICTS.get(c["verdict"], c["verdict"])
    line = (
        f"{len(rows)} {rows_word} look like outliers: rows {rows[:20]} of the data{where}, error after "
        f"calibration above {o['limit_mm']:.3g} mm (the 99.9 % point of the noise). They are counted in the "
        f"figures and the verdict ({said}); without them: {describe_comparison(w, what)}: "
        f"{VERDICTS.get(w['verdict'], w['verdict'])}"
    )
    if w["verdict"] != c["verdict"]:
        line += ". The verdict without them differs: check these rows (the verdict on all of them is kept)"
    return [line]
