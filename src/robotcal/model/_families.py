r"""Parameter families: the blocks of a robot's parameter vector, each with its behaviour.

A :class:`Family` is one kind of kinematic parameter. It gives its parameters (:class:`Param`:
name, unit, scale, nominal value and the joint row it belongs to) and its *contribution*, which
the kinematics (:func:`robotcal.kinematics.compile_chain`) sums, with its derivative, in one of
four places:

* **joint values** (:meth:`Family.joint_map`): the readings ``q`` (N, n) become joint values
  ``q * scale + offset``; the encoder gains give ``scale = 1 + gain``, a plug-in may add an
  ``offset(q)`` (a strain-wave gear's cyclic error); :meth:`Family.joint_partials` gives
  ``d value / d parameter`` and :meth:`Family.joint_rate` ``d offset / d q``;
* **row multipliers** (:meth:`Family.row_scale`): a mimic follower's value is its leader's times
  its multiplier;
* **link motions** (:meth:`Family.motions`): elementary rotations and translations addressing the
  family's parameters, after the base (the device frame), in a joint's row (the rows) or after
  the tool transform (the tool frame);
* **measured points** (:meth:`Family.point_offsets`): the offsets of markers 2, 3, ... in the
  tool frame;
* **per-pose parameter values** (:meth:`Family.shifts`, :meth:`Family.shift_factors`): the value
  a motion applies at pose n is its parameter's plus ``factors[n, k] * phi_k`` of the family's
  parameters k that shift it; the factors come from the named per-pose covariates the family
  asks for (:meth:`Family.covariates`: ``temperature``, ``time``, carried by the measurements and
  given to the kinematics as ``covariates=``). The drift family (:mod:`robotcal.model._drift`)
  makes a link length linear in a covariate this way.

A family may also act on the joint torques rather than on the kinematics (``torques``,
:meth:`Family.torque_columns`): the coupled motors' rotor inertia and friction
(:class:`robotcal.model.Motors`) are columns the torque regressor appends.

The robot's own families are :data:`ROBOT_FAMILIES` (``rows``, ``mimic``, ``gains``, ``tool``),
then those a user adds (:meth:`RobotModel.with_family <robotcal.model.RobotModel.with_family>`);
the measurement set-up's are :data:`SETUP_FAMILIES` (``frame``, ``markers``), blocks of a
:class:`~robotcal.params.ParameterSpace`. Families with ``per_row`` lay their parameters out row
by row (a row's fields, then its ``mimic{i}``); the others follow in order, so the vector is
``theta1, d1, ..., gain1, ..., tool_x, ..., <plug-ins>``.

A new family is a subclass registered with :func:`register_family`; its ``kind`` names it in
robot files (``families:`` in the YAML description) and its ``patterns`` declare the names it
makes, so that a clash with another family's names is refused at registration.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from robotcal.core import ModelError, is_angle, is_length, joint_unit, quotient
from robotcal.model._rows import FRAME_FIELDS, FRAME_MOTIONS, Motion, frame_correction

RobotModel = Any
"""A :class:`robotcal.model._robot.RobotModel` (it imports this module: the name is for the reader)."""

LENGTH_SCALE = 1e-3
"""Nominal uncertainty of a length parameter, m; scales the identification problem."""
ANGLE_SCALE = 1e-3
"""Nominal uncertainty of an angle parameter, rad (about 0.06 degrees)."""
MIMIC_SCALE = 1e-3
"""Nominal uncertainty of a mimic multiplier (dimensionless, or m/rad)."""
GAIN_SCALE = 1e-3
"""Nominal uncertainty of an encoder gain (dimensionless: 1e-3 is 0.1 %)."""


def unit_scale(unit: str) -> float:
    """The nominal uncertainty of a parameter in ``unit``: length, angle, else a ratio's."""
    return LENGTH_SCALE if is_length(unit) else ANGLE_SCALE if is_angle(unit) else MIMIC_SCALE


@dataclass(frozen=True, kw_only=True)
class Param:
    """One parameter of a family.

    Attributes
    ----------
    name : str
        Its name in the parameter vector and in files.
    unit : str
        ``'m'``, ``'rad'``, ``'1'``, ...
    scale : float
        Nominal uncertainty, SI (the identification problem's scaling); positive.
    nominal : float
        Nominal value, SI.
    joint : int or None
        Index of the joint row it belongs to (0-based), None for the whole chain.
    field : str
        Its name within the family (``theta`` of ``theta3``), for folding.
    """

    name: str
    unit: str
    scale: float
    nominal: float
    joint: int | None = None
    field: str = ""


@dataclass(frozen=True)
class Family:
    """Base of every parameter family; see the module docstring.

    A plug-in subclasses it as a frozen dataclass, sets ``kind`` and ``patterns`` and defines
    :meth:`params` and one or more contributions. Its nominal values live in ``values``
    (name to SI value, every name it lacks is 0), and :meth:`with_values` and files carry them.

    Attributes
    ----------
    values : tuple of (str, float)
        Nominal values by parameter name, SI (a plug-in's calibrated values); a mapping is
        accepted and stored as pairs.
    """

    kind: ClassVar[str] = ""
    """Registry key and the family's name in robot files."""
    patterns: ClassVar[tuple[str, ...]] = ()
    """The names it makes, ``{i}`` standing for a number: ``("wave_a{i}", "wave_b{i}")``."""
    group: ClassVar[str] = ""
    """Selection group of its parameters (default its ``kind``)."""
    in_all: ClassVar[bool] = True
    """Whether the group ``all`` takes its parameters (the encoder gains are asked for by name)."""
    per_row: ClassVar[bool] = False
    """Lay the parameters out row by row among the rows' fields (else after them, in order)."""
    torques: ClassVar[bool] = False
    """Its parameters act on the joint torques: columns of the torque regressor (:meth:`torque_columns`)."""
    toleranced: ClassVar[bool] = True
    """Its scales are tolerances about a trusted nominal (a drawing's lengths and angles), so the stated prior
    of an identification (:mod:`robotcal.identification._prior`) takes them; False (the dynamic families: a
    CAD file's inertials and zero friction are no such nominal) fits them without one unless ``param_scales=``
    names them."""

    values: tuple[tuple[str, float], ...] = field(default=())

    def __post_init__(self) -> None:
        items = self.values.items() if isinstance(self.values, Mapping) else self.values
        object.__setattr__(self, "values", tuple((str(k), float(v)) for k, v in items))

    def value(self, name: str, default: float = 0.0) -> float:
        """The nominal value of parameter ``name`` (SI), ``default`` when ``values`` lacks it."""
        return dict(self.values).get(name, default)

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        """The family's parameters on ``model``, in the vector's order."""
        raise NotImplementedError(f"family {self.kind!r} does not define params()")

    def with_values(self, values: Mapping[str, float]) -> Family:
        """The same family with nominal ``values`` (name to SI value)."""
        return replace(self, values=tuple(values.items()))

    def to_doc(self) -> dict[str, Any]:
        """The family's entry in a robot file's ``families:`` list (values SI)."""
        return {"family": self.kind, "values": {k: v for k, v in self.values}}

    @classmethod
    def from_doc(cls, doc: Mapping[str, Any], where: str) -> Family:
        """The family of a file's entry (:meth:`to_doc`); :class:`ModelError` naming ``where`` when malformed."""
        values = doc.get("values") or {}
        extra = sorted(set(doc) - {"family", "values"})
        if extra or not isinstance(values, Mapping):
            raise ModelError(
                f"{where}: expected {{family: {cls.kind}, values: {{name: value, ...}}}}, got {dict(doc)!r}"
            )
        for k, v in values.items():
            if not isinstance(k, str) or isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise ModelError(f"{where}: value {k!r}: {v!r} is not a finite number (SI)")
        return cls(values=tuple((k, float(v)) for k, v in values.items()))

    # -- contributions (default: none); phi is the family's own part of the vector, shape (k,)
    def joint_map(
        self, q: NDArray[np.float64], phi: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """(scale (n,) or None, offset (N, n) or None): joint values ``q * scale + offset`` of readings ``q`` (N, n)."""
        return None, None

    def joint_partials(self, q: NDArray[np.float64], phi: NDArray[np.float64]) -> tuple[NDArray[Any], ...] | None:
        """(columns (k,), factors (N, k)): parameter k moves the joint value of column ``columns[k]``
        of ``q`` by ``factors[:, k]`` per unit; None when the family moves no joint value. A family
        whose parameters move several columns returns (columns (K,), factors (N, K), params (K,)):
        entry K is parameter ``params[K]``'s effect on column ``columns[K]``."""
        return None

    def joint_rate(self, q: NDArray[np.float64], phi: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """``d offset / d q`` (N, n) of :meth:`joint_map`'s offset, or (N, n, n) ``d offset_i / d q_j``
        when an offset depends on other joints' readings; None when it has none."""
        return None

    def bind(self, model: RobotModel) -> Family:
        """The family as the kinematics evaluates it on ``model`` (called when a chain is compiled):
        itself, or a copy holding what its contributions need of the model (its masses, for statics)."""
        return self

    def row_scale(self, model: RobotModel) -> NDArray[np.int64] | None:
        """Per row (rows,): the position (in the family) of the parameter multiplying its value, or -1."""
        return None

    def motions(self, model: RobotModel, stage: str | int) -> tuple[tuple[Motion, int], ...]:
        """Motions (motion, position of its parameter in the family, -1 for a fixed one) at ``stage``:
        ``'base'`` (after the base transform), a row index, or ``'tool'`` (after the tool transform)."""
        return ()

    def point_offsets(self, model: RobotModel) -> NDArray[np.int64] | None:
        """Per measured point (M,): position of its offset's x (then y, z) in the family, or -1."""
        return None

    def covariates(self) -> tuple[str, ...]:
        """The per-pose covariates (``temperature``, ``time``, ...) :meth:`shift_factors` reads; none by default."""
        return ()

    def shifts(self, model: RobotModel) -> tuple[str, ...] | None:
        """Per parameter of the family (k,): the name of the parameter whose value it moves per pose (one a
        motion applies: ``d3``, ``a2``, ``tool_z``); None when the family moves none."""
        return None

    def shift_factors(self, covariates: Mapping[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """Factors (N, k): at pose n, parameter k of the family adds ``factors[n, k] * phi_k`` to the value of
        ``shifts()[k]``. ``covariates`` maps each name of :meth:`covariates` to its values (N,), SI."""
        raise NotImplementedError(f"family {self.kind!r} shifts parameters but defines no shift_factors()")

    def torque_columns(self, qd: NDArray[np.float64], qdd: NDArray[np.float64], deadband: float) -> NDArray[np.float64]:
        """With ``torques``: the joint torques (N, n, k) per unit of each of its k parameters, at the independent
        joints' velocities and accelerations ``qd``, ``qdd`` (N, n); the torque regressor appends them after the
        joints' friction (``deadband``: the Coulomb terms' velocity dead-band)."""
        raise NotImplementedError(f"family {self.kind!r} sets torques but defines no torque_columns()")

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        """Write the family's values (k,) into the new model being built (``into``)."""
        into.families[self.kind] = self.with_values(dict(zip((p.name for p in self.params(model)), values.tolist())))


@dataclass(kw_only=True)
class Folding:
    """What :meth:`RobotModel.with_parameters` builds, filled in by each family's :meth:`Family.fold`."""

    joints: list[dict[str, Any]]
    rows: list[dict[str, float]]
    base: NDArray[np.float64]
    tool: NDArray[np.float64]
    markers: list[NDArray[np.float64]]
    families: dict[str, Family]


# --------------------------------------------------------------------------- the built-in families


class Rows(Family):
    """The joint rows' fields: ``theta{i}, d{i}, a{i}, alpha{i}, [beta{i}]`` or a URDF row's."""

    kind, group, per_row = "rows", "dh", True
    patterns = ("theta{i}", "d{i}", "a{i}", "alpha{i}", "beta{i}", "x{i}", "y{i}", "z{i}", "rx{i}", "ry{i}", "rz{i}")

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        out = []
        for i, j in enumerate(model.joints):
            for f in j.row.fields:
                u = "m" if f in ("d", "a", "x", "y", "z") else "rad"
                out.append(
                    Param(name=f"{f}{i + 1}", unit=u, scale=unit_scale(u), nominal=j.row.value(f), joint=i, field=f)
                )
        return tuple(out)

    def motions(self, model: RobotModel, stage: str | int) -> tuple[tuple[Motion, int], ...]:
        if not isinstance(stage, int):
            return ()
        row = model.joints[stage].row
        at = {f: k for k, f in enumerate(row.fields)}
        start = sum(len(j.row.fields) for j in model.joints[:stage])
        return tuple((m, -1 if m.field is None else start + at[m.field]) for m in row.motions)

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        for p, v in zip(self.params(model), values.tolist()):
            into.rows[p.joint][p.field] = v  # type: ignore[index]


class Mimics(Family):
    """The multipliers ``mimic{i}`` of mimic followers: the row's value is ``mimic{i} * q_leader``."""

    kind, group, per_row = "mimic", "dh", True
    patterns = ("mimic{i}",)

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        out = []
        for i, j in enumerate(model.joints):
            if j.mimic is not None:
                lead = next(k for k in model.joints if k.name == j.mimic.joint)
                u = quotient(joint_unit(j.revolute), joint_unit(lead.revolute))
                out.append(
                    Param(
                        name=f"mimic{i + 1}",
                        unit=u,
                        scale=MIMIC_SCALE,
                        nominal=j.mimic.multiplier,
                        joint=i,
                        field="mimic",
                    )
                )
        return tuple(out)

    def row_scale(self, model: RobotModel) -> NDArray[np.int64] | None:
        rows = np.full(len(model.joints), -1, dtype=np.int64)
        for k, p in enumerate(self.params(model)):
            rows[p.joint] = k
        return rows

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        for p, v in zip(self.params(model), values.tolist()):
            mimic = model.joints[p.joint].mimic
            into.joints[p.joint]["mimic"] = replace(mimic, multiplier=v)  # type: ignore[index]


class Gains(Family):
    """The encoder gains ``gain{i}`` of the independent joints: the value is ``(1 + gain) q``."""

    kind, group, in_all = "gains", "gains", False
    patterns = ("gain{i}",)

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        return tuple(
            Param(name=f"gain{i + 1}", unit="1", scale=GAIN_SCALE, nominal=j.gain, joint=i, field="gain")
            for i, j in enumerate(model.joints)
            if j.mimic is None
        )

    def joint_map(
        self, q: NDArray[np.float64], phi: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
        return (1.0 + phi if (phi != 0.0).any() else None), None

    def joint_partials(
        self, q: NDArray[np.float64], phi: NDArray[np.float64]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]] | None:
        return np.arange(len(phi)), q  # d value_c / d gain_c = the reading

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        for p, v in zip(self.params(model), values.tolist()):
            into.joints[p.joint]["gain"] = v  # type: ignore[index]


def gain_problem(model: RobotModel, name: Any) -> str | None:
    """Why ``name``, spelled like an encoder gain ``gain{i}``, is not one of ``model``'s; None otherwise
    (the :class:`Gains` family's message for a misspelt or missing gain)."""
    found = re.fullmatch(r"gain(\d+)", name) if isinstance(name, str) else None
    if not found or name in model.gain_names:
        return None
    row = int(found.group(1))
    have = f"its gains are {model.gain_names[0]}..{model.gain_names[-1]}" if len(model.gain_names) > 1 else ""
    have = have or f"its gain is {model.gain_names[0]}"
    if not 1 <= row <= len(model.joints):
        return f"encoder gain {name!r}: model {model.name!r} has no joint {row} (it has {len(model.joints)} joints; {have})"
    j = model.joints[row - 1]
    lead = next(i for i, k in enumerate(model.joints, start=1) if k.name == j.mimic.joint)
    return (
        f"encoder gain {name!r}: joint {row} ({j.name!r}) of model {model.name!r} mimics {j.mimic.joint!r} "
        f"and has no encoder; its leader's gain is gain{lead}"
    )


class _FrameCorrection(Family):
    """Corrections ``Trans(x, y, z) Rz Ry Rx`` of a frame, as motions at one stage."""

    prefix: ClassVar[str] = ""
    stage: ClassVar[str] = ""

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        units = ("m",) * 3 + ("rad",) * 3
        return tuple(
            Param(name=f"{self.prefix}{f}", unit=u, scale=unit_scale(u), nominal=0.0, joint=None, field=f)
            for f, u in zip(FRAME_FIELDS, units)
        )

    def motions(self, model: RobotModel, stage: str | int) -> tuple[tuple[Motion, int], ...]:
        if stage != self.stage:
            return ()
        return tuple((m, FRAME_FIELDS.index(m.field)) for m in FRAME_MOTIONS)


class Tool(_FrameCorrection):
    """The tool frame's corrections ``tool_x .. tool_rz``, after the nominal tool transform."""

    kind, group, prefix, stage = "tool", "tool_frame", "tool_", "tool"
    patterns = tuple(f"tool_{f}" for f in FRAME_FIELDS)

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        into.tool = into.tool @ frame_correction(values)


class Frame(_FrameCorrection):
    """Where the measuring device sees the base, ``base_x .. base_rz`` (a set-up family)."""

    kind, group, prefix, stage = "frame", "base", "base_", "base"
    patterns = tuple(f"base_{f}" for f in FRAME_FIELDS)

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        into.base = into.base @ frame_correction(values)


class Markers(Family):
    """The offsets ``marker{k}_x/y/z`` of markers 2, 3, ... on the tool (a set-up family)."""

    kind, group = "markers", "markers"
    patterns = ("marker{i}_x", "marker{i}_y", "marker{i}_z")

    def params(self, model: RobotModel) -> tuple[Param, ...]:
        return tuple(
            Param(name=f"marker{k}_{f}", unit="m", scale=LENGTH_SCALE, nominal=0.0, joint=None, field=f)
            for k in range(2, model.n_markers + 1)
            for f in "xyz"
        )

    def point_offsets(self, model: RobotModel) -> NDArray[np.int64] | None:
        return np.array([-1] + [3 * k for k in range(model.n_markers - 1)], dtype=np.int64)

    def fold(self, model: RobotModel, values: NDArray[np.float64], into: Folding) -> None:
        for k in range(len(into.markers)):
            into.markers[k] = into.markers[k] + values[3 * k : 3 * k + 3]


ROBOT_FAMILIES: tuple[Family, ...] = (Rows(), Mimics(), Gains(), Tool())
"""The families of every robot's own vector, in its order."""
SETUP_FAMILIES: tuple[Family, ...] = (Frame(), Markers())
"""The measurement set-up's families: blocks ``frame`` and ``markers`` of a parameter space."""

# --------------------------------------------------------------------------- the registry

_REGISTRY: dict[str, type[Family]] = {}


def _regex(pattern: str) -> re.Pattern[str]:
    return re.compile("".join(r"\d+" if part == "{i}" else re.escape(part) for part in re.split(r"(\{i\})", pattern)))


def _samples(pattern: str) -> list[str]:
    return [pattern.replace("{i}", str(i)) for i in (1, 2, 3, 7, 12)]


def register_family(cls: type[Family]) -> type[Family]:
    """Register the family class ``cls`` under its ``kind`` (usable as a class decorator).

    Raises
    ------
    ModelError
        If ``cls`` has no ``kind`` or no ``patterns``, if another class is registered under the
        same ``kind``, or if a name it makes matches another family's patterns; the message names both.
    """
    where = f"{cls.__module__}.{cls.__qualname__}"
    if not (isinstance(cls, type) and issubclass(cls, Family)) or not cls.kind or not cls.patterns:
        raise ModelError(f"family {where}: a family subclasses Family and sets kind and patterns")
    old = _REGISTRY.get(cls.kind)
    if old is not None:
        raise ModelError(
            f"family {where}: kind {cls.kind!r} is already registered by {old.__module__}.{old.__qualname__}"
        )
    for other in _REGISTRY.values():
        for mine in cls.patterns:
            for theirs in other.patterns:
                if any(_regex(theirs).fullmatch(s) for s in _samples(mine)) or any(
                    _regex(mine).fullmatch(s) for s in _samples(theirs)
                ):
                    raise ModelError(
                        f"family {where} ({cls.kind!r}): its parameter names {mine!r} clash with {theirs!r} "
                        f"of family {other.kind!r} ({other.__module__}.{other.__qualname__})"
                    )
    _REGISTRY[cls.kind] = cls
    return cls


def family_class(kind: str, where: str = "") -> type[Family]:
    """The registered family class of ``kind``; :class:`ModelError` naming it (and ``where``) otherwise."""
    cls = _REGISTRY.get(kind) if isinstance(kind, str) else None
    if cls is None or any(cls is type(f) for f in ROBOT_FAMILIES + SETUP_FAMILIES):
        plug = sorted(k for k, c in _REGISTRY.items() if not any(c is type(f) for f in ROBOT_FAMILIES + SETUP_FAMILIES))
        raise ModelError(
            f"{where}unknown parameter family {kind!r}; registered plug-in families: {', '.join(plug) or 'none'} "
            "(a family's module must be imported, and register_family() called, before the file is read)"
        )
    return cls


for _f in ROBOT_FAMILIES + SETUP_FAMILIES:
    register_family(type(_f))


def check_families(model: RobotModel) -> None:
    """The added families are registered, one per kind, and make no name another family makes."""
    kinds: dict[str, Family] = {f.kind: f for f in ROBOT_FAMILIES + SETUP_FAMILIES}
    for f in model.families:
        if not isinstance(f, Family):
            raise ModelError(f"model {model.name!r}: families= holds {type(f).__name__}, not a Family")
        cls = family_class(f.kind, f"model {model.name!r}: ")
        if type(f) is not cls:
            raise ModelError(
                f"model {model.name!r}: family {type(f).__qualname__} is not the class registered as {f.kind!r} "
                f"({cls.__module__}.{cls.__qualname__})"
            )
        if f.kind in kinds:
            raise ModelError(f"model {model.name!r}: it has a parameter family {f.kind!r} already")
        kinds[f.kind] = f
        unknown = sorted(set(dict(f.values)) - {p.name for p in f.params(model)})
        if unknown:
            raise ModelError(f"model {model.name!r}: family {f.kind!r} has no parameter(s) {', '.join(unknown)}")
    own = set(model.layout.names)  # raises when two families make one name
    clash = own & set(model.setup_names)
    if clash:
        raise ModelError(f"model {model.name!r}: parameter(s) {', '.join(sorted(clash))} clash with the set-up's")


# --------------------------------------------------------------------------- the layout


@dataclass(frozen=True)
class Layout:
    """The parameter vector that a sequence of families lays out on a model.

    Attributes
    ----------
    params : tuple of Param, shape (P,)
    members : tuple of (Family, ndarray of int (k,))
        Every family with the positions of its parameters in the vector.
    names : tuple of str, shape (P,)
        The parameters' names (derived).
    """

    params: tuple[Param, ...]
    members: tuple[tuple[Family, NDArray[np.int64]], ...]
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(p.name for p in self.params))


def layout(model: RobotModel, families: Sequence[Family]) -> Layout:
    """The vector of ``families`` on ``model``: the ``per_row`` ones row by row, then the others.

    Raises
    ------
    ModelError
        If two families make the same parameter name (naming both).
    """
    own = [(f, f.params(model)) for f in families]
    order: list[tuple[int, Param]] = []  # (family, param)
    for i in range(len(model.joints)):
        order += [(k, p) for k, (f, ps) in enumerate(own) if f.per_row for p in ps if p.joint == i]
    order += [(k, p) for k, (f, ps) in enumerate(own) if not f.per_row for p in ps]
    seen: dict[str, str] = {}
    for k, p in order:
        if p.name in seen:
            raise ModelError(
                f"model {model.name!r}: parameter {p.name!r} is made by family {seen[p.name]!r} and by {own[k][0].kind!r}"
            )
        seen[p.name] = own[k][0].kind
    members = tuple(
        (f, np.array([pos for pos, (k2, _) in enumerate(order) if k2 == k], dtype=np.int64))
        for k, (f, _) in enumerate(own)
    )
    return Layout(tuple(p for _, p in order), members)
