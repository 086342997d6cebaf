r"""The cross-validation of ``parameters="auto"`` from one fit: linearised, one QR per fold for every candidate set.

The candidate sets of :func:`~robotcal.workflow._auto.candidate_sets` are nested: each is the one
before with a few more columns, in pivoted-QR order. Refitting every set on every fold (what
:func:`~robotcal.workflow._auto._cv_errors` does) costs one identification each, 40-50 of them.
Here instead:

1. The largest set is fitted once, non-linearly, on every fit pose (:func:`~robotcal.identification.identify`
   with the options given). Its noise scales (per quantity) whiten the rows; each parameter's prior
   standard deviation is :math:`\lambda_f \tau_j` (its scale times its family's factor).
2. The model is linearised there: :math:`r(\varphi) \approx r_0 - J (\varphi - \varphi_0)`. With
   :math:`u` the offset from the start (the registered nominal, the prior's mean), every set solves
   the same ridge problem on its own columns,
   :math:`\min_u |y - J_S u_S|^2 + |u_S / (\lambda \tau)_S|^2`, with
   :math:`y = r_0 + J(\varphi_0 - \varphi_{start})` (whitened).
3. Each set's base set is what :func:`~robotcal.identification.analyze_jacobian` keeps of its columns,
   as identify judges it; the rest are held at the start.
4. Per fold, one QR of the training rows over every column, in the sets' order. A set's columns are
   the first ``k``, so the leading ``k`` rows of ``R`` carry everything its fit needs: its solution is
   a least-squares problem of ``k`` rows (``R[:k]`` on its base columns, ``Q^T y``, and its diagonal
   prior rows), and its held-out residuals are the held rows' ``y - J u``. The prior's factors are
   estimated once per fold, on its training rows and the largest set (as identify estimates them at
   its solution), so that a fold's held-out poses never inform its prior; a refit would estimate them
   again for each set, which is where the two differ most (``tests/test_fastcv.py``).

The linearisation is *exact enough* for a set when its solution on every fit pose, put through the
model itself (one forward-kinematics call), leaves residuals within :data:`LINEAR_TOL` of the linear
prediction (RMS, relative to the residuals and at least the noise). A set that fails is refitted fold by
fold instead, and its row of ``cv_curve`` says ``method: refit``. Robust losses, per-axis weights or a
covariance (which one noise scale per quantity does not represent), ``unidentifiable="error"`` and a
given ``initial`` refit every set.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from robotcal.core import DataError
from robotcal.identification import (
    BASE_MARGIN,
    RANK_TOL,
    PriorState,
    analyze_jacobian,
    estimate_prior,
    identify,
    initial_prior,
    measurement_model,
)
from robotcal.kinematics import compile_chain
from robotcal.measure import Measurements
from robotcal.model import RobotModel

LINEAR_TOL = 0.02
"""A set's linearised cross-validation is used when its full-data solution's residuals, by the model itself,
are within this RMS of the linear model's, relative to their own RMS (and at least the noise); else it is refitted."""

SIGMA_FLOOR = 1e-9
"""Smallest whitened noise level a fold's prior estimate takes (the rows are whitened by the fit's noise)."""

REFIT_OPTIONS = ("weights", "covariance", "initial")
"""identify options under which every set is refitted fold by fold (besides a robust ``loss``)."""


@dataclass(frozen=True, kw_only=True)
class Linearised:
    """The fit poses' model linearised at one converged fit of the largest candidate set.

    Attributes
    ----------
    A : ndarray, shape (N, d, K)
        Whitened Jacobian of the modelled quantities over the largest set's columns (in the sets' order),
        each column times its parameter scale.
    y : ndarray, shape (N, d)
        Whitened residual of the linear model at the start (the prior's mean).
    sigma : ndarray, shape (d,)
        Noise of each residual component, SI (m, rad): what whitened them.
    idx : list of int, shape (K,)
        The columns' positions in the calibration space.
    scales : ndarray, shape (K,)
        The columns' parameter scales, SI.
    rows : ndarray, shape (K,)
        The prior rows of the scaled, whitened problem, ``scale / (factor tau)``, with the factors of the fit
        on every pose; 0 where the prior is flat.
    belief : PriorState
        The prior each fold estimates its own factors from (starting at the fit's).
    names : list of str, shape (K,)
    known : float or None
        The whitened noise level when it is not estimated with the prior (1: each quantity whitened by its own
        noise, or the noise given), else None.
    base : list of ndarray of int
        Per candidate set, its base columns (indices into the K columns).
    factor : float
        ``(sigma_position / sigma_orientation)^2`` of the fit, 0 without orientations.
    """

    A: NDArray[np.float64]
    y: NDArray[np.float64]
    sigma: NDArray[np.float64]
    idx: list[int]
    scales: NDArray[np.float64]
    rows: NDArray[np.float64]
    belief: PriorState
    names: list[str]
    known: float | None
    base: list[NDArray[np.intp]]
    factor: float


def linear_applies(opts: dict[str, Any]) -> bool:
    """Whether the identify options ``opts`` allow the linearised cross-validation (a linear loss, no weights)."""
    return (
        opts.get("loss", "linear") == "linear"
        and opts.get("unidentifiable", "reduce") == "reduce"
        and not any(opts.get(k) is not None for k in REFIT_OPTIONS)
    )


def linearise(
    start: RobotModel, fit: Measurements, sets: Sequence[Sequence[str]], opts: dict[str, Any]
) -> tuple[Linearised, list[bool]]:
    """The fit poses' linear model at the largest set's fit, and for each set whether it is exact enough there.

    Parameters
    ----------
    start : RobotModel
        The registered start (every set's fit starts and is held there).
    fit : Measurements
        The fit poses, N rows.
    sets : sequence of sequence of str
        The nested candidate sets, smallest first.
    opts : dict
        identify's options (see :func:`linear_applies`).

    Raises
    ------
    DataError
        From identify (the largest set cannot be fitted on these poses), or a fit without a positive noise
        level to whiten with: the caller refits every set then.
    """
    res = identify(start, fit, list(sets[-1]), **opts)
    space, phi = res.calibration_vector(start)
    chain = compile_chain(start, space)
    meas = measurement_model(start, fit, use_orientation=opts.get("use_orientation"))
    r, J, _ = meas.jacobian(chain, phi)
    sigma = np.ones(meas.dim)
    for q, cols in meas.quantities.items():
        sigma[cols] = res.noise_sigmas.get(q, 0.0)
    if not np.all(np.isfinite(sigma) & (sigma > 0)):  # nothing to whiten with: every set is refitted
        raise DataError(f"no positive noise level to whiten the fit's residuals with: {res.noise_sigmas}")
    idx = [space.index(n) for n in sets[-1]]
    scales = space.scales[idx]
    A = J[:, :, idx] / sigma[None, :, None] * scales
    y = r / sigma + A @ ((phi[idx] - space.nominal[idx]) / scales)
    names = [space.names[i] for i in idx]
    groups = _row_groups(meas.quantities, meas.dim, len(fit))
    R = scipy.linalg.qr(A.reshape(-1, len(idx)), mode="r", check_finite=False)[0]
    base = [_base_columns(A, R, idx, names, len(s), groups, opts.get("rank_tol", RANK_TOL)) for s in sets]
    pos, ori = res.noise_sigmas.get("position"), res.noise_sigmas.get("orientation")
    belief = initial_prior(opts.get("prior", "estimated"), space, opts.get("param_scales"), space.nominal)
    # the folds' estimates start from the fit's factors (where they end barely depends on it, and sooner)
    found = {f: v.get("factor", 1.0) for f, v in res.prior.get("families", {}).items()}
    belief = replace(belief, factors={f: found.get(f, v) for f, v in belief.factors.items()})
    known = 1.0 if opts.get("noise_sigma") is not None or groups else None  # whitened: its noise is 1
    lin = Linearised(
        A=A, y=y, sigma=sigma, idx=idx, scales=scales, rows=_prior_rows(res, belief, space, idx), belief=belief,
        names=names, known=known, base=base, factor=(pos / ori) ** 2 if pos and ori else 0.0,
    )  # fmt: skip
    return lin, _exact_enough(lin, meas, chain, space.nominal)


def _prior_rows(res: Any, belief: PriorState, space: Any, idx: list[int]) -> NDArray[np.float64]:
    """The prior rows ``scale / (factor tau)`` (K,) of the columns ``idx`` with the factors the fit ``res``
    estimated, in the problem whitened by its noise; 0 where the prior is flat or off."""
    families = res.prior.get("families", {})
    tau = belief.tau[idx]
    factor = np.array([families.get(belief.families[i], {}).get("factor", 1.0) for i in idx])
    if not belief.active:
        return np.zeros(len(idx))
    return np.where(tau > 0, space.scales[idx] / np.where(tau > 0, tau * factor, 1.0), 0.0)


def _row_groups(quantities: dict[str, slice], dim: int, n: int) -> list[NDArray[np.bool_]] | None:
    """The rows (N * d,) of each measured quantity, None for one quantity (identify's ``groups=``)."""
    if len(quantities) < 2:
        return None
    out = []
    for cols in quantities.values():
        g = np.zeros(dim, dtype=bool)
        g[cols] = True
        out.append(np.tile(g, n))
    return out


def _base_columns(
    A: NDArray[np.float64],
    R: NDArray[np.float64],
    idx: list[int],
    names: list[str],
    k: int,
    groups: list[NDArray[np.bool_]] | None,
    rank_tol: float,
) -> NDArray[np.intp]:
    """The base set of the first ``k`` columns of ``A`` (N, d, K) as identify judges it (in the space's order,
    the quantities equalised), as column indices; the others are held at the start. ``R`` is the QR factor of
    ``A``'s rows: with one quantity, columns whose own singular values (those of ``R[:k, :k]``) clear the
    floor are all kept without the analysis."""
    order = sorted(range(k), key=lambda j: idx[j])
    if groups is None:  # R[:k, :k] has the rows' singular values and pivots (they differ by an orthogonal factor)
        s = np.linalg.svd(R[:k, :k], compute_uv=False)
        if s.size and s[-1] > BASE_MARGIN * rank_tol * s[0]:
            return np.arange(k, dtype=np.intp)
        rows = R[:k, :k][:, order]
    else:
        rows = A[:, :, order].reshape(-1, k)
    report = analyze_jacobian(rows, [names[j] for j in order], np.ones(k), A.shape[0], rank_tol, groups=groups)
    keep = set(report.base)
    return np.array([j for j in range(k) if names[j] in keep], dtype=np.intp)


def _exact_enough(lin: Linearised, meas: Any, chain: Any, nominal: NDArray[np.float64]) -> list[bool]:
    """For each set, whether its solution on every fit pose leaves, by the model itself, residuals within
    :data:`LINEAR_TOL` of the linear model's (RMS, relative to the residuals' and at least the noise)."""
    solver = _Solver(lin, np.arange(lin.A.shape[0]))
    out = []
    for b in lin.base:
        u = solver.solve(b)
        phi = nominal.copy()
        phi[np.asarray(lin.idx)[b]] += u * lin.scales[b]
        actual = meas.residual(chain, phi) / lin.sigma
        dev = np.sqrt(np.mean((actual - (lin.y - lin.A[:, :, b] @ u)) ** 2))
        out.append(bool(dev <= LINEAR_TOL * max(1.0, float(np.sqrt(np.mean(actual**2))))))
    return out


class _Solver:
    """The linear fits on the rows of some poses: one QR of their rows over every column, then each set's
    solution from the leading rows of its factor and its prior rows.

    ``own_prior``: the prior's factors estimated on these poses (on the largest set's base columns, by
    :func:`~robotcal.identification.estimate_prior`, as identify does at its solution), so that a fold's
    held-out poses never inform its prior; else the rows of the fit on every pose (``lin.rows``)."""

    def __init__(self, lin: Linearised, poses: NDArray[np.intp], own_prior: bool = False) -> None:
        K = lin.A.shape[2]
        self.lin, self.rows = lin, lin.rows
        J, y = lin.A[poses].reshape(-1, K), lin.y[poses].reshape(-1)
        Q, self.R = np.linalg.qr(J)
        self.g = Q.T @ y
        if own_prior and lin.belief.active:
            b = lin.base[-1]
            idx = [lin.idx[j] for j in b]
            state = estimate_prior(
                lin.belief, J[:, b], y, idx, lin.scales[b], [lin.names[j] for j in b],
                sigma_known=lin.known, sigma_floor=SIGMA_FLOOR,
            )  # fmt: skip
            self.rows = state.rows(lin.idx) * lin.scales  # the fold's factors for every column (0 where flat)

    def solve(self, b: NDArray[np.intp]) -> NDArray[np.float64]:
        """The solution (scaled units) on the columns ``b`` (the others held at the start)."""
        if not b.size:
            return np.zeros(0)
        k = int(b.max()) + 1
        # the rows of Q^T y beyond the first k add a constant to |y - J u|^2 on these columns
        M = np.vstack([self.R[:k, b], np.diag(self.rows[b])])
        return _least_squares(M, np.concatenate([self.g[:k], np.zeros(b.size)]))


def _least_squares(M: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """``argmin |M u - rhs|`` of a small tall ``M`` of full column rank, by its QR (an SVD-based lstsq costs 10x)."""
    q, r = np.linalg.qr(M)
    return scipy.linalg.solve_triangular(r, q.T @ rhs, check_finite=False)


def fold_errors(
    lin: Linearised, parts: list[NDArray[np.intp]], on_fold: Any = None
) -> tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]]:
    """Every set's out-of-fold squared position errors (N,), m^2, and squared orientation errors (N,), rad^2
    (zeros without orientations): each fold's poses predicted by the linear fit to the others (``parts``: the
    folds' rows; ``on_fold(k)`` is called as fold k starts)."""
    N, d, _ = lin.A.shape
    err = np.zeros((len(lin.base), N, d))
    for k, test in enumerate(parts):
        if on_fold is not None:
            on_fold(k)
        solver = _Solver(lin, np.concatenate([p for j, p in enumerate(parts) if j != k]), own_prior=True)
        for i, b in enumerate(lin.base):
            err[i][test] = (lin.y[test] - lin.A[test][:, :, b] @ solver.solve(b)) * lin.sigma
    squared = [np.sum(e[:, :3] ** 2, axis=1) for e in err]
    turned = [np.sum(e[:, 3:] ** 2, axis=1) for e in err]
    return squared, turned
