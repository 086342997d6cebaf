"""Validation: compare models against measured positions (the paper's Step 4, Figs. 3-5)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robotcal.identification import IdentificationResult
from robotcal.kinematics import forward_kinematics
from robotcal.measurements import Measurements
from robotcal.robot import RobotModel
from robotcal.uncertainty import position_std


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of per-pose position error norms, m.

    Attributes
    ----------
    count : int
    mean, rms, std, max, p95 : float
        Mean, root-mean-square, standard deviation, largest and 95th percentile of the error
        norms, m (ISO 9283 style); all 0 for no poses.
    """

    count: int
    mean: float
    rms: float
    max: float
    std: float = 0.0
    p95: float = 0.0

    @classmethod
    def of(cls, errors: NDArray[np.float64]) -> "ErrorStats":
        """Statistics of error vectors (N, 3), m."""
        e = np.linalg.norm(errors, axis=1)
        if e.size == 0:
            return cls(0, 0.0, 0.0, 0.0)
        return cls(int(e.size), float(e.mean()), float(np.sqrt(np.mean(e**2))), float(e.max()),
                   float(e.std(ddof=1)) if e.size > 1 else 0.0, float(np.percentile(e, 95)))

    def to_mm(self) -> dict[str, float]:
        """The statistics in mm (``count`` unchanged)."""
        return {"count": self.count, **{k: getattr(self, k) * 1e3 for k in ("mean", "rms", "std", "max", "p95")}}


def error_stats(errors: NDArray[np.float64]) -> dict[str, float]:
    """:class:`ErrorStats` of position errors (N, 3), m, as a dictionary in mm."""
    return ErrorStats.of(errors).to_mm()


@dataclass(frozen=True)
class Comparison:
    """Measured tool positions of one data set against the predictions of several models.

    Attributes
    ----------
    name : str
    data : Measurements
    predicted : dict of str to ndarray, shape (N, 3)
        Each model's tool positions at the measured joint values, m.
    """

    name: str
    data: Measurements
    predicted: Mapping[str, NDArray[np.float64]]

    def errors(self, label: str) -> NDArray[np.float64]:
        """Model minus measured positions, shape (N, 3), m."""
        return self.predicted[label] - self.data.position

    def stats(self, label: str) -> ErrorStats:
        return ErrorStats.of(self.errors(label))


def compare(name: str, models: Mapping[str, RobotModel], data: Measurements) -> Comparison:
    """Evaluate every model at the measured joint values of ``data``.

    Parameters
    ----------
    name : str
        Label of the data set.
    models : mapping of label to RobotModel
        For instance ``{"design": nominal, "identified": calibrated}``.
    data : Measurements
    """
    predicted = {label: forward_kinematics(m, data.q)[:, :3, 3] for label, m in models.items()}
    return Comparison(name, data, predicted)


def predicted_model_rms(model: RobotModel, result: IdentificationResult, q: NDArray[np.float64]) -> float:
    """RMS tool-position error expected from the parameters' uncertainty alone, m.

    The root of the mean over the poses of ``q`` (N, n) of the predicted position variance
    (see :func:`robotcal.uncertainty.position_std`). Measurement noise in validation data adds
    ``sqrt(3) sigma`` on top.
    """
    return float(np.sqrt(np.mean(position_std(model, result, q) ** 2)))
