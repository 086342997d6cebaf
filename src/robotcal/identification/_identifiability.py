r"""What the data can and cannot determine: rank, observability indices and the base set.

Everything here works on the identification Jacobian with each column multiplied by its
parameter's *scale* (nominal uncertainty: 1 mm for lengths, 1 mrad for angles, see
:mod:`robotcal.model._robot`), so every column says by how many metres one nominal uncertainty of its
parameter moves the measured point. With singular values :math:`\sigma_1 \ge \dots \ge
\sigma_L` of that matrix (L parameters, m poses) the observability indices are

* :math:`O_1 = (\sigma_1 \sigma_2 \cdots \sigma_L)^{1/L} / \sqrt{m}` (Borm and Menq),
* :math:`O_2 = \sigma_L / \sigma_1` (inverse condition number, Driels and Pathre),
* :math:`O_3 = \sigma_L` (minimum singular value, Nahvi and Hollerbach),
* :math:`O_4 = \sigma_L^2 / \sigma_1` (noise amplification, Nahvi and Hollerbach),
* :math:`O_5 = 1 / \sum_i 1/\sigma_i` (Sun and Hollerbach).

Numerical rank
    A singular value counts when it exceeds :data:`BASE_MARGIN` ``* rank_tol`` times the
    largest (1e-6 by default: a margin of 100 above the solver's cutoff :data:`RANK_TOL`);
    directions below that are not identifiable from these poses.
    Once the noise level is known (after a first fit), a direction must also exceed the noise:
    one whose singular value is below it would be determined no better than its nominal
    uncertainty.
Base set
    A QR factorisation with column pivoting of the scaled Jacobian orders the parameters by how
    much new information each adds; the first ``rank`` form the base set, the rest are held at
    their nominal values; while the chosen columns' own smallest singular value is below the
    floor, the last of them is dropped too. Near-ties are broken in favour of the earlier parameter, so the same
    data give the same base set whatever the rounding. Each base parameter then estimates itself plus a linear combination
    of the held ones (``combinations``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg.lapack as _lapack
from numpy.typing import ArrayLike, NDArray

RANK_TOL = 1e-8
"""Relative singular-value floor of the numerical rank."""

TIE_BREAK = 1e-6
"""Columns whose norms agree to this relative precision are pivoted in model order."""

BASE_MARGIN = 100.0
"""The base set's columns must have their own smallest scaled singular value above
``BASE_MARGIN * rank_tol`` times the largest: a margin above the solver's cutoff, so that a
direction admitted here cannot collapse below the cutoff at the solution."""

DESCRIBE_TOL = 0.01
"""Terms of a combination below this (SI: m per m, rad per rad, or per nominal uncertainty)
are left out of :meth:`IdentifiabilityReport.describe`, which is for people."""

COMBINATION_TOL = 1e-6
"""Coefficients (scaled units) below this are left out of the reported combinations."""


def observability_indices(singular_values: ArrayLike, n_poses: int) -> dict[str, float]:
    """The observability indices O1-O5 of a scaled Jacobian's singular values.

    Parameters
    ----------
    singular_values : sequence of float, shape (L,)
        Singular values, any order, m per nominal uncertainty.
    n_poses : int
        Number of poses m.

    Returns
    -------
    dict
        ``{"O1": ..., "O2": ..., "O3": ..., "O4": ..., "O5": ...}``; all 0 when a singular
        value is 0.
    """
    s = np.sort(np.asarray(singular_values, dtype=float))[::-1]
    if s.size == 0 or s[-1] <= 0:
        return {k: 0.0 for k in ("O1", "O2", "O3", "O4", "O5")}
    return {
        "O1": float(np.exp(np.mean(np.log(s))) / np.sqrt(n_poses)),
        "O2": float(s[-1] / s[0]),
        "O3": float(s[-1]),
        "O4": float(s[-1] ** 2 / s[0]),
        "O5": float(1.0 / np.sum(1.0 / s)),
    }


@dataclass(frozen=True, kw_only=True)
class IdentifiabilityReport:
    """Identifiability of a parameter set from a set of poses.

    Attributes
    ----------
    names : list of str
        The parameters asked for, shape (k,).
    singular_values : ndarray, shape (k,)
        Singular values of the scaled Jacobian of all k parameters, m per nominal uncertainty.
    rank : int
        Numerical rank (``rank_tol`` relative to the largest singular value).
    rank_tol : float
    base : list of str
        Identifiable base set (model order).
    unidentifiable : list of str
        Parameters outside it, held at nominal.
    combinations : dict of str to dict of str to float
        For each base parameter, the held parameters its estimate absorbs and the SI
        coefficients: the base parameter estimates ``p_b + sum_j c_bj (p_j - nominal_j)``.
    condition_number : float
        sigma_max / sigma_min of the base set's scaled Jacobian.
    observability : dict of str to float
        O1-O5 of the base set's scaled Jacobian.
    n_poses, n_equations : int
    """

    names: list[str]
    singular_values: NDArray[np.float64]
    rank: int
    rank_tol: float
    base: list[str]
    unidentifiable: list[str]
    combinations: dict[str, dict[str, float]] = field(default_factory=dict)
    condition_number: float = float("inf")
    observability: dict[str, float] = field(default_factory=dict)
    n_poses: int = 0
    n_equations: int = 0

    @property
    def full_rank(self) -> bool:
        return not self.unidentifiable

    def to_dict(self) -> dict[str, Any]:
        return {
            "parameters": list(self.names),
            "n_poses": self.n_poses,
            "n_equations": self.n_equations,
            "rank": self.rank,
            "rank_tol": self.rank_tol,
            "singular_values": [float(v) for v in self.singular_values],
            "condition_number": float(self.condition_number) if np.isfinite(self.condition_number) else None,
            "observability": dict(self.observability),
            "base": list(self.base),
            "unidentifiable": list(self.unidentifiable),
            "combinations": {b: dict(c) for b, c in self.combinations.items()},
        }

    def describe(self) -> str:
        """One paragraph for people: what is lost and where it goes."""
        if self.full_rank:
            return f"all {len(self.names)} parameters are identifiable (condition number {self.condition_number:.3g})"
        parts, small = [], False
        for b, combo in self.combinations.items():
            shown = {j: c for j, c in combo.items() if abs(c) >= DESCRIBE_TOL}
            small = small or len(shown) < len(combo)
            if shown:
                parts.append(f"{b} " + " ".join(f"{'+' if c >= 0 else '-'} {abs(c):.3g} {j}" for j, c in shown.items()))
        text = (
            f"{len(self.unidentifiable)} of {len(self.names)} parameters cannot be identified from these data "
            f"(rank {self.rank}): {', '.join(self.unidentifiable)}; they are held at nominal"
        )
        if parts:
            text += "; the base parameters estimate " + "; ".join(parts)
        if small:
            text += f" (terms below {DESCRIBE_TOL:g} left out; the report's `combinations` hold every term)"
        return text


def _pivot_order(M: NDArray[np.float64]) -> NDArray[np.intp]:
    """The column order of a pivoted QR of ``M`` (LAPACK's geqp3, called directly: only the pivots are wanted)."""
    m, n = M.shape
    if m == 0 or n == 0:
        return np.arange(n)
    jpvt, info = _lapack.dgeqp3(M, lwork=2 * n + (n + 1) * 64)[1::3]
    if info != 0:
        raise np.linalg.LinAlgError(f"the pivoted QR failed (LAPACK info {info})")
    return np.asarray(jpvt, dtype=np.intp) - 1


def _beyond(As: NDArray[np.float64], chosen: list[int], cols: list[int]) -> NDArray[np.float64]:
    """What the columns ``cols`` of ``As`` add beyond the span of the columns ``chosen``: their coordinates in
    its orthogonal complement (rows of ``Q^T As[:, cols]`` below those of a QR of ``As[:, chosen]``)."""
    left = As[:, cols]
    if not chosen:
        return left
    qr, tau, _, info = _lapack.dgeqrf(As[:, chosen])
    out, _, info2 = _lapack.dormqr("L", "T", qr[:, : len(tau)], tau, left, lwork=max(1, 64 * len(cols)))
    if info or info2:
        raise np.linalg.LinAlgError(f"the QR of the chosen columns failed (LAPACK info {info or info2})")
    return np.asarray(out[min(len(chosen), len(out)) :])


def _qr_order(As: NDArray[np.float64], chosen: list[int], cols: list[int]) -> list[int]:
    """``cols`` in the order of a pivoted QR of what they add beyond the columns ``chosen``."""
    if not cols:
        return []
    return [cols[i] for i in _pivot_order(_beyond(As, chosen, cols))]


def smallest_singular_value(M: NDArray[np.float64]) -> float:
    """The smallest singular value of ``M`` (m, k), 0 for no column or row."""
    return float(np.linalg.svd(M, compute_uv=False)[-1]) if M.size else 0.0


def _pivots(
    As: NDArray[np.float64], tiebreak: NDArray[np.float64], first: list[int], floor: float, keep: Sequence[int] = ()
) -> tuple[NDArray[np.intp], NDArray[Any] | None]:
    """Column order of a pivoted QR of ``As * tiebreak``: the columns ``first`` ahead when they clear the floor,
    then as many of the columns ``keep`` as clear it with them, then the others; and the singular values of
    ``As``'s leading columns in that order when every kept one cleared it (else None)."""
    chosen = list(first) if first and smallest_singular_value(As[:, first]) > floor else []
    kept = [i for i in keep if i not in chosen]
    sv = np.linalg.svd(As[:, chosen + kept], compute_uv=False) if kept else None
    if sv is not None and sv[-1] > floor:
        chosen += kept  # every kept column clears the floor: their order among themselves changes nothing
    else:
        sv = None
        order = _qr_order(As * tiebreak, chosen, kept)
        m = len(order) - 1
        while m > 0 and smallest_singular_value(As[:, chosen + order[:m]]) <= floor:
            m -= 1  # the longest leading run of the kept columns that the data still determine
        chosen += order[: max(m, 0)]
    rest = [i for i in range(As.shape[1]) if i not in chosen]
    return np.array(chosen + _qr_order(As * tiebreak, chosen, rest), dtype=np.intp), sv


def _combinations(
    As: NDArray[np.float64], names: list[str], scales: NDArray[np.float64], base_idx: list[int], lost_idx: list[int]
) -> dict[str, dict[str, float]]:
    """For each base parameter, the held ones its estimate absorbs and the SI coefficients: the least-squares
    solution of ``As[:, base] X = As[:, lost]`` (the base columns have full rank: they clear the floor), by a QR."""
    combos: dict[str, dict[str, float]] = {}
    if not (lost_idx and base_idx):
        return combos
    B = As[:, base_idx]
    kb = len(base_idx)
    qr, tau, _, _ = _lapack.dgeqrf(B)
    QtH = _lapack.dormqr("L", "T", qr, tau, As[:, lost_idx], lwork=max(1, 64 * len(lost_idx)))[0]
    X, info = _lapack.dtrtrs(qr[:kb], QtH[:kb], lower=0)
    if info != 0:  # a base column without a pivot (cannot happen above the floor): the minimum-norm solution
        X = np.linalg.lstsq(B, As[:, lost_idx], rcond=None)[0]
    for bi, b in enumerate(base_idx):
        row = {}
        for li, j in enumerate(lost_idx):
            if abs(X[bi, li]) > COMBINATION_TOL:
                row[names[j]] = float(X[bi, li] * scales[b] / scales[j])
        if row:
            combos[names[b]] = row
    return combos


def _base_columns(
    As: NDArray[np.float64], names: list[str], rank: int, floor: float, first: Sequence[str], keep: Sequence[str]
) -> tuple[list[int], list[int], NDArray[Any] | None]:
    """The base set's columns and the held ones (sorted), of a scaled Jacobian of numerical rank ``rank``, and
    the base columns' singular values where they were computed (None when every column is in the base)."""
    k = len(names)
    if rank == k:
        return list(range(k)), [], None
    # Redundant columns often have equal norms (d1 and base_z); the pivot choice between them
    # must not hang on rounding, so near-ties (within 1e-6) go to the earlier parameter.
    tiebreak = 1.0 + TIE_BREAK * (k - np.arange(k)) / k
    index = lambda group: [names.index(n) for n in group if n in names]  # noqa: E731
    piv, lead = _pivots(As, tiebreak, index(first), floor, index(keep))
    # The chosen columns' own smallest singular value must clear the floor too: pivoted QR
    # can pick columns that are worse conditioned among themselves than the rank suggests.
    # (Those of the leading columns, when every kept one cleared the floor, are known already.)
    sv: NDArray[Any] = (
        lead
        if lead is not None and len(lead) == rank
        else (np.linalg.svd(As[:, piv[:rank]], compute_uv=False) if rank else np.zeros(0))
    )
    while rank > 0 and sv[-1] <= floor:
        rank -= 1
        sv = np.linalg.svd(As[:, piv[:rank]], compute_uv=False) if rank else np.zeros(0)
    return sorted(piv[:rank].tolist()), sorted(piv[rank:].tolist()), sv


def _equalised(As: NDArray[np.float64], groups: Sequence[NDArray[np.bool_]] | None) -> NDArray[np.float64]:
    """``As`` with each group's rows divided by that group's largest singular value (unchanged for one group)."""
    if not groups or len(groups) < 2 or not As.shape[1]:
        return As
    out = np.array(As)
    for g in groups:
        if g.any():
            top = np.linalg.norm(As[g], 2)
            if top > 0:
                out[g] /= top
    return out


def analyze_jacobian(
    A: NDArray[np.float64],
    names: Sequence[str],
    scales: NDArray[np.float64],
    n_poses: int,
    rank_tol: float = RANK_TOL,
    noise_floor: float = 0.0,
    first: Sequence[str] = (),
    keep: Sequence[str] = (),
    groups: Sequence[NDArray[np.bool_]] | None = None,
) -> IdentifiabilityReport:
    """Identifiability of the parameters of a (whitened) identification Jacobian.

    Parameters
    ----------
    A : ndarray, shape (m_eq, k)
        Jacobian of the measurements with respect to the parameters, SI.
    names : sequence of str, shape (k,)
    scales : ndarray, shape (k,)
        Nominal uncertainty of each parameter (SI).
    n_poses : int
    rank_tol : float
    noise_floor : float
        Absolute singular-value floor, m per nominal uncertainty: with the residual noise level
        here, a direction whose singular value is below it would be determined no better than
        its nominal uncertainty (standard error above one scale unit).
    first : sequence of str
        Parameters that enter the base set before the others when they are determined by
        themselves (the nuisance parameters of the measurement set-up: a plane's offset rather
        than the base frame's translation that it can stand for).
    keep : sequence of str
        The base set so far: after ``first``, these stay in the base set as long as the data
        determine them (with ``first``, above the floor), ahead of the others. Among columns
        the data cannot tell apart (d2, d3 and d4 on parallel axes), which one is held is then
        decided once, not again by rounding or by the as-built errors at each solution.
    groups : sequence of ndarray of bool, shape (m_eq,) each, optional
        The equations of each measured quantity (positions, orientations, ...). Rank is then
        judged with every quantity's rows scaled to the same largest singular value: a direction
        one quantity determines counts however much more another quantity weighs.

    Returns
    -------
    IdentifiabilityReport
    """
    names = list(names)
    k = len(names)
    As = A * scales
    if not np.all(np.isfinite(As)):
        raise ValueError("Jacobian has non-finite entries")
    shown = triangle(As)  # rank on the equalised rows, figures on the Jacobian as it is; each by its triangle
    As = shown if (equalised := _equalised(As, groups)) is As else triangle(equalised)
    s: NDArray[Any] = np.linalg.svd(shown, compute_uv=False) if k else np.zeros(0)
    s_rank = s if As is shown else (np.linalg.svd(As, compute_uv=False) if k else np.zeros(0))
    floor = max(BASE_MARGIN * rank_tol * s_rank[0], noise_floor) if s_rank.size else 0.0
    rank = int(np.sum(s_rank > floor)) if s_rank.size and s_rank[0] > 0 else 0
    base_idx, lost_idx, sv = _base_columns(As, names, rank, floor, first, keep)
    combos = _combinations(As, names, scales, base_idx, lost_idx)
    # the base columns' singular values, where they are already known (a column order changes none of them)
    known = None if As is not shown else (s if not lost_idx else sv)
    return _report(names, s, rank_tol, base_idx, lost_idx, combos, shown, n_poses, known, len(A))


def triangle(As: NDArray[np.float64]) -> NDArray[np.float64]:
    """The triangle R (k, k) of a QR of a tall ``As`` (m, k), else ``As``: ``As = Q R`` with orthonormal columns
    of Q, so any of its columns have the same singular values, pivoted QR and least squares in R's k rows."""
    m, k = As.shape
    if not m > k > 0:
        return As
    qr, _, _, info = _lapack.dgeqrf(As)  # LAPACK's geqrf called directly: numpy's qr costs twice as much here
    if info != 0:
        raise np.linalg.LinAlgError(f"the QR failed (LAPACK info {info})")
    return np.triu(qr[:k])


def _report(
    names: list[str],
    s: NDArray[Any],
    rank_tol: float,
    base_idx: list[int],
    lost_idx: list[int],
    combos: dict[str, dict[str, float]],
    shown: NDArray[np.float64],
    n_poses: int,
    known: NDArray[Any] | None = None,
    n_equations: int | None = None,
) -> IdentifiabilityReport:
    """The report, with the condition number and indices of the scaled Jacobian ``shown`` (m_eq, k, or its
    triangle :func:`triangle` of ``n_equations`` rows) on the base set (``known``: its singular values there,
    when computed already)."""
    sb: NDArray[Any] = (
        known
        if known is not None
        else (np.linalg.svd(shown[:, base_idx], compute_uv=False) if base_idx else np.zeros(0))
    )
    cond = float(sb[0] / sb[-1]) if sb.size and sb[-1] > 0 else float("inf")
    return IdentifiabilityReport(
        names=names,
        singular_values=s,
        rank=len(base_idx),
        rank_tol=rank_tol,
        base=[names[i] for i in base_idx],
        unidentifiable=[names[i] for i in lost_idx],
        combinations=combos,
        condition_number=cond,
        observability=observability_indices(sb, n_poses),
        n_poses=n_poses,
        n_equations=int(shown.shape[0] if n_equations is None else n_equations),
    )
