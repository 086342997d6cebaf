r"""The dynamic parameters of a robot: each link's standard inertial parameters and each joint's friction.

The joint torques of a rigid serial arm are linear in these (the regressor,
:func:`robotcal.kinematics.torque_regressor`). Per chain row i (1-based, as ``theta{i}``):

* the link's **standard inertial parameters**, about the origin of its link frame and along its
  axes: mass ``m{i}`` (kg), first moments ``mx{i}, my{i}, mz{i}`` (:math:`m c`, kg m) and the
  inertia tensor about the link frame's origin ``Ixx{i}, Ixy{i}, Ixz{i}, Iyy{i}, Iyz{i}, Izz{i}``
  (kg m^2, :math:`I_O = I_c + m (|c|^2 E - c c^T)`, the tensor's entries: ``Ixy`` is
  :math:`-\int x y\, dm`, as in URDF and MuJoCo);
* the joint's **friction and drive**: viscous ``fv{i}`` (N m s/rad or N s/m), Coulomb ``fc{i}``
  (N m or N), a constant offset ``fo{i}`` (N m or N) and the reflected rotor inertia (armature)
  ``Ia{i}`` (kg m^2 or kg): :math:`\tau_{f,i} = f_{v,i} \dot q_i + f_{c,i}\, \mathrm{sign}(\dot q_i)
  + f_{o,i} + I_{a,i} \ddot q_i`.

Two parameter families put them into the robot's vector (:mod:`robotcal.model._families`):
:class:`Inertia` (``kind = "inertia"``) and :class:`Friction` (``kind = "friction"``), added by
:func:`with_dynamics`. They move no motion (their kinematic Jacobian columns are zero). The inertia
family's nominal values are the links' inertials (a link without one starts at zero); folding
(:meth:`RobotModel.with_parameters <robotcal.model.RobotModel.with_parameters>`) writes them back
into each link's :class:`~robotcal.model.Inertial` (mass, centre of mass, inertia about it), so
YAML, URDF and MJCF files carry them. A link whose values are not a rigid body's (a mass that is not
positive, an inertia that is not positive definite or breaks the triangle inequality: an
unconstrained fit can give them) has no valid inertial: its values stay in the family
(``values``, written to YAML) and its inertial is None. The friction
family's values live in the family (YAML ``families:``); the MJCF writer maps ``fv``, ``fc`` and
``Ia`` to MuJoCo's joint ``damping``, ``frictionloss`` and ``armature``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robotcal.core import ModelError
from robotcal.model._families import Family, Folding, Param, register_family

RobotModel = Any
"""A :class:`robotcal.model._robot.RobotModel` (it imports :mod:`robotcal.model._families`)."""

INERTIA_FIELDS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
"""The 10 standard inertial parameters of a link, in the vector's order."""
FRICTION_FIELDS = ("fv", "fc", "fo", "Ia")
"""The 4 friction and drive parameters of a joint, in the vector's order."""

MASS_SCALE = 1.0
"""Nominal uncertainty of a link mass, kg (the identification problem's scaling)."""
MOMENT_SCALE = 0.1
"""Nominal uncertainty of a first moment, kg m."""
INERTIA_SCALE = 0.01
"""Nominal uncertainty of a link inertia about its frame's origin, kg m^2."""
FRICTION_SCALE = 0.1
"""Nominal uncertainty of a friction coefficient or offset, N m s/rad, N m (N s/m, N)."""
ARMATURE_SCALE = 0.01
"""Nominal uncertainty of a reflected rotor inertia, kg m^2 (kg)."""

_SCALES = (MASS_SCALE,) + (MOMENT_SCALE,) * 3 + (INERTIA_SCALE,) * 6
_UNITS = ("kg",) + ("kg m",) * 3 + ("kg m^2",) * 6


@dataclass(frozen=True)
class Inertial:
    """Mass properties of one link, expressed in that link's frame.

    Attributes
    ----------
    mass : float
        Mass in kg.
    com : tuple of float, shape (3,)
        Centre of mass in the link frame, m.
    inertia : tuple of float, shape (6,)
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the centre of mass, link-frame axes, kg m^2.
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "com", tuple(float(v) for v in self.com))
        object.__setattr__(self, "inertia", tuple(float(v) for v in self.inertia))
        if len(self.com) != 3 or len(self.inertia) != 6:
            raise ModelError("inertial: com needs 3 values and inertia 6 (ixx, iyy, izz, ixy, ixz, iyz)")


def _inertia_matrix(i: Sequence[float]) -> NDArray[np.float64]:
    ixx, iyy, izz, ixy, ixz, iyz = i
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def inertia_problem(mass: float, inertia: Sequence[float]) -> str | None:
    """What is physically wrong with a body's mass properties, or None.

    Parameters
    ----------
    mass : float
        kg; 0 (a massless link) is accepted.
    inertia : sequence of float, shape (6,)
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the centre of mass, kg m^2.

    Notes
    -----
    A rigid body's inertia matrix is positive definite and its principal moments satisfy the
    triangle inequality (A + B >= C for every ordering): MuJoCo refuses anything else.
    """
    vals = (mass, *inertia)
    if not all(math.isfinite(v) for v in vals):
        return "mass or inertia is not finite"
    if mass < 0:
        return f"mass {mass:g} kg is negative"
    if mass == 0:
        return None
    e = np.linalg.eigvalsh(_inertia_matrix(inertia))
    if e[0] <= 0:
        return f"inertia matrix is not positive definite (principal moments {', '.join(f'{v:.4g}' for v in e)} kg m^2)"
    if e[0] + e[1] < e[2] * (1 - 1e-12):
        return (
            f"principal moments {e[0]:.4g}, {e[1]:.4g}, {e[2]:.4g} kg m^2 violate the triangle inequality "
            f"({e[0]:.4g} + {e[1]:.4g} < {e[2]:.4g})"
        )
    return None


def standard_parameters(mass: float, com: Any, inertia: Any) -> NDArray[np.float64]:
    """The 10 standard parameters (:data:`INERTIA_FIELDS`) of mass properties about the centre of mass.

    Parameters
    ----------
    mass : float
        kg.
    com : array_like, shape (3,)
        Centre of mass in the link frame, m.
    inertia : array_like, shape (6,)
        ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the centre of mass, link-frame axes, kg m^2.

    Returns
    -------
    ndarray, shape (10,)
        ``m, m cx, m cy, m cz`` and the inertia about the link frame's origin
        ``Ixx, Ixy, Ixz, Iyy, Iyz, Izz`` (parallel-axis theorem).
    """
    c = np.asarray(com, dtype=float)
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    Ic = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    IO = Ic + mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
    return np.array([mass, *(mass * c), IO[0, 0], IO[0, 1], IO[0, 2], IO[1, 1], IO[1, 2], IO[2, 2]])


def mass_properties(phi: Any) -> tuple[float, tuple[float, ...], tuple[float, ...]] | None:
    """Mass, centre of mass (3,) and inertia about it (6,) of 10 standard parameters; None when the mass is not positive.

    The inverse of :func:`standard_parameters`; no check that the result is physical (see
    :func:`~robotcal.model.inertia_problem`).
    """
    p = np.asarray(phi, dtype=float)
    m = float(p[0])
    if not (np.isfinite(m) and m > 0):
        return None
    c = p[1:4] / m
    IO = np.array([[p[4], p[5], p[6]], [p[5], p[7], p[8]], [p[6], p[8], p[9]]])
    Ic = IO - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
    return m, tuple(c.tolist()), (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2])


def _revolute(model: RobotModel, i: int) -> bool:
    return bool(model.joints[i].revolute)


@register_family
class Inertia(Family):
    """The links' standard inertial parameters ``m{i}, mx{i}, ..., Izz{i}`` (see the module docstring)."""

    kind, group = "inertia", "inertia"
    in_all = False  # asked for by name: a kinematic calibration's ``all`` does not take them
    toleranced = False
    patterns = tuple(f"{f}{{i}}" for f in INERTIA_FIELDS)

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        values = dict(self.values)
        out = []
        for i, j in enumerate(model.joints):
            x = j.inertial
            own = np.zeros(10) if x is None else standard_parameters(x.mass, x.com, x.inertia)
            for k, f in enumerate(INERTIA_FIELDS):
                name = f"{f}{i + 1}"
                out.append(
                    Param(
                        name=name,
                        unit=_UNITS[k],
                        scale=_SCALES[k],
                        nominal=values.get(name, float(own[k])),
                        joint=i,
                        field=f,
                    )
                )
        return tuple(out)

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        """Each link's values into its inertial; a link whose values are no rigid body's (a mass that is not
        positive, an inertia about the centre that is not positive definite or breaks the triangle
        inequality, :func:`inertia_problem`) keeps them in the family, without an inertial."""
        kept: dict[str, float] = {}
        for i in range(len(model.joints)):
            phi = values[10 * i : 10 * i + 10]
            props = mass_properties(phi)
            if props is not None and inertia_problem(props[0], props[2]) is not None:
                props = None  # not a rigid body's: a model holds no invalid inertial
            into.joints[i]["inertial"] = None if props is None else Inertial(props[0], props[1], props[2])  # type: ignore[arg-type]
            if props is None:
                kept |= {f"{f}{i + 1}": float(v) for f, v in zip(INERTIA_FIELDS, phi)}
        into.families[self.kind] = self.with_values(kept)


@register_family
class Friction(Family):
    """The joints' friction and drive parameters ``fv{i}, fc{i}, fo{i}, Ia{i}`` (see the module docstring)."""

    kind, group = "friction", "friction"
    in_all = False
    toleranced = False
    patterns = tuple(f"{f}{{i}}" for f in FRICTION_FIELDS)

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        out = []
        for i in range(len(model.joints)):
            rev = _revolute(model, i)
            units = (
                "N m s/rad" if rev else "N s/m",
                "N m" if rev else "N",
                "N m" if rev else "N",
                "kg m^2" if rev else "kg",
            )
            scales = (FRICTION_SCALE,) * 3 + (ARMATURE_SCALE,)
            for f, u, s in zip(FRICTION_FIELDS, units, scales):
                name = f"{f}{i + 1}"
                out.append(Param(name=name, unit=u, scale=s, nominal=self.value(name), joint=i, field=f))
        return tuple(out)


MOTOR_FIELDS = ("Iam", "fvm", "fcm")
"""The 3 parameters of a coupled motor (rotor inertia, viscous, Coulomb friction at its speed), in the vector's order."""


def coupled_motors(coupling: Any) -> tuple[int, ...]:
    """The motors (0-based rows of the coupling matrix C, motors by joints) that drive more than one joint."""
    C = np.asarray(coupling, dtype=float)
    return tuple(int(m) for m in np.flatnonzero(np.count_nonzero(C, axis=1) > 1)) if C.ndim == 2 else ()


def turns_with_motor(coupling: Any, qd: Any, deadband: float = 0.0) -> dict[int, dict[int, float]]:
    r"""Per coupled motor m and joint j it drives, the share of samples in which j turns *with* the motor.

    Joint j turns with motor m when its share of the motor's speed, :math:`C_{mj} \dot q_j`, has the sign
    of the motor's speed :math:`(C \dot q)_m`. A coupled wrist's friction at a joint's own speed and the
    motor's (``fc5`` and ``fcm6``) are told apart by the samples where they differ: the fraction of those
    in a fit against the part it is compared on says whether that comparison extrapolates the split.

    Parameters
    ----------
    coupling : array_like, shape (n, n)
        C, motors by joints (:attr:`robotcal.measure.Drive.coupling`).
    qd : array_like, shape (N, n)
        Joint velocities, rad/s (m/s).
    deadband : float
        Samples where the motor or the joint is slower than this (rad/s) are not counted.

    Returns
    -------
    dict
        ``{m: {j: share}}``, 0-based motors (:func:`coupled_motors`) and joints, shares in [0, 1];
        NaN for a joint that never moved with the motor outside the dead band.
    """
    C, v = np.asarray(coupling, dtype=float), np.asarray(qd, dtype=float)
    out: dict[int, dict[int, float]] = {}
    for m in coupled_motors(C):
        vm = v @ C[m]
        out[m] = {}
        for j in np.flatnonzero(C[m]):
            part = C[m, j] * v[:, j]
            moving = (np.abs(vm) > deadband) & (np.abs(v[:, j]) > deadband)
            n = int(moving.sum())
            out[m][int(j)] = float(np.mean(np.sign(part[moving]) == np.sign(vm[moving]))) if n else float("nan")
    return out


@register_family
@dataclass(frozen=True)
class Motors(Family):
    r"""A coupled wrist's motors: rotor inertia ``Iam{m}``, viscous ``fvm{m}`` and Coulomb ``fcm{m}`` friction.

    Motor m (1-based, a row of the drive's coupling matrix C, motors by joints, :class:`robotcal.measure.Drive`)
    turns at :math:`\dot q_m = (C \dot q)_m` (joint-side units: its speed divided by its ratio), and its
    torque :math:`I_{a,m} (C \ddot q)_m + f_{v,m} \dot q_m + f_{c,m} \mathrm{sign}(\dot q_m)` reaches the
    joints through :math:`C^T`: joint j gets :math:`C_{mj}` times it. Only motors that drive more than
    one joint have parameters (a motor of one joint is that joint's ``Ia``, ``fv``, ``fc``). The values
    are joint-side (reflected through the ratio: :math:`r^2` times the rotor's inertia and viscous
    friction, :math:`|r|` times its Coulomb friction); the joints' own friction family keeps what acts at
    each joint's own speed, so ``fv5`` of a wrist whose motor 6 turns with joints 5 and 6 no longer holds
    motor 6's share (``fv5 + C_65^2 fvm6`` is the whole viscous term at joint 5's own speed).

    Attributes
    ----------
    coupling : tuple of tuple of float, shape (n, n)
        C, motors by joints (the model's independent joints), as ``Drive.coupling``.
    """

    kind, group = "motor", "motor"
    in_all = False
    torques = True
    toleranced = False
    patterns = tuple(f"{f}{{i}}" for f in MOTOR_FIELDS)

    coupling: tuple[tuple[float, ...], ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        C = np.array(self.coupling, dtype=float)
        C = C.reshape(0, 0) if C.size == 0 else C  # () until from_doc gives the file's
        if C.ndim != 2 or C.shape[0] != C.shape[1] or not np.all(np.isfinite(C)):
            raise ModelError(
                f"motor family: coupling= must be a finite square matrix (motors by joints), got {C.shape}"
            )
        object.__setattr__(self, "coupling", tuple(tuple(float(v) for v in row) for row in C))

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        n = model.n_joints
        if len(self.coupling) != n:
            raise ModelError(
                f"model {model.name!r}: motor family's coupling is {len(self.coupling)}x{len(self.coupling)}, "
                f"the model has {n} joints"
            )
        rev = [bool(j.revolute) for j in model.independent_joints]
        out = []
        for m in coupled_motors(self.coupling):
            r = all(rev[j] for j in np.flatnonzero(self.coupling[m]))
            units = ("kg m^2", "N m s/rad", "N m") if r else ("kg", "N s/m", "N")
            for f, u, sc in zip(MOTOR_FIELDS, units, (ARMATURE_SCALE, FRICTION_SCALE, FRICTION_SCALE)):
                name = f"{f}{m + 1}"
                out.append(Param(name=name, unit=u, scale=sc, nominal=self.value(name), joint=None, field=f))
        return tuple(out)

    def torque_columns(self, qd: NDArray[np.float64], qdd: NDArray[np.float64], deadband: float) -> NDArray[np.float64]:
        """Per coupled motor, its 3 columns (N, n, 3 per motor): :math:`C_m^T` times the motor's acceleration,
        speed and sign of speed (0 within ``deadband``, rad/s), all joint-side (see the class)."""
        C = np.array(self.coupling)
        motors = coupled_motors(C)
        out = np.zeros(qd.shape + (3 * len(motors),))
        for k, m in enumerate(motors):
            v, a = qd @ C[m], qdd @ C[m]
            for j, x in enumerate((a, v, np.where(np.abs(v) > deadband, np.sign(v), 0.0))):
                out[:, :, 3 * k + j] = x[:, None] * C[m][None, :]
        return out

    def to_doc(self) -> dict[str, Any]:
        return {"family": self.kind, "coupling": [list(r) for r in self.coupling], **super().to_doc()}

    @classmethod
    def from_doc(cls, doc: Mapping[str, Any], where: str) -> Family:
        """The family of ``{family: motor, coupling: [[...], ...], values: {...}}``; :class:`ModelError` naming ``where``."""
        base = super().from_doc({k: v for k, v in doc.items() if k != "coupling"}, where)
        try:
            return cls(
                values=base.values, coupling=tuple(tuple(float(v) for v in r) for r in doc.get("coupling") or ())
            )
        except (TypeError, ValueError, ModelError) as e:
            raise ModelError(f"{where}: coupling: expected a square matrix, motors by joints ({e})") from None


def with_motors(model: RobotModel, coupling: Any, values: Mapping[str, float] | None = None) -> RobotModel:
    """``model`` with the :class:`Motors` family of ``coupling`` (C, motors by joints), when a motor drives
    more than one joint; else ``model`` itself (no motor family, the same vector). A family present is kept."""
    if not coupled_motors(coupling) or any(f.kind == "motor" for f in model.families):
        return model
    return model.with_family(
        Motors(values=tuple((values or {}).items()), coupling=tuple(map(tuple, np.asarray(coupling, dtype=float))))
    )


def torque_families(model: RobotModel) -> tuple[Family, ...]:
    """The families of ``model`` that act on the joint torques (:attr:`Family.torques`), in the vector's order."""
    return tuple(f for f in model.families if f.torques)


def with_dynamics(model: RobotModel, *, friction: bool = True, values: Mapping[str, float] | None = None) -> RobotModel:
    """``model`` with its dynamic parameters in its vector: the :class:`Inertia` family, and :class:`Friction`.

    Parameters
    ----------
    model : RobotModel
    friction : bool
        Add the friction and drive family too (``fv, fc, fo, Ia`` per joint).
    values : mapping of str to float, optional
        Nominal friction values by name (``fv1``: SI); default 0.

    Returns
    -------
    RobotModel
        A family already present is kept as it is.

    Raises
    ------
    ModelError
        For ``values`` naming no friction parameter.
    """
    kinds = {f.kind for f in model.families}
    out = model if "inertia" in kinds else model.with_family(Inertia())
    if friction and "friction" not in kinds:
        names = {f"{f}{i + 1}" for i in range(len(model.joints)) for f in FRICTION_FIELDS}
        bad = sorted(set(values or {}) - names)
        if bad:
            raise ModelError(f"model {model.name!r}: values= names no friction parameter: {', '.join(bad)}")
        out = out.with_family(Friction(values=tuple((values or {}).items())))
    return out


def dynamic_names(model: RobotModel, friction: bool = True) -> tuple[str, ...]:
    """Names of the dynamic parameters, the regressor's columns: every link's 10, then every joint's 4.

    Returns
    -------
    tuple of str, shape (10 rows,) or (14 rows + 3 per coupled motor,)
        ``m1, mx1, ..., Izz1, m2, ..., fv1, fc1, fo1, Ia1, fv2, ...``, then with ``friction`` the
        parameters of the families acting on the torques (a coupled wrist's ``Iam6, fvm6, fcm6``).
    """
    rows = range(1, len(model.joints) + 1)
    names = [f"{f}{i}" for i in rows for f in INERTIA_FIELDS]
    if friction:
        names += [f"{f}{i}" for i in rows for f in FRICTION_FIELDS]
        names += [p.name for f in torque_families(model) for p in f.params(model)]
    return tuple(names)


def inertial_parameters(model: RobotModel, friction: bool = True) -> NDArray[np.float64]:
    """The dynamic parameter vector of ``model`` in the order of :func:`dynamic_names`, SI.

    The values of its ``inertia`` and ``friction`` families when it has them; else from the links'
    inertials (:func:`standard_parameters`) and zero friction.

    Raises
    ------
    ModelError
        When a link has no inertial and the model has no inertia family to give its values
        (the message names the joint and the link).
    """
    kinds = {f.kind: f for f in model.families}
    inertia = kinds.get("inertia") or Inertia()
    if "inertia" not in kinds:
        absent = [f"{j.name!r}" + (f" (link {j.link!r})" if j.link else "") for j in model.joints if j.inertial is None]
        if absent:
            raise ModelError(
                f"model {model.name!r}: joint(s) {', '.join(absent[:10])} have no inertial: their link's mass "
                "properties are unknown (give them in the description, or identify them: with_dynamics(model))"
            )
    out = [p.nominal for p in inertia.params(model)]
    if friction:
        out += [p.nominal for p in (kinds.get("friction") or Friction()).params(model)]
        out += [p.nominal for f in torque_families(model) for p in f.params(model)]
    return np.array(out, dtype=float)


def joint_friction(model: RobotModel) -> NDArray[np.float64] | None:
    """Per chain row, ``fv, fc, fo, Ia`` (rows, 4), SI, of the model's friction family; None without one."""
    fam = next((f for f in model.families if f.kind == "friction"), None)
    if fam is None:
        return None
    return np.array([p.nominal for p in fam.params(model)], dtype=float).reshape(len(model.joints), 4)


def pseudo_inertia(phi: Any) -> NDArray[np.float64]:
    r"""The 4x4 pseudo-inertia :math:`J = \int [r; 1][r; 1]^T dm` of 10 standard parameters (about the link frame).

    :math:`J = [[\Sigma, h], [h^T, m]]` with :math:`\Sigma = \tfrac12 \mathrm{tr}(I_O) E - I_O`. The parameters are a
    rigid body's (positive mass, inertia about the centre positive definite and within the triangle
    inequality) exactly when J is positive definite (Wensing, Kim and Slotine, IEEE RA-L 2018).

    Parameters
    ----------
    phi : array_like, shape (..., 10)
        ``m, mx, my, mz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz`` (kg, kg m, kg m^2).

    Returns
    -------
    ndarray, shape (..., 4, 4)
        kg m^2 (upper left), kg m, kg.
    """
    p = np.asarray(phi, dtype=float)
    I = np.stack(
        [np.stack([p[..., 4], p[..., 5], p[..., 6]], -1), np.stack([p[..., 5], p[..., 7], p[..., 8]], -1),
         np.stack([p[..., 6], p[..., 8], p[..., 9]], -1)], -2,
    )  # fmt: skip
    J = np.zeros(p.shape[:-1] + (4, 4))
    J[..., :3, :3] = 0.5 * np.trace(I, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - I
    J[..., :3, 3] = J[..., 3, :3] = p[..., 1:4]
    J[..., 3, 3] = p[..., 0]
    return J


def from_pseudo_inertia(J: Any) -> NDArray[np.float64]:
    """The 10 standard parameters (..., 10) of pseudo-inertias (..., 4, 4): the inverse of :func:`pseudo_inertia`."""
    J = np.asarray(J, dtype=float)
    S = J[..., :3, :3]
    I = np.trace(S, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - S
    return np.stack(
        [J[..., 3, 3], J[..., 0, 3], J[..., 1, 3], J[..., 2, 3], I[..., 0, 0], I[..., 0, 1], I[..., 0, 2],
         I[..., 1, 1], I[..., 1, 2], I[..., 2, 2]], -1,
    )  # fmt: skip
