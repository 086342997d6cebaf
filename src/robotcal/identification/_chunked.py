r"""Identification in bounded memory: the normal equations accumulated over chunks of poses.

:func:`identify_chunked` is the Gauss-Newton fit of :func:`~robotcal.identification.identify`
for as many poses as a file holds (a million and more): each pass over the data evaluates the
kinematics of one chunk of poses at a time (:func:`~robotcal.kinematics.stacked_positions`,
only the fitted columns) and adds its share to the scaled normal equations
:math:`G = \sum_c J_c^T J_c` (k x k), :math:`g = \sum_c J_c^T r_c` and the cost, so that memory
grows with the chunk, not with the data. One pass per iteration evaluates the trial step's cost
and, with it, the next linearisation; a step that raises the cost is halved, as in ``identify``.

It fits what :func:`~robotcal.identification.identify_batch` fits (one block of tool points,
positions only, ``loss="linear"``, ``prior='off'`` or ``'fixed'`` with the noise known), and gives
``identify``'s parameters (a test holds it to 1e-12): the normal equations of a well-conditioned
problem (the scaled columns) lose nothing that matters against ``identify``'s SVD. Poses that
cannot determine every fitted parameter are refused, or with ``unidentifiable="reduce"`` the
parameters outside the base set of the first pass are held at nominal: ``identify``'s base-set rule
on a square root of the normal equations, which has the Jacobian's singular values and pivots.

The data come as a :class:`~robotcal.measure.Measurements`, as arrays ``(q, positions)`` (a
``numpy.memmap`` is read chunk by chunk), or as a function returning a fresh iterable of
``(q, positions)`` or ``Measurements`` chunks on each call: a file streamed by
:func:`robotcal.io.stream_csv`, read once per pass.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, TypeGuard, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError
from robotcal.identification._batched import BatchResult, _prior_rows
from robotcal.identification._identifiability import BASE_MARGIN, RANK_TOL, analyze_jacobian
from robotcal.identification._measurement import type_of  # importing it registers the built-in types
from robotcal.identification._prior import combined_std
from robotcal.identification._steps import MIN_STEP, ROUNDING
from robotcal.kinematics import compile_chain, stacked_positions
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace, select_parameters

__all__ = ["CHUNK_POSES", "identify_chunked"]

CHUNK_POSES = 5_000
"""Poses per chunk by default: a few MB of working arrays for a 7-joint arm (larger chunks measured no faster)."""

Chunks = Callable[[], Iterable["tuple[ArrayLike, ArrayLike] | Measurements"]]


@dataclass(kw_only=True)
class _Sums:
    """One pass at ``phi``: the scaled normal equations, the squared residuals and the pose count."""

    phi: NDArray[np.float64]
    G: NDArray[np.float64]
    g: NDArray[np.float64]
    ss: float
    n: int
    cost: float = 0.0


def _points(data: Measurements, what: str = "data=") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The joint values and positions of tool-origin points."""
    if data.orientation is not None or data.marker is not None:
        raise DataError(f"{what} for a chunked fit holds tool-origin positions only (no orientation, no markers)")
    return data.q, data.position


def _is_points(data: Any) -> TypeGuard[Measurements]:
    """Whether ``data`` is of the registered point type (Measurements)."""
    return getattr(type_of(data), "kind", None) == "point"


def _source(data: Any, chunk: int) -> Chunks:
    """The data as a function returning an iterable of (q (c, n), positions (c, 3)) chunks (or Measurements)."""
    if callable(data):
        return data
    if _is_points(data):
        q, y = _points(data)
    elif isinstance(data, tuple) and len(data) == 2:
        q, y = data
    else:
        raise DataError(
            f"data= must be Measurements, (q, positions) or a function of chunks, got {type(data).__name__}"
        )
    if chunk < 1:
        raise DataError(f"chunk= must be a positive number of poses, got {chunk}")
    return lambda: ((q[i : i + chunk], y[i : i + chunk]) for i in range(0, len(q), chunk))


@dataclass(frozen=True, kw_only=True)
class _Fit:
    """The problem: the model's chain, the fitted positions, scales, prior rows and the data's chunks."""

    model: RobotModel
    space: ParameterSpace
    idx: list[int]
    scales: NDArray[np.float64]
    D: NDArray[np.float64]
    mu: NDArray[np.float64]
    chunks: Chunks

    def sums(self, phi: NDArray[np.float64]) -> _Sums:
        """One pass over the data at ``phi``: normal equations, squared residuals, poses, cost."""
        k = len(self.idx)
        chain = compile_chain(self.model, self.space)
        out = _Sums(phi=phi, G=np.zeros((k, k)), g=np.zeros(k), ss=0.0, n=0)
        for number, item in enumerate(self.chunks()):
            q, y = (
                _points(item, f"data= chunk {number}")
                if _is_points(item)
                else cast("tuple[ArrayLike, ArrayLike]", item)
            )
            qa, ya = np.asarray(q, dtype=float), np.asarray(y, dtype=float)
            if qa.ndim != 2 or ya.shape != (len(qa), 3) or not (np.all(np.isfinite(qa)) and np.all(np.isfinite(ya))):
                raise DataError(
                    f"data= chunk {number}: q {qa.shape} and positions {ya.shape} must be finite, (c, n) and (c, 3)"
                )
            p, J = stacked_positions(chain, qa[None], phi[None], self.idx)
            assert J is not None
            r = (ya - p[0]).ravel()
            Js = J[0].reshape(-1, k) * self.scales
            out.G += Js.T @ Js
            out.g += Js.T @ r
            out.ss += float(r @ r)
            out.n += len(qa)
        prior = self.D * (phi[self.idx] - self.mu)
        out.cost = 0.5 * (out.ss + float(prior @ prior))
        return out

    def step(self, s: _Sums) -> NDArray[np.float64]:
        """The Gauss-Newton step in scaled units (k,), the prior rows added to the normal equations."""
        Ds = self.D * self.scales
        G = s.G + np.diag(Ds**2)
        g = s.g - Ds * self.D * (s.phi[self.idx] - self.mu)
        return np.asarray(np.linalg.solve(G, g), dtype=np.float64)

    def trial(self, s: _Sums, z: NDArray[np.float64], t: float) -> _Sums:
        phi = s.phi.copy()
        phi[self.idx] += t * z * self.scales
        return self.sums(phi)


def _solve(f: _Fit, s: _Sums, xtol: float, ftol: float, max_iterations: int) -> tuple[_Sums, str, int]:
    """Gauss-Newton from ``s``: the step halved while it raises the cost; the final sums, status and iterations."""
    for it in range(1, max_iterations + 1):
        z, t = f.step(s), 1.0
        slack = ROUNDING * 3 * s.n * abs(s.cost)  # identify's: a cost within rounding is no higher
        while True:
            new = f.trial(s, z, t)
            if np.isfinite(new.cost) and (new.cost <= s.cost + slack or np.linalg.norm(t * z) < xtol):
                break
            t *= 0.5
            if t < MIN_STEP:
                return s, "stalled", it
        c0, s = s.cost, new
        if np.linalg.norm(t * z) < xtol or (c0 > 0 and -slack <= c0 - s.cost <= ftol * c0):
            return s, "converged", it
    return s, "max_iterations", max_iterations


def _reduced(f: _Fit, s: _Sums, rank_tol: float) -> tuple[_Fit, _Sums]:
    """The problem and the first pass's sums on the base set only (``unidentifiable="reduce"``).

    The base set is :func:`~robotcal.identification.analyze_jacobian`'s of a square root ``R`` of the
    scaled normal equations (``R^T R = G``, k x k): a pivoted QR and the singular values depend on the
    Jacobian's columns only through ``G``, so it is the decision ``identify`` makes on the whole Jacobian."""
    ev, V = np.linalg.eigh(s.G)
    R = np.sqrt(np.maximum(ev, 0.0))[:, None] * V.T
    names = [f.space.names[i] for i in f.idx]
    report = analyze_jacobian(R / f.scales, names, f.scales, s.n, rank_tol=rank_tol)
    keep = [names.index(n) for n in report.base]
    if len(keep) == len(names):
        return f, s
    if not keep:
        raise DataError(f"these {s.n} poses determine none of {', '.join(names)}")
    D = _combined_rows(f.D, names, keep, report.combinations)
    f = replace(f, idx=[f.idx[i] for i in keep], scales=f.scales[keep], D=D, mu=f.mu[keep])
    prior = f.D * (s.phi[f.idx] - f.mu)
    out = _Sums(phi=s.phi, G=s.G[np.ix_(keep, keep)], g=s.g[keep], ss=s.ss, n=s.n)
    out.cost = 0.5 * (out.ss + float(prior @ prior))
    return f, out


def _combined_rows(
    D: NDArray[np.float64], names: list[str], keep: list[int], combinations: Mapping[str, Mapping[str, float]]
) -> NDArray[np.float64]:
    """The kept parameters' prior rows ``sigma / tau`` (K,), each base parameter's that of the combination it stands
    for, as ``identify``'s (:meth:`~robotcal.identification.PriorState.std`): 0 where a term has no prior."""
    out = D[keep].copy()
    with np.errstate(divide="ignore"):
        std = np.where(D > 0, 1.0 / D, np.inf)  # in units of sigma
    for j, i in enumerate(keep):
        row = combinations.get(names[i], {})
        if out[j] > 0 and row:
            out[j] = 1.0 / combined_std(std[i], list(row.values()), [std[names.index(h)] for h in row])
    return out


def identify_chunked(
    model: RobotModel, data: Measurements | tuple[ArrayLike, ArrayLike] | Chunks, parameters: str | Sequence[str] = "d*",
    *, chunk: int = CHUNK_POSES, prior: str = "off", param_scales: Mapping[str, float] | None = None,
    noise_sigma: float | None = None, xtol: float = 1e-8, ftol: float = 1e-14, max_iterations: int = 50,
    rank_tol: float = RANK_TOL, unidentifiable: str = "error",
) -> BatchResult:  # fmt: skip
    """Identify from any number of tool points in memory bounded by ``chunk``: ``identify``'s fit, chunked.

    Parameters
    ----------
    model : RobotModel
        The nominal robot (the start).
    data : Measurements, (q (N, n), positions (N, 3)), or callable
        The measured poses (tool-frame origin, m); a callable returns a new iterable of
        ``(q, positions)`` or Measurements chunks at each call (one call per pass over the data), such as
        the :class:`~robotcal.io.CsvStream` of :func:`robotcal.io.stream_csv`.
    parameters : str or sequence of str
        The fitted selection (``select_parameters``).
    chunk : int
        Poses per chunk when ``data`` is arrays or Measurements.
    prior, param_scales, noise_sigma, xtol, ftol, max_iterations, rank_tol
        As :func:`~robotcal.identification.identify_batch`.
    unidentifiable : {"error", "reduce"}
        Poses that cannot determine every fitted parameter: refused, or (``"reduce"``) the parameters
        outside the base set of the first pass are held at nominal, as ``identify`` holds them; the
        result's ``names`` are those fitted.

    Returns
    -------
    BatchResult
        Of one robot (R = 1): its values, posterior std, status, iterations, RMS residual and noise.

    Raises
    ------
    DataError
        Malformed data or chunks, too few poses (3 N must exceed k), an unsupported prior; an
        IdentifiabilityError-like DataError when the poses cannot determine the fitted parameters.
    """
    space = ParameterSpace.from_model(model)
    idx = sorted(select_parameters(space, parameters))
    D = _prior_rows(space, idx, prior, param_scales, noise_sigma)
    f = _Fit(model=model, space=space, idx=idx, scales=space.scales[idx], D=D, mu=space.nominal[idx],
             chunks=_source(data, chunk))  # fmt: skip
    if unidentifiable not in ("error", "reduce"):
        raise DataError(f"unidentifiable= must be 'error' or 'reduce', got {unidentifiable!r}")
    s = f.sums(space.nominal.copy())
    if 3 * s.n <= len(idx):
        raise DataError(f"{s.n} poses give {3 * s.n} equations, not more than the {len(idx)} parameters; add poses")
    if unidentifiable == "reduce":
        f, s = _reduced(f, s, rank_tol)
    ev = np.linalg.eigvalsh(s.G)
    if not np.sqrt(max(ev[0], 0.0)) > BASE_MARGIN * rank_tol * np.sqrt(ev[-1]):
        raise DataError(f"these {s.n} poses cannot determine every one of {', '.join(space.names[i] for i in f.idx)}")
    s, status, iterations = _solve(f, s, xtol, ftol, max_iterations)
    return _result(f, s, status, iterations, prior, noise_sigma)


def _result(f: _Fit, s: _Sums, status: str, iterations: int, prior: str, noise_sigma: float | None) -> BatchResult:
    """The BatchResult (R = 1) of the final sums: values, posterior std, status, RMS residual and noise."""
    idx, D, k = f.idx, f.D, len(f.idx)
    sigma = noise_sigma if noise_sigma is not None else float(np.sqrt(s.ss / (3 * s.n - k)))
    cov = np.linalg.inv(s.G + np.diag((D * f.scales) ** 2)) * np.outer(f.scales, f.scales) * sigma**2
    names = tuple(f.space.names[i] for i in idx)
    info: dict[str, Any] = {"rule": prior}
    if prior == "fixed":
        assert noise_sigma is not None
        info.update(noise_sigma=noise_sigma, scales={n: float(noise_sigma / d) for n, d in zip(names, D)})
    return BatchResult(
        names=names, identified=s.phi[idx][None], parameters=s.phi[None], std=np.sqrt(np.diag(cov))[None],
        status=(status,), iterations=np.array([iterations]), rms=np.array([np.sqrt(s.ss / s.n)]),
        noise_sigma=np.array([sigma]), prior=info,
    )  # fmt: skip
