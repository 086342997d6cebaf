r"""Row kinds: how one joint row of a chain is described, moved and written.

A joint row is the transform from the frame of the previous link to the frame of the link the
joint moves. Three kinds exist, one class each:

* :class:`ModifiedDH` (Craig, the paper's Eq. 4, ``convention: mdh``):
  :math:`R_x(\alpha)\,T_x(a)\,[R_y(\beta)]\,R_z(\theta)\,T_z(d)`;
* :class:`StandardDH` (``convention: dh``):
  :math:`R_z(\theta)\,T_z(d)\,T_x(a)\,R_x(\alpha)\,[R_y(\beta)]`;
* :class:`OriginAxis` (URDF and MJCF joints, ``convention: urdf``): a fixed origin transform, its
  corrections ``Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx)``, then a rotation about (revolute) or a
  translation along (prismatic) the unit ``axis`` through ``axis_point``.

``beta`` is the Hayati rotation of a DH row that joins parallel axes (see
:mod:`robotcal.model._robot`). Each kind knows

* its parameter ``fields`` (the names of its entries in the parameter vector, without the row
  number) and their nominal values;
* its elementary ``motions``: the sequence of :class:`Motion` whose product is the row's
  transform, which the kinematics compiles and differentiates;
* its closed-form transform at joint value 0 (:meth:`Row.at_zero`), the joint axis the URDF and
  MJCF writers need, and its entries in the YAML description (:meth:`Row.export`).

A row is derived from its :class:`~robotcal.model._robot.Joint` (``joint.row``); the joint's
``convention`` string is the row kind's name in files (:data:`ROW_KINDS`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from robotcal.core import (
    ModelError,
    align_z,
    axis_angle_matrix,
    matrix_to_rpy,
    rot_x,
    rot_y,
    rot_z,
    rpy_to_matrix,
    xyz_rpy_to_matrix,
)

JOINT_FIELDS = ("theta", "d", "a", "alpha")
"""Fields of a DH row."""
HAYATI_FIELDS = JOINT_FIELDS + ("beta",)
"""Fields of a DH row joining parallel axes (Hayati)."""
FRAME_FIELDS = ("x", "y", "z", "rx", "ry", "rz")
"""Corrections of a frame (base, tool, or a urdf joint's origin): Trans(x, y, z) Rz Ry Rx."""

ROT_X, ROT_Y, ROT_Z, TRANS_X, TRANS_Y, TRANS_Z, FIXED = range(7)
"""Kinds of elementary motion: rotations about and translations along the current frame's x, y,
z axes, and a fixed transform."""


@dataclass(frozen=True, eq=False)
class Motion:
    """One elementary transform of a row, in the frame the motions before it end in.

    Attributes
    ----------
    kind : int
        :data:`ROT_X` ... :data:`TRANS_Z`, or :data:`FIXED`.
    field : str or None
        Parameter field whose value the motion applies (rad or m); None for a fixed transform.
    joint : bool
        True when the joint value adds to the field's value (the joint's own motion).
    fixed : ndarray, shape (4, 4), or None
        The transform of a :data:`FIXED` motion.
    """

    kind: int
    field: str | None = None
    joint: bool = False
    fixed: NDArray[np.float64] | None = None

    def matrix(self, value: float = 0.0) -> NDArray[np.float64]:
        """The motion's transform (4, 4) for ``value`` (rad or m); a fixed motion ignores it."""
        if self.kind == FIXED:
            assert self.fixed is not None
            return np.array(self.fixed, dtype=float)
        T = np.eye(4)
        if self.kind < TRANS_X:
            T[:3, :3] = (rot_x, rot_y, rot_z)[self.kind](value)
        else:
            T[self.kind - TRANS_X, 3] = value
        return T


FRAME_MOTIONS = (
    Motion(TRANS_X, "x"),
    Motion(TRANS_Y, "y"),
    Motion(TRANS_Z, "z"),
    Motion(ROT_Z, "rz"),
    Motion(ROT_Y, "ry"),
    Motion(ROT_X, "rx"),
)
"""Correction of a frame, ``Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx)``, as elementary motions."""


def frame_correction(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Transform (4, 4) ``Trans(x, y, z) Rz(rz) Ry(ry) Rx(rx)`` of a correction (x, y, z, rx, ry, rz), m and rad."""
    T = np.eye(4)
    T[:3, :3] = rot_z(c[5]) @ rot_y(c[4]) @ rot_x(c[3])
    T[:3, 3] = c[:3]
    return T


def frame_doc(T: NDArray[np.float64], deg: float) -> dict[str, list[float]]:
    """A transform (4, 4) as the YAML ``{xyz: [...], rpy: [...]}`` mapping, m and rad times ``deg``."""
    return {"xyz": [float(v) for v in T[:3, 3]], "rpy": [float(v) * deg for v in matrix_to_rpy(T[:3, :3])]}


@dataclass(frozen=True)
class Row(ABC):
    """Base of the row kinds. ``revolute`` says whether the joint value adds to ``theta`` or ``d``."""

    convention: ClassVar[str]
    """Name of the kind in description files (``convention:``)."""

    revolute: bool

    @classmethod
    @abstractmethod
    def of(cls, joint: Any) -> Row:
        """The row of a :class:`~robotcal.model._robot.Joint` (read from its fields)."""

    @classmethod
    @abstractmethod
    def check(cls, joint: Any) -> dict[str, Any]:
        """Joint fields normalised for this kind (raises ModelError naming the joint)."""

    @property
    def offset_field(self) -> str:
        """The field the joint value adds to: ``theta`` (revolute) or ``d`` (prismatic)."""
        return "theta" if self.revolute else "d"

    @property
    @abstractmethod
    def fields(self) -> tuple[str, ...]:
        """Parameter fields of the row, in the order of the parameter vector."""

    def value(self, field: str) -> float:
        """Nominal value of a field (rad or m)."""
        return float(getattr(self, field))

    @property
    @abstractmethod
    def motions(self) -> tuple[Motion, ...]:
        """The elementary motions whose product is the row's transform."""

    def transform(self, q: float = 0.0) -> NDArray[np.float64]:
        """Product (4, 4) of the row's motions at joint value ``q`` (rad or m), one pose.

        The batched kinematics evaluates the same motions (:mod:`robotcal.kinematics._chain`).
        """
        T = np.eye(4)
        for m in self.motions:
            v = 0.0 if m.field is None else self.value(m.field) + (q if m.joint else 0.0)
            T = T @ m.matrix(v)
        return T

    @abstractmethod
    def at_zero(self) -> NDArray[np.float64]:
        """Closed-form transform (4, 4) of the row at joint value 0 (offsets included), parent frame."""

    @abstractmethod
    def joint_axis(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(axis (3,), point (3,), m): the joint's line of motion in the row's child frame at zero (MJCF)."""

    @abstractmethod
    def split(self) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, float, float]]:
        """(pre, post, axis): the row is ``pre @ Motion(axis, q) @ post``, the motion through pre's origin (URDF)."""

    @property
    @abstractmethod
    def link_length(self) -> float:
        """Length (m) the row contributes to the arm's size."""

    def connects_axes(self, row: int, n: int) -> bool:
        """True when row ``row`` (0-based) of an n-row chain is the one joining two joint axes."""
        return False

    @abstractmethod
    def replaced(self, values: Mapping[str, float]) -> dict[str, Any]:
        """Joint fields to replace for the new field ``values`` (every field of the row, SI)."""

    @abstractmethod
    def export(self, deg: float) -> dict[str, Any]:
        """The row's entries of the YAML description (lengths in m, angles in rad times ``deg``)."""


@dataclass(frozen=True, kw_only=True)
class _DHRow(Row):
    """Shared part of the two Denavit-Hartenberg kinds."""

    theta: float = 0.0
    d: float = 0.0
    a: float = 0.0
    alpha: float = 0.0
    beta: float | None = None

    @classmethod
    def of(cls, joint: Any) -> _DHRow:
        """The row of a joint (reads its ``theta, d, a, alpha, beta`` and type)."""
        return cls(joint.revolute, theta=joint.theta, d=joint.d, a=joint.a, alpha=joint.alpha, beta=joint.beta)

    @classmethod
    def check(cls, joint: Any) -> dict[str, Any]:
        """Normalised joint fields for this kind (nothing to change for DH rows)."""
        return {}

    @property
    def fields(self) -> tuple[str, ...]:
        return HAYATI_FIELDS if self.beta is not None else JOINT_FIELDS

    def _motion_z(self) -> list[Motion]:
        return [Motion(ROT_Z, "theta", self.revolute), Motion(TRANS_Z, "d", not self.revolute)]

    def _beta(self) -> list[Motion]:
        return [Motion(ROT_Y, "beta")] if self.beta is not None else []

    @property
    def link_length(self) -> float:
        return float(np.hypot(self.a, self.d))

    def replaced(self, values: Mapping[str, float]) -> dict[str, Any]:
        # the layout must not change: keep the row's Hayati decision, whatever its new twist
        return {"hayati": self.beta is not None, **values}

    def export(self, deg: float) -> dict[str, Any]:
        return {"theta": self.theta * deg, "d": self.d, "a": self.a, "alpha": self.alpha * deg}


@dataclass(frozen=True)
class ModifiedDH(_DHRow):
    """Modified (Craig) DH row: ``RotX(alpha) TransX(a) [RotY(beta)] RotZ(theta) TransZ(d)``.

    With this convention row ``i`` holds Craig's ``alpha_{i-1}, a_{i-1}, theta_i, d_i``.
    """

    convention: ClassVar[str] = "mdh"

    @cached_property
    def motions(self) -> tuple[Motion, ...]:
        return (Motion(ROT_X, "alpha"), Motion(TRANS_X, "a"), *self._beta(), *self._motion_z())

    def at_zero(self) -> NDArray[np.float64]:
        T = np.eye(4)
        Ry = rot_y(self.beta) if self.beta is not None else np.eye(3)
        T[:3, :3] = rot_x(self.alpha) @ Ry @ rot_z(self.theta)
        T[:3, 3] = np.array([self.a, 0.0, 0.0]) + rot_x(self.alpha) @ Ry @ np.array([0.0, 0.0, self.d])
        return T

    def joint_axis(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return np.array([0.0, 0.0, 1.0]), np.zeros(3)

    def split(self) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, float, float]]:
        return self.at_zero(), np.eye(4), (0.0, 0.0, 1.0)  # RotZ(q) / TransZ(q) commute with the row's end

    def connects_axes(self, row: int, n: int) -> bool:
        return row >= 1


@dataclass(frozen=True)
class StandardDH(_DHRow):
    """Standard DH row: ``RotZ(theta) TransZ(d) TransX(a) RotX(alpha) [RotY(beta)]``."""

    convention: ClassVar[str] = "dh"

    @cached_property
    def motions(self) -> tuple[Motion, ...]:
        return (*self._motion_z(), Motion(TRANS_X, "a"), Motion(ROT_X, "alpha"), *self._beta())

    def at_zero(self) -> NDArray[np.float64]:
        T = np.eye(4)
        Ry = rot_y(self.beta) if self.beta is not None else np.eye(3)
        T[:3, :3] = rot_z(self.theta) @ rot_x(self.alpha) @ Ry
        T[:3, 3] = rot_z(self.theta) @ np.array([self.a, 0.0, self.d])
        return T

    def joint_axis(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        # the joint moves about/along z of the previous frame, seen from this row's frame
        A0 = self.at_zero()
        R0, p0 = A0[:3, :3], A0[:3, 3]
        return R0.T @ np.array([0.0, 0.0, 1.0]), -R0.T @ p0

    def split(self) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, float, float]]:
        pre = np.eye(4)  # the joint moves first, about/along z of the previous frame
        pre[:3, :3] = rpy_to_matrix((0.0, 0.0, self.theta))
        if not self.revolute:
            pre[:3, 3] = pre[:3, :3] @ np.array([0.0, 0.0, self.d])
        return pre, np.linalg.inv(pre) @ self.at_zero(), (0.0, 0.0, 1.0)

    def connects_axes(self, row: int, n: int) -> bool:
        return row <= n - 2


@dataclass(frozen=True, kw_only=True)
class OriginAxis(Row):
    """URDF/MJCF-style row: origin, its corrections, then the joint motion about/along ``axis``.

    Its fields are the joint offset (``theta`` or ``d``) and the origin corrections
    ``x, y, z, rx, ry, rz`` (0 in a description; :meth:`replaced` folds them into the origin).
    """

    convention: ClassVar[str] = "urdf"

    origin: tuple[float, ...] = tuple(np.eye(4).ravel())
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    axis_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    theta: float = 0.0
    d: float = 0.0

    @classmethod
    def of(cls, joint: Any) -> OriginAxis:
        """The row of a joint (reads its ``origin, axis, axis_point``, offset and type)."""
        return cls(
            joint.revolute,
            origin=joint.origin,
            axis=joint.axis,
            axis_point=joint.axis_point,
            theta=joint.theta,
            d=joint.d,
        )

    @classmethod
    def check(cls, joint: Any) -> dict[str, Any]:
        """Normalised joint fields: origin a rigid transform, axis of unit length, no Hayati row."""
        name = joint.name
        if joint.origin is None:
            raise ModelError(f"joint {name!r}: a urdf joint needs an origin transform")
        T = np.asarray(joint.origin, dtype=float).reshape(4, 4)
        if not np.all(np.isfinite(T)) or np.abs(T[:3, :3].T @ T[:3, :3] - np.eye(3)).max() > 1e-9:
            raise ModelError(f"joint {name!r}: origin is not a finite rigid transform")
        a = np.asarray(joint.axis, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-9:
            raise ModelError(f"joint {name!r}: axis must be a non-zero 3-vector, got {joint.axis!r}")
        if joint.beta is not None:
            raise ModelError(f"joint {name!r}: beta belongs to DH rows, not urdf joints")
        return {
            "origin": tuple(float(v) for v in T.ravel()),
            "axis": tuple(float(v) for v in a / np.linalg.norm(a)),
            "axis_point": tuple(float(v) for v in joint.axis_point),
            "hayati": False,
        }

    @property
    def origin_matrix(self) -> NDArray[np.float64]:
        """The origin transform, shape (4, 4)."""
        return np.array(self.origin).reshape(4, 4)

    @property
    def fields(self) -> tuple[str, ...]:
        return (self.offset_field,) + FRAME_FIELDS

    def value(self, field: str) -> float:
        return 0.0 if field in FRAME_FIELDS else float(getattr(self, field))

    @cached_property
    def motions(self) -> tuple[Motion, ...]:
        Ra = align_z(self.axis)
        p = np.array(self.axis_point)
        pre, post = np.eye(4), np.eye(4)
        pre[:3, :3], pre[:3, 3] = Ra, p
        post[:3, :3], post[:3, 3] = Ra.T, -Ra.T @ p
        return (
            Motion(FIXED, fixed=self.origin_matrix),
            *FRAME_MOTIONS,
            Motion(FIXED, fixed=pre),
            Motion(ROT_Z if self.revolute else TRANS_Z, self.offset_field, True),
            Motion(FIXED, fixed=post),
        )

    def at_zero(self) -> NDArray[np.float64]:
        # origin, then the joint offset about/along the axis through axis_point
        p = np.array(self.axis_point)
        M = np.eye(4)
        if self.revolute:
            M[:3, :3] = axis_angle_matrix(self.axis, self.theta)
            M[:3, 3] = p - M[:3, :3] @ p
        else:
            M[:3, 3] = np.array(self.axis) * self.d
        return self.origin_matrix @ M

    def joint_axis(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return np.array(self.axis), np.array(self.axis_point)

    def split(self) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[float, float, float]]:
        pre = self.origin_matrix @ xyz_rpy_to_matrix(np.array(self.axis_point), (0, 0, 0))
        return pre, np.linalg.inv(pre) @ self.at_zero(), self.axis

    @property
    def link_length(self) -> float:
        return float(np.linalg.norm(self.origin_matrix[:3, 3]))

    def replaced(self, values: Mapping[str, float]) -> dict[str, Any]:
        corr = np.array([values.get(f, 0.0) for f in FRAME_FIELDS], dtype=float)
        out: dict[str, Any] = {f: v for f, v in values.items() if f not in FRAME_FIELDS}
        out["origin"] = tuple((self.origin_matrix @ frame_correction(corr)).ravel())  # fold origin corrections
        return out

    def export(self, deg: float) -> dict[str, Any]:
        out: dict[str, Any] = {
            "origin": frame_doc(self.origin_matrix, deg),
            "axis": list(self.axis),
            "axis_point": list(self.axis_point),
        }
        out[self.offset_field] = self.theta * deg if self.revolute else self.d
        return out


ROW_KINDS: dict[str, type[Row]] = {k.convention: k for k in (ModifiedDH, StandardDH, OriginAxis)}
"""Row kind of each ``convention`` name of the description files."""

CONVENTIONS = tuple(ROW_KINDS)
"""Joint conventions: ``mdh`` (:class:`ModifiedDH`), ``dh`` (:class:`StandardDH`) and ``urdf``
(:class:`OriginAxis`: a fixed origin transform, then a rotation about or a translation along an
arbitrary axis, as URDF and MJCF describe joints)."""
