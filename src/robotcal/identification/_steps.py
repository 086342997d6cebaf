"""The iterations of one round of :func:`~robotcal.identification.identify`: one step function per
method, dispatched by name (:data:`STEPS`), with IRLS weights for the robust losses.

A step function takes the scaled, weighted linear problem ``Js z ~ b`` at the current iterate
and returns the trial it accepted (or why it found none): Gauss-Newton backtracks along the
least-squares step, Levenberg-Marquardt damps it (Marquardt's scaling) until the cost drops.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.linalg.lapack as _lapack
from numpy.typing import NDArray

from robotcal.identification._identifiability import RANK_TOL
from robotcal.identification._problem import LossFunction, Problem, objective, robust_scale, robust_weights

MIN_STEP = 2.0**-10
"""Gauss-Newton halves a step that raises the cost down to this fraction, then stops the round."""
MAX_DAMPING = 1e16
"""Levenberg-Marquardt gives up raising its damping above this: no damped step lowers the cost."""


@dataclass(frozen=True, kw_only=True)
class Iteration:
    """One iteration of the solver.

    Attributes
    ----------
    iteration : int
        1-based iteration number.
    rms_residual : float
        RMS of the per-pose position error norm before the step, m.
    step_norm : float
        Euclidean norm of the correction, SI (m and rad).
    scaled_step : float
        Norm of the correction in units of the parameter scales.
    cost : float
        Half the weighted sum of squared (whitened) residuals before the step.
    damping : float
        Levenberg-Marquardt lambda used for the step (0 for Gauss-Newton).
    """

    iteration: int
    rms_residual: float
    step_norm: float
    scaled_step: float = 0.0
    cost: float = 0.0
    damping: float = 0.0


@dataclass(frozen=True, kw_only=True)
class SolveOptions:
    method: str
    loss: str | LossFunction
    loss_scale: float | None
    xtol: float
    ftol: float
    max_iterations: int
    rank_tol: float


@dataclass(kw_only=True)
class State:
    phi: NDArray[np.float64]
    r: NDArray[np.float64]
    rw: NDArray[np.float64]
    A: NDArray[np.float64]
    w: NDArray[np.float64]
    status: str
    message: str
    history: list[Iteration]
    method: str = "gauss-newton"
    loss: str | LossFunction = "linear"
    loss_scale: float | None = None


def _rms(res: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(np.sum(res[:, :3] ** 2, axis=1))))


@dataclass(kw_only=True)
class _Ctx:
    """What a step function needs: the problem, the iterate, its linear problem and the weights."""

    problem: Problem
    phi: NDArray[np.float64]
    idx: list[int]
    scales: NDArray[np.float64]
    w: NDArray[np.float64]
    opts: SolveOptions
    lam: float = 1e-3
    Js: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    b: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    c0: float = 0.0
    prior_D: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    prior_mu: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    at: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))  # ``idx`` as an array

    def __post_init__(self) -> None:
        self.at = np.asarray(self.idx, dtype=np.intp)

    def prior_residual(self, phi: NDArray[np.float64]) -> NDArray[np.float64]:
        """The prior rows' residuals at ``phi`` (k,): ``D (phi - mu)``, in whitened units."""
        return self.prior_D * (phi[self.at] - self.prior_mu)

    def prior_cost(self, phi: NDArray[np.float64]) -> float:
        return 0.5 * float(np.sum(self.prior_residual(phi) ** 2)) if self.prior_D.size else 0.0

    def augmented(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The scaled linear problem with the prior rows below the data's: ``[Js; D s] z ~ [b; -D (phi - mu)]``."""
        if not self.prior_D.size or not np.any(self.prior_D):
            return self.Js, self.b
        return (
            np.vstack([self.Js, np.diag(self.prior_D * self.scales)]),
            np.concatenate([self.b, -self.prior_residual(self.phi)]),
        )


@dataclass(kw_only=True)
class _Step:
    """A step function's outcome: the trial (accepted unless ``stop``) and why the round ends."""

    step: NDArray[np.float64]
    step_z: NDArray[np.float64]
    trial: NDArray[np.float64]
    ok: bool
    r: NDArray | None = None
    rw: NDArray | None = None
    A: NDArray | None = None
    cost: float = float("nan")
    stop: tuple[str, str] | None = None
    damping: float = 0.0


def _try(ctx: _Ctx, step_z: NDArray[np.float64], first: bool) -> _Step:
    """Evaluate the trial ``phi + step_z * scales``; with its Jacobian when ``first``."""
    step = step_z * ctx.scales
    trial = ctx.phi.copy()
    trial[ctx.at] += step
    out = _Step(step=step, step_z=step_z, trial=trial, ok=bool(np.all(np.isfinite(trial))))
    if out.ok:
        if first:
            out.r, out.rw, out.A = ctx.problem.residuals(trial, ctx.idx)
        else:
            out.r, out.rw, _ = ctx.problem.residuals(trial)
        out.cost = 0.5 * float(np.sum(ctx.w[:, None] * out.rw**2)) + ctx.prior_cost(trial)
        out.ok = bool(np.isfinite(out.cost))
    return out


ROUNDING = 8 * float(np.finfo(float).eps)
"""Per residual, the relative rounding of a cost: a trial within ``ROUNDING * rows * cost`` of the current
cost is no higher (at the solution, a step of 1e-8 scaled units was halved six times for 1e-16 of the cost)."""


def _slack(ctx: _Ctx) -> float:
    """How far a trial's cost may lie above the current one and count as no higher: its rounding."""
    return ROUNDING * max(ctx.b.size, 1) * abs(ctx.c0)


def _accepted(ctx: _Ctx, s: _Step) -> bool:
    return s.ok and (s.cost <= ctx.c0 + _slack(ctx) or float(np.linalg.norm(s.step_z)) < ctx.opts.xtol)


@functools.lru_cache(maxsize=64)
def _gelsy_work(m: int, k: int) -> int:
    """The optimal workspace of LAPACK's gelsy for an (m, k) problem with one right-hand side."""
    work, info = _lapack.dgelsy_lwork(m, k, 1, RANK_TOL)
    return max(int(work), 1) if info == 0 else max(2 * min(m, k) + 1, min(m, k) + 3 * k + 1)


def least_squares(
    M: NDArray[np.float64],
    b: NDArray[np.float64],
    rcond: float,
    rows: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> tuple[NDArray[np.float64], int]:
    """The minimum-norm least-squares solution ``z`` (k,) of ``M z ~ b`` (M (m, k), b (m,)), with the rows
    ``diag(d) z ~ c`` below when ``rows = (d, c)`` (each (k,)), and the stacked matrix's numerical rank.

    A tall M is first reduced to the triangle R of its QR (LAPACK's geqrf, ormqr: the same singular values, on
    k rows), then gelsy solves ``[R; diag(d)] z ~ [Q^T b; c]``: a QR with column pivoting whose leading
    triangle grows while its estimated condition number stays below ``1 / rcond`` (the rank), then a complete
    orthogonal factorisation. For full rank it is the least-squares solution of an SVD, at half gelsd's cost.
    """
    m, k = M.shape
    if k == 0 or m + (0 if rows is None else k) == 0:  # nothing to solve for, or no row to solve with
        return np.zeros(k), 0
    if m > k:  # the triangle first: it is blocked (BLAS 3), the pivoted QR then works on k rows only
        qr, tau, _, info = _lapack.dgeqrf(M)
        Qb, _, info2 = _lapack.dormqr("L", "T", qr[:, :k], tau, b[:, None], lwork=64)
        if info or info2:
            raise np.linalg.LinAlgError(f"the QR of the Jacobian failed (LAPACK info {info or info2})")
        M, b, m = np.triu(qr[:k]), Qb[:k, 0], k
    if rows is not None:
        M, b, m = np.vstack([M, np.diag(rows[0])]), np.concatenate([b, rows[1]]), m + k
    B = np.zeros((max(m, k), 1))
    B[:m, 0] = b
    _, x, _, rank, info = _lapack.dgelsy(M, B, np.zeros(k, dtype=np.int32), rcond, _gelsy_work(m, k))
    if info != 0:
        raise np.linalg.LinAlgError(f"the least-squares solve failed (LAPACK gelsy info {info})")
    return np.array(x[:k, 0]), int(rank)


def gauss_newton_step(ctx: _Ctx, it: int) -> _Step:
    """The least-squares step, halved while it raises the cost (down to :data:`MIN_STEP`)."""
    k = len(ctx.idx)
    rows = (ctx.prior_D * ctx.scales, -ctx.prior_residual(ctx.phi)) if ctx.prior_D.size and ctx.prior_D.any() else None
    z, rank = least_squares(ctx.Js, ctx.b, ctx.opts.rank_tol, rows)
    if rank < k:
        why = f"iteration {it}: the Jacobian lost rank ({rank} of {k}); the parameters became dependent here"
        return _Step(step=np.zeros(k), step_z=np.zeros(k), trial=ctx.phi, ok=False, stop=("rank_drop", why))
    t, first = 1.0, True
    while True:
        s = _try(ctx, t * z, first)
        first = False
        if _accepted(ctx, s):
            return s
        t *= 0.5  # backtrack along the step
        if t < MIN_STEP:
            s.stop = (
                "stalled",
                f"iteration {it}: no step along the Gauss-Newton direction lowers the cost "
                "(try method='levenberg-marquardt')",
            )
            return s


def levenberg_marquardt_step(ctx: _Ctx, it: int) -> _Step:
    """The damped step with Marquardt's scaling; the damping grows tenfold after each failure."""
    k = len(ctx.idx)
    Js, b = ctx.augmented()
    D = np.sqrt(np.sum(Js**2, axis=0))
    D[D == 0] = 1.0
    first = True
    while True:
        M = np.vstack([Js, np.sqrt(ctx.lam) * np.diag(D)])
        z, *_ = scipy.linalg.lstsq(M, np.concatenate([b, np.zeros(k)]), lapack_driver="gelsd")
        s = _try(ctx, z, first)
        first = False
        s.damping = ctx.lam
        if _accepted(ctx, s):
            ctx.lam = max(ctx.lam / 10.0, 1e-12)
            return s
        ctx.lam *= 10.0  # a failed step; damp more and try again
        if ctx.lam > MAX_DAMPING:
            s.damping = ctx.lam
            s.stop = ("converged", f"no damped step lowers the cost any more (ftol) after {it} iterations")
            return s


STEPS: dict[str, Callable[[_Ctx, int], _Step]] = {
    "gauss-newton": gauss_newton_step,
    "levenberg-marquardt": levenberg_marquardt_step,
}
"""The step function of each method."""


def _best_said(it_best: int, last: int) -> str:
    """What a round that did not converge returns: its best iterate, the start, or the last one."""
    if it_best == last:
        return "; the last iterate is the best seen"
    return (
        f"; returned the best iterate (iteration {it_best} of this round)"
        if it_best
        else ("; returned the starting values, the best point seen")
    )


def _iteration(it: int, rms: float, cost: float, s: _Step) -> Iteration:
    """The record of iteration ``it``: its residual RMS (m), cost and step (none when the rank dropped)."""
    moved = s.stop is None or s.stop[0] != "rank_drop"
    step = (float(np.linalg.norm(s.step)), float(np.linalg.norm(s.step_z)), s.damping) if moved else (0.0, 0.0, 0.0)
    return Iteration(iteration=it, rms_residual=rms, step_norm=step[0], scaled_step=step[1], cost=cost, damping=step[2])


def solve(
    problem: Problem,
    phi: NDArray[np.float64],
    idx: list[int],
    opts: SolveOptions,
    prior: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> State:
    """Iterations (with IRLS weights) on the space parameters ``idx`` by the step function of ``opts.method``.

    ``prior`` is ``(D, mu)``, each (k,): the prior rows ``D (phi - mu)`` beside the whitened residuals
    (:mod:`robotcal.identification._prior`): the fit is the MAP estimate. A rank drop ends the round
    (status ``rank_drop``) for the caller to re-judge the base set. Every exit that is not
    ``converged`` returns the best iterate seen.
    """
    scales = problem.space.scales[idx]
    r, rw, A = problem.residuals(phi, idx)
    assert A is not None
    k, dims, floor = len(idx), problem.dims, problem.resolution
    scale_of = lambda res_w: (  # noqa: E731
        opts.loss_scale if opts.loss_scale is not None else robust_scale(res_w, k, floor, dims)
    )
    robust = opts.loss != "linear"  # a linear loss: the scale shapes neither the weights nor the objective
    s_ref = scale_of(rw) if robust else 1.0  # the robust objective that ranks iterates uses one fixed scale
    w0 = robust_weights(rw, opts.loss, s_ref, dims)
    ctx = _Ctx(problem=problem, phi=phi, idx=idx, scales=scales, w=w0, opts=opts)
    if prior is not None:
        ctx.prior_D, ctx.prior_mu = prior
    rms0 = rms = _rms(r)
    best = (objective(rw, opts.loss, s_ref, dims) + ctx.prior_cost(phi), 0, phi, r, rw, A, ctx.w)
    history: list[Iteration] = []
    status, message = _ran_out(opts)
    cost: float | None = None  # the cost at phi, once a step of a linear loss found it
    for it in range(1, opts.max_iterations + 1):
        _linearise(ctx, phi, rw, A, cost)
        s = STEPS[opts.method](ctx, it)
        history.append(_iteration(it, rms, ctx.c0, s))
        if s.stop is not None:
            status, message = s.stop
            break
        rms = _rms(s.r) if s.ok and s.r is not None else float("inf")
        if not s.ok or s.r is None or rms > 1e3 * max(rms0, 1e-3):
            status, message = _diverged(it, s, rms0)
            break
        phi, r, rw, A = _taken(problem, s, idx)
        w_new, obj, settled = _reweighted(ctx, s, rw, s_ref, scale_of(rw) if robust else 1.0)
        cost = None if robust else s.cost  # weights of 1: the next cost is the trial's
        if obj < best[0]:
            best = (obj, it, phi, r, rw, A, w_new)
        ctx.w = w_new
        done = _converged(it, history[-1].scaled_step, ctx.c0, s.cost, opts, _slack(ctx)) if settled else None
        if done is not None:
            status, message = "converged", done
            break
    if status not in ("converged", "rank_drop"):
        message += _best_said(best[1], len(history))
        if best[1] != len(history):
            _, _, phi, r, rw, A, ctx.w = best
    loss_scale = opts.loss_scale if opts.loss_scale is not None else scale_of(rw)
    return State(phi=phi, r=r, rw=rw, A=A, w=ctx.w, status=status, message=message, history=history,
                 method=opts.method, loss=opts.loss, loss_scale=loss_scale)  # fmt: skip


def _reweighted(
    ctx: _Ctx, s: _Step, rw: NDArray[np.float64], s_ref: float, scale: float
) -> tuple[NDArray[np.float64], float, bool]:
    """After a step taken to whitened residuals ``rw``: the IRLS weights at the robust ``scale``, the objective
    that ranks iterates (at the fixed scale ``s_ref``) and whether the weights settled. A linear loss: the
    weights stay 1 and the objective is the trial's cost."""
    loss, dims = ctx.opts.loss, ctx.problem.dims
    if loss == "linear":
        return ctx.w, s.cost, True
    w_new = robust_weights(rw, loss, scale, dims)
    obj = objective(rw, loss, s_ref, dims) + ctx.prior_cost(s.trial)
    return w_new, obj, bool(np.max(np.abs(w_new - ctx.w)) < 1e-6)


def _ran_out(opts: SolveOptions) -> tuple[str, str]:
    """The status and message of a round that used all its iterations."""
    return "max_iterations", f"stopped after {opts.max_iterations} iterations without meeting a convergence test"


def _linearise(
    ctx: _Ctx, phi: NDArray[np.float64], rw: NDArray[np.float64], A: NDArray[np.float64], cost: float | None = None
) -> None:
    """Set ``ctx``'s iterate, its IRLS-weighted scaled linear problem (``Js`` (N d, k), ``b``) and cost ``c0``.

    ``rw`` (N, d) are the whitened residuals and ``A`` (N, d, k) their Jacobian at ``phi``, with ``ctx.w`` (N,);
    ``cost``: the cost at ``phi`` when it is known (the accepted trial's).
    """
    N, d = rw.shape
    if ctx.opts.loss == "linear":  # every weight 1
        ctx.Js, ctx.b = A.reshape(N * d, len(ctx.idx)) * ctx.scales, rw.ravel()
    else:
        sw = np.sqrt(ctx.w)[:, None]
        ctx.Js, ctx.b = (A * sw[:, :, None]).reshape(N * d, len(ctx.idx)) * ctx.scales, (rw * sw).ravel()
    ctx.phi = phi
    ctx.c0 = cost if cost is not None else 0.5 * float(np.sum(ctx.w[:, None] * rw**2)) + ctx.prior_cost(phi)


def _diverged(it: int, s: _Step, rms0: float) -> tuple[str, str]:
    """The status and message of a step that failed, or whose residual grew past a thousand times the start's."""
    grown = f"{_rms(s.r) if s.ok and s.r is not None else float('inf'):.3g}"
    return (
        "diverged",
        (
            f"iteration {it}: the residual grew to {grown} m from {rms0:.3g} m; "
            "the starting values may be too far from the truth (try method='levenberg-marquardt')"
        ),
    )


def _taken(
    problem: Problem, s: _Step, idx: list[int]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The accepted step's iterate, residuals, whitened residuals and Jacobian (evaluated now for a retried step)."""
    if s.A is None:  # a retried step: its Jacobian now that it is taken
        s.r, s.rw, s.A = problem.residuals(s.trial, idx)
    assert s.r is not None and s.rw is not None and s.A is not None
    return s.trial, s.r, s.rw, s.A


def _converged(
    it: int, step_z_norm: float, c0: float, cost: float, opts: SolveOptions, slack: float = 0.0
) -> str | None:
    """The message of a convergence test met (the scaled step's, then the cost's), or None; a cost above ``c0``
    by no more than ``slack`` (rounding) has not changed."""
    if step_z_norm < opts.xtol:
        return f"step below xtol = {opts.xtol:g} (in parameter scales) after {it} iterations"
    if c0 > 0 and -slack <= (c0 - cost) <= opts.ftol * c0:
        return f"cost changed by less than ftol = {opts.ftol:g} after {it} iterations"
    return None
