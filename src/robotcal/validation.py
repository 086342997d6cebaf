"""Validation: compare models against measured positions (the paper's Step 4, Figs. 3-5)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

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
    mean, rms, max : float
        Mean, root-mean-square and largest error norm, m.
    """

    count: int
    mean: float
    rms: float
    max: float

    @classmethod
    def of(cls, errors: NDArray[np.float64]) -> "ErrorStats":
        """Statistics of error vectors (N, 3), m."""
        e = np.linalg.norm(errors, axis=1)
        return cls(int(e.size), float(e.mean()), float(np.sqrt(np.mean(e**2))), float(e.max()))

    def to_mm(self) -> dict[str, float]:
        """The statistics in mm (``count`` unchanged)."""
        return {"count": self.count, "mean": self.mean * 1e3, "rms": self.rms * 1e3, "max": self.max * 1e3}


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

    def to_dict(self) -> dict[str, Any]:
        return {label: self.stats(label).to_mm() for label in self.predicted}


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
