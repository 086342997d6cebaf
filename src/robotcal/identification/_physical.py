r"""Physically consistent dynamic parameters: the weighted torque fit over rigid bodies only.

An unconstrained fit (:func:`~robotcal.identification.identify` on joint-torque data) estimates the
base parameters; with little excitation, a link can come out as no rigid body's (a negative mass, an
inertia that is not positive definite or breaks the triangle inequality), which a simulator refuses.
:func:`physical_fit` solves the same weighted least-squares problem over physical parameters only:

* each link's 10 parameters through the **log-Cholesky** factor of its pseudo-inertia
  (:func:`~robotcal.model.pseudo_inertia`; Rucker and Wensing, IEEE RA-L 2022):
  :math:`J = U U^T`, :math:`U = e^{\alpha} [[e^{d_1}, s_{12}, s_{13}, t_1], [0, e^{d_2}, s_{23}, t_2],
  [0, 0, e^{d_3}, t_3], [0, 0, 0, 1]]`, so J is positive definite for every value of the 10 numbers
  (a positive mass, and an inertia about the centre that is positive definite and within the
  triangle inequality); with the **margin** :math:`\epsilon` (:data:`MARGIN`) the pseudo-inertia is
  :math:`U U^T + \epsilon\, e^{2\alpha} \operatorname{tr}(A A^T)\, \mathrm{diag}(1, 1, 1, 0)`, A the upper
  3x3 block of :math:`U e^{-\alpha}`: the density's second moment about the centre, :math:`m (A A^T +
  \epsilon \operatorname{tr}(A A^T) 1)`, is at least :math:`\epsilon/(1+\epsilon)` of its largest in every
  direction, so the principal moments keep :math:`A + B - C \ge 2\epsilon/(1 + 3\epsilon)\, C` (a fit at
  a thin rod's edge would otherwise meet the inequality only to rounding, and MuJoCo's exact check can
  refuse it);
* the viscous and Coulomb coefficients and the armature bounded below by 0 (a coupled motor's
  too); the offsets free;
* a stated prior (``regularisation``, relative to the data's mean information per scaled
  parameter) whose mean is the **nominal** robot's inertials (the model's, e.g. its CAD values) and
  the plain fit's friction: the directions the torques determine follow the data, the weakly
  determined ones stay near a real arm's values. The plain vector itself is no good mean: it holds
  the unidentifiable parameters at nominal but lets the base parameters absorb their combinations,
  and is seldom a rigid body even when the truth is one. The nominal friction (often 0) is no good
  mean either, while friction is always well determined. Without a prior a short trajectory's null
  directions are fitted to its noise.

It starts from that mean projected onto the physical set (each pseudo-inertia's eigenvalues
floored) and runs :func:`scipy.optimize.least_squares` (``trf``) with the analytic Jacobian
(:math:`Y\, d\pi/d\theta`). The result reports which constraints bind: the links whose plain
estimate was no rigid body's, and the friction coefficients that end at their bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from robotcal.core import DataError, blas_threads
from robotcal.kinematics import torque_regressor
from robotcal.measure import TorqueData
from robotcal.model import (
    RobotModel,
    dynamic_names,
    from_pseudo_inertia,
    inertial_parameters,
    pseudo_inertia,
)

REGULARISATION = 0.01
"""Default weight of the prior (nominal inertials, the plain fit's friction), relative to the data's mean
information per parameter."""
EIGEN_FLOOR = 1e-9
"""The start's projection floors each pseudo-inertia's eigenvalues at this fraction of its largest."""
PRIOR_RULE = "towards the nominal robot's inertials and the plain fit's friction"
"""What the prior's mean is, as stated in results."""
MARGIN = 1e-4
"""epsilon: every link's second moment of mass about its centre is at least about this fraction of its trace in
every direction (principal moments A + B - C >= 2e-4 C): strictly inside the rigid bodies, which MuJoCo accepts."""

_Array = NDArray[np.float64]
_UPPER = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))  # s12, s23, s13, t1, t2, t3


def _factor(theta: _Array) -> _Array:
    """U (4, 4) of one link's 10 log-Cholesky numbers (alpha, d1, d2, d3, s12, s23, s13, t1, t2, t3)."""
    U = np.zeros((4, 4))
    U[0, 0], U[1, 1], U[2, 2], U[3, 3] = np.exp(theta[1]), np.exp(theta[2]), np.exp(theta[3]), 1.0
    for (i, j), v in zip(_UPPER, theta[4:]):
        U[i, j] = v
    return np.exp(theta[0]) * U


_E = np.diag([1.0, 1.0, 1.0, 0.0])


def _link_params(theta: _Array, margin: float = MARGIN) -> tuple[_Array, _Array]:
    """One link's 10 standard parameters and their derivative (10, 10) by its log-Cholesky numbers (module: margin)."""
    U = _factor(theta)
    dU = np.zeros((10, 4, 4))
    dU[0] = U
    for k in range(3):
        dU[1 + k, k, k] = U[k, k]
    for k, (i, j) in enumerate(_UPPER):
        dU[4 + k, i, j] = np.exp(theta[0])
    dJ = dU @ U.T + U @ np.swapaxes(dU, 1, 2)
    A = U[:3, :3]  # e^alpha times the unit-mass factor: margin * tr(A A^T) = margin * e^{2 alpha} tr(...)
    J = U @ U.T + margin * float(np.sum(A * A)) * _E
    dJ += margin * 2.0 * np.einsum("kij,ij->k", dU[:, :3, :3], A)[:, None, None] * _E
    return from_pseudo_inertia(J), from_pseudo_inertia(dJ).T


def _log_cholesky(phi: _Array, margin: float = MARGIN) -> _Array:
    """The log-Cholesky numbers (10,) of a link's parameters: its pseudo-inertia's eigenvalues floored, then
    the margin's term taken out (its second moment about the centre's eigenvalues floored at the margin)."""
    w, V = np.linalg.eigh(pseudo_inertia(phi))
    J = (V * np.maximum(w, EIGEN_FLOOR * max(float(w.max()), 1e-12))) @ V.T
    m, h = J[3, 3], J[:3, 3]
    S = (J[:3, :3] - np.outer(h, h) / m) / m  # A A^T + margin tr(A A^T) 1, of unit mass
    T = float(np.trace(S)) / (1.0 + 3.0 * margin)
    s, W = np.linalg.eigh(S - margin * T * np.eye(3))
    S = (W * np.maximum(s, max(EIGEN_FLOOR * T, 1e-300))) @ W.T  # A A^T
    J = np.block([[m * (S + np.outer(h, h) / m**2), h[:, None]], [h[None, :], np.array([[m]])]])
    flip = J[::-1, ::-1]
    U = np.linalg.cholesky(flip)[::-1, ::-1]  # upper triangular, J = U U^T
    a = np.log(U[3, 3])
    U = U / U[3, 3]
    return np.array([a, *np.log(np.diag(U)[:3]), *(U[i, j] for i, j in _UPPER)])


@dataclass(frozen=True, kw_only=True)
class PhysicalFit:
    """Outcome of :func:`physical_fit`.

    Attributes
    ----------
    model : RobotModel
        The robot with the physically consistent parameters (valid inertials, friction family).
    names : tuple of str, shape (K,)
        The dynamic parameters (:func:`~robotcal.model.dynamic_names`).
    parameters : ndarray, shape (K,)
        Their values, SI.
    start : ndarray, shape (K,)
        The prior's mean it started from (projected onto the rigid bodies).
    cost, plain_cost : float
        Weighted sum of squared torque residuals (per joint divided by its noise) of this fit and of the plain one.
    active : tuple of str
        The constraints that bind: ``link i pseudo-inertia`` for each link whose plain estimate was no
        rigid body's, and ``fv2 >= 0`` style bounds a friction coefficient ends at.
    min_eigenvalues : dict of str to tuple of float
        Per link (``link1`` ...): the smallest eigenvalue of its pseudo-inertia, plain and physical (kg m^2).
    regularisation : float
        Weight of the prior towards the plain fit (relative), as used.
    margin : float
        epsilon of the module (:data:`MARGIN`): how far inside the rigid bodies every link is kept.
    weights : ndarray, shape (n,)
        Per joint, 1 / noise sigma used to weigh the residuals (1 / (N m)).
    status : str
        scipy's message.
    """

    model: RobotModel
    names: tuple[str, ...]
    parameters: _Array
    start: _Array
    cost: float
    plain_cost: float
    active: tuple[str, ...]
    min_eigenvalues: dict[str, tuple[float, float]] = field(default_factory=dict)
    regularisation: float = REGULARISATION
    margin: float = MARGIN
    weights: _Array = field(default_factory=lambda: np.ones(0))
    status: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (SI)."""
        return {
            "parameters": {n: float(v) for n, v in zip(self.names, self.parameters)},
            "cost": self.cost,
            "plain_cost": self.plain_cost,
            "active_constraints": list(self.active),
            "min_eigenvalues_kg_m2": {k: list(v) for k, v in self.min_eigenvalues.items()},
            "regularisation": self.regularisation,
            "prior_rule": PRIOR_RULE,
            "margin": self.margin,
            "margin_rule": "each link's second moment of mass about its centre >= margin / (1 + margin) of its "
            "largest in every direction (principal moments A + B - C >= 2 margin / (1 + 3 margin) C)",
            "weights": self.weights.tolist(),
            "status": self.status,
        }


@dataclass(frozen=True, kw_only=True)
class _Problem:
    """The weighted regressor, its right-hand side, the prior rows and the layout of the unknowns."""

    A: _Array  # (K, K): R of the QR factorisation of W Y (N n, K)
    b: _Array  # (K,): Q^T W tau
    prior: _Array  # (K,): weight of each parameter's prior row
    mean: _Array  # (K,): the prior's mean (the nominal inertials, the plain fit's friction)
    links: int
    rest: float  # the part of |W tau|^2 no parameter explains

    def params(self, x: _Array) -> tuple[_Array, _Array]:
        """The dynamic vector (K,) of the unknowns x (K,) and its derivative (K, K)."""
        K, L = len(x), 10 * self.links
        pi, D = x.copy(), np.eye(K)
        for k in range(self.links):
            s = slice(10 * k, 10 * k + 10)
            pi[s], D[s, s] = _link_params(x[s])
        D[L:, L:] = np.eye(K - L)
        return pi, D

    def residual(self, x: _Array) -> _Array:
        pi, _ = self.params(x)
        return np.concatenate([self.A @ pi - self.b, self.prior * (pi - self.mean)])

    def jacobian(self, x: _Array) -> _Array:
        _, D = self.params(x)
        return np.vstack([self.A @ D, self.prior[:, None] * D])


def _setup(
    model: RobotModel, data: TorqueData, weights: _Array, friction: bool, reg: float, deadband: float, plain: _Array
) -> _Problem:
    Y = torque_regressor(model, data.q, data.qd, data.qdd, friction=friction, deadband=deadband)
    A = (Y * weights[None, :, None]).reshape(-1, Y.shape[-1])
    b = (data.tau * weights).ravel()
    Q, R = np.linalg.qr(A)  # |A pi - b|^2 = |R pi - Q^T b|^2 + |b|^2 - |Q^T b|^2: K rows instead of N n
    rest = max(float(b @ b) - float(np.sum((Q.T @ b) ** 2)), 0.0)
    scales = np.array([model.parameter_scales[model.parameter_index(n)] for n in dynamic_names(model, friction)])
    info = np.sqrt(np.mean(np.sum((A * scales) ** 2, axis=0)))  # mean column norm of the scaled problem
    mean = plain.copy()
    mean[: 10 * len(model.joints)] = inertial_parameters(model, friction)[: 10 * len(model.joints)]
    return _Problem(A=R, b=Q.T @ b, prior=reg * info / scales, mean=mean, links=len(model.joints), rest=rest)


def physical_fit(
    model: RobotModel,
    data: TorqueData,
    result: Any = None,
    *,
    regularisation: float = REGULARISATION,
    deadband: float = 0.0,
    max_evaluations: int = 500,
) -> PhysicalFit:
    """The physically consistent dynamic parameters that best explain joint-torque data.

    Parameters
    ----------
    model : RobotModel
        The nominal robot with its dynamic families (:func:`~robotcal.model.with_dynamics`): the
        start and the prior's mean when ``result`` is None.
    data : TorqueData
    result : IdentificationResult, optional
        The plain fit (``identify(model, data, "inertia,friction")``): its values are the start and
        its per-joint noise estimates (``noise_sigmas``, ``tau1`` ...) weigh the residuals.
    regularisation : float
        Weight of the prior, relative to the data's mean information per (scaled) parameter. Its mean
        is ``model``'s inertials and the plain fit's friction (``result``'s, else ``model``'s).
    deadband : float
        The Coulomb column's velocity dead-band (:func:`~robotcal.kinematics.torque_regressor`).
    max_evaluations : int

    Returns
    -------
    PhysicalFit

    Raises
    ------
    DataError
        For a model without the inertia family, data of other joints, or a bad option.
    """
    names = model.parameter_names
    if "m1" not in names:
        raise DataError(
            f"model {model.name!r} has no dynamic parameters: robotcal.model.with_dynamics(model) adds them"
        )
    if not (np.isfinite(regularisation) and regularisation >= 0) or max_evaluations < 1:
        raise DataError("regularisation= must be a finite non-negative number and max_evaluations= at least 1")
    if data.n_joints != model.n_joints:
        raise DataError(f"torque data have {data.n_joints} joint columns, model {model.name!r} has {model.n_joints}")
    friction = "fv1" in names
    sig = [result.noise_sigmas.get(f"tau{c + 1}", 1.0) for c in range(data.n_joints)] if result is not None else None
    weights = 1.0 / np.asarray(sig if sig is not None else np.ones(data.n_joints), dtype=float)
    plain = inertial_parameters(model.with_parameters(result.parameters) if result is not None else model, friction)
    prob = _setup(model, data, weights, friction, regularisation, deadband, plain)
    return _solve(model, prob, plain, friction, regularisation, weights, max_evaluations)


LOG_BOUNDS = (-30.0, 10.0)
"""Bounds of the log-Cholesky logarithms (alpha, d1, d2, d3): factors from 1e-13 to 2e4, which keep the
trust region's steps finite."""


def _bounds(K: int, links: int, friction: bool) -> tuple[_Array, _Array]:
    lo, hi = np.full(K, -np.inf), np.full(K, np.inf)
    logs = (10 * np.arange(links)[:, None] + np.arange(4)).ravel()
    lo[logs], hi[logs] = LOG_BOUNDS
    if friction:
        rows = np.arange(links)
        for f in (0, 1, 3):  # fv, fc, Ia >= 0; fo free
            lo[10 * links + 4 * rows + f] = 0.0
        lo[14 * links :] = 0.0  # a coupled motor's Iam, fvm, fcm >= 0
    return lo, hi


def _solve(
    model: RobotModel, prob: _Problem, plain: _Array, friction: bool, reg: float, weights: _Array, evals: int
) -> PhysicalFit:
    L = prob.links
    lo, hi = _bounds(len(plain), L, friction)
    x0 = prob.mean.copy()
    for k in range(L):
        x0[10 * k : 10 * k + 10] = _log_cholesky(prob.mean[10 * k : 10 * k + 10])
    x0 = np.clip(x0, lo, hi)
    with blas_threads(0):  # K x K problems: one thread (several only contend)
        sol = scipy.optimize.least_squares(
            prob.residual, x0, jac=prob.jacobian, bounds=(lo, hi), method="trf", x_scale="jac", max_nfev=evals
        )
    pi, _ = prob.params(sol.x)
    names = dynamic_names(model, friction)
    before = np.linalg.eigvalsh(pseudo_inertia(plain[: 10 * L].reshape(L, 10)))[:, 0]
    after = np.linalg.eigvalsh(pseudo_inertia(pi[: 10 * L].reshape(L, 10)))[:, 0]
    active = [f"link {k + 1} pseudo-inertia" for k in range(L) if before[k] <= 0]
    at_zero = np.isfinite(lo[10 * L :]) & (pi[10 * L :] <= 1e-12 * (1 + np.abs(plain[10 * L :])))
    active += [f"{names[10 * L + i]} >= 0" for i in np.flatnonzero(at_zero)]
    cost = lambda p: float(np.sum((prob.A @ p - prob.b) ** 2)) + prob.rest  # noqa: E731
    return PhysicalFit(
        model=model.with_parameters(dict(zip(names, pi.tolist()))), names=names, parameters=pi, start=prob.mean,
        cost=cost(pi), plain_cost=cost(plain), active=tuple(active), regularisation=reg, weights=weights,
        min_eigenvalues={f"link{k + 1}": (float(before[k]), float(after[k])) for k in range(L)}, status=sol.message,
    )  # fmt: skip
