r"""Joint torques along a trajectory: the measurement type ``torque`` (:class:`TorqueModel`) over
:class:`~robotcal.measure.TorqueData`, which identifies a robot's dynamic parameters.

The measured torques are linear in the dynamic parameters :math:`\pi` (the ``inertia`` and
``friction`` families of the robot's vector, :func:`robotcal.model.with_dynamics`, and a coupled
wrist's ``motor`` family, :func:`robotcal.model.with_motors`):
:math:`\tau = Y(q, \dot q, \ddot q)\, \pi` (:func:`robotcal.kinematics.torque_regressor`). The
residual is :math:`\tau_{meas} - Y \pi`, shape (N, n); the Jacobian in the dynamic columns is
:math:`Y` itself, so Gauss-Newton converges in one step and the shared solver's machinery is the
classical estimator:

* each joint's torque is its own measured quantity (``tau1`` .. ``taun``): ``identify`` estimates
  one noise scale per joint from its residuals and re-weights, the two-step weighted least squares
  of dynamic identification (ordinary least squares, then weights from the residual variances);
* the base parameters are the identifiability analysis's: a pivoted QR of the scaled, whitened
  regressor keeps the columns that add information, holds the others at nominal and reports the
  linear combination each base parameter estimates (``IdentifiabilityReport.combinations``), as
  for the kinematic base set;
* covariance and standard errors are the solver's.

The geometry (rows, gains, tool) also moves the torques, but this model's Jacobian columns for it
are zero unless the model is built with ``kinematic=True`` (central differences, one regressor per
parameter and side: costly). A fit of kinematic parameters should come from point data; the
torques are evaluated at whatever geometry the vector holds. Held-out rows are the last part of
the trajectory (a contiguous block), as neighbouring samples of a log are not independent.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.identification._protocol import Jacobians, MeasurementBase, rms_norm
from robotcal.identification._registry import MeasurementType, register_measurement
from robotcal.kinematics import Chain, compile_chain, torque_regressor
from robotcal.measure import TorqueData
from robotcal.model import FRICTION_FIELDS, INERTIA_FIELDS, RobotModel, inertial_parameters
from robotcal.params import Block

FD_STEP = 1e-7
"""Step of the central differences of ``kinematic=True``, SI (m, rad, 1)."""


def _dynamic_index(chain: Chain) -> tuple[NDArray[np.intp], bool]:
    """Positions of the dynamic parameters in the chain's vector (regressor order), and whether friction is there."""
    rows = range(1, len(chain.link_ends) + 1)
    at = {n: i for i, n in enumerate(chain.parameter_names)}
    inertia = [f"{f}{i}" for i in rows for f in INERTIA_FIELDS]
    friction = [f"{f}{i}" for i in rows for f in FRICTION_FIELDS]
    if not all(n in at for n in inertia):
        raise DataError(
            f"joint-torque data identify the dynamic parameters, but the vector of model {chain.name!r} has none: "
            "add them with robotcal.model.with_dynamics(model)"
        )
    has_friction = all(n in at for n in friction)
    if has_friction:  # then the families acting on the torques (a coupled motor's Iam, fvm, fcm), as the regressor
        friction += [chain.parameter_names[i] for t in chain.terms if t.family.torques for i in t.index]
    return np.array([at[n] for n in inertia + (friction if has_friction else [])], dtype=np.intp), has_friction


@dataclass(frozen=True, eq=False)
class TorqueModel(MeasurementBase):
    """Measured joint torques (N, n) of a trajectory; residual measured minus ``Y pi``, N m (or N).

    Attributes
    ----------
    data : TorqueData
    deadband : float
        Velocity below which the Coulomb column is 0 (rad/s or m/s; see
        :func:`~robotcal.kinematics.torque_regressor`).
    gravity : tuple of float, shape (3,)
        Gravitational acceleration in the chain's world frame, m/s^2.
    kinematic : bool
        Give the Jacobian's columns of the other robot parameters too, by central differences.
    revolute : tuple of bool, shape (n,)
        Which columns are revolute joints (torques in N m; else forces in N).
    """

    data: TorqueData
    _: KW_ONLY  # the rest by keyword: TorqueModel(data, kinematic=True)
    deadband: float = 0.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    kinematic: bool = False
    revolute: tuple[bool, ...] = ()
    kind: str = "torque"
    nuisance: tuple[Block, ...] = ()

    def __len__(self) -> int:
        return len(self.data)

    @property
    def q(self) -> NDArray[np.float64]:
        return self.data.q

    @property
    def dim(self) -> int:
        return self.data.n_joints

    @property
    def quantities(self) -> dict[str, slice]:
        """``tau1`` .. ``taun``: every joint its own noise scale (the two-step weights)."""
        return {f"tau{c + 1}": slice(c, c + 1) for c in range(self.dim)}

    @property
    def units(self) -> dict[str, str]:
        rev = self.revolute or (True,) * self.dim
        return {f"tau{c + 1}": "N m" if rev[c] else "N" for c in range(self.dim)}

    def size(self, model: RobotModel | Chain, whitener: NDArray[np.float64] | None = None) -> float:
        """Typical size of the measured torques: the RMS norm of the (whitened) rows, N m."""
        tau = self.data.tau
        return rms_norm(tau if whitener is None else tau @ whitener.T)

    def subset(self, rows: ArrayLike) -> TorqueModel:
        return TorqueModel(
            self.data.subset(rows),
            deadband=self.deadband,
            gravity=self.gravity,
            kinematic=self.kinematic,
            revolute=self.revolute,
        )

    def holdout_rows(self, rng: np.random.Generator, fraction: float) -> NDArray[np.intp]:
        """The last ``round(fraction * N)`` samples: a contiguous stretch of the trajectory (``rng`` unused)."""
        N = len(self)
        return np.arange(N - int(round(fraction * N)), N, dtype=np.intp)

    def fitted(self, result: Any) -> tuple[TorqueModel, NDArray[np.float64]]:
        return self, np.zeros(0)

    def regressor(self, model: RobotModel | Chain, params: ArrayLike | None = None) -> NDArray[np.float64]:
        """``Y`` (N, n, K) of the data at the geometry of ``params`` (K: the dynamic parameters the vector holds)."""
        chain = model if isinstance(model, Chain) else compile_chain(model)
        _, friction = _dynamic_index(chain)
        d = self.data
        return torque_regressor(
            chain, d.q, d.qd, d.qdd, params, gravity=self.gravity, friction=friction, deadband=self.deadband
        )

    def _modelled(self, chain: Chain, phi: NDArray[np.float64]) -> NDArray[np.float64]:
        idx, _ = _dynamic_index(chain)
        return np.einsum("nck,k->nc", self.regressor(chain, phi), phi[idx])

    def residual(self, model: RobotModel | Chain, params: ArrayLike | None, nuisance: ArrayLike = ()) -> NDArray:
        """Measured minus modelled torques, shape (N, n), N m (or N)."""
        chain, phi = _vector(model, params)
        return self.data.tau - self._modelled(chain, phi)

    def jacobian(self, model: RobotModel | Chain, params: ArrayLike | None, nuisance: ArrayLike = ()) -> Jacobians:
        """Residuals (N, n), ``d tau / d params`` (N, n, S): Y in the dynamic columns (the others zero, or central
        differences with ``kinematic``), and an empty nuisance part."""
        chain, phi = _vector(model, params)
        idx, _ = _dynamic_index(chain)
        Y = self.regressor(chain, phi)
        J = np.zeros(Y.shape[:2] + (chain.n_params,))
        J[:, :, idx] = Y
        tau = np.einsum("nck,k->nc", Y, phi[idx])
        if self.kinematic:
            h = FD_STEP
            for i in sorted(set(range(chain.n_params)) - set(idx.tolist())):
                up, down = phi.copy(), phi.copy()
                up[i] += h
                down[i] -= h
                J[:, :, i] = (self._modelled(chain, up) - self._modelled(chain, down)) / (2 * h)
        return self.data.tau - tau, J, np.zeros((len(self), self.dim, 0))

    def check(self, model: RobotModel | Chain) -> NDArray[np.float64]:
        """Measured minus modelled torques of a robot: its dynamic families' values, else its inertials (N, n)."""
        if isinstance(model, RobotModel) and not any(f.kind == "inertia" for f in model.families):
            d = self.data
            pi = inertial_parameters(model, friction=False)
            Y = torque_regressor(model, d.q, d.qd, d.qdd, gravity=self.gravity, friction=False)
            return d.tau - np.einsum("nck,k->nc", Y, pi)
        return self.residual(model, None)


def _vector(model: RobotModel | Chain, params: ArrayLike | None) -> tuple[Chain, NDArray[np.float64]]:
    chain = model if isinstance(model, Chain) else compile_chain(model)
    phi = chain.parameters if params is None else np.asarray(params, dtype=float)
    return chain, phi


def torque_model(
    model: RobotModel,
    data: TorqueData,
    params: ArrayLike | None = None,
    *,
    checked: bool = True,
    deadband: float | None = None,
    **_: Any,
) -> TorqueModel:
    """The joint-torque model of ``data`` on ``model`` (which must hold the dynamic parameters,
    :func:`~robotcal.model.with_dynamics`), after the checks of the data against it."""
    if checked:
        _dynamic_index(compile_chain(model))
        if data.n_joints != model.n_joints:
            raise DataError(
                f"torque data have {data.n_joints} joint columns, model {model.name!r} has {model.n_joints} joints"
            )
        if data.joint_names and data.joint_names != model.joint_names:
            raise DataError(
                f"torque data columns are joints {list(data.joint_names)}, model {model.name!r} has "
                f"{list(model.joint_names)} (in this order)"
            )
    band = 0.0 if deadband is None else float(deadband)
    if not (np.isfinite(band) and band >= 0):
        raise DataError(f"deadband= must be a finite non-negative velocity, got {deadband!r}")
    return TorqueModel(data, deadband=band, revolute=tuple(j.revolute for j in model.independent_joints))


TORQUE = register_measurement(
    MeasurementType(
        kind="torque",
        data_type=TorqueData,
        build=torque_model,
        label="joint torque",
        row="samples",
        error="torque error [N m]",
    )
)
