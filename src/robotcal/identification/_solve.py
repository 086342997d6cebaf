r"""Non-linear least-squares identification of kinematic parameters (the paper's Step 3).

At iterate :math:`\varphi^k` the model is linearised, :math:`\Delta y = A\,\Delta\varphi` with
:math:`A = \partial f/\partial\varphi` (the paper's Eqs. 8-12 and Table 2), and a correction is
computed from that linear least-squares problem:

* ``method="gauss-newton"``: the least-squares solution itself, as in the paper;
* ``method="levenberg-marquardt"``: the solution of the damped problem
  :math:`\min \|A\Delta - r\|^2 + \lambda \|D \Delta\|^2` with Marquardt's scaling
  :math:`D = \mathrm{diag}(A^T A)^{1/2}`; a step is taken only when it lowers the cost, and
  :math:`\lambda` shrinks after a success and grows after a failure.

Both work on the Jacobian with its columns multiplied by the parameter scales (nominal
uncertainties) and solve with orthogonal factorisations, never by inverting :math:`A^T A`:
Gauss-Newton reduces the Jacobian to the triangle of its QR and solves that with a rank-revealing
pivoted QR (LAPACK's gelsy), Levenberg-Marquardt with an SVD (gelsd). Residuals are the measured
minus the modelled tool position (and, with orientation data, the rotation vector of
:math:`R_{meas} R_{model}^T`), whitened by per-axis weights or a measurement covariance.

Robust losses (``loss="huber"`` or ``"cauchy"``) reweight each pose by its residual norm
``u = |r_i| / s`` (iteratively reweighted least squares), with ``s`` a robust (median-based)
estimate of the per-axis noise unless ``loss_scale`` gives it: Huber ``w = min(1, c/u)``,
Cauchy ``w = 1 / (1 + (u/c)^2)``, with ``c`` the 95 % point of the chi distribution of a clean
residual norm (2.80 for positions). Every result carries a per-pose outlier score ``u`` and
flags the poses above the 99.9 % point (4.03 for positions), whatever the loss.

Before solving, :func:`robotcal.identification._identifiability.analyze_jacobian` checks what the poses can
determine at all. By default the identifiable base set is solved for and the rest held at nominal,
with a warning; ``unidentifiable="error"`` raises instead. The base set then follows the
solution, both ways: nominal values can sit at special points (a tool point on a wrist axis)
where a parameter has no first-order effect, and a direction that was visible at the start can
collapse at the solution. So after each fit the set is judged again at the solution, and the
fit repeated with the new set, until it no longer changes. A parameter belongs to the set when
the chosen columns' own smallest scaled singular value clears the solver's cutoff with a margin
(:data:`robotcal.identification._identifiability.BASE_MARGIN`). Directions the data determine only
weakly are not held: the stated prior (``prior=``, :mod:`robotcal.identification._prior`) shrinks
them towards nominal by as much as the data justify, and the posterior covariance says how well
each is known. A rank drop inside an iteration ends that round, and the next one judges the set
where it happened. Every exit that is not ``converged`` returns the best iterate seen.

With orientation data, position rows (m) and orientation rows (rad) each get their own noise
scale, estimated from their own residuals (unless weights or a covariance are given): the two
are never pooled into one noise estimate. The same holds across blocks: ``data`` may stack any
number of measurement sets (points, poses, ball-bar distances, plane contacts; see
:mod:`robotcal.identification._measurement`), each of whose quantities gets its own noise
scale unless a block weight is given; the nuisance parameters of their set-up (a bar length,
the planes) are fitted along.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robotcal.core import DataError, IdentifiabilityError, blas_threads
from robotcal.identification._fixed_point import ROUNDING_COLUMN, Fit, fixed_point
from robotcal.identification._identifiability import RANK_TOL, IdentifiabilityReport, analyze_jacobian
from robotcal.identification._jacobian_check import check_jacobians
from robotcal.identification._measurement import is_data, kinds_text, measurement_model, measurement_type
from robotcal.identification._prior import PriorState, initial_prior
from robotcal.identification._problem import LOSSES, LossFunction, Problem, ResidualBlock, whitener
from robotcal.identification._protocol import MeasurementModel
from robotcal.identification._result import IdentificationResult, build_result
from robotcal.identification._steps import STEPS, Iteration, SolveOptions
from robotcal.kinematics import forward_kinematics
from robotcal.measure import DistanceData, Measurements, PlaneContacts
from robotcal.model import RobotModel
from robotcal.params import ParameterSpace, select_parameters

__all__ = ["IdentificationResult", "Iteration", "identify"]

METHODS = tuple(STEPS)
_ALIASES = {"gn": "gauss-newton", "lm": "levenberg-marquardt"}

DataSet = Measurements | DistanceData | PlaneContacts | MeasurementModel
"""One measurement set: data, or a measurement model bound to its data (a pose model with a mask)."""


def _check_frames(m: MeasurementModel, names: list[str]) -> None:
    """One block that registers a frame: identifying a frame needs 3 of its poses."""
    frames = sorted({n.split("_")[0] for n in names if n.startswith(("base_", "tool_", "marker"))})
    if frames and m.points is not None and len(m) < 3:
        raise DataError(f"identifying the {' and '.join(frames)} frame needs at least 3 poses, got {len(m)}")


def _vector(value: Any, what: str) -> NDArray[np.float64]:
    """``value`` as a float array, or a DataError naming the parameter ``what``."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise DataError(
            f"{what}= must be a vector of numbers, got {type(value).__name__} {str(value)[:40]!r}"
        ) from None


def _check_options(
    method: str,
    loss: str | LossFunction,
    unidentifiable: str,
    xtol: float,
    ftol: float,
    max_iterations: int,
    loss_scale: float | None,
    noise_sigma: float | None,
    rank_tol: float,
) -> SolveOptions:
    """The solver's options, validated (each error names the option at fault), with the canonical method name."""
    method = _ALIASES.get(method, method)
    if method not in STEPS:
        raise DataError(f"unknown method {method!r}; use one of {', '.join(STEPS)}")
    if not callable(loss) and loss not in LOSSES:
        raise DataError(f"unknown loss {loss!r}; use one of {', '.join(LOSSES)}, or a callable loss(u, c)")
    if unidentifiable not in ("reduce", "error"):
        raise DataError(f"unidentifiable= must be 'reduce' or 'error', got {unidentifiable!r}")
    if not (xtol > 0 and ftol >= 0 and max_iterations >= 1):
        raise DataError("xtol= must be positive, ftol= non-negative and max_iterations= at least 1")
    if loss_scale is not None and not (np.isfinite(loss_scale) and loss_scale > 0):
        raise DataError(f"loss_scale= must be a positive number, got {loss_scale}")
    if noise_sigma is not None and not (np.isfinite(noise_sigma) and noise_sigma > 0):
        raise DataError(f"noise_sigma= must be a positive number, got {noise_sigma}")
    return SolveOptions(
        method=method,
        loss=loss,
        loss_scale=loss_scale,
        xtol=xtol,
        ftol=ftol,
        max_iterations=max_iterations,
        rank_tol=rank_tol,
    )


def _items(data: Any) -> list[tuple[DataSet, float | None]]:
    """``data`` as a list of (data set, weight or None)."""
    if is_data(data):
        return [(data, None)]
    if isinstance(data, tuple) and len(data) == 2 and is_data(data[0]) and not is_data(data[1]):
        data = [data]  # one (data, weight) pair
    if not isinstance(data, (list, tuple)) or not data:
        raise DataError(
            f"data= must be {kinds_text()}, a measurement model, or a non-empty list of them or of "
            f"(data, weight) pairs, got {type(data).__name__}"
        )
    out: list[tuple[DataSet, float | None]] = []
    for i, item in enumerate(data):
        d, w = item if isinstance(item, tuple) and len(item) == 2 else (item, None)
        if not is_data(d):
            raise DataError(f"data=[{i}] is a {type(d).__name__}, not {kinds_text()} or a measurement model")
        if w is not None and not (isinstance(w, (int, float)) and np.isfinite(w) and w > 0):
            raise DataError(f"data=[{i}]: the block weight must be a positive number, got {w!r}")
        out.append((d, None if w is None else float(w)))
    return out


def _problem(
    model: RobotModel,
    data: Any,
    parameters: str | Sequence[str],
    use_orientation: bool | None,
    weights: ArrayLike | None,
    covariance: ArrayLike | None,
    initial: NDArray[np.float64] | None,
) -> tuple[Problem, list[int], bool, bool]:
    """The stacked problem, the asked parameters (space indices, nuisance included), whether the
    variance is known and whether any block weight was given."""
    items = _items(data)
    start = None if initial is None else initial[: len(model.parameter_names)]
    built = [measurement_model(model, d, start, use_orientation=use_orientation, checked=False) for d, _ in items]
    space = ParameterSpace.from_model(model).with_blocks(*(b for m in built for b in m.nuisance))
    asked = select_parameters(space, parameters)
    asked = sorted(set(asked) | set(space.always_fitted))  # the planes and a bar length are always fitted
    built = [measurement_model(model, d, start, use_orientation=use_orientation) for d, _ in items]  # checked
    if len(built) == 1:
        _check_frames(built[0], [space.names[i] for i in asked])
    pts = [i for i, m in enumerate(built) if m.weighted]
    if (weights is not None or covariance is not None) and not pts:
        raise DataError("weights= and covariance= apply to point and pose data; give block weights in data= instead")
    if covariance is not None and len(pts) != len(items):
        raise DataError("covariance= makes the noise of the points known, not of the other blocks; give noise_sigma=")
    blocks: list[ResidualBlock] = []
    known, col = False, len(space) - len(space.always_fitted)  # the measurement models' blocks come last
    for i, (m, (_, w)) in enumerate(zip(built, items)):
        W = np.eye(m.dim)
        if i in pts:
            W, known = whitener(m.dim, weights, covariance)
        Q = sum(len(b) for b in m.nuisance)
        blocks.append(
            ResidualBlock(
                measurement=m,
                whitener=W if w is None else W * np.sqrt(w),
                nuisance=slice(col, col + Q),
                weight=1.0 if w is None else w,
            )
        )
        col += Q
    return Problem(model, space, tuple(blocks)), asked, known, any(w is not None for _, w in items)


def identify(
    model: RobotModel, data: DataSet | Sequence[DataSet | tuple[DataSet, float]],
    parameters: str | Sequence[str] = "d*", *, method: str = "gauss-newton", loss: str | LossFunction = "linear",
    loss_scale: float | None = None, initial: ArrayLike | None = None, use_orientation: bool | None = None,
    weights: ArrayLike | None = None, covariance: ArrayLike | None = None, noise_sigma: float | None = None,
    unidentifiable: str = "reduce", prior: str = "estimated", param_scales: Mapping[str, float] | None = None,
    xtol: float = 1e-8, ftol: float = 1e-14, max_iterations: int = 50, rank_tol: float = RANK_TOL,
    check_jacobian: bool = False) -> IdentificationResult:  # fmt: skip
    """Identify kinematic parameters from measured joint values and what was measured at them.

    Parameters
    ----------
    model : RobotModel
        The model being calibrated (its nominal parameters are the starting point).
    data : Measurements, DistanceData, PlaneContacts, other registered data, a measurement model, or a list
        Measurements: ``q`` (N, n), ``position`` (N, 3) m, optionally ``orientation`` (N, 3, 3); DistanceData:
        ball-bar distances between pairs of poses; PlaneContacts: tool contacts with planes; a
        :class:`~robotcal.identification.PoseModel` to mask pose components. A list stacks blocks in one fit;
        an item ``(data, weight)`` gives a block a relative inverse variance (noise scales then fixed).
    parameters : str or sequence of str
        Names, patterns, groups (``select_parameters``); nuisance parameters are always fitted.
    method : {'gauss-newton', 'levenberg-marquardt'} (or 'gn', 'lm')
    loss : {'linear', 'huber', 'cauchy'} or a callable ``loss(u, c) -> (rho, weight)`` (see ``LOSSES``)
    loss_scale : float, optional
        Noise scale of the whitened residuals for the robust loss; default a median-based estimate.
    initial : array_like, shape (P,), (C,) or (S,), optional
        The robot's start (P,), with the set-up's frame and markers (C,), or the whole space's.
    use_orientation : bool, optional (default: when ``data.orientation`` is present)
    weights, covariance : array_like, shape (d,) or (d, d), optional
        Per-axis inverse variances, or one pose's covariance (m^2, rad^2: the noise level is then known), of
        the point and pose data (d = 3, or 6 with orientation).
    noise_sigma : float, optional
        Known standard deviation of the (whitened) residuals; default estimated from them.
    unidentifiable : {'reduce', 'error'}
        Hold what these data cannot determine at all at nominal (a warning), or raise.
    prior : {'estimated', 'fixed', 'off'}
        The Gaussian prior on the robot's corrections (:mod:`robotcal.identification._prior`), its scale per
        family estimated by marginal likelihood, fixed at the scales, or none.
    param_scales : mapping of str to float, optional
        Prior scales (SI) by family (``length``, ``angle``, ``gain``), parameter name or pattern.
    xtol, ftol, max_iterations, rank_tol
        Scaled step and relative cost change that converge; iterations per round of the base-set fixed point; the
        fit's relative singular-value cutoff (the base set keeps :data:`~robotcal.identification.BASE_MARGIN` above it).
    check_jacobian : bool
        Check each model's ``jacobian`` by finite differences first (``result.jacobian_check``, or a DataError).

    Returns
    -------
    IdentificationResult

    Raises
    ------
    ParameterError, DataError, IdentifiabilityError
        An unknown parameter; too few poses or equations, identical poses, malformed options; with
        ``unidentifiable="error"``, parameters the data cannot determine.
    """
    opts = _check_options(method, loss, unidentifiable, xtol, ftol, max_iterations, loss_scale, noise_sigma, rank_tol)
    problem, asked, phi, known_w, bw = _start(model, data, parameters, use_orientation, weights, covariance, initial)
    belief, known, estimate = _beliefs(problem, prior, param_scales, noise_sigma, known_w, bw)
    return _solve(problem, phi, asked, opts, known, estimate, belief, unidentifiable, check_jacobian)


def _start(
    model: RobotModel,
    data: Any,
    parameters: str | Sequence[str],
    use_orientation: bool | None,
    weights: ArrayLike | None,
    covariance: ArrayLike | None,
    initial: ArrayLike | None,
) -> tuple[Problem, list[int], NDArray[np.float64], bool, bool]:
    """The problem, the asked parameters, the starting vector (S,), whether the variance is known and whether
    any weight was given (``weights=``, ``covariance=`` or a block's)."""
    start = None if initial is None else _vector(initial, "initial")
    problem, asked, known_w, bw = _problem(model, data, parameters, use_orientation, weights, covariance, start)
    weighted = weights is not None or covariance is not None or bw
    return problem, asked, _initial(model, problem, asked, start), known_w, weighted


def _beliefs(
    problem: Problem,
    prior: str,
    param_scales: Mapping[str, float] | None,
    noise_sigma: float | None,
    known_w: bool,
    weighted: bool,
) -> tuple[PriorState, float | None, bool]:
    """The initial prior, the known noise level (``noise_sigma=``, 1 for whitened data of known variance, else
    None) and whether the quantities' noise scales are estimated (several quantities and no weight given)."""
    belief = initial_prior(prior, problem.space, param_scales, problem.space.nominal)
    known = noise_sigma if noise_sigma is not None else (1.0 if known_w else None)
    return belief, known, len(problem.quantities()) > 1 and not weighted


def _solve(
    problem: Problem,
    phi: NDArray[np.float64],
    asked: list[int],
    opts: SolveOptions,
    known: float | None,
    estimate: bool,
    prior: PriorState,
    unidentifiable: str,
    check: bool = False,
) -> IdentificationResult:
    """The base-set fixed point from ``phi`` and the result at its solution, on one BLAS thread when small;
    ``check``: the models' Jacobians checked first (:func:`check_jacobians`), the worst column in the result."""
    checked = check_jacobians(problem, phi, asked).to_dict() if check else None
    with blas_threads(problem.n_equations * len(asked)):  # small dense solves: threads cost more than they save
        report = _start_report(problem, phi, asked, opts.rank_tol, unidentifiable)
        _check_equations(problem, report)
        fit = fixed_point(problem, phi, asked, report, opts, known_noise=known, estimate_blocks=estimate, prior=prior)
        _check_final(fit, len(asked), unidentifiable, phi)
        result = build_result(fit, phi, known)
    return result if checked is None else replace(result, jacobian_check=checked)


COLLAPSE_RATIO = 0.5
"""Plane contacts alone: a fit whose contact points spread less than this fraction of the nominal's has shrunk."""


def _check_scale(fit: Fit, phi0: NDArray[np.float64]) -> None:
    """Plane contacts fix no scale: refuse a fit that shrank the arm (every contact on the planes, at any size).

    The contacts are touched at any scale of the arm, so when the lengths held do not fix it
    (a length along the first joint axis is a base translation), a zero-size arm fits exactly.
    """
    problem = fit.problem
    if not problem.blocks or any(b.measurement.fixes_scale for b in problem.blocks):
        return
    q = np.vstack([b.measurement.q for b in problem.blocks])

    def spread(phi: NDArray[np.float64]) -> float:
        p = forward_kinematics(problem.chain, q, phi)[:, :3, 3]
        return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))

    before, after = spread(phi0), spread(fit.state.phi)
    if after < COLLAPSE_RATIO * before:
        raise IdentifiabilityError(
            f"{_labels(problem)} fix no scale, and the fitted arm shrank: its contact points spread {after * 1e3:.3g} mm "
            f"about their centre against {before * 1e3:.3g} mm for the nominal arm, as every contact lies on the "
            "planes at any size; leave a link length across the arm out of parameters= (as '-a2' does for a "
            "UR5e's upper arm), or add points or ball-bar distances"
        )


def _labels(problem: Problem) -> str:
    """The blocks' measurement types as a plural for messages (``plane contacts``), by the registry's labels."""
    types = dict.fromkeys(measurement_type(b.measurement.kind) for b in problem.blocks)
    return " and ".join(f"{t.label}s" if t is not None else "these data" for t in types)


def _check_final(fit: Fit, n_asked: int, unidentifiable: str, phi0: NDArray[np.float64]) -> None:
    _check_scale(fit, phi0)
    if unidentifiable == "error" and fit.report.unidentifiable:
        raise IdentifiabilityError(
            f"at the solution the data determine only {len(fit.report.base)} of the {n_asked} parameters; "
            f"held: {', '.join(fit.report.unidentifiable)} (no poses of these data tell them from the others)"
        )


def _start_report(
    problem: Problem, phi: NDArray[np.float64], asked: list[int], rank_tol: float, unidentifiable: str
) -> IdentifiabilityReport:
    """What can these data determine at the start?"""
    space = problem.space
    _, _, A = problem.residuals(phi, asked)
    assert A is not None
    names = [space.names[i] for i in asked]
    report = analyze_jacobian(
        problem.real_rows(A),
        names,
        space.scales[asked],
        problem.n_rows,
        rank_tol,
        ROUNDING_COLUMN * problem.resolution,  # a column of rounding determines nothing
        first=problem.nuisance_names,
        groups=problem.row_groups(),
    )
    if report.unidentifiable and unidentifiable == "error":
        raise IdentifiabilityError(
            f"these poses determine only {report.rank} of the {len(asked)} parameters; not identifiable: "
            f"{', '.join(report.unidentifiable)} (they are linear combinations of the others; choose other "
            "poses or fewer parameters)"
        )
    return report


def _check_equations(problem: Problem, report: IdentifiabilityReport) -> None:
    """Refuse data with fewer equations than the parameters they can determine (the base set), plus one
    for the noise; parameters asked for beyond that are held, as the identifiability report says."""
    if problem.n_equations > len(report.base):
        return
    points = all(b.measurement.points is not None for b in problem.blocks)
    raise DataError(
        f"{problem.n_rows} {'poses' if points else 'rows'} give {problem.n_equations} equations, not more than "
        f"the {len(report.base)} parameters they can determine (of {len(report.names)} asked): "
        "no equation is left to estimate the noise; add data or ask for fewer parameters"
    )


def _initial(
    model: RobotModel, problem: Problem, asked: list[int], start: NDArray[np.float64] | None
) -> NDArray[np.float64]:
    """The starting vector of the space (S,): ``initial=`` (robot or whole space), else nominal."""
    space = problem.space
    phi = space.nominal
    if start is None:
        return phi
    P, C = len(model.parameter_names), len(space) - len(space.always_fitted)
    shapes = [f"({P},) (the robot's)", f"({C},) (with the set-up's frame and markers)"]
    shapes += [f"({len(space)},) (with the measurement models' parameters)"] if len(space) > C else []
    if start.shape not in {(P,), (C,), (len(space),)}:
        raise DataError(f"initial= has shape {start.shape}; it must be " + ", ".join(shapes[:-1]) + " or " + shapes[-1])
    if not np.all(np.isfinite(start)):
        bad = [space.names[i] for i in np.flatnonzero(~np.isfinite(start))]
        raise DataError(f"initial= holds non-finite values for {', '.join(bad[:6])}{' ...' if len(bad) > 6 else ''}")
    phi[: len(start)] = start
    return phi
