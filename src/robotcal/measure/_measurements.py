"""Measurements: joint values and the measured tool point, one row per pose.

A :class:`Measurements` object is data, independent of the robot that produced it. It carries
the joint values *as measured* (for a simulation, the simulator's state), the measured
positions, and, when known, the commands that were sent: those are kept for reporting the
tracking error only and are never used by the estimator. Named per-pose covariates (a
temperature, K) travel with the poses, through :meth:`~Measurements.subset`,
:meth:`~Measurements.concatenate` and the files, to the kinematics of the families that ask for
them (:attr:`~Measurements.covariate_values`, with the sample ``time``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field, replace
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, generator


@overload
def _frozen(a: None, name: str, shape_tail: tuple[int, ...] | None = None, what: str = ...) -> None: ...
@overload
def _frozen(
    a: ArrayLike, name: str, shape_tail: tuple[int, ...] | None = None, what: str = ...
) -> NDArray[np.float64]: ...
def _frozen(
    a: ArrayLike | None, name: str, shape_tail: tuple[int, ...] | None = None, what: str = "measurements"
) -> NDArray[np.float64] | None:
    """``a`` as a read-only float array, refusing a wrong shape tail and non-finite values (``what`` names the data)."""
    if a is None:
        return None
    arr = np.array(a, dtype=float)
    if shape_tail is not None and (arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail):
        raise DataError(f"{what}: {name} has shape {arr.shape}, expected (N, {', '.join(map(str, shape_tail))})")
    bad = ~np.isfinite(arr)
    if bad.any():
        row = int(np.argwhere(bad)[0][0])
        raise DataError(f"{what}: {name} has a non-finite value in row {row}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Measurements:
    """Measured poses of a robot.

    Attributes
    ----------
    q : ndarray, shape (N, n)
        Measured joint values, rad (revolute) or m (prismatic).
    position : ndarray, shape (N, 3)
        Measured tool point in the measurement frame, m.
    time : ndarray, shape (N,), optional
        Sample times, s (trajectories).
    command : ndarray, shape (N, n), optional
        Commanded joint values at the sample times; for tracking-error reports only.
    orientation : ndarray, shape (N, 3, 3), optional
        Measured tool orientation (rotation matrices) in the measurement frame, for 6-DoF data.
    marker : ndarray of int, shape (N,), optional
        Which marker each row measured (0 is the tool frame's origin, k the model's marker
        k + 1); None when every row measured marker 0. A pose seen with several markers has
        one row per marker.
    meta : dict
        Free metadata (robot, source, noise, seed); serialisable to JSON.
    covariates : dict of str to ndarray (N,), optional
        Named per-pose covariates, SI (``temperature`` in K); a ``time`` entry is the ``time``
        field (given once). Read-only arrays, finite.
    """

    q: NDArray[np.float64]
    position: NDArray[np.float64]
    _: KW_ONLY  # the rest by keyword: Measurements(q, position, time=t, marker=m)
    time: NDArray[np.float64] | None = None
    command: NDArray[np.float64] | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    orientation: NDArray[np.float64] | None = None
    marker: NDArray[np.int64] | None = None
    covariates: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2:
            raise DataError(f"measurements: q has shape {q.shape}, expected (N, n)")
        object.__setattr__(self, "q", _frozen(q, "q", (q.shape[1],)))
        object.__setattr__(self, "position", _frozen(self.position, "position", (3,)))
        N = self.q.shape[0]
        if self.position.shape[0] != N:
            raise DataError(f"measurements: {N} joint rows but {self.position.shape[0]} position rows")
        if self.time is not None:
            t = _frozen(self.time, "time")
            if t.shape != (N,):
                raise DataError(f"measurements: time has shape {t.shape}, expected ({N},)")
            object.__setattr__(self, "time", t)
        if self.command is not None:
            c = _frozen(self.command, "command", (self.q.shape[1],))
            if c.shape[0] != N:
                raise DataError(f"measurements: command has {c.shape[0]} rows, expected {N}")
            object.__setattr__(self, "command", c)
        if self.orientation is not None:
            R = _frozen(self.orientation, "orientation", (3, 3))
            if R.shape[0] != N:
                raise DataError(f"measurements: orientation has {R.shape[0]} rows, expected {N}")
            err = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
            bad = np.flatnonzero((err > 1e-6) | (np.linalg.det(R) < 0))
            if bad.size:
                raise DataError(f"measurements: orientation in row {int(bad[0])} is not a rotation matrix")
            object.__setattr__(self, "orientation", R)
        if self.marker is not None:
            k = np.array(self.marker)
            if k.shape != (N,) or not np.issubdtype(k.dtype, np.integer) or (k.size and k.min() < 0):
                raise DataError(f"measurements: marker must hold {N} non-negative integers")
            k = k.astype(np.int64)
            k.setflags(write=False)
            object.__setattr__(self, "marker", k)
        object.__setattr__(self, "meta", dict(self.meta))
        self._check_covariates(N)

    def _check_covariates(self, N: int) -> None:
        cov = dict(self.covariates)
        if "time" in cov:
            if self.time is not None:
                raise DataError("measurements: the time is given twice (time= and covariates={'time': ...})")
            t = _frozen(cov.pop("time"), "covariate 'time'")
            if t.shape != (N,):
                raise DataError(f"measurements: covariate 'time' has shape {t.shape}, expected ({N},)")
            object.__setattr__(self, "time", t)
        out = {}
        for name, values in cov.items():
            if not (isinstance(name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name)):
                raise DataError(f"measurements: covariate name {name!r} is not a name (letters, digits and _)")
            a = _frozen(values, f"covariate {name!r}")
            if a.shape != (N,):
                raise DataError(f"measurements: covariate {name!r} has shape {a.shape}, expected ({N},)")
            out[name] = a
        object.__setattr__(self, "covariates", out)

    @property
    def covariate_values(self) -> dict[str, NDArray[np.float64]]:
        """Every per-pose covariate (N,), SI, for the kinematics: ``time`` (when known) and :attr:`covariates`."""
        return {**({} if self.time is None else {"time": self.time}), **self.covariates}

    def __len__(self) -> int:
        return int(self.q.shape[0])

    @property
    def n_markers(self) -> int:
        """Markers that appear in the rows (1 without a marker column)."""
        return 1 if self.marker is None or not len(self.marker) else int(self.marker.max()) + 1

    def subset(self, index: ArrayLike) -> Measurements:
        """The poses at ``index`` (integer array or boolean mask), as a new object."""
        idx = np.asarray(index)
        pick = lambda a: None if a is None else a[idx]  # noqa: E731
        meta = dict(self.meta)
        return Measurements(
            self.q[idx],
            self.position[idx],
            time=pick(self.time),
            command=pick(self.command),
            meta=meta,
            orientation=pick(self.orientation),
            marker=pick(self.marker),
            covariates={k: v[idx] for k, v in self.covariates.items()},
        )

    @classmethod
    def concatenate(cls, parts: Sequence[Measurements]) -> Measurements:
        """The poses of ``parts`` one after the other (their optional arrays and covariates kept aligned).

        Raises
        ------
        DataError
            When the parts differ in joints, or one has an optional array or covariate the others lack.
        """
        parts = list(parts)
        if not parts or any(not isinstance(p, cls) for p in parts):
            raise DataError("Measurements.concatenate: give a non-empty list of Measurements")
        if len({p.q.shape[1] for p in parts}) != 1:
            raise DataError("Measurements.concatenate: the parts have different numbers of joints")
        opt: dict[str, Any] = {}
        for name in ("time", "command", "orientation", "marker"):
            have = [getattr(p, name) is not None for p in parts]
            if any(have) and not all(have):
                raise DataError(f"Measurements.concatenate: part {have.index(False)} has no {name} (others do)")
            opt[name] = np.concatenate([getattr(p, name) for p in parts]) if all(have) else None
        names = set(parts[0].covariates)
        odd = next((i for i, p in enumerate(parts) if set(p.covariates) != names), None)
        if odd is not None:
            raise DataError(
                f"Measurements.concatenate: part {odd} has covariates {sorted(parts[odd].covariates)}, "
                f"part 0 has {sorted(names)}"
            )
        cov = {k: np.concatenate([p.covariates[k] for p in parts]) for k in parts[0].covariates}
        q, pos = np.vstack([p.q for p in parts]), np.vstack([p.position for p in parts])
        return cls(q, pos, meta=dict(parts[0].meta), covariates=cov, **opt)

    def with_noise(
        self,
        position_sigma: float = 0.0,
        joint_sigma: float = 0.0,
        *,
        orientation_sigma: float = 0.0,
        seed: int | np.random.SeedSequence,
    ) -> Measurements:
        """A copy with independent zero-mean Gaussian noise added.

        Parameters
        ----------
        position_sigma : float
            Standard deviation per position axis, m.
        joint_sigma : float
            Standard deviation per joint value, rad (or m for prismatic joints).
        orientation_sigma : float
            Standard deviation per axis of a small rotation applied to each orientation, rad.
        seed : int or numpy.random.SeedSequence
            Explicit seed; the same seed gives the same noise bit for bit.
        """
        sig = (position_sigma, joint_sigma, orientation_sigma)
        if min(sig) < 0 or not np.all(np.isfinite(sig)):
            raise DataError("noise standard deviations must be finite and non-negative")
        rng = generator(seed)
        pos_noise = rng.standard_normal(self.position.shape) * position_sigma
        q_noise = rng.standard_normal(self.q.shape) * joint_sigma
        R = self.orientation
        if R is not None and orientation_sigma > 0:
            from scipy.spatial.transform import Rotation

            R = Rotation.from_rotvec(rng.standard_normal((len(self), 3)) * orientation_sigma).as_matrix() @ R
        meta = dict(self.meta)
        meta["noise"] = {
            "position_sigma_m": float(position_sigma),
            "joint_sigma": float(joint_sigma),
            "orientation_sigma_rad": float(orientation_sigma),
            "seed": seed if isinstance(seed, int) else str(seed.entropy),
        }
        return replace(self, q=self.q + q_noise, position=self.position + pos_noise, orientation=R, meta=meta)

    def tracking_error(self) -> NDArray[np.float64] | None:
        """Measured minus commanded joint values, shape (N, n), or None without commands."""
        return None if self.command is None else self.q - self.command
