"""The base-set fixed point of :func:`~robotcal.identification.identify`: fit, judge the base set
again at the solution, refit, until the set (and the per-quantity whitening) settle."""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from robotcal.identification._identifiability import IdentifiabilityReport, analyze_jacobian
from robotcal.identification._prior import PriorState, estimate
from robotcal.identification._prior import changed as changed_prior
from robotcal.identification._problem import RESOLUTION, Problem, block_whiteners, leverages, scale_weights
from robotcal.identification._steps import Iteration, SolveOptions, State, solve

MAX_ROUNDS = 8
"""Rounds of fit and re-judging of the base set before it is taken as it is."""
BLOCK_TOL = 0.01
"""The per-quantity noise scales are re-estimated until they change by less than 1 %."""
PRIOR_TOL = 0.05
"""The prior's noise level and factors are re-estimated until they change by less than 5 %: a change
that small moves a weak parameter by a small fraction of its standard error."""


@dataclass(kw_only=True)
class Fit:
    """Where the base-set fixed point ended."""

    problem: Problem
    state: State
    idx: list[int]
    report: IdentifiabilityReport
    history: list[Iteration]
    notes: list[str]
    block_sigmas: dict[str, float] | None
    prior: PriorState
    settled: bool = True
    floored: dict[str, float] = field(default_factory=dict)


def sum_weights(state: State, dims: NDArray[np.int64] | None) -> NDArray[np.float64]:
    """The rows' factors (N,) in the sums of squares that estimate the noise: the robust weights for the
    linear loss, Huber's proposal 2 (w^2 / beta, :func:`~robotcal.identification._problem.scale_weights`)
    for a robust one, so that an outlier's share is bounded. ``dims``: each row's dimension, or None."""
    return scale_weights(state.w, state.loss, state.rw.shape[1], dims)


def noise_level(state: State, k: int, n_equations: int, dims: NDArray[np.int64] | None = None) -> float:
    """Standard deviation of the whitened residuals, with k parameters fitted: sqrt(sum f r^2 / (n - k)),
    f the rows' :func:`sum_weights` (1 for the linear loss; bounded influence for a robust one)."""
    dof = n_equations - k
    return float(np.sqrt(np.sum(sum_weights(state, dims)[:, None] * state.rw**2) / dof)) if dof > 0 else 0.0


def _judge(
    problem: Problem, state: State, asked: list[int], idx: list[int], opts: SolveOptions
) -> IdentifiabilityReport:
    """The base set of the asked parameters at the round's solution: what the data determine at all.

    Only the numerical floor (with its margin) decides; weakly determined directions stay in the
    set and the prior (:mod:`robotcal.identification._prior`) decides how far they move.
    """
    space = problem.space
    names, scales = [space.names[i] for i in asked], space.scales[asked]
    _, _, A = problem.residuals(state.phi, asked)
    assert A is not None
    # the set so far stays while the data determine it: a held parameter is one the data cannot
    # tell from the base set's, and which one of those is held is not decided again at each solution
    keep = [space.names[i] for i in idx]
    return analyze_jacobian(
        problem.real_rows(A),
        names,
        scales,
        problem.n_rows,
        opts.rank_tol,
        ROUNDING_COLUMN * problem.resolution,  # a column of rounding (a tool turned about its own point) is none
        problem.nuisance_names,
        keep,
        groups=problem.row_groups(),
    )


def estimate_prior(
    problem: Problem,
    phi: NDArray[np.float64],
    idx: list[int],
    prior: PriorState,
    w: NDArray[np.float64] | None,
    known_noise: float | None,
    state: State | None = None,
    f: NDArray[np.float64] | None = None,
) -> PriorState:
    """The prior's noise level and family factors re-estimated on the problem linearised at ``phi``
    (with ``state``'s residuals and Jacobian when they are of ``phi``, ``idx`` and this whitening).
    ``w`` (N,) weighs the rows' Jacobian, ``f`` (N,, default ``w``) their residuals' squares
    (:func:`sum_weights`: the noise level of a robust loss is Huber's proposal 2)."""
    if not prior.active or not idx:
        return prior
    space = problem.space
    scales = space.scales[idx]
    if state is not None:
        rw, A = state.rw, state.A
    else:
        _, rw, A_new = problem.residuals(phi, idx)
        assert A_new is not None
        A = A_new
    f = w if f is None else f
    # rows of weight 1 (a linear loss) are taken as they are
    Js = problem.real_rows(A if w is None or bool(np.all(w == 1.0)) else A * np.sqrt(w)[:, None, None]) * scales
    b = problem.real_rows((rw if f is None or bool(np.all(f == 1.0)) else rw * np.sqrt(f)[:, None])[:, :, None])[:, 0]
    z = (phi[idx] - prior.mean[idx]) / scales
    names = [space.names[i] for i in idx]
    return estimate(prior, Js, b + Js @ z, idx, scales, names, sigma_known=known_noise, sigma_floor=problem.resolution)


def _change_note(round_: int, state: State, old: IdentifiabilityReport, new: IdentifiabilityReport) -> str:
    lost = [n for n in old.base if n not in new.base]
    gained = [n for n in new.base if n not in old.base]
    why = "the Jacobian lost rank" if state.status == "rank_drop" else "judged at the solution"
    parts = (f"+{' +'.join(gained)}" if gained else "", f"-{' -'.join(lost)}" if lost else "")
    return f"round {round_ + 1}: {why}; base set " + ", ".join(p for p in parts if p)


def total_message(message: str, iterations: int, rounds: int) -> str:
    """The last round's stop message with the count of the whole fit, the one ``iterations`` holds.

    ``after 4 iterations`` (of the last round) becomes ``after 10 iterations (4 in the last of 3
    rounds)``; a message without a count gets ``; 10 iterations in 3 rounds``. One round: unchanged.
    """
    if rounds == 1:
        return message
    said = re.compile(r"\bafter (\d+) iterations\b")
    if said.search(message):
        return said.sub(lambda m: f"after {iterations} iterations ({m[1]} in the last of {rounds} rounds)", message, 1)
    return f"{message}; {iterations} iterations in {rounds} rounds"


def _rewhiten(
    problem: Problem, state: State, idx: list[int], prior: PriorState, length: float
) -> tuple[Problem, dict[str, float], dict[str, float], bool]:
    """The per-quantity whitening re-estimated from the round's residuals (on the parameters ``idx``
    beside ``prior``'s rows, ``length`` the workspace's size in m): the problem (with the new whiteners
    if one moved by more than :data:`BLOCK_TOL`), the noise scales, the ones held at their floor, and
    whether it changed. Each quantity's degrees of freedom are its equations less their leverages."""
    scales = problem.space.scales[idx]
    Js = problem.real_rows(state.A * np.sqrt(state.w)[:, None, None]) * scales
    h = leverages(Js, prior.rows(idx) * scales)
    Ws, block_sigmas, floored = block_whiteners(problem, state.r, sum_weights(state, problem.dims), len(idx), length, h)
    old = np.concatenate([np.diag(b.whitener) for b in problem.blocks])
    if np.max(np.abs(np.log(np.concatenate([np.diag(W) for W in Ws]) / old))) > BLOCK_TOL:
        return problem.with_whiteners(Ws), block_sigmas, floored, True
    return problem, block_sigmas, floored, False


def _noise_of(known_noise: float | None, block_sigmas: dict[str, float] | None) -> float | None:
    """The whitened residuals' noise level for the prior: the one given; 1 once each quantity is whitened
    by its own estimate (``block_sigmas``: the whitening carries the noise, and a quantity taken as exact
    has residuals that are no noise sample); else None, estimated with the prior."""
    return known_noise if known_noise is not None or block_sigmas is None else 1.0


def _restart_lost(
    problem: Problem,
    phi: NDArray[np.float64],
    phi_start: NDArray[np.float64],
    old: IdentifiabilityReport,
    new: IdentifiabilityReport,
) -> NDArray[np.float64]:
    """``phi`` (a copy) with each parameter that leaves the base set back at its starting value: where
    the round left it was set by a direction the data do not determine."""
    lost = [problem.space.index(n) for n in old.base if n not in new.base]
    phi = phi.copy()
    phi[lost] = phi_start[lost]
    return phi


def _reestimate_prior(
    problem: Problem,
    phi: NDArray[np.float64],
    report: IdentifiabilityReport,
    prior: PriorState,
    state: State,
    known_noise: float | None,
    *,
    same: bool,
) -> tuple[PriorState, bool]:
    """The prior re-estimated at the round's solution on ``report``'s base set, and whether it moved
    enough to fit again. ``same``: the state's Jacobian is of this base set and whitening (neither
    changed in the round), and is used.

    A round that ran out of iterations is not fitted again for the prior's sake: max_iterations holds.
    """
    idx = [problem.space.index(n) for n in report.base]
    f = sum_weights(state, problem.dims)
    prior = prior.for_base(report.combinations, problem.space)  # the set's combinations have their own prior
    new = estimate_prior(problem, phi, idx, prior, state.w, known_noise, state if same else None, f)
    return new, state.status == "converged" and changed_prior(prior, new, PRIOR_TOL)


ROUNDING_COLUMN = 1e-5
"""Of the problem's resolution (1e-10 of the whitened workspace): a direction whose singular value is smaller, 1e-15
of the workspace per nominal uncertainty, is rounding (the kinematics' 1e-17 m/rad for a tool turned about its own
point), however alone it is among the asked columns."""


def _first_prior(
    problem: Problem, phi: NDArray[np.float64], report: IdentifiabilityReport, prior: PriorState, known: float | None
) -> PriorState:
    """The prior estimated at the start on ``report``'s base set, whose combinations have their own prior."""
    space = problem.space
    idx = [space.index(n) for n in report.base]
    return estimate_prior(problem, phi, idx, prior.for_base(report.combinations, space), None, known)


def fixed_point(
    problem: Problem,
    phi: NDArray[np.float64],
    asked: list[int],
    report: IdentifiabilityReport,
    opts: SolveOptions,
    *,
    known_noise: float | None,
    estimate_blocks: bool,
    prior: PriorState,
) -> Fit:
    """Fit, judge the base set again at the solution, refit, until the set, the whitening and the prior settle.

    The base set may shrink as well as grow: at each solution it is the pivoted-QR base of the
    asked columns whose own smallest scaled singular value clears the numerical floor (with its
    margin), with the set so far ahead of the others (``keep``): a parameter leaves when the data
    no longer determine it, not for another that the data cannot tell from it. A rank drop inside
    the solver ends the round at the current iterate, and the next round judges the set there.
    The prior's noise level and factors are estimated before the first round (at the start) and
    again at each solution; a change of more than :data:`PRIOR_TOL` fits again.
    """
    space = problem.space
    history: list[Iteration] = []
    notes: list[str] = []
    seen: set[tuple[str, ...]] = {tuple(report.base)}
    block_sigmas: dict[str, float] | None = None
    floored: dict[str, float] = {}
    final, settled = False, True
    phi_start = phi.copy()
    length = problem.resolution / RESOLUTION  # the workspace's size, m (the whitening is still the given one)
    prior = _first_prior(problem, phi, report, prior, known_noise)
    for round_ in range(MAX_ROUNDS):
        idx = [space.index(n) for n in report.base]
        state = solve(problem, phi, idx, opts, (prior.rows(idx), prior.mean[idx]) if prior.active else None)
        history += [replace(h, iteration=len(history) + i + 1) for i, h in enumerate(state.history)]
        phi = state.phi
        changed = False
        if estimate_blocks:
            problem, block_sigmas, floored, changed = _rewhiten(problem, state, idx, prior, length)
        if state.status == "diverged" or final:
            break
        again = _judge(problem, state, asked, idx, opts)
        if again.base != report.base:
            notes.append(_change_note(round_, state, report, again))
            phi = _restart_lost(problem, phi, phi_start, report, again)
            final = tuple(again.base) in seen  # a set seen before: take it and stop after one more fit
            seen.add(tuple(again.base))
            changed = True
        report, noise = again, _noise_of(known_noise, block_sigmas)
        prior, moved = _reestimate_prior(problem, phi, report, prior, state, noise, same=not changed)
        if not (changed or moved) and state.status != "rank_drop":
            break
    else:
        notes.append(f"the base set did not settle in {MAX_ROUNDS} rounds; the last one is reported")
        settled = False
    if state.status == "rank_drop":
        state.status = "singular"
    state.message = total_message(state.message, len(history), round_ + 1)
    return Fit(problem=problem, state=state, idx=idx, report=report, history=history, notes=notes,
               block_sigmas=block_sigmas, prior=prior, settled=settled, floored=floored)  # fmt: skip
