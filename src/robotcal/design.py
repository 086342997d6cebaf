r"""Choosing the poses to calibrate from.

The paper picks 14 poses from its recorded sine trajectory, avoiding singular configurations.
Here a pose is *near-singular* when the smallest singular value of the position part of its
joint Jacobian (3 x n, m/rad) is below ``min_sigma_ratio`` times the arm's characteristic
length (the sum over joints of :math:`\sqrt{a^2 + d^2}` plus the tool offset): there the tool
cannot move in some direction and the poses carry little information.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from robotcal.errors import DataError
from robotcal.kinematics import joint_jacobian
from robotcal.measurements import Measurements
from robotcal.robot import RobotModel

MIN_SIGMA_RATIO = 0.08
"""Default floor on sigma_min(J_position) as a fraction of the characteristic length."""


def characteristic_length(model: RobotModel) -> float:
    """Sum of the link lengths sqrt(a^2 + d^2) and the tool offset, m."""
    links = sum(float(np.hypot(j.a, j.d)) for j in model.joints)
    return links + float(np.linalg.norm(model.tool[:3, 3]))


def position_sigma_min(model: RobotModel, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Smallest singular value of the position Jacobian, shape (N,), m/rad, at joint values ``q`` (N, n)."""
    _, J = joint_jacobian(model, q)
    return np.linalg.svd(J[:, :3, :], compute_uv=False)[:, -1]


def select_from_trajectory(
    model: RobotModel, data: Measurements, count: int = 14, *, min_sigma_ratio: float = MIN_SIGMA_RATIO
) -> NDArray[np.intp]:
    """Pick ``count`` non-singular samples spread evenly over a recorded trajectory.

    Parameters
    ----------
    model : RobotModel
        The model being calibrated (its nominal kinematics judge singularity).
    data : Measurements
        Recorded trajectory, in time order.
    count : int
        Number of poses to pick.
    min_sigma_ratio : float
        Samples with ``sigma_min < min_sigma_ratio * characteristic_length(model)`` are rejected.

    Returns
    -------
    ndarray of int, shape (count,)
        Indices into ``data``, increasing, evenly spaced over the accepted samples.

    Raises
    ------
    DataError
        If fewer than ``count`` samples are far enough from singularities.
    """
    if count < 1:
        raise DataError(f"pose count must be at least 1, got {count}")
    floor = min_sigma_ratio * characteristic_length(model)
    ok = np.flatnonzero(position_sigma_min(model, data.q) >= floor)
    if ok.size < count:
        raise DataError(
            f"only {ok.size} of {len(data)} samples are away from singular configurations "
            f"(sigma_min of the position Jacobian >= {floor:.3g} m/rad); {count} are needed"
        )
    pick = np.round(np.linspace(0, ok.size - 1, count)).astype(int)
    return ok[pick]
