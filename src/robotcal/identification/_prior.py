r"""The stated prior of an identification: a Gaussian on every robot parameter, its scale estimated from the data.

A calibration starts from a nominal robot whose parameters are known to within manufacturing
tolerances. :func:`~robotcal.identification.identify` says so explicitly: every parameter of the
robot's own block gets a zero-mean Gaussian prior on its correction,

.. math::  \varphi_j - \varphi_{j}^{nom} \sim \mathcal{N}\!\left(0, (\lambda_f \tau_j)^2\right),

with :math:`\tau_j` the parameter's scale (its nominal uncertainty, 1 mm, 1 mrad, 1e-3 by default,
or what ``param_scales=`` gives) and :math:`\lambda_f` one factor per *family* of parameters
(:func:`family`: lengths, angles, encoder gains, ...). The fit is then the maximum a posteriori
(Tikhonov) estimate: the whitened residuals and, for each parameter, one prior row
:math:`\sigma (\varphi_j - \varphi_j^{nom}) / (\lambda_f \tau_j)` in the same least-squares problem,
with :math:`\sigma` the noise level of the whitened residuals.

``prior="estimated"`` (the default) finds :math:`\sigma` and the factors by marginal likelihood
(empirical Bayes, MacKay's evidence approximation) of the problem linearised at the current
solution, and then integrates each factor out (:func:`marginal_factors`: its posterior mean under a
weak log-normal hyperprior, by quadrature over the log factor) rather than taking the maximum: for
the whitened, scaled Jacobian :math:`J` (n x k) and the residual of the linear model
:math:`y = r + J z`, with prior variances :math:`V = \mathrm{diag}(v_j)`,

.. math::  -2 \log p(y) = n \log \sigma^2 + \log |V| + \log |A| + \frac{|y - J m|^2}{\sigma^2} + m^T V^{-1} m,
   \qquad A = J^T J / \sigma^2 + V^{-1}, \quad m = A^{-1} J^T y / \sigma^2

(constants left out). The directions the data determine well are then unaffected; weak ones shrink
towards nominal by as much as the data justify, and the errors of the well-determined parameters of
a family tell how large its weak ones are likely to be. A factor is bounded to
:data:`FACTOR_BOUNDS`. ``prior="fixed"`` keeps every factor at 1 (the scales are the prior),
``prior="off"`` fits without a prior (only the structurally undetermined directions are held).

Only the robot's own block has a prior. The set-up's device frame, the markers and the measurement
models' parameters (planes, a bar length) are where the set-up put them, not a manufacturing
tolerance: they are fitted without one (a flat prior).

The reported covariance is the posterior one, :math:`\sigma^2 (J^T J + \sigma^2 V^{-1})^{-1}`
(scaled), so that every prediction made from it carries what the prior contributes in weak
directions. Each parameter's data fraction :math:`\gamma_j = 1 - (A^{-1})_{jj} / v_j` (1: the data
alone determine it, 0: only the prior does) says which is which.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import scipy.linalg.lapack as _lapack
from numpy.typing import NDArray

from robotcal.core import DataError, format_value
from robotcal.identification._identifiability import triangle
from robotcal.identification._prior_scales import prior_scales, untoleranced
from robotcal.params import ParameterSpace

PRIOR_MODES = ("estimated", "fixed", "off")
"""The rules :func:`~robotcal.identification.identify` takes as ``prior=``."""

FACTOR_BOUNDS = (1e-3, 1e3)
"""Bounds of an estimated family factor: a prior never narrower than 1/1000 of the scale, and one
1000 times wider than it is taken as no prior at all."""

SHRUNK_FRACTION = 0.5
"""A parameter whose data fraction is below this is reported as weakly determined: the prior
decides it more than the data do."""


def combined_std(own: float, coefficients: Sequence[float], stds: Sequence[float]) -> float:
    r"""The prior standard deviation of :math:`\varphi_b + \sum_j c_j \varphi_j`: :math:`\sqrt{s_b^2 + \sum_j
    c_j^2 s_j^2}`, inf (flat) when a term with a coefficient is flat."""
    return float(np.sqrt(own**2 + sum((c * s) ** 2 for c, s in zip(coefficients, stds))))


@dataclass(frozen=True, kw_only=True)
class PriorState:
    """The prior in force during a fit, over the space (S,).

    Attributes
    ----------
    mode : {'estimated', 'fixed', 'off'}
    mean : ndarray, shape (S,)
        Prior mean: the nominal values, SI.
    tau : ndarray, shape (S,)
        Each parameter's prior scale before its family factor, SI; 0 for a flat prior.
    families : tuple of str, shape (S,)
        Each parameter's family ('' for a flat prior).
    factors : dict of str to float
        The factor of every family with a prior.
    sigma : float
        Noise level of the whitened residuals the prior rows are scaled with.
    gamma : dict of str to float
        Data fraction of each fitted parameter at the last estimate.
    absorbs : dict of int to tuple of (int, float)
        For each base parameter that stands for a combination (:attr:`IdentifiabilityReport.combinations`),
        the held parameters it absorbs and their SI coefficients: its prior is the combination's
        (:meth:`std`). Set by :meth:`for_base`.
    """

    mode: str
    mean: NDArray[np.float64]
    tau: NDArray[np.float64]
    families: tuple[str, ...]
    factors: dict[str, float] = field(default_factory=dict)
    sigma: float = 1.0
    gamma: dict[str, float] = field(default_factory=dict)
    absorbs: dict[int, tuple[tuple[int, float], ...]] = field(default_factory=dict)

    @property
    def active(self) -> bool:
        return self.mode != "off"

    def for_base(self, combinations: Mapping[str, Mapping[str, float]], space: ParameterSpace) -> PriorState:
        """This prior on a base set whose parameters stand for ``combinations`` (base name -> held name ->
        SI coefficient, as :class:`IdentifiabilityReport` gives them)."""
        at = space.index
        absorbs = {at(b): tuple((at(j), float(c)) for j, c in row.items()) for b, row in combinations.items()}
        return replace(self, absorbs=absorbs)

    def std(self, idx: Sequence[int]) -> NDArray[np.float64]:
        r"""Prior standard deviations of the parameters ``idx`` (k,), SI; inf where flat.

        A base parameter that estimates :math:`\varphi_b + \sum_j c_{bj} \varphi_j` (held ones :math:`j`) gets
        that combination's prior, :math:`\sqrt{(\lambda_b \tau_b)^2 + \sum_j c_{bj}^2 (\lambda_j \tau_j)^2}`:
        flat when a held parameter it absorbs is flat (a frame's), since nothing then bounds the combination.
        """
        idx = list(idx)
        tau = self.tau[idx]
        own = tau * np.array([self.factors.get(self.families[i], 1.0) for i in idx])
        out = np.where(tau > 0, own, np.inf)
        for pos, i in enumerate(idx):
            if tau[pos] > 0 and i in self.absorbs:
                stds = [self.tau[j] * self.factors.get(self.families[j], 1.0) if self.tau[j] > 0 else np.inf
                        for j, _ in self.absorbs[i]]  # fmt: skip
                out[pos] = combined_std(own[pos], [c for _, c in self.absorbs[i]], stds)
        return out

    def rows(self, idx: Sequence[int]) -> NDArray[np.float64]:
        """The prior rows' weights ``sigma / (factor tau)`` of the parameters ``idx`` (k,); 0 where flat."""
        if not self.active:
            return np.zeros(len(idx))
        return self.sigma / self.std(idx)

    def to_dict(self, space: ParameterSpace) -> dict[str, Any]:
        """JSON-ready: the rule, each fitted family's factor and resulting prior std (SI), the weak parameters."""
        fitted = [space.index(n) for n in self.gamma]
        fams: dict[str, dict[str, Any]] = {}
        for i in fitted:
            f = self.families[i]
            if f and f not in fams:
                taus = sorted({float(self.tau[j]) for j in fitted if self.families[j] == f})
                factor = self.factors.get(f, 1.0)
                fams[f] = {
                    "unit": space.units[i],
                    "factor": factor,
                    "scale": taus[0] if len(taus) == 1 else None,
                    "std": taus[0] * factor if len(taus) == 1 else None,
                }
        out = {
            "rule": self.mode,
            "families": fams,
            "data_fraction": dict(self.gamma),
            "weakly_determined": self.weak(),
        }
        flat = sorted(n for n in untoleranced(space) & set(self.gamma) if self.tau[space.index(n)] == 0)
        if flat:
            out["without_prior"] = flat  # the dynamic families': no tolerance about their nominal
        widened = {space.names[i]: float(s) for i, s in zip(fitted, self.std(fitted))
                   if i in self.absorbs and self.tau[i] > 0}  # fmt: skip
        if widened:  # a base parameter's prior is its combination's: its std, SI, or flat (a frame's in it)
            out["combination_std"] = {n: s for n, s in widened.items() if np.isfinite(s)}
            out["flat_by_combination"] = [n for n, s in widened.items() if not np.isfinite(s)]
        return out

    def weak(self) -> list[str]:
        """Fitted parameters the prior decides more than the data do (data fraction below :data:`SHRUNK_FRACTION`)."""
        return [n for n, g in self.gamma.items() if g < SHRUNK_FRACTION]

    def describe(self, space: ParameterSpace) -> str:
        """One line for people: the rule and the prior std of each fitted family."""
        if not self.active:
            return "no prior (prior='off'): only what no poses can determine is held"
        parts, said = [], self.to_dict(space)
        for f, e in said["families"].items():
            std = "per-parameter scales" if e["std"] is None else format_value(e["std"], e["unit"], ".3g", small=True)
            parts.append(f"{f} {std} (x{e['factor']:.3g})")
        how = "scale estimated from the data" if self.mode == "estimated" else "fixed at the scales"
        text = f"Gaussian prior on the robot's corrections, {how}: std " + ", ".join(parts) if parts else ""
        flat = said.get("without_prior", [])
        if flat:
            free = f"no prior on {len(flat)} dynamic parameter(s) (inertia, friction, motor: no tolerance; param_scales= gives one)"
            text = f"{text}; {free}" if text else free[0].upper() + free[1:]
        return text or "no parameter fitted has a prior"


def initial_prior(
    mode: str, space: ParameterSpace, param_scales: Mapping[str, float] | None, mean: NDArray[np.float64]
) -> PriorState:
    """The prior before any estimate: every factor 1."""
    if mode not in PRIOR_MODES:
        raise DataError(f"prior= must be one of {', '.join(map(repr, PRIOR_MODES))}, got {mode!r}")
    tau, fams = prior_scales(space, param_scales)
    if mode == "off":
        tau, fams = np.zeros(len(space)), ("",) * len(space)
    factors = {f: 1.0 for f in fams if f}
    return PriorState(mode=mode, mean=np.array(mean, dtype=float), tau=tau, families=fams, factors=factors)


def neg_log_evidence(
    theta: NDArray[np.float64],
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    yy: float,
    n: int,
    v0: NDArray[np.float64],
    fam: NDArray[np.intp],
    sigma_known: float | None,
) -> tuple[float, NDArray[np.float64]]:
    r"""``-2 log p(y)`` (constants dropped) and its gradient at ``theta = [log sigma, log factor_f ...]``.

    The gradient is exact: :math:`\partial / \partial \log v_j = \gamma_j - m_j^2 / v_j` and
    :math:`\partial / \partial \log \sigma^2 = n - \sum_j \gamma_j - |y - J m|^2 / \sigma^2`.
    With ``sigma_known`` the noise is that value and its derivative 0.
    """
    sigma2 = sigma_known**2 if sigma_known is not None else float(np.exp(2 * theta[0]))
    lam2 = np.exp(2 * theta[1:])
    post = _posterior(G, h, yy, v0, fam, lam2, sigma2)
    if post is None:
        return float("inf"), np.zeros(len(theta))
    prior = v0 > 0
    logdet = 2 * float(np.sum(np.log(np.diag(post.factor))))
    value = (
        n * np.log(sigma2)
        - float(np.sum(np.log(post.prec[prior])))
        + logdet
        + post.ssr / sigma2
        + float(post.prec @ post.m**2)
    )
    if not np.isfinite(value):
        return float("inf"), np.zeros(len(theta))
    grad = np.zeros(len(theta))
    if sigma_known is None:
        grad[0] = 2 * (n - float(np.sum(post.gamma)) - post.ssr / sigma2)
    per = np.where(prior, post.gamma - post.m**2 * post.prec, 0.0)
    for f in range(len(lam2)):
        grad[1 + f] = 2 * float(np.sum(per[fam == f]))
    return float(value), grad


@dataclass(frozen=True, kw_only=True)
class _Posterior:
    """The Gaussian posterior of the linear model at one noise variance and set of factors (scaled units)."""

    factor: NDArray[
        np.float64
    ]  # the Cholesky factor of the posterior precision A in its lower triangle (its diagonal is read)
    prec: NDArray[np.float64]  # the prior precisions 1 / v (0 where flat), shape (k,)
    m: NDArray[np.float64]  # the posterior mean, shape (k,)
    gamma: NDArray[np.float64]  # the data fractions 1 - (A^-1)_jj / v_j (1 where flat), shape (k,)
    ssr: float  # |y - J m|^2


def _posterior(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    yy: float,
    v0: NDArray[np.float64],
    fam: NDArray[np.intp],
    lam2: NDArray[np.float64],
    sigma2: float,
) -> _Posterior | None:
    """The posterior of prior variances ``v0 * lam2[fam]``; None when its precision is not positive definite."""
    prior = v0 > 0
    prec = np.zeros(len(v0))
    prec[prior] = 1.0 / (v0[prior] * lam2[fam[prior]])
    return _posterior_of(G, h, yy, prec, sigma2)


def _posterior_of(
    G: NDArray[np.float64], h: NDArray[np.float64], yy: float, prec: NDArray[np.float64], sigma2: float
) -> _Posterior | None:
    """:func:`_posterior` of the prior precisions ``prec`` (k,), 0 where flat."""
    # LAPACK's potrf, potrs and potri called directly, without their wrappers' cost (a fixed point of tens
    # of updates of a k x k system: the wrappers were most of its time)
    A = G / sigma2
    A.flat[:: len(prec) + 1] += prec
    c, info = _lapack.dpotrf(A, lower=1, clean=0)
    if info != 0:  # not positive definite
        return None
    m = _lapack.dpotrs(c, h, lower=1)[0] / sigma2
    Ainv = _lapack.dpotri(c, lower=1)[0]  # the inverse's lower triangle: its diagonal is read
    gamma = 1.0 - prec * np.diagonal(Ainv)  # 1 where flat (prec 0)
    ssr = max(yy - 2 * float(m @ h) + float(m @ G @ m), 0.0)
    return _Posterior(factor=c, prec=prec, m=m, gamma=gamma, ssr=ssr)


def estimate(
    state: PriorState,
    Js: NDArray[np.float64],
    y: NDArray[np.float64],
    idx: Sequence[int],
    scales: NDArray[np.float64],
    names: Sequence[str],
    *,
    sigma_known: float | None,
    sigma_floor: float,
) -> PriorState:
    """The prior re-estimated on the linear model ``y = Js z + e`` of the fitted parameters ``idx``.

    Parameters
    ----------
    state : PriorState
    Js : ndarray, shape (n, k)
        Whitened, weighted Jacobian with columns times ``scales`` (the solver's scaled problem).
    y : ndarray, shape (n,)
        Whitened residual of the linear model at the prior mean: ``r + Js z`` with ``z`` the
        solution's offset from the prior mean in scaled units.
    idx : sequence of int, shape (k,)
        Space positions of the fitted parameters.
    scales : ndarray, shape (k,)
        Their solver scales, SI.
    names : sequence of str, shape (k,)
        Their names (the keys of ``gamma``).
    sigma_known : float, optional
        The noise level of the whitened residuals when it is known (given, or a covariance).
    sigma_floor : float
        Smallest noise level (rounding of noise-free data).

    Returns
    -------
    PriorState
        With ``sigma``, the factors (``mode='estimated'``) and the data fractions at the optimum.
    """
    if not state.active or not len(idx):
        return state
    idx = list(idx)
    n, k = Js.shape
    names_f = sorted({state.families[i] for i in idx if state.families[i]})
    fam = np.array([names_f.index(state.families[i]) if state.families[i] else 0 for i in idx], dtype=np.intp)
    v0 = _unit_variances(state, idx, scales)
    G, h, yy = Js.T @ Js, Js.T @ y, float(y @ y)
    lam2 = np.array([state.factors.get(f, 1.0) ** 2 for f in names_f])
    sigma2 = sigma_known**2 if sigma_known is not None else max(yy / max(n - k, 1), sigma_floor**2)
    estimated = state.mode == "estimated"
    sigma2, lam2, settled = evidence_fixed_point(
        G, h, yy, n, v0, fam, lam2, sigma2, estimate_factors=estimated, sigma_known=sigma_known, sigma_floor=sigma_floor
    )
    if estimated and len(lam2) and not settled:
        sigma2, lam2 = _best_evidence(G, h, yy, n, v0, fam, lam2, sigma2, sigma_known, sigma_floor)
    if estimated and len(lam2):
        lam2 = marginal_factors(G, h, yy, n, v0, fam, lam2, sigma2)
    out = replace(
        state, sigma=float(np.sqrt(sigma2)), factors=state.factors | dict(zip(names_f, np.sqrt(lam2).tolist()))
    )
    gamma = _fractions(out, G, h, yy, v0, fam, lam2, sigma2, Js, idx, scales)
    return replace(out, gamma=dict(zip(names, gamma.tolist())))


def _unit_variances(state: PriorState, idx: list[int], scales: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each fitted parameter's prior variance at its family's factor 1 (k,), scaled units; 0 where flat. A base
    parameter's is its combination's (:meth:`PriorState.std`) at the other families' current factors."""
    lam = np.array([state.factors.get(state.families[i], 1.0) for i in idx])
    std = state.std(idx) / lam
    return np.where(np.isfinite(std), (std / scales) ** 2, 0.0)


def _fractions(
    state: PriorState,
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    yy: float,
    v0: NDArray[np.float64],
    fam: NDArray[np.intp],
    lam2: NDArray[np.float64],
    sigma2: float,
    Js: NDArray[np.float64],
    idx: Sequence[int],
    scales: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The data fractions (k,) of ``state`` (its factors ``lam2``, noise ``sigma2``): the posterior's, from its Cholesky
    factor (:func:`_posterior`); :func:`data_fractions` (an SVD of the rows) where that is not positive definite."""
    post = _posterior(G, h, yy, v0, fam, lam2, sigma2)
    return np.clip(post.gamma, 0.0, 1.0) if post is not None else data_fractions(state, Js, idx, scales)


estimate_prior = estimate
"""The public name of :func:`estimate` (``robotcal.identification.estimate_prior``): the cross-validation of
``parameters="auto"`` estimates each fold's prior with it."""


def _best_evidence(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    yy: float,
    n: int,
    v0: NDArray[np.float64],
    fam: NDArray[np.intp],
    lam2: NDArray[np.float64],
    sigma2: float,
    sigma_known: float | None,
    sigma_floor: float,
) -> tuple[float, NDArray[np.float64]]:
    """The largest evidence found by L-BFGS-B (exact gradient) from where the fixed point stopped and from
    uniform factors: for the rare case where MacKay's updates do not settle (a factor creeping to a bound)."""
    F = len(lam2)
    lo, hi = np.log(FACTOR_BOUNDS[0]), np.log(FACTOR_BOUNDS[1])
    s_lo = np.log(sigma_floor)
    s_hi = np.log(max(np.sqrt(yy / max(n, 1)), sigma_floor) * 10)
    bounds = [(s_lo, max(s_hi, s_lo))] + [(lo, hi)] * F
    starts = [np.log(lam2) / 2] + [np.full(F, np.log(x)) for x in (1e-2, 1.0, 1e2)]
    s0 = 0.5 * np.log(sigma2)
    args = (G, h, yy, n, v0, fam, sigma_known)
    import scipy.optimize  # imported here: slow to import, and only this fallback needs it

    best = (neg_log_evidence(np.concatenate([[s0], starts[0]]), *args)[0], sigma2, lam2)
    for x in starts:
        x0 = np.clip(np.concatenate([[s0], x]), [b[0] for b in bounds], [b[1] for b in bounds])
        res = scipy.optimize.minimize(neg_log_evidence, x0, args=args, jac=True, method="L-BFGS-B", bounds=bounds)
        if np.isfinite(res.fun) and res.fun < best[0] - 1e-9:
            sig = sigma_known**2 if sigma_known is not None else float(np.exp(2 * res.x[0]))
            best = (float(res.fun), sig, np.exp(2 * np.asarray(res.x[1:])))
    return best[1], best[2]


HYPER_LOG_STD = float(np.log(10.0))
"""Standard deviation of the log-normal hyperprior on each family factor: centred on 1 (the scales), a
factor of 10 either way at one standard deviation. Weak: the data decide wherever they can."""
LOG_FACTOR_STEP = 0.05
"""Step of the quadrature over each log factor ..."""
COARSE_STEP = 0.25
"""... on the part of :data:`FACTOR_BOUNDS` that a grid of this step finds within ``exp(-LOG_SPAN)`` of
the largest posterior density."""
LOG_SPAN = 30.0


def _log_factor_posterior(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    yy: float,
    n: int,
    v0: NDArray[np.float64],
    fam: NDArray[np.intp],
    lam2: NDArray[np.float64],
    sigma2: float,
    f: int,
) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    r"""``grid -> log p(y | lambda_f) + log p(lambda_f)`` at each log factor of ``grid`` (g,) of family ``f``,
    the other factors at ``lam2`` (constants dropped), shape (g,); ValueError where a value is not finite.

    The posterior precision is :math:`A(t) = B + t D` with :math:`t = \lambda_f^{-2}`, :math:`D` the
    family's prior precisions at factor 1 and :math:`B` the rest (the data's and the other families').
    One simultaneous diagonalisation (:math:`W^T B W = I - \Delta`, :math:`W^T D W = \Delta`, from the
    Cholesky factor of :math:`B + D`) gives every grid point in O(k_f): D has rank k_f (the family's
    parameters), so only k_f entries of :math:`\Delta` are not 0, from one eigendecomposition of k_f x k_f.
    """
    prior = v0 > 0
    inf = prior & (fam == f)
    k, k_f = len(v0), int(np.sum(inf))
    p0 = np.zeros(k)
    p0[prior] = 1.0 / (v0[prior] * lam2[fam[prior]])
    d = 1.0 / v0[inf]  # the family's prior precisions at factor 1 (k_f,)
    p0[inf] = d
    BD = G / sigma2
    BD.flat[:: k + 1] += p0  # B + D
    L, info = _lapack.dpotrf(BD, lower=1, clean=1)
    if info != 0:
        raise np.linalg.LinAlgError("the posterior precision is not positive definite")
    # Delta's non-zero entries are those of L^-1 D L^-T = X X^T, X = L^-1 D^(1/2) on the family's k_f columns
    # (k, k_f): the eigenvalues of X^T X = V Delta V^T (k_f, k_f), the directions U = X V Delta^(-1/2), so that
    # c2 delta = (U^T g)^2 delta = (V^T X^T g)^2 with g = L^-1 h / sigma^2, without dividing by a small delta
    E = np.zeros((k, k_f))
    E[np.flatnonzero(inf), np.arange(k_f)] = np.sqrt(d)
    X = _lapack.dtrtrs(L, E, lower=1)[0]
    delta, V, info = _lapack.dsyev(X.T @ X, compute_v=1, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError("the simultaneous diagonalisation did not converge")
    delta = np.clip(delta, 0.0, 1.0)
    c2d = (V.T @ (X.T @ _lapack.dtrtrs(L, h, lower=1)[0]) / sigma2) ** 2  # c2 times delta, (k_f,)

    def value(grid: NDArray[np.float64]) -> NDArray[np.float64]:
        # with t = lambda^-2, W^T A(t) W = diag(e), e = 1 + (t - 1) delta; up to terms constant in t,
        # -2 log p(y) = -k_f log t + sum log e - h^T A^-1 h / sigma^4, the last = -sum c2 / e, written
        # as sum c2 delta (t - 1) / e to keep its change over t exact where sigma is tiny
        tm1 = np.expm1(-2 * grid)[:, None]
        x = tm1 * delta[None, :]
        e = 1.0 + x
        if e.size and e.min() <= 0:
            raise np.linalg.LinAlgError("the posterior precision is not positive definite")
        nle = 2 * k_f * grid + np.log1p(x).sum(axis=1) + (tm1 / e) @ c2d
        lw = -0.5 * nle - 0.5 * (grid / HYPER_LOG_STD) ** 2
        if not np.isfinite(lw).all():
            raise ValueError("the evidence is not finite on the grid")
        return lw

    return value


def marginal_factors(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    yy: float,
    n: int,
    v0: NDArray[np.float64],
    fam: NDArray[np.intp],
    lam2: NDArray[np.float64],
    sigma2: float,
) -> NDArray[np.float64]:
    r"""Each family's factor squared as its posterior mean, the factor integrated out instead of maximised.

    With a log-normal hyperprior :math:`\log \lambda_f \sim \mathcal{N}(0, s_h^2)`
    (:data:`HYPER_LOG_STD`), the posterior of :math:`\log \lambda_f` (the noise and the other factors
    at ``sigma2`` and ``lam2``) is :math:`p(y \mid \lambda) \, p(\lambda)`, by quadrature on a grid of
    step :data:`LOG_FACTOR_STEP` where it is not negligible within :data:`FACTOR_BOUNDS`. The prior
    variance used is then
    :math:`E[\lambda_f^2 \mid y] \, v_{0j}`: the variance of the hierarchical prior that the data
    leave, which carries the factor's own uncertainty. Where a family has few parameters, or the data
    fix its scale poorly, that mean lies above the maximum (the evidence's tail towards wide priors is
    long), so a weak direction is shrunk less than under the plug-in maximum; where the scale is well
    determined the two agree.

    Parameters
    ----------
    G, h, yy, n, v0, fam
        As :func:`evidence_fixed_point`.
    lam2 : ndarray, shape (F,)
        The factors squared at the evidence's maximum.
    sigma2 : float
        The noise variance there.

    Returns
    -------
    ndarray, shape (F,)
        :math:`E[\lambda_f^2 \mid y]` per family, within :data:`FACTOR_BOUNDS` squared.
    """
    lo, hi = np.log(FACTOR_BOUNDS[0]), np.log(FACTOR_BOUNDS[1])
    coarse = np.arange(lo, hi + 1e-9, COARSE_STEP)
    out = np.array(lam2, dtype=float)
    for f in range(len(lam2)):
        try:
            post = _log_factor_posterior(G, h, yy, n, v0, fam, lam2, sigma2, f)
            lw = post(coarse)
            # the fine grid spans where the coarse one is within exp(-LOG_SPAN) of its largest value
            near = coarse[lw > lw.max() - LOG_SPAN]
            grid = np.arange(max(near[0] - COARSE_STEP, lo), min(near[-1] + COARSE_STEP, hi) + 1e-9, LOG_FACTOR_STEP)
            lw = post(grid)
        except (np.linalg.LinAlgError, ValueError, IndexError):  # not positive definite, or no finite value
            continue
        w = np.exp(lw - lw.max())
        out[f] = float((w * np.exp(2 * grid)).sum() / w.sum())
    return out


EB_ITERATIONS = 500
"""Iterations of the evidence fixed point at most (it usually settles in tens)."""
EB_TOL = 1e-7
"""... until the noise variance and every factor change by less than this, relative."""


def _factor_update(
    post: _Posterior, bins: NDArray[np.intp], inv_v0: NDArray[np.float64], F: int
) -> NDArray[np.float64]:
    r"""The factors (squared, (F,)) after one update of :func:`evidence_fixed_point`: per family ``f``,
    :math:`\sum_{j \in f} m_j^2 / v_{0j}` over :math:`\sum_{j \in f} \gamma_j`, clipped to :data:`FACTOR_BOUNDS`
    squared (the lower bound where the data fractions sum to nothing). ``bins``: each parameter's family (F for
    a flat prior), ``inv_v0``: 1 / v0 (0 where flat)."""
    lo, hi = FACTOR_BOUNDS[0] ** 2, FACTOR_BOUNDS[1] ** 2
    g = np.bincount(bins, weights=post.gamma, minlength=F + 1)[:F]
    t = np.bincount(bins, weights=post.m**2 * inv_v0, minlength=F + 1)[:F]
    return np.where(g > 1e-12, np.clip(t / np.where(g > 1e-12, g, 1.0), lo, hi), lo)


def _prior_bins(v0: NDArray[np.float64], fam: NDArray[np.intp], F: int) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """The prior precisions at factor 1 (k,), 0 where flat, and each parameter's family (k,), F where flat."""
    prior = v0 > 0
    return np.where(prior, 1.0 / np.where(prior, v0, 1.0), 0.0), np.where(prior, fam, F)


def _noise_update(post: _Posterior, n: int, sigma_floor: float) -> float:
    r"""The noise variance after one update of :func:`evidence_fixed_point`: :math:`|y - J m|^2 / (n -
    \sum_j \gamma_j)` (:math:`|y - J m|^2` alone when no degree of freedom is left), at least
    ``sigma_floor`` squared."""
    dof = n - float(post.gamma.sum())
    return max(post.ssr / dof if dof > 0 else post.ssr, sigma_floor**2)


def _log_change(sigma2: float, new_sigma2: float, lam2: NDArray[np.float64], new_lam2: NDArray[np.float64]) -> float:
    """The largest change of the noise variance or a factor (squared) in one update, relative (in log)."""
    return max(abs(np.log(new_sigma2 / sigma2)), float(np.abs(np.log(new_lam2 / lam2)).max()) if len(lam2) else 0.0)


def evidence_fixed_point(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    yy: float,
    n: int,
    v0: NDArray[np.float64],
    fam: NDArray[np.intp],
    lam2: NDArray[np.float64],
    sigma2: float,
    *,
    estimate_factors: bool,
    sigma_known: float | None,
    sigma_floor: float,
) -> tuple[float, NDArray[np.float64], bool]:
    r"""The noise variance and family factors (squared) that maximise the evidence: MacKay's fixed point.

    With the posterior :math:`A = G/\sigma^2 + V^{-1}`, :math:`m = A^{-1} h / \sigma^2` and the data
    fractions :math:`\gamma_j = 1 - (A^{-1})_{jj} / v_j` (1 for a flat prior), the stationary
    conditions of :func:`_neg_log_evidence` are

    .. math::  \lambda_f^2 = \frac{\sum_{j \in f} m_j^2 / v_{0j}}{\sum_{j \in f} \gamma_j}, \qquad
               \sigma^2 = \frac{|y - J m|^2}{n - \sum_j \gamma_j},

    iterated until they hold (factors within :data:`FACTOR_BOUNDS`, the noise above ``sigma_floor``).

    Parameters
    ----------
    G, h, yy, n
        ``J^T J`` (k, k), ``J^T y`` (k,), ``y^T y`` and the number of equations.
    v0 : ndarray, shape (k,)
        Prior variances before the factors (scaled units); 0 for a flat prior.
    fam : ndarray of int, shape (k,)
        Each parameter's family (an index into ``lam2``).
    lam2 : ndarray, shape (F,)
        Starting factors, squared.
    sigma2 : float
        Starting noise variance.
    estimate_factors, sigma_known, sigma_floor
        Whether the factors are estimated (else they stay), the noise level when it is known (the
        variance then stays at ``sigma2``) and the smallest noise level.

    Returns
    -------
    sigma2 : float
    lam2 : ndarray, shape (F,)
    settled : bool
        Whether the updates settled within :data:`EB_ITERATIONS` (else the caller looks further).
    """
    lam2, F = np.array(lam2, dtype=float), len(lam2)
    inv_v0, bins = _prior_bins(v0, fam, F)
    for _ in range(EB_ITERATIONS):
        post = _posterior_of(G, h, yy, inv_v0 / np.append(lam2, 1.0)[bins], sigma2)
        if post is None:
            break
        new_lam2 = _factor_update(post, bins, inv_v0, F) if estimate_factors else lam2.copy()
        new_sigma2 = sigma2 if sigma_known is not None else _noise_update(post, n, sigma_floor)
        moved, sigma2, lam2 = _log_change(sigma2, new_sigma2, lam2, new_lam2), new_sigma2, new_lam2
        if moved < EB_TOL:
            return sigma2, lam2, True
    return sigma2, lam2, False


def data_fractions(
    state: PriorState, Js: NDArray[np.float64], idx: Sequence[int], scales: NDArray[np.float64]
) -> NDArray[np.float64]:
    r"""Each fitted parameter's data fraction :math:`1 - \mathrm{posterior\ var} / \mathrm{prior\ var}`, shape (k,).

    1 where the prior is flat (or absent), 0 where only the prior determines the parameter.
    """
    D = state.rows(idx) * scales  # the prior rows of the scaled problem: sigma / sqrt(v)
    M = np.vstack([triangle(Js), np.diag(D)]) / state.sigma  # Js's triangle: the same posterior, on k rows
    _, s, Vt = np.linalg.svd(M, full_matrices=False)
    post = np.sum((Vt / np.where(s > 0, s, np.inf)[:, None]) ** 2, axis=0)  # posterior variance, scaled
    with np.errstate(divide="ignore"):
        prior_var = np.where(D > 0, (state.sigma / np.where(D > 0, D, 1.0)) ** 2, np.inf)
    return np.where(np.isfinite(prior_var), np.clip(1.0 - post / prior_var, 0.0, 1.0), 1.0)


def changed(old: PriorState, new: PriorState, tol: float) -> bool:
    """Whether the noise level or a factor moved by more than ``tol`` (relative)."""
    if not new.active:
        return False
    pairs = [(old.sigma, new.sigma)] + [(old.factors.get(f, 1.0), v) for f, v in new.factors.items()]
    return any(abs(np.log(max(b, 1e-300) / max(a, 1e-300))) > tol for a, b in pairs)
