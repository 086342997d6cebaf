"""The parameter space of an identification: the robot's own parameters, then nuisance blocks.

A :class:`ParameterSpace` is an ordered tuple of :class:`Block` s. Its first block is the robot's
parameter vector as :attr:`RobotModel.parameter_names <robotcal.model.RobotModel.parameter_names>`
lays it out (joint rows, encoder gains, the tool frame and whatever else the model declares), so
a new parameter family of the model comes in without a change here. The blocks after it belong to
the measurement set-up, not to the robot:

* ``frame``: where the measuring device sees the robot's base, ``base_x .. base_rz``
  (:data:`FRAME_BLOCK`; every calibration space has it, and the kinematics apply it after the
  nominal base transform);
* ``markers``: the offsets ``marker{k}_x/y/z`` of markers 2, 3, ... on the tool
  (:data:`MARKERS_BLOCK`, when the robot's description has further markers);
* the blocks the measurement models add (:attr:`Block.always`): a ball bar's length, the planes
  a tool touched. They have no nominal value worth holding, so they are always fitted.

The set-up blocks are estimated with the robot. They are written into a
:class:`~robotcal.model.RobotModel` only where the description has a place for them (the
calibrated model's base and markers, :meth:`RobotModel.with_parameters
<robotcal.model.RobotModel.with_parameters>` by name), never into its parameter vector.

The full vector is the concatenation of the blocks' values, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import ParameterError
from robotcal.model import Family, RobotModel

ROBOT_BLOCK = "robot"
"""Name of the block holding the robot's own parameters."""
FRAME_BLOCK = "frame"
"""Name of the block of the device frame's corrections ``base_*``."""
MARKERS_BLOCK = "markers"
"""Name of the block of the marker offsets ``marker{k}_*``."""


@dataclass(frozen=True, kw_only=True)
class Block:
    """A named group of parameters with their units, scales and nominal values.

    Attributes
    ----------
    name : str
        Name of the block (``robot``, ``bar_length``, ``plane_table``, ...); usable as a group
        name in a parameter selection.
    names : tuple of str, shape (k,)
        Parameter names, unique within a space.
    units : tuple of str, shape (k,)
        Their units (``'m'``, ``'rad'``, ``'1'``, ...).
    scales : ndarray, shape (k,)
        Nominal uncertainty of each parameter (SI): the identification problem's scaling.
    nominal : ndarray, shape (k,)
        Nominal (starting) values, SI.
    always : bool
        Fitted whatever the parameter selection (a plane, a bar length: there is no nominal
        value to hold them at); the robot's, the frame's and the markers' are fitted when asked.
    family : Family or None
        The parameter family whose contribution the kinematics take from this block (the set-up's
        ``frame`` and ``markers``, :mod:`robotcal.model._families`); None for a block no motion
        uses (a plane, a bar length: the measurement models read them) and for the robot's
        block, whose families are the model's.
    """

    name: str
    names: tuple[str, ...]
    units: tuple[str, ...]
    scales: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    nominal: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    always: bool = False
    family: Family | None = None

    def __post_init__(self) -> None:
        names, units = tuple(str(n) for n in self.names), tuple(str(u) for u in self.units)
        k = len(names)
        scales = np.array(self.scales, dtype=float).reshape(-1)
        nominal = np.array(self.nominal, dtype=float).reshape(-1)
        if len(units) != k or scales.shape != (k,) or nominal.shape != (k,):
            raise ParameterError(
                f"block {self.name!r}: {k} names need {k} units, scales and nominal values, got "
                f"{len(units)}, {scales.size} and {nominal.size}"
            )
        if not (np.all(np.isfinite(scales)) and np.all(scales > 0) and np.all(np.isfinite(nominal))):
            raise ParameterError(f"block {self.name!r}: scales must be positive and values finite")
        scales.setflags(write=False)
        nominal.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "units", units)
        object.__setattr__(self, "scales", scales)
        object.__setattr__(self, "nominal", nominal)

    def __len__(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class ParameterSpace:
    """An ordered tuple of parameter blocks; see the module docstring.

    Attributes
    ----------
    blocks : tuple of Block
    model : RobotModel or None
        The robot whose layout the first block is (set by :meth:`from_model`).
    """

    blocks: tuple[Block, ...]
    model: RobotModel | None = None

    def __post_init__(self) -> None:
        blocks = tuple(self.blocks)
        object.__setattr__(self, "blocks", blocks)
        seen: dict[str, str] = {}
        for b in blocks:
            for n in b.names:
                if n in seen:
                    raise ParameterError(f"parameter {n!r} is in block {seen[n]!r} and in block {b.name!r}")
                seen[n] = b.name
        if len({b.name for b in blocks}) != len(blocks):
            raise ParameterError(f"block names must be distinct, got {[b.name for b in blocks]}")
        names = tuple(n for b in blocks for n in b.names)  # kept: the space is immutable (issue 19)
        object.__setattr__(self, "_names", names)
        object.__setattr__(self, "_units", tuple(u for b in blocks for u in b.units))
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(names)})

    @classmethod
    def from_model(cls, model: RobotModel) -> ParameterSpace:
        """The calibration space of ``model``: its own block ``robot`` (``model.parameter_names``),
        then the set-up's ``frame`` and, when the description has further markers, ``markers``
        (``model.setup_names``, nominal 0: corrections of ``model.base`` and ``model.markers``),
        each with its family. Built once per model (the space is immutable)."""
        return model.derived("params.space", lambda: cls._of(model)) if cls is ParameterSpace else cls._of(model)

    @classmethod
    def _of(cls, model: RobotModel) -> ParameterSpace:
        block = Block(
            name=ROBOT_BLOCK,
            names=model.parameter_names,
            units=model.parameter_units,
            scales=model.parameter_scales,
            nominal=model.parameters,
        )
        setup = []
        for (fam, idx), name in zip(model.setup_layout.members, (FRAME_BLOCK, MARKERS_BLOCK)):
            ps = [model.setup_layout.params[i] for i in idx]
            if ps:
                setup.append(
                    Block(
                        name=name,
                        names=tuple(p.name for p in ps),
                        units=tuple(p.unit for p in ps),
                        scales=np.array([p.scale for p in ps]),
                        nominal=np.array([p.nominal for p in ps]),
                        family=fam,
                    )
                )
        return cls((block, *setup), model)

    @property
    def always_fitted(self) -> list[int]:
        """Positions of the parameters fitted whatever the selection (blocks with ``always``)."""
        out: list[int] = []
        start = 0
        for b in self.blocks:
            if b.always:
                out += range(start, start + len(b))
            start += len(b)
        return out

    def with_blocks(self, *extra: Block) -> ParameterSpace:
        """This space with the blocks ``extra`` appended (nuisance parameters of the set-up)."""
        return ParameterSpace(self.blocks + tuple(extra), self.model)

    @property
    def names(self) -> tuple[str, ...]:
        """Every parameter name, shape (S,)."""
        return self._names  # type: ignore[attr-defined]

    @property
    def units(self) -> tuple[str, ...]:
        """Every parameter's unit, shape (S,)."""
        return self._units  # type: ignore[attr-defined]

    @property
    def scales(self) -> NDArray[np.float64]:
        """Every parameter's nominal uncertainty, shape (S,), SI."""
        return np.concatenate([b.scales for b in self.blocks]) if self.blocks else np.zeros(0)

    @property
    def nominal(self) -> NDArray[np.float64]:
        """The nominal vector, shape (S,), SI (a fresh copy)."""
        return np.concatenate([b.nominal for b in self.blocks]) if self.blocks else np.zeros(0)

    def __len__(self) -> int:
        return sum(len(b) for b in self.blocks)

    def index(self, name: str) -> int:
        """Position of parameter ``name`` in the full vector.

        Raises
        ------
        ParameterError
            If no block holds that parameter.
        """
        try:
            return self._index[name]  # type: ignore[attr-defined]
        except KeyError:
            raise ParameterError(
                f"unknown parameter {name!r}; blocks: "
                + ", ".join(f"{b.name} ({b.names[0]}..)" if b.names else b.name for b in self.blocks)
            ) from None

    def slice(self, block_name: str) -> slice:
        """The positions of block ``block_name`` in the full vector."""
        start = 0
        for b in self.blocks:
            if b.name == block_name:
                return slice(start, start + len(b))
            start += len(b)
        raise ParameterError(f"no parameter block {block_name!r}; blocks: {', '.join(b.name for b in self.blocks)}")

    def block(self, block_name: str) -> Block:
        """The block named ``block_name``."""
        for b in self.blocks:
            if b.name == block_name:
                return b
        raise ParameterError(f"no parameter block {block_name!r}; blocks: {', '.join(b.name for b in self.blocks)}")

    def values(self, vector: ArrayLike, block_name: str) -> NDArray[np.float64]:
        """The part of a full vector (S,) that block ``block_name`` holds."""
        return np.asarray(vector, dtype=float)[self.slice(block_name)]
