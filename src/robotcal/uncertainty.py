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

from robotcal.errors import DataError
from robotcal.identification import IdentificationResult
from robotcal.kinematics import forward_kinematics, parameter_jacobian
from robotcal.robot import RobotModel


def position_covariance(model: RobotModel, result: IdentificationResult, q: ArrayLike) -> NDArray[np.float64]:
    """Predicted covariance of the tool position, shape (N, 3, 3), m^2, at joint values ``q`` (N, n)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    idx = [model.parameter_index(n) for n in result.names]
    _, J = parameter_jacobian(model, q, result.parameters)
    Jp = J[:, :3, idx]
    return np.einsum("nij,jk,nlk->nil", Jp, result.covariance, Jp)


def position_std(model: RobotModel, result: IdentificationResult, q: ArrayLike) -> NDArray[np.float64]:
    """Predicted standard deviation of the tool position, shape (N,), m: sqrt of the covariance's trace."""
    return np.sqrt(np.trace(position_covariance(model, result, q), axis1=1, axis2=2))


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
        return {"samples": int(s.size), "mean_mm": float(s.mean()), "median_mm": float(np.median(s)),
                "p95_mm": float(np.percentile(s, 95)), "max_mm": float(s.max())}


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
    q = np.random.default_rng(seed).uniform(lim[:, 0], lim[:, 1], size=(count, model.n_joints))
    pos = forward_kinematics(model, q, result.parameters)[:, :3, 3]
    return AccuracyMap(q, pos, position_std(model, result, q))
