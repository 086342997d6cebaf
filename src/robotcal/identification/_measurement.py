r"""Measurement models: what one kind of measurement says about the parameters, as a residual block.

A measurement model is bound to its data. It has

* ``dim``: the residual components per row (3 for a point, up to 6 for a pose, 1 for a distance
  or a plane contact) and ``quantities``: the columns of each measured quantity;
* ``nuisance``: the parameter blocks of the measurement set-up it adds to the
  :class:`~robotcal.params.ParameterSpace` (a bar length, a plane), with closed-form starting
  values computed from the nominal robot when the model is built;
* ``residual(chain, phi, nuisance)``: shape (N, dim), **measured minus modelled**, the one sign
  convention of every block; ``chain`` is compiled over the problem's
  :class:`~robotcal.params.ParameterSpace` (so the device frame ``base_*`` and the markers'
  offsets are motions of it) and ``phi`` (S,) is the space's vector, ``nuisance`` the block's own part;
* ``jacobian(chain, phi, nuisance)``: the residuals with the sensitivity of the *modelled*
  values, ``J = -d residual / d phi``, to the chain's parameters (N, dim, S) and to the block's
  own nuisance parameters (N, dim, Q), from the analytic kinematics Jacobians
  (:func:`~robotcal.kinematics.parameter_jacobian`, :func:`~robotcal.kinematics.marker_jacobian`).

A robot model works in place of the chain, with its own vector (P,): the set-up at nominal.

The four models:

point (:class:`PointModel`)
    Measured tool points or markers (:class:`~robotcal.measure.Measurements`).
pose (:class:`PoseModel`)
    Position and orientation, with a mask of the six components measured; the orientation
    residual is the rotation vector of :math:`R_{meas} R_{model}^T`, linearised with the tool's
    angular rate.
distance (:class:`DistanceModel`)
    Ball bar: :math:`r = L - |p_i - p_j|` for the tool points of two poses. With a bar of unknown
    length (``length_known=False``) the nuisance ``bar_length`` is added,
    :math:`r = (\text{bar\_length} + L) - |p_i - p_j|`, started at the mean nominal distance.
plane contact (:class:`PlaneModel`)
    The tool point touches plane k: :math:`n_k \cdot p - d_k = 0`, so :math:`r = d_k - n_k \cdot p`.
    Each plane adds three parameters ``plane_<name>_u, _v`` (rad) and ``plane_<name>_d`` (m) in a
    local chart about the starting normal :math:`n_0` (an SVD plane fit of the nominal contact
    points): :math:`n = (n_0 + u t_1 + v t_2) / \sqrt{1 + u^2 + v^2}` with :math:`t_1, t_2` a fixed
    orthonormal basis of the plane, which is regular near the solution whatever the normal's
    direction.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from robotcal.core._errors import DataError
from robotcal.kinematics._chain import Chain, forward_kinematics, marker_jacobian, marker_points, parameter_jacobian
from robotcal.measure._measurements import Measurements
from robotcal.measure._sets import DistanceData, PlaneContacts
from robotcal.model._robot import ANGLE_SCALE, LENGTH_SCALE, RobotModel
from robotcal.params._space import Block

POSE_COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")
"""The components of a pose measurement, in the order of its residual."""

_Jac = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


def _rms_norm(x: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(np.sum(x**2, axis=1)))) if len(x) else 0.0


def _check_joints(model: RobotModel, q: NDArray[np.float64], what: str) -> None:
    if q.shape[1] != model.n_joints:
        raise DataError(f"{what} have {q.shape[1]} joint columns, model {model.name!r} has {model.n_joints} joints")


@dataclass(frozen=True, eq=False)
class PointModel:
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

    def __len__(self) -> int:
        return len(self.data)

    def size(self, model: RobotModel | Chain) -> float:
        """Typical size of the measured values, m: the RMS norm of the measured points."""
        return _rms_norm(self.data.position)

    def residual(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> NDArray[np.float64]:
        """Measured minus modelled points, shape (N, 3), m."""
        d = self.data
        if d.marker is not None:
            return d.position - marker_points(model, d.q, d.marker, params)
        return d.position - forward_kinematics(model, d.q, params)[:, :3, 3]

    def jacobian(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> _Jac:
        """Residuals (N, 3), d(modelled)/d(params) (N, 3, S) and an empty nuisance part (N, 3, 0)."""
        d = self.data
        if d.marker is not None:
            pts, J = marker_jacobian(model, d.q, d.marker, params)
        else:
            T, J6 = parameter_jacobian(model, d.q, params)
            pts, J = T[:, :3, 3], J6[:, :3]
        return d.position - pts, J, np.zeros((len(d), 3, 0))


@dataclass(frozen=True, eq=False)
class PoseModel:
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

    def __len__(self) -> int:
        return len(self.data)

    def size(self, model: RobotModel | Chain) -> float:
        return _rms_norm(self.data.position)

    def _rows(self, r: NDArray[np.float64]) -> NDArray[np.float64]:
        return r if all(self.mask) else r[:, np.array(self.mask)]

    def _residual(self, T: NDArray[np.float64]) -> NDArray[np.float64]:
        d = self.data
        r = d.position - T[:, :3, 3]
        if any(self.mask[3:]):
            assert d.orientation is not None
            rot = Rotation.from_matrix(d.orientation @ np.swapaxes(T[:, :3, :3], 1, 2)).as_rotvec()
            r = np.concatenate([r, rot], axis=1)
        return r

    def residual(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> NDArray[np.float64]:
        """Measured minus modelled position (m) and rotation vector (rad), the masked components."""
        return self._rows(self._residual(forward_kinematics(model, self.data.q, params)))

    def jacobian(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> _Jac:
        """Residuals (N, dim), the tool's position Jacobian and angular rate (N, dim, S), no nuisance."""
        T, J = parameter_jacobian(model, self.data.q, params)
        r = self._residual(T)
        J = J[:, : r.shape[1]]
        if not all(self.mask):
            J = J[:, np.array(self.mask)]
        return self._rows(r), J, np.zeros((len(self.data), self.dim, 0))


@dataclass(frozen=True, eq=False)
class DistanceModel:
    """Ball-bar distances between the tool points of pairs of poses; residual (M, 1), m."""

    data: DistanceData
    nuisance: tuple[Block, ...] = ()
    kind: str = "distance"

    @property
    def dim(self) -> int:
        return 1

    @property
    def quantities(self) -> dict[str, slice]:
        return {"distance": slice(0, 1)}

    def __len__(self) -> int:
        return len(self.data)

    def size(self, model: RobotModel | Chain) -> float:
        return float(np.sqrt(np.mean(self.modelled(model, None) ** 2)))

    def modelled(self, model: RobotModel | Chain, params: ArrayLike | None) -> NDArray[np.float64]:
        """Distances |p_i - p_j| of the model's tool points, shape (M,), m."""
        p = forward_kinematics(model, self.data.q, params)[:, :3, 3]
        i, j = self.data.pairs.T
        return np.asarray(np.linalg.norm(p[i] - p[j], axis=1))

    def _measured(self, nuisance: ArrayLike) -> NDArray[np.float64]:
        extra = np.asarray(nuisance, dtype=float)
        return self.data.length + (extra[0] if not self.data.length_known else 0.0)

    def residual(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> NDArray[np.float64]:
        """Measured minus modelled distances, shape (M, 1), m."""
        return (self._measured(nuisance) - self.modelled(model, params))[:, None]

    def jacobian(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> _Jac:
        """Residuals (M, 1), ``u . (J_i - J_j)`` (M, 1, P) and, with an unknown bar, -1 for ``bar_length``."""
        T, J = parameter_jacobian(model, self.data.q, params)
        p = T[:, :3, 3]
        i, j = self.data.pairs.T
        diff = p[i] - p[j]
        dist = np.linalg.norm(diff, axis=1)
        if np.any(dist == 0):
            row = int(np.flatnonzero(dist == 0)[0])
            raise DataError(f"distance data: pair {row} joins two poses whose modelled tool points coincide")
        u = diff / dist[:, None]
        Jd = np.einsum("mi,mip->mp", u, J[i, :3] - J[j, :3])[:, None, :]
        Jn = np.full((len(dist), 1, 0 if self.data.length_known else 1), -1.0)
        return (self._measured(nuisance) - dist)[:, None], Jd, Jn


def _tangents(n: NDArray[np.float64]) -> NDArray[np.float64]:
    """Two unit vectors (2, 3) orthogonal to the unit vector ``n`` and to each other."""
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1)
    return np.stack([t1, np.cross(n, t1)])


def fit_plane(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Least-squares plane through points (N, 3): unit normal (3,) and offset d (m), ``n . p = d``.

    The normal is the right singular vector of the centred points with the smallest singular
    value, signed so that its largest component is positive (the same points give the same plane).
    """
    c = points.mean(axis=0)
    _, _, Vt = np.linalg.svd(points - c)
    n = Vt[-1]
    n = n if n[int(np.argmax(np.abs(n)))] > 0 else -n
    return n, float(n @ c)


@dataclass(frozen=True, eq=False, kw_only=True)
class PlaneModel:
    """Tool-point contacts with planes of unknown pose; residual (N, 1), m.

    Attributes
    ----------
    data : PlaneContacts
    normals0 : ndarray, shape (K, 3)
        The chart centre of each plane: its starting normal.
    tangents : ndarray, shape (K, 2, 3)
        The chart's fixed tangent directions.
    nuisance : tuple of Block
        One block ``plane_<name>`` per plane: ``_u``, ``_v`` (rad) and ``_d`` (m).
    """

    data: PlaneContacts
    normals0: NDArray[np.float64]
    tangents: NDArray[np.float64]
    nuisance: tuple[Block, ...] = ()
    kind: str = "plane"

    @property
    def dim(self) -> int:
        return 1

    @property
    def quantities(self) -> dict[str, slice]:
        return {"plane": slice(0, 1)}

    def __len__(self) -> int:
        return len(self.data)

    def size(self, model: RobotModel | Chain) -> float:
        return _rms_norm(forward_kinematics(model, self.data.q)[:, :3, 3])

    def planes(self, nuisance: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unit normals (K, 3) and offsets (K,), m, of the planes at nuisance values (3K,)."""
        v = np.asarray(nuisance, dtype=float).reshape(-1, 3)
        m = self.normals0 + v[:, 0, None] * self.tangents[:, 0] + v[:, 1, None] * self.tangents[:, 1]
        return m / np.linalg.norm(m, axis=1)[:, None], v[:, 2].copy()

    def residual(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> NDArray[np.float64]:
        """``d_k - n_k . p`` of every contact, shape (N, 1), m."""
        n, d = self.planes(nuisance)
        k = self.data.plane
        p = forward_kinematics(model, self.data.q, params)[:, :3, 3]
        return (d[k] - np.sum(n[k] * p, axis=1))[:, None]

    def jacobian(self, model: RobotModel | Chain, params: ArrayLike, nuisance: ArrayLike = ()) -> _Jac:
        """Residuals (N, 1), ``n . J_p`` (N, 1, P) and the plane columns (N, 1, 3K)."""
        v = np.asarray(nuisance, dtype=float).reshape(-1, 3)
        n, d = self.planes(nuisance)
        k = self.data.plane
        T, J = parameter_jacobian(model, self.data.q, params)
        p = T[:, :3, 3]
        r = d[k] - np.sum(n[k] * p, axis=1)
        Jp = np.einsum("ni,nip->np", n[k], J[:, :3])[:, None, :]
        s = np.sqrt(1.0 + v[:, 0] ** 2 + v[:, 1] ** 2)  # |n0 + u t1 + v t2|
        Jn = np.zeros((len(k), 1, 3 * len(v)))
        rows = np.arange(len(k))
        for c in range(2):  # dn/du = t1 / s - n u / s^2 (and v with t2)
            dn = self.tangents[k, c] / s[k, None] - n[k] * (v[k, c] / s[k] ** 2)[:, None]
            Jn[rows, 0, 3 * k + c] = np.sum(dn * p, axis=1)
        Jn[rows, 0, 3 * k + 2] = -1.0
        return r[:, None], Jp, Jn

    def describe_planes(self, nuisance: ArrayLike) -> list[dict[str, Any]]:
        """Each plane's name, unit normal and offset (m), for reports."""
        n, d = self.planes(nuisance)
        return [
            {"name": name, "normal": n[i].tolist(), "offset_m": float(d[i])} for i, name in enumerate(self.data.names)
        ]


MeasurementModel = PointModel | PoseModel | DistanceModel | PlaneModel
"""Any of the four measurement models."""


def _distance_model(model: RobotModel, data: DistanceData, params: ArrayLike | None) -> DistanceModel:
    _check_joints(model, data.q, "distance data")
    if data.length_known:
        return DistanceModel(data)
    bare = DistanceModel(data)
    start = float(np.mean(bare.modelled(model, params) - data.length))
    return DistanceModel(
        data,
        (
            Block(
                name="bar_length",
                names=("bar_length",),
                units=("m",),
                scales=np.array([LENGTH_SCALE]),
                nominal=np.array([start]),
                always=True,
            ),
        ),
    )


def _plane_model(model: RobotModel, data: PlaneContacts, params: ArrayLike | None) -> PlaneModel:
    _check_joints(model, data.q, "plane contacts")
    p = forward_kinematics(model, data.q, params)[:, :3, 3]
    normals, tangents, blocks = [], [], []
    for k, name in enumerate(data.names):
        pts = p[data.plane == k]
        if np.linalg.matrix_rank(pts - pts.mean(axis=0), tol=1e-9 * max(_rms_norm(pts), 1e-300)) < 2:
            raise DataError(f"plane contacts: the contacts of plane {name!r} lie on a line; they cannot define a plane")
        n, d = fit_plane(pts)
        normals.append(n)
        tangents.append(_tangents(n))
        names = tuple(f"plane_{name}_{c}" for c in ("u", "v", "d"))
        blocks.append(
            Block(
                name=f"plane_{name}",
                names=names,
                units=("rad", "rad", "m"),
                scales=np.array([ANGLE_SCALE, ANGLE_SCALE, LENGTH_SCALE]),
                nominal=np.array([0.0, 0.0, d]),
                always=True,
            )
        )
    return PlaneModel(data=data, normals0=np.array(normals), tangents=np.array(tangents), nuisance=tuple(blocks))


def measurement_model(
    model: RobotModel,
    data: Measurements | DistanceData | PlaneContacts | MeasurementModel,
    params: ArrayLike | None = None,
    *,
    use_orientation: bool | None = None,
    mask: tuple[bool, ...] | None = None,
) -> MeasurementModel:
    """The measurement model of a data set, with the closed-form start of its nuisance parameters.

    Parameters
    ----------
    model : RobotModel
        The nominal robot (the nuisance starting values are computed from it).
    data : Measurements, DistanceData, PlaneContacts, or a measurement model (returned as it is)
    params : array_like, shape (P,), optional
        Robot parameters for the starting values; default nominal.
    use_orientation : bool, optional
        For :class:`Measurements`: a pose model (position and orientation) instead of points;
        default when the data hold orientations.
    mask : tuple of 6 bool, optional
        For a pose model: the components measured (x, y, z, rx, ry, rz).

    Returns
    -------
    PointModel, PoseModel, DistanceModel or PlaneModel
    """
    if isinstance(data, (PointModel, PoseModel, DistanceModel, PlaneModel)):
        return data
    if isinstance(data, DistanceData):
        return _distance_model(model, data, params)
    if isinstance(data, PlaneContacts):
        return _plane_model(model, data, params)
    if not isinstance(data, Measurements):
        raise DataError(
            f"data= must be Measurements, DistanceData, PlaneContacts or a list of them, got {type(data).__name__}"
        )
    if use_orientation is None:
        use_orientation = data.orientation is not None or (mask is not None and any(mask[3:]))
    if mask is not None or use_orientation:
        return PoseModel(data, tuple(mask) if mask is not None else (True,) * 6)
    return PointModel(data)


@dataclass(frozen=True, kw_only=True)
class BlockStats:
    """Per-block statistics of a fit.

    Attributes
    ----------
    kind : str
        ``point``, ``pose``, ``distance`` or ``plane``.
    count : int
        Rows of the block (poses, pairs, contacts).
    rms : float
        RMS of the per-row residual norm at the solution (m; a pose block's position part).
    noise_sigmas : dict of str to float
        Per-component noise of each quantity of the block, SI.
    weight : float
        The block's relative weight (inverse variance) as given; 1 by default.
    residuals : ndarray, shape (count, dim)
        Measured minus modelled at the solution, SI.
    extra : dict
        Kind-specific results: the planes' normals and offsets, the bar length.
    """

    kind: str
    count: int
    rms: float
    noise_sigmas: Mapping[str, float]
    weight: float = 1.0
    residuals: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (SI units)."""
        return {
            "kind": self.kind,
            "count": self.count,
            "rms": self.rms,
            "noise_sigmas": dict(self.noise_sigmas),
            "weight": self.weight,
            **dict(self.extra),
        }
