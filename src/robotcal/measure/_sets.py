"""Data for the measurement types that need no external frame: ball-bar distances, plane contacts.

Points and poses are :class:`~robotcal.measure.Measurements`. The two containers here are data
only, independent of the robot and of the model that explains them (that lives in
``robotcal.identification``). Both hold the joint readings of their poses *as measured*.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.measure._measurements import _frozen


def _indices(a: NDArray[Any]) -> NDArray[np.int64]:
    arr = a.astype(np.int64)
    arr.setflags(write=False)
    return arr


def _joint_rows(q: ArrayLike, what: str) -> NDArray[np.float64]:
    arr = _frozen(q, "q", what=what)
    if arr.ndim != 2 or arr.shape[0] < 1:
        raise DataError(f"{what}: q has shape {arr.shape}, expected (P, n) with P >= 1")
    return arr


@dataclass(frozen=True, eq=False)
class DistanceData:
    """Distances between the tool points of pairs of poses (ball bar, telescoping bar).

    Attributes
    ----------
    q : ndarray, shape (P, n)
        Measured joint values of the poses, rad or m.
    pairs : ndarray of int, shape (M, 2)
        The two poses (rows of ``q``, 0-based) each distance joins.
    length : ndarray, shape (M,)
        Measured distance of each pair, m.
    length_known : bool
        True when ``length`` is absolute (a calibrated bar): it fixes the scale. False when the
        bar's length is unknown and identified as the nuisance parameter ``bar_length``; then
        ``length`` holds the readings relative to it (measured = bar_length + length).
    meta : dict
        Free metadata, serialisable to JSON.
    """

    q: NDArray[np.float64]
    pairs: NDArray[np.int64]
    length: NDArray[np.float64]
    _: KW_ONLY  # the rest by keyword: DistanceData(q, pairs, length, length_known=False)
    length_known: bool = True
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        what = "distance data"
        object.__setattr__(self, "q", _joint_rows(self.q, what))
        pairs = np.array(self.pairs)
        if pairs.ndim != 2 or pairs.shape[1] != 2 or pairs.shape[0] < 1 or not np.issubdtype(pairs.dtype, np.integer):
            raise DataError(f"{what}: pairs must be integers of shape (M, 2), M >= 1, got shape {pairs.shape}")
        P = self.q.shape[0]
        bad = np.flatnonzero((pairs < 0).any(axis=1) | (pairs >= P).any(axis=1))
        if bad.size:
            raise DataError(f"{what}: pair {int(bad[0])} names pose {pairs[bad[0]].tolist()}, but there are {P} poses")
        same = np.flatnonzero(pairs[:, 0] == pairs[:, 1])
        if same.size:
            raise DataError(f"{what}: pair {int(same[0])} joins pose {int(pairs[same[0], 0])} to itself")
        object.__setattr__(self, "pairs", _indices(pairs))
        length = _frozen(self.length, "length", what=what)
        if length.shape != (pairs.shape[0],):
            raise DataError(f"{what}: length has shape {length.shape}, expected ({pairs.shape[0]},)")
        if self.length_known and (length <= 0).any():
            row = int(np.flatnonzero(length <= 0)[0])
            raise DataError(f"{what}: length in row {row} is {length[row]:g} m; a known bar length must be positive")
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "length_known", bool(self.length_known))
        object.__setattr__(self, "meta", dict(self.meta))

    def __len__(self) -> int:
        return int(self.pairs.shape[0])


@dataclass(frozen=True, eq=False)
class PlaneContacts:
    """Poses at which the tool point touched one of a few planes (the planes' poses unknown).

    Attributes
    ----------
    q : ndarray, shape (N, n)
        Measured joint values at contact, rad or m.
    plane : ndarray of int, shape (N,)
        Which plane each row touched, an index into ``names``.
    names : tuple of str
        Names of the planes, shape (K,).
    meta : dict
        Free metadata, serialisable to JSON.
    """

    q: NDArray[np.float64]
    plane: NDArray[np.int64]
    names: tuple[str, ...]
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        what = "plane contacts"
        object.__setattr__(self, "q", _joint_rows(self.q, what))
        names = tuple(str(n) for n in self.names)
        if not names or len(set(names)) != len(names):
            raise DataError(f"{what}: names must be distinct and not empty, got {list(names)}")
        plane = np.array(self.plane)
        N = self.q.shape[0]
        if plane.shape != (N,) or not np.issubdtype(plane.dtype, np.integer):
            raise DataError(f"{what}: plane must hold {N} integers, got shape {plane.shape}")
        bad = np.flatnonzero((plane < 0) | (plane >= len(names)))
        if bad.size:
            raise DataError(f"{what}: row {int(bad[0])} names plane {int(plane[bad[0]])}, but there are {len(names)}")
        counts = np.bincount(plane, minlength=len(names))
        few = np.flatnonzero(counts < 3)
        if few.size:
            k = int(few[0])
            raise DataError(f"{what}: plane {names[k]!r} has {int(counts[k])} contacts; a plane needs at least 3")
        object.__setattr__(self, "plane", _indices(plane))
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "meta", dict(self.meta))

    def __len__(self) -> int:
        return int(self.q.shape[0])
