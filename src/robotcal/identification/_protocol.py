r"""The shape every measurement model has: :class:`MeasurementModel`, and the defaults of :class:`MeasurementBase`.

A measurement model is bound to its data. Everything above the identification layer (the hold-out
and registration of :func:`~robotcal.workflow.calibrate`, :func:`~robotcal.validation.heldout_residuals`,
the validation of a result, the result bundle and the report) asks the model through this
protocol, never for its type. A new measurement type is one module: a model class that has these
members (subclass :class:`MeasurementBase` for the defaults) and a builder registered with
:func:`~robotcal.identification.register_measurement`.

Sign and shape conventions: ``residual`` is **measured minus modelled**, shape (N, dim);
``jacobian`` returns the residual, ``J = -d residual / d phi`` over the chain's space (N, dim, S)
and over the model's own nuisance parameters (N, dim, Q); with the optional ``columns=`` (see
:meth:`MeasurementModel.jacobian`) only the asked columns of the space (N, dim, k). SI units throughout.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.kinematics import Chain
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.params import Block

Jacobians = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
"""What ``jacobian`` returns: residuals (N, dim), chain part (N, dim, S), nuisance part (N, dim, Q)."""


@runtime_checkable
class MeasurementModel(Protocol):
    """What a measurement model provides (the built-ins: point, pose, distance, plane).

    Attributes
    ----------
    kind : str
        The name of its measurement type in the registry (``point``, ``pose``, ``distance``, ...).
    data : object
        The data it is bound to (its builder's input: ``subset(rows).data`` rebuilds a model over rows).
    nuisance : tuple of Block
        The parameter blocks of its set-up, always fitted (a bar length, a plane, a station).
    dim : int
        Residual components per row.
    quantities : dict of str to slice
        The columns of each measured quantity (each gets its own noise scale).
    units : dict of str to str
        The SI unit of each quantity (``m``, ``rad``, ``1``).
    q : ndarray, shape (M, n)
        The joint values of its poses (a distance's pairs index them).
    points : Measurements or None
        Measured points a device frame can be registered on (``None``: no registration).
    tool_rows : int or None
        Its rows are these first rows (3 or 6) of the tool's Jacobian at ``q`` (points, poses),
        so that what any poses could determine can be judged; ``None`` when not.
    fixes_scale : bool
        Whether its data fix the arm's scale (plane contacts and directions do not).
    weighted : bool
        Whether ``identify(weights=, covariance=)`` apply to its rows.
    """

    @property
    def kind(self) -> str: ...

    @property
    def data(self) -> Any: ...

    @property
    def nuisance(self) -> tuple[Block, ...]: ...

    @property
    def dim(self) -> int: ...

    @property
    def quantities(self) -> dict[str, slice]: ...

    @property
    def units(self) -> dict[str, str]: ...

    @property
    def q(self) -> NDArray[np.float64]: ...

    @property
    def points(self) -> Measurements | None: ...

    @property
    def tool_rows(self) -> int | None: ...

    @property
    def fixes_scale(self) -> bool: ...

    @property
    def weighted(self) -> bool: ...

    def __len__(self) -> int: ...

    def size(self, model: RobotModel | Chain, whitener: NDArray[np.float64] | None = None) -> float:
        """Typical size of its (whitened) values, SI: floors the noise estimates."""
        ...

    def residual(self, model: RobotModel | Chain, params: ArrayLike | None, nuisance: ArrayLike = ()) -> NDArray:
        """Measured minus modelled, shape (N, dim), SI."""
        ...

    def jacobian(self, model: RobotModel | Chain, params: ArrayLike | None, nuisance: ArrayLike = ()) -> Jacobians:
        """Residuals (N, dim), d(modelled)/d(params) (N, dim, S), d(modelled)/d(nuisance) (N, dim, Q).

        A model may also take ``columns=`` (an index array (k,) into the space, sorted, unique): it then
        returns the chain part of those columns only, (N, dim, k), and computes no other (the built-in point
        and pose models do; distance, plane and torque data, and any model without the argument, return all
        S columns and the fit slices them). The fit asks for the columns it fits (:meth:`Problem.residuals`)."""
        ...

    def subset(self, rows: ArrayLike) -> MeasurementModel:
        """The model over its rows ``rows`` (same set-up, chart and nuisance blocks)."""
        ...

    def holdout_rows(self, rng: np.random.Generator, fraction: float) -> NDArray[np.intp]:
        """Sorted rows to hold out, about ``fraction`` of them, grouped as the data need."""
        ...

    def groups(self) -> NDArray[np.intp] | None:
        """The group of every row (N,) for paired statistics (one pose's markers), or None."""
        ...

    def fitted(self, result: Any) -> tuple[MeasurementModel, NDArray[np.float64]]:
        """The model and its nuisance vector (Q,) at a fit's values (an IdentificationResult, or None),
        for residuals on data it did not use."""
        ...

    def check(self, model: RobotModel | Chain) -> NDArray[np.float64]:
        """Residuals (N, dim) of a robot on these data with no fitted set-up, for a validation."""
        ...

    def describe(self, nuisance: ArrayLike) -> dict[str, Any]:
        """Its set-up after the fit, JSON-ready (a bar length, planes), for the result."""
        ...

    def extent(self, model: RobotModel) -> tuple[float, float] | None:
        """The size of its measured lengths and the nominal robot's (m), to catch data in other
        units; None when it measures no lengths (plane contacts, directions)."""
        ...


class MeasurementBase:
    """Defaults for a measurement model: no registration, no tool rows, scale fixed, no weights,
    random rows held out, the fit's nuisance values looked up by name."""

    kind: str
    nuisance: tuple[Block, ...]

    @property
    def points(self) -> Measurements | None:
        return None

    @property
    def tool_rows(self) -> int | None:
        return None

    @property
    def fixes_scale(self) -> bool:
        return True

    @property
    def weighted(self) -> bool:
        return False

    def __len__(self) -> int:
        raise NotImplementedError

    def groups(self) -> NDArray[np.intp] | None:
        return None

    def holdout_rows(self, rng: np.random.Generator, fraction: float) -> NDArray[np.intp]:
        """``round(fraction * N)`` rows drawn at random."""
        return np.sort(rng.permutation(len(self))[: int(round(fraction * len(self)))])

    def fitted(self, result: Any) -> tuple[Any, NDArray[np.float64]]:
        """This model and its nuisance parameters' values in ``result`` (by name)."""
        names = [n for b in self.nuisance for n in b.names]
        values: Mapping[str, float] = result.nuisance if result is not None else {}
        missing = [n for n in names if n not in values]
        if missing:
            raise DataError(f"{self.kind} data need a result= that fitted {', '.join(missing)}")
        return self, np.array([values[n] for n in names], dtype=float)

    def check(self, model: RobotModel | Chain) -> NDArray[np.float64]:
        """The residuals of ``model`` with the set-up at its starting values."""
        start = np.concatenate([b.nominal for b in self.nuisance]) if self.nuisance else np.zeros(0)
        return self.residual(model, None, start)  # type: ignore[attr-defined]

    def extent(self, model: RobotModel) -> tuple[float, float] | None:
        return None

    def describe(self, nuisance: ArrayLike) -> dict[str, Any]:
        """Each nuisance parameter's value (``<name>``), SI."""
        names = [n for b in self.nuisance for n in b.names]
        return {n: float(v) for n, v in zip(names, np.asarray(nuisance, dtype=float))}


def rms_norm(x: NDArray[np.float64]) -> float:
    """RMS of the row norms of ``x`` (N, d); 0 for no rows."""
    return float(np.sqrt(np.mean(np.sum(x**2, axis=1)))) if len(x) else 0.0


def spread(p: NDArray[np.float64]) -> float:
    """RMS distance of points (N, 3) from their centroid, m."""
    return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))


def check_joints(model: RobotModel, q: NDArray[np.float64], what: str) -> None:
    """Refuse joint values whose columns are not the model's joints."""
    if q.shape[1] != model.n_joints:
        raise DataError(f"{what} have {q.shape[1]} joint columns, model {model.name!r} has {model.n_joints} joints")
