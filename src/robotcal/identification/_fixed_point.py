"""The base-set fixed point of :func:`~robotcal.identification.identify`: fit, judge the base set
again at the solution, refit, until the set (and the per-quantity whitening) settle."""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from robotcal.identification._identifiability import IdentifiabilityReport, analyze_jacobian
from robotcal.identification._problem import Problem, block_whiteners
from robotcal.identification._steps import Iteration, SolveOptions, State, solve

MAX_ROUNDS = 8
"""Rounds of fit and re-judging of the base set before it is taken as it is."""
PROBE_ITERATIONS = 6
"""Iterations of the first round before the base set is judged against the noise."""
RESOLUTION_SI = 1e-12
"""Floor of a per-quantity noise estimate, m or rad."""
BLOCK_TOL = 0.01
"""The per-quantity noise scales are re-estimated until they change by less than 1 %."""


@dataclass
class Fit:
    """Where the base-set fixed point ended."""

    problem: Problem
    state: State
    idx: list[int]
    report: IdentifiabilityReport
    history: list[Iteration]
    notes: list[str]
    block_sigmas: dict[str, float] | None
    settled: bool = True


def noise_level(state: State, k: int, n_equations: int) -> float:
    """Standard deviation of the (robustly weighted) whitened residuals, with k parameters fitted."""
    dof = n_equations - k
    return float(np.sqrt(np.sum(state.w[:, None] * state.rw**2) / dof)) if dof > 0 else 0.0


def _linearised_noise(state: State, scales: NDArray[np.float64], rank_tol: float, n_equations: int) -> float:
    """Noise level left by the best linearised step at ``state``: ``|b - J z| / sqrt(dof)``."""
    N, d = state.rw.shape
    k = len(scales)
    sw = np.sqrt(state.w)[:, None]
    Js = (state.A * sw[:, :, None]).reshape(N * d, k) * scales
    b = (state.rw * sw).ravel()
    z, *_ = scipy.linalg.lstsq(Js, b, cond=rank_tol, lapack_driver="gelsd")
    dof = n_equations - k
    return float(np.linalg.norm(b - Js @ z) / np.sqrt(dof)) if dof > 0 else 0.0


def _judge(
    problem: Problem,
    state: State,
    asked: list[int],
    idx: list[int],
    opts: SolveOptions,
    known_noise: float | None,
    noise_floor: bool,
) -> IdentifiabilityReport:
    """The base set of the asked parameters at the round's solution."""
    space = problem.space
    names, scales = [space.names[i] for i in asked], space.scales[asked]
    _, _, A = problem.residuals(state.phi, asked)
    assert A is not None
    A = problem.real_rows(A)
    floor = 0.0
    if noise_floor and state.status in ("converged", "max_iterations", "stalled"):
        # At a solution the residuals are the noise. A round that ran out of iterations has
        # usually wandered along directions the data do not determine: the residual of its
        # linearised problem estimates the noise there.
        if known_noise is not None:
            noise = known_noise
        elif state.status == "converged":
            noise = noise_level(state, len(idx), problem.n_equations)
        else:
            noise = _linearised_noise(state, space.scales[idx], opts.rank_tol, problem.n_equations)
        floor = max(noise, problem.resolution)
    # the set so far stays while the data determine it: a held parameter is one the data cannot
    # tell from the base set's, and which one of those is held is not decided again at each solution
    keep = [space.names[i] for i in idx]
    first = problem.nuisance_names
    again = analyze_jacobian(A, names, scales, problem.n_rows, opts.rank_tol, floor, first, keep)
    if not again.base and floor > 0:  # nothing above that level: it is not noise (a local minimum)
        again = analyze_jacobian(A, names, scales, problem.n_rows, opts.rank_tol, first=first, keep=keep)
    return again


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


def fixed_point(
    problem: Problem,
    phi: NDArray[np.float64],
    asked: list[int],
    report: IdentifiabilityReport,
    opts: SolveOptions,
    *,
    known_noise: float | None,
    estimate_blocks: bool,
    noise_floor: bool,
) -> Fit:
    """Fit, judge the base set again at the solution, refit, until the set (and the whitening) settle.

    The base set may shrink as well as grow: at each solution it is the pivoted-QR base of the
    asked columns whose own smallest scaled singular value clears the numerical floor (with its
    margin) and, with ``noise_floor``, the noise level, with the set so far ahead of the others
    (``keep``): a parameter leaves when the data no longer determine it, not for another that
    the data cannot tell from it. A rank drop inside the solver ends the
    round at the current iterate, and the next round judges the set there.
    """
    space = problem.space
    history: list[Iteration] = []
    notes: list[str] = []
    seen: set[tuple[str, ...]] = {tuple(report.base)}
    block_sigmas = None
    final, settled = False, True
    phi_start = phi.copy()
    for round_ in range(MAX_ROUNDS):
        idx = [space.index(n) for n in report.base]
        # The first round is a probe: a well-posed problem converges within PROBE_ITERATIONS; one
        # that does not is judged against the noise of its linearised problem before going on.
        probe = round_ == 0 and noise_floor and opts.max_iterations > PROBE_ITERATIONS
        state = solve(problem, phi, idx, replace(opts, max_iterations=PROBE_ITERATIONS) if probe else opts)
        history += [replace(h, iteration=len(history) + i + 1) for i, h in enumerate(state.history)]
        phi = state.phi
        changed = False
        if estimate_blocks:
            Ws, block_sigmas = block_whiteners(problem, state.r, state.w, len(idx), RESOLUTION_SI)
            old = np.concatenate([np.diag(b.whitener) for b in problem.blocks])
            if np.max(np.abs(np.log(np.concatenate([np.diag(W) for W in Ws]) / old))) > BLOCK_TOL:
                problem = problem.with_whiteners(Ws)
                changed = True
        if state.status == "diverged" or final:
            break
        again = _judge(problem, state, asked, idx, opts, known_noise, noise_floor)
        if again.base != report.base:
            notes.append(_change_note(round_, state, report, again))
            # a parameter that leaves the set goes back to its starting value: where the round
            # left it was set by a direction the data do not determine
            lost = [space.index(n) for n in report.base if n not in again.base]
            phi = phi.copy()
            phi[lost] = phi_start[lost]
            final = tuple(again.base) in seen  # a set seen before: take it and stop after one more fit
            seen.add(tuple(again.base))
            changed = True
        report = again
        if (
            not changed
            and state.status != "rank_drop"
            and not (probe and state.status in ("max_iterations", "stalled"))
        ):
            break
    else:
        notes.append(f"the base set did not settle in {MAX_ROUNDS} rounds; the last one is reported")
        settled = False
    if state.status == "rank_drop":
        state.status = "singular"
    state.message = total_message(state.message, len(history), round_ + 1)
    return Fit(problem, state, idx, report, history, notes, block_sigmas, settled)
