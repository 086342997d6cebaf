"""Robot descriptions: an immutable serial chain and its YAML file format.

A :class:`RobotModel` is what a description file holds: the joints with their nominal
Denavit-Hartenberg parameters, limits and inertia, plus a base and a tool transform. It is never
modified; work on it (a parameter vector, measurements, identification results) lives in other
objects. :meth:`RobotModel.with_parameters` returns a new model.

Parameter vector
----------------
Every model exposes one flat vector of kinematic parameters, in SI units (m, rad)::

    theta1, d1, a1, alpha1, [beta1], ..., thetan, dn, an, alphan, [betan],
    base_x, base_y, base_z, base_rx, base_ry, base_rz,
    tool_x, tool_y, tool_z, tool_rx, tool_ry, tool_rz

A mimic joint's row also holds ``mimic{i}``, its multiplier (see :class:`Mimic`). Per joint,
``theta`` is the joint-angle offset of a revolute joint (``theta_i = q_i + theta``)
and ``d`` the offset of a prismatic one (``d_i = q_i + d``). Parameters are named by the row of
the table they sit in: with the modified (Craig) convention row ``i`` holds
``alpha_{i-1}, a_{i-1}, theta_i, d_i``, so ``alpha2`` is Craig's alpha_1. The base and tool
entries are small corrections applied after the nominal base and tool transforms
(``T_base_nominal @ Trans(x, y, z) @ Rz(rz) @ Ry(ry) @ Rx(rx)``); they are zero in a nominal
model and folded into the transforms by :meth:`RobotModel.with_parameters`.

Parallel axes (Hayati)
----------------------
DH is singular when the two joint axes a row connects are parallel: a tiny tilt between them
moves the common normal arbitrarily far and shows up as a huge ``d``. Such a row gets the
Hayati rotation ``beta`` about y: ``RotZ(theta) TransZ(d) TransX(a) RotX(alpha) RotY(beta)``
(standard) or ``RotX(alpha) TransX(a) RotY(beta) RotZ(theta) TransZ(d)`` (modified). A row is
given ``beta`` automatically when its twist is within :data:`HAYATI_THRESHOLD` of 0 or 180
degrees and it connects two joint axes (modified rows 2..n, standard rows 1..n-1), unless its
joint says ``hayati: false``; ``beta`` in a file forces it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from robotcal.errors import ModelError, ParameterError
from robotcal.transforms import matrix_to_rpy, rot_x, rot_y, rot_z, xyz_rpy_to_matrix
from robotcal.safe_io import Limits, load_yaml, parse_number, short

CONVENTIONS = ("mdh", "dh", "urdf")
"""Joint conventions: ``mdh`` (modified, Craig: RotX(alpha) TransX(a) RotZ(theta) TransZ(d)),
``dh`` (standard: RotZ(theta) TransZ(d) TransX(a) RotX(alpha)) and ``urdf`` (a fixed origin
transform, then a rotation about or a translation along an arbitrary axis, as URDF and MJCF
describe joints)."""

JOINT_TYPES = ("revolute", "prismatic")
JOINT_FIELDS = ("theta", "d", "a", "alpha")
HAYATI_FIELDS = JOINT_FIELDS + ("beta",)
FRAME_FIELDS = ("x", "y", "z", "rx", "ry", "rz")
"""Corrections of a frame (base, tool, or a urdf joint's origin): Trans(x, y, z) Rz Ry Rx."""

HAYATI_THRESHOLD = math.radians(2.0)
"""A row whose twist is within this angle of 0 or pi connects (nearly) parallel axes."""

LENGTH_SCALE = 1e-3
"""Nominal uncertainty of a length parameter, m; scales the identification problem."""
ANGLE_SCALE = 1e-3
"""Nominal uncertainty of an angle parameter, rad (about 0.06 degrees)."""
MIMIC_SCALE = 1e-3
"""Nominal uncertainty of a mimic multiplier (dimensionless, or m/rad)."""

_LENGTH_UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}
_ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}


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


NAME_REFUSED = "\"'<>&,"
"""Characters refused in joint and link names (besides whitespace and control characters):
quotes and XML's markup characters, and the comma that separates CSV columns. A joint or link
name is a token of 1 to 256 printable characters; it may not start with ``#`` (a CSV comment).
Robot names follow the same rule, except that they may contain spaces."""

MAX_NAME = 256


def name_problem(name: Any, *, spaces: bool = False) -> str | None:
    """Why ``name`` is not an acceptable joint, link (or, with ``spaces``, robot) name; None if it is."""
    if not isinstance(name, str) or not name:
        return "is empty or not a string"
    if len(name) > MAX_NAME:
        return f"is longer than {MAX_NAME} characters"
    if name.startswith("#"):
        return "starts with '#'"
    for ch in name:
        if ch in NAME_REFUSED:
            return f"contains {ch!r}"
        if (ch.isspace() and not (spaces and ch == " ")) or not ch.isprintable():
            return f"contains the character {ch!r} (whitespace or control characters are refused)"
    return None


def check_name(name: Any, what: str, *, spaces: bool = False) -> str:
    """``name`` if acceptable (see :data:`NAME_REFUSED`), else :class:`ModelError` naming ``what``."""
    problem = name_problem(name, spaces=spaces)
    if problem:
        raise ModelError(f"{what} {name!r}: the name {problem}; names may not contain quotes, <, >, &, commas, "
                         "whitespace or control characters")
    return name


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
        return (f"principal moments {e[0]:.4g}, {e[1]:.4g}, {e[2]:.4g} kg m^2 violate the triangle inequality "
                f"({e[0]:.4g} + {e[1]:.4g} < {e[2]:.4g})")
    return None


def repair_inertia(mass: float, inertia: Sequence[float]) -> tuple[float, tuple[float, ...]] | None:
    """Physically consistent mass properties close to the given ones, or None for a massless body.

    A negative mass gives None (the link is treated as massless). Otherwise the principal
    moments are floored at 1e-6 of the largest (at least 1e-12 kg m^2), and when the largest
    exceeds the sum of the other two, both smaller ones are raised by half the deficit plus
    0.1 % of the largest, keeping the principal axes.

    Returns
    -------
    (mass, inertia (6,)) or None
    """
    if not (math.isfinite(mass) and mass > 0) or not all(math.isfinite(v) for v in inertia):
        return None
    e, V = np.linalg.eigh(_inertia_matrix(inertia))
    e = np.maximum(e, max(1e-6 * float(np.abs(e).max()), 1e-12))
    order = np.argsort(e)
    a, b, c = e[order]
    deficit = c - (a + b)
    if deficit > -1e-9 * c:
        a, b = a + (deficit + 1e-3 * c) / 2, b + (deficit + 1e-3 * c) / 2
    e[order] = a, b, c
    I = V @ np.diag(e) @ V.T
    return float(mass), (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])


@dataclass(frozen=True)
class Mimic:
    """A joint that follows another: ``q = multiplier * q_leader`` (plus the row's joint offset).

    Attributes
    ----------
    joint : str
        Name of the leader joint (an independent joint of the same chain).
    multiplier : float
        Dimensionless for two joints of the same type (m/rad or rad/m otherwise). It is the
        kinematic parameter ``mimic{i}`` of the follower's row i; URDF's mimic ``offset`` is the
        row's joint offset ``theta{i}`` (revolute) or ``d{i}`` (prismatic).
    """

    joint: str
    multiplier: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "multiplier", float(self.multiplier))


@dataclass(frozen=True)
class Joint:
    """One joint of a serial chain and the link it moves.

    Attributes
    ----------
    name : str
        Unique joint name.
    theta, d, a, alpha : float
        Nominal DH parameters of the joint's row (rad, m, m, rad). For a revolute joint
        ``theta`` is the offset added to the joint value; for a prismatic one ``d`` is.
    type : {'revolute', 'prismatic'}
    convention : {'mdh', 'dh'}
        Modified (Craig) or standard Denavit-Hartenberg.
    limits : tuple of float, shape (2,)
        Lower and upper joint limit (rad or m).
    inertial : Inertial or None
        Mass properties of the link this joint moves; needed only for simulation.
    beta : float or None
        Hayati rotation about y (rad) of a row joining parallel axes; None for a plain DH row.
    hayati : bool or None
        True or False forces the Hayati row on or off; None (default) decides from the twist.
    mimic : Mimic or None
        When set, the joint is not independent: it follows its leader and has no column in the
        joint arrays ``q``; its multiplier is the parameter ``mimic{i}``.
    link : str
        Name of the link (URDF) or body (MJCF) this joint moves, for messages; may be empty.

    Limits may be infinite (``-inf``, ``inf``): an unlimited (URDF ``continuous``) joint.
    """

    name: str
    theta: float
    d: float
    a: float
    alpha: float
    type: str = "revolute"
    convention: str = "mdh"
    limits: tuple[float, float] = (-math.pi, math.pi)
    inertial: Inertial | None = None
    beta: float | None = None
    hayati: bool | None = None
    origin: tuple[float, ...] | None = None
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    axis_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mimic: Mimic | None = None
    link: str = ""

    def __post_init__(self) -> None:
        check_name(self.name, "joint")
        if self.link:
            check_name(self.link, f"joint {self.name!r}: link")
        if self.mimic is not None:
            check_name(self.mimic.joint, f"joint {self.name!r}: mimic leader")
            if not math.isfinite(self.mimic.multiplier):
                raise ModelError(f"joint {self.name!r}: mimic multiplier is not finite")
        for f in JOINT_FIELDS:
            object.__setattr__(self, f, float(getattr(self, f)))
        if self.convention == "urdf":
            if self.origin is None:
                raise ModelError(f"joint {self.name!r}: a urdf joint needs an origin transform")
            T = np.asarray(self.origin, dtype=float).reshape(4, 4)
            if not np.all(np.isfinite(T)) or np.abs(T[:3, :3].T @ T[:3, :3] - np.eye(3)).max() > 1e-9:
                raise ModelError(f"joint {self.name!r}: origin is not a finite rigid transform")
            object.__setattr__(self, "origin", tuple(float(v) for v in T.ravel()))
            a = np.asarray(self.axis, dtype=float)
            if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-9:
                raise ModelError(f"joint {self.name!r}: axis must be a non-zero 3-vector, got {self.axis!r}")
            object.__setattr__(self, "axis", tuple(float(v) for v in a / np.linalg.norm(a)))
            object.__setattr__(self, "axis_point", tuple(float(v) for v in self.axis_point))
            if self.beta is not None:
                raise ModelError(f"joint {self.name!r}: beta belongs to DH rows, not urdf joints")
            object.__setattr__(self, "hayati", False)
        if self.beta is not None:
            if self.hayati is False:
                raise ModelError(f"joint {self.name!r}: beta is given but hayati is false")
            object.__setattr__(self, "beta", float(self.beta))
        if len(self.limits) != 2:
            raise ModelError(f"joint {self.name!r}: limits need 2 values, got {self.limits!r}")
        object.__setattr__(self, "limits", (float(self.limits[0]), float(self.limits[1])))

    @property
    def limited(self) -> bool:
        """False when either limit is infinite (an unlimited or continuous joint)."""
        return math.isfinite(self.limits[0]) and math.isfinite(self.limits[1])

    @property
    def revolute(self) -> bool:
        """True for a revolute joint."""
        return self.type == "revolute"

    @property
    def fields(self) -> tuple[str, ...]:
        """Kinematic parameter fields of this row.

        theta, d, a, alpha (and beta on a Hayati row) for DH rows; the joint offset (theta or d)
        and the origin corrections x, y, z, rx, ry, rz for urdf joints.
        """
        mimic = ("mimic",) if self.mimic is not None else ()
        if self.convention == "urdf":
            return (self.offset_field,) + FRAME_FIELDS + mimic
        return (HAYATI_FIELDS if self.beta is not None else JOINT_FIELDS) + mimic

    def value(self, field: str) -> float:
        """Nominal value of a parameter field (origin corrections are 0 in a description)."""
        if field == "mimic":
            return self.mimic.multiplier if self.mimic is not None else 1.0
        return 0.0 if field in FRAME_FIELDS else float(getattr(self, field))

    @property
    def origin_matrix(self) -> NDArray[np.float64]:
        """Origin of a urdf joint, shape (4, 4); identity for DH rows."""
        return np.eye(4) if self.origin is None else np.array(self.origin).reshape(4, 4)

    @property
    def offset_field(self) -> str:
        """The field the joint value adds to: ``theta`` (revolute) or ``d`` (prismatic)."""
        return "theta" if self.revolute else "d"


def _joins_parallel_axes(j: Joint, row: int, n: int) -> bool:
    """True when row ``row`` (0-based) of an n-joint chain joins two parallel joint axes."""
    connects_joints = row >= 1 if j.convention == "mdh" else row <= n - 2
    return connects_joints and abs(math.sin(j.alpha)) < math.sin(HAYATI_THRESHOLD)


def _readonly(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class RobotModel:
    """Immutable description of a serial manipulator.

    Attributes
    ----------
    name : str
        Model name.
    joints : tuple of Joint
        The joints from base to tip.
    base : ndarray, shape (4, 4)
        World (or measurement frame) to the chain's frame 0.
    tool : ndarray, shape (4, 4)
        Last link frame to the tool (end-effector) frame; its origin is the measured point.
    description : str
        Free text (origin of the numbers).
    markers : tuple of (x, y, z)
        Further measured points fixed to the tool, in the tool frame, m: markers 2, 3, ...
        (marker 1 is the tool frame's origin). Each adds parameters ``marker{k}_x/y/z``.
    """

    name: str
    joints: tuple[Joint, ...]
    base: NDArray[np.float64] = field(default_factory=lambda: _readonly(np.eye(4)))
    tool: NDArray[np.float64] = field(default_factory=lambda: _readonly(np.eye(4)))
    description: str = ""
    markers: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        n = len(joints)
        joints = tuple(
            replace(j, beta=0.0)
            if j.beta is None and (j.hayati or (j.hayati is None and _joins_parallel_axes(j, i, n)))
            else j
            for i, j in enumerate(joints)
        )
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "markers", tuple(tuple(float(v) for v in m) for m in self.markers))
        if any(len(m) != 3 or not all(math.isfinite(v) for v in m) for m in self.markers):
            raise ModelError(f"model {self.name!r}: each marker needs 3 finite coordinates")
        object.__setattr__(self, "base", _readonly(self.base))
        object.__setattr__(self, "tool", _readonly(self.tool))
        _check_model(self)

    @cached_property
    def independent_joints(self) -> tuple[Joint, ...]:
        """The joints that have a value of their own (every joint but mimic followers), shape (n,).

        They are the columns of every joint array ``q`` (N, n): measurement files, poses,
        pose design and the simulator's commands. ``joints`` holds every row of the chain.
        """
        return tuple(j for j in self.joints if j.mimic is None)

    @property
    def n_joints(self) -> int:
        """Number of independent joints n: the columns of ``q`` (mimic followers are not counted)."""
        return len(self.independent_joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the independent joints, shape (n,)."""
        return tuple(j.name for j in self.independent_joints)

    @property
    def joint_limits(self) -> NDArray[np.float64]:
        """Limits of the independent joints, shape (n, 2), rad or m; infinite for unlimited joints."""
        return np.array([j.limits for j in self.independent_joints], dtype=float).reshape(-1, 2)

    @property
    def sampling_limits(self) -> NDArray[np.float64]:
        """Finite ranges, shape (n, 2), to draw random configurations from.

        The joint limits, where an infinite end is replaced by a range of 2 pi (revolute) or
        2 m (prismatic) from the other end, or by [-pi, pi] (or [-1, 1] m) when both are.
        """
        lim = self.joint_limits.copy()
        for k, j in enumerate(self.independent_joints):
            half = math.pi if j.revolute else 1.0
            lo, hi = lim[k]
            if not math.isfinite(lo) and not math.isfinite(hi):
                lim[k] = (-half, half)
            elif not math.isfinite(lo):
                lim[k, 0] = hi - 2 * half
            elif not math.isfinite(hi):
                lim[k, 1] = lo + 2 * half
        return lim

    @cached_property
    def mimic_map(self) -> tuple[tuple[int, int], ...]:
        """Per chain row: (column of ``q`` it takes its value from, index of its ``mimic`` parameter or -1)."""
        col = {j.name: k for k, j in enumerate(self.independent_joints)}
        out = []
        for i, j in enumerate(self.joints):
            if j.mimic is None:
                out.append((col[j.name], -1))
            else:
                out.append((col[j.mimic.joint], self.parameter_index(f"mimic{i + 1}")))
        return tuple(out)

    @cached_property
    def _layout(self) -> tuple[tuple[int, str], ...]:
        """(joint index or -1 for base / -2 for tool, field) of every parameter."""
        rows = [(i, f) for i, j in enumerate(self.joints) for f in j.fields]
        marks = [(-3 - k, f) for k in range(len(self.markers)) for f in ("x", "y", "z")]
        return tuple(rows + [(-1, f) for f in FRAME_FIELDS] + [(-2, f) for f in FRAME_FIELDS] + marks)

    @cached_property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the full kinematic parameter vector, shape (P,)."""
        def name(i: int, f: str) -> str:
            if i >= 0:
                return f"{f}{i + 1}"
            return {-1: "base_", -2: "tool_"}.get(i, f"marker{-i - 1}_") + f  # markers 2, 3, ...

        return tuple(name(i, f) for i, f in self._layout)

    @cached_property
    def parameter_units(self) -> tuple[str, ...]:
        """Unit of every parameter, ``'m'``, ``'rad'`` or a mimic multiplier's (``'1'``, ``'m/rad'``, ``'rad/m'``), shape (P,)."""
        def unit(i: int, f: str) -> str:
            if f == "mimic":
                j = self.joints[i]
                lead = next(k for k in self.joints if k.name == j.mimic.joint)
                return "1" if lead.revolute == j.revolute else ("m/rad" if lead.revolute else "rad/m")
            return "m" if f in ("d", "a", "x", "y", "z") else "rad"

        return tuple(unit(i, f) for i, f in self._layout)

    @property
    def n_markers(self) -> int:
        """Measured points on the tool: 1 plus the extra markers."""
        return 1 + len(self.markers)

    @property
    def parameter_scales(self) -> NDArray[np.float64]:
        """Nominal uncertainty of every parameter, shape (P,).

        :data:`LENGTH_SCALE` for lengths, :data:`ANGLE_SCALE` for angles and :data:`MIMIC_SCALE`
        for mimic multipliers.
        """
        return np.array([LENGTH_SCALE if u == "m" else ANGLE_SCALE if u == "rad" else MIMIC_SCALE
                         for u in self.parameter_units])

    @cached_property
    def _index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.parameter_names)}

    def parameter_index(self, name: str) -> int:
        """Index of parameter ``name`` in the parameter vector.

        Raises
        ------
        ParameterError
            If the model has no such parameter.
        """
        try:
            return self._index[name]
        except KeyError:
            raise ParameterError(
                f"unknown parameter {name!r} for model {self.name!r}; "
                f"parameters are theta1..theta{len(self.joints)}, d*, a*, alpha*, beta* (Hayati rows), mimic* (mimic rows), "
                "base_*, tool_*"
            ) from None

    @property
    def parameters(self) -> NDArray[np.float64]:
        """Nominal parameter vector, shape (P,), SI units (base and tool corrections are 0)."""
        return np.array([self.joints[i].value(f) if i >= 0 else 0.0 for i, f in self._layout], dtype=float)

    def with_parameters(self, values: ArrayLike | Mapping[str, float]) -> "RobotModel":
        """A new model whose kinematics are those of the parameter vector ``values``.

        Parameters
        ----------
        values : array_like, shape (P,), or mapping of name to value
            A full parameter vector (SI), or the parameters to change by name.

        Returns
        -------
        RobotModel
            New model; base and tool corrections are folded into its base and tool transforms,
            so its own base and tool correction parameters are zero.
        """
        if isinstance(values, Mapping):
            vec = self.parameters
            for name, v in values.items():
                vec[self.parameter_index(name)] = float(v)
        else:
            vec = np.asarray(values, dtype=float)
            if vec.shape != (len(self.parameter_names),):
                raise ParameterError(
                    f"parameter vector has shape {vec.shape}, expected ({len(self.parameter_names)},)"
                )
        if not np.all(np.isfinite(vec)):
            bad = [self.parameter_names[i] for i in np.flatnonzero(~np.isfinite(vec))]
            raise ParameterError(f"non-finite parameter values: {', '.join(bad)}")
        changes: list[dict[str, Any]] = [{} for _ in self.joints]
        corrections = [np.zeros(6) for _ in self.joints]
        for (i, f), v in zip(self._layout, vec):
            if i >= 0 and f in FRAME_FIELDS:
                corrections[i][FRAME_FIELDS.index(f)] = float(v)
            elif i >= 0 and f == "mimic":
                changes[i]["mimic"] = Mimic(self.joints[i].mimic.joint, float(v))
            elif i >= 0:
                changes[i][f] = float(v)
        for j, c, corr in zip(self.joints, changes, corrections):
            if j.convention == "urdf":  # fold origin corrections into the origin
                c["origin"] = tuple((j.origin_matrix @ _correction(corr)).ravel())
        # the layout must not change: keep each row's Hayati decision, whatever its new twist
        joints = tuple(
            replace(j, **c) if j.convention == "urdf" else replace(j, hayati=j.beta is not None, **c)
            for j, c in zip(self.joints, changes)
        )
        b, t = self._index["base_x"], self._index["tool_x"]
        base = self.base @ _correction(vec[b : b + 6])
        tool = self.tool @ _correction(vec[t : t + 6])
        markers = tuple(tuple(np.array(m) + vec[t + 6 + 3 * k : t + 9 + 3 * k]) for k, m in enumerate(self.markers))
        return replace(self, joints=joints, base=base, tool=tool, markers=markers)


def _correction(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Transform ``Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx)`` of a correction (x, y, z, rx, ry, rz)."""
    T = np.eye(4)
    T[:3, :3] = rot_z(c[5]) @ rot_y(c[4]) @ rot_x(c[3])
    T[:3, 3] = c[:3]
    return T


def _check_model(model: RobotModel) -> None:
    check_name(model.name, "model", spaces=True)
    where = f"model {model.name!r}"
    if model.n_joints == 0:
        raise ModelError(f"{where}: the chain has no independent joints")
    seen: dict[str, Joint] = {}
    for i, j in enumerate(model.joints, start=1):
        if j.name in seen:
            raise ModelError(f"{where}: joint {i}: duplicate joint name {j.name!r}")
        seen[j.name] = j
        if j.type not in JOINT_TYPES:
            raise ModelError(f"{where}: joint {i} ({j.name}): unknown type {j.type!r}; use one of {JOINT_TYPES}")
        if j.convention not in CONVENTIONS:
            raise ModelError(
                f"{where}: joint {i} ({j.name}): unknown convention {j.convention!r}; use one of {CONVENTIONS}"
            )
        for f in j.fields:
            if not math.isfinite(j.value(f)):
                raise ModelError(f"{where}: joint {i} ({j.name}): {f} is not finite")
        lo, hi = j.limits
        if math.isnan(lo) or math.isnan(hi) or not lo < hi or lo == math.inf or hi == -math.inf:
            raise ModelError(f"{where}: joint {i} ({j.name}): limits must have lower < upper (either may be "
                             f"infinite: unlimited), got {j.limits}")
        if j.inertial is not None:
            m = j.inertial
            problem = inertia_problem(m.mass, m.inertia) or (None if m.mass > 0 else "mass must be positive")
            if not all(math.isfinite(v) for v in m.com):
                problem = "centre of mass is not finite"
            if problem:
                link = f", link {j.link!r}" if j.link else ""
                raise ModelError(f"{where}: joint {i} ({j.name}{link}): {problem}")
    for i, j in enumerate(model.joints, start=1):
        if j.mimic is None:
            continue
        lead = seen.get(j.mimic.joint)
        if lead is None:
            raise ModelError(f"{where}: joint {j.name!r} mimics joint {j.mimic.joint!r}, which is not in the chain "
                             f"({', '.join(seen)})")
        if lead is j:
            raise ModelError(f"{where}: joint {j.name!r} mimics itself")
        if lead.mimic is not None:
            raise ModelError(f"{where}: joint {j.name!r} mimics {lead.name!r}, which itself mimics "
                             f"{lead.mimic.joint!r}; chained mimic joints are not supported")
    for label, T in (("base", model.base), ("tool", model.tool)):
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ModelError(f"{where}: {label} transform must be a finite 4x4 matrix")
        R = T[:3, :3]
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
            raise ModelError(f"{where}: {label} rotation is not a proper rotation matrix")


def _inertia_matrix(i: Sequence[float]) -> NDArray[np.float64]:
    ixx, iyy, izz, ixy, ixz, iyz = i
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


# --------------------------------------------------------------------------- YAML format


class _Reader:
    """Field access that names the file and the field in every error."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, msg: str) -> ModelError:
        return ModelError(f"{self.source}: {where}: {msg}")

    def number(self, d: Mapping[str, Any], key: str, where: str, default: float | None = None) -> float:
        if key not in d:
            if default is None:
                raise self.fail(where, f"missing field {short(key)}")
            return default
        return self._float(d[key], f"{where}.{key}")

    def _float(self, v: Any, where: str) -> float:
        # A quoted number is accepted, in the same plain ASCII decimal syntax as data files
        # (no 1_0, no non-ASCII digits, no hex or YAML 1.1 octal or sexagesimal forms).
        given = v
        if isinstance(v, str):
            parsed = parse_number(v.strip())
            if isinstance(parsed, str):
                raise self.fail(where, f"expected a number, got {short(v)} (plain ASCII decimals such as -1.5e-3 only)")
            v = parsed
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(where, f"expected a number, got {short(v)}")
        try:
            v = float(v)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            huge = math.isinf(v) and isinstance(given, (int, str)) and isinstance(parse_number(str(given).strip()), float)
            raise self.fail(where, f"value is not finite ({short(given)}{' is beyond the float range' if huge else ''})")
        return v

    def vector(self, d: Mapping[str, Any], key: str, where: str, length: int, default: Sequence[float] | None = None) -> list[float]:
        if key not in d:
            if default is None:
                raise self.fail(where, f"missing field {short(key)}")
            return list(default)
        v = d[key]
        if not isinstance(v, (list, tuple)) or len(v) != length:
            raise self.fail(f"{where}.{key}", f"expected a list of {length} numbers, got {short(v)}")
        return [self._float(x, f"{where}.{key}[{k}]") for k, x in enumerate(v)]

    def limits(self, d: Mapping[str, Any], where: str) -> list[float]:
        """Joint limits: 2 numbers; ``-.inf`` and ``.inf`` (YAML's infinities) mean unlimited."""
        v = d.get("limits")
        if isinstance(v, (list, tuple)) and len(v) == 2:
            out = []
            for k, x in enumerate(v):
                if isinstance(x, float) and math.isinf(x):
                    out.append(x)
                elif isinstance(x, str) and x.strip().lower() in ("inf", "-inf", "+inf", ".inf", "-.inf", "+.inf"):
                    out.append(-math.inf if x.strip().startswith("-") else math.inf)
                else:
                    out.append(self._float(x, f"{where}.limits[{k}]"))
            return out
        return self.vector(d, "limits", where, 2)

    def choice(self, d: Mapping[str, Any], key: str, where: str, options: Sequence[str], default: str) -> str:
        v = d.get(key, default)
        if v not in options:
            raise self.fail(f"{where}.{key}", f"unknown value {short(v)}; use one of {', '.join(options)}")
        return str(v)


def _joint_or_fail(source: str, where: str, **fields: Any) -> Joint:
    try:
        return Joint(**fields)
    except ModelError as e:
        raise ModelError(f"{source}: {where}: {e}") from None


def warn_repair(message: str) -> None:
    """Warn (:class:`~robotcal.errors.RobotcalWarning`) that mass properties were made consistent."""
    import warnings

    from robotcal.errors import RobotcalWarning

    warnings.warn(message, RobotcalWarning, stacklevel=3)


def _parse(doc: Any, source: str, repair: bool = False) -> tuple[RobotModel, dict[str, float]]:
    r = _Reader(source)
    if not isinstance(doc, Mapping):
        raise ModelError(f"{source}: expected a mapping at the top level, got {type(doc).__name__}")
    known = {"name", "description", "units", "convention", "base", "tool", "joints", "as_built", "source", "markers"}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise r.fail("top level", f"unknown field(s) {', '.join(map(str, unknown))}")
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise r.fail("top level", "missing or empty field 'name'")
    units = doc.get("units", {}) or {}
    if not isinstance(units, Mapping):
        raise r.fail("units", "expected a mapping like {length: m, angle: deg}")
    lu = r.choice(units, "length", "units", tuple(_LENGTH_UNITS), "m")
    au = r.choice(units, "angle", "units", tuple(_ANGLE_UNITS), "rad")
    L, A = _LENGTH_UNITS[lu], _ANGLE_UNITS[au]
    default_conv = r.choice(doc, "convention", "top level", CONVENTIONS, "mdh")

    joints_doc = doc.get("joints")
    if not isinstance(joints_doc, list) or not joints_doc:
        raise r.fail("top level", "missing field 'joints' (a non-empty list)")
    joints = []
    for i, jd in enumerate(joints_doc, start=1):
        where = f"joints[{i}]"
        if not isinstance(jd, Mapping):
            raise r.fail(where, f"expected a mapping, got {short(jd)}")
        jknown = {"name", "type", "convention", *HAYATI_FIELDS, "hayati", "limits", "inertial", "origin", "axis", "axis_point",
                  "mimic", "link"}
        junknown = sorted(set(jd) - jknown)
        if junknown:
            raise r.fail(where, f"unknown field(s) {', '.join(map(str, junknown))}")
        jtype = r.choice(jd, "type", where, JOINT_TYPES, "revolute")
        conv = r.choice(jd, "convention", where, CONVENTIONS, default_conv)
        jname = jd.get("name", f"joint{i}")
        if not isinstance(jname, str) or not jname:
            raise r.fail(f"{where}.name", f"expected a non-empty string, got {short(jname)}")
        urdf_row = conv == "urdf"
        values = {f: r.number(jd, f, where, default=0.0 if urdf_row else None) for f in JOINT_FIELDS}
        origin = axis = axis_point = None
        if urdf_row:
            od = jd.get("origin")
            if not isinstance(od, Mapping):
                raise r.fail(where, "a urdf joint needs 'origin: {xyz: [...], rpy: [...]}'")
            oxyz = np.array(r.vector(od, "xyz", f"{where}.origin", 3, default=(0, 0, 0))) * L
            orpy = np.array(r.vector(od, "rpy", f"{where}.origin", 3, default=(0, 0, 0))) * A
            origin = tuple(xyz_rpy_to_matrix(oxyz, orpy).ravel())
            axis = tuple(r.vector(jd, "axis", where, 3))
            if np.linalg.norm(axis) < 1e-9:
                raise r.fail(f"{where}.axis", "must not be zero")
            axis_point = tuple(v * L for v in r.vector(jd, "axis_point", where, 3, default=(0, 0, 0)))
        elif any(k in jd for k in ("origin", "axis", "axis_point")):
            raise r.fail(where, "origin, axis and axis_point belong to urdf joints (convention: urdf)")
        beta = r.number(jd, "beta", where) * A if "beta" in jd else None
        hayati = jd.get("hayati")
        if hayati is not None and not isinstance(hayati, bool):
            raise r.fail(f"{where}.hayati", f"expected true or false, got {short(hayati)}")
        if hayati is False and beta is not None:
            raise r.fail(where, "beta is given but hayati is false")
        scale_q = A if jtype == "revolute" else L
        lim = r.limits(jd, where)
        if not lim[0] < lim[1]:
            raise r.fail(f"{where}.limits", f"lower limit must be below upper limit, got {lim}")
        inertial = None
        if "inertial" in jd:
            idoc = jd["inertial"]
            if not isinstance(idoc, Mapping):
                raise r.fail(f"{where}.inertial", "expected a mapping with mass, com, inertia")
            iw = f"{where}.inertial"
            mass = r.number(idoc, "mass", iw)
            if mass <= 0 and not repair:
                raise r.fail(f"{iw}.mass", f"must be positive, got {mass}")
            com = r.vector(idoc, "com", iw, 3, default=(0.0, 0.0, 0.0))
            inertia = r.vector(idoc, "inertia", iw, 6)
            problem = inertia_problem(mass, inertia)
            fixed: tuple[float, tuple[float, ...]] | None = (mass, tuple(inertia))
            if problem and not repair:
                raise r.fail(f"{iw}.inertia", f"{problem} (ixx, iyy, izz, ixy, ixz, iyz); repair_inertia=True "
                                              "makes it consistent")
            if problem or mass <= 0:
                fixed = repair_inertia(mass, inertia)
                warn_repair(f"{source}: {where} ({jname}): {problem or 'mass is not positive'}; "
                            + ("repaired" if fixed else "the link is taken as massless"))
            if fixed is not None:
                inertial = Inertial(fixed[0], tuple(c * L for c in com), tuple(v * L * L for v in fixed[1]))  # type: ignore[arg-type]
        mimic = None
        if "mimic" in jd:
            md = jd["mimic"]
            if not isinstance(md, Mapping) or not isinstance(md.get("joint"), str) or set(md) - {"joint", "multiplier"}:
                raise r.fail(f"{where}.mimic", "expected {joint: LEADER, multiplier: M} (the offset is theta or d)")
            mimic = Mimic(md["joint"], r.number(md, "multiplier", f"{where}.mimic", default=1.0))
        link = jd.get("link", "")
        if not isinstance(link, str):
            raise r.fail(f"{where}.link", f"expected a link name, got {link!r}")
        joints.append(
            _joint_or_fail(source, where,
                name=jname,
                theta=values["theta"] * A,
                d=values["d"] * L,
                a=values["a"] * L,
                alpha=values["alpha"] * A,
                type=jtype,
                convention=conv,
                limits=(lim[0] * scale_q, lim[1] * scale_q),
                inertial=inertial,
                beta=beta,
                hayati=hayati,
                origin=origin,
                axis=axis if axis is not None else (0.0, 0.0, 1.0),
                axis_point=axis_point if axis_point is not None else (0.0, 0.0, 0.0),
                mimic=mimic,
                link=link,
            )
        )

    def frame(key: str) -> NDArray[np.float64]:
        fd = doc.get(key, {}) or {}
        if not isinstance(fd, Mapping):
            raise r.fail(key, "expected a mapping with xyz and rpy")
        extra = sorted(set(fd) - {"xyz", "rpy"})
        if extra:
            raise r.fail(key, f"unknown field(s) {', '.join(map(str, extra))}")
        xyz = np.array(r.vector(fd, "xyz", key, 3, default=(0, 0, 0))) * L
        rpy = np.array(r.vector(fd, "rpy", key, 3, default=(0, 0, 0))) * A
        return xyz_rpy_to_matrix(xyz, rpy)

    desc = doc.get("description", "") or ""
    if doc.get("source"):
        desc = f"{desc}\nSource: {doc['source']}".strip()
    mk = doc.get("markers") or []
    if not isinstance(mk, list):
        raise r.fail("markers", "expected a list of [x, y, z] points in the tool frame")
    markers = tuple(tuple(v * L for v in r.vector({"m": m}, "m", f"markers[{k + 2}]", 3)) for k, m in enumerate(mk))
    try:
        model = RobotModel(name=name, joints=tuple(joints), base=frame("base"), tool=frame("tool"), description=str(desc),
                           markers=markers)
    except ModelError as e:
        raise ModelError(f"{source}: {e}") from None

    as_built: dict[str, float] = {}
    ab = doc.get("as_built") or {}
    if not isinstance(ab, Mapping):
        raise r.fail("as_built", "expected a mapping of parameter name to value")
    for pname, v in ab.items():
        if not isinstance(pname, str) or pname not in model.parameter_names:
            raise r.fail("as_built", f"unknown parameter {short(pname)}")
        val = r.number(ab, pname, "as_built")
        unit = model.parameter_units[model.parameter_index(pname)]
        as_built[pname] = val * {"m": L, "rad": A, "m/rad": L / A, "rad/m": A / L}.get(unit, 1.0)  # "1": a ratio
    return model, as_built


def _read_yaml(path: str | Path, limits: Limits | None = None) -> tuple[Any, str]:
    # Regular files only, bounded size, depth and alias expansion (robotcal.safe_io).
    return load_yaml(path, "model file", limits), str(Path(path))


def load_model(path: str | Path, *, repair_inertia: bool = False, limits: Limits | None = None) -> RobotModel:
    """Load the design (nominal) robot of a YAML description file.

    Parameters
    ----------
    path : str or Path
    repair_inertia : bool
        Make physically invalid mass properties consistent (with a warning) instead of raising.
    limits : robotcal.safe_io.Limits, optional
        Bounds on size, depth and alias expansion (default: the module constants, raised by
        the environment).

    Raises
    ------
    ModelError
        Naming the file and field, for any missing, malformed or non-finite entry, or a file
        beyond the limits.
    """
    doc, src = _read_yaml(path, limits)
    return _parse(doc, src, repair_inertia)[0]


def load_as_built(path: str | Path, *, repair_inertia: bool = False, limits: Limits | None = None) -> RobotModel:
    """Load the *as-built* robot of a description file: the design with its ``as_built`` values.

    This is the simulated truth of a study. Keep it apart from the model being calibrated.

    Raises
    ------
    ModelError
        If the file has no ``as_built`` section or is malformed.
    """
    doc, src = _read_yaml(path, limits)
    model, as_built = _parse(doc, src, repair_inertia)
    if not as_built:
        raise ModelError(f"{src}: no 'as_built' section")
    return model.with_parameters(as_built)


def model_to_dict(model: RobotModel) -> dict[str, Any]:
    """The YAML document of ``model`` (lengths in m, angles in degrees)."""
    deg = 180.0 / math.pi

    def frame(T: NDArray[np.float64]) -> dict[str, list[float]]:
        return {"xyz": [float(v) for v in T[:3, 3]], "rpy": [float(v) * deg for v in matrix_to_rpy(T[:3, :3])]}

    joints = []
    for j in model.joints:
        q_scale = deg if j.revolute else 1.0
        jd: dict[str, Any] = {"name": j.name, "type": j.type, "convention": j.convention}
        if j.convention == "urdf":
            jd.update(origin=frame(j.origin_matrix), axis=list(j.axis), axis_point=list(j.axis_point))
            jd["theta" if j.revolute else "d"] = j.theta * deg if j.revolute else j.d
        else:
            jd.update(theta=j.theta * deg, d=j.d, a=j.a, alpha=j.alpha * deg)
        jd["limits"] = [j.limits[0] * q_scale, j.limits[1] * q_scale]
        if j.beta is not None:
            jd["beta"] = j.beta * deg
        elif j.hayati is False:
            jd["hayati"] = False
        if j.inertial is not None:
            jd["inertial"] = {"mass": j.inertial.mass, "com": list(j.inertial.com), "inertia": list(j.inertial.inertia)}
        if j.mimic is not None:
            jd["mimic"] = {"joint": j.mimic.joint, "multiplier": j.mimic.multiplier}
        if j.link:
            jd["link"] = j.link
        joints.append(jd)
    doc = {
        "name": model.name,
        "description": model.description,
        "units": {"length": "m", "angle": "deg"},
        "base": frame(model.base),
        "tool": frame(model.tool),
        "joints": joints,
    }
    if model.markers:
        doc["markers"] = [list(m) for m in model.markers]
    return doc


def save_model(model: RobotModel, path: str | Path) -> None:
    """Write ``model`` as a YAML description (lengths in m, angles in degrees)."""
    Path(path).write_text(yaml.safe_dump(model_to_dict(model), sort_keys=False), encoding="utf-8")
