r"""Joint-torque logs: the record of a trajectory's joint states and torques, and the drive that logged it.

A :class:`TorqueLog` holds, per sample, the time, the joint positions, velocities and accelerations
and the joint torques, SI, in the model's joint order and zero. It is what dynamic identification
reads: from the simulator (:func:`robotcal.simulation.simulate_torques`), from a CSV log
(:func:`robotcal.io.read_torque_log`), then filtered and differentiated
(:func:`robotcal.measure.filter_log`).

A :class:`Drive` is how a real log differs from the joints, and converts between the two:

.. math::

    \theta = K (q + o), \qquad K = \mathrm{diag}(r)\, C, \qquad
    \tau = K^T \tau_m, \qquad \tau_m = s \odot k \odot e,

with motor positions :math:`\theta` (motor-side encoders), joint positions q (model zero), the log's
joint zero offsets o (a joint reads q + o in the log), reduction ratios r (motor turns per joint turn,
negative when the motor turns the other way, e.g. -48), the coupling matrix C (a coupled wrist: one
motor drives two joints; identity otherwise), joint torques :math:`\tau`, motor torques
:math:`\tau_m` (power is conserved through the transmission: :math:`\tau^T \dot q = \tau_m^T \dot\theta`),
logged efforts e (currents, A, or torques), drive gains k (N m per A at the motor; 1 for torques)
and sign flips s (+-1: some controllers log some efforts with the sign flipped).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.measure._torques import TorqueData


def _read_only(a: ArrayLike | None, name: str, shape: tuple[int, ...], nan: bool = False) -> NDArray[np.float64] | None:
    if a is None:
        return None
    arr = np.array(a, dtype=float)
    if arr.shape != shape:
        raise DataError(f"torque log: {name} has shape {arr.shape}, expected {shape}")
    bad = ~np.isfinite(arr) & ~(np.isnan(arr) if nan else False)
    if bad.any():
        raise DataError(f"torque log: {name} has a non-finite value in row {int(np.argwhere(bad)[0][0])}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class TorqueLog:
    """Joint states and torques along a trajectory, SI, in the model's joint order and zero.

    Attributes
    ----------
    time : ndarray, shape (N,)
        s, increasing.
    q : ndarray, shape (N, n)
        Joint positions, rad (m for prismatic joints).
    tau : ndarray, shape (N, n)
        Joint torques, N m (N); NaN in the column of a joint that was not logged (``excluded``).
    joint_names : tuple of str, length n
    qd, qdd : ndarray, shape (N, n), optional
        Velocities (rad/s) and accelerations (rad/s^2): exact from the simulator, or from
        :func:`filter_log`; None for a raw log.
    excluded : tuple of str
        Joints whose torques were not logged (their ``tau`` column is NaN).
    meta : dict
        Where the log came from and what was done to it (drive, filter, trimming), JSON-serialisable.
    """

    time: NDArray[np.float64]
    q: NDArray[np.float64]
    tau: NDArray[np.float64]
    joint_names: tuple[str, ...]
    _: KW_ONLY
    qd: NDArray[np.float64] | None = None
    qdd: NDArray[np.float64] | None = None
    excluded: tuple[str, ...] = ()
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2 or q.shape[1] != len(self.joint_names):
            raise DataError(f"torque log: q has shape {q.shape}, expected (N, {len(self.joint_names)}) (one per joint)")
        shape = q.shape
        object.__setattr__(self, "time", _read_only(self.time, "time", shape[:1]))
        for name in ("q", "qd", "qdd"):
            object.__setattr__(self, name, _read_only(getattr(self, name), name, shape))
        object.__setattr__(self, "tau", _read_only(self.tau, "tau", shape, nan=True))
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        object.__setattr__(self, "excluded", tuple(self.excluded))
        unknown = [j for j in self.excluded if j not in self.joint_names]
        if unknown:
            raise DataError(f"torque log: excluded joint {unknown[0]!r} is not one of {list(self.joint_names)}")
        logged = [j for j, name in enumerate(self.joint_names) if name not in self.excluded]
        bad = np.isnan(self.tau[:, logged])
        if bad.any():
            r, c = (int(v) for v in np.argwhere(bad)[0])
            name = self.joint_names[logged[c]]
            raise DataError(f"torque log: tau of joint {name!r} is NaN in row {r}; only excluded joints may be NaN")
        if len(self.time) > 1 and np.any(np.diff(self.time) <= 0):
            k = int(np.flatnonzero(np.diff(self.time) <= 0)[0]) + 1
            raise DataError(
                f"torque log: time is not increasing at row {k} ({self.time[k - 1]!r} then {self.time[k]!r})"
            )

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def take(self, index: ArrayLike, **meta: Any) -> TorqueLog:
        """The samples ``index`` (increasing), ``meta`` added to the log's."""
        i = np.asarray(index)
        pick = lambda a: None if a is None else a[i]  # noqa: E731
        return TorqueLog(
            self.time[i],
            self.q[i],
            self.tau[i],
            self.joint_names,
            qd=pick(self.qd),
            qdd=pick(self.qdd),
            excluded=self.excluded,
            meta={**self.meta, **meta},
        )

    def to_data(self) -> TorqueData:
        """The log as :class:`TorqueData` for the torque model: time, q, qd, qdd, tau, joints and meta.

        Raises
        ------
        DataError
            For a log without ``qd``/``qdd`` (a raw log: filter it with :func:`filter_log` first), or one
            with excluded joints (the torque model needs every joint's torque), naming the joints.
        """
        if self.qd is None or self.qdd is None:
            raise DataError("torque log: no velocities and accelerations; filter it first (filter_log)")
        if self.excluded:
            raise DataError(
                f"torque log: joint(s) {list(self.excluded)} were not logged (excluded); "
                "the torque model needs every joint's torque"
            )
        return TorqueData(
            self.q, self.qd, self.qdd, self.tau, time=self.time, joint_names=self.joint_names, meta=dict(self.meta)
        )


def _vector(value: ArrayLike | None, name: str, n: int, default: float) -> NDArray[np.float64]:
    if value is None:
        return np.full(n, default)
    v = np.asarray(value, dtype=float)
    if v.size == 1:
        v = np.full(n, float(v.reshape(-1)[0]))
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise DataError(f"{name}= needs 1 or {n} finite values (one per joint), got {value!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class Drive:
    """How a log's positions and efforts relate to the joints (see the module's formulas).

    Attributes
    ----------
    joint_names : tuple of str
        The joints, in the model's order; the log's columns follow it.
    ratios : ndarray, shape (n,)
        r, motor turns per joint turn; 1 for joint-side encoders. None given: 1.
    coupling : ndarray, shape (n, n)
        C; identity when no motor drives two joints.
    gains : ndarray, shape (n,) or None
        k, N m per A at the motor, for logs of currents; None for logs of torques.
    signs : ndarray, shape (n,)
        s, +1 or -1 per logged effort.
    offsets : ndarray, shape (n,)
        o, rad (or m): the log's reading of a joint at the model's zero.
    """

    joint_names: tuple[str, ...]
    ratios: NDArray[np.float64]
    coupling: NDArray[np.float64]
    gains: NDArray[np.float64] | None
    signs: NDArray[np.float64]
    offsets: NDArray[np.float64]

    @classmethod
    def of(
        cls,
        joint_names: Sequence[str],
        *,
        ratios: ArrayLike | None = None,
        coupling: ArrayLike | None = None,
        gains: ArrayLike | None = None,
        signs: ArrayLike | None = None,
        offsets: ArrayLike | None = None,
    ) -> Drive:
        """The drive of ``joint_names``, each option per joint (or one value for all); checked."""
        names = tuple(joint_names)
        n = len(names)
        r = _vector(ratios, "ratios", n, 1.0)
        s = _vector(signs, "signs", n, 1.0)
        k = None if gains is None else _vector(gains, "gains", n, 1.0)
        for what, v in (("ratios", r), ("gains", k)):
            if v is not None and np.any(v == 0):
                raise DataError(f"{what}= of joint {names[int(np.flatnonzero(v == 0)[0])]!r} is 0")
        if np.any(np.abs(s) != 1):
            raise DataError(
                f"signs= must be +1 or -1, got {signs!r} for joint {names[int(np.flatnonzero(np.abs(s) != 1)[0])]!r}"
            )
        C = np.eye(n) if coupling is None else np.asarray(coupling, dtype=float)
        if C.shape != (n, n) or not np.all(np.isfinite(C)):
            raise DataError(f"coupling= must be a finite {n}x{n} matrix (motors by joints), got shape {C.shape}")
        if np.linalg.cond(C) > 1e12:
            raise DataError("coupling= is singular: some joint's motion cannot be told from the motors'")
        return cls(
            joint_names=names, ratios=r, coupling=C, gains=k, signs=s, offsets=_vector(offsets, "offsets", n, 0.0)
        )

    @property
    def transmission(self) -> NDArray[np.float64]:
        """K = diag(r) C, (n, n): motor positions per joint position."""
        return self.ratios[:, None] * self.coupling

    def to_log(
        self, q: NDArray[np.float64], tau: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Motor positions theta (N, n) and logged efforts e (N, n) of joint positions and torques."""
        theta = (q + self.offsets) @ self.transmission.T
        return theta, self.signs * self.motor_torques(tau) / (1.0 if self.gains is None else self.gains)

    def motor_torques(self, tau: ArrayLike) -> NDArray[np.float64]:
        """The motor torques :math:`\\tau_m = K^{-T} \\tau` (N, n), N m at the motors, of joint torques (N, n).

        What a log of currents measures (its efforts times gains and signs); with a coupling, a joint's
        torque is a sum of several motors' (``tau5 = r5 tau_m5 + r6 C65 tau_m6``), and its errors too.
        """
        return np.asarray(np.linalg.solve(self.transmission.T, np.asarray(tau, dtype=float).T).T)

    def from_log(
        self, theta: NDArray[np.float64], effort: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint positions q (N, n), model zero, and joint torques (N, n) of a log's positions and efforts.

        An effort that is NaN (not logged) makes NaN the torques of the joints its motor drives, only those.
        """
        K = self.transmission
        q = np.linalg.solve(K, theta.T).T - self.offsets
        tau_m = self.signs * effort * (1.0 if self.gains is None else self.gains)
        missing = np.isnan(tau_m)
        tau = np.where(missing, 0.0, tau_m) @ K
        tau[(missing.astype(float) @ (K != 0).astype(float)) > 0] = np.nan
        return q, tau

    def to_dict(self) -> dict[str, Any]:
        return {
            "ratios": self.ratios.tolist(),
            "coupling": self.coupling.tolist(),
            "gains_nm_per_a": None if self.gains is None else self.gains.tolist(),
            "signs": self.signs.tolist(),
            "offsets": self.offsets.tolist(),
        }
