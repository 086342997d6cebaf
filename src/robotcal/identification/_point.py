"""Measured points and poses: the built-in measurement type ``point`` (:class:`PointModel`, and
:class:`PoseModel` for position and orientation), over :class:`~robotcal.measure.Measurements`.

point
    Measured tool points or markers; residual (N, 3), m.
pose
    Position and orientation, with a mask of the six components measured; the orientation
    residual is the rotation vector of :math:`R_{meas} R_{model}^T`, linearised with the tool's
    angular rate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.identification._protocol import Jacobians, MeasurementBase, rms_norm, spread
from robotcal.identification._registry import MeasurementType, register_measurement
from robotcal.kinematics import (
    Chain,
    forward_kinematics,
    marker_jacobian,
    marker_points,
    parameter_jacobian,
    position_jacobian,
)
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.params import Block

POSE_COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")
"""The components of a pose measurement, in the order of its residual."""


def pose_groups(data: Measurements) -> NDArray[np.intp]:
    """Pose number of every row, shape (N,): rows of one pose (several markers) share it."""
    return np.unique(data.q, axis=0, return_inverse=True)[1].ravel()


class _Measured(MeasurementBase):
    """What points and poses share: their data, registration on them, the pose groups."""

    data: Measurements

    def __len__(self) -> int:
        return len(self.data)

    @property
    def q(self) -> NDArray[np.float64]:
        return self.data.q

    @property
    def points(self) -> Measurements | None:
        return self.data

    @property
    def weighted(self) -> bool:
        return True

    def groups(self) -> NDArray[np.intp] | None:
        return pose_groups(self.data)

    def fitted(self, result: Any) -> tuple[PointModel, NDArray[np.float64]]:
        """The measured points (positions only, also of poses): no nuisance of their own."""
        return PointModel(self.data), np.zeros(0)

    def extent(self, model: RobotModel) -> tuple[float, float] | None:
        """The measured points' spread and the nominal's, m (the markers it knows; else the tool points)."""
        d = self.data
        if len(d) < 2:
            return None
        fits = d.marker is None or int(d.marker.max()) <= model.n_markers
        cov = d.covariate_values
        p = (
            marker_points(model, d.q, d.marker, covariates=cov)
            if fits
            else forward_kinematics(model, d.q, covariates=cov)[:, :3, 3]
        )
        return spread(d.position), spread(p)

    def check(self, model: RobotModel | Chain) -> NDArray[np.float64]:
        """Measured minus modelled positions (N, 3), m, of each row's marker."""
        return PointModel(self.data).residual(model, None)

    def holdout_rows(self, rng: np.random.Generator, fraction: float) -> NDArray[np.intp]:
        """Whole poses (all their markers): ``round(fraction * poses)`` of them, at random."""
        groups = pose_groups(self.data)
        n = int(groups.max()) + 1
        held = rng.permutation(n)[: int(round(fraction * n))]
        return np.flatnonzero(np.isin(groups, held))


@dataclass(frozen=True, eq=False)
class PointModel(_Measured):
    """Measured tool points, or markers on the tool (``data.marker``); residual (N, 3), m.

    Its set-up parameters, the device frame ``base_*`` and the markers' offsets, are the blocks
    ``frame`` and ``markers`` of the calibration space: the chain applies them.
    """

    data: Measurements
    kind: str = "point"
    nuisance: tuple[Block, ...] = ()

    @property
    def dim(self) -> int:
        return 3

    @property
    def quantities(self) -> dict[str, slice]:
        return {"position": slice(0, 3)}

    @property
    def units(self) -> dict[str, str]:
        return {"position": "m"}

    @property
    def tool_rows(self) -> int | None:
        return 3

    def size(self, model: RobotModel | Chain, whitener: NDArray[np.float64] | None = None) -> float:
        """Typical size of the measured values, m: the RMS norm of the (whitened) measured points."""
        p = self.data.position
        return rms_norm(p if whitener is None else p @ whitener[:3, :3].T)

    def subset(self, rows: ArrayLike) -> PointModel:
        return PointModel(self.data.subset(rows))

    def residual(self, model: RobotModel | Chain, params: ArrayLike | None, nuisance: ArrayLike = ()) -> NDArray:
        """Measured minus modelled points, shape (N, 3), m."""
        d = self.data
        if d.marker is not None:
            return d.position - marker_points(model, d.q, d.marker, params, covariates=d.covariate_values)
        return d.position - forward_kinematics(model, d.q, params, covariates=d.covariate_values)[:, :3, 3]

    def jacobian(
        self,
        model: RobotModel | Chain,
        params: ArrayLike | None,
        nuisance: ArrayLike = (),
        columns: ArrayLike | None = None,
    ) -> Jacobians:
        """Residuals (N, 3), d(modelled)/d(params) (N, 3, S), or (N, 3, k) of the space's ``columns`` only, and
        an empty nuisance part (N, 3, 0). Markers' Jacobians are computed whole and sliced."""
        d = self.data
        if d.marker is not None:
            pts, J = marker_jacobian(model, d.q, d.marker, params, covariates=d.covariate_values)
            J = J if columns is None else J[:, :, np.asarray(columns, dtype=np.int64)]
        else:  # the position rows only, and the columns asked only
            pts, J = position_jacobian(model, d.q, params, covariates=d.covariate_values, columns=columns)
        return d.position - pts, J, np.zeros((len(d), 3, 0))


@dataclass(frozen=True, eq=False)
class PoseModel(_Measured):
    """Measured tool poses, the components in ``mask`` (x, y, z, rx, ry, rz); residual (N, dim), m and rad."""

    data: Measurements
    mask: tuple[bool, ...] = (True,) * 6
    kind: str = "pose"
    nuisance: tuple[Block, ...] = ()

    def __post_init__(self) -> None:
        mask = tuple(bool(m) for m in self.mask)
        if len(mask) != 6 or not any(mask):
            raise DataError(f"mask= must hold 6 booleans (x, y, z, rx, ry, rz), at least one true, got {self.mask}")
        if self.data.orientation is None and any(mask[3:]):
            raise DataError("the pose model's mask measures orientation, but the measurements have none")
        object.__setattr__(self, "mask", mask)

    @property
    def dim(self) -> int:
        return int(sum(self.mask))

    @property
    def quantities(self) -> dict[str, slice]:
        n_pos = int(sum(self.mask[:3]))
        out = {"position": slice(0, n_pos), "orientation": slice(n_pos, self.dim)}
        return {k: s for k, s in out.items() if s.stop > s.start}

    @property
    def units(self) -> dict[str, str]:
        return {"position": "m", "orientation": "rad"}

    @property
    def tool_rows(self) -> int | None:
        return 6

    def size(self, model: RobotModel | Chain, whitener: NDArray[np.float64] | None = None) -> float:
        p = self.data.position
        if whitener is None:
            return rms_norm(p)
        if all(self.mask[:3]):
            return rms_norm(p @ whitener[:3, :3].T)
        return rms_norm(p) * float(np.abs(whitener[0, 0]))

    def subset(self, rows: ArrayLike) -> PoseModel:
        return PoseModel(self.data.subset(rows), self.mask)

    def _rows(self, r: NDArray[np.float64]) -> NDArray[np.float64]:
        return r if all(self.mask) else r[:, np.array(self.mask)]

    def _residual(self, T: NDArray[np.float64]) -> NDArray[np.float64]:
        d = self.data
        r = d.position - T[:, :3, 3]
        if any(self.mask[3:]):
            assert d.orientation is not None
            from scipy.spatial.transform import Rotation  # imported here: slow to import, and only orientations need it

            rot = Rotation.from_matrix(d.orientation @ np.swapaxes(T[:, :3, :3], 1, 2)).as_rotvec()
            r = np.concatenate([r, rot], axis=1)
        return r

    def residual(self, model: RobotModel | Chain, params: ArrayLike | None, nuisance: ArrayLike = ()) -> NDArray:
        """Measured minus modelled position (m) and rotation vector (rad), the masked components."""
        d = self.data
        return self._rows(self._residual(forward_kinematics(model, d.q, params, covariates=d.covariate_values)))

    def jacobian(
        self,
        model: RobotModel | Chain,
        params: ArrayLike | None,
        nuisance: ArrayLike = (),
        columns: ArrayLike | None = None,
    ) -> Jacobians:
        """Residuals (N, dim), the tool's position Jacobian and angular rate (N, dim, S), or (N, dim, k) of the
        space's ``columns`` only; no nuisance."""
        d = self.data
        T, J = parameter_jacobian(model, d.q, params, covariates=d.covariate_values, columns=columns)
        r = self._residual(T)
        J = J[:, : r.shape[1]]
        if not all(self.mask):
            J = J[:, np.array(self.mask)]
        return self._rows(r), J, np.zeros((len(self.data), self.dim, 0))


def _check(model: RobotModel, data: Measurements) -> None:
    if data.q.shape[1] != model.n_joints:
        raise DataError(
            f"measurements have {data.q.shape[1]} joint columns, model {model.name!r} has {model.n_joints} joints"
        )
    N = len(data)
    if N == 0:
        raise DataError("no poses to identify from")
    if N > 1 and np.all(np.ptp(data.q, axis=0) == 0) and data.n_markers == 1:
        raise DataError(f"all {N} poses have the same joint values: they carry the information of one pose")


def point_model(
    model: RobotModel,
    data: Measurements,
    params: ArrayLike | None = None,
    *,
    use_orientation: bool | None = None,
    mask: tuple[bool, ...] | None = None,
    checked: bool = True,
    **_: Any,
) -> PointModel | PoseModel:
    """The point model of measured positions, or the pose model with orientations (``use_orientation``,
    default when the data hold them) or a ``mask``, after the checks of the data against the robot
    (``checked=False``: none, for a look at the data before a fit extends the robot's markers)."""
    if use_orientation is None:
        use_orientation = data.orientation is not None or (mask is not None and any(mask[3:]))
    if checked:
        _check(model, data)
        if use_orientation and data.orientation is None:
            raise DataError("use_orientation=True, but the measurements have no orientation")
        if data.marker is not None and data.n_markers > model.n_markers:
            raise DataError(
                f"the measurements hold {data.n_markers} markers, model {model.name!r} has {model.n_markers}"
            )
        if use_orientation and data.marker is not None and np.any(data.marker > 0):
            raise DataError("orientation data with several markers are not supported: give one or the other")
    if (mask is not None or use_orientation) and (checked or data.orientation is not None):
        return PoseModel(data, tuple(mask) if mask is not None else (True,) * 6)
    return PointModel(data)


POINT = register_measurement(
    MeasurementType(
        kind="point",
        data_type=Measurements,
        build=point_model,
        label="point",
        row="poses",
        error="position error [mm]",
        aliases=("pose",),
    )
)
