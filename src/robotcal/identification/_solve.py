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

Before solving, :func:`robotcal.identification._identifiability.analyze_jacobian` checks what the poses can
determine. By default the identifiable base set is solved for and the rest held at nominal,
with a warning; ``unidentifiable="error"`` raises instead. The base set then follows the
solution, both ways: nominal values can sit at special points (a tool point on a wrist axis)
where a parameter has no first-order effect, and a direction that was visible at the start can
collapse at the solution. So after each fit the set is judged again at the solution, and the
fit repeated with the new set, until it no longer changes. A parameter belongs to the set when
the chosen columns' own smallest scaled singular value clears the solver's cutoff with a margin
(:data:`robotcal.identification._identifiability.BASE_MARGIN`) and, with ``noise_floor``, the noise level
estimated from the residuals: otherwise the data would determine it no better than its nominal
uncertainty. A rank drop inside an iteration ends that round, and the next one judges the set
where it happened. Every exit that is not ``converged`` returns the best iterate seen.

With orientation data, position rows (m) and orientation rows (rad) each get their own noise
scale, estimated from their own residuals (unless weights or a covariance are given): the two
are never pooled into one noise estimate.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any, overload

import numpy as np
import scipy.linalg
import scipy.stats
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from robotcal.core._errors import DataError, IdentifiabilityError
from robotcal.core._units import format_value
from robotcal.identification._identifiability import RANK_TOL, IdentifiabilityReport, analyze_jacobian
from robotcal.kinematics._chain import (
    forward_kinematics,
    marker_jacobian,
    marker_points,
    parameter_jacobian,
)
from robotcal.measure._measurements import Measurements
from robotcal.model._robot import RobotModel
from robotcal.params._groups import select_parameters

AMPLIFICATION_WARN = 10.0
"""The result warns when a parameter's standard error is this many times the one it would have
if its Jacobian column were orthogonal to the others (the root of its variance inflation
factor) ..."""
STD_WARN = 0.1
"""... and that standard error is above this fraction of its nominal uncertainty: only then does
noise reach a reported parameter amplified."""

MIN_STEP = 2.0**-10
"""Gauss-Newton halves a step that raises the cost down to this fraction, then stops the round."""
MAX_ROUNDS = 8
"""Rounds of fit and re-judging of the base set before it is taken as it is."""
PROBE_ITERATIONS = 6
"""Iterations of the first round before the base set is judged against the noise."""
RESOLUTION = 1e-10
"""Residuals below this fraction of the workspace size are rounding, not noise: it floors the
robust scale and the per-quantity noise estimates."""
RESOLUTION_SI = 1e-12
"""Floor of a per-quantity noise estimate, m or rad."""
BLOCK_TOL = 0.01
"""The per-quantity noise scales are re-estimated until they change by less than 1 %."""
QUANTITY_COLUMNS = {"position": slice(0, 3), "orientation": slice(3, 6)}
"""Residual columns of each measured quantity."""

CORRELATION_WARN = 0.95
"""Pairs of identified parameters whose correlation exceeds this in magnitude are flagged."""

METHODS = ("gauss-newton", "levenberg-marquardt")
LOSSES = ("linear", "huber", "cauchy")
_ALIASES = {"gn": "gauss-newton", "lm": "levenberg-marquardt"}


@functools.lru_cache(maxsize=64)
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
    """Outcome of :func:`identify`; serialises with :meth:`to_dict`.

    Attributes
    ----------
    model_name : str
        Name of the model that was calibrated (``model``, a deprecated alias, said the same).
    names : list of str
        Identified parameters (the base set), shape (k,).
    units : list of str
        Their units (``'m'``, ``'rad'``, ``'1'`` for a gain; see :mod:`robotcal.core._units`).
    initial, identified, std : ndarray, shape (k,)
        Starting values, identified values and standard errors (SI).
    parameters : ndarray, shape (P,)
        The whole parameter vector after the fit (use :meth:`calibrated_model`).
    status : {'converged', 'max_iterations', 'stalled', 'diverged', 'singular'}
        ``stalled``: no step along the Gauss-Newton direction lowers the cost.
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
    quantities : tuple of str
        What was fitted: ``('position',)`` or ``('position', 'orientation')``.
    noise_sigmas : dict of str to float
        Per-axis noise of each fitted quantity, SI (m, rad): estimated from its own residuals,
        or implied by the weights or covariance given.
    covariance_factor : ndarray, shape (k, k)
        ``L`` with ``covariance = L.T @ L``: propagate uncertainty through it, so that no
        variance can come out negative.
    base_set_rounds : list of str
        How the base set changed from round to round of the fixed point (information, not a
        warning; a set that did not settle is also a warning).
    """

    model_name: str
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
    quantities: tuple[str, ...] = ("position",)
    noise_sigmas: dict[str, float] = field(default_factory=dict)
    covariance_factor: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    base_set_rounds: list[str] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        """True when a convergence test was met."""
        return self.status == "converged"

    @property
    def model(self) -> str:
        """Deprecated: :attr:`model_name` (``.model`` is a robot elsewhere)."""
        warnings.warn("IdentificationResult.model is deprecated; use .model_name", DeprecationWarning, stacklevel=2)
        return self.model_name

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
            "model": self.model_name,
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
            "quantities": list(self.quantities),
            "noise_sigmas": dict(self.noise_sigmas),
            "base_set_rounds": list(self.base_set_rounds),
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


# ----------------------------------------------------------------------------- the problem


@dataclass(frozen=True)
class _Problem:
    """Measurements, the selection and the whitening, with the residual model."""

    model: RobotModel
    data: Measurements
    use_orientation: bool
    whitener: NDArray[np.float64]  # (d, d)

    @overload
    def residuals(self, phi: NDArray[np.float64], idx: None = None) -> tuple[NDArray, NDArray, None]: ...
    @overload
    def residuals(self, phi: NDArray[np.float64], idx: Sequence[int]) -> tuple[NDArray, NDArray, NDArray]: ...
    def residuals(
        self, phi: NDArray[np.float64], idx: Sequence[int] | None = None
    ) -> tuple[NDArray, NDArray, NDArray | None]:
        """Unwhitened residuals (N, d), whitened residuals (N, d) and whitened Jacobian (N, d, k)
        of the parameters ``idx``; no Jacobian (None) when ``idx`` is None, for trial steps."""
        q, pos, A = self.data.q, self.data.position, None
        if self.data.marker is not None and not self.use_orientation:
            if idx is None:
                r = pos - marker_points(self.model, q, self.data.marker, phi)
            else:
                pts, Jm = marker_jacobian(self.model, q, self.data.marker, phi)
                r, A = pos - pts, Jm[:, :, idx]
        else:
            if idx is None:
                T = forward_kinematics(self.model, q, phi)
            else:
                T, J = parameter_jacobian(self.model, q, phi)
                A = J[:, : 6 if self.use_orientation else 3][:, :, idx]
            r = pos - T[:, :3, 3]
            if self.use_orientation:
                assert self.data.orientation is not None  # _Problem is built with orientation data only then
                rot = Rotation.from_matrix(self.data.orientation @ np.swapaxes(T[:, :3, :3], 1, 2)).as_rotvec()
                r = np.concatenate([r, rot], axis=1)
        W = self.whitener
        return r, r @ W.T, None if A is None else W @ A

    @property
    def resolution(self) -> float:
        """Smallest meaningful whitened residual: 1e-10 of the whitened workspace size.

        Floors the robust scale and the per-quantity noise estimates, so that noise-free data
        (residuals at rounding level) neither reweight at random nor admit every direction.
        """
        p = self.data.position @ self.whitener[:3, :3].T
        return RESOLUTION * max(float(np.sqrt(np.mean(np.sum(p**2, axis=1)))), 1e-300)


def _whitener(dim: int, weights: ArrayLike | None, covariance: ArrayLike | None) -> tuple[NDArray[np.float64], bool]:
    """Whitening matrix (d, d) and whether it makes the residual variance known (covariance)."""
    if weights is not None and covariance is not None:
        raise DataError("give per-axis weights or a measurement covariance, not both")
    if covariance is not None:
        C = np.asarray(covariance, dtype=float)
        if C.shape != (dim, dim) or not np.all(np.isfinite(C)) or not np.allclose(C, C.T):
            raise DataError(f"covariance must be a finite symmetric ({dim}, {dim}) matrix, got shape {C.shape}")
        try:
            L = np.linalg.cholesky(C)
        except np.linalg.LinAlgError:
            raise DataError("covariance is not positive definite") from None
        return scipy.linalg.solve_triangular(L, np.eye(dim), lower=True), True
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (dim,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise DataError(
                f"weights must be {dim} positive numbers (x, y, z{', rx, ry, rz' if dim == 6 else ''}), got {w.tolist()}"
            )
        return np.diag(np.sqrt(w)), False
    return np.eye(dim), False


def _block_whitener(
    r: NDArray[np.float64], w: NDArray[np.float64], k: int, floor: float
) -> tuple[NDArray[np.float64], dict[str, float]]:
    """Whitener that gives position and orientation rows each their own estimated noise scale.

    ``r`` (N, 6) are unwhitened residuals (m, rad), ``w`` (N,) the robust weights and ``k`` the
    number of parameters fitted; the degrees of freedom are shared between the two quantities
    in proportion to their rows. ``floor`` (m, and rad) keeps noise-free data finite.
    """
    N = len(r)
    dof = N * 6 - k
    sig = {}
    for name, cols in QUANTITY_COLUMNS.items():
        ssr = float(np.sum(w[:, None] * r[:, cols] ** 2))
        dof_b = dof * 0.5
        sig[name] = max(np.sqrt(ssr / dof_b) if dof_b > 0 else 0.0, floor)
    return np.diag([1 / sig["position"]] * 3 + [1 / sig["orientation"]] * 3), sig


def _robust_scale(rw: NDArray[np.float64], k: int, floor: float = 0.0) -> float:
    """Median-based estimate of the per-axis standard deviation of whitened residuals (N, d)."""
    N, d = rw.shape
    norms = np.linalg.norm(rw, axis=1)
    s = float(np.median(norms)) / _chi(0.5, d)
    dof = N * d - k
    s = s * np.sqrt(N * d / dof) if dof > 0 else s
    return max(s, floor)


def _robust_weights(rw: NDArray[np.float64], loss: str, scale: float) -> NDArray[np.float64]:
    if loss == "linear" or scale <= 0:
        return np.ones(len(rw))
    c = _chi(0.95, rw.shape[1])
    u = np.linalg.norm(rw, axis=1) / scale
    if loss == "huber":
        return np.minimum(1.0, c / np.maximum(u, 1e-300))
    return 1.0 / (1.0 + (u / c) ** 2)


def _objective(rw: NDArray[np.float64], loss: str, scale: float) -> float:
    """The robust objective sum rho(|r_i| / s) s^2 of whitened residuals (N, d), at a fixed scale."""
    if loss == "linear" or scale <= 0:
        return 0.5 * float(np.sum(rw**2))
    c = _chi(0.95, rw.shape[1])
    u = np.linalg.norm(rw, axis=1) / scale
    if loss == "huber":
        rho = np.where(u <= c, 0.5 * u**2, c * u - 0.5 * c**2)
    else:
        rho = 0.5 * c**2 * np.log1p((u / c) ** 2)
    return float(np.sum(rho)) * scale**2


def _check_inputs(model: RobotModel, data: Measurements, names: list[str]) -> None:
    if data.q.shape[1] != model.n_joints:
        raise DataError(
            f"measurements have {data.q.shape[1]} joint columns, model {model.name!r} has {model.n_joints} joints"
        )
    N = len(data)
    if N == 0:
        raise DataError("no poses to identify from")
    if N > 1 and np.all(np.ptp(data.q, axis=0) == 0) and data.n_markers == 1:
        raise DataError(f"all {N} poses have the same joint values: they carry the information of one pose")
    frames = sorted({n.split("_")[0] for n in names if n.startswith(("base_", "tool_", "marker"))})
    if frames and N < 3:
        raise DataError(f"identifying the {' and '.join(frames)} frame needs at least 3 poses, got {N}")


def _check_options(
    method: str,
    loss: str,
    unidentifiable: str,
    xtol: float,
    ftol: float,
    max_iterations: int,
    loss_scale: float | None,
    noise_sigma: float | None,
) -> str:
    """Validate the solver options; returns the canonical method name."""
    method = _ALIASES.get(method, method)
    if method not in METHODS:
        raise DataError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
    if loss not in LOSSES:
        raise DataError(f"unknown loss {loss!r}; use one of {', '.join(LOSSES)}")
    if unidentifiable not in ("reduce", "error"):
        raise DataError(f"unidentifiable= must be 'reduce' or 'error', got {unidentifiable!r}")
    if not (xtol > 0 and ftol >= 0 and max_iterations >= 1):
        raise DataError("xtol= must be positive, ftol= non-negative and max_iterations= at least 1")
    if loss_scale is not None and not (np.isfinite(loss_scale) and loss_scale > 0):
        raise DataError(f"loss_scale= must be a positive number, got {loss_scale}")
    if noise_sigma is not None and not (np.isfinite(noise_sigma) and noise_sigma > 0):
        raise DataError(f"noise_sigma= must be a positive number, got {noise_sigma}")
    return method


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
    noise_floor: bool = True,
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
        Names, patterns or groups (see :func:`robotcal.params._groups.select_parameters`).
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
    noise_floor : bool
        Judge the base set against the noise as well: at the solution, a direction whose
        scaled singular value is below the noise level (a standard error above the nominal
        uncertainty) is held. False keeps every direction above the numerical floor, as the
        paper's fit of all seven d does.
    xtol : float
        Converged when the correction, in units of the parameter scales, has norm below this.
    ftol : float
        Converged when an accepted step lowers the cost by less than this fraction.
    max_iterations : int
        Iterations per round of the base-set fixed point.
    rank_tol : float
        Relative singular-value cutoff of the least-squares solver; the base set keeps a margin
        of :data:`robotcal.identification._identifiability.BASE_MARGIN` above it.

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
    method = _check_options(method, loss, unidentifiable, xtol, ftol, max_iterations, loss_scale, noise_sigma)
    asked = select_parameters(model, parameters)
    asked_names = [model.parameter_names[i] for i in asked]
    _check_inputs(model, data, asked_names)
    if use_orientation is None:
        use_orientation = data.orientation is not None
    if use_orientation and data.orientation is None:
        raise DataError("use_orientation=True, but the measurements have no orientation")
    if data.marker is not None and data.n_markers > model.n_markers:
        raise DataError(f"the measurements hold {data.n_markers} markers, model {model.name!r} has {model.n_markers}")
    if use_orientation and data.marker is not None and np.any(data.marker > 0):
        raise DataError("orientation data with several markers are not supported: give one or the other")
    dim = 6 if use_orientation else 3
    W, variance_known = _whitener(dim, weights, covariance)
    problem = _Problem(model, data, bool(use_orientation), W)
    N = len(data)
    if N * dim < len(asked):
        raise DataError(f"{N} poses give {N * dim} equations, fewer than the {len(asked)} parameters to identify")
    phi = model.parameters if initial is None else np.array(initial, dtype=float)
    if phi.shape != model.parameters.shape or not np.all(np.isfinite(phi)):
        raise DataError(f"initial= must be a finite parameter vector of shape {model.parameters.shape}")
    scales = model.parameter_scales

    # What can these poses determine at the start?
    _, _, A = problem.residuals(phi, asked)
    report = analyze_jacobian(A.reshape(N * dim, -1), asked_names, scales[asked], N, rank_tol)
    if report.unidentifiable and unidentifiable == "error":
        raise IdentifiabilityError(
            f"these poses determine only {report.rank} of the {len(asked)} parameters; not identifiable: "
            f"{', '.join(report.unidentifiable)} (they are linear combinations of the others; choose other "
            "poses or fewer parameters)"
        )
    opts = _SolveOptions(method, loss, loss_scale, xtol, ftol, max_iterations, rank_tol)
    known = noise_sigma if noise_sigma is not None else (1.0 if variance_known else None)
    blocks = use_orientation and weights is None and covariance is None
    fit = _fixed_point(
        problem, phi, asked, report, opts, known_noise=known, estimate_blocks=blocks, noise_floor=noise_floor
    )
    if unidentifiable == "error" and fit.report.unidentifiable:
        raise IdentifiabilityError(
            f"at the solution the data determine only {len(fit.report.base)} of the {len(asked)} parameters; "
            f"held: {', '.join(fit.report.unidentifiable)} (below the numerical floor or the noise level)"
        )
    return _result(fit, phi, known)


@dataclass(frozen=True)
class _SolveOptions:
    method: str
    loss: str
    loss_scale: float | None
    xtol: float
    ftol: float
    max_iterations: int
    rank_tol: float


@dataclass
class _Fit:
    """Where the base-set fixed point ended."""

    problem: _Problem
    state: _State
    idx: list[int]
    report: IdentifiabilityReport
    history: list[Iteration]
    notes: list[str]
    block_sigmas: dict[str, float] | None
    settled: bool = True


def _noise_level(state: _State, k: int) -> float:
    """Standard deviation of the (robustly weighted) whitened residuals, with k parameters fitted."""
    dof = state.rw.size - k
    return float(np.sqrt(np.sum(state.w[:, None] * state.rw**2) / dof)) if dof > 0 else 0.0


def _linearised_noise(state: _State, scales: NDArray[np.float64], rank_tol: float) -> float:
    """Noise level left by the best linearised step at ``state``: ``|b - J z| / sqrt(dof)``."""
    N, d = state.rw.shape
    k = len(scales)
    sw = np.sqrt(state.w)[:, None]
    Js = (state.A * sw[:, :, None]).reshape(N * d, k) * scales
    b = (state.rw * sw).ravel()
    z, *_ = scipy.linalg.lstsq(Js, b, cond=rank_tol, lapack_driver="gelsd")
    dof = N * d - k
    return float(np.linalg.norm(b - Js @ z) / np.sqrt(dof)) if dof > 0 else 0.0


def _fixed_point(
    problem: _Problem,
    phi: NDArray[np.float64],
    asked: list[int],
    report: IdentifiabilityReport,
    opts: _SolveOptions,
    *,
    known_noise: float | None,
    estimate_blocks: bool,
    noise_floor: bool,
) -> _Fit:
    """Fit, judge the base set again at the solution, refit, until the set (and the whitening) settle.

    The base set may shrink as well as grow: at each solution it is the pivoted-QR base of the
    asked columns whose own smallest scaled singular value clears the numerical floor (with its
    margin) and, with ``noise_floor``, the noise level. A rank drop inside the solver ends the
    round at the current iterate, and the next round judges the set there.
    """
    model, N = problem.model, len(problem.data)
    asked_names = [model.parameter_names[i] for i in asked]
    scales = model.parameter_scales[asked]
    history: list[Iteration] = []
    notes: list[str] = []
    seen: set[tuple[str, ...]] = {tuple(report.base)}
    block_sigmas = None
    final = False
    settled = True
    phi_start = phi.copy()
    for round_ in range(MAX_ROUNDS):
        idx = [model.parameter_index(n) for n in report.base]
        # The first round is a probe: a well-posed problem converges within PROBE_ITERATIONS; one
        # that does not is judged against the noise of its linearised problem before going on.
        probe = round_ == 0 and noise_floor and opts.max_iterations > PROBE_ITERATIONS
        state = _solve(problem, phi, idx, replace(opts, max_iterations=PROBE_ITERATIONS) if probe else opts)
        history += [replace(h, iteration=len(history) + i + 1) for i, h in enumerate(state.history)]
        phi = state.phi
        changed = False
        if estimate_blocks:
            W, block_sigmas = _block_whitener(state.r, state.w, len(idx), RESOLUTION_SI)
            if np.max(np.abs(np.log(np.diag(W) / np.diag(problem.whitener)))) > BLOCK_TOL:
                problem = replace(problem, whitener=W)
                changed = True
        if state.status == "diverged" or final:
            break
        _, _, A = problem.residuals(phi, asked)
        floor = 0.0
        if noise_floor and state.status in ("converged", "max_iterations", "stalled"):
            # At a solution the residuals are the noise. A round that ran out of iterations has
            # usually wandered along directions the data do not determine: the residual of its
            # linearised problem estimates the noise there.
            if known_noise is not None:
                noise = known_noise
            elif state.status == "converged":
                noise = _noise_level(state, len(idx))
            else:
                noise = _linearised_noise(state, model.parameter_scales[idx], opts.rank_tol)
            floor = max(noise, problem.resolution)
        again = analyze_jacobian(A.reshape(-1, len(asked)), asked_names, scales, N, opts.rank_tol, noise_floor=floor)
        if not again.base and floor > 0:  # nothing above that level: it is not noise (a local minimum)
            again = analyze_jacobian(A.reshape(-1, len(asked)), asked_names, scales, N, opts.rank_tol)
        if again.base != report.base:
            lost = [n for n in report.base if n not in again.base]
            gained = [n for n in again.base if n not in report.base]
            why = "the Jacobian lost rank" if state.status == "rank_drop" else "judged at the solution"
            notes.append(
                f"round {round_ + 1}: {why}; base set "
                + ", ".join(
                    part
                    for part in (f"+{' +'.join(gained)}" if gained else "", f"-{' -'.join(lost)}" if lost else "")
                    if part
                )
            )
            # a parameter that leaves the set goes back to its starting value: where the round
            # left it was set by a direction the data do not determine
            phi = phi.copy()
            phi[[model.parameter_index(n) for n in lost]] = phi_start[[model.parameter_index(n) for n in lost]]
            final = tuple(again.base) in seen  # a set seen before: take it and stop after one more fit
            seen.add(tuple(again.base))
            report = again
            changed = True
        else:
            report = again
        if (
            not changed
            and state.status != "rank_drop"
            and not (probe and state.status in ("max_iterations", "stalled"))
        ):
            break
    else:
        notes.append(f"the base set did not settle in {MAX_ROUNDS} rounds; the last one is reported")
        settled = False
    if state.status == "rank_drop":
        state.status, state.message = "singular", state.message
    return _Fit(problem, state, idx, report, history, notes, block_sigmas, settled)


def _result(fit: _Fit, phi0: NDArray[np.float64], known_noise: float | None) -> IdentificationResult:
    """Uncertainty, diagnostics and warnings of the fit at its solution."""
    problem, state, idx, report = fit.problem, fit.state, fit.idx, fit.report
    model, N = problem.model, len(problem.data)
    k = len(idx)
    scales = model.parameter_scales[idx]
    r, rw, A, w = state.r, state.rw, state.A, state.w
    dim = rw.shape[1]
    m_eq = N * dim
    warnings: list[str] = []

    Aw = (A * np.sqrt(w)[:, None, None]).reshape(m_eq, k)
    _, sv, Vt = np.linalg.svd(Aw * scales, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else float("inf")
    dof = m_eq - k
    if known_noise is not None:
        sigma, source = float(known_noise), "given"
    else:
        sigma, source = _noise_level(state, k), "estimated"
        if dof == 0:
            warnings.append(f"{m_eq} equations for {k} parameters: no redundancy, so no uncertainty estimate")
    # cov = L^T L with L = sigma S^-1 V^T diag(scales): a factor, so no variance can be negative
    L = sigma * (Vt / np.where(sv > 0, sv, np.inf)[:, None]) * scales
    cov = L.T @ L
    std = np.sqrt(np.sum(L**2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)

    floor = problem.resolution
    scale_now = state.loss_scale if state.loss_scale is not None else _robust_scale(rw, k, floor)
    scores = np.linalg.norm(rw, axis=1) / scale_now if scale_now > 0 else np.zeros(N)
    flags = scores > _chi(0.999, dim)

    quantities = ("position", "orientation") if problem.use_orientation else ("position",)
    if fit.block_sigmas is not None:
        noise = {q: float(s * sigma) for q, s in fit.block_sigmas.items()}
    else:
        Winv = np.linalg.inv(problem.whitener)
        per_axis = sigma * np.sqrt(np.diag(Winv @ Winv.T))  # SI noise of each axis implied by the whitening
        noise = {
            q: float(np.sqrt(np.mean(per_axis[cols] ** 2))) for q, cols in QUANTITY_COLUMNS.items() if q in quantities
        }

    if not fit.settled:
        warnings.append(fit.notes[-1])
    if report.unidentifiable:
        warnings.append(report.describe())
    amp = _amplification(Aw, std, sigma)
    bad = [i for i in range(k) if amp[i] > AMPLIFICATION_WARN and std[i] > STD_WARN * scales[i]]
    if bad:
        shown = ", ".join(
            f"{model.parameter_names[idx[i]]} ({amp[i]:.0f}x, std {_fmt(std[i], model.parameter_units[idx[i]])})"
            for i in sorted(bad, key=lambda i: -amp[i])[:6]
        )
        warnings.append(
            f"the poses determine the parameters poorly: noise reaches {len(bad)} of them amplified "
            f"(condition number {cond:.0f}): {shown}; see the standard errors, or use better-spread poses"
        )
    result = IdentificationResult(
        model_name=model.name,
        names=[model.parameter_names[i] for i in idx],
        units=[model.parameter_units[i] for i in idx],
        initial=phi0[idx],
        identified=state.phi[idx],
        std=std,
        parameters=state.phi,
        status=state.status,
        message=state.message,
        iterations=len(fit.history),
        history=fit.history,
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
        method=state.method,
        loss=state.loss,
        warnings=warnings,
        quantities=quantities,
        noise_sigmas=noise,
        covariance_factor=L,
        base_set_rounds=list(fit.notes),
    )
    pairs = result.high_correlations()
    if pairs:
        shown = ", ".join(f"{a}/{b} ({c:+.3f})" for a, b, c in pairs[:5])
        warnings.append(
            f"{len(pairs)} highly correlated parameter pair(s), |correlation| > {CORRELATION_WARN}: {shown}"
        )
    if flags.any():
        warnings.append(f"{int(flags.sum())} pose(s) flagged as outliers: {np.flatnonzero(flags)[:20].tolist()}")
    return result


def _fmt(value: float, unit: str) -> str:
    return format_value(value, unit, ".3g", small=True)  # mm, mrad, ppm, ...


def _amplification(Aw: NDArray[np.float64], std: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """Each parameter's standard error over the one it would have if its column were orthogonal to
    the others (the square root of its variance inflation factor), shape (k,)."""
    norms = np.linalg.norm(Aw, axis=0)
    alone = np.where(norms > 0, sigma / np.where(norms > 0, norms, 1.0), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        amp = np.where(alone > 0, std / alone, 1.0)
    return np.where(np.isfinite(amp), amp, 1.0)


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
    method: str = "gauss-newton"
    loss: str = "linear"
    loss_scale: float | None = None


def _solve(problem: _Problem, phi: NDArray[np.float64], idx: list[int], opts: _SolveOptions) -> _State:
    """Gauss-Newton or Levenberg-Marquardt iterations (with IRLS weights) on the parameters ``idx``.

    Gauss-Newton backtracks along its step when the full step raises the cost; a rank drop
    ends the round (status ``rank_drop``) at the current iterate for the caller to re-judge
    the base set. Every exit that is not ``converged`` returns the best iterate seen.
    """
    scales = problem.model.parameter_scales[idx]
    r, rw, A = problem.residuals(phi, idx)
    N, d = rw.shape
    k = len(idx)
    lm = opts.method == "levenberg-marquardt"
    loss, floor = opts.loss, problem.resolution
    lam = 1e-3
    rms = lambda res: float(np.sqrt(np.mean(np.sum(res[:, :3] ** 2, axis=1))))  # noqa: E731

    def scale_of(res_w: NDArray[np.float64]) -> float:
        return opts.loss_scale if opts.loss_scale is not None else _robust_scale(res_w, k, floor)

    def cost(res_w: NDArray[np.float64], w: NDArray[np.float64]) -> float:
        return 0.5 * float(np.sum(w[:, None] * res_w**2))

    s_ref = scale_of(rw)  # the robust objective that ranks iterates uses one fixed scale
    w = _robust_weights(rw, loss, s_ref)
    rms0 = rms(r)
    best = (_objective(rw, loss, s_ref), 0, phi, r, rw, A, w)
    history: list[Iteration] = []
    status, message = (
        "max_iterations",
        f"stopped after {opts.max_iterations} iterations without meeting a convergence test",
    )
    for it in range(1, opts.max_iterations + 1):
        sw = np.sqrt(w)[:, None]
        Js = (A * sw[:, :, None]).reshape(N * d, k) * scales
        b = (rw * sw).ravel()
        c0 = cost(rw, w)
        if lm:
            D = np.sqrt(np.sum(Js**2, axis=0))
            D[D == 0] = 1.0
        else:
            z, _, rank, _ = scipy.linalg.lstsq(Js, b, cond=opts.rank_tol, lapack_driver="gelsd")
            if rank < k:
                history.append(Iteration(it, rms(r), 0.0, 0.0, c0, 0.0))
                status, message = (
                    "rank_drop",
                    (f"iteration {it}: the Jacobian lost rank ({rank} of {k}); the parameters became dependent here"),
                )
                break
        t = 1.0
        first = True  # the first trial is evaluated with its Jacobian (usually taken); retries without
        while True:
            if lm:
                M = np.vstack([Js, np.sqrt(lam) * np.diag(D)])
                z, *_ = scipy.linalg.lstsq(M, np.concatenate([b, np.zeros(k)]), lapack_driver="gelsd")
                step_z = z
            else:
                step_z = t * z
            step = step_z * scales
            trial = phi.copy()
            trial[idx] += step
            ok = bool(np.all(np.isfinite(trial)))
            A_t = None
            if ok:
                if first:
                    r_t, rw_t, A_t = problem.residuals(trial, idx)
                else:
                    r_t, rw_t, _ = problem.residuals(trial)
                first = False
                c_t = cost(rw_t, w)
                ok = bool(np.isfinite(c_t))
            small = float(np.linalg.norm(step_z)) < opts.xtol
            if ok and (c_t <= c0 or small):
                break
            if lm:
                lam *= 10.0  # a failed step; damp more and try again
                if lam > 1e16:
                    break
            else:
                t *= 0.5  # Gauss-Newton: backtrack along the step
                if t < MIN_STEP:
                    break
        history.append(
            Iteration(it, rms(r), float(np.linalg.norm(step)), float(np.linalg.norm(step_z)), c0, lam if lm else 0.0)
        )
        if lm and lam > 1e16:
            status, message = "converged", f"no damped step lowers the cost any more (ftol) after {it} iterations"
            break
        if not lm and t < MIN_STEP:
            status, message = (
                "stalled",
                (
                    f"iteration {it}: no step along the Gauss-Newton direction lowers the cost "
                    "(try method='levenberg-marquardt')"
                ),
            )
            break
        if not ok or rms(r_t) > 1e3 * max(rms0, 1e-3):
            status, message = (
                "diverged",
                (
                    f"iteration {it}: the residual grew to {rms(r_t) if ok else float('inf'):.3g} m from {rms0:.3g} m; "
                    "the starting values may be too far from the truth (try method='levenberg-marquardt')"
                ),
            )
            break
        if A_t is None:  # a retried step: its Jacobian now that it is taken
            r_t, rw_t, A_t = problem.residuals(trial, idx)
        phi, r, rw, A = trial, r_t, rw_t, A_t
        if lm:
            lam = max(lam / 10.0, 1e-12)
        w_new = _robust_weights(rw, loss, scale_of(rw))
        obj = _objective(rw, loss, s_ref)
        if obj < best[0]:
            best = (obj, it, phi, r, rw, A, w_new)
        weights_settled = np.max(np.abs(w_new - w)) < 1e-6
        w = w_new
        if float(np.linalg.norm(step_z)) < opts.xtol and weights_settled:
            status, message = (
                "converged",
                f"step below xtol = {opts.xtol:g} (in parameter scales) after {it} iterations",
            )
            break
        if c0 > 0 and 0 <= (c0 - c_t) <= opts.ftol * c0 and weights_settled:
            status, message = "converged", f"cost changed by less than ftol = {opts.ftol:g} after {it} iterations"
            break
    if status not in ("converged", "rank_drop") and best[1] != len(history):
        _, it_best, phi, r, rw, A, w = best
        message += (
            f"; returned the best iterate (iteration {it_best} of this round)"
            if it_best
            else "; returned the starting values, the best point seen"
        )
    elif status != "converged" and status != "rank_drop":
        message += "; the last iterate is the best seen"
    return _State(
        phi,
        r,
        rw,
        A,
        w,
        status,
        message,
        history,
        opts.method,
        loss,
        opts.loss_scale if opts.loss_scale is not None else scale_of(rw),
    )
