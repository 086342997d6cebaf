r"""Choosing the poses to calibrate from.

Two ways: pick evenly spread samples of a recorded trajectory (as the paper does), or *design*
the poses, choosing from a pool of candidates the set that maximises an observability index
(see :mod:`robotcal.identification._identifiability`): greedy addition, then exchange passes in the manner of
DETMAX (Mitchell, 1974) that swap a chosen pose for a candidate while that improves the index.

Near-singular poses are rejected from both (:mod:`robotcal.kinematics._sampling`, which also
draws the random candidates: :func:`candidate_poses`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, blas_threads
from robotcal.identification import RANK_TOL, IdentifiabilityReport, analyze_jacobian, observability_indices
from robotcal.kinematics import (
    MIN_SIGMA_RATIO,
    compile_chain,
    far_from_singular,
    parameter_jacobian,
)
from robotcal.measure import Measurements
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace, select_parameters

CRITERIA = ("O1", "O2", "O3", "O4", "O5")


def select_from_trajectory(
    model: RobotModel, data: Measurements, count: int = 14, *, min_sigma_ratio: float = MIN_SIGMA_RATIO
) -> NDArray[np.intp]:
    """Pick ``count`` non-singular samples spread evenly over a recorded trajectory.

    Parameters
    ----------
    model : RobotModel
        The model being calibrated (its nominal kinematics judge singularity).
    data : Measurements
        Recorded trajectory, in time order.
    count : int
        Number of poses to pick.
    min_sigma_ratio : float
        Samples with ``sigma_min < min_sigma_ratio * characteristic_length(model)`` are rejected.

    Returns
    -------
    ndarray of int, shape (count,)
        Indices into ``data``, increasing, evenly spaced over the accepted samples.

    Raises
    ------
    DataError
        If fewer than ``count`` samples are far enough from singularities.
    """
    if count < 1:
        raise DataError(f"pose count must be at least 1, got {count}")
    mask, floor = far_from_singular(model, data.q, min_sigma_ratio)
    ok = np.flatnonzero(mask)
    if ok.size < count:
        raise DataError(
            f"only {ok.size} of {len(data)} samples are away from singular configurations "
            f"(sigma_min of the position Jacobian >= {floor:.3g} m/rad); {count} are needed"
        )
    pick = np.round(np.linspace(0, ok.size - 1, count)).astype(int)
    return ok[pick]


def filter_candidates(
    model: RobotModel, q: ArrayLike, *, min_sigma_ratio: float = MIN_SIGMA_RATIO
) -> NDArray[np.float64]:
    """The configurations of ``q`` (C, n) away from singularities; raises if none is."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    ok, floor = far_from_singular(model, q, min_sigma_ratio)
    if not ok.any():
        raise DataError(f"every one of the {len(q)} candidate poses is near-singular (sigma_min < {floor:.3g} m/rad)")
    return q[ok]


@dataclass(frozen=True, kw_only=True)
class PoseDesign:
    """Poses chosen by :func:`design_poses`.

    Attributes
    ----------
    q : ndarray, shape (K, n)
        The chosen configurations, rad or m.
    indices : ndarray of int, shape (K,)
        Their rows in the candidate pool.
    criterion : str
        The index maximised (O1-O5).
    value : float
        Its value for the chosen set.
    observability : dict of str to float
        All five indices for the chosen set.
    names : list of str
        The base parameters designed for (the identifiable set over the whole pool).
    unidentifiable : list of str
        Parameters asked for that no choice of poses from this pool can determine.
    greedy_value : float
        The index after the greedy additions, before the exchange passes.
    swaps, passes : int
        Exchanges made, and exchange passes run.
    """

    q: NDArray[np.float64]
    indices: NDArray[np.intp]
    criterion: str
    value: float
    observability: dict[str, float]
    names: list[str]
    unidentifiable: list[str] = field(default_factory=list)
    greedy_value: float = 0.0
    swaps: int = 0
    passes: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "criterion": self.criterion,
            "value": self.value,
            "greedy_value": self.greedy_value,
            "swaps": self.swaps,
            "passes": self.passes,
            "observability": dict(self.observability),
            "parameters": list(self.names),
            "unidentifiable": list(self.unidentifiable),
            "indices": self.indices.tolist(),
            "q": self.q.tolist(),
        }


def _criterion_values(M: NDArray[np.float64], criterion: str, n_poses: int) -> NDArray[np.float64]:
    """Index of information matrices M (..., k, k) (M = J^T J of the scaled Jacobian)."""
    lam = np.linalg.eigvalsh(M)
    s = np.sqrt(np.clip(lam, 0.0, None))  # ascending singular values
    smin, smax = s[..., 0], s[..., -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        if criterion == "O1":  # monotone in log det for fixed m: compare in logs
            return np.sum(np.log(np.maximum(s, 1e-300)), axis=-1) / s.shape[-1] - 0.5 * np.log(n_poses)
        if criterion == "O2":
            return np.where(smax > 0, smin / smax, 0.0)
        if criterion == "O3":
            return smin
        if criterion == "O4":
            return np.where(smax > 0, smin**2 / smax, 0.0)
        return 1.0 / np.sum(1.0 / np.maximum(s, 1e-300), axis=-1)


def design_poses(
    model: RobotModel,
    candidates: ArrayLike,
    count: int,
    parameters: str | Sequence[str] = "all",
    *,
    criterion: str = "O1",
    use_orientation: bool = False,
    max_passes: int = 50,
    rank_tol: float = RANK_TOL,
) -> PoseDesign:
    """Choose ``count`` of the candidate poses that maximise an observability index.

    Parameters
    ----------
    model : RobotModel
        The model to be calibrated (nominal kinematics).
    candidates : array_like, shape (C, n)
        Candidate configurations (see :func:`candidate_poses`, or a recorded trajectory's ``q``).
    count : int
        Number of poses K to choose.
    parameters : str or sequence of str
        Parameters the poses should determine; the design uses their identifiable base set
        over the whole pool.
    criterion : {'O1', 'O2', 'O3', 'O4', 'O5'}
    use_orientation : bool
        Design for 6-DoF measurements (position and orientation) instead of positions.
    max_passes : int
        Upper bound on exchange passes.
    rank_tol : float

    Returns
    -------
    PoseDesign

    Raises
    ------
    DataError
        Unknown criterion, a pool smaller than ``count``, or poses that cannot determine the
        base set (``count`` too small).
    """
    cand = _checked_candidates(model, candidates, count, criterion)
    C = len(cand)
    with blas_threads(C * (6 if use_orientation else 3) * len(ParameterSpace.from_model(model))):  # small solves
        info, pool = _information(model, cand, parameters, use_orientation, rank_tol)
        k, d = info.k, info.d
        if count * d < k:
            raise DataError(f"{count} poses give {count * d} equations, fewer than the {k} identifiable parameters")
        chosen, M, free = info.greedy(count, criterion)
        value = float(_criterion_values(M, criterion, count))
        greedy_value = value
        chosen, M, value, swaps, passes = info.exchange(chosen, M, free, value, criterion, max_passes)
    reg = info.reg
    sv = np.sqrt(np.clip(np.linalg.eigvalsh(M - reg), 0.0, None))[::-1]
    obs = observability_indices(sv, count)
    if obs["O3"] <= rank_tol * sv[0]:
        raise DataError(f"{count} poses from this pool cannot determine the {k} identifiable parameters; choose more")
    return _pose_design(cand, chosen, criterion, obs, pool, greedy_value, swaps, passes)


def _checked_candidates(model: RobotModel, candidates: ArrayLike, count: int, criterion: str) -> NDArray[np.float64]:
    """The candidate poses as a finite (C, n) array, after checking ``criterion`` and ``count`` (1..C)."""
    if criterion not in CRITERIA:
        raise DataError(f"unknown criterion {criterion!r}; use one of {', '.join(CRITERIA)}")
    cand = np.atleast_2d(np.asarray(candidates, dtype=float))
    if cand.ndim != 2 or cand.shape[1] != model.n_joints or not np.all(np.isfinite(cand)):
        raise DataError(f"candidate poses must be finite with shape (C, {model.n_joints}), got {cand.shape}")
    C = len(cand)
    if count < 1 or count > C:
        raise DataError(f"cannot choose {count} poses from a pool of {C} candidates")
    return cand


def _pose_design(
    cand: NDArray[np.float64],
    chosen: Sequence[int],
    criterion: str,
    obs: dict[str, float],
    pool: IdentifiabilityReport,
    greedy_value: float,
    swaps: int,
    passes: int,
) -> PoseDesign:
    """The record of the poses ``chosen`` from ``cand``; an O1 ``greedy_value`` (its log) is given as the index."""
    order = np.array(chosen)
    return PoseDesign(
        q=cand[order],
        indices=order,
        criterion=criterion,
        value=obs[criterion],
        observability=obs,
        names=list(pool.base),
        unidentifiable=list(pool.unidentifiable),
        greedy_value=float(np.exp(greedy_value)) if criterion == "O1" else greedy_value,
        swaps=swaps,
        passes=passes,
    )


@dataclass(frozen=True)
class _Information:
    """The candidates' scaled Jacobians A (C, d, k) on the pool's base set, and G_c = A_c^T A_c."""

    A: NDArray[np.float64]
    G: NDArray[np.float64]
    reg: NDArray[np.float64]  # a tiny ridge that keeps the first information matrices invertible

    @property
    def k(self) -> int:
        return int(self.A.shape[2])

    @property
    def d(self) -> int:
        return int(self.A.shape[1])

    def scores(self, base: NDArray[np.float64], n_poses: int, criterion: str) -> NDArray[np.float64]:
        """The index of ``base + G_c`` for every candidate c."""
        A, k, d, C = self.A, self.k, self.d, len(self.A)
        if criterion != "O1":
            return _criterion_values(base + self.G, criterion, n_poses)
        # log det(base + A_c^T A_c) = log det(base) + log det(I + A_c base^-1 A_c^T): d x d, not k x k
        L = np.linalg.cholesky(base)
        X = np.linalg.solve(L, A.transpose(2, 0, 1).reshape(k, -1))  # L^-1 A_c^T, all c at once
        X = X.reshape(k, C, d).transpose(1, 2, 0)  # rows of A_c L^-T
        B = np.eye(d) + np.einsum("cik,cjk->cij", X, X)
        logdet_base = 2.0 * np.sum(np.log(np.diag(L)))
        # O1 = (prod sigma)^(1/k) / sqrt(m), and prod sigma = sqrt(det): hence 2 k
        return (logdet_base + np.linalg.slogdet(B)[1]) / (2 * k) - 0.5 * np.log(n_poses)

    def greedy(self, count: int, criterion: str) -> tuple[list[int], NDArray[np.float64], NDArray[np.bool_]]:
        """Add, one at a time, the candidate that most raises the index: chosen, information, free mask."""
        chosen: list[int] = []
        M = self.reg.copy()
        free = np.ones(len(self.A), dtype=bool)
        for step in range(count):
            vals = self.scores(M, step + 1, criterion)
            vals[~free] = -np.inf
            c = int(np.argmax(vals))
            chosen.append(c)
            free[c] = False
            M = M + self.G[c]
        return chosen, M, free

    def exchange(
        self,
        chosen: list[int],
        M: NDArray[np.float64],
        free: NDArray[np.bool_],
        value: float,
        criterion: str,
        max_passes: int,
    ) -> tuple[list[int], NDArray[np.float64], float, int, int]:
        """Swap chosen poses for better free ones until a pass changes nothing: chosen, M, value, swaps, passes."""
        count, G = len(chosen), self.G
        swaps = passes = 0
        for passes in range(1, max_passes + 1):  # noqa: B007 (the count is reported after the loop)
            improved = False
            for pos in range(count):
                out = chosen[pos]
                M_out = M - G[out]
                vals = self.scores(M_out, count, criterion)
                vals[~free] = -np.inf
                c = int(np.argmax(vals))
                if vals[c] > value + 1e-12 * max(abs(value), 1.0):
                    chosen[pos] = c
                    free[c], free[out] = False, True
                    M = M_out + G[c]
                    value = float(vals[c])
                    swaps += 1
                    improved = True
            if not improved:
                break
        return chosen, M, value, swaps, passes


def _information(
    model: RobotModel,
    cand: NDArray[np.float64],
    parameters: str | Sequence[str],
    use_orientation: bool,
    rank_tol: float,
) -> tuple[_Information, IdentifiabilityReport]:
    """The candidates' information on the identifiable base set of ``parameters`` over the whole pool."""
    C = len(cand)
    space = ParameterSpace.from_model(model)  # the robot's parameters, the device frame, the markers
    idx = select_parameters(space, parameters)
    names = [space.names[i] for i in idx]
    rows = slice(0, 6) if use_orientation else slice(0, 3)
    _, J = parameter_jacobian(compile_chain(model, space), cand)
    A = J[:, rows][:, :, idx] * space.scales[idx]  # (C, d, k)
    d = A.shape[1]
    pool = analyze_jacobian(A.reshape(C * d, -1), names, np.ones(len(idx)), C, rank_tol)
    keep = [names.index(b) for b in pool.base]
    A = A[:, :, keep]
    k = len(keep)
    G = np.einsum("cdi,cdj->cij", A, A)  # per-candidate information (C, k, k)
    reg = 1e-12 * np.trace(G.sum(axis=0)) / k * np.eye(k)
    return _Information(A, G, reg), pool
