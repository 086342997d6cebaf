"""Propagating identification uncertainty to the tool: how accurate is the calibrated arm where?

With parameter covariance ``C`` (k x k) and the position Jacobian ``J_i`` (3 x k) of the
identified parameters at configuration ``q_i``, the predicted covariance of the tool position
there is ``J_i C J_i^T``. This is the model's own uncertainty; a measurement of that position
adds its noise on top.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, generator
from robotcal.identification._solve import IdentificationResult
from robotcal.kinematics import compile_chain, forward_kinematics, parameter_jacobian
from robotcal.model import RobotModel


def _factor(result: IdentificationResult) -> NDArray[np.float64]:
    """``L`` (k, k) with ``covariance = L.T @ L`` (from the result, or by eigendecomposition)."""
    L = result.covariance_factor
    if L.shape == result.covariance.shape:
        return L
    w, V = np.linalg.eigh(result.covariance)
    return (V * np.sqrt(np.clip(w, 0.0, None))).T


def _projected(model: RobotModel, result: IdentificationResult, q: ArrayLike) -> NDArray[np.float64]:
    """``J_i L^T``, shape (N, 3, k): the position Jacobian through the covariance factor."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    space, phi = result.calibration_vector(model)
    _, J = parameter_jacobian(compile_chain(model, space), q, phi)
    names = set(space.names)
    if names.issuperset(result.names):
        return J[:, :3, [space.index(n) for n in result.names]] @ _factor(result).T
    # the planes and a bar length do not move the tool: zero columns
    cols = [J[:, :3, space.index(n)] if n in names else np.zeros((len(q), 3)) for n in result.names]
    return np.stack(cols, axis=2) @ _factor(result).T


def position_covariance(model: RobotModel, result: IdentificationResult, q: ArrayLike) -> NDArray[np.float64]:
    """Predicted covariance of the tool position, shape (N, 3, 3), m^2, at joint values ``q`` (N, n).

    Computed as ``(J L^T)(J L^T)^T`` from the covariance factor, so it is positive semi-definite
    by construction.
    """
    B = _projected(model, result, q)
    return B @ np.swapaxes(B, 1, 2)


def position_std(model: RobotModel, result: IdentificationResult, q: ArrayLike) -> NDArray[np.float64]:
    """Predicted standard deviation of the tool position, shape (N,), m: sqrt of the covariance's trace.

    A sum of squares, so never negative and never NaN.
    """
    return np.sqrt(np.sum(_projected(model, result, q) ** 2, axis=(1, 2)))


@dataclass(frozen=True)
class AccuracyMap:
    """Predicted tool-position uncertainty over the workspace.

    Attributes
    ----------
    q : ndarray, shape (N, n)
        Sampled configurations (uniform within the joint limits), rad or m.
    position : ndarray, shape (N, 3)
        Tool positions of the calibrated model there, m.
    std : ndarray, shape (N,)
        Predicted position standard deviation (root of the covariance's trace), m.
    """

    q: NDArray[np.float64]
    position: NDArray[np.float64]
    std: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        """Summary in mm: mean, median, 95th percentile and maximum of ``std``."""
        s = self.std * 1e3
        return {
            "samples": int(s.size),
            "mean_mm": float(s.mean()),
            "median_mm": float(np.median(s)),
            "p95_mm": float(np.percentile(s, 95)),
            "max_mm": float(s.max()),
        }


def accuracy_map(model: RobotModel, result: IdentificationResult, count: int = 1000, *, seed: int = 0) -> AccuracyMap:
    """Sample ``count`` configurations within the joint limits and predict the accuracy there.

    Parameters
    ----------
    model : RobotModel
        The model that was calibrated (not the calibrated copy).
    result : IdentificationResult
    count : int
    seed : int
        Seed of the sampling.
    """
    if count < 1:
        raise DataError(f"accuracy map needs at least one sample, got {count}")
    lim = model.sampling_limits
    q = generator(seed).uniform(lim[:, 0], lim[:, 1], size=(count, model.n_joints))
    space, phi = result.calibration_vector(model)
    pos = forward_kinematics(compile_chain(model, space), q, phi)[:, :3, 3]
    return AccuracyMap(q, pos, position_std(model, result, q))
