r"""Non-linear least-squares identification of kinematic parameters (the paper's Step 3).

At iterate :math:`\varphi^k` the model is linearised, :math:`\Delta y = A\,\Delta\varphi` with
:math:`A = \partial f/\partial\varphi` (the paper's Eqs. 8-12 and Table 2), and a correction is
computed from that linear least-squares problem:

* ``method="gauss-newton"``: the least-squares solution itself, as in the paper;
* ``method="levenberg-marquardt"``: the solution of the damped problem
  :math:`\min \|A\Delta - r\|^2 + \lambda \|D \Delta\|^2` with Marquardt's scaling
  :math:`D = \mathrm{diag}(A^T A)^{1/2}`; a step is taken only when it lowers the cost, and
  :math:`\lambda` shrinks after a success and grows after a failure.

Both work on the Jacobian with its columns multiplied by the parameter scales (nominal
uncertainties) and solve with an SVD-based least-squares routine, never by inverting
:math:`A^T A`. Residuals are the measured minus the modelled tool position (and, with
orientation data, the rotation vector of :math:`R_{meas} R_{model}^T`), whitened by per-axis
weights or a measurement covariance.

Robust losses (``loss="huber"`` or ``"cauchy"``) reweight each pose by its residual norm
``u = |r_i| / s`` (iteratively reweighted least squares), with ``s`` a robust (median-based)
estimate of the per-axis noise unless ``loss_scale`` gives it: Huber ``w = min(1, c/u)``,
Cauchy ``w = 1 / (1 + (u/c)^2)``, with ``c`` the 95 % point of the chi distribution of a clean
residual norm (2.80 for positions). Every result carries a per-pose outlier score ``u`` and
flags the poses above the 99.9 % point (4.03 for positions), whatever the loss.

Before solving, :func:`robotcal.identifiability.analyze_jacobian` checks what the poses can
determine. By default the identifiable base set is solved for and the rest held at nominal,
with a warning; ``unidentifiable="error"`` raises instead. Nominal values can sit at special
points (a tool point on a wrist axis) where a parameter has no first-order effect; so when
parameters were held, identifiability is judged again at the solution and the fit repeated
with the larger base set (at most three rounds). There a direction joins only if the data
determine it better than its nominal uncertainty: its singular value must exceed the noise
level estimated from the residuals. Noise-free data thus recover every parameter that the
as-built arm makes visible, and noisy data do not chase the ones below the noise.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import scipy.linalg
import scipy.stats
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from robotcal.errors import DataError, IdentifiabilityError
from robotcal.identifiability import RANK_TOL, IdentifiabilityReport, analyze_jacobian
from robotcal.kinematics import marker_jacobian, parameter_jacobian
from robotcal.measurements import Measurements
from robotcal.parameters import select_parameters
from robotcal.robot import RobotModel

COND_WARN = 100.0
"""Condition number of the scaled base-set Jacobian above which the result warns that noise
reaches the parameters amplified."""

CORRELATION_WARN = 0.95
"""Pairs of identified parameters whose correlation exceeds this in magnitude are flagged."""

METHODS = ("gauss-newton", "levenberg-marquardt")
LOSSES = ("linear", "huber", "cauchy")
_ALIASES = {"gn": "gauss-newton", "lm": "levenberg-marquardt"}


def _chi(q: float, dof: int) -> float:
    return float(np.sqrt(scipy.stats.chi2.ppf(q, dof)))


@dataclass(frozen=True)
class Iteration:
    """One iteration of the solver.

    Attributes
    ----------
    iteration : int
        1-based iteration number.
    rms_residual : float
        RMS of the per-pose position error norm before the step, m.
    step_norm : float
        Euclidean norm of the correction, SI (m and rad).
    scaled_step : float
        Norm of the correction in units of the parameter scales.
    cost : float
        Half the weighted sum of squared (whitened) residuals before the step.
    damping : float
        Levenberg-Marquardt lambda used for the step (0 for Gauss-Newton).
    """

    iteration: int
    rms_residual: float
    step_norm: float
    scaled_step: float = 0.0
    cost: float = 0.0
    damping: float = 0.0


@dataclass
class IdentificationResult:
    """Outcome of :func:`identify`; serialises with :meth:`to_dict` / :meth:`to_json`.

    Attributes
    ----------
    model : str
        Name of the model that was calibrated.
    names : list of str
        Identified parameters (the base set), shape (k,).
    units : list of str
        Their units (``'m'`` or ``'rad'``).
    initial, identified, std : ndarray, shape (k,)
        Starting values, identified values and standard errors (SI).
    parameters : ndarray, shape (P,)
        The whole parameter vector after the fit (use :meth:`calibrated_model`).
    status : {'converged', 'max_iterations', 'diverged', 'singular'}
    message : str
        Why the iteration stopped; for ``converged`` it names the test (step or cost).
    iterations : int
    history : list of Iteration
    singular_values : ndarray, shape (k,)
        Singular values of the final scaled, weighted Jacobian, m per nominal uncertainty.
    condition_number : float
    residuals : ndarray, shape (N, 3) or (N, 6)
        Measured minus model (m; and rad for orientation rows) at the solution, unwhitened.
    covariance : ndarray, shape (k, k)
        Parameter covariance, SI squared.
    correlation : ndarray, shape (k, k)
    noise_sigma : float
        Standard deviation of the whitened residuals used for the covariance: estimated from
        the residuals, or the one given.
    noise_sigma_source : {'estimated', 'given'}
    identifiability : IdentifiabilityReport
        The analysis of the parameters asked for, at the start and, when parameters were held,
        again at the solution (the last one that decided the base set).
    unidentifiable : list of str
        Parameters asked for but held at nominal.
    weights : ndarray, shape (N,)
        Final robust weight of each pose (1 for the linear loss).
    outlier_scores : ndarray, shape (N,)
        Residual norm of each pose over the robust noise scale.
    outliers : ndarray of bool, shape (N,)
        Poses whose score exceeds the 99.9 % point of a clean residual.
    method, loss : str
    warnings : list of str
    """

    model: str
    names: list[str]
    units: list[str]
    initial: NDArray[np.float64]
    identified: NDArray[np.float64]
    std: NDArray[np.float64]
    parameters: NDArray[np.float64]
    status: str
    message: str
    iterations: int
    history: list[Iteration] = field(default_factory=list)
    singular_values: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    condition_number: float = float("inf")
    residuals: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    covariance: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    correlation: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    noise_sigma: float = 0.0
    noise_sigma_source: str = "estimated"
    identifiability: IdentifiabilityReport | None = None
    unidentifiable: list[str] = field(default_factory=list)
    weights: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    outlier_scores: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    outliers: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    method: str = "gauss-newton"
    loss: str = "linear"
    warnings: list[str] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        """True when a convergence test was met."""
        return self.status == "converged"

    @property
    def rms_residual(self) -> float:
        """RMS of the per-pose position error norm at the solution, m."""
        r = self.residuals[:, :3]
        return float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) if len(r) else 0.0

    def high_correlations(self, threshold: float = CORRELATION_WARN) -> list[tuple[str, str, float]]:
        """Pairs of identified parameters with ``|correlation| > threshold``, strongest first."""
        C = self.correlation
        pairs = [
            (self.names[i], self.names[j], float(C[i, j]))
            for i in range(len(self.names))
            for j in range(i + 1, len(self.names))
            if abs(C[i, j]) > threshold
        ]
        return sorted(pairs, key=lambda p: -abs(p[2]))

    def calibrated_model(self, model: RobotModel) -> RobotModel:
        """``model`` with the identified parameters, as a new description."""
        return model.with_parameters(self.parameters)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI units)."""
        finite = lambda v: float(v) if np.isfinite(v) else None  # noqa: E731
        return {
            "model": self.model,
            "status": self.status,
            "message": self.message,
            "method": self.method,
            "loss": self.loss,
            "iterations": self.iterations,
            "parameters": [
                {"name": n, "unit": u, "initial": float(a), "identified": float(b), "std": float(s)}
                for n, u, a, b, s in zip(self.names, self.units, self.initial, self.identified, self.std)
            ],
            "unidentifiable": list(self.unidentifiable),
            "identifiability": self.identifiability.to_dict() if self.identifiability else None,
            "rms_residual_m": self.rms_residual,
            "noise_sigma": self.noise_sigma,
            "noise_sigma_source": self.noise_sigma_source,
            "covariance": self.covariance.tolist(),
            "correlation": self.correlation.tolist(),
            "high_correlations": [{"a": a, "b": b, "correlation": c} for a, b, c in self.high_correlations()],
            "singular_values": [float(s) for s in self.singular_values],
            # JSON has no infinity: an exactly singular Jacobian reports null
            "condition_number": finite(self.condition_number),
            "poses": {
                "count": int(len(self.residuals)),
                "weights": self.weights.tolist(),
                "outlier_scores": self.outlier_scores.tolist(),
                "outliers": np.flatnonzero(self.outliers).tolist(),
            },
            "history": [asdict(h) for h in self.history],
            "warnings": list(self.warnings),
        }

    def to_json(self, **kwargs: Any) -> str:
        """:meth:`to_dict` as a JSON string."""
        return json.dumps(self.to_dict(), allow_nan=False, **kwargs)


# ----------------------------------------------------------------------------- the problem


@dataclass(frozen=True)
class _Problem:
    """Measurements, the selection and the whitening, with the residual model."""

    model: RobotModel
    data: Measurements
    use_orientation: bool
    whitener: NDArray[np.float64]  # (d, d)

    @property
    def dim(self) -> int:
        return 6 if self.use_orientation else 3

    def residuals(self, phi: NDArray[np.float64], idx: Sequence[int]) -> tuple[NDArray, NDArray, NDArray]:
        """Unwhitened residuals (N, d), whitened residuals (N, d) and whitened Jacobian (N, d, k)."""
        if self.data.marker is not None and not self.use_orientation:
            pts, Jm = marker_jacobian(self.model, self.data.q, self.data.marker, phi)
            r, A = self.data.position - pts, Jm[:, :, idx]
            W = self.whitener
            return r, r @ W.T, W @ A
        T, J = parameter_jacobian(self.model, self.data.q, phi)
        r = self.data.position - T[:, :3, 3]
        A = J[:, :3][:, :, idx]
        if self.use_orientation:
            rot = Rotation.from_matrix(self.data.orientation @ np.swapaxes(T[:, :3, :3], 1, 2)).as_rotvec()
            r = np.concatenate([r, rot], axis=1)
            A = np.concatenate([A, J[:, 3:][:, :, idx]], axis=1)
        W = self.whitener
        return r, r @ W.T, W @ A


def _whitener(dim: int, weights: ArrayLike | None, covariance: ArrayLike | None) -> tuple[NDArray[np.float64], bool]:
    """Whitening matrix (d, d) and whether it makes the residual variance known (covariance)."""
    if weights is not None and covariance is not None:
        raise DataError("give per-axis weights or a measurement covariance, not both")
    if covariance is not None:
        C = np.asarray(covariance, dtype=float)
        if C.shape != (dim, dim) or not np.all(np.isfinite(C)) or not np.allclose(C, C.T):
            raise DataError(f"measurement covariance must be a finite symmetric ({dim}, {dim}) matrix, got shape {C.shape}")
        try:
            L = np.linalg.cholesky(C)
        except np.linalg.LinAlgError:
            raise DataError("measurement covariance is not positive definite") from None
        return scipy.linalg.solve_triangular(L, np.eye(dim), lower=True), True
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (dim,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise DataError(f"weights must be {dim} positive numbers (x, y, z{', rx, ry, rz' if dim == 6 else ''}), got {w.tolist()}")
        return np.diag(np.sqrt(w)), False
    return np.eye(dim), False


def _robust_scale(rw: NDArray[np.float64], k: int) -> float:
    """Median-based estimate of the per-axis standard deviation of whitened residuals (N, d)."""
    N, d = rw.shape
    norms = np.linalg.norm(rw, axis=1)
    s = float(np.median(norms)) / _chi(0.5, d)
    dof = N * d - k
    return s * np.sqrt(N * d / dof) if dof > 0 else s


def _robust_weights(rw: NDArray[np.float64], loss: str, scale: float) -> NDArray[np.float64]:
    if loss == "linear" or scale <= 0:
        return np.ones(len(rw))
    c = _chi(0.95, rw.shape[1])
    u = np.linalg.norm(rw, axis=1) / scale
    if loss == "huber":
        return np.minimum(1.0, c / np.maximum(u, 1e-300))
    return 1.0 / (1.0 + (u / c) ** 2)


def _check_inputs(model: RobotModel, data: Measurements, names: list[str]) -> None:
    if data.q.shape[1] != model.n_joints:
        raise DataError(f"measurements have {data.q.shape[1]} joint columns, model {model.name!r} has {model.n_joints} joints")
    N = len(data)
    if N == 0:
        raise DataError("no poses to identify from")
    if N > 1 and np.all(np.ptp(data.q, axis=0) == 0) and data.n_markers == 1:
        raise DataError(f"all {N} poses have the same joint values: they carry the information of one pose")
    frames = sorted({n.split("_")[0] for n in names if n.startswith(("base_", "tool_", "marker"))})
    if frames and N < 3:
        raise DataError(f"identifying the {' and '.join(frames)} frame needs at least 3 poses, got {N}")


def identify(
    model: RobotModel,
    data: Measurements,
    parameters: str | Sequence[str] = "d*",
    *,
    method: str = "gauss-newton",
    loss: str = "linear",
    loss_scale: float | None = None,
    initial: ArrayLike | None = None,
    use_orientation: bool | None = None,
    weights: ArrayLike | None = None,
    covariance: ArrayLike | None = None,
    noise_sigma: float | None = None,
    unidentifiable: str = "reduce",
    xtol: float = 1e-8,
    ftol: float = 1e-14,
    max_iterations: int = 50,
    rank_tol: float = RANK_TOL,
) -> IdentificationResult:
    """Identify kinematic parameters from measured joint values and tool poses.

    Parameters
    ----------
    model : RobotModel
        The model being calibrated (its nominal parameters are the starting point).
    data : Measurements
        N poses: ``q`` (N, n), ``position`` (N, 3) m, optionally ``orientation`` (N, 3, 3).
    parameters : str or sequence of str
        Names, patterns or groups (see :func:`robotcal.parameters.select_parameters`).
    method : {'gauss-newton', 'levenberg-marquardt'} (or 'gn', 'lm')
    loss : {'linear', 'huber', 'cauchy'}
    loss_scale : float, optional
        Per-axis noise scale of the whitened residuals for the robust loss, m; default a
        median-based estimate, updated every iteration.
    initial : array_like, shape (P,), optional
        Full starting parameter vector; default ``model.parameters``.
    use_orientation : bool, optional
        Use orientation residuals; default True when ``data.orientation`` is present.
    weights : array_like, shape (3,) or (6,), optional
        Relative per-axis weights (inverse variances) of x, y, z (and rx, ry, rz).
    covariance : array_like, shape (3, 3) or (6, 6), optional
        Covariance of one pose's measurement (m^2, rad^2); makes the noise level known.
    noise_sigma : float, optional
        Known standard deviation of the (whitened) residuals; default estimated from them.
    unidentifiable : {'reduce', 'error'}
        What to do with parameters the poses cannot determine: hold them at nominal and solve
        for the base set (with a warning), or raise :class:`IdentifiabilityError`.
    xtol : float
        Converged when the correction, in units of the parameter scales, has norm below this.
    ftol : float
        Converged when an accepted step lowers the cost by less than this fraction.
    max_iterations : int
    rank_tol : float
        Relative singular-value floor of the numerical rank.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ParameterError
        A name, pattern or group matches no parameter.
    DataError
        Too few poses or equations, identical poses, or malformed options.
    IdentifiabilityError
        With ``unidentifiable="error"``, when the poses cannot determine every parameter.
    """
    method = _ALIASES.get(method, method)
    if method not in METHODS:
        raise DataError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    if loss not in LOSSES:
        raise DataError(f"unknown loss {loss!r}; use one of {', '.join(LOSSES)}")
    if unidentifiable not in ("reduce", "error"):
        raise DataError(f"unidentifiable must be 'reduce' or 'error', got {unidentifiable!r}")
    if not (xtol > 0 and ftol >= 0 and max_iterations >= 1):
        raise DataError("xtol must be positive, ftol non-negative and max_iterations at least 1")
    if loss_scale is not None and not (np.isfinite(loss_scale) and loss_scale > 0):
        raise DataError(f"loss_scale must be a positive number, got {loss_scale}")
    if noise_sigma is not None and not (np.isfinite(noise_sigma) and noise_sigma > 0):
        raise DataError(f"noise_sigma must be a positive number, got {noise_sigma}")

    asked = select_parameters(model, parameters)
    asked_names = [model.parameter_names[i] for i in asked]
    _check_inputs(model, data, asked_names)
    if use_orientation is None:
        use_orientation = data.orientation is not None
    if use_orientation and data.orientation is None:
        raise DataError("orientation residuals asked for, but the measurements have no orientation")
    if data.marker is not None and data.n_markers > model.n_markers:
        raise DataError(f"the measurements hold {data.n_markers} markers, model {model.name!r} has {model.n_markers}")
    if use_orientation and data.marker is not None and np.any(data.marker > 0):
        raise DataError("orientation data with several markers are not supported: give one or the other")
    dim = 6 if use_orientation else 3
    W, variance_known = _whitener(dim, weights, covariance)
    problem = _Problem(model, data, bool(use_orientation), W)
    N = len(data)
    m_eq = N * dim
    if m_eq < len(asked):
        raise DataError(f"{N} poses give {m_eq} equations, fewer than the {len(asked)} parameters to identify")

    phi = model.parameters if initial is None else np.array(initial, dtype=float)
    if phi.shape != model.parameters.shape or not np.all(np.isfinite(phi)):
        raise DataError(f"initial parameter vector must be finite with shape {model.parameters.shape}")
    phi0 = phi.copy()
    all_scales = model.parameter_scales

    # What can these poses determine?
    r, rw, A = problem.residuals(phi, asked)
    report = analyze_jacobian(A.reshape(m_eq, -1), asked_names, all_scales[asked], N, rank_tol)
    warnings: list[str] = []
    if report.unidentifiable and unidentifiable == "error":
            raise IdentifiabilityError(
                f"these poses determine only {report.rank} of the {len(asked)} parameters; not identifiable: "
                f"{', '.join(report.unidentifiable)} (they are linear combinations of the others; choose other "
                "poses or fewer parameters)"
            )
    # Nominal values often sit at special points (axes through the tool point, zero offsets)
    # where a parameter has no first-order effect that it has at the as-built values. So the
    # base set is judged again at the solution, and the fit repeated while it grows.
    history: list[Iteration] = []
    for _round in range(3):
        idx = [model.parameter_index(n) for n in report.base]
        r, rw, A = problem.residuals(phi, idx)
        state = _solve(problem, phi, idx, all_scales[idx], r, rw, A, method=method, loss=loss, loss_scale=loss_scale,
                       xtol=xtol, ftol=ftol, max_iterations=max_iterations, rank_tol=rank_tol)
        history += [replace(h, iteration=len(history) + i + 1) for i, h in enumerate(state.history)]
        phi = state.phi
        if not report.unidentifiable or state.status in ("diverged", "singular"):
            break
        _, _, A_all = problem.residuals(phi, asked)
        dof_now = m_eq - len(idx)
        noise_now = float(np.sqrt(np.sum(state.w[:, None] * state.rw**2) / dof_now)) if dof_now > 0 else 0.0
        again = analyze_jacobian(A_all.reshape(m_eq, -1), asked_names, all_scales[asked], N, rank_tol,
                                 noise_floor=noise_now)
        if again.rank <= report.rank:
            break
        report = again
    state.history = history
    k = len(idx)
    scales = all_scales[idx]
    r, rw, A, w = state.r, state.rw, state.A, state.w

    # Uncertainty of the base set at the solution.
    sw = np.sqrt(w)[:, None]
    Aw = (A * sw[:, :, None]).reshape(m_eq, k)
    As = Aw * scales
    _, sv, Vt = np.linalg.svd(As, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    dof = m_eq - k
    if noise_sigma is not None:
        sigma, source = float(noise_sigma), "given"
    elif variance_known:
        sigma, source = 1.0, "given"
    else:
        sigma = float(np.sqrt(np.sum((rw * sw) ** 2) / dof)) if dof > 0 else 0.0
        source = "estimated"
        if dof == 0:
            warnings.append(f"{m_eq} equations for {k} parameters: no redundancy, so no uncertainty estimate")
    Wv = (Vt / np.where(sv > 0, sv, np.inf)[:, None]) * scales  # rows of V^T / s, unscaled
    cov = sigma**2 * (Wv.T @ Wv)
    std = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)

    scale_now = loss_scale if loss_scale is not None else _robust_scale(rw, k)
    scores = np.linalg.norm(rw, axis=1) / scale_now if scale_now > 0 else np.zeros(N)
    flags = scores > _chi(0.999, dim)

    if report.unidentifiable:
        warnings.append(report.describe())
    if cond > COND_WARN:
        warnings.append(
            f"the poses determine the parameters poorly (condition number {cond:.0f} > {COND_WARN:.0f}): "
            "measurement noise reaches them amplified; see the standard errors, or use better-spread poses"
        )
    result = IdentificationResult(
        model=model.name,
        names=[model.parameter_names[i] for i in idx],
        units=[model.parameter_units[i] for i in idx],
        initial=phi0[idx],
        identified=phi[idx],
        std=std,
        parameters=phi,
        status=state.status,
        message=state.message,
        iterations=len(state.history),
        history=state.history,
        singular_values=sv,
        condition_number=cond,
        residuals=r,
        covariance=cov,
        correlation=corr,
        noise_sigma=sigma,
        noise_sigma_source=source,
        identifiability=report,
        unidentifiable=list(report.unidentifiable),
        weights=w,
        outlier_scores=scores,
        outliers=flags,
        method=method,
        loss=loss,
        warnings=warnings,
    )
    pairs = result.high_correlations()
    if pairs:
        shown = ", ".join(f"{a}/{b} ({c:+.3f})" for a, b, c in pairs[:5])
        warnings.append(f"{len(pairs)} highly correlated parameter pair(s), |correlation| > {CORRELATION_WARN}: {shown}")
    if flags.any():
        warnings.append(f"{int(flags.sum())} pose(s) flagged as outliers: {np.flatnonzero(flags)[:20].tolist()}")
    return result


@dataclass
class _State:
    phi: NDArray[np.float64]
    r: NDArray[np.float64]
    rw: NDArray[np.float64]
    A: NDArray[np.float64]
    w: NDArray[np.float64]
    status: str
    message: str
    history: list[Iteration]


def _solve(
    problem: _Problem,
    phi: NDArray[np.float64],
    idx: list[int],
    scales: NDArray[np.float64],
    r: NDArray[np.float64],
    rw: NDArray[np.float64],
    A: NDArray[np.float64],
    *,
    method: str,
    loss: str,
    loss_scale: float | None,
    xtol: float,
    ftol: float,
    max_iterations: int,
    rank_tol: float,
) -> _State:
    """The iteration shared by Gauss-Newton and Levenberg-Marquardt (with IRLS weights)."""
    N, d = rw.shape
    k = len(idx)
    lm = method == "levenberg-marquardt"
    lam = 1e-3
    rms = lambda res: float(np.sqrt(np.mean(np.sum(res[:, :3] ** 2, axis=1))))  # noqa: E731

    def weights_of(res_w: NDArray[np.float64]) -> NDArray[np.float64]:
        s = loss_scale if loss_scale is not None else _robust_scale(res_w, k)
        return _robust_weights(res_w, loss, s)

    def cost(res_w: NDArray[np.float64], w: NDArray[np.float64]) -> float:
        return 0.5 * float(np.sum(w[:, None] * res_w**2))

    w = weights_of(rw)
    rms0 = rms(r)
    best = (cost(rw, w), phi, r, rw, A, w)
    history: list[Iteration] = []
    status, message = "max_iterations", f"stopped after {max_iterations} iterations without meeting a convergence test"
    for it in range(1, max_iterations + 1):
        sw = np.sqrt(w)[:, None]
        Js = (A * sw[:, :, None]).reshape(N * d, k) * scales
        b = (rw * sw).ravel()
        c0 = cost(rw, w)
        if lm:
            D = np.sqrt(np.sum(Js**2, axis=0))
            D[D == 0] = 1.0
        while True:
            if lm:
                M = np.vstack([Js, np.sqrt(lam) * np.diag(D)])
                z, _, rank, _ = scipy.linalg.lstsq(M, np.concatenate([b, np.zeros(k)]), lapack_driver="gelsd")
            else:
                z, _, rank, _ = scipy.linalg.lstsq(Js, b, cond=rank_tol, lapack_driver="gelsd")
            step = z * scales
            trial = phi.copy()
            trial[idx] += step
            ok = np.all(np.isfinite(trial))
            if ok:
                r_t, rw_t, A_t = problem.residuals(trial, idx)
                c_t = cost(rw_t, w)
                ok = bool(np.isfinite(c_t))
            if not lm or (ok and c_t <= c0):
                break
            lam *= 10.0  # LM: a failed step; damp more and try again
            if lam > 1e16:
                break
        history.append(Iteration(it, rms(r), float(np.linalg.norm(step)), float(np.linalg.norm(z)), c0, lam if lm else 0.0))
        if not lm and rank < k:
            status, message = "singular", (
                f"iteration {it}: the Jacobian lost rank ({rank} of {k}); the parameters became dependent at this point"
            )
            break
        if lm and lam > 1e16:
            status, message = "converged", f"no damped step lowers the cost any more (ftol) after {it} iterations"
            break
        if not ok or rms(r_t) > 1e3 * max(rms0, 1e-3):
            status, message = "diverged", (
                f"iteration {it}: the residual grew to {rms(r_t) if ok else float('inf'):.3g} m from {rms0:.3g} m at the "
                "start; returned the best iterate; the starting values may be too far from the truth for Gauss-Newton "
                "(try method='levenberg-marquardt')"
            )
            break
        phi, r, rw, A = trial, r_t, rw_t, A_t
        if lm:
            lam = max(lam / 10.0, 1e-12)
        w_new = weights_of(rw)
        c_new = cost(rw, w_new)
        if c_new < best[0] or loss != "linear":
            best = (c_new, phi, r, rw, A, w_new)
        weights_settled = np.max(np.abs(w_new - w)) < 1e-6
        w = w_new
        if np.linalg.norm(z) < xtol and weights_settled:
            status, message = "converged", f"step below xtol = {xtol:g} (in parameter scales) after {it} iterations"
            break
        if c0 > 0 and 0 <= (c0 - c_t) <= ftol * c0 and weights_settled:
            status, message = "converged", f"cost changed by less than ftol = {ftol:g} after {it} iterations"
            break
    if status in ("diverged", "singular"):
        _, phi, r, rw, A, w = best
    return _State(phi, r, rw, A, w, status, message, history)
