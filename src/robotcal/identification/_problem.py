"""The stacked least-squares problem of :func:`~robotcal.identification.identify`: residual blocks,
their whitening, and the losses.

Every block is a measurement model (:mod:`robotcal.identification._measurement`) with its own
whitener (d, d) and relative weight. The stacked residual has one row per measurement row of
every block; blocks of different dimensions are padded with zero columns (which carry no
equation: ``dims`` holds each row's true dimension, and every count of equations uses it).
A problem of one block is that block's arrays as they are.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
import scipy.special
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.identification._protocol import MeasurementModel
from robotcal.kinematics import Chain, compile_chain
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace


@functools.lru_cache(maxsize=256)
def _takes_columns_of(jacobian: Callable[..., object]) -> bool:
    try:
        return "columns" in inspect.signature(jacobian).parameters
    except (TypeError, ValueError):
        return False


def _takes_columns(m: MeasurementModel) -> bool:
    """Whether a measurement model's ``jacobian`` takes ``columns=`` (the built-in points and poses do)."""
    return _takes_columns_of(getattr(type(m), "jacobian", m.jacobian))


RESOLUTION = 1e-10
"""Residuals below this fraction of the workspace size are rounding, not noise: it floors the
robust scale and the per-quantity noise estimates."""


@functools.lru_cache(maxsize=64)
def _chi(q: float, dof: int) -> float:
    # the chi-square quantile as scipy.stats.chi2.ppf computes it (2 P^-1(dof/2, q)), without importing
    # scipy.stats: that module alone was half of the time of `import robotcal`
    return float(np.sqrt(2.0 * scipy.special.gammaincinv(dof / 2, q)))


def chi_points(q: float, dims: NDArray[np.int64] | None, d: int) -> float | NDArray[np.float64]:
    """The ``q`` point of the chi distribution of a clean residual norm: per row with ``dims``, else of dimension d."""
    if dims is None:
        return _chi(q, d)
    values = {int(k): _chi(q, int(k)) for k in np.unique(dims)}
    return np.array([values[int(k)] for k in dims])


# ----------------------------------------------------------------------------- losses

LossFunction = Callable[[NDArray[np.float64], "float | NDArray[np.float64]"], tuple[NDArray, NDArray]]
"""A robust loss: ``loss(u, c) -> (rho, weight)`` of the normalised residual norms ``u`` (N,) and the
95 % point ``c`` of a clean one: the loss rho(u) (N,) and the IRLS weight rho'(u) / u (N,)."""


def _huber(u: NDArray[np.float64], c: float | NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    rho = np.where(u <= c, 0.5 * u**2, c * u - 0.5 * c**2)
    return rho, np.minimum(1.0, c / np.maximum(u, 1e-300))


def _cauchy(u: NDArray[np.float64], c: float | NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    return 0.5 * c**2 * np.log1p((u / c) ** 2), 1.0 / (1.0 + (u / c) ** 2)


def _linear(u: NDArray[np.float64], c: float | NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    return 0.5 * u**2, np.ones_like(u)


LOSSES: dict[str, LossFunction] = {"linear": _linear, "huber": _huber, "cauchy": _cauchy}
"""The losses by name; :func:`identify` also takes a callable of the same signature."""


def loss_name(loss: str | LossFunction) -> str:
    return loss if isinstance(loss, str) else getattr(loss, "__name__", "custom")


def robust_scale(rw: NDArray[np.float64], k: int, floor: float = 0.0, dims: NDArray[np.int64] | None = None) -> float:
    """Median-based estimate of the per-axis standard deviation of whitened residuals (N, d)."""
    N, d = rw.shape
    norms = np.linalg.norm(rw, axis=1)
    if dims is None:
        s = float(np.median(norms)) / _chi(0.5, d)
        n_eq = N * d
    else:
        s = float(np.median(norms / chi_points(0.5, dims, d)))
        n_eq = int(dims.sum())
    dof = n_eq - k
    s = s * np.sqrt(n_eq / dof) if dof > 0 else s
    return max(s, floor)


def robust_weights(
    rw: NDArray[np.float64], loss: str | LossFunction, scale: float, dims: NDArray[np.int64] | None = None
) -> NDArray[np.float64]:
    """IRLS weight of every row (N,) of whitened residuals, at the robust scale ``scale``."""
    if loss == "linear" or scale <= 0:
        return np.ones(len(rw))
    fn = LOSSES[loss] if isinstance(loss, str) else loss
    u = np.linalg.norm(rw, axis=1) / scale
    return np.asarray(fn(u, chi_points(0.95, dims, rw.shape[1]))[1], dtype=float)


@functools.lru_cache(maxsize=64)
def psi_moment(loss: str | LossFunction, d: int) -> float:
    """beta = E[psi(u)^2] / d of a clean residual row of dimension ``d``, psi(u) = w(u) u: u the row's
    norm over its noise level (chi with d degrees of freedom) and w the loss's weight at the threshold
    ``chi_points(0.95, None, d)`` the weights use. 1 for the linear loss; a trapezoid sum over the chi density."""
    if loss == "linear":
        return 1.0
    fn = LOSSES[loss] if isinstance(loss, str) else loss
    u = np.linspace(0.0, np.sqrt(d) + 12.0, 6001)[1:]
    pdf = np.exp((d - 1) * np.log(u) - 0.5 * u**2 - (0.5 * d - 1) * np.log(2.0) - scipy.special.gammaln(0.5 * d))
    psi2 = (np.asarray(fn(u, _chi(0.95, d))[1], dtype=float) * u) ** 2
    return float(np.sum(0.5 * (psi2[1:] * pdf[1:] + psi2[:-1] * pdf[:-1]) * np.diff(u))) / d


def scale_weights(
    w: NDArray[np.float64], loss: str | LossFunction, d: int, dims: NDArray[np.int64] | None = None
) -> NDArray[np.float64]:
    """Each row's factor (N,) in the sum of squares that estimates the noise level: ``w`` itself for the
    linear loss; for a robust one, Huber's proposal 2, w^2 / beta (:func:`psi_moment` of the row's
    dimension), so that an outlier adds psi(u)^2 s^2 (bounded) and not w u^2 s^2 (which grows with it)."""
    if loss == "linear":
        return w
    if dims is None:
        return np.asarray(w**2 / psi_moment(loss, d), dtype=float)
    kinds, which = np.unique(dims, return_inverse=True)
    beta = np.array([psi_moment(loss, int(k)) for k in kinds])[which]
    return np.asarray(w**2 / beta, dtype=float)


def objective(
    rw: NDArray[np.float64], loss: str | LossFunction, scale: float, dims: NDArray[np.int64] | None = None
) -> float:
    """The robust objective sum rho(|r_i| / s) s^2 of whitened residuals (N, d), at a fixed scale."""
    if loss == "linear" or scale <= 0:
        return 0.5 * float(np.sum(rw**2))
    fn = LOSSES[loss] if isinstance(loss, str) else loss
    u = np.linalg.norm(rw, axis=1) / scale
    return float(np.sum(fn(u, chi_points(0.95, dims, rw.shape[1]))[0])) * scale**2


# ----------------------------------------------------------------------------- whitening


def whitener(dim: int, weights: ArrayLike | None, covariance: ArrayLike | None) -> tuple[NDArray[np.float64], bool]:
    """Whitening matrix (d, d) and whether it makes the residual variance known (covariance)."""
    if weights is not None and covariance is not None:
        raise DataError("give per-axis weights or a measurement covariance, not both")
    if covariance is not None:
        C = np.asarray(covariance, dtype=float)
        if C.shape != (dim, dim) or not np.all(np.isfinite(C)) or not np.allclose(C, C.T):
            raise DataError(f"covariance must be a finite symmetric ({dim}, {dim}) matrix, got shape {C.shape}")
        try:
            L = np.linalg.cholesky(C)
        except np.linalg.LinAlgError:
            raise DataError("covariance is not positive definite") from None
        return scipy.linalg.solve_triangular(L, np.eye(dim), lower=True), True
    if weights is not None:
        w = np.asarray(weights, dtype=float)
        if w.shape != (dim,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise DataError(
                f"weights must be {dim} positive numbers (x, y, z{', rx, ry, rz' if dim == 6 else ''}), got {w.tolist()}"
            )
        return np.diag(np.sqrt(w)), False
    return np.eye(dim), False


# ----------------------------------------------------------------------------- the problem


@dataclass(frozen=True, kw_only=True)
class ResidualBlock:
    """One measurement model in the stack: its whitener (d, d), weight and nuisance columns."""

    measurement: MeasurementModel
    whitener: NDArray[np.float64]
    nuisance: slice
    weight: float = 1.0
    label: str = ""

    @functools.cached_property
    def plain(self) -> bool:
        """Whether the whitener is the identity (no weights, no covariance, no block weight)."""
        W = self.whitener
        return bool(W.shape[0] == W.shape[1] and np.array_equal(W, np.eye(len(W))))


@dataclass(frozen=True)
class Problem:
    """The robot, the parameter space and the residual blocks."""

    model: RobotModel
    space: ParameterSpace
    blocks: tuple[ResidualBlock, ...]

    @functools.cached_property
    def chain(self) -> Chain:
        """The robot compiled over the space: the device frame and the markers are its motions."""
        return compile_chain(self.model, self.space)

    @property
    def nuisance_names(self) -> tuple[str, ...]:
        """The parameters the measurement models add (always fitted: planes, a bar length)."""
        return tuple(self.space.names[i] for i in self.space.always_fitted)

    @property
    def n_rows(self) -> int:
        return sum(len(b.measurement) for b in self.blocks)

    @property
    def width(self) -> int:
        """Columns of the stacked residual: the largest block dimension."""
        return max(b.measurement.dim for b in self.blocks)

    @functools.cached_property
    def dims(self) -> NDArray[np.int64] | None:
        """Each stacked row's dimension (N,), or None when every block has the stack's width."""
        if all(b.measurement.dim == self.width for b in self.blocks):
            return None
        return np.concatenate([np.full(len(b.measurement), b.measurement.dim) for b in self.blocks])

    @property
    def n_equations(self) -> int:
        return self.n_rows * self.width if self.dims is None else int(self.dims.sum())

    def real_rows(self, A: NDArray[np.float64]) -> NDArray[np.float64]:
        """The equations of a stacked (N, d, k) array as (n_equations, k), padding left out."""
        flat = A.reshape(A.shape[0] * A.shape[1], A.shape[-1])  # also for no column (nothing identifiable)
        if self.dims is None:
            return flat
        mask = np.arange(self.width)[None, :] < self.dims[:, None]
        return flat[mask.ravel()]

    def with_whiteners(self, whiteners: Sequence[NDArray[np.float64]]) -> Problem:
        return replace(self, blocks=tuple(replace(b, whitener=W) for b, W in zip(self.blocks, whiteners)))

    @functools.cached_property
    def _last(self) -> list[tuple[bytes, list[tuple[NDArray, NDArray | None, NDArray | None]], NDArray | None]]:
        """The last evaluation: (``phi``'s bytes, per block (residual, Jacobian, nuisance part or None), each space
        column's place among its Jacobians' columns (S,), or None for no Jacobian)."""
        return []

    @functools.cached_property
    def _widest(self) -> list[NDArray[np.int64]]:
        """The union of the columns asked of the Jacobian so far, as each space column's place among them (S,), -1
        for one not asked: every evaluation computes them all, so that the base set's judgement at a solution
        reuses the last trial step's Jacobian."""
        return []

    def _wanted(self, at: NDArray[np.int64]) -> NDArray[np.int64]:
        """The place among the columns to evaluate (S,) of each space column, -1 for none: those of ``at`` and
        the widest asked so far."""
        if self._widest and bool(np.all(self._widest[0][at] >= 0)):
            return self._widest[0]
        place = np.full(len(self.space), -1, dtype=np.int64)
        if self._widest:
            at = np.concatenate([np.flatnonzero(self._widest[0] >= 0), at])
        cols = np.unique(at)
        place[cols] = np.arange(len(cols))
        self._widest[:] = [place]
        return place

    def _evaluated(
        self, phi: NDArray[np.float64], idx: Sequence[int] | None
    ) -> tuple[list[tuple[NDArray, NDArray | None, NDArray | None]], NDArray | None]:
        """Every block's residual (and Jacobians of the columns of ``idx`` and any asked before, when ``idx`` is
        not None) at ``phi``, and each space column's place among the Jacobians' columns (S,), -1 for none; from
        the last evaluation when it was at the same ``phi`` and holds them: the start's report, its prior and the
        first iteration linearise there, the base set's judgement and the result at the solution. The arrays
        are read-only."""
        key = phi.tobytes()
        at = None if idx is None else np.asarray(idx, dtype=np.int64)
        last = self._last[-1:]  # one read
        if last and last[0][0] == key:
            _, out, place = last[0]
            if at is None or (
                all(J is not None for _, J, _ in out) and place is not None and bool(np.all(place[at] >= 0))
            ):
                return out, place
        place = None if at is None else self._wanted(at)
        want = None if place is None else np.flatnonzero(place >= 0)
        out = []
        for b in self.blocks:
            extra = phi[b.nuisance]
            got: tuple[NDArray, NDArray | None, NDArray | None]
            if want is None:
                got = (b.measurement.residual(self.chain, phi, extra), None, None)
            elif _takes_columns(b.measurement):
                got = b.measurement.jacobian(self.chain, phi, extra, columns=want)  # type: ignore[call-arg]
            else:  # a model without columns= gives all of them
                r, Jr, Jn = b.measurement.jacobian(self.chain, phi, extra)
                got = (r, np.ascontiguousarray(Jr[:, :, want]), Jn)
            for a in got:
                if a is not None:
                    a.setflags(write=False)
            out.append(got)
        self._last[:] = [(key, out, place)]
        return out, place

    def residuals(
        self, phi: NDArray[np.float64], idx: Sequence[int] | None = None
    ) -> tuple[NDArray, NDArray, NDArray | None]:
        """Unwhitened residuals (N, d), whitened residuals (N, d) and whitened Jacobian (N, d, k)
        of the space parameters ``idx``; no Jacobian (None) when ``idx`` is None, for trial steps.
        Each measurement model is evaluated once per ``phi`` (:meth:`_evaluated`), for the columns fitted only."""
        parts = []
        evaluated, place = self._evaluated(phi, idx)
        for b, (r, Jr, Jn) in zip(self.blocks, evaluated):
            A = None if idx is None or Jr is None or Jn is None else self._columns(Jr, Jn, b.nuisance, idx, place)
            if b.plain:  # an identity whitener: the residuals and Jacobian are their own whitened ones
                # (the Jacobian in C order, as the product made it: BLAS then sums in the same order)
                parts.append((r, r, None if A is None else np.ascontiguousarray(A)))
                continue
            W = b.whitener
            parts.append((r, r @ W.T, None if A is None else W @ A))
        if len(parts) == 1:
            return parts[0]
        D = self.width
        pad = (
            lambda x: (
                x
                if x.shape[1] == D
                else np.concatenate(  # noqa: E731
                    [x, np.zeros((x.shape[0], D - x.shape[1]) + x.shape[2:])], axis=1
                )
            )
        )
        r, rw = (np.concatenate([pad(p[i]) for p in parts]) for i in (0, 1))
        return r, rw, None if idx is None else np.concatenate([pad(p[2]) for p in parts])

    def _columns(
        self, Jr: NDArray, Jn: NDArray, nuis: slice, idx: Sequence[int], place: NDArray | None = None
    ) -> NDArray:
        """The block's Jacobian in the columns ``idx`` of the space (N, d, k): the chain's (N, d, S), or of some
        columns, each space column's place among them ``place`` (S,), plus the block's own nuisance columns ``nuis``."""
        at = np.asarray(idx, dtype=np.int64)
        A = Jr[:, :, at if place is None else place[at]]
        if Jn.shape[2] == 0:
            return A
        own = (at >= nuis.start) & (at < nuis.stop)
        A[:, :, own] += Jn[:, :, at[own] - nuis.start]
        return A

    @functools.cached_property
    def resolution(self) -> float:
        """Smallest meaningful whitened residual: 1e-10 of the whitened workspace size.

        Floors the robust scale and the per-quantity noise estimates, so that noise-free data
        (residuals at rounding level) neither reweight at random nor admit every direction.
        """
        sizes = [b.measurement.size(self.chain, b.whitener) for b in self.blocks]
        return RESOLUTION * max(max(sizes), 1e-300)

    def quantities(self) -> list[tuple[str, int, slice]]:
        """(name, block index, columns) of every measured quantity; names made unique across blocks."""
        out, seen = [], set()
        for i, b in enumerate(self.blocks):
            for q, cols in b.measurement.quantities.items():
                name = q if q not in seen else f"{q}#{i + 1}"
                seen.add(name)
                out.append((name, i, cols))
        return out

    def units(self) -> dict[str, str]:
        """The SI unit of every measured quantity (:meth:`quantities`' names), from the models' ``units``."""
        return {q: self.blocks[i].measurement.units.get(q.split("#")[0], "m") for q, i, _ in self.quantities()}

    def row_groups(self) -> list[NDArray[np.bool_]] | None:
        """Which equations (``real_rows`` order, n_equations) each measured quantity holds; None for one quantity."""
        names = self.quantities()
        if len(names) < 2:
            return None
        label = np.full((self.n_rows, self.width), -1)
        rows = self.block_rows()
        for g, (_, i, cols) in enumerate(names):
            label[rows[i], cols] = g
        flat = self.real_rows(label[:, :, None])[:, 0]
        return [flat == g for g in range(len(names))]

    def block_rows(self) -> list[slice]:
        """The stacked rows of every block."""
        out, start = [], 0
        for b in self.blocks:
            out.append(slice(start, start + len(b.measurement)))
            start += len(b.measurement)
        return out


NOISE_FLOOR_SI = 1e-9
"""Smallest per-axis noise a quantity's estimate may take, SI (1e-9 m, 1e-9 rad): below it the data
are exact for any device, and they are weighted as if their noise were this."""
RELATIVE_FLOOR = 1e-6
"""... nor below this fraction of another quantity's noise in comparable units (radians times the
workspace's size): exact orientations beside noisy positions must not outweigh them a billion to
one, which would leave the directions only the positions see below the solver's relative cutoff."""
_LENGTH_UNITS = {"position": True, "distance": True, "plane": True, "orientation": False}


def noise_floors(sig: dict[str, float], length: float, units: dict[str, str] | None = None) -> dict[str, float]:
    """Each quantity's noise floor, SI: :data:`NOISE_FLOOR_SI`, and :data:`RELATIVE_FLOOR` of the others'.

    ``sig`` maps each quantity (``position``, ``orientation``, ``distance#2``, ...) to its raw
    estimate (SI); ``units`` gives each one's unit (``m`` is a length; default by the built-ins'
    names); ``length`` (m) converts the others (rad, 1) to metres.
    """
    metres = lambda q: units[q] == "m" if units and q in units else _LENGTH_UNITS.get(q.split("#")[0], True)  # noqa: E731
    as_m = {q: v if metres(q) else v * length for q, v in sig.items()}
    out = {}
    for q in sig:
        others = [v for p, v in as_m.items() if p != q]
        rel = RELATIVE_FLOOR * max(others) if others else 0.0
        out[q] = max(NOISE_FLOOR_SI, rel if metres(q) else rel / max(length, 1e-300))
    return out


def leverages(A: NDArray[np.float64], D: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The hat matrix's diagonal (m,) of the rows ``A`` (m, k) fitted beside the prior rows ``diag(D)`` (k,).

    ``h_i`` is the share of row i's residual that the fit absorbs: of the rows of a quantity, the
    sum of ``1 - h_i`` is the number of residual degrees of freedom they keep (n - k over all rows
    without a prior, n - gamma with one: the prior's effective number of parameters). Rows that
    determine the parameters alone (exact data) take the parameters' degrees of freedom, not a share
    by their count. A and D in the same (scaled) units; a direction of singular value below 1e-12 of
    the largest counts for none.
    """
    M = A if D is None or not np.any(D) else np.vstack([A, np.diag(D)])
    if M.size == 0:
        return np.zeros(len(A))
    U, s, _ = np.linalg.svd(M, full_matrices=False)
    U = U[: len(A), s > 1e-12 * s[0]] if s.size and s[0] > 0 else U[: len(A), :0]
    return np.sum(U**2, axis=1)


def _degrees_of_freedom(problem: Problem, k: int, leverage: NDArray[np.float64] | None) -> dict[str, float]:
    """Each quantity's residual degrees of freedom: its equations less their leverages' sum
    (:func:`leverages`, ``real_rows`` order), or without them a share of ``n_equations - k`` by its equations."""
    names = problem.quantities()
    if leverage is not None:
        groups = problem.row_groups() or [np.ones(problem.n_equations, dtype=bool)]
        return {q: float(np.sum(1.0 - leverage[g])) for (q, _, _), g in zip(names, groups)}
    dof = problem.n_equations - k
    rows = problem.block_rows()
    return {
        q: dof * (rows[i].stop - rows[i].start) * (cols.stop - cols.start) / problem.n_equations for q, i, cols in names
    }


def block_whiteners(
    problem: Problem,
    r: NDArray[np.float64],
    w: NDArray[np.float64],
    k: int,
    length: float,
    leverage: NDArray[np.float64] | None = None,
) -> tuple[list[NDArray[np.float64]], dict[str, float], dict[str, float]]:
    """Whiteners that give every quantity of every block its own estimated noise scale.

    ``r`` (N, d) are the stacked unwhitened residuals (m, rad), ``w`` (N,) the rows' factors in the
    sums of squares (:func:`scale_weights`: the robust weights, squared over beta for a robust loss) and
    ``k`` the number of parameters fitted. Each quantity's estimate is its weighted sum of squares
    over its degrees of freedom: its equations less the sum of their ``leverage`` (n_equations,
    ``real_rows`` order, :func:`leverages` of the weighted whitened Jacobian, with the prior's rows),
    so that a quantity whose rows determine most parameters (exact orientations, exact plane
    contacts) takes their degrees of freedom; without ``leverage``, ``n_equations - k`` shared by the
    quantities' equations. Each estimate is floored (:func:`noise_floors`, with ``length`` the
    workspace's size, m), so that exact data weigh as data at the floor.

    Returns
    -------
    whiteners : list of ndarray, shape (d, d) each
    sigmas : dict of str to float
        The noise scale used for each quantity, SI (the floor where the estimate was below it).
    floored : dict of str to float
        The quantities whose estimate was below its floor, with that estimate (SI): exact data.
    """
    raw: dict[str, float] = {}
    rows = problem.block_rows()
    dofs = _degrees_of_freedom(problem, k, leverage)
    for name, i, cols in problem.quantities():
        block_r, block_w = r[rows[i]], w[rows[i]]
        ssr = float(np.sum(block_w[:, None] * block_r[:, cols] ** 2))
        raw[name] = float(np.sqrt(ssr / dofs[name])) if dofs[name] > 1e-9 else 0.0
    floors = noise_floors(raw, length, problem.units())
    sig = {q: max(v, floors[q]) for q, v in raw.items()}
    floored = {q: raw[q] for q in raw if raw[q] < floors[q]}
    diag = [np.ones(b.measurement.dim) for b in problem.blocks]
    for name, i, cols in problem.quantities():
        diag[i][cols] = 1 / sig[name]
    return [np.diag(d) for d in diag], sig, floored
