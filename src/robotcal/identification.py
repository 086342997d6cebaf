r"""Non-linear least-squares identification of kinematic parameters (the paper's Step 3).

Gauss-Newton on the stacked position residuals, the paper's Eqs. 8-12 and Table 2: at iterate
:math:`\varphi^k` the model is linearised, :math:`\Delta y = A\,\Delta\varphi` with
:math:`A = \partial f/\partial\varphi` (3N x k), the correction is the least-squares solution of
that system and :math:`\varphi^{k+1} = \varphi^k + \Delta\varphi`. The solve uses an SVD-based
least-squares routine on the column-equilibrated Jacobian, never an explicit inverse of
:math:`A^T A`, whose condition number is the square of A's.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from robotcal.errors import DataError, IdentifiabilityError
from robotcal.kinematics import parameter_jacobian
from robotcal.measurements import Measurements
from robotcal.parameters import select_parameters
from robotcal.robot import RobotModel

COND_WARN = 100.0
"""Condition number (unit-norm columns) above which the result carries a warning: noise in the
measurements reaches the parameters amplified by up to this factor."""

RANK_TOL = 1e-8
"""Relative singular-value floor: with the Jacobian's columns scaled to unit norm, a direction
whose singular value is below ``RANK_TOL * sigma_max`` counts as not identifiable."""


@dataclass(frozen=True)
class Iteration:
    """One Gauss-Newton iteration.

    Attributes
    ----------
    iteration : int
        1-based iteration number.
    rms_residual : float
        RMS of the per-pose position error norm before the step, m.
    step_norm : float
        Euclidean norm of the correction, SI (m and rad).
    """

    iteration: int
    rms_residual: float
    step_norm: float


@dataclass
class IdentificationResult:
    """Outcome of :func:`identify`; serialises with :meth:`to_dict` / :meth:`to_json`.

    Attributes
    ----------
    model : str
        Name of the model that was calibrated.
    names : list of str
        Identified parameters, shape (k,).
    units : list of str
        Their units (``'m'`` or ``'rad'``).
    initial, identified, std : ndarray, shape (k,)
        Starting values, identified values and standard errors (SI). ``std`` uses the noise
        variance estimated from the residuals; it is 0 when there are no redundant equations.
    parameters : ndarray, shape (P,)
        The whole identified parameter vector (use :meth:`calibrated_model`).
    status : {'converged', 'max_iterations', 'diverged'}
    message : str
        Human-readable account of why the iteration stopped.
    iterations : int
        Number of Gauss-Newton steps taken.
    history : list of Iteration
    singular_values : ndarray, shape (k,)
        Singular values of the final Jacobian with its columns scaled to unit norm.
    condition_number : float
        sigma_max / sigma_min of that Jacobian.
    residuals : ndarray, shape (N, 3)
        Measured minus model tool positions at the solution, m.
    covariance : ndarray, shape (k, k)
        Parameter covariance ``sigma^2 (A^T A)^-1``, SI units squared, with ``sigma^2`` the
        residual variance per equation (zero without redundant equations).
    noise_sigma : float
        That ``sigma``, m (root of the residual sum of squares over the degrees of freedom).
    warnings : list of str
        Conditions a user should know about (poor conditioning, no redundancy).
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
    noise_sigma: float = 0.0
    warnings: list[str] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        """True when the step fell below the tolerance."""
        return self.status == "converged"

    @property
    def rms_residual(self) -> float:
        """RMS of the per-pose position error norm at the solution, m."""
        return float(np.sqrt(np.mean(np.sum(self.residuals**2, axis=1)))) if len(self.residuals) else 0.0

    def calibrated_model(self, model: RobotModel) -> RobotModel:
        """``model`` with the identified parameters, as a new description."""
        return model.with_parameters(self.parameters)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI units)."""
        return {
            "model": self.model,
            "status": self.status,
            "message": self.message,
            "iterations": self.iterations,
            "parameters": [
                {"name": n, "unit": u, "initial": float(a), "identified": float(b), "std": float(s)}
                for n, u, a, b, s in zip(self.names, self.units, self.initial, self.identified, self.std)
            ],
            "rms_residual_m": self.rms_residual,
            "noise_sigma_m": self.noise_sigma,
            "covariance": self.covariance.tolist(),
            "warnings": list(self.warnings),
            "singular_values": [float(s) for s in self.singular_values],
            # JSON has no infinity: an exactly singular Jacobian reports null
            "condition_number": float(self.condition_number) if np.isfinite(self.condition_number) else None,
            "history": [asdict(h) for h in self.history],
        }

    def to_json(self, **kwargs: Any) -> str:
        """:meth:`to_dict` as a JSON string."""
        return json.dumps(self.to_dict(), **kwargs)


def _residual_and_jacobian(
    model: RobotModel, data: Measurements, phi: NDArray[np.float64], idx: list[int]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    T, J = parameter_jacobian(model, data.q, phi)
    r = data.position - T[:, :3, 3]  # (N, 3)
    A = J[:, :3, idx].reshape(-1, len(idx))  # (3N, k), rows x0 y0 z0 x1 ...
    return r, A


def _scaled_svd(A: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    norms = np.linalg.norm(A, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    return scale, np.linalg.svd(A / scale, compute_uv=False)


def unidentifiable_parameters(A: NDArray[np.float64], names: Sequence[str], rank_tol: float = RANK_TOL) -> tuple[int, list[str]]:
    """Numerical rank of a Jacobian and the parameters outside a pivoted-QR base set.

    Parameters
    ----------
    A : ndarray, shape (m, k)
        Identification Jacobian.
    names : sequence of str, shape (k,)
        Parameter names of its columns.
    rank_tol : float
        Relative singular-value floor on the unit-norm-column Jacobian.

    Returns
    -------
    rank : int
    names : list of str
        Parameters that the pivoted QR places after the first ``rank`` columns (they depend on
        the others), empty when A has full column rank.
    """
    scale, s = _scaled_svd(A)
    if s.size == 0 or s[0] == 0:
        return 0, list(names)
    rank = int(np.sum(s > rank_tol * s[0]))
    if rank == A.shape[1]:
        return rank, []
    _, _, piv = scipy.linalg.qr(A / scale, mode="economic", pivoting=True)
    return rank, [names[i] for i in sorted(piv[rank:])]


def identify(
    model: RobotModel,
    data: Measurements,
    parameters: str | Sequence[str] = "d*",
    *,
    initial: NDArray[np.float64] | None = None,
    xtol: float = 1e-10,
    max_iterations: int = 50,
    rank_tol: float = RANK_TOL,
) -> IdentificationResult:
    """Identify kinematic parameters from measured joint values and tool positions.

    Parameters
    ----------
    model : RobotModel
        The model being calibrated (its nominal parameters are the starting point).
    data : Measurements
        N poses: ``data.q`` (N, n) and ``data.position`` (N, 3), m, in the model's world frame.
    parameters : str or sequence of str
        Parameters to identify, by name or pattern (see :func:`robotcal.parameters.select_parameters`).
    initial : ndarray, shape (P,), optional
        Full starting parameter vector; default ``model.parameters``.
    xtol : float
        Stop when the Euclidean norm of the correction (SI: m and rad) is below this.
    max_iterations : int
        Upper bound on Gauss-Newton steps.
    rank_tol : float
        Relative singular-value floor used to detect parameters the poses cannot determine.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ParameterError
        A name or pattern matches no parameter.
    DataError
        Fewer equations (3 N) than parameters, or data that do not fit the model.
    IdentifiabilityError
        The poses cannot determine every selected parameter; the message names them.
    """
    idx = select_parameters(model, parameters)
    names = [model.parameter_names[i] for i in idx]
    units = [model.parameter_units[i] for i in idx]
    if data.q.shape[1] != model.n_joints:
        raise DataError(f"measurements have {data.q.shape[1]} joint columns, model {model.name!r} has {model.n_joints} joints")
    m, k = 3 * len(data), len(idx)
    if m < k:
        raise DataError(f"{len(data)} poses give {m} equations, fewer than the {k} parameters to identify")
    if not (xtol > 0 and max_iterations >= 1):
        raise DataError("xtol must be positive and max_iterations at least 1")

    phi = model.parameters if initial is None else np.array(initial, dtype=float)
    if phi.shape != model.parameters.shape or not np.all(np.isfinite(phi)):
        raise DataError(f"initial parameter vector must be finite with shape {model.parameters.shape}")
    phi0 = phi.copy()

    r, A = _residual_and_jacobian(model, data, phi, idx)
    rank, lost = unidentifiable_parameters(A, names, rank_tol)
    if lost:
        raise IdentifiabilityError(
            f"these poses determine only {rank} of the {k} parameters; not identifiable: {', '.join(lost)} "
            f"(they are linear combinations of the others; choose other poses or fewer parameters)"
        )

    history: list[Iteration] = []
    status, message = "max_iterations", f"stopped after {max_iterations} iterations without the step falling below {xtol:g}"
    rms0 = float(np.sqrt(np.mean(np.sum(r**2, axis=1))))
    best = (rms0, phi, r, A)
    for it in range(1, max_iterations + 1):
        rms = float(np.sqrt(np.mean(np.sum(r**2, axis=1))))
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        z, *_ = scipy.linalg.lstsq(A / scale, r.ravel(), lapack_driver="gelsd")
        step = z / scale
        step_norm = float(np.linalg.norm(step))
        history.append(Iteration(it, rms, step_norm))
        trial = phi.copy()
        trial[idx] += step
        r_new, A_new = _residual_and_jacobian(model, data, trial, idx) if np.all(np.isfinite(trial)) else (None, None)
        rms_new = float(np.sqrt(np.mean(np.sum(r_new**2, axis=1)))) if r_new is not None else float("inf")
        if not np.isfinite(rms_new) or rms_new > 1e3 * max(rms0, 1e-3):
            rms_best, phi, r, A = best
            status, message = "diverged", (
                f"iteration {it}: the residual grew to {rms_new:.3g} m from {rms0:.3g} m at the start; returned the "
                f"best iterate (RMS {rms_best:.3g} m); the starting values may be too far from the truth for Gauss-Newton"
            )
            break
        phi, r, A = trial, r_new, A_new
        if rms_new < best[0]:
            best = (rms_new, phi, r, A)
        if step_norm < xtol:
            status, message = "converged", f"step norm {step_norm:.3g} below xtol = {xtol:g} after {it} iterations"
            break

    _, s = _scaled_svd(A)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    warnings = []
    dof = m - k
    # Covariance sigma^2 (A^T A)^-1 from the SVD of A, without forming A^T A.
    _, sv, Vt = np.linalg.svd(A, full_matrices=False)
    W = Vt / sv[:, None]
    sigma2 = float(np.sum(r**2) / dof) if dof > 0 else 0.0
    if dof == 0:
        warnings.append(f"{m} equations for {k} parameters: no redundancy, so no uncertainty estimate")
    cov = sigma2 * (W.T @ W)
    std = np.sqrt(np.diag(cov))
    if cond > COND_WARN:
        warnings.append(
            f"the poses determine the parameters poorly (condition number {cond:.0f} > {COND_WARN:.0f}): "
            "measurement noise reaches them amplified; see the standard errors, or use better-spread poses"
        )
    return IdentificationResult(
        model=model.name,
        names=names,
        units=units,
        initial=phi0[idx],
        identified=phi[idx],
        std=std,
        parameters=phi,
        status=status,
        message=message,
        iterations=len(history),
        history=history,
        singular_values=s,
        condition_number=cond,
        residuals=r,
        covariance=cov,
        noise_sigma=float(np.sqrt(sigma2)),
        warnings=warnings,
    )
