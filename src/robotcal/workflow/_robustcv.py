"""``parameters="auto"`` under a robust loss: the out-of-fold errors of rows that no noise explains are left
out of the choice.

The cross-validated choice (:func:`robotcal.workflow._auto._choose`) compares the candidate sets by their
out-of-fold mean squared error. A gross outlier's own out-of-fold error is as large under every set, so a
few of them swamp the differences between the sets and their standard errors: with four 4 mm outliers in
36 fit poses of 0.05 mm noise, a UR5e's choice fell from the 32-name set to the 27-name one, and the
held-out error doubled. With ``loss="huber"`` or ``"cauchy"`` (asked for because the data hold outliers),
the rows whose out-of-fold error under the largest set exceeds the 99.9 % point of a clean row's (the chi
distribution of ``dof`` degrees of freedom, at the noise its median error implies; the rule that flags a
fit's outliers) are left out of every set's comparison, with their poses' other markers. With the linear
loss nothing changes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.special
from numpy.typing import NDArray

LEFT_OUT_QUANTILE = 0.999
"""A row whose out-of-fold squared error exceeds this quantile of a clean one's is left out of the choice."""


def _chi2(q: float, dof: int) -> float:
    return float(2.0 * scipy.special.gammaincinv(dof / 2, q))


def robust_rows(
    curve_sq: list[NDArray[np.float64]],
    groups: NDArray[np.intp],
    loss: str | Callable[..., Any],
    dof: int,
) -> tuple[list[NDArray[np.float64]], NDArray[np.intp], list[int]]:
    """The candidates' out-of-fold squared errors without the rows no noise explains, under a robust loss.

    Parameters
    ----------
    curve_sq : list of ndarray, shape (N,) each
        Each candidate set's out-of-fold squared error per row, m^2, the largest set last.
    groups : ndarray of int, shape (N,)
        The pose of each row (several markers of one pose share it), 0..G-1.
    loss : str or callable
        The identify loss; ``"linear"`` leaves everything in.
    dof : int
        Degrees of freedom of a row's squared error (3 for a point, 6 with its orientation).

    Returns
    -------
    curve_sq : list of ndarray, shape (M,) each
        The errors of the rows kept (every row of a pose with a row left out goes).
    groups : ndarray of int, shape (M,)
        Their poses, renumbered 0..G'-1.
    left_out : list of int
        The rows left out (indices into the N rows), empty when none is.
    """
    if (isinstance(loss, str) and loss == "linear") or not curve_sq:
        return curve_sq, groups, []
    ref = np.asarray(curve_sq[-1])
    noise_sq = float(np.median(ref)) / _chi2(0.5, dof)
    if not noise_sq > 0:
        return curve_sq, groups, []
    keep = ~np.isin(groups, groups[ref > _chi2(LEFT_OUT_QUANTILE, dof) * noise_sq])
    if keep.all() or np.unique(groups[keep]).size < 2:
        return curve_sq, groups, []
    renumbered = np.unique(groups[keep], return_inverse=True)[1].astype(np.intp)
    return [np.asarray(sq)[keep] for sq in curve_sq], renumbered, np.flatnonzero(~keep).tolist()
